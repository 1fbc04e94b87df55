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

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import yaml

from underact2r_ros.core.drive import simulate_torques
from underact2r_ros.core.model import ArmParams
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.arm_effects import Effects, effects_of
from underact2r_ros.identification.dither import DITHER_PEAK, dither_speed, split_drive
from underact2r_ros.identification.effects import (
    DELAYS,
    LAGS,
    DriveFit,
    delayed_command,
    lagged,
    period_means,
    search_drive,
    shaped_torque,
)
from underact2r_ros.identification.recording import Recording
from underact2r_ros.identification.settings import FitSettings

NAMES = ("c1", "c2", "c3", "F1", "F2", "b1", "b2")
# A tilted base, linear: G1 = a cos q1 + b sin q1 + c cos(q1 + q2) + d sin(q1 + q2), G2 = c cos(q1 + q2) + d sin(..),
# (a, b) = g1 (cos φ, sin φ), (c, d) = g2 (cos φ, sin φ).
GRAVITY = ("g1_cos", "g1_sin", "g2_cos", "g2_sin")
DRIVE_CUTOFF = 10.0      # Hz: the drive search's low-pass corner
MAX_CONDITION = 1e8     # of the column-scaled regressor: above it the data do not separate the parameters
UNITS = ("kg m^2", "kg m^2", "kg m^2", "N m", "N m", "N m s/rad", "N m s/rad")
# Robust vetting after a fit: at least this relative uncertainty (the seven were found within 0.5% through 14-bit
# encoders on 20 random arms, RESULTS 4g; a standard error does not see a model's own error).
VET_FLOOR = 0.01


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
    effects: Effects | None = None

    def uncertainty(self) -> float:
        """The fit's relative uncertainty for robust vetting (planning/robust.py): three standard errors of its least
        certain parameter, relative to the value, but at least VET_FLOOR (a standard error says nothing of a
        model's own error) and at most the table's 0.5."""
        rel = np.abs(self.std_error) / np.maximum(np.abs(self.theta), 1e-300)
        return float(min(0.5, max(VET_FLOOR, 3.0 * float(np.max(rel)))))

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
        if self.effects is not None:
            lines += self.effects.lines()
            if truth is not None and not truth.textbook:
                lines.append(f"  truth: g1 {truth.g1:.4g}, g2 {truth.g2:.4g} N m, phase {truth.gravity_phase:.4f} "
                             f"rad, Fs1 {truth.static1:.4g} N m")
        return "\n".join(lines)


def _uniform(rec: Recording) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Resample onto a uniform grid (median period): positions linearly, the held torque as held."""
    h = _period(rec)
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


def regressors(rec: Recording, fs: FitSettings = FitSettings(), *, delay: float = 0.0, lag: float = 0.0,
               tilt: bool = False):
    """(A1, y1, A2, states): joint 1's rows and torque, joint 2's rows (right side 0), and the filtered
    (q, dq, ddq) arrays with the sliding masks, all on the uniform grid. The torque is the command through a drive
    of this delay and lag (s); tilt adds the gravity columns (GRAVITY)."""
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
    # either side, so that it is centred where the derivatives are (and delayed and lagged as the drive does).
    tf = filtfilt(b, a, shaped_torque(tau, h, delay, lag), method="gust")
    g = int(math.ceil(fs.guard / h))
    edge = np.zeros(len(t), dtype=bool)
    edge[: 3 * g] = True
    edge[-3 * g:] = True
    slide = []
    jitter = dither_speed(q, h)
    for i in (0, 1):
        # A joint counts as sliding only while the dither cannot reverse it: friction's sign must be the filtered
        # speed's.
        slow = np.abs(dq[:, i]) <= fs.slide_speed + DITHER_PEAK * jitter[:, i]
        slide.append(~_dilate(slow, g) & ~edge)
    A1, A2 = rows(qf[:, 1], dq, ddq, q1=qf[:, 0] if tilt else None)
    return A1[slide[0]], tf[slide[0]], A2[slide[1]], (t, qf, dq, ddq, slide, h)


def rows(q2: np.ndarray, dq: np.ndarray, ddq: np.ndarray, *, q1: np.ndarray | None = None,
         ) -> tuple[np.ndarray, np.ndarray]:
    """The regressor rows of both joints at states (q2 (N,), dq (N, 2), ddq (N, 2)) of sliding joints:
    A1 θ = τ and A2 θ = 0, both (N, 7), columns in NAMES order; given q1 (N,), four more (GRAVITY)."""
    c, s = np.cos(q2), np.sin(q2)
    d1, d2 = dq[:, 0], dq[:, 1]
    a1, a2 = ddq[:, 0], ddq[:, 1]
    z = np.zeros(len(q2))
    A1 = np.column_stack([a1, a1 + a2, (2 * a1 + a2) * c - (2 * d1 * d2 + d2 * d2) * s, np.sign(d1), z, d1, z])
    A2 = np.column_stack([z, a1 + a2, a1 * c + d1 * d1 * s, z, np.sign(d2), z, d2])
    if q1 is not None:
        q12 = q1 + q2
        A1 = np.column_stack([A1, np.cos(q1), np.sin(q1), np.cos(q12), np.sin(q12)])
        A2 = np.column_stack([A2, z, z, np.cos(q12), np.sin(q12)])
    return A1, A2


def _coverage(q2: np.ndarray, mask: np.ndarray, bins: int = 12) -> float:
    if not np.any(mask):
        return 0.0
    k = np.floor((np.mod(q2[mask], 2 * math.pi)) / (2 * math.pi / bins)).astype(int)
    return len(np.unique(k)) / bins


def _solve(A1: np.ndarray, y1: np.ndarray, A2: np.ndarray, lb: np.ndarray):
    """Weighted bounded least squares (each joint's rows by its residual spread): θ, residuals, weights."""
    from scipy import optimize  # loaded by a fit, not by every importer of this module

    y2 = np.zeros(len(A2))
    w1 = w2 = 1.0
    for _ in range(3):
        A = np.vstack([w1 * A1, w2 * A2])
        y = np.concatenate([w1 * y1, w2 * y2])
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0.0] = 1.0
        sol = optimize.lsq_linear(A / scale, y, bounds=(lb * scale, np.full(len(lb), np.inf)), method="bvls")
        theta = sol.x / scale
        r1 = A1 @ theta - y1
        r2 = A2 @ theta - y2
        s1 = float(np.sqrt(np.mean(r1 * r1)))
        s2 = float(np.sqrt(np.mean(r2 * r2)))
        w1, w2 = 1.0 / max(s1, 1e-12), 1.0 / max(s2, 1e-12)
    return theta, (r1, r2), (s1, s2), (w1, w2)


def _drive(recs: Sequence[Recording], fs: FitSettings) -> DriveFit:
    """The drive's delay and lag: the linear fit's residual over a grid of both (identification/effects.py), the
    recordings' rows stacked."""
    from scipy.signal import butter, filtfilt

    # Delay and lag differ only above a few Hz (below, a lag is a delay): the search looks up to 10 Hz.
    h = _period(recs[0])
    fs = replace(fs, cutoff=min(max(fs.cutoff, DRIVE_CUTOFF), 0.4 / h))
    A1, y1, A2, parts = _stacked(recs, fs, tilt=True)
    _, _, _, (w1, w2) = _solve(A1, y1, A2, _bounds(A1.shape[1]))
    A = np.vstack([w1 * A1, w2 * A2])
    Q, _ = np.linalg.qr(A / np.linalg.norm(A, axis=0))
    # Filtering and the drive are both linear and time-invariant, so they commute: filter each command once.
    taus = []
    for rec, p in zip(recs, parts, strict=True):
        hr = p[3][5]
        b, a = butter(fs.order, fs.cutoff / (0.5 / hr))
        taus.append((filtfilt(b, a, _uniform(rec)[3], method="gust"), hr, p[3][4][0]))
    dof = max(1, len(A) - A.shape[1])
    corr = max(1.0, 0.5 / (h * fs.cutoff))
    zeros = np.zeros(len(A2))

    raw = {}
    for d in DELAYS:
        delayed = [delayed_command(tau, hr, d) for tau, hr, _ in taus]  # once per delay: the lags differ after it
        for g in LAGS:
            shaped = [(shaped_torque(tau, hr, d, g) if d == 0.0 and g == 0.0 else
                       period_means(lagged(dl, hr, g)))[slide] for (tau, hr, slide), dl in zip(taus, delayed,
                                                                                              strict=True)]
            y = np.concatenate([w1 * np.concatenate(shaped), zeros])
            raw[(d, g)] = float(y @ y - np.sum((Q.T @ y) ** 2))
    best = max(min(raw.values()), 1e-300)
    # chi² per independent sample: one unit of cost is one standard error's worth.
    return search_drive(lambda d, g: raw[(d, g)] * dof / (best * corr))


def _check_rows(n1: int, n2: int) -> None:
    if n1 < 20:
        raise ConfigError("recording", f"joint 1 slides in only {n1} usable samples; the excitation must move it")
    if n2 < 20:
        raise ConfigError("recording", f"joint 2 slides in only {n2} usable samples; the excitation must make "
                                       "link 2 slide (larger or faster joint-1 motion)")


def _bounds(columns: int) -> np.ndarray:
    """c > 0, F, b >= 0; the gravity columns are free."""
    return np.array([1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0, 0.0] + [-np.inf] * (columns - 7))


def _linear(recs: Sequence[Recording], fs: FitSettings, delay: float, lag: float):
    """The weighted linear fit behind a drive of this delay and lag (s), the recordings' rows stacked: (A1, y1, A2,
    (q2, joint 2's sliding mask, h) over them all), then θ, residuals, spreads, weights."""
    A1, y1, A2, parts = _stacked(recs, fs, delay=delay, lag=lag, tilt=fs.effects)
    q2 = np.concatenate([p[3][1][:, 1] for p in parts])
    slide2 = np.concatenate([p[3][4][1] for p in parts])
    return (A1, y1, A2, (q2, slide2, parts[0][3][5])), _solve(A1, y1, A2, _bounds(A1.shape[1]))


def _stacked(recs: Sequence[Recording], fs: FitSettings, **drive_and_tilt):
    """Every recording's regressors (regressors(), these keywords), and both joints' rows of all of them stacked:
    (A1, y1, A2, the per-recording results); refused when too few rows slide."""
    parts = [regressors(rec, fs, **drive_and_tilt) for rec in recs]
    A1, y1, A2 = (np.concatenate([p[i] for p in parts]) for i in range(3))
    _check_rows(len(y1), len(A2))
    return A1, y1, A2, parts


def _period(rec: Recording) -> float:
    """The median sample period (s): the uniform grid's step."""
    return float(np.median(np.diff(rec.t)))


def recordings(rec: Recording | Sequence[Recording]) -> tuple[Recording, ...]:
    """One recording or several of the same arm (each its own excitation, behind one drive) as a tuple; several
    must share a sample period (within 1%), which the filters and the drive's search assume."""
    recs = (rec,) if isinstance(rec, Recording) else tuple(rec)
    if not recs:
        raise ConfigError("recording", "give at least one recording")
    periods = [_period(r) for r in recs]
    if max(periods) > 1.01 * min(periods):
        raise ConfigError("recording", "the recordings fitted together must share a sample rate (median periods "
                                       + ", ".join(f"{1e3 * p:.4g}" for p in periods) + " ms)")
    return recs


def fit(rec: Recording | Sequence[Recording], prior: ArmParams | None = None,
        fs: FitSettings = FitSettings()) -> Identified:
    """Identify θ from a recording, or from several of the same arm fitted together (their rows, breakaways and
    dither misfits pooled), and with fs.effects the real-arm effects (gravity, both joints' static friction, the
    drive's delay and lag). prior: its link lengths are kept (kinematics are not identified)."""
    recs = recordings(rec)
    drive = _drive(recs, fs) if fs.effects else None
    delay, lag = (drive.delay, drive.lag) if drive is not None else (0.0, 0.0)
    (A1, y1, A2, (q2, slide2, h)), (theta, (r1, r2), (s1, s2), (w1, w2)) = _linear(recs, fs, delay, lag)
    if drive is not None:
        # The low-frequency search fixes the drive's total latency; the dither splits it (identification/dither.py),
        # with the inertia just found, and the linear fit is made again behind the split drive.
        try:
            found = ArmParams().replace(**dict(zip(NAMES, map(float, theta[:7]), strict=True)))
        except ConfigError:
            found = None  # not a physical arm: refused below, with its reason
        runs = [(hu, tau, qu) for hu, _, qu, tau in map(_uniform, recs)]
        split = split_drive(runs, found, drive) if found is not None else None
        if split is not None:
            drive = split
            (A1, y1, A2, (q2, slide2, h)), (theta, (r1, r2), (s1, s2), (w1, w2)) = _linear(
                recs, fs, drive.delay, drive.lag)
    n1, n2 = len(y1), len(A2)
    ncol = A1.shape[1]
    A = np.vstack([w1 * A1, w2 * A2])
    r = np.concatenate([w1 * r1, w2 * r2])
    scale = np.linalg.norm(A, axis=0)
    As = A / scale
    cond = float(np.linalg.cond(As))
    if not cond < MAX_CONDITION:
        raise ConfigError("recording", f"does not identify the arm: the regressor's condition number is {cond:.3g} "
                                       f"(at most {MAX_CONDITION:g}); the excitation must move both joints in both "
                                       "directions at several speeds")
    dof = max(1, len(r) - ncol)
    # Filtered samples are not independent: about 2·cutoff/fs of them carry new information.
    corr = max(1.0, 0.5 / (h * fs.cutoff))
    cov = (float(r @ r) / dof) * corr * np.linalg.inv(As.T @ As) / np.outer(scale, scale)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    base = prior if prior is not None else ArmParams()
    changes = {n: float(v) for n, v in zip(NAMES, theta[:7], strict=True)}
    effects = None
    if fs.effects:
        assert drive is not None
        effects = effects_of(recs, theta, cov, drive, fs, changes)
        changes.update(effects.arm_changes())
    try:
        arm = base.replace(**changes)
    except ConfigError as e:
        raise ConfigError("fit", f"the identified parameters are not a physical arm: {e}") from None
    return Identified(arm, theta[:7], se[:7], (n1, n2), (s1, s2), cond, _coverage(q2, slide2), effects)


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


def validate(arm: ArmParams, rec: Recording, *, delay: float = 0.0, lag: float = 0.0) -> Validation:
    """Predict rec (which must start at rest, as an excitation does) with arm behind a drive of this delay and
    lag (s), open loop."""
    x = simulate_torques(arm, (float(rec.q[0, 0]), float(rec.q[0, 1])), rec.t, rec.tau, delay=delay, lag=lag)
    e = x[:, :2] - rec.q
    peak, rms = np.max(np.abs(e), axis=0), np.sqrt(np.mean(e * e, axis=0))
    return Validation(rec.t, rec.q, x[:, :2], (float(peak[0]), float(peak[1])), (float(rms[0]), float(rms[1])))


def controller_yaml(ident: Identified, header: str = "") -> str:
    """The controller section of a params file holding the identified arm, for --params-file (stack it
    after a strategy file: later files win). The standard errors go in the comment above."""
    values: dict[str, object] = {"inertia_source": "constants",
                                 **{n: float(v) for n, v in zip(NAMES, ident.theta, strict=True)}}
    # Plans are vetted on arms this far off the fit (planning/robust.py), not the 5% an unidentified belief needs.
    values["vet_uncertainty"] = round(ident.uncertainty(), 4)
    notes = header.splitlines() + ["standard errors: " + ", ".join(
        f"{n} {float(se):.2g} {u}" for n, se, u in zip(NAMES, ident.std_error, UNITS, strict=True)),
        "vet_uncertainty: three standard errors of the least certain parameter, relative, at least "
        f"{VET_FLOOR:g}: plans are vetted on arms that far off"]
    fx = ident.effects
    if fx is not None:
        # Every effect is written, found or not, so that adopting this fit replaces an older belief whole.
        a = ident.arm
        d = fx.drive
        values.update(g1=a.g1, g2=a.g2, gravity_phase=a.gravity_phase, tilt=0.0, Fs1=a.Fs1, Fs2=a.Fs2,
                      stribeck_velocity=a.stribeck_velocity, drive_delay=float(d.delay),
                      drive_lag=float(d.lag))
        notes += fx.lines()
    doc = {"underact2r_controller": {"ros__parameters": values}}
    return "".join(f"# {h}\n" for h in notes) + yaml.safe_dump(doc, sort_keys=False)
