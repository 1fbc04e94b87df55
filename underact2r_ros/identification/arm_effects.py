"""What a fit found beside the seven parameters (ROS-free): gravity from the linear fit's four extra columns,
joint 1's static friction from the breakaways (identification/breakaway.py) and the drive (identification/effects.py,
identification/dither.py), with standard errors and the rule for which of them the identified arm adopts.

Torques in N·m, angles in rad, times in s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from underact2r_ros.core.model import ArmParams, tilt_of
from underact2r_ros.identification.breakaway import Level, static_friction_fit
from underact2r_ros.identification.effects import DriveFit
from underact2r_ros.identification.recording import Recording
from underact2r_ros.identification.settings import FitSettings
from underact2r_ros.identification.stribeck import stribeck_fit

ROUNDS = 12       # at most this many rounds of the two static levels fitted behind each other
SETTLED = 1e-3    # the rounds end when neither level moves by more than this fraction of itself


def effects_of(recs: Sequence[Recording], theta: np.ndarray, cov: np.ndarray, drive: DriveFit, fs: FitSettings,
               seven: dict[str, float]) -> Effects:
    """Gravity (g1, g2, φ) from the four linear columns, both joints' static friction from the breakaways of every
    recording, and the Stribeck velocity where the breakaways support it."""
    g1, g2, phi = tilt_of(*(float(v) for v in theta[7:11]))
    u = np.array([math.cos(phi), math.sin(phi)])
    # Standard errors of the projections onto the common direction (and of φ across it).
    c1, c2 = cov[7:9, 7:9], cov[9:11, 9:11]
    g1_se, g2_se = float(np.sqrt(u @ c1 @ u)), float(np.sqrt(u @ c2 @ u))
    n = np.array([-u[1], u[0]])
    gsum = max(abs(g1 + g2), 1e-300)
    phi_se = float(np.sqrt(n @ (c1 + c2 + cov[7:9, 9:11] + cov[9:11, 7:9]) @ n)) / gsum
    significant = abs(g1) > 3.0 * g1_se or abs(g2) > 3.0 * g2_se
    arm = ArmParams().replace(**seven, **({"g1": g1, "g2": g2, "gravity_phase": phi} if significant else {}))
    count = fs.resolution if fs.resolution > 0.0 else 1e-6

    def level(a: ArmParams, joint: int, hint: Level | None) -> Level:
        return static_friction_fit(a, recs, delay=drive.delay, lag=drive.lag, count=count, joint=joint,
                                   hints=hint[4] if hint else None)

    j1, j2 = _fixed_point(level, arm)
    sv = stribeck_fit(arm.replace(Fs1=_taken(j1), Fs2=_taken(j2)), recs, rests=(j1[3], j2[3]),
                      delay=drive.delay, lag=drive.lag, count=count)
    l1, l2 = j1[:3], j2[:3]
    if math.isfinite(sv.Fs1_se) and math.isfinite(sv.Fs2_se):
        # The three fitted together replace the fixed point's levels, with the larger of the two errors.
        l1 = (sv.Fs1, max(sv.Fs1_se, j1[1]), j1[2])
        l2 = (sv.Fs2, max(sv.Fs2_se, j2[1]), j2[2])
    else:
        # The joint fit gave nothing (no window of one joint, or a flat cost): the levels are the fixed point's, at
        # the belief's vs, with errors that know nothing of it.
        l1, l2 = _unsure_of_vs(level, arm, l1, l2, sv.velocity, hints=(j1, j2))
    return Effects(g1, g2, phi, g1_se, g2_se, phi_se, significant, *l1, seven["F1"], drive, *l2, seven["F2"],
                   sv.velocity, sv.se, sv.supported)


Fitter = Callable[[ArmParams, int, Level | None], Level]


def _unsure_of_vs(level: Fitter, arm: ArmParams, l1: tuple[float, float, int], l2: tuple[float, float, int],
                  vs: float, *, hints: tuple[Level, Level]
                  ) -> tuple[tuple[float, float, int], tuple[float, float, int]]:
    """Both levels' standard errors widened by what the Stribeck velocity, which the data did not fit, moves them.

    A breakaway's window fixes a level only together with vs (the friction falls over vs), so a level fitted at the
    belief's vs is known only as well as that vs is. Where the joint fit of the three has a covariance, it carries
    that trade; where it has none, the fixed point's errors count the noise alone. On one of the bench's arms
    through 14-bit encoders (vs twice the belief's) Fs2 came out 5.9% high with a standard error of 0.2%, and was
    adopted: link 2 believed to hold more than it does. So each level is fitted again, once behind the other, with
    vs halved and doubled, and half the spread of the three joins its standard error. hints: the fixed point's
    two fits, where each rest's level is searched first."""
    found = [(l1[0], l2[0])]
    for factor in (0.5, 2.0):
        a = arm.replace(stribeck_velocity=vs * factor, Fs2=l2[0] if math.isfinite(l2[0]) else 0.0)
        n1 = _taken(level(a, 0, hints[0]))
        n2 = _taken(level(a.replace(Fs1=n1), 1, hints[1]))
        found.append((n1, n2))
    out = []
    for j, lv in enumerate((l1, l2)):
        vals = [f[j] for f in found if f[j] > 0.0]
        if not math.isfinite(lv[0]) or len(vals) < 2:
            out.append(lv)
            continue
        out.append((lv[0], math.hypot(lv[1], 0.5 * (max(vals) - min(vals))), lv[2]))
    return out[0], out[1]


def _taken(found: Level) -> float:
    return found[0] if math.isfinite(found[0]) else 0.0


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= SETTLED * max(a, b)


def _fixed_point(level: Fitter, arm: ArmParams) -> tuple[Level, Level]:
    """Both static levels, each fitted behind the other's last estimate until neither moves.

    Each joint's breakaway moves the other's motion after it: a fixed point of joint 2's level, from Coulomb. One
    pass behind the other's first guess left errors of 13% and 16% where both joints stick above Coulomb, and each
    round shrank them by only about 30% on the worst arm traced; so once three rounds shrink at a steady rate, the
    level jumps to where that rate leads (Aitken's extrapolation, Steffensen's method on this one unknown)."""
    j1 = level(arm, 0, None)
    j2 = level(arm.replace(Fs1=_taken(j1)), 1, None)
    guess = _taken(j2)
    seen = [guess]
    for _ in range(ROUNDS):
        # Each rest's level of the round before is where this round's is searched first (breakaway._least).
        n1 = level(arm.replace(Fs2=guess), 0, j1)
        n2 = level(arm.replace(Fs1=_taken(n1)), 1, j2)
        settled = _close(_taken(n2), guess) and _close(_taken(n1), _taken(j1))
        j1, j2 = n1, n2
        if settled:
            break
        seen.append(_taken(j2))
        guess = seen[-1]
        if len(seen) >= 3:
            d1, d2 = seen[-2] - seen[-3], seen[-1] - seen[-2]
            if d1 != 0.0 and 0.0 < d2 / d1 < 0.95 and seen[-1] - d2 * d2 / (d2 - d1) >= arm.F2:
                guess = seen[-1] - d2 * d2 / (d2 - d1)
                seen = [guess]
    return j1, j2


def adopted(level: float, se: float, breakaways: int, coulomb: float) -> bool:
    """A static level (N·m) is taken only when it is known to 5% from at least two breakaways, and lies above the
    Coulomb level beyond doubt."""
    return (math.isfinite(level) and math.isfinite(se) and breakaways >= 2 and se <= 0.05 * level
            and level > coulomb + max(2.0 * se, 0.02 * coulomb))


@dataclass(frozen=True)
class Effects:
    """The real-arm effects found: gravity g1, g2 (N·m), φ (rad) with standard errors and whether they are
    significant (3 standard errors); joint 1's breakaway level Fs1 (N·m, NaN if no breakaway was usable), its
    standard error and how many breakaways gave it; the drive (delay, lag); the same for joint 2 (Fs2); the
    Stribeck velocity (rad/s), its standard error and whether the data support it (identification/stribeck.py:
    then the levels are those fitted with it)."""

    g1: float
    g2: float
    gravity_phase: float
    g1_se: float
    g2_se: float
    phase_se: float
    gravity_significant: bool
    Fs1: float
    Fs1_se: float
    breakaways: int
    F1: float
    drive: DriveFit
    Fs2: float = math.nan
    Fs2_se: float = math.nan
    breakaways2: int = 0
    F2: float = math.nan
    stribeck_velocity: float = 0.01
    stribeck_se: float = math.inf
    stribeck_supported: bool = False

    @property
    def static_above_coulomb(self) -> bool:
        """Fs1 is taken (:func:`adopted`)."""
        return adopted(self.Fs1, self.Fs1_se, self.breakaways, self.F1)

    @property
    def static2_above_coulomb(self) -> bool:
        """Fs2 is taken (:func:`adopted`)."""
        return adopted(self.Fs2, self.Fs2_se, self.breakaways2, self.F2)

    def arm_changes(self) -> dict[str, float]:
        """What the identified arm takes from these: the significant ones."""
        out: dict[str, float] = {}
        if self.gravity_significant:
            out.update(g1=self.g1, g2=self.g2, gravity_phase=self.gravity_phase)
        if self.static_above_coulomb:
            out["Fs1"] = self.Fs1
        if self.static2_above_coulomb:
            out["Fs2"] = self.Fs2
        if self.stribeck_supported:
            out["stribeck_velocity"] = self.stribeck_velocity
        return out

    def lines(self) -> list[str]:
        d = self.drive
        g = (f"gravity g1 {self.g1:.4g} ± {self.g1_se:.2g} N m, g2 {self.g2:.4g} ± {self.g2_se:.2g} N m, phase "
             f"{self.gravity_phase:.4f} ± {self.phase_se:.2g} rad" + ("" if self.gravity_significant else
                                                                       " (not significant: left out)"))
        s = (f"static friction Fs1 {self.Fs1:.4g} ± {self.Fs1_se:.2g} N m from {self.breakaways} breakaways"
             + ("" if self.static_above_coulomb else " (left out: not above F1 beyond doubt, or not known to 5%)"))
        s2 = (f"static friction Fs2 {self.Fs2:.4g} ± {self.Fs2_se:.2g} N m from {self.breakaways2} breakaways"
              + ("" if self.static2_above_coulomb else " (left out: not above F2 beyond doubt, or not known to 5%)"))
        vs = (f"Stribeck velocity {self.stribeck_velocity:.4g} ± {self.stribeck_se:.2g} rad/s"
              + ("" if self.stribeck_supported else " (left out: not known to 20%; the belief's stands)"))
        drive = (f"drive delay {1e3 * d.delay:.2f} ± {1e3 * d.delay_se:.2f} ms, lag {1e3 * d.lag:.2f} ± "
                 f"{1e3 * d.lag_se:.2f} ms")
        if not d.split:
            drive += (f" (not told apart: the recording has no dither; their sum {1e3 * (d.delay + d.lag):.2f} ms "
                      "is what it fixes)")
        return [g, s, s2, vs, drive]
