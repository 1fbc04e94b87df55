"""Control laws of the two-stage method (docs/DESIGN.md §3) as pure functions.

Angles in rad, velocities in rad/s, accelerations in rad/s², torques in N·m,
times in s.
"""

from __future__ import annotations

import math
from functools import lru_cache

from underact2r_ros.core.model import ArmParams, bias, centripetal, joint1_torque, mass_matrix

LAWS = ("paper", "bhat_bernstein")


def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _spow(x: float, p: float) -> float:
    """sign(x)·|x|^p."""
    return math.copysign(abs(x) ** p, x) if x != 0.0 else 0.0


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


def pfl_torque(p: ArmParams, q2: float, dq1: float, dq2: float, v2: float) -> tuple[float, float]:
    """Partial feedback linearisation about the passive joint: q̈2 = v2.

    Returns (tau, ddq1): the motor torque and the link-1 acceleration it
    produces under the model. At zero velocity the Coulomb sign is that of
    the commanded motion (v2 for joint 2, the resulting q̈1 for joint 1).
    """
    _, m12, m22 = mass_matrix(p, q2)
    _, h2 = bias(p, q2, dq1, dq2)
    sg2 = _sgn(dq2) if dq2 != 0.0 else _sgn(v2)
    n2 = h2 + sg2 * p.F2 + p.b2 * dq2
    ddq1 = -(m22 * v2 + n2) / m12
    sg1 = _sgn(dq1) if dq1 != 0.0 else _sgn(ddq1)
    return joint1_torque(p, q2, dq1, dq2, ddq1, v2, sg1), ddq1


def brake_torque(p: ArmParams, q2d: float, dq1: float, margin: float, deadband: float) -> float:
    """Stage 1b braking torque: stop link 1 with link 2 at rest at q2d.

    Puts the coupling torque m12 q̈1 + c3 sin(q2d) q̇1² at −sign(q̇1)(F2 − margin);
    zero inside the dead band |q̇1| <= deadband (rad/s).
    """
    m12 = mass_matrix(p, q2d)[1]
    h2 = centripetal(p, q2d) * dq1 * dq1
    lim = p.F2 - margin
    if dq1 > deadband:
        return joint1_torque(p, q2d, dq1, 0.0, -(lim + h2) / m12, 0.0, 1.0)
    if dq1 < -deadband:
        return joint1_torque(p, q2d, dq1, 0.0, (lim - h2) / m12, 0.0, -1.0)
    return 0.0


def brake_infeasible_reason(p: ArmParams, q2d: float, dq1: float, margin: float) -> str:
    """Why the Stage-1b brake cannot stop link 1 at speed dq1 (rad/s) without dragging link 2 at q2d."""
    cent = abs(centripetal(p, q2d)) * dq1 * dq1
    return (f"braking infeasible: centripetal push c3|sin q2d|dq1^2 = {cent:.4g} N·m "
            f">= F2 - c = {p.F2 - margin:.4g} N·m at dq1 = {dq1:.4g} rad/s")


def brake_feasible(p: ArmParams, q2d: float, dq1: float, margin: float) -> bool:
    """Whether the Stage 1b law can decelerate link 1 at speed dq1 without dragging link 2.

    It fails when sign(q̇1) sin(q2d) < 0 and c3 |sin q2d| q̇1² >= F2 − margin:
    the centripetal push on link 2 alone already uses up static friction.
    """
    k = centripetal(p, q2d)
    if dq1 * k >= 0.0:
        return True
    return abs(k) * dq1 * dq1 < p.F2 - margin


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

    def rhs(_t: float, y: list[float]) -> list[float]:
        return [y[1], finite_time_v2("bhat_bernstein", y[0], y[1], a)]

    def on_curve(_t: float, y: list[float]) -> float:
        return y[0] + _spow(y[1], 2.0 - a) / (2.0 - a)

    on_curve.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads these attributes of an event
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
