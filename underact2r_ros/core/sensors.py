"""What the arm's sensors report (ROS-free): encoder counts, noise, velocity source, sample jitter.

A :class:`SensorModel` describes the sensors; a :class:`Sensor` is one seeded instance of them that
turns true states into measurements, sample by sample. The plant node, ``simulate``, the rollouts
and the benchmarks all measure through it; the defaults are ideal sensors (the paper's scenario).
The controller reads the same model to put its thresholds in the sensor's terms
(:meth:`SensorModel.position_std`, :meth:`SensorModel.resolution`).

Angles in rad, velocities in rad/s, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from underact2r_ros.core.model import TWO_PI, State
from underact2r_ros.core.native import picklable
from underact2r_ros.errors import ConfigError

VELOCITY_SOURCES = ("exact", "difference", "none")


@dataclass(frozen=True)
class SensorModel:
    """The arm's sensors, per joint (index 0 = joint 1).

    encoder_counts: counts per revolution, 0 = ideal (no quantization); a reading is the nearest count.
    position_noise: additive Gaussian noise σ on each position, rad (before quantization).
    velocity_source: ``exact`` (the true velocity), ``difference`` (backward difference of the measured
        positions over the actual sample interval, as drives compute it) or ``none`` (no velocity).
    sample_jitter: each sample is taken up to ± this far from its nominal time, uniform, s
        (it must stay below half a sample period; :meth:`SensorModel.check_period` checks).
    """

    encoder_counts: tuple[int, int] = (0, 0)
    position_noise: tuple[float, float] = (0.0, 0.0)
    velocity_source: str = "exact"
    sample_jitter: float = 0.0

    def __post_init__(self) -> None:
        for i, c in enumerate(self.encoder_counts):
            if not (isinstance(c, (int, np.integer)) and c >= 0):
                raise ConfigError("encoder_counts", f"joint {i + 1}: must be an integer >= 0 counts/rev, got {c!r}")
        for i, s in enumerate(self.position_noise):
            if not (math.isfinite(s) and s >= 0.0):
                raise ConfigError("position_noise", f"joint {i + 1}: must be >= 0 rad, got {s!r}")
        if self.velocity_source not in VELOCITY_SOURCES:
            raise ConfigError("velocity_source", f"must be one of {', '.join(map(repr, VELOCITY_SOURCES))}, "
                                                 f"got {self.velocity_source!r}")
        if not (math.isfinite(self.sample_jitter) and self.sample_jitter >= 0.0):
            raise ConfigError("sample_jitter", f"must be >= 0 s, got {self.sample_jitter!r}")

    def check_period(self, period: float, what: str = "sample period") -> None:
        """Raise ConfigError unless the jitter stays below half of ``period`` (s): samples keep their order."""
        j = self.sample_jitter
        if j >= 0.5 * period:
            raise ConfigError("sample_jitter", f"must be below half the {what} ({0.5 * period:g} s), got {j!r}")

    @property
    def ideal(self) -> bool:
        """Exact positions and velocities at exact times."""
        return (not any(self.encoder_counts) and not any(self.position_noise)
                and self.velocity_source == "exact" and self.sample_jitter == 0.0)

    @property
    def exact_positions(self) -> bool:
        return not any(self.encoder_counts) and not any(self.position_noise)

    def resolution(self, i: int) -> float:
        """One count of joint i's encoder, rad (0 for an ideal encoder)."""
        c = self.encoder_counts[i]
        return TWO_PI / c if c else 0.0

    def position_std(self, i: int) -> float:
        """Standard deviation of joint i's position error, rad: noise and quantization (a count's
        rounding error is uniform over ± half a count: variance res²/12)."""
        r = self.resolution(i)
        return math.sqrt(self.position_noise[i] ** 2 + r * r / 12.0)

    def describe(self) -> str:
        if self.ideal:
            return "ideal sensors"
        parts = []
        for i in (0, 1):
            c, s = self.encoder_counts[i], self.position_noise[i]
            bits = ([f"{c} counts/rev"] if c else []) + ([f"σ={s:g} rad"] if s else [])
            parts.append(f"joint {i + 1}: " + (", ".join(bits) or "exact"))
        text = "; ".join(parts) + f"; velocity {self.velocity_source}"
        return text + (f"; jitter ±{self.sample_jitter:g} s" if self.sample_jitter else "")


IDEAL = SensorModel()


class Sensor:
    """One seeded instance of a :class:`SensorModel`: true states in, measurements out.

    measure(t, x) -> (q1, q2, dq1, dq2) with NaN velocities when the source is ``none``.
    Positions keep their unwrapped value (a multi-turn encoder); with ``difference`` the first
    sample's velocity is 0 (the drive has nothing to difference yet).
    """

    def __init__(self, model: SensorModel = IDEAL, seed: int | np.random.Generator | None = 0) -> None:
        self.model = model
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._prev: tuple[float, float, float] | None = None  # (t, q1, q2) of the last measurement

    def reset(self) -> None:
        self._prev = None

    def sample_times(self, t0: float, h: float, n: int) -> np.ndarray:
        """Times of samples k = 0..n-1 nominally at t0 + k h, each moved by the jitter (the first is not)."""
        self.model.check_period(h)
        j = self.model.sample_jitter
        t = t0 + h * np.arange(n, dtype=float)
        if j > 0.0 and n > 1:
            t[1:] += self.rng.uniform(-j, j, n - 1)
        return t

    def jittered(self, t_nominal: float) -> float:
        """One sample's true time, nominally t_nominal."""
        j = self.model.sample_jitter
        return t_nominal + (self.rng.uniform(-j, j) if j > 0.0 else 0.0)

    def measure(self, t: float, x: State) -> tuple[float, float, float, float]:
        m = self.model
        if m.ideal:
            return (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
        q = [float(x[0]), float(x[1])]
        for i in (0, 1):
            if m.position_noise[i]:
                q[i] += float(self.rng.normal(0.0, m.position_noise[i]))
            r = m.resolution(i)
            if r:
                q[i] = r * round(q[i] / r)
        if m.velocity_source == "exact":
            v = (float(x[2]), float(x[3]))
        elif m.velocity_source == "none":
            v = (math.nan, math.nan)
        else:
            p = self._prev
            dt = t - p[0] if p is not None else 0.0
            v = ((q[0] - p[1]) / dt, (q[1] - p[2]) / dt) if p is not None and dt > 0.0 else (0.0, 0.0)
        self._prev = (t, q[0], q[1])
        return (q[0], q[1], v[0], v[1])


picklable(SensorModel)
