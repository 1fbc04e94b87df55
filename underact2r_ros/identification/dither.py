"""The drive's delay told from its lag by the arm's response to high-frequency torque (ROS-free).

Below a few Hz a first-order lag T acts as a delay T, so a smooth excitation fixes only their sum. Above, they
differ: a lag attenuates (|H| = 1/√(1 + ω²T²)) and a delay does not. The excitation's dither (8-34 Hz,
identification/excitation.py) is where they are told apart.

While both joints slide, joint 1's acceleration answers the torque on it through the arm's inverse inertia, with
friction a constant and the rest of the motion slow. So for a candidate (delay, lag):

- the command is shaped exactly (held per sample, delayed, lagged: :func:`fine_torque`);
- its exact second difference x(t+h) − 2x(t) + x(t−h) is taken (a triangular kernel over ±h) and scaled by the
  identified arm's inverse inertia, first order in the damping that viscous friction and the Coriolis terms add
  at these frequencies;
- summed twice, it is joint 1's predicted response, and after the same zero-phase high-pass as the measured angle
  (which removes the slow motion both share) the two are compared over the rows where both joints slide faster
  than the dither can swing them (so friction keeps its sign through each dither cycle).

The least squared difference wins. The gain is the identified arm's, not fitted, so the attenuation counts. A lag T
attenuates by about ω²T²/2 and the response to a torque A is A/ω², so what tells a lag from a delay is about A·T²/2
at every frequency: it grows with the dither's size (identification/settings.py), the encoders' noise does not. The
search starts on the line delay + lag = the low-frequency search's sum. Standard errors come from the curvature
at the minimum, with the residual as the noise (encoder counts at 250 Hz are nearly white there).

Times in s, angles in rad, torques in N·m.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from underact2r_ros.core.model import ArmParams
from underact2r_ros.identification.effects import OVERSAMPLE, DriveFit, curvature_covariance, fine_torque

HIGH_PASS = 5.0     # Hz: below the dither's lowest frequency, above the excitation's own motion
SLIDE = 0.15        # rad/s: a joint slides (low-passed speed) above this; the rows compared ask more (below)
GUARD = 0.3         # s: rows this close to a stick, stop or reversal of either joint are left out (below)
# The guard is twice the high-pass's reach: near a stick or stop friction grabs, and the response there is not the
# sliding arm's. With 0.15 s the filter carried that into the rows compared, and on the true arm with exact positions
# the least misfit lay 0.3-0.6 ms of lag off the truth (the delay as much the other way); with 0.3 s, within 0.1 ms.
MIN_DITHER = 0.05   # N·m: the high-passed command's RMS over the usable rows below which there is no dither
MIN_ROWS = 500      # usable rows, at least
LAG_MAX = 0.015     # s: the lags searched along the low-frequency sum
STEP = 0.2          # ms: the curvature's steps (and the reach's along the total, at a bound)
DITHER_WINDOW = 0.2  # s: the running RMS of the dither's speed
DITHER_PEAK = 3.0    # its peak, in RMS: a joint slower than this (beyond the sliding threshold) may reverse in it


def dither_speed(q: np.ndarray, h: float) -> np.ndarray:
    """Each joint's speed in the dither's band (7-45 Hz, rad/s) as a running RMS over DITHER_WINDOW: what the
    dither adds to the slow motion. Near 0 in a recording without one (an encoder's quantisation is far weaker
    there). q: the measured angles (rad), (N, 2); h: the sample period (s)."""
    from scipy.signal import butter, sosfiltfilt

    nyq = 0.5 / h
    hi = min(45.0, 0.8 * nyq)
    if hi <= 7.0:
        return np.zeros_like(q)
    sos = butter(2, [7.0 / nyq, hi / nyq], btype="band", output="sos")
    v = np.gradient(sosfiltfilt(sos, q, axis=0), h, axis=0)
    k = max(1, int(round(DITHER_WINDOW / h)))
    box = np.ones(k) / k
    return np.sqrt(np.column_stack([np.convolve(v[:, i] ** 2, box, mode="same") for i in (0, 1)]))


def _second_difference(u: np.ndarray, h: float, n: int) -> np.ndarray:
    """x(t_k + h) − 2 x(t_k) + x(t_k − h) for x'' = u, u on the fine grid of :func:`fine_torque` (exact for a
    torque constant on each fine step)."""
    o = OVERSAMPLE
    d = h / o
    s = (np.arange(2 * o) + 0.5) * d - h
    w = (h - np.abs(s)) * d
    out = np.zeros(n)
    base = np.arange(n) * o - o // 2
    for j in range(2 * o):
        idx = base + j
        ok = (idx >= 0) & (idx < len(u))
        out[ok] += w[j] * u[idx[ok]]
    return out


def _previous(x: np.ndarray) -> np.ndarray:
    """x_(k−1) at k (0 before the first): with c = Σ_{i<=k} of the second differences, the step into t_k."""
    return np.concatenate([[0.0], x[:-1]])


class DitherResponse:
    """Joint 1's response to the command's high frequencies, measured and predicted for a candidate drive."""

    def __init__(self, h: float, tau: np.ndarray, q: np.ndarray, arm: ArmParams) -> None:
        from scipy.signal import butter, sosfiltfilt

        self.h, self.tau, self.n = h, tau, len(tau)
        self._sos = butter(4, HIGH_PASS / (0.5 / h), btype="high", output="sos")
        self._filt = sosfiltfilt
        lp = butter(4, 6.0 / (0.5 / h), output="sos")
        qf = sosfiltfilt(lp, q, axis=0)
        v = np.gradient(qf, h, axis=0)
        c, s = np.cos(q[:, 1]), np.sin(q[:, 1])
        m11, m12, m22 = arm.c1 + arm.c2 + 2.0 * arm.c3 * c, arm.c2 + arm.c3 * c, arm.c2 + 0.0 * c
        s1, s2 = np.abs(v[:, 0]) > SLIDE, np.abs(v[:, 1]) > SLIDE
        both = s1 & s2
        det = m11 * m22 - m12 * m12
        # Joint 1 slides: link 2 sliding too, or carried along with it (then only link 1's row counts).
        self.i11 = np.where(both, m22 / det, 1.0 / m11) * s1
        self.i12 = np.where(both, -m12 / det, 0.0) * s1
        # The damping the motion adds at the dither's frequencies: viscous friction and the Coriolis terms'
        # derivatives along the slow velocity (N·m s/rad).
        sc = arm.c3 * s
        self.d11 = arm.b1 - 2.0 * sc * v[:, 1]
        self.d12 = -2.0 * sc * (v[:, 0] + v[:, 1])
        self.d21 = 2.0 * sc * v[:, 0]
        self.d22 = arm.b2 + 0.0 * c
        g = int(math.ceil(GUARD / h))
        # Compared only where the dither cannot reverse either joint (the linear fit's rule, fit.py): a reversal
        # flips friction within a dither cycle, which the sliding arm's response does not have. With a 5 N·m dither
        # on the true arm with exact positions, rows slower than that put the split up to 0.9 ms off, and the
        # sum 1.2 ms; without them, within 0.2 and 0.1 ms (RESULTS §4ac).
        clear = np.all(np.abs(v) > SLIDE + DITHER_PEAK * dither_speed(q, h), axis=1)
        bad = np.convolve((~clear).astype(float), np.ones(2 * g + 1), mode="same") > 0.5
        bad[: 3 * g] = True
        bad[-3 * g:] = True
        self.use = ~bad
        self.measured = self._hp(q[:, 0])[self.use]

    def _hp(self, x: np.ndarray) -> np.ndarray:
        return self._filt(self._sos, self._filt(self._sos, x))

    def dither_rms(self) -> float:
        """RMS of the high-passed command over the usable rows (N·m)."""
        hp = self._hp(self.tau)[self.use]
        return float(np.sqrt(np.mean(hp * hp))) if len(hp) else 0.0

    def predicted(self, delay: float, lag: float) -> np.ndarray:
        """Joint 1's high-passed response (rad) on the usable rows for a drive of this delay and lag (s)."""
        h = self.h
        u = _second_difference(fine_torque(self.tau, h, delay, lag), h, self.n)
        m1, m2 = self.i11 * u, self.i12 * u
        c1, c2 = np.cumsum(m1), np.cumsum(m2)
        # Velocities at t_k from the steps either side: (Δ_k + Δ_(k−1)) / 2h.
        v1 = self._hp(0.5 * (c1 + _previous(c1))) / h
        v2 = self._hp(0.5 * (c2 + _previous(c2))) / h
        f1 = self.d11 * v1 + self.d12 * v2
        f2 = self.d21 * v1 + self.d22 * v2
        m1 = m1 - h * h * (self.i11 * f1 + self.i12 * f2)
        # Σ_{i<k} of the steps Σ_{j<=i} m1_j is the position at t_k.
        return self._hp(_previous(np.cumsum(np.cumsum(m1))))[self.use]

    def cost(self, delay: float, lag: float) -> float:
        r = self.measured - self.predicted(delay, lag)
        return float(r @ r)


def split_drive(runs: Sequence[tuple[float, np.ndarray, np.ndarray]], arm: ArmParams, total: DriveFit
                ) -> DriveFit | None:
    """The drive's delay and lag from the dither, starting from the low-frequency search's total; None when the
    recordings have too little dither or too few rows where both joints slide (then the total's split stands).

    runs: each recording's (h, tau, q): the sample period (s), the command per sample (N·m), held, and the measured
    angles (rad), (N, 2); their misfits add (one drive behind them all). arm: the identified arm (its inertia sets
    the predicted response's size)."""
    from scipy.optimize import minimize

    r = _Responses([DitherResponse(h, tau, q, arm) for h, tau, q in runs])
    if r.rows < MIN_ROWS or r.dither_rms() < MIN_DITHER:
        return None
    ms = 1e-3
    total_s = total.delay + total.lag
    lags = np.arange(0.0, min(LAG_MAX, total_s + 0.002) + 1e-12, 0.5 * ms)
    line = [r.cost(max(total_s - g, 0.0), g) for g in lags]
    g0 = float(lags[int(np.argmin(line))])
    start = np.array([max(total_s - g0, 0.0), g0]) / ms

    def cost_ms(p: np.ndarray) -> float:
        return r.cost(max(float(p[0]), 0.0) * ms, max(float(p[1]), 0.0) * ms)

    best = minimize(cost_ms, start, method="Nelder-Mead", options={"xatol": 0.01, "fatol": 0.0, "maxiter": 200})
    d, g = (max(float(v), 0.0) for v in best.x)
    # Curvature at the minimum (steps of STEP ms), the residual per usable row as the noise.
    sigma2 = float(best.fun) / max(1, r.rows - 2)
    cov = curvature_covariance(cost_ms, np.array([d, g]), np.array([STEP, STEP]), sigma2)
    dse, gse = ((math.sqrt(max(float(cov[i, i]), 0.0)) * ms for i in (0, 1)) if cov is not None
                else (math.inf, math.inf))
    if min(d, g) < 2.0 * STEP:
        # At a bound (no lag, or no delay) the stencil sees the total's curvature alone, and along the total the
        # misfit grows like (lag²)², not lag² (the attenuation is ω²T²/2): the split is known only as far as the
        # misfit takes to grow by one noise unit along the total (at 3 N·m of dither an arm's lag on the bound had
        # 0.2 ms where that reach was 1.7 ms, and its truth 2.5 ms away).
        reach = _reach(lambda x: cost_ms(np.array([d + g - x, x])), g, d + g, float(best.fun) + sigma2) * ms
        dse, gse = max(dse, reach), max(gse, reach)
    return DriveFit(d * ms, g * ms, dse, gse, total.table, split=True)


class _Responses:
    """Several recordings' dither responses behind one drive: their rows and misfits add."""

    def __init__(self, parts: list[DitherResponse]) -> None:
        self.parts = parts
        self.rows = sum(len(p.measured) for p in parts)

    def dither_rms(self) -> float:
        """RMS of the high-passed command over every usable row (N·m)."""
        sq = sum(p.dither_rms() ** 2 * len(p.measured) for p in self.parts)
        return math.sqrt(sq / self.rows) if self.rows else 0.0

    def cost(self, delay: float, lag: float) -> float:
        return sum(p.cost(delay, lag) for p in self.parts)


def _reach(cost: Callable[[float], float], x0: float, top: float, level: float) -> float:
    """How far from x0 within [0, top] cost first reaches level, the farther of the two ways (a way that ends
    at 0 or top first counts as far as it went), by steps of STEP interpolated linearly."""
    far = 0.0
    for end in (top, 0.0):
        x, c = x0, cost(x0)
        while x != end:
            nxt = min(x + STEP, top) if end > x0 else max(x - STEP, 0.0)
            cn = cost(nxt)
            if cn >= level:
                x += (nxt - x) * (level - c) / max(cn - c, 1e-300)
                break
            x, c = nxt, cn
        far = max(far, abs(x - x0))
    return far
