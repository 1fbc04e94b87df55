"""Control laws of the two-stage method (docs/DESIGN.md §3) as pure functions.

Angles in rad, velocities in rad/s, accelerations in rad/s², torques in N·m,
times in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache, partial
from typing import Final

from underact2r_ros.core.model import (
    ArmParams,
    bias,
    centripetal,
    gravity,
    joint1_load,
    joint1_torque,
    mass_matrix,
    sliding_friction,
)

LAWS = ("paper", "bhat_bernstein")
# Below this many dead bands the Stage-1b brake is the stop torque when static friction above Coulomb is allowed for:
# joint 1's friction rises over a Stribeck velocity range (vs ~ 0.01 rad/s puts 0.4% of the rise at 2.3 vs), not
# only at the stop, and the full brake, computed for Coulomb friction, sits on the cone's edge and drags link 2.
STOP_BAND: Final = 5.0
# the stop torque pushes link 1 along its motion by at most this share of F1: it still decelerates
STOP_PUSH: Final = 0.8
# where the stop's room is too short for the friction range and the belief knows joint 1's static friction, the
# share of that room the stop decelerates by (beyond the believed friction at its speed)
STOP_SPARE: Final = 0.5


def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _spow(x: float, p: float) -> float:
    """sign(x)·|x|^p."""
    # math.pow is the C pow that `**` calls for a positive base; compiled it stays unboxed (`**` is typed Any).
    return math.copysign(math.pow(abs(x), p), x) if x != 0.0 else 0.0


def paper_v2(e: float, de: float, gain: float = 1.0) -> float:
    """The law as printed: S = e + (3/5) sign(ė)|ė|^(5/3), v = −sign(ė)|ė|^(1/3) − sign(S)|S|^(1/3),
    time-scaled by gain (see :func:`finite_time_v2`)."""
    w = de / gain
    s = e + 0.6 * _spow(w, 5.0 / 3.0)
    v = -_spow(w, 1.0 / 3.0) - _spow(s, 1.0 / 3.0)
    return gain * gain * v


def bhat_bernstein_v2(e: float, de: float, a: float = 1.0 / 3.0, gain: float = 1.0) -> float:
    """Bhat–Bernstein: φ = e + sign(ė)|ė|^(2−a)/(2−a), v = −sign(ė)|ė|^a − sign(φ)|φ|^(a/(2−a)),
    time-scaled by gain (see :func:`finite_time_v2`)."""
    w = de / gain
    phi = e + _spow(w, 2.0 - a) / (2.0 - a)
    v = -_spow(w, a) - _spow(phi, a / (2.0 - a))
    return gain * gain * v


def finite_time_v2(law: str, e: float, de: float, a: float = 1.0 / 3.0, gain: float = 1.0) -> float:
    """Commanded joint-2 acceleration v2 (rad/s²) on error e (rad) and its rate de (rad/s).

    ``bhat_bernstein``: :func:`bhat_bernstein_v2`; ``paper``: :func:`paper_v2`.
    ``gain`` λ > 0 is a time scale: v_λ(e, ė) = λ² v(e, ė/λ), so every
    trajectory of the law runs λ times faster (settling time / λ).
    """
    if law == "bhat_bernstein":
        return bhat_bernstein_v2(e, de, a, gain)
    if law == "paper":
        return paper_v2(e, de, gain)
    raise ValueError(f"law must be one of {LAWS}, got {law!r}")


def pfl_torque(p: ArmParams, q2: float, dq1: float, dq2: float, v2: float, *,
               q1: float | None = None) -> tuple[float, float]:
    """Partial feedback linearisation about the passive joint: q̈2 = v2.

    Returns (tau, ddq1): the motor torque and the link-1 acceleration it
    produces under the model. At zero velocity the Coulomb sign is that of
    the commanded motion (v2 for joint 2, the resulting q̈1 for joint 1).
    Given q1 (rad), an arm with real-arm effects is linearised with its gravity, ripple and Stribeck friction.
    """
    m = mass_matrix(p, q2)  # indexed, not unpacked into `_`: compiled, `_` boxes what it takes
    m12, m22, h2 = m[1], m[2], bias(p, q2, dq1, dq2)[1]
    sg2 = _sgn(dq2) if dq2 != 0.0 else _sgn(v2)
    f2 = p.F2
    if q1 is not None and not p.textbook:
        f2 = sliding_friction(p, 0.0, dq2)[1]
        h2 += gravity(p, q1, q2)[1]
    n2 = h2 + sg2 * f2 + p.b2 * dq2
    ddq1 = -(m22 * v2 + n2) / m12
    sg1 = _sgn(dq1) if dq1 != 0.0 else _sgn(ddq1)
    return joint1_torque(p, q2, dq1, dq2, ddq1, v2, sg1, q1=q1), ddq1


def held_push(p: ArmParams, q2d: float, dq1: float, q1: float | None) -> float:
    """What acts on a held link 2 besides link 1's acceleration (N·m): c3 sin q2d q̇1² + G2(q1, q2d)."""
    push = centripetal(p, q2d) * dq1 * dq1
    if q1 is not None and not p.textbook:
        push += gravity(p, q1, q2d)[1]
    return push


def brake_torque(p: ArmParams, q2d: float, dq1: float, margin: float, deadband: float, *,
                 q1: float | None = None, stop_friction: float | None = None, direction: float = 0.0,
                 free: bool = False, steady: bool = False) -> float:
    """Stage 1b braking torque: stop link 1 with link 2 at rest at q2d.

    Puts the coupling torque m12 q̈1 + c3 sin(q2d) q̇1² (+ G2 given q1) at −sign(q̇1)(F2 − margin).
    Inside the dead band |q̇1| <= deadband (rad/s): zero (the paper's coast) unless stop_friction (N·m, >= F1)
    is given, the most joint 1's friction may rise to as it slows and stops (static friction above Coulomb). Then,
    below STOP_BAND dead bands, the torque (:func:`stop_torque`) keeps the coupling inside the cone for any friction
    in [F1, stop_friction], still decelerates link 1 at the least of them, and once it is still is held by the least
    of them. direction (±1, or 0): the sign of link 1's last motion seen, for an estimated rest
    (:func:`stop_torque`). free: link 2 let go on purpose (what pushes on it already exceeds F2 − margin, so no
    brake keeps it): outside the band link 1 decelerates at (F2 − margin)/m12, as if nothing else pushed on link 2.
    Where no brake keeps link 2 (:func:`brake_feasible` false) the brake is free whatever ``free`` says: holding
    link 2 there would take speeding link 1 up, and the centripetal push grows with q̇1², so a stop (a cancel, a
    recovery) ran away to the effort limit. Link 2 then slides, as it would under any torque that stops link 1.
    steady: never count on a centripetal push that helps the brake (:func:`steady_push`), so that the torque does
    not fall as link 1 slows and a drive the belief does not know cannot over-brake it.
    """
    m12 = mass_matrix(p, q2d)[1]
    h2 = 0.0 if free else held_push(p, q2d, dq1, q1)
    lim = p.F2 - margin
    if not _brakes(dq1, h2, lim):
        h2 = 0.0
    elif steady and not free:
        h2 = steady_push(p, q2d, dq1, q1, h2, lim)
    band = STOP_BAND * deadband if stop_friction is not None else deadband
    if dq1 > band:
        return joint1_torque(p, q2d, dq1, 0.0, -(lim + h2) / m12, 0.0, 1.0, q1=q1)
    if dq1 < -band:
        return joint1_torque(p, q2d, dq1, 0.0, (lim - h2) / m12, 0.0, -1.0, q1=q1)
    if stop_friction is None:
        return 0.0
    return stop_torque(p, q2d, dq1, lim, stop_friction, q1=q1, direction=direction)


def steady_push(p: ArmParams, q2d: float, dq1: float, q1: float | None, h2: float, lim: float) -> float:
    """The push on link 2 (N·m) a steady brake decelerates link 1 against, in place of what pushes now (h2).

    The brake puts the coupling at −sign(q̇1)·lim, so where the centripetal push c3 sin q2d q̇1² points along the
    brake it decelerates link 1 harder, and its torque then falls with q̇1² as link 1 slows: a drive that lags or
    delays it (§4v of the results: 9 ms unknown to the belief) applies more than asked, and link 2 broke away unseen.
    The steady brake decelerates only as hard as the push at rest (gravity alone) allows, the same deceleration down
    to rest, so its torque hardly changes; where the push points against the brake nothing changes, and its torque
    rises as link 1 slows, which a late drive only softens. The push taken is moved no further than keeps the
    coupling within ±lim (a centripetal push beyond 2·lim), nor where link 2 cannot be held at rest at all."""
    rest = held_push(p, q2d, 0.0, q1)
    sg = _sgn(dq1)
    if sg * (h2 - rest) <= 0.0 or lim + sg * rest <= 0.0:
        return h2
    return h2 - sg * min(sg * (h2 - rest), 2.0 * lim)


def stop_torque(p: ArmParams, q2d: float, dq1: float, lim: float, stop_friction: float, *,
                q1: float | None = None, direction: float = 0.0) -> float:
    """The last of the brake (N·m): bring link 1 from a slow dq1 (rad/s) to rest and hold it there.

    With link 2 held the net torque u = τ − G1 + ripple − b1 q̇1 moves link 1 against a friction F_f it does
    not know, F1 <= F_f <= stop_friction, and puts (m12/m11)(u − σ F_f) + h2 + G2 on link 2 (σ = sign q̇1).
    σu in [stop_friction − (m11/m12)(lim + σ(h2 + G2)), F1) keeps that within ±lim for every F_f, decelerates at
    every F_f, and holds link 1 once it is still (|u| <= F1 <= its static level); the strongest such u is taken,
    but never above 0.8 F1, so that link 1 still stops in reasonable time where gravity on link 2 leaves too little
    room for the whole friction range. At rest (q̇1 = 0 exactly) the torque holds against gravity alone, unless
    direction (±1) gives the sign of the motion last seen: an estimated rest may still be a creep below one count,
    so the torque is the least push along that motion the cone asks for (none where it asks none). It is safe
    either way: a creep cannot reverse under it, and a link 1 truly at rest stays there (|u| <= 0.8 F1 < its
    static level), so link 2 then bears G2 alone. Where even the believed breakaway level Fs1 (> F1) exceeds what
    the 0.8 F1 push leaves room for, σu is instead the friction the belief has at dq1 less STOP_SPARE of the room
    (:func:`_follows_rise`): link 2 held and link 1 stopped for a friction that far either side of the belief's.
    """
    hold = 0.0
    if q1 is not None and not p.textbook:
        hold = joint1_load(p, q1, q2d)
    if dq1 == 0.0 and direction == 0.0:
        return hold
    sg = _sgn(dq1) if dq1 != 0.0 else _sgn(direction)
    room = _stop_room(p, q2d, dq1, sg, lim, q1)
    lowest = stop_friction - room
    if _follows_rise(p, room, stop_friction):
        # Too little room even for the rise the belief knows: push along by the friction it believes at this
        # speed, less half the room, so half the room to spare each way (a friction that much higher still keeps
        # link 2, that much lower still stops link 1). At an estimated rest that is the breakaway level less the
        # spare: a creep still stops gently, and a link 1 at rest stays there.
        return hold + sg * _rise_push(p, dq1, room) + p.b1 * dq1
    # At an estimated rest no push back (the least that is safe: a push against a creep just stopped would
    # start it the other way); where gravity on link 2 leaves room only for a push along, that push.
    su = max(-p.F1 if dq1 != 0.0 else 0.0, min(lowest, STOP_PUSH * p.F1))
    return hold + sg * su + p.b1 * dq1


def stop_cover(p: ArmParams, q2d: float, dq1: float, lim: float, *, q1: float | None = None,
               stop_friction: float | None = None, stop_lim: float | None = None) -> float:
    """The highest joint-1 friction (N·m) for which the stop torque at dq1 (rad/s, nonzero) keeps the coupling on a
    link 2 held at q2d within ±lim (N·m): STOP_PUSH·F1 + (m11/m12)(lim + σ(h2 + G2)). Below the friction the stop
    allows for (stop_friction), gravity on link 2 leaves the stop too little room (:func:`stop_torque`). Given
    stop_friction and the stop's own bound stop_lim (N·m, F2 − c), a stop that then follows the belief's rise
    covers the believed friction at dq1, less the spare it keeps within stop_lim, plus the room within lim."""
    sg = _sgn(dq1)
    room = _stop_room(p, q2d, dq1, sg, lim, q1)
    if stop_friction is not None and stop_lim is not None:
        own = _stop_room(p, q2d, dq1, sg, stop_lim, q1)
        if _follows_rise(p, own, stop_friction):
            return _rise_push(p, dq1, own) + room
    return STOP_PUSH * p.F1 + room


def _follows_rise(p: ArmParams, room: float, stop_friction: float) -> bool:
    """Whether the stop follows joint 1's believed rise (Fs1 > F1) instead of allowing for the whole range up to
    stop_friction (N·m): beyond a push of STOP_PUSH·F1 the room (N·m, :func:`_stop_room`) fits neither that range
    nor even the believed breakaway level (where it fits the latter, the capped push keeps link 2 on the belief and
    stops link 1 sooner)."""
    return p.static1 > p.F1 and room > 0.0 and min(stop_friction, p.static1) - room > STOP_PUSH * p.F1


def _rise_push(p: ArmParams, dq1: float, room: float) -> float:
    """The push along the motion (N·m) of a stop that follows the believed rise (:func:`_follows_rise`): the friction
    the belief has at dq1 (rad/s) less STOP_SPARE of the room (N·m). One home, for the torque and for its cover."""
    return sliding_friction(p, dq1, 0.0)[0] - STOP_SPARE * room


def _stop_room(p: ArmParams, q2d: float, dq1: float, sg: float, lim: float, q1: float | None) -> float:
    """(m11/m12)(lim + sg(h2 + G2)), N·m: how far joint 1's friction may exceed the stop's push along motion sg
    before the coupling on link 2 leaves ±lim. The one home of the stop's bound, for the torque and for its check."""
    m = mass_matrix(p, q2d)
    return (m[0] / m[1]) * (lim + sg * held_push(p, q2d, dq1, q1))


def brake_infeasible_reason(p: ArmParams, q2d: float, dq1: float, margin: float, *, q1: float | None = None) -> str:
    """Why the Stage-1b brake cannot stop link 1 at speed dq1 (rad/s) without dragging link 2 at q2d."""
    cent = abs(centripetal(p, q2d)) * dq1 * dq1
    push = abs(held_push(p, q2d, dq1, q1))
    what = (f"centripetal push c3|sin q2d|dq1^2 = {cent:.4g} N·m" if push == cent else
            f"centripetal push + gravity on link 2 = {push:.4g} N·m (centripetal {cent:.4g})")
    return f"braking infeasible: {what} >= F2 - c = {p.F2 - margin:.4g} N·m at dq1 = {dq1:.4g} rad/s"


def brake_feasible(p: ArmParams, q2d: float, dq1: float, margin: float, *, q1: float | None = None) -> bool:
    """Whether the Stage 1b law can decelerate link 1 at speed dq1 without dragging link 2.

    It fails when sign(q̇1)(c3 sin q2d q̇1² + G2) <= −(F2 − margin): what pushes on link 2 besides link 1's
    acceleration (the centripetal term, and gravity given q1) already uses up static friction.
    """
    return _brakes(dq1, held_push(p, q2d, dq1, q1), p.F2 - margin)


def _brakes(dq1: float, push: float, lim: float) -> bool:
    """brake_feasible's test on the push (N·m) besides link 1's acceleration and the cone's limit lim (N·m)."""
    return dq1 * push >= 0.0 or abs(push) < lim


def _on_curve(a: float, _t: float, y: Sequence[float]) -> float:
    """The curve φ = 0 of the Bhat–Bernstein law in (e, ė), as solve_ivp's event."""
    return y[0] + _spow(y[1], 2.0 - a) / (2.0 - a)


@lru_cache(maxsize=32)
def unit_settling_time(a: float = 1.0 / 3.0) -> float:
    """Settling time (s) of ë = v(e, ė) under the Bhat–Bernstein law, gain 1, from e = 1, ė = 0.

    The curve φ = 0 is invariant (on it φ̇ = ė − sign(ė)|ė| = 0) and on it
    ë = −sign(ė)|ė|^a, which stops in |ė|^(1−a)/(1−a). So integrate (scipy)
    only until the trajectory meets φ = 0, then add that. The law is not Lipschitz at φ = 0, so a
    tighter rtol than 1e-11 can crawl there without end on some machines (seen: rtol 1e-12 ran for
    minutes); 1e-9, 1e-10 and 1e-11 agree to 1e-10 s for a in (0.2, 1/3, 0.5, 0.8).
    """
    from scipy.integrate import solve_ivp

    def rhs(_t: float, y: Sequence[float]) -> list[float]:
        return [y[1], finite_time_v2("bhat_bernstein", y[0], y[1], a)]

    # A partial, not a nested function: solve_ivp reads attributes of the event, and a compiled
    # function (docs/speed.md) takes none.
    on_curve = partial(_on_curve, a)
    on_curve.terminal = True  # type: ignore[attr-defined]
    on_curve.direction = -1.0  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 100.0), [1.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13, events=on_curve)
    if not sol.t_events[0].size:  # pragma: no cover - the law always reaches the curve
        raise RuntimeError("Bhat-Bernstein law did not reach its sliding curve")
    w = abs(sol.y_events[0][0][1])
    t: float = float(sol.t_events[0][0]) + w ** (1.0 - a) / (1.0 - a)
    return t


def stage1a_time(e0: float, a: float = 1.0 / 3.0, gain: float = 1.0) -> float:
    """Predicted Stage-1a duration (s) from rest with elbow error e0 (rad), Bhat–Bernstein law.

    The closed loop is homogeneous of degree a − 1 under the dilation
    (e, ė) → (κ^(2−a) e, κ ė), so T(e0) = T(1) |e0|^((1−a)/(2−a)) / gain.
    """
    if e0 == 0.0:
        return 0.0
    t: float = unit_settling_time(a) * abs(e0) ** ((1.0 - a) / (2.0 - a)) / gain
    return t
