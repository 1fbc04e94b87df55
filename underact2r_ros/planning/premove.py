"""Pre-moves on a tilted base (ROS-free, pure): link 1 moved alone first, the elbow held, then the planned move.

Stage 1a accelerates link 1 against link 2's friction in the direction the elbow's motion sets, so a Stage-1b brake
pulls link 2 the way the elbow moved in Stage 1a. Where gravity on link 2 pulls that way too (link 2 was moved
uphill from its band's centre), the brake has F2 − c − |G2| of room, and less as link 1 carries the attitude
θ = q1 + q2 further uphill; where gravity pulls the other way it has F2 − c + |G2|. A move of link 1 alone first
(a two-stage move whose elbow stays where it is: only its Stage 2 moves), carrying θ across its band's centre,
turns the one into the other (RESULTS §4aa).

Where every other search of planner.py refuses a goal on a tilted belief from a start at rest that holds link 2,
the pre-moves of STEPS are tried in turn (the coarse ones first, then finer ones with a share of the rollout budget),
each to a rest that holds link 2: the pre-move is predicted on the belief, the goal is planned as ever from the rest
it ends in, and the whole move (pre-move and plan as one prediction, the controller's ``via``) is judged like any
plan. Angles in rad.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import replace

import numpy as np

from underact2r_ros.control.coast import Coast
from underact2r_ros.control.controller import falling
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.trajectory import Prediction
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.goals import holding_reason
from underact2r_ros.planning.plans import Plan, PlanRequest, rollout_settings
from underact2r_ros.planning.robust import breaking_reason, perturbations, stop_reason, truth_reason
from underact2r_ros.planning.rollout import predict
from underact2r_ros.planning.route import on_tilt

# The pre-moves of link 1 tried (rad, from the start's q1, in turn): within a band's half-width at a known 1° tilt
# first, then a full radian either way (COARSE, RESULTS §4aa), each plan from their rests with the request's rollout
# budget; then every other FINE step up to REACH either way, the shortest first, each plan with FINE_SHARE of that
# budget and all of them together with at most FINE_BUDGETS budgets. Whether a plan exists from a pre-move's rest
# changes within a tenth of a radian (where a brake lands is sensitive to where Stage 1a starts under gravity); a
# plan there, where there is one, takes few rollouts and a refusal most of the budget (RESULTS §4af). The coarse
# steps come first so that every plan they found is the plan still.
COARSE = (-0.6, -0.4, -0.2, 0.2, 0.4, 0.6, -1.0, 1.0)
FINE = 0.05
REACH = 1.2
FINE_SHARE = 0.5
FINE_BUDGETS = 8
STEPS = COARSE + tuple(s for k in range(1, round(REACH / FINE) + 1) for s in (round(-k * FINE, 10), round(k * FINE, 10))
                       if s not in COARSE)


def wanted(request: PlanRequest, goal: tuple[float, float]) -> bool:
    """Whether pre-moves are searched: asked for (request.premove), in a planned move (more than one leg allowed:
    a request for the single maneuver, or a point goal's first round over its elbows, gets none), on a tilted belief,
    from a start at rest that holds link 2, to a goal that does."""
    model = request.model
    return (request.premove and request.max_legs > 1 and on_tilt(model) and request.start_velocity == (0.0, 0.0)
            and not holding_reason(model, request.start) and not holding_reason(model, goal))


def vias(model: ArmParams, start: tuple[float, float]) -> Iterator[tuple[float, bool]]:
    """The q1 (rad) of each pre-move to try from start, in turn, those whose rest holds link 2; each with whether it
    is a fine step (a share of the rollout budget)."""
    for k, step in enumerate(STEPS):
        via = float(start[0]) + step
        if not holding_reason(model, (via, float(start[1]))):
            yield via, k >= len(COARSE)


def settles(request: PlanRequest) -> bool:
    """Whether the controller will settle first (its ``settle_start``): a tilted belief, a start at rest where link 2
    cannot rest."""
    model = request.model
    return (request.settings.settle_start and on_tilt(model) and request.start_velocity == (0.0, 0.0)
            and falling(model, *request.start))


def with_settle(goal: tuple[float, float], request: PlanRequest, t0: float, *,
                plan_from: Callable[[tuple[float, float], PlanRequest], Plan], saturation_limit: float) -> Plan:
    """From a start where link 2 cannot rest, the controller first lets it swing to rest (controller.py, SETTLE): the
    rest is predicted on the belief, the goal planned from it as from any held start (plan_from: the planner), and
    the whole move, settle and plan as one prediction, judged and vetted like any plan; else GoalRefused with the
    reason. t0: when planning began (time.perf_counter(), s); saturation_limit: as the planner's (s)."""
    model, start, rate_hz = request.model, request.start, request.rate_hz
    settings = rollout_settings(request.settings)
    pre = predict(start, goal, model, settings, rate_hz, saturation_limit=saturation_limit)
    spans = pre.outcome.stages
    if not spans or spans[0].name != "SETTLE" or spans[0].t_end is None:
        raise GoalRefused(f"link 2 cannot rest at the start ({start[0]:.4f}, {start[1]:.4f}) rad, and on the belief it "
                          f"does not come to rest there: {pre.outcome.reason or 'the settle did not end'}",
                          rollouts=1)
    tr = pre.trajectory
    k = min(int(np.searchsorted(tr.t, spans[0].t_end)), len(tr.t) - 1)
    rest = (float(tr.x[k, 0]), float(tr.x[k, 1]))
    where = f"from where link 2 comes to rest after the start ({rest[0]:.4f}, {rest[1]:.4f}) rad"
    try:
        plan = plan_from(goal, replace(request, start=rest, budget=request.budget - (time.perf_counter() - t0)))
    except GoalRefused as exc:
        raise GoalRefused(f"{where}: {exc}", rollouts=exc.rollouts + 1) from None
    whole, why, used = judged(request, goal, plan, 1 + plan.rollouts, saturation_limit=saturation_limit)
    kept = _kept(request, goal, plan, whole, why, used, after="a settle", via=plan.via)
    if kept is not None:
        return replace(kept, planning_time=time.perf_counter() - t0)
    raise GoalRefused(f"{where}, {plan.legs} legs: {why}", rollouts=used)


def judged(request: PlanRequest, goal: tuple[float, float], plan: Plan, used: int, *, saturation_limit: float,
           via: float | None = None) -> tuple[Prediction, str, int]:
    """The whole move from request.start (the controller's own settle included) predicted with plan's legs and via
    (or the one given), and why it fails by the truth or on a perturbed arm ("" if it does not); with the rollouts
    used so far, counting these."""
    model, start, rate_hz = request.model, request.start, request.rate_hz
    settings = rollout_settings(request.settings)
    via = plan.via if via is None else via
    whole = predict(start, goal, model, settings, rate_hz, waypoints=plan.waypoints, leg_gains=plan.gains, via=via,
                    saturation_limit=saturation_limit, coast=plan.coast)
    why, used = vetted_reason(request, goal, whole, used + 1, waypoints=plan.waypoints, gains=plan.gains, via=via,
                              coast=plan.coast)
    return whole, why, used


def vetted_reason(request: PlanRequest, goal: tuple[float, float], whole: Prediction, used: int, *,
                  waypoints: tuple[float, ...] = (), gains: tuple[float, ...] = (), via: float | None = None,
                  coast: Coast | None = None) -> tuple[str, int]:
    """Why the whole move from request.start (whole: its prediction on the belief, with these legs) fails by the truth
    or on a perturbed arm ("" if it does not), with the rollouts used so far, counting the vetting's."""
    model, start, rate_hz = request.model, request.start, request.rate_hz
    why = truth_reason(whole.outcome, whole.trajectory.x[-1], goal, model, request.settings)
    vets = perturbations(model, request.settings, rate_hz)
    if not why:
        why = stop_reason(whole.trajectory, model, request.settings) if vets else ""
        for p in vets if not why else ():
            used += 1
            why = breaking_reason(p, start, goal, model, request.settings, rate_hz, waypoints=waypoints,
                                  leg_gains=gains, via=via, coast=coast)
            if why:
                why = f"fails on an arm with {p.name}: {why}"
                break
    return why, used


def _kept(request: PlanRequest, goal: tuple[float, float], plan: Plan, whole: Prediction, why: str, used: int, *,
          after: str, via: float | None) -> Plan | None:
    """The whole move (whole: its prediction; why: why it fails, "" if it does not, :func:`judged`) as the plan, after
    what comes first (after: "a settle", "a pre-move"), or None: kept when it holds, and under 'prefer' marked
    fragile when it does not."""
    # 'prefer' keeps a move that holds on the belief but fails on a perturbed arm, never one failing on the belief.
    failed = truth_reason(whole.outcome, whole.trajectory.x[-1], goal, request.model, request.settings)
    if why and (request.settings.vet_policy != "prefer" or failed):
        return None
    vetted = 0 if why else len(perturbations(request.model, request.settings, request.rate_hz))
    return Plan(goal, plan.waypoints, whole, used, 0.0, plan.gains, vetted,
                f"the move after {after} {why}" if why else "", via, plan.coast)


def with_premove(goal: tuple[float, float], request: PlanRequest, refused: GoalRefused, t0: float, *,
                 plan_from: Callable[[tuple[float, float], PlanRequest], Plan], saturation_limit: float,
                 fragile: Plan | None = None) -> Plan:
    """The first pre-move (STEPS) from whose rest a plan is found and whose whole move succeeds and is vetted like
    any plan; under 'prefer', where none is robust, ``fragile`` (a plan the search from the start kept, marked
    fragile) or else the first pre-move's that succeeds on the belief, marked fragile; else GoalRefused with the
    reasons. plan_from: the planner (planner.plan_joint_goal), asked without pre-moves from each pre-move's rest
    (the rollouts add up); refused: its refusal from the start; t0: when planning began (time.perf_counter(), s);
    saturation_limit: as the planner's (s)."""
    used, notes = refused.rollouts, []
    fine_left, fine_tried = FINE_BUDGETS * request.max_rollouts, 0
    for via, fine in vias(request.model, request.start):
        left = request.budget - (time.perf_counter() - t0)
        if left <= 0.0:
            notes.append(f"the planning budget of {request.budget:g} s was spent")
            break
        if fine and fine_left <= 0:
            notes.append(f"{fine_tried} finer pre-moves, their {FINE_BUDGETS} rollout budgets spent")
            break
        rollouts = min(max(1, int(FINE_SHARE * request.max_rollouts)), fine_left) if fine else request.max_rollouts
        plan, why, spent = _after(goal, replace(request, budget=left, max_rollouts=rollouts), via, used,
                                  plan_from=plan_from, saturation_limit=saturation_limit)
        if fine:
            fine_left -= spent - used
            fine_tried += 1
        used = spent
        if plan is not None and not plan.fragile:
            return replace(plan, rollouts=used, planning_time=time.perf_counter() - t0)
        # A fragile plan is kept for the end: a pre-move further on may find a robust one (RESULTS §4ah).
        fragile = fragile or plan
        if not fine and plan is None:
            notes.append(f"q1 -> {via:.3f}{why}")
    if fragile is not None:
        return replace(fragile, rollouts=used, planning_time=time.perf_counter() - t0)
    raise GoalRefused(f"{refused}; pre-moves of link 1: " + ("; ".join(notes) or "none holds link 2"), rollouts=used)


def _after(goal: tuple[float, float], request: PlanRequest, via: float, used: int, *,
           plan_from: Callable[[tuple[float, float], PlanRequest], Plan],
           saturation_limit: float) -> tuple[Plan | None, str, int]:
    """The plan of one pre-move to q1 = via (rad) and why there is none (": ...", "" with a plan), with the rollouts
    used so far counting its own. The plan from the pre-move's rest has request's budgets (request.budget: the wall
    time left, s)."""
    model, start, rate_hz = request.model, request.start, request.rate_hz
    pre = predict(start, (via, start[1]), model, rollout_settings(request.settings), rate_hz,
                  saturation_limit=saturation_limit, record=False)
    used += 1
    x = pre.trajectory.x[-1]
    why = truth_reason(pre.outcome, x, (via, start[1]), model, request.settings)
    if why:
        return None, f": {why}", used
    try:
        plan = plan_from(goal, replace(request, start=(float(x[0]), float(x[1])), premove=False))
    except GoalRefused as exc:
        return None, ": refused from there", used + exc.rollouts
    whole, why, used = judged(request, goal, plan, used + plan.rollouts, saturation_limit=saturation_limit, via=via)
    kept = _kept(request, goal, plan, whole, why, used, after="a pre-move", via=via)
    return kept, "" if kept is not None else f" then {plan.legs} legs: {why}", used
