"""Arm model: inertia, velocity terms, friction levels and kinematics.

Angles in rad, velocities in rad/s, torques in N·m, lengths in m.
State vectors are ordered ``[q1, q2, dq1, dq2]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TWO_PI = 2.0 * math.pi


class ConfigError(ValueError):
    """A parameter is missing, of the wrong type or out of its allowed range.

    ``field`` names the offending parameter so that callers can point at it.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


def wrap_angle(x: float) -> float:
    """Wrap an angle to (-pi, pi] (rad)."""
    y = math.fmod(x + math.pi, TWO_PI)
    if y <= 0.0:
        y += TWO_PI
    return y - math.pi


@dataclass(frozen=True)
class ArmParams:
    """Inertia constants, friction and link lengths of the 2R horizontal arm.

    c1 = m1 r1² + m2 l1² + I1, c2 = m2 r2² + I2, c3 = m2 l1 r2 (kg·m²);
    F1, F2 Coulomb (= static) friction levels (N·m); b1, b2 viscous
    coefficients (N·m·s/rad); l1, l2 link lengths (m), used by kinematics only.
    """

    c1: float = 0.725
    c2: float = 0.3179
    c3: float = 0.3147
    F1: float = 0.26
    F2: float = 0.116
    b1: float = 0.6236
    b2: float = 0.1223
    l1: float = 0.3
    l2: float = 0.3

    def __post_init__(self) -> None:
        for name in ("c1", "c2", "c3", "F1", "F2", "b1", "b2", "l1", "l2"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(name, f"must be a finite number, got {v!r}")
        for name in ("c1", "c2", "c3", "l1", "l2"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(name, f"must be > 0, got {getattr(self, name)!r}")
        for name in ("F1", "F2", "b1", "b2"):
            if getattr(self, name) < 0.0:
                raise ConfigError(name, f"must be >= 0, got {getattr(self, name)!r}")
        if self.c2 <= self.c3:
            raise ConfigError(
                "c2",
                f"strong inertial coupling needs c2 > c3 (got c2={self.c2!r}, c3={self.c3!r}); "
                "m12 = c2 + c3 cos q2 would vanish",
            )

    @classmethod
    def from_physical(
        cls,
        m1: float,
        m2: float,
        l1: float,
        r1: float,
        r2: float,
        I1: float,
        I2: float,
        l2: float,
        **friction: float,
    ) -> ArmParams:
        """Build from masses (kg), lengths (m), centre-of-mass distances r1, r2 (m)
        and link inertias about their centres of mass I1, I2 (kg·m²)."""
        for name, v in (("m1", m1), ("m2", m2), ("r1", r1), ("r2", r2), ("I1", I1), ("I2", I2)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0.0:
                raise ConfigError(name, f"must be a finite number >= 0, got {v!r}")
        return cls(
            c1=m1 * r1 * r1 + m2 * l1 * l1 + I1,
            c2=m2 * r2 * r2 + I2,
            c3=m2 * l1 * r2,
            l1=l1,
            l2=l2,
            **friction,
        )

    def replace(self, **changes: float) -> ArmParams:
        """A copy with some fields changed (validated again)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d.update(changes)
        return ArmParams(**d)


def mass_matrix(p: ArmParams, q2: float) -> tuple[float, float, float]:
    """Inertia matrix entries (m11, m12, m22) at elbow angle q2 (rad); m21 = m12."""
    c = math.cos(q2)
    return p.c1 + p.c2 + 2.0 * p.c3 * c, p.c2 + p.c3 * c, p.c2


def bias(p: ArmParams, q2: float, dq1: float, dq2: float) -> tuple[float, float]:
    """Coriolis/centripetal terms (h1, h2) in N·m."""
    s = p.c3 * math.sin(q2)
    return -s * (2.0 * dq1 * dq2 + dq2 * dq2), s * dq1 * dq1


def kinetic_energy(p: ArmParams, q2: float, dq1: float, dq2: float) -> float:
    """Kinetic energy ½ q̇ᵀ M(q2) q̇ (J)."""
    m11, m12, m22 = mass_matrix(p, q2)
    return 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)


def coupling_torque(p: ArmParams, q2: float, dq1: float, ddq1: float) -> float:
    """Torque that link 1's motion puts on a still link 2: m12 q̈1 + c3 sin(q2) q̇1² (N·m).

    Link 2 stays at rest while |coupling| <= F2.
    """
    return (p.c2 + p.c3 * math.cos(q2)) * ddq1 + p.c3 * math.sin(q2) * dq1 * dq1


def forward_kinematics(p: ArmParams, q1: float, q2: float) -> tuple[float, float]:
    """End-effector position (x, y) in m, base frame."""
    return (
        p.l1 * math.cos(q1) + p.l2 * math.cos(q1 + q2),
        p.l1 * math.sin(q1) + p.l2 * math.sin(q1 + q2),
    )


def inverse_kinematics(p: ArmParams, x: float, y: float) -> list[tuple[float, float]]:
    """Joint solutions (q1, q2) in rad, both wrapped to (-pi, pi], reaching (x, y) in m.

    Returns one solution at the workspace boundary and two otherwise, elbow
    q2 >= 0 first. Raises ValueError naming the reachable annulus when (x, y)
    is outside it or not finite.
    """
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"goal point ({x!r}, {y!r}) is not finite")
    r2 = x * x + y * y
    r = math.sqrt(r2)
    rmax, rmin = p.l1 + p.l2, abs(p.l1 - p.l2)
    tol = 1e-12 * rmax
    if r > rmax + tol or r < rmin - tol:
        raise ValueError(
            f"goal point ({x:.6g}, {y:.6g}) m is unreachable: its distance {r:.6g} m "
            f"is outside [{rmin:.6g}, {rmax:.6g}] m"
        )
    if r == 0.0:
        # l1 == l2 and the tip is on the base: every q1 works; pick q1 = 0.
        return [(0.0, math.pi)]
    cos_q2 = (r2 - p.l1 * p.l1 - p.l2 * p.l2) / (2.0 * p.l1 * p.l2)
    cos_q2 = max(-1.0, min(1.0, cos_q2))
    base = math.acos(cos_q2)
    solutions = []
    for q2 in (base, -base) if 0.0 < base < math.pi else (base,):
        q1 = math.atan2(y, x) - math.atan2(p.l2 * math.sin(q2), p.l1 + p.l2 * math.cos(q2))
        solutions.append((wrap_angle(q1), wrap_angle(q2)))
    return solutions
