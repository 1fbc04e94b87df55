"""The controller in parts: protocols any plant or controller can meet, fault kinds, one Outcome writer."""

import math
import re
from pathlib import Path

import pytest

from helpers import PAPER_GOAL, PAPER_START
from underact2r_ros import Controller, FaultKind, Plant, Stage, StickSlipPlant, TwoStageController
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.outcome import Recorder
from underact2r_ros.planning.rollout import predict, rollout

ROOT = Path(__file__).resolve().parent.parent


class LinkOnePD:
    """A baseline controller of our own: PD on link 1 alone, ignoring the elbow; it ends when link 1
    sticks. It meets the protocol."""

    settings = None

    def __init__(self, kp: float = 4.0, kd: float = 3.0) -> None:
        self.kp, self.kd = kp, kd
        self.recorder = None
        self.stage = Stage.IDLE

    @property
    def busy(self) -> bool:
        return self.stage is Stage.STAGE2

    @property
    def outcome(self):
        return self.recorder.outcome if self.recorder else None

    def start(self, goal, t, x, ee_tolerance=None, *, waypoints=(), place_only=False, leg_gains=()):
        self.goal, self.t0 = goal, t
        self.recorder = Recorder("pd", (x[0], x[1]), goal, {})
        self.stage = Stage.STAGE2
        self.recorder.enter("STAGE2", t, True)
        return self.outcome

    def update(self, t, x):
        if not self.busy:
            return 0.0
        e = self.goal[0] - x[0]
        if x[2] == 0.0 and t > self.t0 + 0.1:  # stuck: exactly still
            self.stage = Stage.DONE
            self.recorder.enter("DONE", t, False)
            self.recorder.end(t, "success", final_error=(e, self.goal[1] - x[1], 0.0))
            return 0.0
        tau = self.kp * e - self.kd * x[2]
        self.recorder.torque(tau)
        return tau

    def abort(self, t, reason, kind=FaultKind.ABORTED):
        self.stage = Stage.FAULT
        self.recorder.end(t, "fault", reason, kind)

    def set_measured_rate(self, rate_hz):
        self.recorder.control_rate(rate_hz)

    def set_plant_truth(self, link2_slipped):
        self.recorder.plant_slip(link2_slipped)


class FrictionlessPoint:
    """A plant of our own (no stick-slip, no breakaway count): link 1 as a frictionless inertia."""

    def __init__(self) -> None:
        self.t, self._x = 0.0, [0.0, 0.5, 0.0, 0.0]

    @property
    def x(self):
        return tuple(self._x)

    def step(self, tau, dt):
        self._x[0] += self._x[2] * dt + 0.5 * tau * dt * dt
        self._x[2] += tau * dt
        self.t += dt
        return self.x


def test_the_exact_plant_and_the_two_stage_controller_meet_the_protocols(paper_arm):
    assert isinstance(StickSlipPlant(paper_arm), Plant)
    assert isinstance(TwoStageController(paper_arm), Controller)
    assert isinstance(LinkOnePD(), Controller) and isinstance(FrictionlessPoint(), Plant)


def test_rollout_runs_a_baseline_controller_on_the_exact_plant_and_ours_on_another_plant(paper_arm):
    pd = LinkOnePD()
    pred = rollout(StickSlipPlant(paper_arm, (0.0, 0.8)), pd, (0.5, 0.8), 250.0, t_max=30.0)
    assert pred.outcome.outcome == "success"
    # A PD against Coulomb friction sticks inside its dead zone |e| <= F1 / kp, and not at the goal.
    e = 0.5 - pred.trajectory.x[-1, 0]
    assert 0.0 < abs(e) <= paper_arm.F1 / pd.kp
    # It pays no attention to the elbow: its first 2 N m drag link 2 along. It detects nothing; the plant knows.
    assert pred.outcome.plant_link2_slipped is True and not pred.outcome.link2_slipped
    assert abs(pred.trajectory.x[-1, 1] - 0.8) > 1e-3
    other = rollout(FrictionlessPoint(), TwoStageController(paper_arm), (0.2, 0.5), 250.0, t_max=5.0)
    assert other.outcome.plant_link2_slipped is None  # no simulator truth to report


@pytest.mark.parametrize("case, kind", [
    (dict(start=(0.0, 0.8), goal=(1.5, 0.8), plant=dict(F2=0.08)), FaultKind.LINK2_SLIPPED),
    (dict(start=(-1.3, -1.12), goal=(-1.12, 0.46)), FaultKind.BRAKING_INFEASIBLE),
    (dict(start=(0.0, 0.8), goal=(1.5, 0.8), settings=dict(effort_limit=0.3)), FaultKind.EFFORT_LIMIT),
    (dict(start=(0.0, 0.8), goal=(1.5, 0.8), plant=dict(F1=0.4)), FaultKind.FINAL_ERROR),
    (dict(start=PAPER_START, goal=PAPER_GOAL, settings=dict(stage1a_timeout=1.0)), FaultKind.STAGE1A_TIMEOUT),
    (dict(start=PAPER_START, goal=PAPER_GOAL, settings=dict(stage1b_timeout=0.5)), FaultKind.STAGE1B_TIMEOUT),
])
def test_every_fault_has_a_kind_a_reason_and_a_closed_record(paper_arm, case, kind):
    s = ControllerSettings(**case.get("settings", {}))
    plant = paper_arm.replace(**case["plant"]) if "plant" in case else None
    pred = predict(case["start"], case["goal"], paper_arm, s, rate_hz=250.0, plant_arm=plant)
    o = pred.outcome
    assert o.outcome == "fault" and o.fault_kind is kind, (o.fault_kind, o.reason)
    assert o.to_dict()["fault_kind"] == kind.value
    assert isinstance(o.reason, str) and len(o.reason) > 10
    # Every stage span is closed, in order, and the move's time is theirs.
    assert all(sp.t_end is not None and sp.t_end >= sp.t_start for sp in o.stages)
    assert all(a.t_end == b.t_start for a, b in zip(o.stages[:-1], o.stages[1:], strict=True))
    assert o.maneuver_time == pytest.approx(o.stages[-1].t_end - o.stages[0].t_start, abs=1e-12)
    assert pred.trajectory.t[-1] == pytest.approx(o.stages[-1].t_end, abs=1e-12)
    if kind is FaultKind.FINAL_ERROR:
        q1, q2 = pred.trajectory.x[-1, :2]
        assert o.final_error[:2] == pytest.approx((q1 - case["goal"][0], q2 - case["goal"][1]), abs=1e-12)
        assert max(abs(e) for e in o.final_error[:2]) > s.final_tolerance


def test_the_braking_infeasible_reason_gives_the_closed_form_numbers(paper_arm):
    """The reason explains the fault in numbers: c3 |sin q2d| dq1^2 at the speed it faulted at, against F2 - c."""
    import re as re_

    from underact2r_ros.core.model import centripetal

    s = ControllerSettings()
    pred = predict((-1.3, -1.12), (-1.12, 0.46), paper_arm, s, rate_hz=250.0)
    o = pred.outcome
    nums = [float(v) for v in re_.findall(r"= (-?[0-9.]+(?:e-?[0-9]+)?)", o.reason)]
    push, bound, dq1 = nums
    q2_hold = pred.trajectory.x[-1, 1]
    assert dq1 == pytest.approx(pred.trajectory.x[-1, 2], rel=1e-3)
    assert push == pytest.approx(abs(centripetal(paper_arm, q2_hold)) * dq1 * dq1, rel=1e-3)
    assert bound == pytest.approx(paper_arm.F2 - s.margin, rel=1e-3) and push >= bound


def test_abort_and_non_finite_states_have_kinds(paper_arm):
    c = TwoStageController(paper_arm)
    c.start(PAPER_GOAL, 0.0, (*PAPER_START, 0.0, 0.0))
    c.update(0.0, (math.nan, 0.0, 0.0, 0.0))
    assert c.outcome.fault_kind is FaultKind.NOT_FINITE
    c.start(PAPER_GOAL, 1.0, (*PAPER_START, 0.0, 0.0))
    c.abort(1.5, "state watchdog")
    assert c.outcome.fault_kind is FaultKind.ABORTED and c.outcome.maneuver_time == 0.5
    ok = predict(PAPER_START, PAPER_GOAL, paper_arm, ControllerSettings(), rate_hz=250.0).outcome
    assert ok.fault_kind is None


def test_only_the_recorder_writes_an_outcome():
    assigns = re.compile(r"\b(?:o|outcome|\.outcome)\.[a-z_0-9]+\s*(?:\+|-)?=(?!=)")
    offenders = []
    for f in (ROOT / "underact2r_ros").glob("*.py"):
        if f.name == "outcome.py":
            continue
        offenders += [f"{f.name}:{k + 1}" for k, line in enumerate(f.read_text().splitlines()) if assigns.search(line)]
    assert offenders == []


# ---------------------------------------------------------------- from the mutation run's survivors
def _spow(x, p):
    return math.copysign(abs(x) ** p, x) if x else 0.0


@pytest.mark.parametrize("e, de", [(0.3, -0.2), (-1.1, 0.7), (0.05, 0.0), (0.0, -0.4)])
@pytest.mark.parametrize("gain", [1.0, 2.5])
def test_the_laws_are_the_printed_formulas_time_scaled_by_gain(e, de, gain):
    from underact2r_ros.control import laws

    # SPEC §3, written out here: the paper's S and v, and Bhat-Bernstein's phi and v (a = 1/3).
    w = de / gain
    S = e + 0.6 * _spow(w, 5 / 3)
    paper = gain**2 * (-_spow(w, 1 / 3) - _spow(S, 1 / 3))
    a = 1 / 3
    phi = e + _spow(w, 2 - a) / (2 - a)
    bb = gain**2 * (-_spow(w, a) - _spow(phi, a / (2 - a)))
    assert laws.finite_time_v2("paper", e, de, gain=gain) == pytest.approx(paper, rel=1e-12, abs=1e-15)
    assert laws.finite_time_v2("bhat_bernstein", e, de, a, gain) == pytest.approx(bb, rel=1e-12, abs=1e-15)


def test_gain_runs_the_paper_law_that_many_times_faster():
    from underact2r_ros.control import laws

    def run(gain, t_end, h=1e-4):
        e, de = 0.4, 0.0
        for _ in range(round(t_end / h)):
            v = laws.finite_time_v2("paper", e, de, gain=gain)
            e, de = e + h * de + 0.5 * h * h * v, de + h * v
        return e
    assert run(2.0, 1.0) == pytest.approx(run(1.0, 2.0), abs=2e-4)


def test_start_refuses_a_goal_that_is_not_finite_and_records_the_start(paper_arm):
    c = TwoStageController(paper_arm)
    for goal in ((math.nan, 0.5), (0.5, math.inf)):
        with pytest.raises(ValueError, match="finite"):
            c.start(goal, 0.0, (0.1, 0.2, 0.0, 0.0))
    o = c.start((1.0, 0.5), 0.0, (0.1, 0.2, 0.0, 0.0))
    assert o.start == (0.1, 0.2) and o.goal == (1.0, 0.5)


@pytest.mark.parametrize("t0", [0.0, 1000.0])
def test_stage_timeouts_count_from_the_stage_start_whatever_the_clock(paper_arm, t0):
    c = TwoStageController(paper_arm, ControllerSettings(stage1a_timeout=1.0))
    plant = StickSlipPlant(paper_arm, PAPER_START, t0=t0)
    pred = rollout(plant, c, PAPER_GOAL, 250.0)
    o = pred.outcome
    assert o.fault_kind is FaultKind.STAGE1A_TIMEOUT
    assert o.stages[0].t_start == t0 and 1.0 < o.maneuver_time <= 1.0 + 2 / 250.0


def test_the_end_effector_tolerance_is_enforced_and_success_has_no_reason(paper_arm):
    from underact2r_ros.core.model import forward_kinematics

    goal = (1.0, 0.8)
    c = TwoStageController(paper_arm, ControllerSettings(law="bhat_bernstein"))
    plant = StickSlipPlant(paper_arm, (0.6, 0.8))
    c.start(goal, 0.0, plant.x, ee_tolerance=1e-9)
    t = 0.0
    while c.busy:
        plant.step(c.update(t, plant.x), 4e-3)
        t += 4e-3
    o = c.outcome
    assert o.fault_kind is FaultKind.END_EFFECTOR_ERROR and "end-effector" in o.reason
    reached = forward_kinematics(paper_arm, *plant.x[:2])
    assert o.final_error[2] == pytest.approx(math.dist(reached, forward_kinematics(paper_arm, *goal)), abs=1e-12)
    ok = predict((0.6, 0.8), goal, paper_arm, ControllerSettings(law="bhat_bernstein"), rate_hz=250.0).outcome
    assert ok.outcome == "success" and ok.reason == "" and ok.fault_kind is None


def test_the_recorded_alpha_is_the_papers_closed_form(paper_arm):
    from underact2r_ros.core.model import centripetal, mass_matrix, wrap_angle

    s = ControllerSettings()
    o = predict(PAPER_START, PAPER_GOAL, paper_arm, s, rate_hz=1000.0).outcome
    dist = wrap_angle(PAPER_GOAL[0] - o.q10)
    q2 = PAPER_GOAL[1]
    _, m12, _ = mass_matrix(paper_arm, q2)
    alpha = math.copysign((paper_arm.F2 - s.margin) / (m12 + abs(dist * centripetal(paper_arm, q2))), dist)
    assert o.alpha == pytest.approx(alpha, rel=1e-3)  # q2 rests within q2_tolerance of q2d
    assert o.stage2_time == pytest.approx(2 * math.sqrt(dist / alpha), rel=1e-3)


def test_a_cancel_records_where_the_arm_stopped(paper_arm):
    c = TwoStageController(paper_arm)
    c.start(PAPER_GOAL, 0.0, (*PAPER_START, 0.0, 0.0))
    c.cancel(0.0)
    c.update(0.004, (*PAPER_START, 0.0, 0.0))
    o = c.outcome
    assert o.outcome == "cancelled" and o.final_error[:2] == pytest.approx(
        (PAPER_START[0] - PAPER_GOAL[0], PAPER_START[1] - PAPER_GOAL[1]), abs=1e-12)
