"""Pre-moves on a tilted base (planning/premove.py): link 1 moved alone first, the elbow held, so that gravity on
link 2 aids the brakes of the planned move instead of taking their room."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest

from helpers import run_plan
from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.legs import Legs
from underact2r_ros.core.model import ArmParams, gravity
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import Plan, PlanRequest, plan_joint_goal
from underact2r_ros.planning.plans import rollout_settings
from underact2r_ros.planning.premove import COARSE, FINE_BUDGETS, FINE_SHARE, REACH, STEPS, with_premove
from underact2r_ros.planning.rollout import predict

RECOMMENDED = load_params_file("config/recommended.yaml")[1].settings
RATE = 250.0
# A known 1 deg tilt of the real-arm studies (g2 = 0.18 N m, 1.55 F2) and a seeded pair of
# real_arm_tilt_known.study.yaml (goal 83): start and goal both hold link 2, in the same band, both uphill of its
# centre. The elbow must move -0.45 rad; Stage 1a then speeds link 1 up the way that carries the attitude further
# uphill, and every brake's room, F2 - c - |G2|, runs out.
TILTED = ArmParams().with_tilt(0.0174533, 0.0, 2.0, 1.05)
START, GOAL = (-2.6732919768640713, -1.815103874860092), (-2.1330286671947656, -2.2672553747161257)


def test_a_goal_whose_brakes_gravity_starves_is_reached_after_link_1_moves_alone_first():
    for q in (START, GOAL):
        assert abs(gravity(TILTED, *q)[1]) < TILTED.F2 - RECOMMENDED.margin
    request = PlanRequest(START, TILTED, RECOMMENDED, RATE, budget=120.0)
    with pytest.raises(GoalRefused):
        plan_joint_goal(GOAL, replace(request, premove=False))
    with pytest.raises(GoalRefused):  # a request for the single maneuver gets no pre-move either
        plan_joint_goal(GOAL, replace(request, max_legs=1))
    plan = plan_joint_goal(GOAL, request)
    assert plan.via is not None and not plan.fragile
    # The pre-move's rest holds link 2 too.
    assert abs(gravity(TILTED, plan.via, START[1])[1]) < TILTED.F2
    pred, error = run_plan(TILTED, START, GOAL, plan, RECOMMENDED, RATE)
    o = pred.outcome
    assert o.succeeded and o.plant_link2_slipped is False, o.reason
    assert error <= RECOMMENDED.final_tolerance
    # The first leg is the pre-move: the elbow held where it started while link 1 went to the via, at rest there.
    first = o.legs[0]
    k = int(round((first.t_end - pred.trajectory.t[0]) * RATE))
    q1, q2, dq1, dq2 = pred.trajectory.x[k]
    assert q2 == pytest.approx(START[1], abs=1e-9) and abs(q1 - plan.via) <= RECOMMENDED.final_tolerance
    assert len(o.legs) == plan.legs + 1


def test_a_pre_move_alone_moves_only_link_1_and_then_runs_the_move():
    # On a level arm too: a via with the goal at the start's elbow is two Stage 2s in turn, the elbow never moving.
    arm = ArmParams()
    start, goal = (0.3, 0.8), (1.2, 0.8)
    pred = predict(start, goal, arm, RECOMMENDED, RATE, via=-0.4)
    o = pred.outcome
    assert o.succeeded, o.reason
    q2 = pred.trajectory.x[:, 1]
    assert float(abs(q2 - 0.8).max()) <= 1e-12
    q1 = pred.trajectory.x[:, 0]
    assert float(q1.min()) == pytest.approx(-0.4, abs=RECOMMENDED.final_tolerance)
    assert abs(float(q1[-1]) - 1.2) <= RECOMMENDED.final_tolerance


# Goal 77 of the same study at 1 deg, from where link 2 comes to rest after its start (its settle): start and goal
# hold link 2; from none of the coarse pre-moves' rests is a plan found. (Goal 44, used before, has one since a Stage 2
# that needs more than the effort limit is planned slower instead of faulting.)
APART_START, APART_GOAL = (-2.5837750325245374, 0.5978779627930382), (-3.1061060849213, 2.062661352877397)


def test_where_every_coarse_pre_move_is_refused_a_finer_one_finds_the_plan():
    request = PlanRequest(APART_START, TILTED, RECOMMENDED, RATE, budget=600.0)
    plan = plan_joint_goal(APART_GOAL, request)
    assert plan.via is not None and not plan.fragile
    step = plan.via - APART_START[0]
    # The coarse steps come first, so a plan after a finer one means every coarse one was refused.
    assert min(abs(step - c) for c in COARSE) > 1e-9 and abs(step) <= REACH + 1e-9
    pred, error = run_plan(TILTED, APART_START, APART_GOAL, plan, RECOMMENDED, RATE)
    o = pred.outcome
    assert o.succeeded and o.plant_link2_slipped is False, o.reason
    assert error <= RECOMMENDED.final_tolerance


def test_the_finer_pre_moves_share_their_rollout_budgets_and_a_refusal_counts_every_rollout():
    asked = []

    def refusing(goal, request):  # a planner that spends what it is given and finds nothing
        asked.append(request.max_rollouts)
        raise GoalRefused("no plan", rollouts=request.max_rollouts)

    request = PlanRequest(START, TILTED, RECOMMENDED, RATE, budget=600.0, max_rollouts=300)
    with pytest.raises(GoalRefused) as refused:
        with_premove(GOAL, request, GoalRefused("refused from the start", rollouts=7), time.perf_counter(),
                     plan_from=refusing,
                     saturation_limit=6.0)
    coarse = [n for n in asked if n == 300]
    fine = asked[len(coarse):]
    assert 0 < len(coarse) <= len(COARSE) and asked[:len(coarse)] == coarse
    share = int(FINE_SHARE * 300)
    assert fine and all(0 < n <= share for n in fine) and fine[:-1] == [share] * (len(fine) - 1)
    assert len(fine) < len(STEPS) - len(COARSE)  # stopped by its budgets, not by running out of steps
    # The finer pre-moves' own predictions count against their budgets too (one rollout each).
    assert FINE_BUDGETS * 300 - len(STEPS) <= sum(fine) <= FINE_BUDGETS * 300
    assert "rollout budgets spent" in str(refused.value)
    premoves = refused.value.rollouts - 7 - sum(asked)
    assert 0 < premoves <= len(STEPS)


def test_a_via_that_is_not_finite_is_refused_naming_it():
    with pytest.raises(ValueError, match="via must be finite"):
        Legs.of((), (), False, math.nan)


# Goal 3 of the same study at 1 deg: the seeded start (drawn without gravity) is where link 2 cannot rest
# (|G2| = 0.16 N m > Fs2 = F2 = 0.116), the goal where it can.
FALLING_START, HELD_GOAL = (-0.5168020302330771, 0.0743163480929554), (-0.3365910551928408, -1.453626942592225)


def test_from_a_start_where_link_2_cannot_rest_it_settles_first_and_the_goal_is_planned_from_that_rest():
    assert abs(gravity(TILTED, *FALLING_START)[1]) >= TILTED.static2 > abs(gravity(TILTED, *HELD_GOAL)[1])
    request = PlanRequest(FALLING_START, TILTED, RECOMMENDED, RATE, budget=120.0)
    with pytest.raises(GoalRefused):  # Stage 1a chasing the falling link 2 from the start
        plan_joint_goal(HELD_GOAL, replace(request, settings=replace(RECOMMENDED, settle_start=False)))
    plan = plan_joint_goal(HELD_GOAL, request)
    assert not plan.fragile
    pred, error = run_plan(TILTED, FALLING_START, HELD_GOAL, plan, RECOMMENDED, RATE)
    o = pred.outcome
    assert o.succeeded and o.plant_link2_slipped is False, o.reason
    assert error <= RECOMMENDED.final_tolerance
    # The settle comes first: link 2 swung under gravity and came to rest where its friction holds it, both links
    # still when Stage 1a of the first leg began.
    settle, then = o.stages[0], o.stages[1]
    assert (settle.name, then.name) == ("SETTLE", "STAGE1A") and settle.t_end == then.t_start
    k = int(round((settle.t_end - pred.trajectory.t[0]) * RATE))
    q1, q2, dq1, dq2 = pred.trajectory.x[k]
    assert dq1 == 0.0 and dq2 == 0.0
    assert abs(gravity(TILTED, q1, q2)[1]) < TILTED.static2
    assert abs(q2 - FALLING_START[1]) > 0.1
    assert len(o.legs) == plan.legs


def test_a_start_where_link_2_can_rest_or_a_level_arm_never_settles():
    for arm, start in ((TILTED, START), (ArmParams(), FALLING_START)):
        ctrl = TwoStageController(arm, RECOMMENDED)
        ctrl.start(GOAL, 0.0, (*start, 0.0, 0.0))
        assert ctrl.stage.value == "STAGE1A"
    ctrl = TwoStageController(TILTED, replace(RECOMMENDED, settle_start=False))
    ctrl.start(HELD_GOAL, 0.0, (*FALLING_START, 0.0, 0.0))
    assert ctrl.stage.value == "STAGE1A"
    ctrl = TwoStageController(TILTED, RECOMMENDED)
    ctrl.start(HELD_GOAL, 0.0, (*FALLING_START, 0.0, 0.0))
    assert ctrl.stage.value == "SETTLE"


def test_prefer_keeps_a_whole_move_that_fails_on_a_perturbed_arm_but_never_one_that_fails_on_the_belief():
    from underact2r_ros.planning.premove import _kept

    s = replace(RECOMMENDED, vet_policy="prefer")
    request = PlanRequest((0.3, 0.8), ArmParams(), s, RATE)
    good = predict((0.3, 0.8), (1.2, 0.8), ArmParams(), s, RATE)
    assert good.outcome.succeeded
    # Seeded pair whose Stage 1a saturates until the planner's limit ends it (test_planner.py).
    bad_start, bad_goal = (-1.1336699395032062, -1.5747546119115017), (-1.6339916827759509, -2.36666807143259)
    bad = predict(bad_start, bad_goal, ArmParams(), s, RATE, saturation_limit=6.0)
    assert not bad.outcome.succeeded
    why = "fails on an arm with c3 -5%: link 2 slipped"
    kept = _kept(request, (1.2, 0.8), Plan((1.2, 0.8), (), good, 1, 0.0), good, why, 1, after="a pre-move", via=None)
    assert kept is not None and why in kept.fragile and kept.vetted == 0
    bad_request = replace(request, start=bad_start)
    assert _kept(bad_request, bad_goal, Plan(bad_goal, (), bad, 1, 0.0), bad, why, 1, after="a pre-move",
                 via=None) is None


# Goal 22 of the same study at a known 0.5° tilt, under config/robust.yaml (vet_policy prefer).
HALF_DEGREE = ArmParams().with_tilt(0.0087266, 0.0, 2.0, 1.05)
PREFER_START, PREFER_GOAL = (0.5559989253608917, 0.6140799296252561), (2.165960190905161, -1.1899132195896407)


def test_under_prefer_a_fragile_plan_from_the_start_waits_for_the_pre_moves_to_find_a_robust_one():
    prefer = load_params_file(["config/params.yaml", "config/recommended.yaml", "config/robust.yaml"])[1].settings
    assert prefer.vet_policy == "prefer"
    request = PlanRequest(PREFER_START, HALF_DEGREE, prefer, RATE, budget=600.0)
    alone = plan_joint_goal(PREFER_GOAL, replace(request, premove=False))
    assert alone.fragile and alone.via is None  # the premise: from the start only a fragile plan
    plan = plan_joint_goal(PREFER_GOAL, request)
    assert not plan.fragile and plan.via is not None and plan.vetted > 0
    pred, error = run_plan(HALF_DEGREE, PREFER_START, PREFER_GOAL, plan, rollout_settings(prefer), RATE)
    assert pred.outcome.succeeded and pred.outcome.plant_link2_slipped is False, pred.outcome.reason
    assert error <= prefer.final_tolerance
