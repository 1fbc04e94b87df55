"""A coast (ROS-free, pure): link 1 throws link 2 and holds still; link 2 coasts to rest at the goal's elbow.

On a steeply tilted base link 2's held attitudes are two narrow bands (where |G2| <= Fs2), and a Stage 1 braked as
the paper brakes it seldom stops link 2 inside the band across the top of its swing (RESULTS §4ai). A coast gets
there another way: link 1, fully actuated, first carries link 2 slowly to where the throw starts (link 2 hanging
in its stable band), waits for both links to rest, then makes one rest-to-rest move to the goal's q1 and holds
there, and link 2, free, swings on what that move gave it until gravity and its own friction stop it. Where it
stops is a smooth function of the throw's duration, so the planner (planning/coast_search.py) picks the duration
that stops it at the goal's elbow, on its belief. A stop inside a band is a held rest (friction there exceeds
gravity), and link 1 then stands at the goal already: the Stage 2 that follows is of zero length.

Link 1 follows its reference by computed torque through the model with link 2 sliding (or stuck) as it is, plus a
PD on the error. Angles in rad, times in s, torques in N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from underact2r_ros.core.model import ArmParams, joint_dynamics
from underact2r_ros.core.native import picklable

# The reference's PD (1/s², 1/s): critically damped at 20 rad/s, 50 ms, well inside a 250 Hz loop.
KP: Final = 400.0
KD: Final = 40.0
# The carry's pace (s per rad, at least CARRY_MIN_TIME s): slow enough that link 2 hangs on in its band.
CARRY_PACE: Final = 1.5
CARRY_MIN_TIME: Final = 1.5


@dataclass(frozen=True)
class Coast:
    """carry: link 1's slow move first (rad, 0: none), link 2 hanging; throw: link 1's rest-to-rest travel after
    both links rest (rad), in throw_time (s); bump: an extra swing of the throw (rad, its amplitude midway; no value,
    slope or curvature at either end: the throw stays rest to rest)."""

    throw: float
    throw_time: float
    carry: float = 0.0
    bump: float = 0.0

    @classmethod
    def of(cls, throw: float, throw_time: float, carry: float = 0.0, bump: float = 0.0) -> Coast:
        """A checked coast (ValueError naming the field): finite travels, a throw_time > 0 s."""
        for name, v in (("throw", throw), ("carry", carry), ("bump", bump)):
            if not math.isfinite(v):
                raise ValueError(f"coast {name} must be finite (rad), got {v!r}")
        if not (math.isfinite(throw_time) and throw_time > 0.0):
            raise ValueError(f"coast throw_time must be > 0 s, got {throw_time!r}")
        return cls(float(throw), float(throw_time), float(carry), float(bump))

    @property
    def carry_time(self) -> float:
        """How long the carry takes (s; 0 without one)."""
        return max(CARRY_MIN_TIME, CARRY_PACE * abs(self.carry)) if self.carry != 0.0 else 0.0


def reference(travel: float, bump: float, duration: float, t: float) -> tuple[float, float, float]:
    """(q, q̇, q̈) of a rest-to-rest move of travel (rad) in duration (s) at time t (s) from its start, relative to
    where it starts: the minimum-jerk quintic plus bump·64u³(1 − u)³ (u = t/duration), both with no acceleration
    at either end (a throw starts and ends without a torque step); at rest beyond its end."""
    if t >= duration:
        return travel, 0.0, 0.0
    u = max(0.0, t) / duration
    s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    ds = 30.0 * u * u * (1.0 - u) * (1.0 - u)
    dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    p, dp = u * (1.0 - u), 1.0 - 2.0 * u  # the bump is 64 p³, p'' = −2
    b, db, ddb = 64.0 * p * p * p, 192.0 * p * p * dp, 384.0 * p * (dp * dp - p)
    return (travel * s + bump * b, (travel * ds + bump * db) / duration,
            (travel * dds + bump * ddb) / (duration * duration))


def coast_torque(p: ArmParams, q1: float, q2: float, dq1: float, dq2: float, ddq1: float, *, stuck2: bool) -> float:
    """The joint-1 torque (N·m) that gives link 1 the acceleration ddq1 (rad/s²) at this state on the belief p, link
    2 sliding the way it moves, or stuck (stuck2: held by its friction, as the plant then holds it): the dynamics are
    affine in τ, so two evaluations give it exactly. Joint 1 slides the way it moves (at rest: the way it is pushed).
    """
    k1 = 1 if dq1 > 0.0 else -1 if dq1 < 0.0 else 1 if ddq1 >= 0.0 else -1
    k2 = 0 if stuck2 else 1 if dq2 > 0.0 else -1 if dq2 < 0.0 else 0
    mode = (k1, k2)
    a0 = joint_dynamics(p, q1, q2, dq1, dq2, 0.0, mode)[0]
    a1 = joint_dynamics(p, q1, q2, dq1, dq2, 1.0, mode)[0]
    return (ddq1 - a0) / (a1 - a0)


picklable(Coast)


class CoastRun:
    """Where a coast is: its carry, then (both links at rest) its throw, then link 1 held at the throw's end until
    both rest again (done)."""

    def __init__(self, coast: Coast) -> None:
        self.coast = coast
        self.throwing = coast.carry == 0.0
        self.begun = self.done = False
        self._t0, self._q10 = 0.0, 0.0

    def begin(self, t: float, q1: float) -> None:
        """It begins at t (s) with link 1 at q1 (rad), both links at rest."""
        self._t0, self._q10, self.begun = t, q1, True

    @property
    def allowed(self) -> float:
        """The planned time of what is left of it (s), its carry and throw."""
        return self.coast.throw_time + (0.0 if self.throwing else self.coast.carry_time)

    def late(self, t: float, spare: float) -> str:
        """Why it has run too long at t: spare (s) past its plan and not at rest; "" while it has not."""
        if self.done or t - self._t0 <= self.allowed + spare:
            return ""
        return f"the coast did not bring the arm to rest within {self.allowed:.3g} s + stage1a_timeout={spare:g} s"

    def torque(self, p: ArmParams, t: float, q1: float, q2: float, dq1: float, dq2: float, *, at_rest: bool,
               stuck2: bool) -> float:
        """The torque to hold until the next sample; sets ``done`` (and returns 0) once the throw has ended at rest."""
        c = self.coast
        tt = t - self._t0
        if not self.throwing and tt >= c.carry_time and at_rest:
            self.throwing, self._t0, self._q10, tt = True, t, q1, 0.0
        if self.throwing and tt >= c.throw_time and at_rest:
            self.done = True
            return 0.0
        q, w, a = (reference(c.throw, c.bump, c.throw_time, tt) if self.throwing else
                   reference(c.carry, 0.0, c.carry_time, tt))
        a_cmd = a + KP * (self._q10 + q - q1) + KD * (w - dq1)
        return coast_torque(p, q1, q2, dq1, dq2, a_cmd, stuck2=stuck2)
