"""Control laws of the two-stage method (SPEC §3) as pure functions.

Angles in rad, velocities in rad/s, accelerations in rad/s², torques in N·m,
times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .model import ArmParams, mass_matrix

LAWS = ("paper", "bhat_bernstein")


def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _spow(x: float, p: float) -> float:
    """sign(x)·|x|^p."""
    return math.copysign(abs(x) ** p, x) if x != 0.0 else 0.0


def finite_time_v2(law: str, e: float, de: float, a: float = 1.0 / 3.0, gain: float = 1.0) -> float:
    """Commanded joint-2 acceleration v2 (rad/s²) on error e (rad) and its rate de (rad/s).

    ``bhat_bernstein``: φ = e + sign(ė)|ė|^(2−a)/(2−a), v = −sign(ė)|ė|^a − sign(φ)|φ|^(a/(2−a)).
    ``paper``: as printed, S = e + (3/5) sign(ė)|ė|^(5/3), v = −sign(ė)|ė|^(1/3) − sign(S)|S|^(1/3).

    ``gain`` λ > 0 is a time scale: v_λ(e, ė) = λ² v(e, ė/λ), so every
    trajectory of the law runs λ times faster (settling time / λ).
    """
    w = de / gain
    if law == "bhat_bernstein":
        phi = e + _spow(w, 2.0 - a) / (2.0 - a)
        v = -_spow(w, a) - _spow(phi, a / (2.0 - a))
    elif law == "paper":
        s = e + 0.6 * _spow(w, 5.0 / 3.0)
        v = -_spow(w, 1.0 / 3.0) - _spow(s, 1.0 / 3.0)
    else:
        raise ValueError(f"law must be one of {LAWS}, got {law!r}")
    return gain * gain * v


def pfl_torque(p: ArmParams, q2: float, dq1: float, dq2: float, v2: float) -> tuple[float, float]:
    """Partial feedback linearisation about the passive joint: q̈2 = v2.

    Returns (tau, ddq1): the motor torque and the link-1 acceleration it
    produces under the model. At zero velocity the Coulomb sign is that of
    the commanded motion (v2 for joint 2, the resulting q̈1 for joint 1).
    """
    m11, m12, m22 = mass_matrix(p, q2)
    s3 = p.c3 * math.sin(q2)
    h1 = -s3 * (2.0 * dq1 * dq2 + dq2 * dq2)
    h2 = s3 * dq1 * dq1
    sg2 = _sgn(dq2) if dq2 != 0.0 else _sgn(v2)
    n2 = h2 + sg2 * p.F2 + p.b2 * dq2
    ddq1 = -(m22 * v2 + n2) / m12
    sg1 = _sgn(dq1) if dq1 != 0.0 else _sgn(ddq1)
    tau = m11 * ddq1 + m12 * v2 + h1 + sg1 * p.F1 + p.b1 * dq1
    return tau, ddq1


def brake_torque(p: ArmParams, q2d: float, dq1: float, margin: float, deadband: float) -> float:
    """Stage 1b braking torque: stop link 1 with link 2 at rest at q2d.

    Puts the coupling torque m12 q̈1 + c3 sin(q2d) q̇1² at −sign(q̇1)(F2 − margin);
    zero inside the dead band |q̇1| <= deadband (rad/s).
    """
    m11, m12, _ = mass_matrix(p, q2d)
    h2 = p.c3 * math.sin(q2d) * dq1 * dq1
    lim = p.F2 - margin
    if dq1 > deadband:
        return -(m11 / m12) * (lim + h2) + p.F1 + p.b1 * dq1
    if dq1 < -deadband:
        return (m11 / m12) * (lim - h2) - p.F1 + p.b1 * dq1
    return 0.0


def brake_feasible(p: ArmParams, q2d: float, dq1: float, margin: float) -> bool:
    """Whether the Stage 1b law can decelerate link 1 at speed dq1 without dragging link 2.

    It fails when sign(q̇1) sin(q2d) < 0 and c3 |sin q2d| q̇1² >= F2 − margin:
    the centripetal push on link 2 alone already uses up static friction.
    """
    s = math.sin(q2d)
    if dq1 * s >= 0.0:
        return True
    return p.c3 * abs(s) * dq1 * dq1 < p.F2 - margin


def stage2_case(s: float, q2d: float) -> int:
    """The paper's Stage 2 case: 1 (s>0, sin q2d>=0), 2 (s<0, sin>=0), 3 (s>0, sin<0), 4 (s<0, sin<0)."""
    up = s > 0.0
    if math.sin(q2d) >= 0.0:
        return 1 if up else 2
    return 3 if up else 4


@dataclass(frozen=True)
class Stage2Profile:
    """The paper's bang–bang Stage 2 move of link 1 by s rad with link 2 held at q2d.

    alpha (rad/s²) for T/2, then −alpha for T/2; T (s); case 1–4 as in the paper
    (0 when s = 0 and nothing moves).
    """

    s: float
    q2d: float
    alpha: float
    T: float
    case: int

    def velocity(self, t: float) -> float:
        """Reference q̇1 (rad/s) at time t since the start of Stage 2."""
        if t <= 0.0 or t >= self.T:
            return 0.0
        return self.alpha * (t if t < 0.5 * self.T else self.T - t)

    def torque(self, p: ArmParams, t: float) -> float:
        """Feed-forward torque (N·m) at time t since the start of Stage 2 (link 2 fixed)."""
        if self.alpha == 0.0 or t < 0.0 or t >= self.T:
            return 0.0
        m11, _, _ = mass_matrix(p, self.q2d)
        sa = math.copysign(p.F1, self.alpha)
        if t < 0.5 * self.T:
            return m11 * self.alpha + sa + p.b1 * self.alpha * t
        return -m11 * self.alpha + sa + p.b1 * self.alpha * (self.T - t)


def plan_stage2(p: ArmParams, s: float, q2d: float, margin: float) -> Stage2Profile:
    """α = sign(s)(F2 − c)/(m12 + c3|s sin q2d|), T = 2√(s/α) (all four cases in one formula)."""
    if s == 0.0:
        return Stage2Profile(s=0.0, q2d=q2d, alpha=0.0, T=0.0, case=0)
    _, m12, _ = mass_matrix(p, q2d)
    alpha = math.copysign((p.F2 - margin) / (m12 + p.c3 * abs(s * math.sin(q2d))), s)
    T = 2.0 * math.sqrt(s / alpha)
    return Stage2Profile(s=s, q2d=q2d, alpha=alpha, T=T, case=stage2_case(s, q2d))
