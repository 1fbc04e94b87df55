"""The two-stage controller on the exact plant: stages, Stage-2 cases, faults."""

import math

import numpy as np
import pytest

from helpers import PAPER_GOAL, PAPER_START
from underact2r_ros.control import laws, profiles
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.lifecycle import Stage
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams, coupling_torque, mass_matrix, mode_dynamics, wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.planning.rollout import predict, rollout


def stage_rows(pred, *names):
    return np.array([s in names for s in pred.trajectory.stage])


@pytest.mark.parametrize("law", ["paper", "bhat_bernstein"])
def test_paper_scenario_reaches_goal_with_link2_held(law, paper_arm):
    pred = predict(PAPER_START, PAPER_GOAL, paper_arm, ControllerSettings(law=law), rate_hz=1000.0)
    o, tr = pred.outcome, pred.trajectory
    assert o.outcome == "success", o.reason
    assert not o.link2_slipped
    assert max(abs(v) for v in o.final_error[:2]) <= 1e-3
    assert [s.name for s in o.stages] == ["STAGE1A", "STAGE1B", "STAGE2"]
    # Plant truth: from the first instant link 2 is at rest in Stage 1b it never moves again.
    held = stage_rows(pred, "STAGE1B", "STAGE2", "DONE")
    q2 = tr.x[held, 1]
    dq2 = tr.x[held, 3]
    first_rest = int(np.argmax(dq2 == 0.0))
    assert dq2[first_rest] == 0.0
    assert np.all(q2[first_rest:] == q2[first_rest]) and np.all(dq2[first_rest:] == 0.0)
    assert abs(q2[0] - q2[first_rest]) < 1e-4  # the coast after Stage 1a's exit is tiny
    # The coupling never exceeded F2 - c (what the controller reports, model-based).
    assert o.max_coupling_ratio <= (paper_arm.F2 - 0.01) / paper_arm.F2 + 1e-4


def test_printed_law_gives_case_2_as_in_fig3(paper_arm):
    o = predict(PAPER_START, PAPER_GOAL, paper_arm, ControllerSettings(law="paper")).outcome
    assert o.stage2_case == 2
    # Case 2: q1d < q10 (the way Stage 2 moves) and sin q2d > 0.
    assert wrap_angle(PAPER_GOAL[0] - o.q10) < 0 and math.sin(PAPER_GOAL[1]) > 0
    assert o.alpha < 0


def test_stage1a_exits_within_its_tolerances(paper_arm):
    pred = predict(PAPER_START, PAPER_GOAL, paper_arm, ControllerSettings(law="bhat_bernstein"))
    tr = pred.trajectory
    k = int(np.argmax(stage_rows(pred, "STAGE1B")))  # first Stage-1b sample
    assert abs(tr.x[k, 1] - PAPER_GOAL[1]) <= 1e-4 and abs(tr.x[k, 3]) <= 1e-3
    assert abs(tr.x[k - 1, 1] - PAPER_GOAL[1]) > 1e-4 or abs(tr.x[k - 1, 3]) > 1e-3


CASES = [
    # (q10, q1d, q2d, case)
    (0.0, 1.0, 0.8, 1),
    (1.0, 0.0, 0.8, 2),
    (0.0, 1.0, -0.8, 3),
    (1.0, 0.0, -0.8, 4),
    (0.0, -2.5, 2.5, 2),
]


@pytest.mark.parametrize("q10,q1d,q2d,case", CASES)
def test_stage2_cases_hold_link2_and_reach_goal(q10, q1d, q2d, case, paper_arm):
    s = ControllerSettings()
    prof = profiles.plan_paper(paper_arm, wrap_angle(q1d - q10), q2d, s.margin)
    assert prof.case == case
    # Closed-form check of the unified alpha: the bound binds in one half at peak speed, holds in both.
    _, m12, _ = mass_matrix(paper_arm, q2d)
    w2 = prof.alpha * prof.s
    lim = paper_arm.F2 - s.margin
    first = m12 * prof.alpha + paper_arm.c3 * math.sin(q2d) * w2
    second = -m12 * prof.alpha + paper_arm.c3 * math.sin(q2d) * w2
    assert max(abs(first), abs(second)) == pytest.approx(lim, rel=1e-12)
    # Start already at (q10, q2d) at rest: Stage 1 ends at once and Stage 2 runs.
    pred = predict((q10, q2d), (q1d, q2d), paper_arm, s)
    o = pred.outcome
    assert o.outcome == "success", o.reason
    assert o.stage2_case == case
    assert abs(o.final_error[0]) < 1e-3
    assert np.all(pred.trajectory.x[:, 1] == q2d)  # link 2 exactly still throughout


def test_stage2_with_sin_q2d_zero(paper_arm):
    prof = profiles.plan_paper(paper_arm, 1.2, 0.0, 0.01)
    assert prof.alpha == pytest.approx((paper_arm.F2 - 0.01) / (paper_arm.c2 + paper_arm.c3))
    o = predict((0.0, 0.0), (1.2, 0.0), paper_arm, ControllerSettings()).outcome
    assert o.outcome == "success" and o.stage2_case == 1
    assert abs(o.final_error[0]) < 1e-3


def test_zero_distance_needs_no_stage2(paper_arm):
    prof = profiles.plan_paper(paper_arm, 0.0, 0.5, 0.01)
    assert prof.alpha == 0.0 and prof.T == 0.0 and prof.torque(paper_arm, 0.1) == 0.0
    pred = predict((0.3, 0.5), (0.3, 0.5), paper_arm, ControllerSettings())
    o = pred.outcome
    assert o.outcome == "success" and o.stage2_case is None
    assert np.all(pred.trajectory.tau == 0.0)
    assert o.final_error == (0.0, 0.0, 0.0)


def test_infeasible_braking_is_detected_not_reported_as_success(paper_arm):
    # Link 1 spinning at 1 rad/s with sin(q2d) < 0: the centripetal push alone,
    # c3 |sin q2d| dq1² = 0.31 N m, is above F2 - c.
    q2d = -math.pi / 2
    assert not laws.brake_feasible(paper_arm, q2d, 1.0, 0.01)
    assert laws.brake_feasible(paper_arm, q2d, -1.0, 0.01)
    pred = predict((0.0, q2d), (2.0, q2d), paper_arm, ControllerSettings(), start_velocity=(1.0, 0.0))
    o = pred.outcome
    assert o.outcome == "fault"
    assert "braking infeasible" in o.reason
    assert pred.trajectory.tau[-1] == 0.0


def test_slip_from_overestimated_F2_ends_in_fault(paper_arm):
    # The plant's F2 is 20% below the controller's belief: Stage 2's coupling F2 - c exceeds it.
    plant_arm = paper_arm.replace(F2=0.8 * paper_arm.F2)
    pred = predict((0.0, 0.8), (1.5, 0.8), paper_arm, ControllerSettings(), plant_arm=plant_arm)
    o = pred.outcome
    assert o.link2_slipped
    assert o.outcome == "fault" and "slipped" in o.reason
    assert pred.trajectory.stage[-1] == "FAULT"


def test_stage2_torque_above_limit_is_a_fault(paper_arm):
    o = predict((0.0, 0.8), (1.5, 0.8), paper_arm, ControllerSettings(effort_limit=0.3)).outcome
    assert o.outcome == "fault" and "effort_limit" in o.reason


def test_abort_gives_zero_torque(paper_arm):
    ctrl = TwoStageController(paper_arm, ControllerSettings())
    plant = StickSlipPlant(paper_arm, PAPER_START)
    ctrl.start(PAPER_GOAL, 0.0, plant.x)
    assert ctrl.update(0.0, plant.x) != 0.0
    ctrl.abort(0.001, "state watchdog")
    assert ctrl.stage is Stage.FAULT and ctrl.update(0.002, plant.x) == 0.0
    assert ctrl.outcome.reason == "state watchdog" and ctrl.outcome.outcome == "fault"


def _run_until(ctrl, plant, h, t, done):
    """Close the loop at period h from time t until done(t); returns (t, taus, states)."""
    taus, xs = [], []
    while not done(t):
        tau = ctrl.update(t, plant.x)
        taus.append(tau)
        xs.append(plant.x)
        plant.step(tau, h)
        t += h
    return t, taus, xs


@pytest.mark.parametrize("law", ["paper", "bhat_bernstein"])
def test_cancel_brakes_the_arm_to_rest_inside_the_friction_cone(paper_arm, law):
    """A cancel in the middle of Stage 1a (both links moving) stops the arm, it does not let it coast."""
    settings = ControllerSettings(law=law)
    ctrl = TwoStageController(paper_arm, settings)
    plant = StickSlipPlant(paper_arm, PAPER_START)
    h = 1e-3
    ctrl.start(PAPER_GOAL, 0.0, plant.x)
    t, _, _ = _run_until(ctrl, plant, h, 0.0, lambda t: t >= 1.0)
    assert ctrl.stage is Stage.STAGE1A and abs(plant.x[2]) > 0.1  # link 1 is moving
    x_cancel = plant.x
    coast = StickSlipPlant(paper_arm, x_cancel[:2], x_cancel[2:])  # the same arm, left at zero torque
    while coast.x[2] != 0.0 or coast.x[3] != 0.0:
        coast.step(0.0, h)
    ctrl.cancel(t, "cancelled on request")
    assert ctrl.stage is Stage.STOPPING and ctrl.busy
    t_cancel = t
    t, taus, xs = _run_until(ctrl, plant, h, t, lambda t: not ctrl.busy)
    o = ctrl.outcome
    assert ctrl.stage is Stage.CANCELLED and o.outcome == "cancelled" and o.reason == "cancelled on request"
    assert plant.x[2] == 0.0 and plant.x[3] == 0.0  # both joints stuck: exactly still
    assert ctrl.update(t, plant.x) == 0.0
    # Once link 2 sticks during the stop it stays stuck: the brake keeps the coupling below F2.
    k = next(k for k in range(len(xs)) if all(y[3] == 0.0 for y in xs[k:]))
    assert all(y[1] == xs[k][1] for y in xs[k:])
    # From then on link 1 decelerates at least at (F2 - c)/m12 (sin q2 dq1 >= 0 here, so the
    # centripetal term only adds), then coasts out of the dead band on its own friction F1.
    _, m12, _ = mass_matrix(paper_arm, xs[k][1])
    m11 = mass_matrix(paper_arm, xs[k][1])[0]
    assert math.sin(xs[k][1]) * xs[k][2] >= 0.0
    bound = abs(xs[k][2]) * m12 / (paper_arm.F2 - settings.margin) + settings.deadband * m11 / paper_arm.F1
    assert (t - t_cancel) - k * h <= bound + 2 * h
    # Zero torque instead would have dragged the elbow farther.
    assert abs(coast.x[1] - x_cancel[1]) > 2 * abs(plant.x[1] - x_cancel[1])
    assert o.maneuver_time == pytest.approx(t, abs=1.5 * h)


def test_a_cancel_where_no_brake_holds_link_2_slows_link_1_and_never_speeds_it_up(paper_arm):
    """Cancelled in Stage 1a where what pushes on link 2 besides link 1's acceleration (c3 sin q2 q̇1², against the
    motion) already fills the cone: holding link 2 would take speeding link 1 up, and that push grows with q̇1², so
    the held brake ran away to the effort limit (4.4 rad/s from 0.70). Link 1 now slows from the first period on, and
    the arm comes to rest: link 2 slides (no torque could keep it) and stops on its friction."""
    settings = ControllerSettings(law="bhat_bernstein")
    start, goal = (-0.39388612394609357, 2.2508058319151143), (2.564263286468031, -1.3895463186383938)
    ctrl = TwoStageController(paper_arm, settings)
    plant = StickSlipPlant(paper_arm, start)
    h = 1.0 / 250.0
    lim = paper_arm.F2 - settings.margin

    def unbrakable(t: float) -> bool:
        q1, q2, dq1, _ = plant.x
        push = laws.held_push(paper_arm, q2, dq1, q1)
        return t >= 0.2 and dq1 * push < 0.0 and abs(push) >= lim and abs(dq1) > 0.1

    ctrl.start(goal, 0.0, plant.x)
    t, _, _ = _run_until(ctrl, plant, h, 0.0, lambda t: unbrakable(t) or t > 5.0)
    assert ctrl.stage is Stage.STAGE1A and unbrakable(t)
    assert not laws.brake_feasible(paper_arm, plant.x[1], plant.x[2], settings.margin, q1=plant.x[0])
    speed = abs(plant.x[2])
    ctrl.cancel(t, "cancelled on request")
    t_cancel = t
    t, taus, xs = _run_until(ctrl, plant, h, t, lambda t: not ctrl.busy or t > t_cancel + 30.0)
    assert ctrl.stage is Stage.CANCELLED and plant.x[2] == 0.0 and plant.x[3] == 0.0
    speeds = [abs(y[2]) for y in xs]
    assert max(speeds) <= speed and all(b <= a for a, b in zip(speeds[:-1], speeds[1:], strict=True))  # never faster
    assert max(abs(u) for u in taus) < settings.effort_limit
    # Outside the dead band at least the free brake's deceleration (F2 - c)/m12, m12 <= c2 + c3: link 1 reaches the
    # band no later than that stop would.
    k = next(k for k, v in enumerate(speeds) if v <= settings.deadband)
    assert k * h <= speed * (paper_arm.c2 + paper_arm.c3) / lim + 2 * h


def test_cancel_while_stopping_keeps_stopping(paper_arm):
    ctrl = TwoStageController(paper_arm, ControllerSettings())
    ctrl.start(PAPER_GOAL, 0.0, (*PAPER_START, 0.0, 0.0))
    ctrl.cancel(0.0, "first")
    ctrl.cancel(0.0, "second")
    assert ctrl.stage is Stage.STOPPING
    ctrl.update(0.001, (*PAPER_START, 0.0, 0.0))
    assert ctrl.stage is Stage.CANCELLED and ctrl.outcome.reason == "first"


def test_controller_refuses_non_finite_measurements(paper_arm):
    ctrl = TwoStageController(paper_arm, ControllerSettings())
    ctrl.start(PAPER_GOAL, 0.0, (*PAPER_START, 0.0, 0.0))
    assert ctrl.update(0.0, (float("nan"), 0.0, 0.0, 0.0)) == 0.0
    assert ctrl.stage is Stage.FAULT and "not finite" in ctrl.outcome.reason


def test_rollout_with_sensor_hook_sees_noisy_state(paper_arm):
    rng = np.random.default_rng(1)
    plant = StickSlipPlant(paper_arm, PAPER_START)
    ctrl = TwoStageController(paper_arm, ControllerSettings(law="bhat_bernstein"))
    seen = []

    def observe(t, x):
        y = tuple(v + rng.normal(0, 1e-5) for v in x)
        seen.append(y)
        return y

    pred = rollout(plant, ctrl, PAPER_GOAL, 250.0, observe=observe)
    # The hook sees the start and then every sample, once; the trajectory keeps the true states.
    assert len(seen) == len(pred.trajectory.t) + 1
    noise = np.array(seen[1:]) - pred.trajectory.x
    assert 0.5e-5 < noise.std() < 2e-5


@pytest.mark.parametrize("law", ["paper", "bhat_bernstein"])
def test_finite_time_laws_drive_a_double_integrator_to_zero(law):
    # Continuous-time check of the Stage-1a laws on e'' = v(e, e').
    e, de, h = 0.4, 0.0, 1e-4
    for _ in range(int(20 / h)):
        v = laws.finite_time_v2(law, e, de)
        de += h * v
        e += h * de
    assert abs(e) < 1e-3 and abs(de) < 1e-2


def test_bhat_bernstein_gain_is_a_time_scale():
    def settle(gain):
        e, de, h, t = 0.3, 0.0, 1e-5, 0.0
        while abs(e) > 1e-4 or abs(de) > 1e-4:
            de += h * laws.finite_time_v2("bhat_bernstein", e, de, gain=gain)
            e += h * de
            t += h
        return t

    assert settle(2.0) == pytest.approx(settle(1.0) / 2.0, rel=0.02)


def test_pfl_torque_makes_link2_accelerate_at_v2(paper_arm):
    # Under the matched model, with link 2 sliding, the PFL torque gives q̈2 = v2 exactly.
    q2, dq1, dq2, v2 = 0.7, 0.4, 0.2, -0.3
    tau, ddq1 = laws.pfl_torque(paper_arm, q2, dq1, dq2, v2)
    a1, a2, _, _ = mode_dynamics(paper_arm, [0.0, q2, dq1, dq2], tau, (1, 1))  # what the plant integrates
    assert a2 == pytest.approx(v2, abs=1e-12) and a1 == pytest.approx(ddq1, abs=1e-12)


def test_brake_torque_puts_coupling_at_the_margin(paper_arm):
    q2d, c = 0.5, 0.01
    for dq1 in (0.8, -0.8):
        tau = laws.brake_torque(paper_arm, q2d, dq1, c, 0.01)
        m11 = mass_matrix(paper_arm, q2d)[0]
        ddq1 = (tau - math.copysign(paper_arm.F1, dq1) - paper_arm.b1 * dq1) / m11
        coupling = coupling_torque(paper_arm, q2d, dq1, ddq1)
        assert coupling == pytest.approx(-math.copysign(paper_arm.F2 - c, dq1), abs=1e-12)
        assert ddq1 * dq1 < 0  # decelerating
    assert laws.brake_torque(paper_arm, q2d, 0.005, c, 0.01) == 0.0


def test_unknown_law_is_refused():
    with pytest.raises(ValueError, match="law must be one of"):
        laws.finite_time_v2("pid", 0.1, 0.0)


def test_margin_must_be_below_F2(paper_arm):
    with pytest.raises(ValueError, match="margin"):
        TwoStageController(paper_arm, ControllerSettings(margin=0.2))


def test_model_mismatch_in_c1_changes_final_error_but_link2_held():
    nominal = ArmParams()
    plant_arm = nominal.replace(c1=nominal.c1 * 1.05)
    o = predict((0.0, 0.8), (1.0, 0.8), nominal, ControllerSettings(), plant_arm=plant_arm).outcome
    assert not o.link2_slipped
    assert o.final_error is not None and abs(o.final_error[0]) > 1e-4  # open-loop Stage 2 shows model error


def test_rollout_delay_shifts_the_torque_in_time(paper_arm):
    # Open loop with a delay of 2.5 periods equals the undelayed plant fed the shifted torque.
    from underact2r_ros.core.plant import StickSlipPlant

    h = 1e-3
    ctrl = TwoStageController(paper_arm, ControllerSettings())
    pred = rollout(StickSlipPlant(paper_arm, (0.0, 0.8)), ctrl, (1.0, 0.8), 1000.0, delay=2.5e-3,
                   t_max=1.0)
    taus = pred.trajectory.tau
    ref = StickSlipPlant(paper_arm, (0.0, 0.8))
    for k in range(200):
        ref.step(taus[k - 3] if k >= 3 else 0.0, 0.5 * h)
        ref.step(taus[k - 2] if k >= 2 else 0.0, 0.5 * h)
    assert np.allclose(ref.x, pred.trajectory.x[200], atol=1e-12)


def test_stage2_never_starts_while_link1_creeps_against_the_move(paper_arm):
    """The cross-check's example: Stage 1b ended with link 1 creeping backwards (within rest_velocity),
    the feed-forward assumed friction against the move, and the coupling hit 2 F2 for a moment."""
    s = ControllerSettings(law="bhat_bernstein")
    pred = predict((1.50819, 2.72418), (-3.13388, 0.90026), paper_arm, s, rate_hz=1000.0)
    o = pred.outcome
    assert o.outcome == "success" and not o.link2_slipped and o.plant_link2_slipped is False
    # Inside the friction cone (it was 2.0 before the fix); the zero-order hold adds ~5e-5 to the planned
    # (F2 - c)/F2 = 0.914, well inside the margin c.
    assert o.max_coupling_ratio < (paper_arm.F2 - 0.5 * s.margin) / paper_arm.F2
    traj = pred.trajectory
    k = next(i for i, st in enumerate(traj.stage) if st == "STAGE2")
    dist = wrap_angle(-3.13388 - traj.x[k, 0])
    assert traj.x[k, 2] * dist >= 0.0  # at the entry link 1 is still or already moving the right way


def test_the_plant_reports_a_true_slip_beside_the_controllers_detection(paper_arm):
    pred = predict((0.0, 0.8), (1.5, 0.8), paper_arm, ControllerSettings(), plant_arm=paper_arm.replace(F2=0.08))
    assert pred.outcome.link2_slipped and pred.outcome.plant_link2_slipped
    ok = predict((0.0, 0.8), (1.5, 0.8), paper_arm, ControllerSettings())
    assert ok.outcome.plant_link2_slipped is False
