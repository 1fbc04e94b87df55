"""Goal policy: which requests are goals at all, before anything is predicted.

A request names joint angles (rad) or an end-effector point (m). One that is not finite, or so far out
that it can only be a unit mistake or garbage, is refused here with the reason, the same way for the move
services and for ``simulate``; whether a sane goal is reachable is the planner's question (``planner.py``).
"""

from __future__ import annotations

import math

from underact2r_ros.control.controller import falling
from underact2r_ros.core.model import ArmParams, gravity
from underact2r_ros.errors import GoalRefused

# A goal angle beyond this (rad) is a unit mistake or garbage, not a place to go.
MAX_GOAL_ANGLE = 100.0
# A goal point beyond this (m) likewise.
MAX_GOAL_DISTANCE = 1000.0


def check_joint_goal(q1d: float, q2d: float) -> tuple[float, float]:
    """The joint goal (rad) as floats, or GoalRefused: not finite, or a joint beyond ±MAX_GOAL_ANGLE."""
    target = (float(q1d), float(q2d))
    if not all(math.isfinite(v) for v in target):
        raise GoalRefused(f"goal ({q1d!r}, {q2d!r}) is not finite")
    if max(abs(v) for v in target) > MAX_GOAL_ANGLE:
        raise GoalRefused(f"goal ({q1d!r}, {q2d!r}) rad is out of range: each joint goal must be "
                          f"within [-{MAX_GOAL_ANGLE}, {MAX_GOAL_ANGLE}] rad")
    return target


def holding_reason(model: ArmParams, goal: tuple[float, float]) -> str:
    """Why the elbow cannot be held at rest at the goal (rad) at all, or "": on a tilted base gravity pulls link 2
    with G2 = g2 cos(q1 + q2 − φ), and static friction holds it only while |G2| < Fs2."""
    if not falling(model, goal[0], goal[1]):
        return ""
    G2 = gravity(model, goal[0], goal[1])[1]
    return (f"the elbow cannot be held at rest at the goal ({goal[0]:.4f}, {goal[1]:.4f}) rad: gravity on link 2 "
            f"(tilted base) is {abs(G2):.4g} N m, at or above its static friction {model.static2:.4g} N m")


def check_point_goal(x: float, y: float) -> tuple[float, float]:
    """The point goal (m) as floats, or GoalRefused: not finite, or farther than MAX_GOAL_DISTANCE."""
    target = (float(x), float(y))
    if not all(math.isfinite(v) for v in target):
        raise GoalRefused(f"goal ({x!r}, {y!r}) is not finite")
    if math.hypot(*target) > MAX_GOAL_DISTANCE:
        raise GoalRefused(f"goal point ({x!r}, {y!r}) m is out of range (farther than {MAX_GOAL_DISTANCE} m)")
    return target
