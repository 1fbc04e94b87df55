"""The simulated plant as a node drives it: command checks, torque clamp, watchdog.

ROS-free, so the node stays a translator. Times are simulation seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from underact2r_ros.config.nodes import PlantConfig
from underact2r_ros.control.monitors import LockstepGate
from underact2r_ros.core.drive import DelayedPlant, lagged_arm
from underact2r_ros.core.sensors import Sensor


@dataclass
class DriverCounters:
    rejected: int = 0
    clamped: int = 0
    watchdog_trips: int = 0
    stale: int = 0
    last_rejection: str = ""


class PlantDriver:
    """Steps the exact plant at the physics rate with the latest valid command held.

    A command is one torque for joint 1 (N·m). It is refused (zero torque until
    the next valid one) when it does not have exactly one finite element; it
    is clamped to ``effort_limit``. With ``command_timeout`` > 0, no valid
    command for that long (sim time) also gives zero torque.

    In lockstep a command advances the plant only when it answers the latest
    published state (see :class:`~underact2r_ros.control.monitors.LockstepGate`).
    Stamps are integer ns: ``stamp_offset_ns`` + simulation time.
    """

    def __init__(self, cfg: PlantConfig, stamp_offset_ns: int = 0) -> None:
        self.cfg = cfg
        self.arm = lagged_arm(cfg.arm, cfg.initial_positions, lag=cfg.drive_lag, max_substep=cfg.max_substep)
        self.plant = DelayedPlant(self.arm, cfg.drive_delay)  # the drive in front of the arm (no delay: a pass)
        self.sensor = Sensor(cfg.sensors, cfg.sensor_seed)
        self.counters = DriverCounters()
        self.gate = LockstepGate()
        self.stamp_offset_ns = int(stamp_offset_ns)
        self._tau = 0.0
        self._t_cmd: float | None = None
        self._tripped = False
        self.applied = 0.0

    @property
    def period(self) -> float:
        """Physics period, s."""
        return 1.0 / self.cfg.physics_rate

    @property
    def t(self) -> float:
        return self.plant.t

    def reconfigure(self, cfg: PlantConfig) -> None:
        """Take new runtime settings (limits, timeout, substep); the arm and rates stay."""
        self.cfg = cfg
        self.arm.max_substep = cfg.max_substep

    @property
    def lockstep(self) -> bool:
        return self.cfg.step_mode == "lockstep"

    def measured(self) -> tuple[float, float, float, float]:
        """The current state as the simulated sensors report it (NaN velocities for 'none')."""
        return self.sensor.measure(self.plant.t, self.plant.x)

    def stamp_ns(self) -> int:
        """The stamp of the current state, ns."""
        return self.stamp_offset_ns + round(self.plant.t * 1e9)

    def published(self) -> int:
        """The current state is being published: returns its stamp (ns)."""
        ns = self.stamp_ns()
        self.gate.published(ns)
        return ns

    def on_command(self, data: Sequence[float], answers: int | str | None = None) -> tuple[str | None, bool]:
        """Take a command that answers the state stamped ``answers`` (ns; ``LockstepGate.UNSOLICITED``;
        None: unknown). Returns (the reason it was refused or None, whether to advance now: lockstep only).

        A stale answer in lockstep is ignored altogether; a refused command gives zero torque and
        never advances the plant.
        """
        if not self.lockstep:
            return self.command(data), False
        verdict = self.gate.verdict(answers)
        if verdict == "stale":
            self.counters.stale += 1
            return None, False
        reason = self.command(data)
        if verdict == "answer" and reason is None:
            self.gate.consume()
            return None, True
        # Taken without a step (the controller's zero at a fault or exit): the frozen arm now holds this torque,
        # and what it reports must say so, not the torque of the last step.
        self.applied = self._tau
        return reason, False

    def command(self, data: Sequence[float]) -> str | None:
        """Take a command; return None if accepted, or the reason it was refused."""
        if len(data) != 1:
            reason = f"command must have exactly 1 element (joint-1 torque, N m), got {len(data)}"
        elif not math.isfinite(data[0]):
            reason = f"command torque must be finite, got {data[0]!r}"
        else:
            tau = float(data[0])
            lim = self.cfg.effort_limit
            if abs(tau) > lim:
                self.counters.clamped += 1
                tau = math.copysign(lim, tau)
            self._tau = tau
            self._t_cmd = self.plant.t
            self._tripped = False
            return None
        self._tau = 0.0
        self.counters.rejected += 1
        self.counters.last_rejection = reason
        return reason

    def watchdog_active(self) -> bool:
        """Whether the command watchdog is holding the torque at zero now."""
        timeout = self.cfg.command_timeout
        if timeout <= 0.0:
            return False
        return self._t_cmd is None or self.plant.t - self._t_cmd > timeout + 1e-12

    def advance(self, periods: int) -> None:
        """Integrate `periods` physics periods, each with the torque then in force."""
        h = self.period
        for _ in range(periods):
            if self.watchdog_active():
                if not self._tripped and self._t_cmd is not None:
                    self.counters.watchdog_trips += 1
                self._tripped = True
                tau = 0.0
            else:
                tau = self._tau
            self.applied = tau
            self.plant.step(tau, h)

    def stop(self) -> None:
        """Zero torque from now on (the process is ending)."""
        self._tau = 0.0
        self.applied = 0.0
        self._t_cmd = None

    def reset(self, q: Sequence[float] | None = None) -> None:
        """Back to rest at q (default initial_positions), zero torque, simulation time kept."""
        at = (float(q[0]), float(q[1])) if q is not None else self.cfg.initial_positions
        self.plant.reset(at, (0.0, 0.0), self.plant.t)
        self.sensor.reset()
        self._tau = 0.0
        self.applied = 0.0
        # Until the next command: zero torque, without counting a watchdog trip.
        self._t_cmd = self.plant.t
        self._tripped = False
