"""The controller's side of a drive it believes delays and lags its commands (ROS-free; settings ``drive_delay``,
``drive_lag``).

A command sent at t acts from t + delay, and the torque then follows it through a first-order lag. So the
torque decided at t is what the joint will feel from t + delay on: the controller decides it on the state the arm
will be in then, predicted through its exact model under the commands already in flight (a Smith predictor with
the exact stick–slip plant, the lag included). Inverting the lag as well (``invert_lag``: send the command whose
lagged torque has the wanted mean over its period, u = (τ_want − κ τ0)/(1 − κ), κ = (T/h)(1 − e^(−h/T))) gets the
mean right but not the peak inside the period, which overshoots the friction cone: measured on 6 moves at 5 ms of
lag, the held link 2 broke away in all 6, against none with the prediction alone. So it is off.
Units: s, rad, rad/s, N·m.
"""

from __future__ import annotations

import math
from collections import deque

from underact2r_ros.core.drive import LaggedPlant, lagged_arm
from underact2r_ros.core.model import ArmParams


class DrivePredictor:
    """Commands in flight, the believed torque on the joint, and the state the arm will be in when a command
    sent now arrives."""

    def __init__(self, model: ArmParams, delay: float, lag: float, invert_lag: bool = False) -> None:
        self.model, self.delay, self.lag = model, float(delay), float(lag)
        self.invert_lag = invert_lag
        self.reset(0.0)

    @property
    def active(self) -> bool:
        return self.delay > 0.0 or self.lag > 0.0

    def reset(self, t: float) -> None:
        self._sent: deque[tuple[float, float]] = deque()  # (time it takes effect, command), oldest first
        self._held = 0.0      # the command acting at self._t
        self._torque = 0.0    # the lagged torque on the joint at self._t
        self._t = t
        self._integral = 0.0  # ∫ torque on the joint dt since reset, N·m·s
        self._mark = (t, 0.0)  # (time, integral) at the last applied() call

    def _hold(self, dt: float) -> None:
        """The held command acts for dt more seconds: the torque follows it (closed form), and its integral."""
        if dt <= 0.0:
            return
        u, tau = self._held, self._torque
        if self.lag > 0.0:
            e = math.exp(-dt / self.lag)
            self._integral += u * dt + (tau - u) * self.lag * (1.0 - e)
            self._torque = u + (tau - u) * e
        else:
            self._integral += u * dt
            self._torque = u
        self._t += dt

    def _advance(self, t: float) -> None:
        """Bring the believed drive (command acting, torque on the joint) forward to t."""
        while self._sent and self._sent[0][0] <= t:
            t_on, u = self._sent.popleft()
            self._hold(t_on - self._t)
            self._held = u
        self._hold(t - self._t)

    def applied(self, t: float, command: float) -> float:
        """The mean torque (N·m) the joint felt since the last call, up to t (s); command, the last one sent, is that
        mean when no drive is believed."""
        if not self.active:
            return command
        self._advance(t)
        t0, i0 = self._mark
        self._mark = (t, self._integral)
        return (self._integral - i0) / (t - t0) if t > t0 else self._torque

    def predict(self, t: float, x: tuple[float, float, float, float]) -> tuple[tuple[float, float, float, float],
                                                                          float]:
        """(the state at t + delay, the torque on the joint then), from the state x at t (s)."""
        if not self.active:  # no drive believed: the state now, and nothing in flight to track
            return (x[0], x[1], x[2], x[3]), 0.0
        self._advance(t)
        if self.delay == 0.0:
            return (x[0], x[1], x[2], x[3]), self._torque
        plant = lagged_arm(self.model, (x[0], x[1]), (x[2], x[3]), lag=self.lag, t0=t, max_substep=self.delay)
        if isinstance(plant, LaggedPlant):
            plant.applied_torque = self._torque  # the lag's state: the torque on the joint now
        held, now, end = self._held, t, t + self.delay
        for t_on, u in list(self._sent) + [(end, 0.0)]:
            if t_on > now:
                plant.step(held, min(t_on, end) - now)
                now = min(t_on, end)
            held = u
            if now >= end:
                break
        return plant.x, plant.applied_torque if isinstance(plant, LaggedPlant) else held

    def command(self, t: float, want: float, h: float, torque_then: float) -> float:
        """The command to send at t (s) for a mean torque ``want`` (N·m) over the period h (s) it will act in, given
        the torque on the joint when it arrives; recorded as in flight."""
        u = want
        if self.invert_lag and self.lag > 0.0 and h > 0.0:
            k = (self.lag / h) * (1.0 - math.exp(-h / self.lag))
            u = (want - k * torque_then) / (1.0 - k)
        return u

    def sent(self, t: float, u: float) -> None:
        """Command u (N·m) was sent at t (s): it acts from t + delay."""
        if self.active:
            self._sent.append((t + self.delay, float(u)))
