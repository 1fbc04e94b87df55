"""A recorded identification experiment (ROS-free): sample times, the commanded torque and the measured angles,
checked on the way in, and its CSV form.

Times in s, angles in rad, torques in N·m.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

from underact2r_ros.errors import ConfigError

MIN_SAMPLES = 200       # the zero-phase filter and the derivatives need a few hundred samples
MAX_TORQUE = 1e6        # N m: beyond any drive; torques scaled by 1e300 broke the least squares
MAX_ANGLE = 1e6         # rad


@dataclass
class Recording:
    """A recorded experiment. t (N,) s; tau (N,) N·m commanded at t[k] and held to t[k+1];
    q (N, 2) measured angles, rad (unwrapped: a multi-turn reading). x (N, 4) the true state when known
    (simulation), else None."""

    t: np.ndarray
    tau: np.ndarray
    q: np.ndarray
    x: np.ndarray | None = None
    fault: str = ""

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.tau = np.asarray(self.tau, dtype=float)
        self.q = np.asarray(self.q, dtype=float).reshape(-1, 2)
        n = len(self.t)
        if self.tau.shape != (n,) or len(self.q) != n:
            raise ConfigError("recording", f"t, tau and q must have the same length (got {n}, {len(self.tau)}, "
                                           f"{len(self.q)})")
        if n < MIN_SAMPLES:
            raise ConfigError("recording", f"needs at least {MIN_SAMPLES} samples, got {n}")
        if not (np.all(np.isfinite(self.t)) and np.all(np.isfinite(self.tau)) and np.all(np.isfinite(self.q))):
            raise ConfigError("recording", "t, tau, q1, q2 must all be finite")
        if np.max(np.abs(self.tau)) > MAX_TORQUE or np.max(np.abs(self.q)) > MAX_ANGLE:
            raise ConfigError("recording", f"|tau| must be at most {MAX_TORQUE:g} N m and |q| at most {MAX_ANGLE:g} "
                                           f"rad (got {np.max(np.abs(self.tau)):.3g} N m, {np.max(np.abs(self.q)):.3g} "
                                           "rad): not a recording of this arm")
        dt = np.diff(self.t)
        if not np.all(dt > 0.0):
            raise ConfigError("t", "sample times must be strictly increasing")
        # The fit resamples onto the median period: a gap, or a near-duplicate stamp, must not blow the grid up.
        h = float(np.median(dt))
        grid = (self.t[-1] - self.t[0]) / h
        if grid > 4.0 * n:
            raise ConfigError("t", f"sampling too uneven to resample: the median step is {h:.3g} s but the "
                                   f"recording spans {self.t[-1] - self.t[0]:.3g} s (largest gap {dt.max():.3g} s); "
                                   "record at a steady rate")
        if h < 1e-6:
            raise ConfigError("t", f"the median sample step is {h:.3g} s: at most a MHz recording is fitted")

    def write_csv(self, path: str) -> None:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "tau", "q1", "q2"])
            for k in range(len(self.t)):
                w.writerow([repr(float(self.t[k])), repr(float(self.tau[k])), repr(float(self.q[k, 0])),
                            repr(float(self.q[k, 1]))])

    @classmethod
    def read_csv(cls, path: str) -> Recording:
        """A CSV with a header naming at least t, tau, q1, q2 (s, N·m, rad)."""
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows:
            raise ConfigError("csv", f"{path} is empty")
        head = [h.strip() for h in rows[0]]
        missing = [c for c in ("t", "tau", "q1", "q2") if c not in head]
        if missing:
            raise ConfigError("csv", f"{path}: header must name t, tau, q1, q2; missing {', '.join(missing)}")
        cols = [head.index(c) for c in ("t", "tau", "q1", "q2")]
        data = []
        for i, r in enumerate(rows[1:], start=2):
            if not r:
                continue
            try:
                data.append([float(r[c]) for c in cols])
            except (ValueError, IndexError):
                raise ConfigError("csv", f"{path} line {i}: t, tau, q1, q2 must be numbers, got {r!r}") from None
        a = np.array(data, dtype=float).reshape(-1, 4)
        return cls(a[:, 0], a[:, 1], a[:, 2:4])
