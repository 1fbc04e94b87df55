"""Routes over held rests on a tilted base (planning/route.py): legs whose brakes each leave link 2 held."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.model import ArmParams, gravity, wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning import route
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.rollout import rollout

RECOMMENDED = load_params_file("config/recommended.yaml")[1].settings
RATE = 250.0
# A known 1 deg tilt of the real-arm studies (mass moments 2.0 and 1.05 kg m: g2 = 0.18 N m, 1.55 F2), and a seeded
# pair of real_arm_tilt_known.study.yaml (goal 84) whose start and goal both hold link 2, on opposite sides of its
# gravity: the start near the inverted rest, the goal near the stable one.
TILTED = ArmParams().with_tilt(0.0174533, 0.0, 2.0, 1.05)
START, GOAL = (1.7165543163638883, -0.7855080378875643), (-2.4236985755114313, 0.3202028515746598)


def _side(q: tuple[float, float]) -> bool:
    return math.sin(q[0] + q[1] - TILTED.gravity_phase) < 0.0


def test_a_goal_across_link_2s_gravity_is_reached_by_legs_whose_brakes_each_hold_link_2(monkeypatch):
    """Evenly split legs find no plan (every path refused, 24 legs); the route's legs each end at rest where gravity
    on link 2 is within its share of F2 - c, and the plan, run on the tilted plant, reaches the goal with link 2 never
    broken away while held (the plant's own count)."""
    assert abs(gravity(TILTED, *START)[1]) < TILTED.F2 and abs(gravity(TILTED, *GOAL)[1]) < TILTED.F2
    assert _side(START) != _side(GOAL)
    request = PlanRequest(START, TILTED, RECOMMENDED, RATE, budget=60.0)
    with monkeypatch.context() as m:
        m.setattr(route, "DEPTH", -1)  # no route searched: the leg search of planner.py alone (no pre-move, no coast)
        with pytest.raises(GoalRefused, match="routes over held rests: none found"):
            plan_joint_goal(GOAL, replace(request, premove=False))
    plan = plan_joint_goal(GOAL, request)
    assert plan.legs >= 2 and plan.rollouts <= request.max_rollouts
    plant = StickSlipPlant(TILTED, START, max_substep=min(1.0 / RATE, 4e-3))
    pred = rollout(plant, TwoStageController(TILTED, RECOMMENDED), GOAL, RATE, waypoints=plan.waypoints,
                   leg_gains=plan.gains)
    o = pred.outcome
    assert o.succeeded and o.plant_link2_slipped is False, o.reason
    x = plant.x
    assert max(abs(wrap_angle(x[0] - GOAL[0])), abs(wrap_angle(x[1] - GOAL[1]))) <= RECOMMENDED.final_tolerance
    room = route.BAND_SHARE * (TILTED.F2 - RECOMMENDED.margin)
    traj = pred.trajectory
    for leg in o.legs[:-1]:
        k = int(round((leg.t_end - traj.t[0]) * RATE))
        q1, q2, dq1, dq2 = traj.x[k]
        assert dq1 == 0.0 and dq2 == 0.0  # the plant holds both joints: the leg ended at rest
        assert abs(gravity(TILTED, q1, q2)[1]) <= room + 1e-9


def test_an_arm_let_go_where_link_2_cannot_rest_is_caught_by_the_routes_first_leg(monkeypatch):
    """A start where gravity on link 2 exceeds F2 (link 2 falls as soon as the arm is let go: goal 69 of the same
    study) and a goal that holds it: the leg search alone finds no plan; the route's first leg catches link 2 at a
    rest inside its share of F2 - c, and the plan, run on the tilted plant, reaches the goal with link 2 never broken
    away while held (the plant's own count). With settle_start off: on, the arm first lets link 2 swing to rest
    (test_premove.py)."""
    start, goal = (-2.788399654837339, -1.212031288313626), (0.8480138873735692, -2.059040889817634)
    assert abs(gravity(TILTED, *start)[1]) > TILTED.F2 > abs(gravity(TILTED, *goal)[1])
    settings = replace(RECOMMENDED, settle_start=False)
    request = PlanRequest(start, TILTED, settings, RATE, budget=60.0)
    with monkeypatch.context() as m:
        m.setattr(route, "DEPTH", -1)
        with pytest.raises(GoalRefused, match="routes over held rests: none found"):
            plan_joint_goal(goal, request)
    plan = plan_joint_goal(goal, request)
    assert plan.legs >= 2
    plant = StickSlipPlant(TILTED, start, max_substep=min(1.0 / RATE, 4e-3))
    pred = rollout(plant, TwoStageController(TILTED, settings), goal, RATE, waypoints=plan.waypoints,
                   leg_gains=plan.gains)
    assert pred.outcome.succeeded and pred.outcome.plant_link2_slipped is False, pred.outcome.reason
    x = plant.x
    assert max(abs(wrap_angle(x[0] - goal[0])), abs(wrap_angle(x[1] - goal[1]))) <= RECOMMENDED.final_tolerance
    first = pred.outcome.legs[0]
    q1, q2, dq1, dq2 = pred.trajectory.x[int(round((first.t_end - pred.trajectory.t[0]) * RATE))]
    assert dq1 == 0.0 and dq2 == 0.0
    assert abs(gravity(TILTED, q1, q2)[1]) <= route.BAND_SHARE * (TILTED.F2 - RECOMMENDED.margin) + 1e-9


def test_the_elbow_steps_go_the_short_way_nearest_the_goal_first_and_only_a_tilt_searches_routes():
    for remaining in (0.1, -1.3, 2.9, -3.1):
        steps = route._steps(remaining)
        assert steps and all(0.0 < abs(d) <= math.pi for d in steps)
        assert [abs(d - remaining) for d in steps] == sorted(abs(d - remaining) for d in steps)
        assert all(any(abs(d - f * remaining) < 1e-9 for d in steps) for f in route.FRACTIONS)
        assert len(set(steps)) == len(steps)
    assert not route.on_tilt(ArmParams()) and route.on_tilt(TILTED)
