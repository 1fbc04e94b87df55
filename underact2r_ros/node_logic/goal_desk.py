"""Goal requests at the controller node: checked at once, given a vetting ticket, and their vetting's
result checked again before the goal is accepted. Every refusal is counted and logged with its reason.

ROS-free and not thread-safe on its own: the MoveSupervisor calls it under its lock. Angles rad, points m,
times s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from underact2r_ros.config.nodes import ControllerConfig
from underact2r_ros.errors import GoalRefused
from underact2r_ros.node_logic.vetting import VetJob
from underact2r_ros.planning.goals import check_joint_goal, check_point_goal
from underact2r_ros.planning.planner import Plan


class GoalDesk:
    """The vetting slot and the refusal record (last_refusal, refusals)."""

    def __init__(self, log: Callable[[str, str], None]) -> None:
        self._log = log
        self._ticket = 0
        self._vetting: VetJob | None = None
        self.cancelled = False  # the goal being vetted was cancelled: it will not start
        self.last_refusal = ""
        self.refusals = 0

    def refuse(self, reason: str) -> GoalRefused:
        """Record a refusal and return the exception to raise."""
        self.last_refusal = reason
        self.refusals += 1
        self._log("warning", f"goal refused: {reason}")
        return GoalRefused(reason)

    def request(self, cfg: ControllerConfig, kind: str, a: float, b: float, tolerance: float, frame_id: str, *,
                not_ready: str, state: tuple[float, tuple[float, float, float, float]] | None) -> VetJob:
        """The vetting job for a request from the arm's state (stamp, x), or GoalRefused: a bad request, or
        not_ready says why no goal can be taken now."""
        try:
            if kind == "joints":
                target = check_joint_goal(a, b)
            elif kind == "point":
                if frame_id not in ("", cfg.frame_id):
                    raise GoalRefused(f"goal frame_id {frame_id!r} is not {cfg.frame_id!r}: give the "
                                      f"point in {cfg.frame_id!r} (or leave frame_id empty)")
                target = check_point_goal(a, b)
            else:  # pragma: no cover - a bug in the node
                raise ValueError(kind)
        except GoalRefused as exc:
            raise self.refuse(str(exc)) from None
        ee_tol = None
        if kind == "point":
            if not math.isfinite(tolerance) or tolerance < 0.0:
                raise self.refuse(f"tolerance must be a finite number >= 0 m, got {tolerance!r}")
            ee_tol = tolerance if tolerance > 0.0 else cfg.goal_tolerance
        if not_ready or state is None:
            raise self.refuse(not_ready or "no joint state received yet")
        t, x = state
        self._ticket += 1
        self._vetting = VetJob(self._ticket, kind, target, ee_tol, x, t, cfg.arm, cfg.settings, cfg.expected_rate,
                               cfg.plan_max_legs, cfg.plan_budget, cfg.plan_rollouts)
        self.cancelled = False
        return self._vetting

    def result(self, cfg: ControllerConfig, job: VetJob, result: Plan | GoalRefused, *, age: float | None,
               state: tuple[float, tuple[float, float, float, float]] | None) -> Plan:
        """Vetting's plan for job, or GoalRefused: vetting refused it, or meanwhile the goal was cancelled,
        the states stopped (age: s since the last one) or the arm moved from where vetting started it."""
        if self._vetting is None or job.ticket != self._vetting.ticket:  # pragma: no cover - a node bug
            raise GoalRefused("vetting result for a goal that is no longer vetting")
        self._vetting = None
        if self.cancelled:
            raise self.refuse("cancelled while vetting")
        if isinstance(result, GoalRefused):
            raise self.refuse(str(result))
        if state is None or age is None:  # pragma: no cover - a goal is vetted from a state
            raise self.refuse("no joint state")
        x = state[1]
        if cfg.state_timeout > 0.0 and age > cfg.state_timeout:
            raise self.refuse(f"joint states stopped while vetting (last one {age:.3f} s old, "
                              f"state_timeout={cfg.state_timeout} s)")
        moved = max(abs(a - b) for a, b in zip(x[:2], job.start[:2], strict=True))
        if moved > cfg.settings.in_sensor_terms().slip_tolerance:
            raise self.refuse(f"the arm moved {moved:.3g} rad while the goal was vetted")
        self.last_refusal = ""
        return result
