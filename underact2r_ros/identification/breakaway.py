"""Joint 1's static friction from its breakaways, by the motion that follows each (ROS-free).

Every excitation segment starts from rest under a rising torque, so joint 1 breaks away where what it must bear
reaches Fs1. A coarse encoder sees the first count tens of ms later, and where in its count the rest left the
joint is unknown, so the first count alone dates the breakaway to ±40% of that delay. The motion that follows
crosses many counts, and its shape is the identified arm's: for a candidate Fs1 the identified arm (its seven
parameters, gravity and drive) is run from the rest under the recorded command, and the measured angles are
compared with its joint 1 over the window from the last samples at rest until the joint has moved MOVED (or
SPAN has passed). The offset within the count is free (the mean difference is removed). The least squared
difference wins; its curvature, with the residual as the noise, gives the breakaway's standard error, and the
breakaways combine by inverse variance after those more than REJECT spreads from their weighted median are dropped
(the spread: the standard error and the breakaways' own scatter; a segment whose torque starts with a step dates
nothing: its cost is flat on one side).

Times in s, angles in rad, torques in N·m.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

import numpy as np

from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import ArmParams
from underact2r_ros.identification.effects import breakaway_starts

MOVED = 0.01        # rad: the window ends when joint 1 has moved this far from its rest
SPAN = 0.3          # s: or this long after the first moved sample
BEFORE = 3          # samples at rest before the first moved one that enter the comparison
LEVELS = (1.0, 2.5)  # the candidates' range, in F1
GRID = 31
REJECT = 3.0
# With a hint (the same rest's level in the previous round of a fixed point), the grid is searched this many points
# either side of it first, and in full only when its least cost lies at that window's edge.
NEAR = 3


def _start(tau: np.ndarray, k0: int, kb: int) -> int | None:
    """The last sample of the rest [k0, kb) whose command is zero: the drive is at rest there (the excitation's
    dwell), so a run from it needs no drive state. None if the command never was zero."""
    zero = np.flatnonzero(tau[k0:kb] == 0.0)
    return int(k0 + zero[-1]) if len(zero) else None


def run_from_rest(arm: ArmParams, t: np.ndarray, tau: np.ndarray, q: np.ndarray, ks: int, ke: int, *,
                  delay: float, lag: float) -> np.ndarray:
    """Both joints' angles at samples ks..ke (rad), (ke − ks + 1, 2), of the arm run from rest at the measured
    angles of sample ks under the recorded command."""
    plant = make_arm(arm, (float(q[ks, 0]), float(q[ks, 1])), delay=delay, lag=lag, t0=float(t[ks]))
    out = np.empty((ke - ks + 1, 2))
    for k in range(ks, ke + 1):
        x = plant.x
        out[k - ks, 0], out[k - ks, 1] = x[0], x[1]
        if k < ke:
            plant.step(float(tau[k]), float(t[k + 1] - t[k]))
    return out


def window(t: np.ndarray, tau: np.ndarray, q: np.ndarray, k0: int, kb: int, *, count: float,
           joint: int) -> tuple[int, int, int] | None:
    """(ks, lo, ke): the run starts at ks (the rest's last zero command) and the joint's angle is compared over
    samples lo..ke, from BEFORE samples before its first moved one until it has moved MOVED (or SPAN has passed).
    None if the command never was zero in the rest or the joint does not move within SPAN."""
    ks = _start(tau, k0, kb)
    if ks is None:
        return None
    h = float(np.median(np.diff(t[ks:kb + 1]))) if kb > ks else float(t[1] - t[0])
    first = kb
    while joint and first < len(t) - 1 and abs(q[first, joint] - q[k0, joint]) <= count:
        first += 1
        if (first - kb) * h > SPAN:
            return None
    ke = first
    while ke < len(t) - 1 and abs(q[ke, joint] - q[k0, joint]) < MOVED and (ke - first) * h < SPAN:
        ke += 1
    return ks, max(ks, first - BEFORE), ke


def one_breakaway(arm: ArmParams, t: np.ndarray, tau: np.ndarray, q: np.ndarray, k0: int, kb: int, *,
                  delay: float, lag: float, count: float, joint: int = 0,
                  near: float | None = None) -> tuple[float, float] | None:
    """(Fs of the joint, its standard error) in N·m from the breakaway that ends the rest [k0, kb) of joint 1, or
    None if it dates nothing (no zero command to start from, the joint does not move within SPAN of the first
    moved sample, or the least cost at the candidates' edge). joint 1 (index 1): link 2 breaks away once the
    coupling of link 1's start reaches its static level; the arm must hold joint 1's own. near: a level (N·m) the
    least cost is expected close to; the result is the full grid's wherever its least cost lies inside the window
    searched around it."""
    from scipy.optimize import minimize_scalar

    span = window(t, tau, q, k0, kb, count=count, joint=joint)
    if span is None:
        return None
    ks, lo, ke = span
    measured = q[lo:ke + 1, joint] - q[ks, joint]
    coulomb = arm.F2 if joint else arm.F1
    name = "Fs2" if joint else "Fs1"

    def cost(level: float) -> float:
        s = run_from_rest(arm.replace(**{name: level}), t, tau, q, ks, ke, delay=delay, lag=lag)[:, joint]
        d = measured - (s[lo - ks:] - s[0])
        return float(np.sum((d - d.mean()) ** 2))

    grid = coulomb * np.linspace(*LEVELS, GRID)
    i = _least(cost, grid, near)
    if i == GRID - 1:
        return None
    best = minimize_scalar(cost, bounds=(float(grid[max(i - 1, 0)]), float(grid[i + 1])), method="bounded",
                           options={"xatol": 1e-5 * coulomb})
    level, j0 = float(best.x), float(best.fun)
    e = 0.01 * coulomb
    lo_fs = max(level - e, coulomb)
    curv = (cost(lo_fs + 2 * e) - 2.0 * cost(lo_fs + e) + cost(lo_fs)) / (e * e)
    n = len(measured)
    # The residual per sample as the noise, at least a count's quantisation (count²/12).
    sigma2 = max(j0 / max(n - 2, 1), count * count / 12.0)
    se = math.sqrt(2.0 * sigma2 / curv) if curv > 0.0 else math.inf
    return level, se


def _least(cost: Callable[[float], float], grid: np.ndarray, near: float | None) -> int:
    """The grid point of least cost (the first of equals). Each cost is a rollout, and a fixed point's rounds move a
    breakaway's level by a fraction of a grid step, so with a hint the NEAR points either side of it are tried first;
    a least cost inside them is the full grid's where the cost has one valley around its least (a valley beyond a
    ridge elsewhere is found by the first, full, round's hint only)."""
    known: dict[int, float] = {}
    if near is not None and math.isfinite(near):
        c = int(np.argmin(np.abs(grid - near)))
        lo, hi = max(c - NEAR, 0), min(c + NEAR, len(grid) - 1)
        known = {k: cost(float(grid[k])) for k in range(lo, hi + 1)}
        i = lo + int(np.argmin([known[k] for k in range(lo, hi + 1)]))
        if (i > lo or lo == 0) and (i < hi or hi == len(grid) - 1):
            return i
    # The full grid, the window's costs not run again.
    return int(np.argmin([known[k] if k in known else cost(float(g)) for k, g in enumerate(grid)]))


# (recording, k0, kb): a rest of one of the recordings fitted together
Rest = tuple[int, int, int]
# (Fs N·m, its standard error, breakaways used, their rests, every rest's own level as a hint for the next fit)
Level = tuple[float, float, int, tuple[Rest, ...], Mapping[Rest, float]]


class Trace(Protocol):
    """What a breakaway is read from: sample times t (N,) s, the command tau (N,) N·m, the angles q (N, 2) rad (a
    Recording)."""

    t: np.ndarray
    tau: np.ndarray
    q: np.ndarray


def static_friction_fit(arm: ArmParams, traces: Sequence[Trace], *, delay: float, lag: float, count: float,
                        joint: int = 0, hints: Mapping[Rest, float] | None = None) -> Level:
    """A joint's breakaway level from the rests of one or more recordings (behind one drive): (Fs N·m, its standard
    error, breakaways used, their rests (recording, k0, kb), each rest's own level); NaN, 0 and none if none dates
    it. arm: the identified arm (the fitted joint's static level is ignored; for joint 2, index 1, it must hold joint
    1's); delay, lag: the identified drive (s); count: the position resolution (rad); hints: each rest's level from
    a fit of the same recordings on a nearby arm (its last element), where to search first."""
    found: list[tuple[float, float]] = []
    rests: list[Rest] = []
    if not (arm.F2 if joint else arm.F1) > 0.0:
        return math.nan, math.nan, 0, (), {}  # the candidates are multiples of the Coulomb level
    for i, tr in enumerate(traces):
        for k0, kb in breakaway_starts(tr.q, tr.t, tr.tau, count):
            got = one_breakaway(arm, tr.t, tr.tau, tr.q, k0, kb, delay=delay, lag=lag, count=count, joint=joint,
                                near=(hints or {}).get((i, k0, kb)))
            if got is not None and math.isfinite(got[1]) and got[1] > 0.0:
                found.append(got)
                rests.append((i, k0, kb))
    if not found:
        return math.nan, math.nan, 0, (), {}
    each = {r: f[0] for r, f in zip(rests, found, strict=True)}
    levels = np.array([f[0] for f in found])
    w = 1.0 / np.array([f[1] for f in found]) ** 2
    order = np.argsort(levels)
    cum = np.cumsum(w[order])
    median = float(levels[order][int(np.searchsorted(cum, 0.5 * cum[-1]))])
    # A breakaway's standard error counts only the noise in its window. With fine sensors that is far below what
    # the identified arm's own small errors move a breakaway by, and a rejection on it alone kept one or two of
    # six breakaways agreeing to 0.05%. So the scatter counts too, as a normal spread from the median deviation.
    scatter = 1.4826 * float(np.median(np.abs(levels - median)))
    keep = np.abs(levels - median) <= REJECT * np.sqrt(1.0 / w + 1.0 / np.sum(w) + scatter ** 2)
    levels, w = levels[keep], w[keep]
    mean = float(np.sum(w * levels) / np.sum(w))
    se = math.sqrt(1.0 / float(np.sum(w)))
    if len(levels) > 1:
        # Scatter beyond the standard errors widens the combined one.
        chi2 = float(np.sum(w * (levels - mean) ** 2)) / (len(levels) - 1)
        se *= math.sqrt(max(1.0, chi2))
    return mean, se, len(levels), tuple(r for r, k in zip(rests, keep, strict=True) if k), each
