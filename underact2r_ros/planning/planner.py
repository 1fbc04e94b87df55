"""Multi-leg plans (ROS-free, pure): reach goals the single two-stage maneuver cannot.

The direct maneuver fails when Stage 1a builds up more link-1 speed than Stage 1b can brake inside the
friction cone (link 1's internal dynamics during Stage 1a, q̈1 ≈ −(c3 sin q2d / m12) q̇1², grow without
bound when sin q2d · q̇1 < 0), or when Stage 1a does not converge in time. Both grow with the elbow
distance. A plan therefore splits the elbow's path into legs: each leg but the last places link 2 at a
waypoint (Stage 1a) and brakes link 1 wherever it is (Stage 1b); the last is the two-stage move to the
goal. Stage 1 does not depend on q1 (the arm is horizontal: q1 is cyclic), so only the elbow's path
matters. Two paths are tried: the short way round and the long way (which avoids the fold q2 = ±π, where
m12 = c2 + c3 cos q2 is smallest).

Search, per path: legs are predicted one at a time against the controller's model, each from the rest state the
previous one ends in (Stage 1 does not depend on q1, so a leg is a few seconds of rollout). A leg that fails for a
reason shorter legs cure (braking infeasible, a Stage-1a or Stage-1b timeout, link 2 slipping) is halved and the
search goes on from that leg; with max_legs legs, a failing leg gets its Stage-1a gain doubled (up to MAX_GAIN
times) instead. With the exact (Bhat-Bernstein) law a search leg is stopped at SEARCH_SLACK times its known settling
time plus 1 s: past that its torque is saturating. Any maneuver predicted, the direct one and a whole plan too,
fails as a Stage-1a timeout once its Stage 1a has spent SATURATION_LIMIT s at the effort limit (no effort margin:
such a maneuver breaks under any perturbation, and costs ten times a normal one to predict). The path that stays off
the fold is searched first; the other only if the first needed more than two legs, and only with fewer legs. The
plan found is then predicted as one move with the settings' own limits; that prediction is the plan. The direct
maneuver is always predicted first and kept when it succeeds, so a plan never slows a goal the direct maneuver
handles. Refused (GoalRefused, with each path's last reason) when no plan is found within max_legs legs and the
planning budget.

Every whole move predicted on the belief, the direct maneuver and each plan, is judged by the belief plant's truth
(robust.truth_reason): a held breakaway its plant counts below what the sensors see, a recovered slip, or a true
final error beyond final_tolerance fails it. A searched leg whose link 2 broke away so is split, and a plan that
failed only so is searched again from twice its legs.

On a tilted belief, where those paths find no plan, route.py searches legs whose brakes each land link 2 held, from
rest (where link 2 cannot rest at the start, the first leg catches it); each route found is predicted and judged as
a plan.

Robust vetting (settings.vet_uncertainty > 0, robust.py): a plan that succeeds on the belief is also run on
perturbed arms; a fragile one (it fails on one of them) is searched again along its path from twice its legs.
With no robust plan, vet_policy 'require' refuses the goal naming the arm that broke the last plan, and 'prefer'
keeps the first plan that succeeded on the belief, marked fragile.

Angles in rad, times in s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace

from underact2r_ros.control import laws
from underact2r_ros.control.settings import ControllerSettings, move_settings
from underact2r_ros.core.interfaces import Replan
from underact2r_ros.core.model import ArmParams, inverse_kinematics, wrap_angle
from underact2r_ros.core.native import picklable
from underact2r_ros.core.outcome import FaultKind
from underact2r_ros.core.trajectory import Prediction
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.coast_search import with_coast
from underact2r_ros.planning.goals import holding_reason

# Defined in plans.py (premove.py needs them too); the planner's own API, as before.
from underact2r_ros.planning.plans import Plan as Plan
from underact2r_ros.planning.plans import PlanRequest as PlanRequest
from underact2r_ros.planning.plans import rollout_settings
from underact2r_ros.planning.premove import settles, wanted, with_premove, with_settle
from underact2r_ros.planning.robust import breaking_reason, perturbations, stop_reason, truth_reason
from underact2r_ros.planning.rollout import predict
from underact2r_ros.planning.route import held, on_tilt, routes

# Faults that a shorter elbow leg can cure.
SPLITTABLE = (FaultKind.BRAKING_INFEASIBLE, FaultKind.STAGE1A_TIMEOUT, FaultKind.STAGE1B_TIMEOUT,
              FaultKind.LINK2_SLIPPED, FaultKind.MOVE_TIMEOUT)
HELD_BREAKAWAY = "link 2 broke away while held (the belief plant's count)"
# Stage-1a time limit while searching (s; the settings' own if shorter): a leg that has not converged by
# then is better split, and a search rollout that runs to a long timeout costs the budget. A plan that
# succeeds under it succeeds identically under the settings' own limit (the limit only ends a move).
SEARCH_STAGE1A_TIMEOUT = 10.0
# Legs are searched with the friction margin c raised by this fraction of F2 (at most to F2 / 2): each leg then
# ends with link 1 slow enough to brake with F2 that much lower than believed, slack for model error.
SEARCH_EXTRA_MARGIN = 0.2
# With the exact (Bhat-Bernstein) law, a search leg is stopped at this multiple of its settling time
# (plus 1 s): on the model the law settles on time unless the torque saturates.
SEARCH_SLACK = 1.5
# With max_legs legs, a failing leg gets a quicker Stage 1a (gain doubled, up to MAX_GAIN times): near
# the fold link 1 gathers speed against link 2's friction (F2 / m12 per second) for as long as Stage 1a
# lasts, however short the leg.
MAX_GAIN = 4.0
# Every maneuver the planner predicts is judged failed (a Stage-1a timeout: legs split, gains rise) once its Stage 1a
# has commanded the effort limit for this long in all (s). On the 1,600 pairs of bench_planner.py (recommended,
# 250 Hz) a Stage 1a that succeeds spends at most 4.0 s there, one that runs to its 30 s timeout at least 10.4 s; so
# no plan changes, and a hopeless saturating maneuver (link 2 whirling, ten accuracy substeps a period) ends early.
SATURATION_LIMIT = 6.0
# The longest leg of the long way round (a leg longer than π would be taken the other way by Stage 1a).
MAX_LEG = 0.9 * math.pi


def plan_joint_goal(goal: tuple[float, float], request: PlanRequest) -> Plan:
    """The quickest plan found to the joint goal (rad), or GoalRefused with the reasons.

    The returned prediction is one rollout of the whole plan (request.max_legs = 1: the direct
    maneuver only). With robust vetting (robust.py) the plan also holds on every perturbed arm; under vet_policy
    'prefer', when none does, the first plan that succeeds on the belief is returned with its fragile reason.
    """
    t0 = time.perf_counter()
    # A goal near its static friction may keep less margin (goal_margin_share): every prediction runs so, as the arm.
    request = replace(request, settings=move_settings(request.settings, request.model, goal))
    if request.max_legs > 1 and settles(request):
        return with_settle(goal, request, t0, plan_from=plan_joint_goal, saturation_limit=SATURATION_LIMIT)
    try:
        return _searched(goal, request, t0)
    except GoalRefused as exc:
        if not wanted(request, goal):
            raise
        # The last resort where pre-moves are searched (a tilted belief, held start and goal): link 1 throws link 2
        # into its rest (coast_search.py).
        return with_coast(goal, request, exc, t0, saturation_limit=SATURATION_LIMIT)


def _searched(goal: tuple[float, float], request: PlanRequest, t0: float) -> Plan:
    """The legs from the start, then (wanted) the pre-moves; GoalRefused with the reasons."""
    fallback: list[Plan] = []
    try:
        return _plan_joint_goal(goal, request, fallback)
    except GoalRefused as exc:
        if not wanted(request, goal):
            if fallback:
                return replace(fallback[0], rollouts=exc.rollouts, planning_time=time.perf_counter() - t0)
            raise
        # With only a fragile plan from the start, the pre-moves are searched for a robust one before it is kept.
        return with_premove(goal, request, exc, t0, plan_from=plan_joint_goal, saturation_limit=SATURATION_LIMIT,
                            fragile=fallback[0] if fallback else None)


def _plan_joint_goal(goal: tuple[float, float], request: PlanRequest, fallback: list[Plan]) -> Plan:
    """plan_joint_goal's search; fallback receives the plan 'prefer' would keep."""
    start, model, settings, rate_hz = request.start, request.model, request.settings, request.rate_hz
    settings = rollout_settings(settings)
    start_velocity, max_legs, budget = request.start_velocity, request.max_legs, request.budget
    t0 = time.perf_counter()
    # Legs are searched with a wider friction margin than they run with: a leg found so has slack for model error.
    # On a tilted base the legs are searched with the settings' own margin: a leg's end depends on q1 there (gravity),
    # so only legs braked exactly as the plan will brake them end where the next leg was searched from.
    margin = settings.margin if model.g2 or model.g1 else min(settings.margin + SEARCH_EXTRA_MARGIN * model.F2,
                                                              0.5 * model.F2)
    # Legs are searched with a fixed Stage-1b limit: the wider margin slows their stops, and a search that let
    # them run on would settle for slow legs (measured: moves of 10 s became 20 s on a level arm).
    search = replace(settings, stage1a_timeout=min(settings.stage1a_timeout, SEARCH_STAGE1A_TIMEOUT),
                     margin=max(settings.margin, margin), stop_grace=1.0)
    goal = (float(goal[0]), float(goal[1]))
    if not all(math.isfinite(v) for v in goal):
        raise GoalRefused(f"goal ({goal[0]!r}, {goal[1]!r}) is not finite")
    unholdable = holding_reason(model, goal)
    if unholdable:
        raise GoalRefused(unholdable)
    count = 0

    def leg(at: tuple[float, float], velocity: tuple[float, float], target: tuple[float, float],
            wps: Sequence[float] = (), place_only: bool = False, s: ControllerSettings | None = None,
            gains: Sequence[float] = ()) -> Prediction:
        nonlocal count
        count += 1
        searched = s is None  # a searched leg's end and outcome are all the search reads: its path is not recorded
        if s is None:
            s = search
            if settings.law == "bhat_bernstein" and not wps:
                # The exact law settles in a known time; a leg far past it is saturating: stop it early.
                g = settings.gain * (gains[0] if gains else 1.0)
                t1a = laws.stage1a_time(wrap_angle(target[1] - at[1]), settings.a, g)
                s = replace(search, stage1a_timeout=min(search.stage1a_timeout, SEARCH_SLACK * t1a + 1.0))
        return predict(at, target, model, s, rate_hz, start_velocity=velocity, waypoints=tuple(wps),
                       place_only=place_only, leg_gains=tuple(gains), saturation_limit=SATURATION_LIMIT,
                       record=not searched)

    wall_hit = False

    def spent() -> bool:
        nonlocal wall_hit
        if count >= request.max_rollouts:
            return True
        wall_hit = wall_hit or time.perf_counter() - t0 > budget
        return wall_hit

    # Robust vetting (robust.py): the plan, as the controller will run it, on arms a little off the belief.
    vets = perturbations(model, request.settings, rate_hz)

    def fragile(pred: Prediction, wps: tuple[float, ...], gains: tuple[float, ...]) -> str:
        nonlocal count
        # The arm a little off the belief whose joint-1 friction rises at a stop as far as stop_stiction allows.
        why = stop_reason(pred.trajectory, model, request.settings) if vets else ""
        if why:
            return why
        for p in vets:
            if spent():
                return f"the budget of {request.max_rollouts} rollouts was spent while vetting it"
            count += 1
            why = breaking_reason(p, start, goal, model, request.settings, rate_hz, start_velocity=start_velocity,
                                  waypoints=wps, leg_gains=gains)
            if why:
                return f"fails on an arm with {p.name}: {why}"
        return ""

    # Under vet_policy 'prefer', the first plan that succeeds on the belief, kept if no robust one is found.
    prefer = request.settings.vet_policy == "prefer"

    def verdict(pred: Prediction) -> str:
        """Why a whole move predicted on the belief fails by the belief plant's truth, or "": a plan whose link 2
        breaks away unseen on the very arm it was planned for is no plan."""
        return truth_reason(pred.outcome, pred.trajectory.x[-1], goal, model, request.settings)

    direct = leg(start, start_velocity, goal, s=settings)  # exactly the single maneuver's verdict
    direct_why = verdict(direct)
    if not direct_why:
        why = fragile(direct, (), ())
        if not why:
            return Plan(goal, (), direct, count, time.perf_counter() - t0, vetted=len(vets))
        if prefer:
            fallback.append(Plan(goal, (), direct, count, 0.0, fragile=f"the move {why}"))
        if max_legs <= 1:
            raise GoalRefused(f"the move succeeds on the belief but {why}", rollouts=count)
        notes = [f"direct: succeeds on the belief but {why}"]
    elif max_legs <= 1:
        raise GoalRefused(f"predicted to fail: {direct_why}", rollouts=count)
    else:
        notes = [f"direct: {direct_why}"]
    q2s = float(start[1])
    short = wrap_angle(goal[1] - q2s)
    paths = [("short way", short)]
    if short != 0.0:
        paths.append(("long way", short - math.copysign(2.0 * math.pi, short)))
    # The path that stays off the fold (q2 = ±π, where m12 is smallest) first.
    base = wrap_angle(q2s)
    paths.sort(key=lambda p: abs(base + p[1]) >= math.pi)

    def along(name: str, delta: float, n: int, cap: int) -> tuple[tuple[float, ...], tuple[float, ...], float] | None:
        """Legs along the path, from n even legs, split where they fail: (waypoints, gains, time) or None."""
        points = [q2s + delta * k / n for k in range(n + 1)]  # p0 = q2s .. pn = the goal's q2, unwrapped
        gains: list[float] = [1.0] * n  # per leg, the factor on the Stage-1a gain
        legs: list[Prediction] = []  # predicted legs of the current points, a valid prefix
        while True:
            while len(legs) < len(points) - 1 and (not legs or held(legs[-1])):
                if spent():
                    break
                k = len(legs)
                x = legs[-1].trajectory.x[-1] if legs else (start[0], start[1], *start_velocity)
                final = k == len(points) - 2
                target = goal if final else (float(x[0]), points[k + 1])
                legs.append(leg((float(x[0]), float(x[1])), (float(x[2]), float(x[3])), target,
                                place_only=not final, gains=(gains[k],)))
            if legs and len(legs) == len(points) - 1 and held(legs[-1]):
                notes.append(f"{name}: {len(legs)} legs")
                return tuple(points[1:-1]), tuple(gains), sum(p.outcome.maneuver_time for p in legs)
            if spent() or not legs or held(legs[-1]):
                notes.append(f"{name}: " + (
                    f"the planning wall-time limit of {budget:g} s was hit before the budget of "
                    f"{request.max_rollouts} rollouts (the machine is slow or loaded)" if wall_hit else
                    f"planning budget of {request.max_rollouts} rollouts spent"))
                return None
            k, o = len(legs) - 1, legs[-1].outcome
            why = f"{len(points) - 1} legs, leg {k + 1}: {o.reason or HELD_BREAKAWAY}"
            if o.fault_kind not in SPLITTABLE and not o.succeeded:
                notes.append(f"{name}: {why}")
                return None
            if len(points) - 1 < cap:
                points.insert(k + 1, 0.5 * (points[k] + points[k + 1]))
                gains.insert(k + 1, gains[k])
            elif gains[k] < MAX_GAIN:
                gains[k] *= 2.0  # no legs left: a quicker Stage 1a, less time for link 1 to gather speed
            else:
                notes.append(f"{name}: {why} ({cap} legs, gain x{MAX_GAIN:g})")
                return None
            del legs[k:]

    # Per path, the fewest legs to start from: even legs no longer than MAX_LEG, and after a plan that is
    # fragile (fails on a perturbed arm), twice its legs: shorter legs gather less speed and saturate less.
    least = {name: max(1, math.ceil(abs(delta) / MAX_LEG - 1e-9)) for name, delta in paths}
    if not direct_why and short != 0.0:
        least["short way"] = max(least["short way"], 2)
    while paths:
        found: list[tuple[float, tuple[float, ...], tuple[float, ...], str]] = []
        for name, delta in paths:
            cap = max_legs
            if found:
                if len(found[0][1]) <= 1:
                    break  # the first path needed at most two legs: the other will not be quicker
                cap = len(found[0][1])  # the other path only if it needs fewer legs
            if least[name] > cap:
                notes.append(f"{name}: needs more than {cap} legs")
                continue
            hit = along(name, delta, least[name], cap)
            if hit is not None:
                found.append((hit[2], hit[0], hit[1], name))
        retry = []
        for _, wps, leg_gains, name in sorted(found):
            # The plan as the controller will run it: one rollout of every leg, with the settings' own limits.
            pred = leg(start, start_velocity, goal, wps, s=settings, gains=leg_gains)
            failed = verdict(pred)
            if failed:
                notes.append(f"{len(wps) + 1}-leg plan failed as one move: {failed}")
            else:
                why = fragile(pred, wps, leg_gains)
                if not why:
                    return Plan(goal, wps, pred, count, time.perf_counter() - t0, leg_gains, len(vets))
                notes.append(f"{len(wps) + 1}-leg plan {why}")
                if prefer and not fallback:
                    fallback.append(Plan(goal, wps, pred, count, 0.0, leg_gains,
                                         fragile=f"the {len(wps) + 1}-leg plan {why}"))
            # Fragile, or failed only by the truth (link 2 broke away unseen): again from shorter legs. An elbow
            # that does not move has no path to split.
            if pred.outcome.succeeded and short != 0.0:
                least[name] = 2 * (len(wps) + 1)
                retry.append(name)
        paths = [p for p in paths if p[0] in retry and least[p[0]] <= max_legs and not spent()]
    # On a tilted belief, from rest: legs whose brakes each land link 2 held (route.py). A start where it cannot rest
    # (an arm let go there) is one Stage 1a starts from with link 2 already sliding: the first leg catches it.
    if on_tilt(model) and start_velocity == (0.0, 0.0) and not spent():
        def step(at: tuple[float, float], target: tuple[float, float], place: bool) -> Prediction:
            return leg(at, (0.0, 0.0), target, place_only=place)

        tried = 0
        for wps in routes(start, goal, model=model, margin=settings.margin, leg=step, spent=spent):
            if len(wps) + 1 > max_legs or spent():
                continue
            tried += 1
            pred = leg(start, start_velocity, goal, wps, s=settings)
            if verdict(pred):
                continue
            why = fragile(pred, wps, ())
            if not why:
                return Plan(goal, wps, pred, count, time.perf_counter() - t0, (), len(vets))
            if prefer and not fallback:
                fallback.append(Plan(goal, wps, pred, count, 0.0, fragile=f"the {len(wps) + 1}-leg route {why}"))
        notes.append(f"routes over held rests: {tried} found, none succeeded as one move" if tried else
                     "routes over held rests: none found")
    raise GoalRefused("no plan found: " + "; ".join(notes), rollouts=count)


def plan_point_goal(point: tuple[float, float], request: PlanRequest) -> Plan:
    """Plan to an end-effector point (m): each elbow solution directly, then, if neither succeeds, each
    planned (the budget shared); the quickest plan. GoalRefused with every solution's reason."""
    model, max_legs, budget = request.model, request.max_legs, request.budget
    used = 0  # rollouts, shared by every elbow and both rounds
    try:
        solutions = inverse_kinematics(model, float(point[0]), float(point[1]))
    except ValueError as exc:
        raise GoalRefused(str(exc)) from exc
    t0 = time.perf_counter()
    plans, reasons = [], []
    for legs in (1, max_legs) if max_legs > 1 else (1,):
        for q in solutions:
            left = budget - (time.perf_counter() - t0)
            try:
                plans.append(plan_joint_goal(q, replace(request, max_legs=legs, budget=max(left, 0.0),
                                                        max_rollouts=max(request.max_rollouts - used, 0))))
                used += plans[-1].rollouts
            except GoalRefused as exc:
                used += exc.rollouts
                if legs == max_legs or max_legs == 1:
                    reasons.append(f"elbow q2={q[1]:.4f} rad: {exc}")
        if any(not p.fragile for p in plans):
            break
    if not plans:
        raise GoalRefused("no joint solution is predicted to succeed: " + "; ".join(reasons), rollouts=used)
    best = min(plans, key=lambda p: (bool(p.fragile), p.prediction.outcome.maneuver_time))  # robust ones first
    best.planning_time = time.perf_counter() - t0
    return best


picklable(PlanRequest)


def replanner(goal: tuple[float, float], request: PlanRequest) -> Replan:
    """What a planned move to the joint goal (rad) is given to plan its rest again on a revised belief (the
    controller's ``disturbance_replan``, control/revision.py): the request's settings and budgets, from rest where
    the arm stopped, on the belief as revised."""

    def again(start: tuple[float, float], belief: ArmParams) -> tuple[Sequence[float], Sequence[float]]:
        # (A pre-move is a move of its own: the rest of a move is planned without one.)
        p = plan_joint_goal(goal, replace(request, start=start, model=belief, start_velocity=(0.0, 0.0),
                                          premove=False))
        return p.waypoints, p.gains

    return again
