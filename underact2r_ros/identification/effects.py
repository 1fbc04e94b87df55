"""Identification of the real-arm effects beside the seven parameters (ROS-free): the drive's delay and lag, and
static friction from the breakaways.

- Drive: the torque on the joint is the command delayed by D and passed through a first-order lag T. Both enter
  the dynamics only through joint 1's torque, so for each candidate (D, T) the recorded command is shaped exactly
  (held per sample, delayed, lagged in closed form, averaged over each sample's centred period as the fit's
  derivatives are) and the linear fit's weighted residual is evaluated; the least one wins, refined by a parabola
  through its neighbours. The fit inside is the same linear regression, so the search costs a projection per
  candidate. Below a few Hz it fixes the sum delay + lag; identification/dither.py splits it.
- The rests that start the excitation's segments, where joint 1 breaks away (identification/breakaway.py fits
  the level of each).

Times in s, angles in rad, torques in N·m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

DELAYS = tuple(0.5e-3 * k for k in range(21))   # s: 0-10 ms
LAGS = tuple(1e-3 * k for k in range(16))       # s: 0-15 ms
OVERSAMPLE = 8


def fine_torque(tau: np.ndarray, h: float, delay: float, lag: float) -> np.ndarray:
    """The torque on joint 1 (N·m) on a grid OVERSAMPLE times finer than the samples, each value the exact mean
    over its fine step, when the command tau[k] is held over [t_k, t_k + h), delayed by delay (s) and lagged by
    lag (s). Fine step j covers [t_0 − h/2 + j h/OVERSAMPLE, ...)."""
    return lagged(delayed_command(tau, h, delay), h, lag)


def delayed_command(tau: np.ndarray, h: float, delay: float) -> np.ndarray:
    """:func:`fine_torque` before the lag: the held command delayed by delay (s), per fine step (N·m)."""
    n = len(tau)
    d = h / OVERSAMPLE
    before = tau[0] if delay == 0.0 else 0.0

    def command(k: np.ndarray) -> np.ndarray:
        return np.where(k >= 0, tau[np.clip(k, 0, n - 1)], before)

    # Fine steps j cover [t_0 − h/2 + j d, ... + d); the command there is the one given delay earlier. A delay
    # that is not a whole number of fine steps puts a switch inside one: its mean weighs both commands, so the
    # shaped torque moves with the delay continuously (a search over it sees no steps).
    starts = -0.5 * h + np.arange(n * OVERSAMPLE) * d - delay
    first = np.floor(starts / h + 1e-9).astype(int)
    switch = (first + 1) * h
    frac = np.clip((switch - starts) / d, 0.0, 1.0)
    return frac * command(first) + (1.0 - frac) * command(first + 1)


def lagged(u: np.ndarray, h: float, lag: float) -> np.ndarray:
    """A fine-step torque (:func:`delayed_command`) through the first-order lag (s), each step's exact mean."""
    if not lag > 0.0:
        return u
    from scipy.signal import lfilter

    d = h / OVERSAMPLE
    a = math.exp(-d / lag)
    start = lfilter([0.0, 1.0 - a], [1.0, -a], u)  # the lagged torque at each fine step's start
    return u + (start - u) * (lag / d) * (1.0 - a)     # its exact mean over the step


def shaped_torque(tau: np.ndarray, h: float, delay: float, lag: float) -> np.ndarray:
    """The torque on joint 1 averaged over [t_k − h/2, t_k + h/2] (N·m) when the command tau[k] is held over
    [t_k, t_k + h), delayed by delay (s) and lagged by lag (s). With neither it is (τ_k + τ_(k−1))/2."""
    if delay == 0.0 and lag == 0.0:
        return 0.5 * (tau + np.concatenate([[tau[0]], tau[:-1]]))
    return period_means(fine_torque(tau, h, delay, lag))


def period_means(u: np.ndarray) -> np.ndarray:
    """A fine-step torque's mean over each sample's centred period, [t_k − h/2, t_k + h/2] (N·m)."""
    return u.reshape(-1, OVERSAMPLE).mean(axis=1)


@dataclass(frozen=True)
class DriveFit:
    """The drive found: delay, lag (s), their standard errors (s), the low-frequency search's residual per
    candidate, and whether the dither split the two (else only their sum is known: below a few Hz a lag is a
    delay)."""

    delay: float
    lag: float
    delay_se: float
    lag_se: float
    table: tuple[tuple[float, float, float], ...]
    split: bool = False


def curvature_covariance(cost: Callable[[np.ndarray], float], x: np.ndarray, steps: np.ndarray,
                         sigma2: float) -> np.ndarray | None:
    """The covariance 2σ²·H⁻¹ of a least-squares fit whose summed squared misfit is cost, at its minimum x, with H
    the Hessian by central differences of the given steps (one per coordinate, each pair evaluated once); sigma2:
    the noise per residual. None if H is singular."""
    n = len(x)
    hess = np.empty((n, n))
    for i in range(n):
        for k in range(i, n):
            ei, ek = np.eye(n)[i] * steps[i], np.eye(n)[k] * steps[k]
            hess[i, k] = hess[k, i] = (cost(x + ei + ek) - cost(x + ei - ek) - cost(x - ei + ek)
                                       + cost(x - ei - ek)) / (4.0 * steps[i] * steps[k])
    try:
        return 2.0 * sigma2 * np.linalg.inv(hess)
    except np.linalg.LinAlgError:
        return None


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
