"""Many moves at once: plan and predict a list of start/goal pairs, for studies, benchmarks and the compiled-loop check.

Each pair is planned exactly as the move service plans it (:func:`plan_joint_goal`, a deterministic rollout budget)
and its plan predicted on the controller's model; a refusal is a result, not an exception. The loop over pairs runs
inside the compiled modules when they are built (docs/speed.md), so a pair costs its rollouts and nothing more;
``workers`` > 1 spreads the pairs over that many processes (results in the order of the pairs, identical to one
process's).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.native import picklable
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal

Pair = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class MoveResult:
    """One pair's plan and predicted move. outcome: "success", "fault" or "refused"; reason: the fault's or the
    refusal's; stage_times: (name, start s, end s) per stage, from the move's start; final_state: (q1, q2, dq1,
    dq2) rad, rad/s at the end (the start for a refusal); legs and rollouts: the plan's; maneuver_time (s)."""

    start: tuple[float, float]
    goal: tuple[float, float]
    outcome: str
    reason: str
    stage_times: tuple[tuple[str, float, float], ...]
    final_state: tuple[float, float, float, float]
    legs: int
    rollouts: int
    maneuver_time: float


def plan_move(pair: Pair, model: ArmParams, settings: ControllerSettings, rate_hz: float, *,
              max_legs: int = 24, max_rollouts: int = 300) -> MoveResult:
    """Plan and predict one pair (rad); see the module's docstring."""
    start, goal = pair
    request = PlanRequest(start=start, model=model, settings=settings, rate_hz=rate_hz, max_legs=max_legs,
                          max_rollouts=max_rollouts)
    try:
        plan = plan_joint_goal(goal, request)
    except GoalRefused as exc:
        return MoveResult(start, goal, "refused", str(exc), (), (start[0], start[1], 0.0, 0.0), 0, 0, math.nan)
    o, traj = plan.prediction.outcome, plan.prediction.trajectory
    t0 = float(traj.t[0])
    stages = tuple((s.name, s.t_start - t0, math.nan if s.t_end is None else s.t_end - t0) for s in o.stages)
    x = traj.x[-1]
    return MoveResult(start, goal, o.outcome, o.reason, stages, (float(x[0]), float(x[1]), float(x[2]), float(x[3])),
                      plan.legs, plan.rollouts, o.maneuver_time)


def _plan_chunk(args: tuple[list[Pair], ArmParams, ControllerSettings, float, int, int]) -> list[MoveResult]:
    pairs, model, settings, rate_hz, max_legs, max_rollouts = args
    return [plan_move(p, model, settings, rate_hz, max_legs=max_legs, max_rollouts=max_rollouts) for p in pairs]


def plan_moves(pairs: Sequence[Pair], model: ArmParams, settings: ControllerSettings, rate_hz: float, *,
               workers: int = 1, max_legs: int = 24, max_rollouts: int = 300) -> list[MoveResult]:
    """plan_move for every pair, in order; workers > 1: that many processes (each a contiguous share of pairs)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    pairs = [((float(s[0]), float(s[1])), (float(g[0]), float(g[1]))) for s, g in pairs]
    if workers == 1 or len(pairs) < 2:
        return _plan_chunk((pairs, model, settings, rate_hz, max_legs, max_rollouts))
    import multiprocessing

    n = min(workers, len(pairs))
    # Interleaved shares (pair i to process i mod n) even out long and short moves; put back in order after.
    shares = [pairs[k::n] for k in range(n)]
    with multiprocessing.get_context("spawn").Pool(n) as pool:
        done = pool.map(_plan_chunk, [(s, model, settings, rate_hz, max_legs, max_rollouts) for s in shares])
    return [done[i % n][i // n] for i in range(len(pairs))]


picklable(MoveResult)
