"""The drive between a controller and the arm: a transport delay and a first-order lag on the commanded torque.

- Delay: a command given at time t (s) reaches the drive at t + delay, whatever the delay (not only whole control
  periods); before the first one arrives the joint gets zero torque. The wrapped plant is stepped piecewise, split
  exactly at the instants the delayed commands take effect, so a delay shifts the trajectory and nothing else.
- Lag: the torque on the joint follows the command u that reached the drive as dτ/dt = (u − τ)/lag. Under a held
  u it is u + (τ0 − u)·exp(−t/lag), which :class:`LaggedPlant` evaluates in closed form at every Runge–Kutta
  stage (the torque is a seventh state, never integrated), so the lag is exact within a period and the arm's own
  stick–slip events are located as without it."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from underact2r_ros.core.interfaces import Plant
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.plant import StickSlipPlant


class LaggedPlant(StickSlipPlant):
    """The stick–slip arm behind a drive whose torque lags its command by a first-order lag (s)."""

    _lagged = True

    def __init__(self, params: ArmParams, q: tuple[float, float], *, lag: float,
                 dq: tuple[float, float] = (0.0, 0.0), max_substep: float = 5e-4, t0: float = 0.0) -> None:
        if not (lag > 0.0 and math.isfinite(lag)):
            raise ValueError(f"lag must be a finite number > 0 s, got {lag!r}")
        self.lag = float(lag)
        super().__init__(params, q, dq, max_substep=max_substep, t0=t0)

    def _applied(self, now: float, tau: float, h: float) -> float:
        return tau + (now - tau) * math.exp(-h / self.lag)

    @property
    def applied_torque(self) -> float:
        """The torque on joint 1 now (N·m), which approaches the command with the lag."""
        return self._x[6]

    @applied_torque.setter
    def applied_torque(self, value: float) -> None:
        x = self._x
        self._x = (x[0], x[1], x[2], x[3], x[4], x[5], float(value))


def lagged_arm(params: ArmParams, q: tuple[float, float], dq: tuple[float, float] = (0.0, 0.0), *,
               lag: float = 0.0, max_substep: float = 5e-4, t0: float = 0.0) -> StickSlipPlant:
    """The stick–slip arm, a LaggedPlant when lag > 0 (s); max_substep, t0 (s) as StickSlipPlant's."""
    if lag > 0.0:
        return LaggedPlant(params, q, lag=lag, dq=dq, max_substep=max_substep, t0=t0)
    return StickSlipPlant(params, q, dq, max_substep=max_substep, t0=t0)


def make_arm(params: ArmParams, q: tuple[float, float], *, delay: float = 0.0, lag: float = 0.0,
             max_substep: float = 5e-4, t0: float = 0.0) -> Plant:
    """The simulated arm with its drive: :func:`lagged_arm`, behind a DelayedPlant when delay > 0 (s)."""
    arm = lagged_arm(params, q, lag=lag, max_substep=max_substep, t0=t0)
    return DelayedPlant(arm, delay) if delay > 0.0 else arm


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


def simulate_torques(
    params: ArmParams,
    q0: tuple[float, float],
    times: np.ndarray,
    taus: np.ndarray,
    dq0: tuple[float, float] = (0.0, 0.0),
    max_substep: float = 5e-4,
    *,
    delay: float = 0.0,
    lag: float = 0.0,
) -> np.ndarray:
    """Open-loop run: tau[k] is held from times[k] to times[k+1] (and reaches the joint through a drive of this
    delay and lag, s: core/drive.py).

    Returns an array of shape (len(times), 4): the state [q1, q2, dq1, dq2] at
    each times[k] (the first row is the initial state).
    """
    times = np.asarray(times, dtype=float)
    taus = np.asarray(taus, dtype=float)
    if times.ndim != 1 or taus.shape != times.shape:
        raise ValueError("times and taus must be 1-D arrays of the same length")
    if len(times) > 1 and not np.all(np.diff(times) > 0.0):
        raise ValueError("times must be strictly increasing")
    t0 = float(times[0]) if len(times) else 0.0
    plant: Plant
    if delay or lag:
        if dq0 != (0.0, 0.0):
            raise ValueError("a run through a drive starts at rest")
        plant = make_arm(params, q0, delay=delay, lag=lag, max_substep=max_substep, t0=t0)
    else:
        plant = StickSlipPlant(params, q0, dq0, max_substep=max_substep, t0=t0)
    out = np.empty((len(times), 4))
    for k in range(len(times)):
        out[k] = plant.x
        if k + 1 < len(times):
            plant.step(taus[k], times[k + 1] - times[k])
    return out
