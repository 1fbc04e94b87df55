"""Arm model: inertia, velocity terms, friction, the dynamics in each stick/slip mode, kinematics.

This module is the one place that knows the equations of motion:

    M(q2) q̈ + h(q2, q̇) + f = [τ, 0],   M = [[c1 + c2 + 2 c3 cos q2, c2 + c3 cos q2], [c2 + c3 cos q2, c2]],
    h = (−c3 sin q2 (2 q̇1 q̇2 + q̇2²), c3 sin q2 q̇1²),

with f_i = F_i sgn q̇_i + b_i q̇_i for a sliding joint and, for a stuck joint, whatever
keeps it still while |f_i| <= F_i. The plant, the laws, the profiles and the controller
all ask it.

Angles in rad, velocities in rad/s, torques in N·m, lengths in m.
State vectors are ordered ``[q1, q2, dq1, dq2]``. A *mode* is (k1, k2), each 0 for a
stuck joint or ±1 for one sliding in that direction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Final

from underact2r_ros.core.native import picklable
from underact2r_ros.errors import ConfigError

TWO_PI: Final = 2.0 * math.pi
_fmod: Final = math.fmod  # compiled, a Final is a static: no lookup in math per call (fmod has no native form)

# A state x = [q1, q2, dq1, dq2] (rad, rad/s), as any sequence of floats.
State = Sequence[float]
Mode = tuple[int, int]  # a friction mode per joint: 0 stuck, +1 / -1 sliding forward / backward


def finite(v: float) -> bool:
    """math.isfinite(v), written with isinf and isnan: compiled, those two are native and isfinite a Python call."""
    return not (math.isinf(v) or math.isnan(v))


def wrap_angle(x: float) -> float:
    """Wrap an angle to (-pi, pi] (rad)."""
    y = _fmod(x + math.pi, TWO_PI)
    if y <= 0.0:
        y += TWO_PI
    return y - math.pi


@dataclass(frozen=True)
class ArmParams:
    """Inertia constants, friction and link lengths of the 2R arm, and the effects a real arm adds.

    c1 = m1 r1² + m2 l1² + I1, c2 = m2 r2² + I2, c3 = m2 l1 r2 (kg·m²);
    F1, F2 Coulomb friction levels (N·m); b1, b2 viscous coefficients (N·m·s/rad); l1, l2 link
    lengths (m), used by kinematics only.

    Real-arm effects, every one off by default (docs/DESIGN.md §1):

    - Fs1, Fs2: static friction (breakaway) levels, N·m, >= F_i; 0 = equal to F_i. Sliding friction
      follows the Stribeck curve F_i + (Fs_i − F_i)·exp(−(q̇_i/stribeck_velocity)²).
    - g1, g2 (N·m), gravity_phase φ (rad): a tilted base. G = (g1 cos(q1 − φ) + g2 cos(q1 + q2 − φ),
      g2 cos(q1 + q2 − φ)) enters as M q̈ + h + G = τ − f; g1 = (m1 r1 + m2 l1)·g·sin β and
      g2 = m2 r2·g·sin β for a tilt β, φ the downhill direction (see :meth:`with_tilt`).
    - ripple_amplitude A (N·m), ripple_periods n, ripple_phase ψ (rad): torque ripple or cogging on
      joint 1, A sin(n q1 + ψ) added to the motor torque.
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
    Fs1: float = 0.0
    Fs2: float = 0.0
    stribeck_velocity: float = 0.01
    g1: float = 0.0
    g2: float = 0.0
    gravity_phase: float = 0.0
    ripple_amplitude: float = 0.0
    ripple_periods: int = 12
    ripple_phase: float = 0.0
    # Set by __post_init__ (not arguments, not compared, not shown), read in the plant's inner loop: compiled, a field
    # is a load and a cached_property a dictionary lookup (docs/speed.md). static_i: joint i's breakaway level (N·m),
    # Fs_i or F_i when Fs_i is 0; textbook: no real-arm effect is on (static = Coulomb, no gravity, no ripple).
    static1: float = field(init=False, repr=False, compare=False, default=0.0)
    static2: float = field(init=False, repr=False, compare=False, default=0.0)
    textbook: bool = field(init=False, repr=False, compare=False, default=True)

    def __post_init__(self) -> None:
        for name in ("c1", "c2", "c3", "F1", "F2", "b1", "b2", "l1", "l2", "Fs1", "Fs2", "stribeck_velocity",
                     "g1", "g2", "gravity_phase", "ripple_amplitude", "ripple_periods", "ripple_phase"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(name, f"must be a finite number, got {v!r}")
        for name in ("c1", "c2", "c3", "l1", "l2"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(name, f"must be > 0, got {getattr(self, name)!r}")
        for name in ("F1", "F2", "b1", "b2", "ripple_amplitude"):
            if getattr(self, name) < 0.0:
                raise ConfigError(name, f"must be >= 0, got {getattr(self, name)!r}")
        for name, coulomb in (("Fs1", self.F1), ("Fs2", self.F2)):
            v = getattr(self, name)
            if v != 0.0 and v < coulomb:
                raise ConfigError(name, f"must be >= F{name[-1]}={coulomb!r} N m (static friction is at least the "
                                        f"Coulomb level) or 0 (equal to it), got {v!r}")
        if self.stribeck_velocity <= 0.0:
            raise ConfigError("stribeck_velocity", f"must be > 0 rad/s, got {self.stribeck_velocity!r}")
        if self.ripple_periods < 1 or self.ripple_periods != int(self.ripple_periods):
            raise ConfigError("ripple_periods", f"must be a whole number >= 1, got {self.ripple_periods!r}")
        if self.c1 * self.c2 <= self.c3 * self.c3:
            # det M = c1 c2 - c3² cos² q2: positive for every q2 only then.
            raise ConfigError(
                "c1",
                f"the inertia matrix must be positive definite for every q2, which needs c1*c2 > c3^2 "
                f"(got c1={self.c1!r}, c2={self.c2!r}, c3={self.c3!r}: c1*c2 = {self.c1 * self.c2:.6g}, "
                f"c3^2 = {self.c3 * self.c3:.6g})",
            )
        static1 = self.Fs1 if self.Fs1 > 0.0 else self.F1
        static2 = self.Fs2 if self.Fs2 > 0.0 else self.F2
        object.__setattr__(self, "static1", static1)
        object.__setattr__(self, "static2", static2)
        object.__setattr__(self, "textbook", static1 == self.F1 and static2 == self.F2 and self.g1 == 0.0
                           and self.g2 == 0.0 and self.ripple_amplitude == 0.0)

    def with_tilt(self, tilt: float, direction: float, moment1: float, moment2: float,
                  gravity: float = 9.81) -> ArmParams:
        """This arm on a base tilted by tilt (rad) towards direction φ (rad, the downhill direction in the arm's
        plane), with mass moments moment1 = m1 r1 + m2 l1 and moment2 = m2 r2 (kg·m)."""
        s = gravity * math.sin(tilt)
        return self.replace(g1=moment1 * s, g2=moment2 * s, gravity_phase=direction)

    def method_applies(self) -> str:
        """"" if the two-stage method applies to this arm, else why not (it needs c2 > c3)."""
        if self.c2 > self.c3:
            return ""
        return (f"the two-stage method needs strong inertial coupling, c2 > c3 (got c2={self.c2!r}, "
                f"c3={self.c3!r}): m12 = c2 + c3 cos q2 would vanish")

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
        **friction: Any,
    ) -> ArmParams:
        """Build from masses (kg), lengths (m), centre-of-mass distances r1, r2 (m)
        and link inertias about their centres of mass I1, I2 (kg·m²); friction and the real-arm effects as keywords."""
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

    def replace(self, **changes: Any) -> ArmParams:
        """A copy with some fields changed (validated again)."""
        d = {k: getattr(self, k) for k, f in self.__dataclass_fields__.items() if f.init}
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


def joint1_torque(p: ArmParams, q2: float, dq1: float, dq2: float, ddq1: float, ddq2: float,
                  sign1: float, *, q1: float | None = None) -> float:
    """Inverse dynamics of joint 1 (N·m): m11 q̈1 + m12 q̈2 + h1 + sign1 F1 + b1 q̇1 (+ G1 − ripple).

    sign1 is the Coulomb direction of joint 1 (±1 while it slides or is about to, 0 for none).
    With link 2 held (q̇2 = q̈2 = 0) this is the torque that moves link 1 alone. Given q1 (rad), an arm with
    real-arm effects adds its gravity G1(q1, q2), takes away its ripple, and uses its Stribeck friction level at
    q̇1 (the breakaway level at rest).
    """
    m = mass_matrix(p, q2)  # indexed, not unpacked into `_`: compiled, `_` boxes what it takes
    m11, m12, h1 = m[0], m[1], bias(p, q2, dq1, dq2)[0]
    f1 = p.F1
    extra = 0.0
    if q1 is not None and not p.textbook:
        f1 = sliding_friction(p, dq1, 0.0)[0]
        extra = joint1_load(p, q1, q2)
    return m11 * ddq1 + m12 * ddq2 + h1 + sign1 * f1 + p.b1 * dq1 + extra


def centripetal(p: ArmParams, q2: float) -> float:
    """c3 sin q2 (N·m·s²/rad²): the velocity term on link 2 is h2 = centripetal · q̇1²."""
    return p.c3 * math.sin(q2)


def coupling_torque(p: ArmParams, q2: float, dq1: float, ddq1: float) -> float:
    """Torque that link 1's motion puts on a still link 2: m12 q̈1 + c3 sin(q2) q̇1² (N·m).

    Link 2 stays at rest while |coupling| <= F2.
    """
    return mass_matrix(p, q2)[1] * ddq1 + centripetal(p, q2) * dq1 * dq1


def mode_dynamics(p: ArmParams, x: State, tau: float, mode: Mode) -> tuple[float, float, float, float]:
    """(a1, a2, need1, need2) in a stick/slip mode at state x = [q1, q2, dq1, dq2] under τ on joint 1.

    a_i is joint i's acceleration (rad/s², 0 for a stuck joint); need_i the friction torque (N·m)
    a stuck joint needs to stay still (0 for a sliding one). Link 2's need with link 2 stuck is
    minus the coupling torque, −(m12 q̈1 + c3 sin q2 q̇1²).
    """
    return joint_dynamics(p, x[0], x[1], x[2], x[3], tau, mode)


def joint_dynamics(p: ArmParams, q1: float, q2: float, dq1: float, dq2: float, tau: float,
                   mode: Mode) -> tuple[float, float, float, float]:
    """:func:`mode_dynamics` at (q1, q2, dq1, dq2) one by one (rad, rad/s): compiled, no sequence is built."""
    c = math.cos(q2)
    s3 = p.c3 * math.sin(q2)
    m11 = p.c1 + p.c2 + 2.0 * p.c3 * c
    m12 = p.c2 + p.c3 * c
    m22 = p.c2
    r1 = tau + s3 * (2.0 * dq1 * dq2 + dq2 * dq2)  # τ − h1
    r2 = -s3 * dq1 * dq1                           # −h2
    F1, F2 = p.F1, p.F2
    if not p.textbook:
        G1, G2 = gravity(p, q1, q2)
        r1 += ripple(p, q1) - G1
        r2 -= G2
        F1, F2 = sliding_friction(p, dq1, dq2)
    k1, k2 = mode
    if k1 and k2:
        g1 = r1 - F1 * k1 - p.b1 * dq1
        g2 = r2 - F2 * k2 - p.b2 * dq2
        det = m11 * m22 - m12 * m12
        return (m22 * g1 - m12 * g2) / det, (m11 * g2 - m12 * g1) / det, 0.0, 0.0
    if k2:
        a2 = (r2 - F2 * k2 - p.b2 * dq2) / m22
        return 0.0, a2, r1 - m12 * a2, 0.0
    if k1:
        a1 = (r1 - F1 * k1 - p.b1 * dq1) / m11
        return a1, 0.0, 0.0, r2 - m12 * a1
    return 0.0, 0.0, r1, r2


def sliding_friction(p: ArmParams, dq1: float, dq2: float) -> tuple[float, float]:
    """The Coulomb-plus-Stribeck friction level of each joint at its speed (N·m): F_i + (Fs_i − F_i)
    exp(−(q̇_i/v_s)²); at rest, the breakaway level."""
    vs = p.stribeck_velocity
    # math.pow(|r|, 2.0) is exactly `r ** 2` (the C pow of |r|, as float's ** takes it), unboxed when compiled; r * r
    # is not (pow's rounding differs from the product's in about one case in a thousand).
    return (p.F1 + (p.static1 - p.F1) * math.exp(-math.pow(abs(dq1 / vs), 2.0)),
            p.F2 + (p.static2 - p.F2) * math.exp(-math.pow(abs(dq2 / vs), 2.0)))


def gravity(p: ArmParams, q1: float, q2: float) -> tuple[float, float]:
    """The gravity torques (G1, G2) of a tilted base at (q1, q2) rad (N·m); M q̈ + h + G = τ − f."""
    g2 = p.g2 * math.cos(q1 + q2 - p.gravity_phase)
    return p.g1 * math.cos(q1 - p.gravity_phase) + g2, g2


def tilt_of(a: float, b: float, c: float, d: float) -> tuple[float, float, float]:
    """The tilt (g1, g2 in N·m, φ in rad) whose gravity is G1 = a cos q1 + b sin q1 + c cos(q1 + q2) + d sin(q1 + q2),
    G2 = c cos(q1 + q2) + d sin(q1 + q2), fitted coefficients that need not share one direction: φ is that of the
    sum, g1 and g2 the projections on it; a tilt pulls both links the same way (positive mass moments), so a
    negative projection is noise and counts as 0."""
    phi = math.atan2(b + d, a + c)
    cp, sp = math.cos(phi), math.sin(phi)
    return max(0.0, a * cp + b * sp), max(0.0, c * cp + d * sp), phi


def joint1_load(p: ArmParams, q1: float, q2: float) -> float:
    """What the motor must give joint 1 at (q1, q2) rad beyond motion and friction (N·m): its gravity minus the
    ripple, G1(q1, q2) − A sin(n q1 + ψ); 0 on a textbook arm."""
    return gravity(p, q1, q2)[0] - ripple(p, q1)


def ripple(p: ArmParams, q1: float) -> float:
    """Torque ripple on joint 1 at q1 (rad): A sin(n q1 + ψ), N·m, added to the motor torque."""
    return p.ripple_amplitude * math.sin(p.ripple_periods * q1 + p.ripple_phase)


def potential_energy(p: ArmParams, q1: float, q2: float) -> float:
    """The potential (J) whose gradient is G minus the ripple: g1 sin(q1 − φ) + g2 sin(q1 + q2 − φ)
    + (A/n) cos(n q1 + ψ). Work in = ΔT + ΔV + friction losses."""
    v = p.g1 * math.sin(q1 - p.gravity_phase) + p.g2 * math.sin(q1 + q2 - p.gravity_phase)
    return v + p.ripple_amplitude / p.ripple_periods * math.cos(p.ripple_periods * q1 + p.ripple_phase)


def held_link2_coupling(p: ArmParams, q2: float, dq1: float, tau: float) -> float:
    """The coupling torque (N·m) on link 2 held still at q2 while τ acts on link 1 moving at dq1."""
    if dq1 != 0.0:
        k1 = 1 if dq1 > 0.0 else -1
    else:
        need = joint_dynamics(p, 0.0, q2, dq1, 0.0, tau, (0, 0))[2]
        k1 = 0 if abs(need) <= p.static1 else (1 if need > 0.0 else -1)
    return -joint_dynamics(p, 0.0, q2, dq1, 0.0, tau, (k1, 0))[3]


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


picklable(ArmParams)
