"""The torque link 2's own equation misses over a slide, from measured positions alone (ROS-free, pure).

Link 2 has no motor, so its equation holds no command, and so no drive delay, lag or ripple:

    m12(q2) q̈1 + m22 q̈2 + c3 sin q2 q̇1² + b2 q̇2 + F2(q̇2) sgn q̇2 + G2(q) = 0   while it slides.

Whatever the belief's terms leave over is a torque it lacks on link 2: a tilted base nobody identified, most
often. Accelerations from encoder counts are useless one period at a time (one 2^14 count over two 4 ms periods is
24 rad/s²), which is why the disturbance observer is off for such sensors. Weighed by a window w that vanishes with
its slope at both ends and integrated by parts, the equation needs no acceleration and no end speed:

    ∫ w m22 q̈2 = m22 ∫ w'' q2,    ∫ w m12 q̈1 = −∫ (w' m12 − w c3 sin q2 q̇2) q̇1,

so a count's error enters through ∫ w'' q2, which shrinks with the window's length squared. Over a slide of half a
second through 14-bit encoders, the estimate is within about 1e-3 N·m of the missed gravity (docs/real_arm.md).

The controller uses it where the observer cannot (sensors not ideal): in Stage 1a, over each stretch in which link 2
slides one way faster than SLIDE_SPEED, evaluated every MAX_WINDOW s and when the stretch ends, against
``disturbance_limit``. Units: rad, rad/s, N·m, s.
"""

from __future__ import annotations

import math
from typing import Final

from underact2r_ros.core.model import ArmParams, gravity, sliding_friction

SLIDE_SPEED: Final = 0.1   # rad/s: link 2 (as estimated) slides one way faster than this through a window
MIN_WINDOW: Final = 0.4    # s: a shorter stretch is not evaluated
MAX_WINDOW: Final = 1.0    # s: a longer stretch is evaluated in pieces of this length (an early fault)
# What every "unmodelled torque" fault asks of the user (here and in disturbance.py).
IDENTIFY: Final = "identify the arm (identify, or the ~/identify service) and adopt it"


def missed_link2_torque(model: ArmParams, t: list[float], q1: list[float], q2: list[float],
                        dq2: list[float]) -> float:
    """The mean torque on link 2 that model's equation lacks over the rows (t s, q1 and q2 measured rad, dq2 the
    estimated speed rad/s, one sign throughout), weighed by w = sin²(π (t − t0) / T); positive pulls q2 up."""
    n = len(t)
    span = t[-1] - t[0]
    k = math.pi / span
    c2, c3, b2 = model.c2, model.c3, model.b2
    total = 0.0
    weight = 0.0
    for i in range(n):
        # central differences inside, one-sided at the ends (where w and w' vanish anyway)
        a, b = max(i - 1, 0), min(i + 1, n - 1)
        h = t[b] - t[a]
        v1 = (q1[b] - q1[a]) / h
        v2 = (q2[b] - q2[a]) / h
        u = k * (t[i] - t[0])
        w = math.sin(u) ** 2
        dw = k * math.sin(2.0 * u)
        ddw = 2.0 * k * k * math.cos(2.0 * u)
        s3 = c3 * math.sin(q2[i])
        m12 = c2 + c3 * math.cos(q2[i])
        friction = math.copysign(sliding_friction(model, 0.0, dq2[i])[1], dq2[i])
        g2 = 0.0 if model.textbook else gravity(model, q1[i], q2[i])[1]
        known = (-(dw * m12 - w * s3 * v2) * v1 + c2 * ddw * q2[i] + w * (s3 * v1 * v1 + friction + g2)
                 - b2 * dw * q2[i])
        dt = 0.5 * h  # the trapezoid's weight of row i: half the span of its neighbours
        total += known * dt
        weight += w * dt
    return total / weight if weight > 0.0 else 0.0


class SlideCheck:
    """Feed :meth:`update` every period; it returns why the move must fault ("" while it need not)."""

    def __init__(self, limit: float) -> None:
        self.limit = limit  # N·m; 0: off
        self.start()

    def start(self) -> None:
        self._t: list[float] = []
        self._q1: list[float] = []
        self._q2: list[float] = []
        self._v: list[float] = []

    def update(self, model: ArmParams, t: float, q1: float, q2: float, dq2: float, sliding: bool) -> str:
        """One period: measured q1, q2 (rad) at t (s), link 2's estimated speed dq2 (rad/s); sliding: in a stage
        where link 2 is driven (Stage 1a)."""
        if not self.limit > 0.0:
            return ""
        one_way = sliding and abs(dq2) > SLIDE_SPEED and (not self._v or (dq2 > 0.0) == (self._v[0] > 0.0))
        if not one_way:
            why = self._evaluate(model)
            self.start()
            return why
        self._t.append(t)
        self._q1.append(q1)
        self._q2.append(q2)
        self._v.append(dq2)
        if t - self._t[0] >= MAX_WINDOW:
            why = self._evaluate(model)
            self.start()
            return why
        return ""

    def _evaluate(self, model: ArmParams) -> str:
        if len(self._t) < 3 or self._t[-1] - self._t[0] < MIN_WINDOW:
            return ""
        d = missed_link2_torque(model, self._t, self._q1, self._q2, self._v)
        if abs(d) > self.limit:
            return (f"unmodelled torque {d:+.3g} N·m on link 2 while it slid for {self._t[-1] - self._t[0]:.2g} s "
                    f"(above disturbance_limit={self.limit:g} N·m; a tilted base, a payload or a cable?): {IDENTIFY}")
        return ""
