"""Vetting, off the control loop: the goal's plan against the controller's model, and the fit of a
finished ~/identify excitation. Jobs are picklable, so the node runs them in a worker process
(vet_worker.py) while states keep being answered at rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.trajectory import Prediction
from underact2r_ros.errors import GoalRefused
from underact2r_ros.identification.fit import Identified, fit
from underact2r_ros.identification.recording import Recording
from underact2r_ros.identification.settings import FitSettings
from underact2r_ros.planning.planner import Plan, PlanRequest, plan_joint_goal, plan_point_goal

# Vetting returns the predicted trajectory thinned to this many rows: the plan's poses, not every
# period (a 1 kHz rollout is ~20,000 rows, and unpickling them would cost the loop's process time).
PLAN_ROWS = 1000


@dataclass(frozen=True)
class VetJob:
    """Everything vetting needs.

    kind "joints": target = (q1d, q2d) rad; kind "point": target = (x, y) m with
    ee_tolerance (m). start = [q1, q2, dq1, dq2] (rad, rad/s) at stamp t_request (s).
    """

    ticket: int
    kind: str
    target: tuple[float, float]
    ee_tolerance: float | None
    start: tuple[float, float, float, float]
    t_request: float
    arm: ArmParams
    settings: ControllerSettings
    rate_hz: float
    max_legs: int = 1
    budget: float = 30.0
    max_rollouts: int = 300
    premove: bool = True  # PlanRequest.premove: False for the rest of a move planned again on the way


def vet(job: VetJob) -> Plan:
    """Plan the goal against the controller's model (planner.py: the single maneuver when it is
    predicted to succeed, else legs): the plan, its prediction's trajectory thinned to PLAN_ROWS; or
    raise GoalRefused."""
    v = job.start[2:]
    if not all(math.isfinite(u) for u in v):  # a JointState without velocity: the vetted start is at rest
        v = (0.0, 0.0)
    request = PlanRequest((job.start[0], job.start[1]), job.arm, job.settings, job.rate_hz,
                          start_velocity=(v[0], v[1]), max_legs=job.max_legs, budget=job.budget,
                          max_rollouts=job.max_rollouts, premove=job.premove)
    if job.kind == "joints":
        plan = plan_joint_goal(job.target, request)
    else:
        plan = plan_point_goal(job.target, request)
        fe = plan.prediction.outcome.final_error
        err = fe[2] if fe is not None else math.inf
        if job.ee_tolerance is not None and err > job.ee_tolerance:
            raise GoalRefused(f"predicted end-effector error {err:.3g} m exceeds tolerance {job.ee_tolerance:.3g} m")
    pred = plan.prediction
    plan.prediction = Prediction(pred.outcome, pred.trajectory.thinned(PLAN_ROWS))
    return plan


@dataclass(frozen=True)
class FitJob:
    """The fit of a finished ~/identify: its excitations' recordings, fitted together."""

    ticket: int
    recordings: tuple[Recording, ...]
    prior: ArmParams
    settings: FitSettings


def identify_fit(job: FitJob) -> Identified:
    return fit(job.recordings, job.prior, job.settings)
