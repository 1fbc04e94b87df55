"""The coast's search (ROS-free, pure): which throw stops link 2 at the goal's elbow (control/coast.py).

Where every other search of planner.py refuses a goal on a tilted belief, from a start at rest that holds link 2,
throws are tried: link 1 moves rest to rest to the goal's q1 (each way round where wrap_joint1 lets it) in throw
times THROW_TIMES apart, with each bump in BUMPS from the start, then after a carry of link 1 to each of CARRIES
attitudes around the circle (per bump, no bump first). Each throw is simulated on the belief as the controller
will run it (the coast's own law on the exact plant at the control rate, no estimator: a leg simulation, much
cheaper than a rollout of the controller); where link 2's rest passes the goal's elbow between two neighbouring
throw times, both resting and within EFFORT_SHARE of the effort limit, the time is bisected until link 2 rests
within TOLERANCE of it. The whole move (its settle, the coast, a Stage 2 of zero length) is then predicted and
judged like any plan, its throw time corrected by the secant where the controller's landing differs from the leg
simulation's. Angles in rad, times in s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from underact2r_ros.control.coast import Coast, CoastRun
from underact2r_ros.control.gravity_profile import EFFORT_SHARE
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.control.strategies import at_rest
from underact2r_ros.core.drive import lagged_arm
from underact2r_ros.core.model import ArmParams, wrap_angle
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.goals import holding_reason
from underact2r_ros.planning.plans import Plan, PlanRequest, rollout_settings
from underact2r_ros.planning.premove import vetted_reason
from underact2r_ros.planning.robust import perturbations, truth_reason
from underact2r_ros.planning.rollout import predict

THROW_TIMES = tuple(round(0.6 + 0.1 * k, 10) for k in range(31))
BUMPS = (0.0, 1.0, -1.0, 1.5, -1.5)
CARRIES = 16
# Link 2's rest within this of the goal's elbow ends the bisection (rad); a jump of the rest beyond JUMP between
# neighbouring throw times is link 2 going over the top, not a crossing.
TOLERANCE = 1e-4
JUMP = 0.6
BISECTIONS = 24
# Leg simulations per search (each a few seconds of arm at the control rate), and whole-move corrections per throw.
SIMULATIONS = 5000
CORRECTIONS = 3
MAX_THROW = 5.5


@dataclass(frozen=True)
class Landing:
    """Where a coast left the arm on the belief: q (rad) once both links rest (rested), the largest |τ| (N·m)."""

    q: tuple[float, float]
    peak: float
    rested: bool


def land(model: ArmParams, settings: ControllerSettings, rate_hz: float, start: tuple[float, float],
         coast: Coast) -> Landing:
    """The coast from start (at rest) simulated on the belief at rate_hz, the controller's coast law on the plant's
    own state, within the effort limit; stopped stage1a_timeout past its plan."""
    h = 1.0 / rate_hz
    plant = lagged_arm(model, start, lag=settings.drive_lag, max_substep=min(h, 4e-3))
    run = CoastRun(coast)
    run.begin(0.0, float(start[0]))
    lim, rest, peak = settings.effort_limit, settings.rest_velocity, 0.0
    end = run.allowed + settings.stage1a_timeout
    k = 0
    while k * h <= end:
        q1, q2, dq1, dq2 = plant.x
        # The controller's own rest test with exact sensors (no estimator), as it will run the coast.
        rested = at_rest("none", (False, False), dq1, dq2, rest)
        tau = run.torque(model, k * h, q1, q2, dq1, dq2, at_rest=rested, stuck2=dq2 == 0.0)
        if run.done:
            return Landing((q1, q2), peak, True)
        tau = max(-lim, min(lim, tau))
        peak = max(peak, abs(tau))
        plant.step(tau, h)
        k += 1
    x = plant.x
    return Landing((x[0], x[1]), peak, False)


def find_coasts(model: ArmParams, settings: ControllerSettings, rate_hz: float, start: tuple[float, float],
                goal: tuple[float, float], *, spent: Callable[[], bool]) -> Iterator[tuple[Coast, float]]:
    """Coasts whose leg simulation rests link 2 within TOLERANCE of goal's elbow, with the slope of that rest in the
    throw time (rad/s), from start (rad, at rest): throws from there with each bump of BUMPS, then per bump after
    each carry, the shortest carries first; until spent() (called before each simulation)."""
    share = EFFORT_SHARE * settings.effort_limit
    q1d, q2d = float(goal[0]), float(goal[1])

    def throws(q1: float) -> list[float]:
        short = wrap_angle(q1d - q1) if settings.wrap_joint1 else q1d - q1
        ways = [short] if not settings.wrap_joint1 else [short, short - math.copysign(2.0 * math.pi, short)]
        return [d for d in ways if abs(d) <= MAX_THROW]

    def miss(at: tuple[float, float], c: Coast) -> tuple[float, Landing]:
        g = land(model, settings, rate_hz, at, c)
        return wrap_angle(g.q[1] - q2d), g

    def fits(g: Landing) -> bool:
        return g.rested and g.peak <= share

    def scan(at: tuple[float, float], carry: float, bump: float) -> Iterator[tuple[Coast, float]]:
        for d in throws(at[0]):
            last: tuple[float, float, bool] | None = None
            for tt in THROW_TIMES:
                if spent():
                    return
                e, g = miss(at, Coast(d, tt, 0.0, bump))
                if last is not None and last[2] and fits(g) and last[1] * e <= 0.0 and abs(e - last[1]) < JUMP:
                    hit = refine(at, d, bump, last[0], last[1], tt, e)
                    if hit is not None:
                        yield Coast(d, hit[0], carry, bump), hit[1]
                last = (tt, e, fits(g))

    def refine(at: tuple[float, float], d: float, bump: float, ta: float, ea: float, tb: float,
               eb: float) -> tuple[float, float] | None:
        slope = (eb - ea) / (tb - ta)
        for _ in range(BISECTIONS):
            if abs(ea) <= TOLERANCE:
                return ta, slope
            if abs(eb) <= TOLERANCE:
                return tb, slope
            if spent():
                return None
            tm = 0.5 * (ta + tb)
            em, g = miss(at, Coast(d, tm, 0.0, bump))
            if not fits(g):
                return None
            if ea * em <= 0.0:
                tb, eb = tm, em
            else:
                ta, ea = tm, em
        return None

    steps = sorted((2.0 * math.pi * k / CARRIES for k in range(-CARRIES // 2 + 1, CARRIES // 2 + 1) if k),
                   key=abs)
    rests: dict[float, tuple[float, float] | None] = {}
    for bump in BUMPS:  # from the start first (the quickest moves), each bump
        yield from scan(start, 0.0, bump)
    for bump in BUMPS:  # then after every carry, the plainer throws first
        for carry in steps:
            if carry not in rests:
                if spent():
                    return
                g = land(model, settings, rate_hz, start, Coast(0.0, 1.0 / rate_hz, carry))
                rests[carry] = g.q if fits(g) and not holding_reason(model, g.q) else None
            at = rests[carry]
            if at is not None:
                yield from scan(at, carry, bump)


def with_coast(goal: tuple[float, float], request: PlanRequest, refused: GoalRefused, t0: float, *,
               saturation_limit: float) -> Plan:
    """The first coast found (:func:`find_coasts`) whose whole move succeeds and is vetted like any plan; under
    'prefer', where none is robust, the first that succeeds on the belief, marked fragile; else GoalRefused with the
    reasons. refused: the planner's refusal from the start; t0: when planning began (time.perf_counter(), s)."""
    model, start, rate_hz = request.model, request.start, request.rate_hz
    settings = rollout_settings(request.settings)
    used, sims, notes, wall_hit = refused.rollouts, 0, [], False
    fragile: Plan | None = None
    tolerance = 0.1 * request.settings.final_tolerance

    def spent() -> bool:
        nonlocal sims, wall_hit
        sims += 1
        wall_hit = wall_hit or time.perf_counter() - t0 > request.budget
        return sims > SIMULATIONS or used >= request.max_rollouts + refused.rollouts or wall_hit

    for coast, slope in find_coasts(model, settings, rate_hz, start, goal, spent=spent):
        for _ in range(CORRECTIONS + 1):
            # Recorded: the last of these is the plan's prediction, vetted as it is (its stops read the trajectory).
            whole = predict(start, goal, model, settings, rate_hz, coast=coast, saturation_limit=saturation_limit)
            used += 1
            e = wrap_angle(float(whole.trajectory.x[-1][1]) - goal[1])
            if abs(e) <= tolerance or slope == 0.0 or coast.throw_time - e / slope <= 0.0:
                break
            coast = Coast.of(coast.throw, coast.throw_time - e / slope, coast.carry, coast.bump)
        failed = truth_reason(whole.outcome, whole.trajectory.x[-1], goal, model, request.settings)
        if failed:
            notes.append(f"a coast thrown {coast.throw:+.3f} rad in {coast.throw_time:.3f} s: {failed}")
            continue
        why, used = vetted_reason(request, goal, whole, used, coast=coast)
        vetted = len(perturbations(model, request.settings, rate_hz))
        if not why:
            return Plan(goal, (), whole, used, time.perf_counter() - t0, vetted=vetted, coast=coast)
        notes.append(f"a coast {why}")
        if request.settings.vet_policy == "prefer" and fragile is None:
            fragile = Plan(goal, (), whole, used, 0.0, fragile=f"the coast {why}", coast=coast)
        if len(notes) >= 3:
            break
    if fragile is not None:
        return Plan(fragile.goal, (), fragile.prediction, used, time.perf_counter() - t0, fragile=fragile.fragile,
                    coast=fragile.coast)
    what = "; ".join(notes) if notes else f"none found in {min(sims, SIMULATIONS)} leg simulations"
    if wall_hit:
        what += f" (the planning wall-time limit of {request.budget:g} s was hit)"
    raise GoalRefused(f"{refused}; coasts: {what}", rollouts=used)
