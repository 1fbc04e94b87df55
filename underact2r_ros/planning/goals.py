"""Goal policy: which joint goal to take for a point, and whether to attempt a goal at all.

A goal is checked by predicting the move against the controller's own model (a rollout);
one predicted to fail is refused with the reason. Angles in rad, points in m, rates in Hz.
"""

from __future__ import annotations

import math

from underact2r_ros.control.controller import ControllerSettings
from underact2r_ros.core.model import ArmParams, inverse_kinematics
from underact2r_ros.core.trajectory import Prediction


def _predict(*args, **kwargs) -> Prediction:
    from underact2r_ros.planning.rollout import (
        predict,  # the rollout engine uses this module's GoalRefused: import late
    )

    return predict(*args, **kwargs)


class GoalRefused(ValueError):
    """A goal that cannot or should not be attempted; the message says why."""


def choose_joint_goal(
    point: tuple[float, float],
    start: tuple[float, float],
    model: ArmParams,
    settings: ControllerSettings,
    rate_hz: float,
    start_velocity: tuple[float, float] = (0.0, 0.0),
) -> tuple[tuple[float, float], Prediction]:
    """Pick the joint goal for an end-effector point (m).

    Rule: predict every IK solution (elbow q2 >= 0 and q2 < 0); keep those
    predicted to succeed; take the shortest predicted maneuver. Raises
    GoalRefused with the reasons when the point is unreachable or no
    solution is predicted to succeed.
    """
    try:
        solutions = inverse_kinematics(model, float(point[0]), float(point[1]))
    except ValueError as exc:
        raise GoalRefused(str(exc)) from exc
    best, reasons = None, []
    for q in solutions:
        pred = _predict(start, q, model, settings, rate_hz, start_velocity=start_velocity)
        if pred.outcome.succeeded:
            if best is None or pred.outcome.maneuver_time < best[1].outcome.maneuver_time:
                best = (q, pred)
        else:
            reasons.append(f"elbow q2={q[1]:.4f} rad: {pred.outcome.reason}")
    if best is None:
        raise GoalRefused("no joint solution is predicted to succeed: " + "; ".join(reasons))
    return best


def check_joint_goal(
    goal: tuple[float, float],
    start: tuple[float, float],
    model: ArmParams,
    settings: ControllerSettings,
    rate_hz: float,
    start_velocity: tuple[float, float] = (0.0, 0.0),
) -> Prediction:
    """Predict a joint goal (rad); raise GoalRefused if it is not finite or predicted to fail."""
    if not all(math.isfinite(float(v)) for v in goal):
        raise GoalRefused(f"goal ({goal[0]!r}, {goal[1]!r}) is not finite")
    pred = _predict(start, (float(goal[0]), float(goal[1])), model, settings, rate_hz, start_velocity=start_velocity)
    if not pred.outcome.succeeded:
        raise GoalRefused(f"predicted to fail: {pred.outcome.reason}")
    return pred
