"""A planned move on a tilted arm nobody identified: once the observer knows the tilt, link 1 is brought to rest and
the rest of the move is planned again on the revised belief (``disturbance_replan``, control/revision.py). Judged by
the exact plant's truth: the tilt the belief took against the closed form of the arm's gravity, both links at rest
where the plan was made again, and no breakaway of a held link 2."""

import math
from dataclasses import replace

import pytest

from helpers import unknown_tilt_arm
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.revision import REVISION_SPREAD
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.outcome import FaultKind
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal, replanner
from underact2r_ros.planning.rollout import rollout

TILT, MOMENTS = math.radians(0.5), (2.0, 1.05)  # kg m: m1 r1 + m2 l1 and m2 r2
CFG, ARM = unknown_tilt_arm(TILT, MOMENTS)
BELIEF, SETTINGS = CFG.arm, CFG.settings
# Goal 14 of the 100 seeded pairs (RESULTS §4n): its plan for a level arm faults "braking infeasible" on this arm.
START, GOAL = (-0.920392067970674, -1.02167804243), (1.6183761984093, -1.28145187010598)
RATE = 250.0


def run(*, replan, settings=SETTINGS):
    request = PlanRequest(START, BELIEF, settings, RATE, budget=math.inf)
    plan = plan_joint_goal(GOAL, request)
    plant = make_arm(ARM, START, max_substep=1.0 / RATE)
    ctrl = TwoStageController(BELIEF, settings)
    again = replanner(GOAL, request) if replan is True else replan
    pred = rollout(plant, ctrl, GOAL, RATE, waypoints=plan.waypoints, leg_gains=plan.gains, replan=again)
    return pred, ctrl, plant


def test_the_plan_for_a_level_arm_fails_on_the_tilted_one_without_a_replan():
    pred, _, _ = run(replan=None, settings=replace(SETTINGS, max_releases=0))
    assert pred.outcome.fault_kind is FaultKind.BRAKING_INFEASIBLE
    assert pred.outcome.replans == 0
    # With releases (max_releases, recommended 2) the brake lets link 2 go there and places it again: not a fault.
    pred, _, plant = run(replan=None)
    o = pred.outcome
    assert o.outcome == "success" and o.releases >= 1 and o.replans == 0 and o.plant_link2_slipped is False
    assert abs(math.remainder(plant.x[0] - GOAL[0], 2 * math.pi)) <= SETTINGS.final_tolerance


def test_the_move_planned_again_on_the_tilt_it_learnt_reaches_the_goal_with_link_2_held():
    pred, ctrl, plant = run(replan=True)
    o, traj = pred.outcome, pred.trajectory
    assert o.outcome == "success" and o.replans == 1
    assert o.plant_link2_slipped is False  # the plant's own count, while held
    q1, q2 = plant.x[0], plant.x[1]
    assert abs(math.remainder(q1 - GOAL[0], 2 * math.pi)) <= SETTINGS.final_tolerance
    assert abs(q2 - GOAL[1]) <= SETTINGS.final_tolerance
    # The belief's tilt against the closed form g_i = (mass moment)·g·sin(tilt), downhill along phase 0.
    g = 9.81 * math.sin(TILT)
    assert ctrl.belief.g1 == pytest.approx(MOMENTS[0] * g, rel=0.02)
    assert ctrl.belief.g2 == pytest.approx(MOMENTS[1] * g, rel=0.02)
    assert abs(ctrl.belief.gravity_phase) < math.radians(2.0)
    # The stop came in Stage 1, and the plan was made again with both links truly at rest.
    names = [s.name for s in o.stages]
    i = names.index("STOPPING")
    assert names[i - 1] == "STAGE1A" and names[i + 1] == "STAGE1A"
    t_again = o.stages[i + 1].t_start
    k = int(round((t_again - traj.t[0]) * RATE))
    assert traj.t[k] == pytest.approx(t_again)
    assert abs(traj.x[k, 2]) < 1e-9 and abs(traj.x[k, 3]) < 1e-9
    assert len(o.legs) == 1 + len([g for g in o.legs if g.t_start >= t_again])


def test_the_revision_waits_for_the_observer_to_know_the_tilt():
    seen = []

    def again(start, belief):
        seen.append(belief)
        raise GoalRefused("no plan in this test")

    pred, ctrl, plant = run(replan=again)
    o = pred.outcome
    assert len(seen) == 1
    assert o.fault_kind is FaultKind.REPLAN_REFUSED and "refused on it: no plan in this test" in o.reason
    assert "belief revised" in o.reason
    # Refused at rest, and zero torque from then on.
    assert abs(plant.x[2]) < 1e-9 and abs(plant.x[3]) < 1e-9
    assert pred.trajectory.tau[-1] == 0.0
    assert ctrl._adapt.observer.gravity_spread() <= REVISION_SPREAD * BELIEF.F2


def test_without_disturbance_replan_a_replanner_changes_nothing():
    off = replace(SETTINGS, disturbance_replan=False)
    a, _, _ = run(replan=None, settings=off)
    b, _, _ = run(replan=True, settings=off)
    assert b.outcome.replans == 0
    assert (a.trajectory.x == b.trajectory.x).all() and a.outcome.reason == b.outcome.reason


def test_the_controller_node_plans_again_in_its_worker_while_the_arm_is_held_at_rest():
    # The node's core, as the node runs it: the revised plan is a vetting job taken off the loop; until its answer
    # comes (here, 50 periods later, as from a slow worker) the controller holds the arm at rest.
    from underact2r_ros.node_logic.status import Phase
    from underact2r_ros.node_logic.supervisor import MoveSupervisor
    from underact2r_ros.node_logic.vetting import vet

    sup = MoveSupervisor(CFG, clock=lambda: 0.0)
    plant = make_arm(ARM, START, max_substep=1.0 / RATE)
    h = 1.0 / RATE
    t = 0.0
    sup.on_state(t, plant.x)
    job = sup.begin("joints", *GOAL)
    sup.complete(job, vet(job))
    pending, waited, held = None, 0, []
    while True:
        t += h
        tau = sup.on_state(t, plant.x)
        if sup.phase is not Phase.RUNNING:
            break
        pending = pending or sup.take_replan_job()
        if pending is not None:
            held.append(plant.x)
            waited += 1
            if waited == 50:
                sup.complete_replan(pending, vet(pending))
        plant.step(tau, h)
    o = sup.ctrl.outcome
    assert sup.phase is Phase.DONE and o.replans == 1 and o.plant_link2_slipped is not True
    assert sup.take_replan_job() is None  # taken once
    assert pending is not None and pending.start[2:] == (0.0, 0.0) and pending.arm.g2 > 0.0
    assert len(held) >= 50 and max(abs(x[2]) + abs(x[3]) for x in held[:50]) < 1e-9  # held at rest meanwhile


def _observer_with(theta):
    import numpy as np

    from underact2r_ros.control.disturbance import DisturbanceObserver

    ob = DisturbanceObserver(BELIEF)
    ob.theta = np.array(theta, dtype=float)
    ob._P = np.eye(4) * 1e-8  # known well: a spread far below REVISION_SPREAD
    return ob


@pytest.mark.parametrize("theta, revised", [
    ((0.171, 0.0, 0.090, 0.0), True),      # both links pulled along one direction: a tilt
    ((0.121, 0.121, 0.064, 0.064), True),  # the same, downhill at 45°
    ((0.171, 0.0, 0.0, 0.090), False),     # the pulls 90° apart: no tilt does that
    ((0.171, 0.0, 0.0, 0.0), False),       # a pull on link 1 and none on link 2
])
def test_only_a_tilt_shaped_pull_is_planned_again_on(theta, revised):
    from underact2r_ros.control.revision import Revision
    from underact2r_ros.core.model import tilt_of

    r = Revision()
    r.start(lambda q, belief: ((), ()), True)
    g1, g2, phi = tilt_of(*theta)
    belief = BELIEF.replace(g1=g1, g2=g2, gravity_phase=phi)
    assert bool(r.due(True, BELIEF, belief, _observer_with(theta))) is revised


def test_an_unknown_drive_lag_read_as_a_tilt_does_not_stop_the_move():
    # A level arm behind a 5 ms lag and one period of delay the controller does not know: the observer reads the
    # timing errors as a tilt and adopts it, but the pulls it fits on the two links point apart, and the move is not
    # planned again on it (goal 1 of the seeded pairs; planned again, that condition fell from 48% to 14%).
    start, goal = (-1.83464885732421, 0.143617161905305), (-0.557095302584355, -0.897453045558856)
    request = PlanRequest(start, BELIEF, SETTINGS, RATE, budget=math.inf)
    plan = plan_joint_goal(goal, request)
    plant = make_arm(BELIEF, start, lag=0.005, max_substep=1.0 / RATE)
    ctrl = TwoStageController(BELIEF, SETTINGS)
    pred = rollout(plant, ctrl, goal, RATE, waypoints=plan.waypoints, leg_gains=plan.gains, delay=0.004,
                   replan=replanner(goal, request))
    assert (ctrl.belief.g1, ctrl.belief.g2) != (0.0, 0.0)  # it adopted a "tilt"
    assert ctrl._adapt.observer.pulls()[2] > math.radians(90.0)
    assert pred.outcome.replans == 0 and "STOPPING" not in [s.name for s in pred.outcome.stages]


def test_a_revision_stop_where_gravity_takes_most_of_the_cone_may_outlast_stage1b_timeout():
    # Goal 19 of the seeded pairs on the 0.5° arm: the tilt becomes known where gravity on link 2 leaves the brake
    # little room, and link 1 takes longer than stage1b_timeout to stop (REVISION_STOP_SPANS allows twice that). With
    # the brake at the cone's edge (steady_brake false): the steady one, recommended since, stops this arm in 9.9 s.
    from underact2r_ros.control.revision import REVISION_STOP_SPANS

    settings = replace(SETTINGS, steady_brake=False)
    start, goal = (2.30743095424882, -1.23281815753541), (2.99157157141766, 1.4693639897228)
    request = PlanRequest(start, BELIEF, settings, RATE, budget=math.inf)
    plan = plan_joint_goal(goal, request)
    plant = make_arm(ARM, start, max_substep=1.0 / RATE)
    pred = rollout(plant, TwoStageController(BELIEF, settings), goal, RATE, waypoints=plan.waypoints,
                   leg_gains=plan.gains, replan=replanner(goal, request))
    o = pred.outcome
    stop = next(s for s in o.stages if s.name == "STOPPING")
    assert SETTINGS.stage1b_timeout < stop.t_end - stop.t_start <= REVISION_STOP_SPANS * SETTINGS.stage1b_timeout
    k = int(round((stop.t_end - pred.trajectory.t[0]) * RATE))
    assert max(abs(pred.trajectory.x[k, 2]), abs(pred.trajectory.x[k, 3])) <= SETTINGS.rest_velocity  # at rest
    assert o.outcome == "success" and o.replans == 1 and o.plant_link2_slipped is False
