"""The controller node's replanner (``disturbance_replan``): a move whose belief was revised on the way is planned
again in the vetting worker, like a goal, while the controller holds the arm at rest.

Planning inside the control loop would stall the states' answers for as long as the planner runs (tens of ms to
seconds). So the first time the controller asks (at rest, after its revision stop) a job is queued and the answer
is "not yet": the controller holds link 1 and asks again each period. The node takes the job, runs it in the worker
and hands the result back; the next ask gets the plan, or GoalRefused with the reasons. ROS-free, and not
thread-safe on its own: the supervisor calls it under its lock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from underact2r_ros.core.model import ArmParams
from underact2r_ros.errors import GoalRefused
from underact2r_ros.node_logic.vetting import VetJob
from underact2r_ros.planning.planner import Plan


class NodeReplanner:
    """Plans the rest of the accepted move (its joint goal) again, off the loop; ``job`` is its vetting job."""

    def __init__(self, job: VetJob, goal: tuple[float, float]) -> None:
        # The joint goal the plan reaches (a point goal's elbow was chosen when it was vetted).
        # (A pre-move is a move of its own: the controller's legs have no place for one mid-move.)
        self._template = replace(job, kind="joints", target=goal, ee_tolerance=None, premove=False)
        self._queued: VetJob | None = None
        self._asked: VetJob | None = None
        self._result: Plan | Exception | None = None

    def __call__(self, start: tuple[float, float], belief: ArmParams) -> tuple[Sequence[float], Sequence[float]] | None:
        result = self._result
        if result is not None:
            if isinstance(result, Exception):
                raise result if isinstance(result, GoalRefused) else GoalRefused(f"planning failed: {result!r}")
            return result.waypoints, result.gains
        if self._asked is None:
            self._asked = self._queued = replace(self._template, start=(start[0], start[1], 0.0, 0.0), arm=belief)
        return None

    def take_job(self) -> VetJob | None:
        """The plan to make off the loop, once, when the controller has asked for it."""
        job, self._queued = self._queued, None
        return job

    def complete(self, job: VetJob, result: Plan | Exception) -> None:
        """The worker's answer to job (a stale job's is ignored)."""
        if job is self._asked:
            self._result = result
