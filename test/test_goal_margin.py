"""A goal near its static friction on a tilted base (goal_margin_share): the whole move keeps a share of the room
gravity leaves there as its margin, instead of the margin c under which no stop can end at the goal."""

from __future__ import annotations

from dataclasses import replace

import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.settings import move_settings
from underact2r_ros.core.model import ArmParams, gravity, wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.rollout import rollout

RECOMMENDED = load_params_file("config/recommended.yaml")[1].settings
RATE = 250.0
TILTED = ArmParams().with_tilt(0.0174533, 0.0, 2.0, 1.05)  # a known 1 deg tilt of the real-arm studies
# Goal 33 of real_arm_tilt_known.study.yaml: gravity on link 2 there is 0.86 F2, above F2 - c (c = 0.02 N m).
START, GOAL = (0.1108044554946459, -2.3738053985433587), (2.889538144715597, -0.7267912353457859)


def test_the_margin_is_the_share_of_the_room_gravity_leaves_at_the_goal_and_nothing_else_changes():
    room = TILTED.static2 - abs(gravity(TILTED, *GOAL)[1])
    assert 0.0 < room < RECOMMENDED.margin
    off = move_settings(RECOMMENDED, TILTED, GOAL)
    assert off is RECOMMENDED  # share 0: as configured
    s = replace(RECOMMENDED, goal_margin_share=0.5)
    tight = move_settings(s, TILTED, GOAL)
    assert tight.margin == pytest.approx(0.5 * room, rel=1e-12) and tight.goal_margin_share == 0.0
    assert replace(tight, margin=s.margin, goal_margin_share=0.5) == s
    assert move_settings(tight, TILTED, GOAL) == tight  # a move planned with it runs alike
    # Room enough (no gravity on link 2 where its attitude is across the slope), or a level arm: the margin stays c.
    across = (0.3, 1.5707963267948966 - 0.3)
    assert abs(gravity(TILTED, *across)[1]) < 1e-12
    assert move_settings(s, TILTED, across).margin == s.margin
    assert move_settings(s, ArmParams(), GOAL).margin == s.margin


def test_a_goal_within_the_margin_of_its_static_friction_is_reached_keeping_half_the_room_left():
    request = PlanRequest(START, TILTED, RECOMMENDED, RATE, budget=120.0)
    # Without the share no legs reach it (a coast would, ending with no Stage 2: not searched without pre-moves).
    with pytest.raises(GoalRefused):
        plan_joint_goal(GOAL, replace(request, premove=False))
    s = replace(RECOMMENDED, goal_margin_share=0.5)
    plan = plan_joint_goal(GOAL, replace(request, settings=s))
    plant = StickSlipPlant(TILTED, START, max_substep=min(1.0 / RATE, 4e-3))
    ctrl = TwoStageController(TILTED, s)
    pred = rollout(plant, ctrl, GOAL, RATE, waypoints=plan.waypoints, leg_gains=plan.gains, via=plan.via)
    o = pred.outcome
    assert o.succeeded and o.plant_link2_slipped is False, o.reason
    x = plant.x
    assert max(abs(wrap_angle(x[0] - GOAL[0])), abs(wrap_angle(x[1] - GOAL[1]))) <= s.final_tolerance
    assert ctrl.settings.margin == move_settings(s, TILTED, GOAL).margin < s.margin
    # Link 2 held at the goal against gravity there, within its static friction.
    assert abs(gravity(TILTED, x[0], x[1])[1]) < TILTED.static2
