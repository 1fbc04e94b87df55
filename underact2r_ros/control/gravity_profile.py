"""Stage 2 on a tilted base: the fastest rest-to-rest move of link 1 that keeps the held link 2 inside its cone
while gravity pushes it too (docs/real_arm.md).

With link 2 held at q2d, what acts on it is C = m12 q̈1 + k q̇1² + G2(q1), k = c3 sin q2d and G2(q1) =
g2 cos(q1 + q2d − φ); it must stay within ±L, L = F2 − c. Mirrored to a positive distance d (u = σ(q1 − q10),
w = σ q̇1, σ = sign s, k' = σ k, G' = σ G2), the bounds on the acceleration are

    (−L − k' w² − G'(u))/m12  <=  ü  <=  (L − k' w² − G'(u))/m12,

and the time-optimal move rides the upper bound from (0, 0) and the lower one into (d, 0) (the textbook profile's
Riccati closed forms, but G' varies along the way, so both curves are integrated: RK4 in time, the braking curve
backwards from the goal). They meet at the switch, found by bisection; the reference between knots is cubic
Hermite in position and speed, so q(T) = s and q̇1(T) = 0 exactly. Where gravity leaves no room to start, to pass
or to stop, the move is impossible with link 2 held: :class:`Unholdable` says where.

Units: rad, rad/s, rad/s², N·m, s.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass

from underact2r_ros.control.profiles import Profile, path_gravity, plan_stage2, plan_time_optimal, stage2_case
from underact2r_ros.core.model import ArmParams, centripetal, joint1_load, mass_matrix, sliding_friction, wrap_angle
from underact2r_ros.core.native import picklable

MAX_KNOTS = 20000
# The shifts of link 1 within its band (rad, nearest first) tried for where a swing to the goal's band starts.
SWING_SHIFTS = tuple(x for k in range(1, 13) for x in (-0.05 * k, 0.05 * k))
# Where gravity on link 2 leaves the tracker's reserve no room, the most of the room left that is kept for it.
RESERVE_SHARE = 0.5
# A Stage 2 whose fastest move needs more than the effort limit is planned slower, its feed-forward within this share
# of the limit: the rest is the tracker's to correct with.
EFFORT_SHARE = 0.9
Accel = Callable[[float, float], float]  # (u, w) -> ü


class Unholdable(ValueError):
    """Gravity on the held link 2 leaves no room for the Stage-2 move; the message says where."""


@dataclass(frozen=True)
class Curve:
    """One side of the move, tabulated at times x (s from its own end: the start for the accelerating side,
    the goal for the braking one): mirrored position u, speed w, acceleration a (forward time)."""

    x: tuple[float, ...]
    u: tuple[float, ...]
    w: tuple[float, ...]
    a: tuple[float, ...]
    sign: float  # +1: forward in time (accelerating side), −1: backwards from the goal (braking side)

    def at(self, x: float) -> tuple[float, float, float]:
        xs = self.x
        i = min(max(bisect_right(xs, x) - 1, 0), len(xs) - 2)
        h = xs[i + 1] - xs[i]
        s = (x - xs[i]) / h if h > 0.0 else 0.0
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        g = self.sign  # d/dx of u is g·w, of w is g·a
        u = h00 * self.u[i] + h10 * h * g * self.w[i] + h01 * self.u[i + 1] + h11 * h * g * self.w[i + 1]
        w = h00 * self.w[i] + h10 * h * g * self.a[i] + h01 * self.w[i + 1] + h11 * h * g * self.a[i + 1]
        a = self.a[i] + s * (self.a[i + 1] - self.a[i])
        return u, w, a


@dataclass(frozen=True)
class PhaseProfile(Profile):
    """The Stage-2 reference of :func:`plan_with_gravity`: the accelerating curve until t_switch, then the
    braking one."""

    rise: Curve | None = None
    fall: Curve | None = None
    t_switch: float = 0.0

    def _state(self, t: float) -> tuple[float, float, float]:
        sg = 1.0 if self.s > 0 else -1.0
        assert self.rise is not None and self.fall is not None
        u, w, a = self.rise.at(t) if t < self.t_switch else self.fall.at(self.T - t)
        return sg * u, sg * max(w, 0.0), sg * a


def _rk4(f: Accel, u: float, w: float, h: float, g: float) -> tuple[float, float]:
    """One RK4 step of (u̇, ẇ) = g (w, f(u, w)) (g = −1: backwards in time)."""
    k1u, k1w = g * w, g * f(u, w)
    k2u, k2w = g * (w + 0.5 * h * k1w), g * f(u + 0.5 * h * k1u, w + 0.5 * h * k1w)
    k3u, k3w = g * (w + 0.5 * h * k2w), g * f(u + 0.5 * h * k2u, w + 0.5 * h * k2w)
    k4u, k4w = g * (w + h * k3w), g * f(u + h * k3u, w + h * k3w)
    return u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u), w + h / 6.0 * (k1w + 2 * k2w + 2 * k3w + k4w)


def _crossing(f: Accel, u: float, w: float, dt: float, g: float, crossed: Callable[[float, float], bool]) -> float:
    """The step h in (0, dt] (s, to round-off: 60 halvings) at which one RK4 step from (u, w) first has crossed."""
    lo, hi = 0.0, dt
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if crossed(*_rk4(f, u, w, mid, g)):
            hi = mid
        else:
            lo = mid
    return hi


def _trace(f: Accel, u0: float, g: float, dt: float, stop: Callable[[float, float], bool]) -> list[list[float]]:
    """Knots [x, u, w] from (u0, 0) until stop(u, w), or while the speed stays positive."""
    knots = [[0.0, u0, 0.0]]
    x, u, w = 0.0, u0, 0.0
    while not stop(u, w):
        if len(knots) > MAX_KNOTS:
            raise Unholdable("the Stage-2 move with gravity on link 2 does not end (too slow to plan)")
        u, w = _rk4(f, u, w, dt, g)
        x += dt
        knots.append([x, u, w])
        if w <= 0.0:
            break
    return knots


def plan_with_gravity(p: ArmParams, s: float, q2d: float, margin: float, q10: float,
                      reserve: float = 0.0, *, push_room: bool = True, effort: float = math.inf) -> PhaseProfile:
    """The time-optimal Stage 2 from q10 by s (rad) with link 2 held at q2d against gravity; Unholdable if none.

    reserve (N·m): the cone's room kept for the tracker, but nowhere more than RESERVE_SHARE of what gravity on
    link 2 leaves of F2 − c there: where gravity takes most of the cone the move still plans, and the tracker keeps
    some room to correct everywhere (a move planned on the cone's very edge cannot shed a tracking error). With
    push_room, where link 1's centripetal push offsets gravity (a swing), of what the two leave together if more.
    effort (N·m): the most |feed-forward torque| on joint 1 (its inertia, friction, gravity and ripple): the move is
    also bounded by it, and Unholdable where it leaves no acceleration inside link 2's cone."""
    case = stage2_case(s, q2d)
    if s == 0.0:
        return PhaseProfile(s=0.0, q2d=q2d, T=0.0, case=0)
    sg = 1.0 if s > 0 else -1.0
    d, lim = abs(s), p.F2 - margin
    m = mass_matrix(p, q2d)
    m11, m12 = m[0], m[1]
    kp = sg * centripetal(p, q2d)
    base = q10 + q2d - p.gravity_phase

    def grav(u: float) -> float:
        return sg * p.g2 * math.cos(base + sg * u)

    def edge(u: float, w: float) -> float:
        if reserve <= 0.0:
            return lim
        # The room gravity leaves, or where link 1's centripetal push offsets it (a swing) the room they leave.
        g = grav(u)
        room = max(lim - abs(g), lim - abs(g + kp * w * w)) if push_room else lim - abs(g)
        return lim - min(reserve, RESERVE_SHARE * max(0.0, room))

    where = f"Stage 2 from q1 = {q10:.4f} rad by {s:.4f} rad with link 2 held at {q2d:.4f} rad"

    def drag(u: float, w: float) -> float:
        # Mirrored, what joint 1's torque must give beyond m11 ü: σ τ = m11 ü + friction + b1 w + σ (G1 − ripple).
        return sliding_friction(p, w, 0.0)[0] + p.b1 * w + sg * joint1_load(p, q10 + sg * u, q2d)

    def high(u: float, w: float) -> float:
        return (edge(u, w) - kp * w * w - grav(u)) / m12

    def low(u: float, w: float) -> float:
        return (-edge(u, w) - kp * w * w - grav(u)) / m12

    def up(u: float, w: float) -> float:
        a = high(u, w)
        return a if effort == math.inf else min(a, (effort - drag(u, w)) / m11)

    def down(u: float, w: float) -> float:
        a = low(u, w)
        return a if effort == math.inf else max(a, (-effort - drag(u, w)) / m11)

    if effort < math.inf:
        start, stop = up(0.0, 0.0), down(d, 0.0)
        if start <= 0.0 < high(0.0, 0.0) or low(d, 0.0) < 0.0 <= stop:
            raise Unholdable(f"{where}: the effort limit ({effort:.4g} N·m) leaves link 1 no torque to "
                             f"{'start' if start <= 0.0 else 'stop'} against its friction and gravity")
    if up(0.0, 0.0) <= 0.0:
        raise Unholdable(f"{where}: gravity on link 2 ({sg * grav(0.0):.4g} N·m) leaves no room to start link 1 "
                         f"within F2 - c = {lim:.4g} N·m")
    if down(d, 0.0) >= 0.0:
        raise Unholdable(f"{where}: gravity on link 2 ({sg * grav(d):.4g} N·m) leaves no room to stop link 1 at "
                         f"the goal within F2 - c = {lim:.4g} N·m")
    # The textbook move with the mean coupling room sets the step: a few hundred knots per move.
    t_est = plan_time_optimal(p, s, q2d, margin).T
    dt = min(0.02, max(1e-4, t_est / 400.0))
    fall = _trace(down, d, -1.0, dt, lambda u, w: u <= 0.0)
    if fall[-1][2] <= 0.0 and len(fall) > 1:
        raise Unholdable(f"{where}: gravity on link 2 leaves no room to brake link 1 before q1 = "
                         f"{q10 + sg * fall[-1][1]:.4f} rad")
    fu = [k[1] for k in reversed(fall)]  # increasing u
    fw = [k[2] for k in reversed(fall)]

    def gap(u: float, w: float) -> float:
        """Speed above the braking curve at u (> 0: past the switch)."""
        if u >= fu[-1]:
            return w
        j = min(max(bisect_right(fu, u) - 1, 0), len(fu) - 2)
        r = (u - fu[j]) / (fu[j + 1] - fu[j]) if fu[j + 1] > fu[j] else 0.0
        return w - (fw[j] + r * (fw[j + 1] - fw[j]))

    rise = [[0.0, 0.0, 0.0]]
    u, w, x = 0.0, 0.0, 0.0
    while True:
        u1, w1 = _rk4(up, u, w, dt, 1.0)
        if gap(u1, w1) >= 0.0 or u1 >= d:
            break
        if w1 <= 0.0:
            raise Unholdable(f"{where}: gravity on link 2 stops link 1 near q1 = {q10 + sg * u1:.4f} rad before "
                             "it can pass")
        u, w, x = u1, w1, x + dt
        rise.append([x, u, w])
        if len(rise) > MAX_KNOTS:
            raise Unholdable(f"{where}: the move does not end (too slow to plan)")
    # Bisection on the last step for the switch: the accelerating curve meets the braking one.
    hi = _crossing(up, u, w, dt, 1.0, lambda um, wm: gap(um, wm) >= 0.0 or um >= d)
    us, ws = _rk4(up, u, w, hi, 1.0)
    t1 = x + hi
    rise.append([t1, us, ws])
    # The braking curve from the goal back to the switch point: the same bisection in its own time.
    fall_knots = [k for k in fall if k[1] > us]
    last = fall_knots[-1]
    hi = _crossing(down, last[1], last[2], dt, -1.0, lambda ub, _w: ub <= us)
    ub, wb = _rk4(down, last[1], last[2], hi, -1.0)
    fall_knots.append([last[0] + hi, ub, wb])
    t2 = last[0] + hi

    def curve(knots: list[list[float]], f: Accel, g: float) -> Curve:
        return Curve(tuple(k[0] for k in knots), tuple(k[1] for k in knots), tuple(k[2] for k in knots),
                     tuple(f(k[1], k[2]) for k in knots), g)

    rising, falling = curve(rise, up, 1.0), curve(fall_knots, down, -1.0)
    if effort < math.inf:
        # Above some speed the effort cannot brake link 1 as hard as the centripetal push on link 2 asks: the braking
        # curve traced back from the goal passes there, the move must not (its knots, at least, stay in the cone).
        for c in (rising, falling):
            for u, w, a in zip(c.u, c.w, c.a, strict=True):
                if not low(u, w) - 1e-9 <= a <= high(u, w) + 1e-9:
                    raise Unholdable(f"{where}: the effort limit ({effort:.4g} N·m) leaves link 1 no acceleration "
                                     f"inside link 2's cone at q1 = {q10 + sg * u:.4f} rad, {sg * w:.4f} rad/s")
    return PhaseProfile(s=s, q2d=q2d, T=t1 + t2, case=case, rise=rising, fall=falling, t_switch=t1)


def stage2_on_tilt(p: ArmParams, s: float, q2d: float, margins: tuple[float, ...], q10: float,
                   profile: str, *, turn: bool = False, plain: bool = True,
                   effort_limit: float | None = None) -> Profile:
    """:func:`stage2_one_way` by s (within effort_limit where it can be); where gravity leaves it no room and
    ``turn`` (link 1 free to turn: wrap_joint1), the other way round, by s − 2π·sign(s). Held link 2 cannot climb
    from one of its rests' bands to the other's by the short way at a fold, but the other way round the centripetal
    push of a fast link 1 carries it up against gravity (docs/real_arm.md); Unholdable naming both ways when neither
    leaves room."""
    try:
        return stage2_one_way(p, s, q2d, margins, q10, profile, plain=plain, effort_limit=effort_limit)
    except Unholdable as exc:
        if not turn or s == 0.0 or p.g2 == 0.0 or p.textbook:
            raise
        short = str(exc)
    try:
        return stage2_one_way(p, s - math.copysign(2.0 * math.pi, s), q2d, margins, q10, profile, plain=plain,
                              effort_limit=effort_limit)
    except Unholdable as exc:
        raise Unholdable(f"{short}; the other way round: {exc}") from None


def stage2_or_swing(p: ArmParams, q10: float, q1d: float, s: float, q2d: float, margins: tuple[float, ...],
                    profile: str, *, turn: bool, swing: bool, effort_limit: float) -> tuple[Profile, float | None]:
    """The Stage-2 profile from q10 by s (:func:`stage2_on_tilt`) and None; where gravity leaves it no room and
    ``swing`` is allowed, the profile to where a swing up to the goal's q1d starts (:func:`swing_start`) and that q1
    (rad); Unholdable if neither."""
    try:
        return stage2_on_tilt(p, s, q2d, margins, q10, profile, turn=turn, effort_limit=effort_limit), None
    except Unholdable:
        to = swing_start(p, q10, q1d, q2d, margins, profile, effort_limit=effort_limit) if swing else None
        if to is None:
            raise
    return stage2_one_way(p, to - q10, q2d, margins, q10, profile, effort_limit=effort_limit), to


def swing_start(p: ArmParams, q10: float, q1d: float, q2d: float, margins: tuple[float, ...], profile: str, *,
                effort_limit: float) -> float | None:
    """Where a Stage 2 that gravity leaves no room for from q10 can start its swing instead (rad), or None.

    Link 2 held at q2d, link 1 at rest at q10, in a band of attitudes that holds link 2 but not the goal's (q1d): the
    swing up to the goal's band (:func:`stage2_on_tilt` the other way round) starts from few of the band's rests. The
    first of SWING_SHIFTS (nearest first) whose short Stage 2 within the band and whose swing from there both plan
    within effort_limit (N·m) is returned: a Stage 2 to it, then one to the goal (the controller's)."""
    for shift in SWING_SHIFTS:
        q1v = q10 + shift
        try:
            # (Only with the reserve kept where the push offsets gravity: a swing on the edge breaks link 2 away.)
            first = stage2_one_way(p, shift, q2d, margins, q10, profile, plain=False, effort_limit=effort_limit)
            swing = stage2_on_tilt(p, wrap_angle(q1d - q1v), q2d, margins, q1v, profile, turn=True, plain=False,
                                   effort_limit=effort_limit)
        except Unholdable:
            continue
        if not first.effort_reason(p, effort_limit) and not swing.effort_reason(p, effort_limit):
            return q1v
    return None


def stage2_one_way(p: ArmParams, s: float, q2d: float, margins: tuple[float, ...], q10: float,
                   profile: str, *, plain: bool = True, effort_limit: float | None = None) -> Profile:
    """The Stage-2 profile from q10 (rad) by s for this belief: the textbook one without gravity on link 2;
    with it, the time-optimal move against gravity (:func:`plan_with_gravity`) or the paper's move with gravity's
    largest pull taken off the cone. margins (N·m): tried in turn (a feedback tracker's reserve, then the margin
    alone, and with ``plain`` that margin with the reserve gravity alone leaves); Unholdable when none leaves room.
    effort_limit (N·m): where the time-optimal move's feed-forward needs more, the move planned within EFFORT_SHARE
    of it instead, slower (:func:`plan_with_gravity`'s effort bound); the fast one where none is found (the caller's
    effort check then names what it needs)."""
    fast = _one_way(p, s, q2d, margins, q10, profile, plain=plain)
    if effort_limit is None or profile != "time_optimal" or not fast.effort_reason(p, effort_limit):
        return fast
    try:
        slow = _one_way(p, s, q2d, margins, q10, profile, plain=plain, effort=EFFORT_SHARE * effort_limit)
    except Unholdable:
        return fast
    return fast if slow.effort_reason(p, effort_limit) else slow


def _one_way(p: ArmParams, s: float, q2d: float, margins: tuple[float, ...], q10: float, profile: str, *,
             plain: bool, effort: float = math.inf) -> Profile:
    if p.g2 == 0.0 or p.textbook:
        if effort == math.inf:
            return plan_stage2(p, s, q2d, margins[0], profile)
        return plan_with_gravity(p, s, q2d, margins[0], q10, effort=effort)  # no gravity: the effort bound alone
    reason = ""
    # After the reserve as a margin: the margin alone, with a reserve kept wherever gravity (or gravity and link 1's
    # push) leaves room, then (a reserve the push's room leaves no brake for) wherever gravity alone does.
    again = plain and profile == "time_optimal"
    tries = [(m, push) for m in margins for push in ((True, False) if again and m != margins[0] else (True,))]
    for margin, push in tries:
        try:
            if profile == "time_optimal":
                return plan_with_gravity(p, s, q2d, margin, q10, margins[0] - margin, push_room=push, effort=effort)
            grav = path_gravity(p, q10, s, q2d)
            if margin + grav < 0.9 * p.F2:
                return plan_stage2(p, s, q2d, margin + grav, profile)
            raise Unholdable(f"gravity on link 2 (tilted base) reaches {grav:.4g} N·m along the Stage-2 path from "
                             f"q1 = {q10:.4f} rad by {s:.4f} rad: it leaves less than a tenth of F2 - c = "
                             f"{p.F2 - margin:.4g} N·m to move link 1")
        except Unholdable as exc:
            reason = str(exc)
    raise Unholdable(reason)


picklable(Curve, PhaseProfile)
