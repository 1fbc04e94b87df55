"""Letting link 2 go on purpose (``max_releases``): where the Stage-1b brake turns infeasible (what already pushes on
link 2 uses up F2 - c, so stopping link 1 drags it whatever the brake does), the controller stops link 1 with link 2
released (RECOVER) and places the leg again from Stage 1a, instead of a fault that leaves link 1 coasting at zero
torque. Judged by the exact plant's truth: the breakaway it counts happens while link 2 is released, never while it
is held, and the move ends on the goal. A plan never counts on a release."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control import laws
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import joint1_torque, mass_matrix
from underact2r_ros.core.outcome import FaultKind
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.rollout import rollout

ROOT = Path(__file__).resolve().parent.parent
_, CFG = load_params_file([str(ROOT / "config" / f) for f in ("params.yaml", "recommended.yaml")])
ARM, SETTINGS = CFG.arm, CFG.settings
RATE = 250.0
# Pair 1 of random_pair(default_rng(20061)) on the level textbook arm: the direct maneuver leaves Stage 1a with
# link 1 too fast to brake inside the cone.
START, GOAL = (-1.834648857324212, 0.1436171619053055), (-0.5570953025843548, -0.8974530455588563)


def direct(max_releases):
    plant = make_arm(ARM, START, max_substep=1.0 / RATE)
    pred = rollout(plant, TwoStageController(ARM, replace(SETTINGS, max_releases=max_releases)), GOAL, RATE)
    return pred, plant


def test_without_releases_the_infeasible_brake_faults_as_it_did():
    pred, _ = direct(0)
    o = pred.outcome
    assert o.fault_kind is FaultKind.BRAKING_INFEASIBLE and o.releases == 0
    assert "RECOVER" not in [s.name for s in o.stages]


def test_a_released_link_2_is_placed_again_and_the_move_ends_on_the_goal_with_no_held_breakaway():
    pred, plant = direct(1)
    o, traj = pred.outcome, pred.trajectory
    assert o.outcome == "success" and o.releases == 1
    assert o.plant_link2_slipped is False  # the plant's own count while held (Stages 1b and 2)
    assert not o.link2_slipped              # let go on purpose: no slip seen where it was held
    assert plant.breakaways[1] >= 2         # Stage 1a's start, and the release itself: the truth slid
    names = [s.name for s in o.stages]
    first_1b = names.index("STAGE1B")
    assert names[first_1b + 1: first_1b + 3] == ["RECOVER", "STAGE1A"]
    span = o.stages[first_1b + 1]
    t, x = traj.t, traj.x
    inside = (t >= span.t_start) & (t < span.t_end)
    # Link 2 does slide while released, and link 1 comes to rest without turning back.
    assert np.ptp(x[inside, 1]) > 1e-3
    dq1 = x[inside, 2]
    sign = math.copysign(1.0, dq1[0])
    assert np.all(sign * dq1 >= -1e-9)
    assert abs(dq1[-1]) < 0.05 * abs(dq1[0])
    q1, q2 = plant.x[0], plant.x[1]
    assert abs(math.remainder(q1 - GOAL[0], 2 * math.pi)) <= SETTINGS.final_tolerance
    assert abs(q2 - GOAL[1]) <= SETTINGS.final_tolerance


@pytest.mark.parametrize("dq1", [0.8, -0.6])
def test_the_released_brake_decelerates_link_1_at_the_cone_rate_as_if_nothing_pushed_on_link_2(dq1):
    # Closed form: outside the band, the torque whose held-link-2 inverse dynamics give q̈1 = −sign(q̇1)(F2 − c)/m12,
    # whatever the centripetal push; the ordinary brake puts that push into the bound.
    q2d, margin = 2.6, SETTINGS.margin
    m12 = mass_matrix(ARM, q2d)[1]
    lim = ARM.F2 - margin
    free = laws.brake_torque(ARM, q2d, dq1, margin, SETTINGS.deadband, free=True)
    sg = math.copysign(1.0, dq1)
    assert free == pytest.approx(joint1_torque(ARM, q2d, dq1, 0.0, -sg * lim / m12, 0.0, sg), abs=1e-12)
    held = laws.brake_torque(ARM, q2d, dq1, margin, SETTINGS.deadband)
    push = laws.held_push(ARM, q2d, dq1, None)
    assert held == pytest.approx(joint1_torque(ARM, q2d, dq1, 0.0, -(sg * lim + push) / m12, 0.0, sg), abs=1e-12)
    assert held != pytest.approx(free)


def test_a_plan_never_counts_on_a_release():
    plans = [plan_joint_goal(GOAL, PlanRequest(START, ARM, replace(SETTINGS, max_releases=k), RATE,
                                               budget=math.inf)) for k in (0, 2)]
    assert plans[0].waypoints == plans[1].waypoints and plans[0].gains == plans[1].gains
    assert plans[1].prediction.outcome.releases == 0
    assert plans[0].prediction.outcome.maneuver_time == plans[1].prediction.outcome.maneuver_time


def test_a_held_stop_that_will_not_end_in_time_is_released_where_it_would_have_faulted():
    # The paper's scenario with its 3.55 s Stage 1b given 1/1.7 of that: not on course to rest within stop_grace.
    from underact2r_ros.control.settings import ControllerSettings
    from underact2r_ros.core.model import ArmParams
    from underact2r_ros.planning.rollout import predict

    arm, s0 = ArmParams(), ControllerSettings()
    start, goal = (math.pi / 5, math.pi / 4), (math.pi, math.pi / 6)
    free = predict(start, goal, arm, replace(s0, stage1b_timeout=1e3), RATE).outcome
    span = next(s for s in free.stages if s.name == "STAGE1B")
    short = replace(s0, stage1b_timeout=(span.t_end - span.t_start) / 1.7)
    cut = predict(start, goal, arm, short, RATE).outcome
    assert cut.fault_kind is FaultKind.STAGE1B_TIMEOUT and cut.releases == 0
    pred = predict(start, goal, arm, replace(short, max_releases=1), RATE)
    o = pred.outcome
    assert o.outcome == "success" and o.releases == 1 and o.plant_link2_slipped is False and not o.link2_slipped
    names = [s.name for s in o.stages]
    assert names[:3] == ["STAGE1A", "STAGE1B", "RECOVER"]
    assert o.stages[2].t_start == pytest.approx(o.stages[0].t_start + cut.maneuver_time, abs=1e-9)
    assert max(abs(e) for e in o.final_error[:2]) <= s0.final_tolerance


def test_the_node_logic_shows_a_release_on_its_status_while_the_move_runs():
    # Goal 73 of the seeded pairs on a base tilted 0.25° that the controller (level belief) does not know: its first
    # Stage 1b begins too fast to brake with the arm's gravity on link 2 (RESULTS §4s).
    from underact2r_ros.config.nodes import controller_config
    from underact2r_ros.core.plant import StickSlipPlant
    from underact2r_ros.node_logic.status import Phase, format_status
    from underact2r_ros.node_logic.supervisor import MoveSupervisor
    from underact2r_ros.node_logic.vetting import vet

    keys = ("law", "gain", "margin", "settle_timeout", "max_recoveries", "max_releases", "stage2_profile",
            "feedforward", "stage2_tracking", "tracking_reserve", "stop_stiction")
    cfg = controller_config({**{k: getattr(SETTINGS, k) for k in keys}, "plan_budget": 60.0})
    start, goal = (-2.76386537175622, -0.107333037056464), (-1.44336459878521, -1.61965396143929)
    plant = StickSlipPlant(ARM.with_tilt(0.0043633, 0.0, 2.0, 1.05), start, max_substep=1.0 / RATE)
    now = [0.0]
    sup = MoveSupervisor(cfg, clock=lambda: now[0])
    sup.on_state(0.0, plant.x)
    job = sup.begin("joints", *goal)
    sup.complete(job, vet(job))
    h, shown = 1.0 / RATE, set()
    t = h
    tau = sup.on_state(t, plant.x)
    while sup.phase is Phase.RUNNING and t < 120.0:
        shown.add(format_status(sup.snapshot())[2].get("releases"))
        plant.step(tau, h)
        t += h
        now[0] = t
        tau = sup.on_state(t, plant.x)
    assert "1" in shown and "0" in shown  # counted live, from the first state of the move
    o = sup.ctrl.outcome
    assert o is not None and o.releases >= 1


def test_a_release_whose_own_stop_does_not_end_faults_with_the_mechanism_it_stood_in_for():
    # The paper's Stage 1b given 1/2.5 of its 3.55 s: released at the limit, and the free brake, no faster there
    # (nothing else pushes on link 2), does not rest within the same limit either.
    from underact2r_ros.control.settings import ControllerSettings
    from underact2r_ros.core.model import ArmParams
    from underact2r_ros.planning.rollout import predict

    arm, s0 = ArmParams(), ControllerSettings()
    start, goal = (math.pi / 5, math.pi / 4), (math.pi, math.pi / 6)
    free = predict(start, goal, arm, replace(s0, stage1b_timeout=1e3), RATE).outcome
    span = next(s for s in free.stages if s.name == "STAGE1B")
    short = (span.t_end - span.t_start) / 2.5
    o = predict(start, goal, arm, replace(s0, stage1b_timeout=short, max_releases=1), RATE).outcome
    assert o.releases == 1 and o.fault_kind is FaultKind.STAGE1B_TIMEOUT  # the mechanism, not "recovery timeout"
    first, _, second = o.reason.partition("; link 2 let go to stop link 1, and the arm did not rest")
    assert first == f"link 1 did not stop within stage1b_timeout={short} s, nor on course to rest within 2 x that"
    assert second.startswith(f" within stage1b_timeout={short} s")
