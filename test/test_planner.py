"""Multi-leg plans against the plant: every leg feasible (it ends with the arm exactly at rest, link 2 at its
waypoint), link 2 never dragged while it is held, and the single maneuver kept when it works."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from helpers import PAPER_GOAL, PAPER_START, identified_combined_arm
from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams, wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal, plan_point_goal
from underact2r_ros.planning.rollout import predict, rollout

RECOMMENDED = load_params_file("config/recommended.yaml")[1].settings
ARM = ArmParams()
RATE = 250.0
# Pairs the single maneuver refuses (braking infeasible), from the benchmark's seeded random pairs.
TWO_LEGS = ((-1.8346, 0.1436), (-0.5571, -0.8975))
FOUR_LEGS = ((-0.5168, 0.0743), (-0.3366, -1.4536))
BUDGET = 60.0  # generous: under load a wall-time budget must not decide what a test sees


def _plan(pair, settings=RECOMMENDED, **kw):
    start, goal = pair
    return plan_joint_goal(goal, PlanRequest(start, ARM, settings, RATE, budget=BUDGET, **kw))


@pytest.mark.parametrize("pair", [TWO_LEGS, FOUR_LEGS], ids=["two legs", "four legs"])
def test_a_refused_goal_is_reached_by_legs_each_feasible_link_2_never_dragged(pair):
    start, goal = pair
    # The single maneuver fails as the planner judges it: without letting link 2 go (max_releases 0, planner.py).
    assert not predict(start, goal, ARM, replace(RECOMMENDED, max_releases=0), RATE).outcome.succeeded
    plan = _plan(pair)
    assert plan.legs > 1
    plant = StickSlipPlant(ARM, start, max_substep=min(1.0 / RATE, 4e-3))
    pred = rollout(plant, TwoStageController(ARM, RECOMMENDED), goal, RATE, waypoints=plan.waypoints,
                   leg_gains=plan.gains)
    o = pred.outcome
    assert o.succeeded, o.reason
    assert not o.link2_slipped and o.plant_link2_slipped is False  # the plant's own breakaway count
    assert o.max_coupling_ratio < 1.0
    assert max(abs(o.final_error[0]), abs(o.final_error[1])) <= 1e-3
    assert len(o.legs) == plan.legs
    traj = pred.trajectory
    for leg, q2d in zip(o.legs[:-1], plan.waypoints, strict=True):
        names = [s.name for s in o.stages if leg.t_start <= s.t_start < leg.t_end]
        assert names == ["STAGE1A", "STAGE1B"]
        k = int(round((leg.t_end - traj.t[0]) * RATE))
        x = traj.x[k]
        assert x[2] == 0.0 and x[3] == 0.0  # the plant holds both joints: the leg ended at rest
        assert abs(wrap_angle(x[1] - q2d)) <= 2.0 * RECOMMENDED.q2_tolerance
    assert [s.name for s in o.stages if s.t_start >= o.legs[-1].t_start][-1] == "STAGE2"
    # The plan's prediction is this very run (the planner's final check is one rollout of all the legs).
    assert plan.prediction.outcome.maneuver_time == pytest.approx(o.maneuver_time, abs=1e-9)


def test_the_single_maneuver_is_kept_when_it_succeeds():
    plan = plan_joint_goal(PAPER_GOAL, PlanRequest(PAPER_START, ARM, RECOMMENDED, RATE, budget=BUDGET))
    direct = predict(PAPER_START, PAPER_GOAL, ARM, RECOMMENDED, RATE)
    assert plan.legs == 1 and plan.rollouts == 1
    assert plan.prediction.outcome.maneuver_time == direct.outcome.maneuver_time


def test_one_leg_allowed_refuses_with_the_single_maneuvers_reason():
    with pytest.raises(GoalRefused, match="braking infeasible"):
        _plan(TWO_LEGS, max_legs=1)


@pytest.mark.slow
def test_a_plan_tolerates_ten_percent_mismatch():
    plan = _plan(FOUR_LEGS)
    start, goal = FOUR_LEGS
    for name, f in (("F2", 0.9), ("b1", 1.1), ("c2", 1.1)):
        plant = StickSlipPlant(ARM.replace(**{name: getattr(ARM, name) * f}), start)
        o = rollout(plant, TwoStageController(ARM, RECOMMENDED), goal, RATE, waypoints=plan.waypoints,
                    leg_gains=plan.gains).outcome
        e = max(abs(wrap_angle(plant.x[0] - goal[0])), abs(wrap_angle(plant.x[1] - goal[1])))
        assert o.succeeded and e <= 1e-2 and not o.link2_slipped, (name, o.reason)


def test_point_goals_plan_over_both_elbows_and_unreachable_points_are_refused():
    from underact2r_ros.core.model import forward_kinematics

    start, goal = TWO_LEGS
    point = forward_kinematics(ARM, *goal)
    plan = plan_point_goal(point, PlanRequest(start, ARM, RECOMMENDED, RATE, budget=BUDGET))
    assert plan.prediction.outcome.succeeded
    assert plan.prediction.outcome.final_error[2] < 1e-3
    with pytest.raises(GoalRefused, match="unreachable|out of reach|reach"):
        plan_point_goal((5.0, 0.0), PlanRequest(start, ARM, RECOMMENDED, RATE))


def test_bad_waypoints_and_gains_are_refused_by_the_controller():
    c = TwoStageController(ARM, ControllerSettings())
    with pytest.raises(ValueError, match="waypoints"):
        c.start(PAPER_GOAL, 0.0, (*PAPER_START, 0.0, 0.0), waypoints=(math.nan,))
    with pytest.raises(ValueError, match="leg_gains"):
        c.start(PAPER_GOAL, 0.0, (*PAPER_START, 0.0, 0.0), waypoints=(0.5,), leg_gains=(1.0,))


def test_the_supervisor_runs_a_plan_and_shows_the_leg():
    from underact2r_ros.config.nodes import controller_config
    from underact2r_ros.node_logic.status import Phase, format_status
    from underact2r_ros.node_logic.supervisor import MoveSupervisor
    from underact2r_ros.node_logic.vetting import vet

    cfg = controller_config({**{k: getattr(RECOMMENDED, k) for k in ("law", "gain", "margin", "settle_timeout",
                                                                      "max_recoveries", "stage2_profile",
                                                                      "feedforward", "stage2_tracking",
                                                                      "tracking_reserve")},
                             "plan_budget": BUDGET})
    now = [0.0]
    sup = MoveSupervisor(cfg, clock=lambda: now[0])
    start, goal = TWO_LEGS
    plant = StickSlipPlant(ARM, start)
    sup.on_state(0.0, plant.x)
    job = sup.begin("joints", *goal)
    acc = sup.complete(job, vet(job))
    assert len(acc.waypoints) == 1
    h, seen = 1.0 / RATE, set()
    t = h
    tau = sup.on_state(t, plant.x)  # the next state starts the move
    while sup.phase is Phase.RUNNING:
        seen.add(format_status(sup.snapshot())[2].get("leg"))
        plant.step(tau, h)
        t += h
        now[0] = t
        tau = sup.on_state(t, plant.x)
    assert sup.phase is Phase.DONE, sup.end_reason
    assert {"1 of 2", "2 of 2"} <= seen


def test_the_budget_is_counted_in_rollouts_so_load_cannot_change_a_plan(cpu_hog):
    # The same goal, planned with a CPU hog beside it and (after it) alone: the same plan, rollout for rollout.
    start, goal = FOUR_LEGS
    loaded = plan_joint_goal(goal, PlanRequest(start, ARM, RECOMMENDED, RATE))
    cpu_hog.kill()
    cpu_hog.wait()
    idle = plan_joint_goal(goal, PlanRequest(start, ARM, RECOMMENDED, RATE))
    assert (loaded.waypoints, loaded.gains, loaded.rollouts) == (idle.waypoints, idle.gains, idle.rollouts)
    assert np.array_equal(loaded.prediction.trajectory.x, idle.prediction.trajectory.x)


def test_a_spent_rollout_budget_refuses_with_that_reason_and_its_cost():
    start, goal = FOUR_LEGS
    with pytest.raises(GoalRefused, match="planning budget of 3 rollouts spent") as exc:
        plan_joint_goal(goal, PlanRequest(start, ARM, RECOMMENDED, RATE, max_rollouts=3))
    assert exc.value.rollouts == 3


def test_a_goal_whose_elbow_gravity_cannot_hold_is_refused_with_that_reason():
    # A tilted base: G2 = g2 cos(q1 + q2 - phi) at the goal is above F2, so no controller could hold link 2 there.
    tilted = ARM.replace(g2=1.5 * ARM.F2, gravity_phase=0.0)
    with pytest.raises(GoalRefused, match="the elbow cannot be held at rest at the goal .* gravity on link 2"):
        plan_joint_goal((0.0, 0.0), PlanRequest((0.5, 0.5), tilted, RECOMMENDED, RATE))
    # Where G2 is within static friction the goal is not refused for it (cos(q1 + q2) = 0.5: G2 = 0.75 F2).
    from underact2r_ros.planning.goals import holding_reason

    assert holding_reason(tilted, (0.0, math.pi / 3)) == ""


def test_on_a_tilted_belief_the_legs_are_searched_with_the_margin_they_run_with():
    # A 0.5 deg tilt (g2 = 0.09 N m of F2 = 0.116): with the search's extra friction margin the cone (F2 - c = 0.073
    # N m) was less than gravity on link 2 at the goal's attitude (0.074 N m), so every path was refused with "gravity
    # on link 2 leaves no room to start link 1". With gravity a leg's end depends on q1, so the legs are searched as
    # they will run (the settings' margin); the goal is planned, and the plan holds link 2 on the tilted arm by the
    # plant's own count.
    tilted = ARM.with_tilt(0.0087266, 0.0, 2.0, 1.05)
    start, goal = (1.17192677905343, -1.26748374547324), (1.4516874769581, 1.21136555826088)
    plan = plan_joint_goal(goal, PlanRequest(start, tilted, RECOMMENDED, RATE, budget=BUDGET))
    plant = StickSlipPlant(tilted, start, max_substep=min(1.0 / RATE, 4e-3))
    o = rollout(plant, TwoStageController(tilted, RECOMMENDED), goal, RATE, waypoints=plan.waypoints,
                leg_gains=plan.gains).outcome
    assert o.succeeded and o.plant_link2_slipped is False, o.reason
    x = plant.x
    assert max(abs(wrap_angle(x[0] - goal[0])), abs(wrap_angle(x[1] - goal[1]))) <= RECOMMENDED.final_tolerance


def test_a_plan_whose_link_2_breaks_away_unseen_on_its_own_belief_is_not_accepted():
    # A seeded pair (study seed 20061, goal 34) on what identify found on issue 21's combined arm (helpers). The
    # search's 7-leg plan the long way round succeeds leg by leg, but predicted as one move its link 2 breaks away
    # while held, by less than a count: a plan that "succeeds" with a breakaway only the belief's own plant counts.
    belief, settings = identified_combined_arm()
    s = replace(settings, disturbance_adapt=False, disturbance_limit=0.0)
    start, goal = (-3.131466651381194, 0.11391925279023862), (1.4183014509999534, 2.29513925472249)
    seven = (-0.1424535787877198, -0.39882641036567823, -0.9115720735215951, -1.424317736677512, -1.6806905682554705,
             -1.9370633998334288)
    o = predict(start, goal, belief, s, RATE, waypoints=seven).outcome
    assert o.succeeded and o.plant_link2_slipped  # the mechanism is real on this belief
    try:
        plan = plan_joint_goal(goal, PlanRequest(start, belief, settings, RATE, budget=BUDGET))
    except GoalRefused as exc:
        assert "7-leg plan failed as one move: link 2 broke away while held (the plant's truth" in str(exc)
        return
    assert (plan.waypoints, plan.via) != (seven, None)  # (the same legs after a pre-move are another move)
    o = plan.prediction.outcome
    assert o.succeeded and not o.plant_link2_slipped and not o.link2_slipped


def test_a_prediction_riding_the_effort_limit_ends_once_its_stage_1a_has_spent_the_planners_limit_there():
    """A direct maneuver whose Stage 1a saturates until its 30 s timeout (link 2 whirling) ends, under the planner's
    saturation limit, at the first period that takes its time at the effort limit past the limit: the same run up to
    there, a Stage-1a timeout that names the limit. A run that spends less time there is not touched."""
    from underact2r_ros.core.outcome import FaultKind
    from underact2r_ros.planning.planner import SATURATION_LIMIT

    start, goal = (-1.1336699395032062, -1.5747546119115017), (-1.6339916827759509, -2.36666807143259)
    full = predict(start, goal, ARM, RECOMMENDED, RATE)
    cut = predict(start, goal, ARM, RECOMMENDED, RATE, saturation_limit=SATURATION_LIMIT)
    assert full.outcome.fault_kind is FaultKind.STAGE1A_TIMEOUT and "stage1a_timeout=30" in full.outcome.reason
    assert cut.outcome.fault_kind is FaultKind.STAGE1A_TIMEOUT and "effort limit" in cut.outcome.reason
    n = len(cut.trajectory.t)
    assert n < len(full.trajectory.t)
    assert np.array_equal(cut.trajectory.x, full.trajectory.x[:n]) and np.array_equal(cut.trajectory.tau,
                                                                                      full.trajectory.tau[:n])

    def saturated(pred, upto: int) -> float:
        tr, edge = pred.trajectory, 0.999 * RECOMMENDED.effort_limit
        return sum(1.0 / RATE for k in range(upto) if tr.stage[k] == "STAGE1A" and abs(tr.tau[k]) >= edge)

    assert SATURATION_LIMIT < saturated(cut, n) <= SATURATION_LIMIT + 1.0 / RATE
    assert saturated(full, n - 1) <= SATURATION_LIMIT  # not a period earlier
    # A run that spends less than the limit there (the paper's move) is not touched.
    a = predict(PAPER_START, PAPER_GOAL, ARM, RECOMMENDED, RATE)
    b = predict(PAPER_START, PAPER_GOAL, ARM, RECOMMENDED, RATE, saturation_limit=SATURATION_LIMIT)
    assert a.outcome.succeeded and np.array_equal(a.trajectory.x, b.trajectory.x)


@pytest.mark.parametrize("case", ["paper move", "saturating fault", "place-only leg", "aborted at the limit"])
def test_an_unrecorded_run_keeps_only_its_last_row_which_is_the_recorded_runs_last(case):
    """The planner's searched legs are not recorded (only their end and outcome are read): such a run's trajectory is
    the one row a recorded run ends with, its outcome the same, on a move that succeeds, one that faults, a waypoint
    leg (place only) and one ended by the planner's saturation limit."""
    from underact2r_ros.planning.planner import SATURATION_LIMIT

    saturating = (-1.1336699395032062, -1.5747546119115017), (-1.6339916827759509, -2.36666807143259)
    start, goal, kw = {
        "paper move": (PAPER_START, PAPER_GOAL, {}),
        "saturating fault": (*saturating, {}),
        "place-only leg": (TWO_LEGS[0], (0.0, TWO_LEGS[0][1] - 0.5), {"place_only": True}),
        "aborted at the limit": (*saturating, {"saturation_limit": SATURATION_LIMIT}),
    }[case]
    full = predict(start, goal, ARM, RECOMMENDED, RATE, **kw)
    end = predict(start, goal, ARM, RECOMMENDED, RATE, record=False, **kw)
    assert len(full.trajectory.t) > 100 and len(end.trajectory.t) == 1
    assert end.trajectory.t[0] == full.trajectory.t[-1] and end.trajectory.tau[0] == full.trajectory.tau[-1]
    assert np.array_equal(end.trajectory.x[0], full.trajectory.x[-1])
    assert end.trajectory.stage == full.trajectory.stage[-1:]
    assert end.outcome == full.outcome
