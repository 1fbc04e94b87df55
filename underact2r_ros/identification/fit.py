"""Identification of the seven arm parameters from a recorded excitation (ROS-free).

The dynamics are linear in θ = (c1, c2, c3, F1, F2, b1, b2):

- joint 1, while it slides:
  τ = c1 q̈1 + c2 (q̈1 + q̈2) + c3 [(2 q̈1 + q̈2) cos q2 − (2 q̇1 q̇2 + q̇2²) sin q2] + F1 sgn q̇1 + b1 q̇1;
- joint 2, while it slides: 0 = c2 (q̈1 + q̈2) + c3 (q̈1 cos q2 + q̇1² sin q2) + F2 sgn q̇2 + b2 q̇2.

Joint 2's rows have no input and fix θ only up to scale; joint 1's torque fixes the scale. A stuck
joint's friction is a constraint force, not F sgn q̇, so only sliding samples enter (and none near a
stop or reversal, where the filtered signals mix both). Positions are low-pass filtered with a
zero-phase Butterworth filter and differentiated; the torque gets the same filter, so the linear
terms of each equation stay exact under filtering. The fit is weighted least squares (each joint's
rows by its residual spread) with physical bounds (scipy.optimize.lsq_linear): c > 0, F, b ≥ 0, and
c1 c2 > c3² checked after.

Times in s, angles in rad, torques in N·m.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np
import yaml

from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.plant import simulate_torques
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.settings import FitSettings

NAMES = ("c1", "c2", "c3", "F1", "F2", "b1", "b2")
MIN_SAMPLES = 200       # the zero-phase filter and the derivatives need a few hundred samples
MAX_TORQUE = 1e6        # N m: beyond any drive; torques scaled by 1e300 broke the least squares
MAX_ANGLE = 1e6         # rad
MAX_CONDITION = 1e8     # of the column-scaled regressor: above it the data do not separate the parameters
UNITS = ("kg m^2", "kg m^2", "kg m^2", "N m", "N m", "N m s/rad", "N m s/rad")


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


@dataclass
class Identified:
    """The fit: arm (ArmParams, kinematics copied from the prior), std_error per parameter, rows per
    joint, residual RMS per joint (N·m), condition number of the column-scaled weighted regressor."""

    arm: ArmParams
    theta: np.ndarray
    std_error: np.ndarray
    rows: tuple[int, int]
    residual_rms: tuple[float, float]
    condition: float
    q2_coverage: float

    def table(self, truth: ArmParams | None = None) -> str:
        lines = ["param        value      std err" + ("      truth   error" if truth else "")]
        for i, n in enumerate(NAMES):
            v, se = self.theta[i], self.std_error[i]
            line = f"{n:<4} {v:>14.6g} {se:>12.3g}"
            if truth is not None:
                tv = getattr(truth, n)
                line += f" {tv:>10.6g} {100.0 * (v - tv) / tv:>+7.2f}%"
            lines.append(line + f"  {UNITS[i]}")
        lines.append(f"rows: joint 1 {self.rows[0]}, joint 2 {self.rows[1]}; residual rms: joint 1 "
                     f"{self.residual_rms[0]:.3g} N m, joint 2 {self.residual_rms[1]:.3g} N m")
        lines.append(f"condition number (column-scaled regressor) {self.condition:.3g}; q2 circle covered "
                     f"while link 2 slides {100.0 * self.q2_coverage:.0f}%")
        return "\n".join(lines)


def _uniform(rec: Recording) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Resample onto a uniform grid (median period): positions linearly, the held torque as held."""
    h = float(np.median(np.diff(rec.t)))
    n = int(math.floor((rec.t[-1] - rec.t[0]) / h)) + 1
    tg = rec.t[0] + h * np.arange(n)
    # Unwrapped first: a reading that wraps at ±π (a single-turn encoder) is continuous at 250 Hz.
    qu = np.unwrap(rec.q, axis=0)
    q = np.column_stack([np.interp(tg, rec.t, qu[:, i]) for i in (0, 1)])
    idx = np.clip(np.searchsorted(rec.t, tg + 1e-6 * h, side="right") - 1, 0, len(rec.t) - 1)
    return h, tg, q, rec.tau[idx]


def _dilate(bad: np.ndarray, k: int) -> np.ndarray:
    if k <= 0:
        return bad
    c = np.convolve(bad.astype(float), np.ones(2 * k + 1), mode="same")
    return c > 0.5


def regressors(rec: Recording, fs: FitSettings = FitSettings()):
    """(A1, y1, A2, states): joint 1's rows and torque, joint 2's rows (right side 0), and the filtered
    (q, dq, ddq) arrays with the sliding masks, all on the uniform grid."""
    h, t, q, tau = _uniform(rec)
    nyq = 0.5 / h
    if not (0.0 < fs.cutoff < 0.8 * nyq):
        raise ConfigError("cutoff", f"must be in (0, {0.8 * nyq:.4g}) Hz (0.8 x Nyquist), got {fs.cutoff!r}")
    from scipy.signal import butter, filtfilt  # loaded by a fit, not by every importer of the settings

    b, a = butter(fs.order, fs.cutoff / nyq)
    qf = filtfilt(b, a, q, axis=0, method="gust")
    dq = np.gradient(qf, h, axis=0)
    ddq = np.gradient(dq, h, axis=0)
    # The torque held over [t_k, t_k+1) as a signal at the sample points: the mean over the half periods
    # either side, so that it is centred where the derivatives are.
    tau_c = 0.5 * (tau + np.concatenate([[tau[0]], tau[:-1]]))
    tf = filtfilt(b, a, tau_c, method="gust")
    g = int(math.ceil(fs.guard / h))
    edge = np.zeros(len(t), dtype=bool)
    edge[: 3 * g] = True
    edge[-3 * g:] = True
    slide = []
    for i in (0, 1):
        slow = np.abs(dq[:, i]) <= fs.slide_speed
        slide.append(~_dilate(slow, g) & ~edge)
    A1, A2 = rows(qf[:, 1], dq, ddq)
    return A1[slide[0]], tf[slide[0]], A2[slide[1]], (t, qf, dq, ddq, slide, h)


def rows(q2: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The regressor rows of both joints at states (q2 (N,), dq (N, 2), ddq (N, 2)) of sliding joints:
    A1 θ = τ and A2 θ = 0, both (N, 7), columns in NAMES order."""
    c, s = np.cos(q2), np.sin(q2)
    d1, d2 = dq[:, 0], dq[:, 1]
    a1, a2 = ddq[:, 0], ddq[:, 1]
    z = np.zeros(len(q2))
    A1 = np.column_stack([a1, a1 + a2, (2 * a1 + a2) * c - (2 * d1 * d2 + d2 * d2) * s, np.sign(d1), z, d1, z])
    A2 = np.column_stack([z, a1 + a2, a1 * c + d1 * d1 * s, z, np.sign(d2), z, d2])
    return A1, A2


def _coverage(q2: np.ndarray, mask: np.ndarray, bins: int = 12) -> float:
    if not np.any(mask):
        return 0.0
    k = np.floor((np.mod(q2[mask], 2 * math.pi)) / (2 * math.pi / bins)).astype(int)
    return len(np.unique(k)) / bins


def fit(rec: Recording, prior: ArmParams | None = None, fs: FitSettings = FitSettings()) -> Identified:
    """Identify θ from a recording. prior: its link lengths are kept (kinematics are not identified)."""
    from scipy import optimize  # loaded by a fit, not by every importer of this module

    A1, y1, A2, (t, qf, dq, ddq, slide, h) = regressors(rec, fs)
    n1, n2 = len(y1), len(A2)
    if n1 < 20:
        raise ConfigError("recording", f"joint 1 slides in only {n1} usable samples; the excitation must move it")
    if n2 < 20:
        raise ConfigError("recording", f"joint 2 slides in only {n2} usable samples; the excitation must make "
                                       "link 2 slide (larger or faster joint-1 motion)")
    y2 = np.zeros(n2)
    lb = np.array([1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0, 0.0])
    w1 = w2 = 1.0
    for _ in range(3):
        A = np.vstack([w1 * A1, w2 * A2])
        y = np.concatenate([w1 * y1, w2 * y2])
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0.0] = 1.0
        sol = optimize.lsq_linear(A / scale, y, bounds=(lb * scale, np.full(7, np.inf)), method="bvls")
        theta = sol.x / scale
        r1 = A1 @ theta - y1
        r2 = A2 @ theta - y2
        s1 = float(np.sqrt(np.mean(r1 * r1)))
        s2 = float(np.sqrt(np.mean(r2 * r2)))
        w1, w2 = 1.0 / max(s1, 1e-12), 1.0 / max(s2, 1e-12)
    A = np.vstack([w1 * A1, w2 * A2])
    r = np.concatenate([w1 * r1, w2 * r2])
    scale = np.linalg.norm(A, axis=0)
    As = A / scale
    cond = float(np.linalg.cond(As))
    if not cond < MAX_CONDITION:
        raise ConfigError("recording", f"does not identify the arm: the regressor's condition number is {cond:.3g} "
                                       f"(at most {MAX_CONDITION:g}); the excitation must move both joints in both "
                                       "directions at several speeds")
    dof = max(1, len(r) - 7)
    # Filtered samples are not independent: about 2·cutoff/fs of them carry new information.
    corr = max(1.0, 0.5 / (h * fs.cutoff))
    cov = (float(r @ r) / dof) * corr * np.linalg.inv(As.T @ As) / np.outer(scale, scale)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    base = prior if prior is not None else ArmParams()
    try:
        arm = base.replace(**{n: float(v) for n, v in zip(NAMES, theta, strict=True)})
    except ConfigError as e:
        raise ConfigError("fit", f"the identified parameters are not a physical arm: {e}") from None
    return Identified(arm, theta, se, (n1, n2), (s1, s2), cond, _coverage(qf[:, 1], slide[1]))


@dataclass
class Validation:
    """An identified model run open loop on a held-out recording's torques, from its first (resting)
    state. t (N,) s; measured, predicted (N, 2) rad; max_error, rms_error per joint, rad."""

    t: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray
    max_error: tuple[float, float]
    rms_error: tuple[float, float]

    def line(self, label: str) -> str:
        return (f"{label}: joint error max {self.max_error[0]:.3g} / {self.max_error[1]:.3g} rad, rms "
                f"{self.rms_error[0]:.3g} / {self.rms_error[1]:.3g} rad (q1 / q2) over {self.t[-1] - self.t[0]:.1f} s")


def validate(arm: ArmParams, rec: Recording) -> Validation:
    """Predict rec (which must start at rest, as an excitation does) with arm, open loop."""
    x = simulate_torques(arm, (float(rec.q[0, 0]), float(rec.q[0, 1])), rec.t, rec.tau)
    e = x[:, :2] - rec.q
    peak, rms = np.max(np.abs(e), axis=0), np.sqrt(np.mean(e * e, axis=0))
    return Validation(rec.t, rec.q, x[:, :2], (float(peak[0]), float(peak[1])), (float(rms[0]), float(rms[1])))


def controller_yaml(ident: Identified, header: str = "") -> str:
    """The controller section of a params file holding the identified arm, for --params-file (stack it
    after a strategy file: later files win). The standard errors go in the comment above."""
    values = {"inertia_source": "constants", **{n: float(v) for n, v in zip(NAMES, ident.theta, strict=True)}}
    doc = {"underact2r_controller": {"ros__parameters": values}}
    notes = header.splitlines() + ["standard errors: " + ", ".join(
        f"{n} {float(se):.2g} {u}" for n, se, u in zip(NAMES, ident.std_error, UNITS, strict=True))]
    return "".join(f"# {h}\n" for h in notes) + yaml.safe_dump(doc, sort_keys=False)
