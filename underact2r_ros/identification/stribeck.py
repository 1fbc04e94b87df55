"""The Stribeck velocity from the breakaways' motion, where the data support it (ROS-free).

A joint's friction falls from its static level Fs to Coulomb's F as it speeds up, over the Stribeck velocity vs:
F + (Fs − F)·exp(−(v/vs)²). That happens in the first hundredths of a radian after a breakaway, the windows the
static levels are fitted on (identification/breakaway.py), and in one window vs and Fs trade off. Across
breakaways under different torque rises the trade differs, so one fit of the three (Fs1, Fs2, vs) to every kept
breakaway's windows of both joints at once tells them apart where the positions are fine enough: each breakaway's
run from rest (identification/breakaway.py) is compared with both joints' measured angles, an offset within the
count free per window, and the summed squared differences are minimised (Nelder–Mead, from the static levels'
fixed point and the belief's vs). Through 14-bit encoders the sum hardly changes with vs (docs/real_arm.md), and a
fit free to roam there carries the levels with it: so the sum is joined by a weak prior, the belief's vs known to a
factor of PRIOR_FACTOR (one standard deviation of ln vs, weighed against the sum by the residual per sample: a
maximum a posteriori fit). Where the data fix vs it hardly matters; where they do not, vs stays near the belief's
and the levels with it. The curvature of the
whole, with the residual per sample as the noise (at least a count's quantisation), gives the standard errors.
The data support vs when it is known to SUPPORT (relative); otherwise the belief's vs stands and the fit says so
(the levels fitted with it replace the fixed point's either way, identification/arm_effects.py).

Velocities in rad/s, torques in N·m, angles in rad, times in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from underact2r_ros.core.model import ArmParams
from underact2r_ros.identification.breakaway import Rest, Trace, run_from_rest, window
from underact2r_ros.identification.effects import curvature_covariance

SUPPORT = 0.2           # the largest relative standard error at which vs is taken
VS_RANGE = (1e-3, 0.2)  # rad/s, where vs is searched
# The belief's vs is known to this factor (one standard deviation of ln vs): a real joint's 0.004-0.025 rad/s about
# the belief's 0.01 lies within it (set before any fit was run with it; RESULTS §4aa).
PRIOR_FACTOR = 2.5


@dataclass(frozen=True)
class StribeckFit:
    """vs (rad/s), its standard error (rad/s), whether the data support it, the static levels fitted with it and
    their standard errors (N·m), and how many windows (of both joints) the fit compared."""

    velocity: float
    se: float
    supported: bool
    Fs1: float
    Fs1_se: float
    Fs2: float
    Fs2_se: float
    windows: int


def stribeck_fit(arm: ArmParams, traces: Sequence[Trace], *, rests: tuple[tuple[Rest, ...], tuple[Rest, ...]],
                 delay: float, lag: float, count: float) -> StribeckFit:
    """Fs1, Fs2 and the Stribeck velocity fitted together. arm: the identified arm holding the static levels'
    fixed point (the start); traces: the recordings (t s, tau N·m per sample, q rad); rests: each joint's kept
    breakaways (recording, k0, kb) from identification/breakaway.py; delay, lag: the identified drive (s); count:
    the position resolution (rad)."""
    from scipy.optimize import minimize

    # Keyed by (recording, the run's first sample): one run from each rest serves both joints' windows.
    runs: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    for joint, kept in enumerate(rests):
        for i, k0, kb in kept:
            tr = traces[i]
            span = window(tr.t, tr.tau, tr.q, k0, kb, count=count, joint=joint)
            if span is not None:
                runs.setdefault((i, span[0]), []).append((joint, span[1], span[2]))
    n_windows = sum(len(v) for v in runs.values())
    none = StribeckFit(arm.stribeck_velocity, math.inf, False, arm.static1, math.inf, arm.static2, math.inf,
                       n_windows)
    if not runs or not all(any(j == joint for v in runs.values() for j, _, _ in v) for joint in (0, 1)):
        return none  # both levels need a window of their own joint
    samples = sum(ke - lo + 1 for v in runs.values() for _, lo, ke in v)
    f1, f2, vs0 = arm.F1, arm.F2, arm.stribeck_velocity

    def misfit(p: np.ndarray) -> float:
        # p: Fs1/F1, Fs2/F2, ln vs; a level below Coulomb is Coulomb's.
        vs = math.exp(min(max(float(p[2]), math.log(VS_RANGE[0])), math.log(VS_RANGE[1])))
        a = arm.replace(Fs1=f1 * max(float(p[0]), 1.0), Fs2=f2 * max(float(p[1]), 1.0), stribeck_velocity=vs)
        total = 0.0
        for (i, ks), spans in runs.items():
            ke = max(e for _, _, e in spans)
            tr = traces[i]
            s = run_from_rest(a, tr.t, tr.tau, tr.q, ks, ke, delay=delay, lag=lag)
            for joint, lo, e in spans:
                d = (tr.q[lo:e + 1, joint] - tr.q[ks, joint]) - (s[lo - ks:e - ks + 1, joint] - s[0, joint])
                total += float(np.sum((d - d.mean()) ** 2))
        return total

    start = np.array([arm.static1 / f1, arm.static2 / f2, math.log(vs0)])
    dof = max(samples - n_windows - 3, 1)
    at_start = misfit(start)  # the cost's too: the prior adds nothing at the belief's vs
    # The prior's weight: the residual per sample at the start (the fixed point's levels fit well already).
    weight = max(at_start / dof, count * count / 12.0) / math.log(PRIOR_FACTOR) ** 2

    def cost(p: np.ndarray) -> float:
        return misfit(p) + weight * (float(p[2]) - math.log(vs0)) ** 2

    # Stop once the simplex spans 0.1% (of F, of vs) and its costs differ by a millionth of the start's.
    best = minimize(cost, start, method="Nelder-Mead",
                    options={"initial_simplex": start + np.vstack([np.zeros(3), np.diag([0.02, 0.02, 0.3])]),
                             "xatol": 1e-3, "fatol": 1e-6 * at_start, "maxiter": 600})
    x = best.x
    sigma2 = max(misfit(x) / dof, count * count / 12.0)
    steps = np.array([2e-3, 2e-3, 0.05])
    # A level near Coulomb's (a joint without static friction above it) lies within the stencil's reach (two steps
    # either side on the diagonal) of the clamp, where the cost is flat on one side: the curvature seen there was
    # half or less, and the Hessian indefinite (Fs2 = F2 on a tilted arm: no covariance, so the levels' errors were
    # widened by what vs might be, and Fs1 1.5 F1 was left out). It is taken where the whole stencil is above it.
    at = x.copy()
    at[:2] = np.maximum(at[:2], 1.0 + 2.0 * steps[:2])
    cov = curvature_covariance(cost, at, steps, sigma2)
    if cov is None or not np.all(np.diag(cov) > 0.0):
        return none
    se = np.sqrt(np.diag(cov))
    vs = math.exp(float(x[2]))
    return StribeckFit(vs, vs * float(se[2]), float(se[2]) <= SUPPORT and VS_RANGE[0] < vs < VS_RANGE[1],
                       f1 * max(float(x[0]), 1.0), f1 * float(se[0]), f2 * max(float(x[1]), 1.0), f2 * float(se[1]),
                       n_windows)
