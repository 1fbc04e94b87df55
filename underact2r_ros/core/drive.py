"""The drive between a controller and the arm: a transport delay on the commanded torque.

A command given at time t (s) reaches the joint at t + delay, whatever the delay (not only whole control
periods); before the first one arrives the joint gets zero torque. The wrapped plant is stepped piecewise, split
exactly at the instants the delayed commands take effect, so a delay shifts the trajectory and nothing else.
(A first-order torque lag is not modelled yet.)
"""

from __future__ import annotations

import math
from collections import deque

from underact2r_ros.core.interfaces import Plant


class DelayedPlant:
    """A Plant whose commands take effect delay (s) after they are given."""

    def __init__(self, plant: Plant, delay: float) -> None:
        if not (delay >= 0.0 and math.isfinite(delay)):
            raise ValueError(f"delay must be a finite number >= 0 s, got {delay!r}")
        self.plant = plant
        self.delay = float(delay)
        self._held = 0.0  # the torque on the joint now (N·m)
        self._queue: deque[tuple[float, float]] = deque()  # (time it takes effect, torque), oldest first

    @property
    def t(self) -> float:
        return self.plant.t

    @t.setter
    def t(self, value: float) -> None:
        self.plant.t = value

    @property
    def x(self) -> tuple[float, float, float, float]:
        return self.plant.x

    def __getattr__(self, name: str) -> object:
        # Counters and state the wrapped plant keeps (breakaways, events, stuck, ...) read through.
        return getattr(self.plant, name)

    def reset(self, q: tuple[float, float], dq: tuple[float, float] = (0.0, 0.0), t0: float = 0.0) -> None:
        """Reset the arm (see StickSlipPlant.reset) and drop the commands in flight."""
        self.plant.reset(q, dq, t0)  # type: ignore[attr-defined]
        self._held = 0.0
        self._queue.clear()

    def step(self, tau: float, dt: float) -> tuple[float, float, float, float]:
        """Give command tau now and advance dt seconds; returns (q1, q2, dq1, dq2)."""
        if self.delay == 0.0:
            return self.plant.step(tau, dt)
        t, t_end = self.plant.t, self.plant.t + dt
        self._queue.append((t + self.delay, float(tau)))
        # A switch within round-off of the period's end belongs to the next period.
        eps = 1e-12 * max(dt, 1e-300)
        while self._queue and self._queue[0][0] < t_end - eps:
            t_on, value = self._queue.popleft()
            if t_on > t + eps:
                self.plant.step(self._held, t_on - t)
                t = self.plant.t
            self._held = value
        if t_end - t > eps:
            self.plant.step(self._held, t_end - t)
        self.plant.t = t_end
        return self.plant.x
