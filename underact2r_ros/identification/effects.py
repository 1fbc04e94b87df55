"""Identification of the real-arm effects beside the seven parameters (ROS-free): the drive's delay and lag, and
static friction from the breakaways.

- Drive: the torque on the joint is the command delayed by D and passed through a first-order lag T. Both enter
  the dynamics only through joint 1's torque, so for each candidate (D, T) the recorded command is shaped exactly
  (held per sample, delayed, lagged in closed form, averaged over each sample's centred period as the fit's
  derivatives are) and the linear fit's weighted residual is evaluated; the least one wins, refined by a parabola
  through its neighbours. The fit inside is the same linear regression, so the search costs a projection per
  candidate.
- Static friction: every excitation segment starts from rest under a smoothly rising torque, so joint i breaks
  away where what it must bear reaches Fs_i. Joint 1 bears τ − G1 while both rest. After the breakaway its
  acceleration grows from zero with the torque's excess, so q1 − q1(rest) = r (t − t_b)³ / (6 m11) for a torque
  rising at r N·m/s: the first sample a count away dates t_b back, and Fs1 = |τ(t_b) − G1|. Joint 2, still held
  while link 1 moves, bears the coupling m12 q̈1 + c3 sin q2 q̇1² + G2 (filtered signals) at its own breakaway.

Times in s, angles in rad, torques in N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DELAYS = tuple(0.5e-3 * k for k in range(21))   # s: 0-10 ms
LAGS = tuple(1e-3 * k for k in range(16))       # s: 0-15 ms
OVERSAMPLE = 8


def shaped_torque(tau: np.ndarray, h: float, delay: float, lag: float) -> np.ndarray:
    """The torque on joint 1 averaged over [t_k − h/2, t_k + h/2] (N·m) when the command tau[k] is held over
    [t_k, t_k + h), delayed by delay (s) and lagged by lag (s). With neither it is (τ_k + τ_(k−1))/2."""
    n = len(tau)
    if delay == 0.0 and lag == 0.0:
        return 0.5 * (tau + np.concatenate([[tau[0]], tau[:-1]]))
    from scipy.signal import lfilter

    d = h / OVERSAMPLE
    # Fine steps j cover [t_0 − h/2 + j d, ... + d); the command there is the one given delay earlier.
    centres = -0.5 * h + (np.arange(n * OVERSAMPLE) + 0.5) * d - delay
    idx = np.floor(centres / h + 1e-9).astype(int)
    u = np.where(idx >= 0, tau[np.clip(idx, 0, n - 1)], tau[0] if delay == 0.0 else 0.0)
    if lag > 0.0:
        a = math.exp(-d / lag)
        start = lfilter([0.0, 1.0 - a], [1.0, -a], u)  # the lagged torque at each fine step's start
        u = u + (start - u) * (lag / d) * (1.0 - a)     # its exact mean over the step
    return u.reshape(n, OVERSAMPLE).mean(axis=1)


@dataclass(frozen=True)
class DriveFit:
    """The drive found by the search: delay, lag (s), their standard errors (s), the residual per candidate."""

    delay: float
    lag: float
    delay_se: float
    lag_se: float
    table: tuple[tuple[float, float, float], ...]


def _refine(xs: tuple[float, ...], costs: list[float], i: int) -> tuple[float, float]:
    """The minimum of the parabola through costs[i−1..i+1] (at xs), and a standard error from its curvature."""
    step = xs[1] - xs[0]
    if 0 < i < len(xs) - 1:
        c0, c1, c2 = costs[i - 1], costs[i], costs[i + 1]
        curv = c0 - 2 * c1 + c2
        if curv > 0.0:
            x = xs[i] + 0.5 * step * (c0 - c2) / curv
            # cost = n·σ²-scaled: one unit of normalised cost is one standard error's worth (chi² + 1).
            se = step * math.sqrt(2.0 / max(curv, 1e-300))
            return x, min(se, step)
    return xs[i], step


def search_drive(residual, delays: tuple[float, ...] = DELAYS, lags: tuple[float, ...] = LAGS) -> DriveFit:
    """The (delay, lag) of least residual(delay, lag) (a normalised chi², one unit per standard error)."""
    table = []
    grid = np.empty((len(delays), len(lags)))
    for i, dl in enumerate(delays):
        for j, lg in enumerate(lags):
            grid[i, j] = residual(dl, lg)
            table.append((dl, lg, float(grid[i, j])))
    bi, bj = (int(v) for v in np.unravel_index(int(np.argmin(grid)), grid.shape))
    delay, dse = _refine(delays, list(grid[:, bj]), bi)
    lag, lse = _refine(lags, list(grid[bi, :]), bj)
    return DriveFit(max(0.0, float(delay)), max(0.0, float(lag)), float(dse), float(lse), tuple(table))


def breakaway_starts(q: np.ndarray, t: np.ndarray, tau: np.ndarray, count: float, *, rest: float = 0.5,
                     ) -> list[tuple[int, int]]:
    """(k0, kb): for each rest of both joints longer than ``rest`` s under a torque that then rises, the rest's
    first sample k0 and the first sample kb where joint 1 is more than ``count`` rad away from it."""
    out = []
    n = len(t)
    k = 1
    while k < n - 1:
        # A rest: q1 and q2 unchanged (within a count) for `rest` seconds.
        j = k
        while j < n - 1 and abs(q[j, 0] - q[k, 0]) <= count and abs(q[j, 1] - q[k, 1]) <= count:
            j += 1
        if t[j - 1] - t[k] >= rest and j < n - 1 and np.any(tau[k:j] != 0.0):
            out.append((k, j))
        k = max(j, k + 1)
    return out


def _breakaway_time(t: np.ndarray, need: np.ndarray, k0: int, kb: int, dq: float, m11: float, coulomb: float,
                    stribeck: float) -> float:
    """When joint 1 broke away (s): from t_b on it slides under |need(t)| against a friction that falls from
    |need(t_b)| (its static level) to F1 on the Stribeck curve of speed scale stribeck (rad/s), and has moved dq by
    t[kb] (integrated in 0.5 ms steps, t_b to 1e-6 s of the sample interval). Coarse encoders see the first count
    only after that fall."""
    sign = 1.0 if need[kb] > 0.0 else -1.0
    lo, hi = float(t[k0]), float(t[kb])
    for _ in range(25):
        tb = 0.5 * (lo + hi)
        fs = abs(float(np.interp(tb, t, need)))
        n = max(2, int((t[kb] - tb) / 5e-4))
        dt = (t[kb] - tb) / n
        v = x = 0.0
        for i in range(n):
            tm = tb + (i + 0.5) * dt
            vm = v + 0.5 * dt * (sign * float(np.interp(tb + i * dt, t, need)) - coulomb
                                 - (fs - coulomb) * math.exp(-(v / stribeck) ** 2)) / m11
            acc = (sign * float(np.interp(tm, t, need)) - coulomb - (fs - coulomb) * math.exp(-(vm / stribeck) ** 2))
            x += dt * vm
            v = max(0.0, v + dt * acc / m11)
        lo, hi = (tb, hi) if x > dq else (lo, tb)
    return 0.5 * (lo + hi)


def static_friction_1(t: np.ndarray, q: np.ndarray, torque: np.ndarray, g1: np.ndarray, m11: np.ndarray,
                      count: float, coulomb: float | None = None, stribeck: float = 0.01,
                      ) -> tuple[float, float, int]:
    """Joint 1's breakaway level from the rests in a recording: (Fs1, its standard error, breakaways used).

    torque: the torque on the joint per sample (N·m, shaped by the drive); g1: G1 at each sample; m11 at each
    sample (kg m²); count: the position resolution (rad); coulomb: F1 (N·m) to date the breakaways with the fall
    of friction to it on the Stribeck curve (speed scale stribeck, rad/s: coarse encoders), or None: as if it stayed
    (fine ones, whose first count comes before any fall).
    """
    levels = []
    for k0, kb in breakaway_starts(q, t, torque, count):
        need = torque - g1[k0]
        if kb - k0 < 6:
            continue
        r = float(np.polyfit(t[kb - 5:kb + 1], need[kb - 5:kb + 1], 1)[0])
        dq = abs(q[kb, 0] - q[k0, 0])
        if r * need[kb] <= 0.0:
            continue
        tb = t[kb] - (6.0 * m11[k0] * dq / abs(r)) ** (1.0 / 3.0)
        if coulomb is not None:
            # A coarse reading changes when the joint crosses the next count, which the rest left anywhere
            # between 0 and a count away: half a count is the unbiased guess of how far it had moved.
            tb = _breakaway_time(t, need, k0, kb, 0.5 * count, m11[k0], coulomb, stribeck)
        lo = int(np.searchsorted(t, tb)) - 1
        if lo < k0:
            continue
        # The need rose steadily from the breakaway to the first moved sample: a jump dates nothing.
        steps = np.diff(need[lo:kb + 1])
        if np.any(steps * np.sign(need[kb]) <= 0.0) or np.max(np.abs(steps)) > 0.2 * abs(need[kb]):
            continue
        levels.append(abs(float(np.interp(tb, t[lo:kb + 1], need[lo:kb + 1]))))
    if not levels:
        return math.nan, math.nan, 0
    a = np.array(levels)
    se = float(np.std(a, ddof=1) / math.sqrt(len(a))) if len(a) > 1 else math.nan
    return float(np.median(a)), se, len(a)
