"""The set-valued friction law's choice: which joints are stuck, and which way the others slide, at a state.

Joints with non-zero velocity slide in its direction; for each joint at exactly zero velocity try stuck, then
sliding either way, and keep the first combination whose stuck joints need at most their static level F_i and whose
released joints accelerate the way they slide. With a positive-definite inertia this combination is unique (the
friction LCP has a P-matrix); at a round-off tie the least violating one is chosen. Units: rad, rad/s, N·m.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Final, TypeVar

from underact2r_ros.core.model import ArmParams, Mode, joint_dynamics

X = TypeVar("X", bound=Sequence[float])  # any state [q1, q2, dq1, dq2, ...] (the plant's carries more after these)
_AT_REST: Final = (0, 1, -1)


def _violation(p: ArmParams, k1: int, k2: int, v1: float, v2: float, a1: float, a2: float, f1: float,
               f2: float) -> float:
    """How far mode (k1, k2) is from consistent at joint speeds (v1, v2), given its accelerations and needs: a stuck
    joint by max(0, |f| − F), a released one at rest by accelerating against its direction; 0 if consistent.
    Per joint, written out (compiled: no tuples of tuples)."""
    violation = 0.0
    if k1 == 0:
        d = abs(f1) - p.static1
        violation += d if d > 0.0 else 0.0
    elif v1 == 0.0 and k1 * a1 <= 0.0:
        violation += -k1 * a1 + 1e-300
    if k2 == 0:
        d = abs(f2) - p.static2
        violation += d if d > 0.0 else 0.0
    elif v2 == 0.0 and k2 * a2 <= 0.0:
        violation += -k2 * a2 + 1e-300
    return violation


def _options(v: float) -> tuple[int, ...]:
    return (1 if v > 0.0 else -1,) if v != 0.0 else _AT_REST


def consistent_mode(p: ArmParams, x: X, tau: float,
                    dynamics: Callable[[X, float, Mode], tuple[float, float, float, float]] | None = None) -> Mode:
    """The mode the law picks at state x under τ (module docstring). ``dynamics(x, tau, mode) -> (a1, a2, need1,
    need2)`` defaults to :func:`~underact2r_ros.core.model.mode_dynamics` of p (a plant with extra loads passes its
    own, so that selection and integration agree)."""
    return _pick(p, x[0], x[1], x[2], x[3], tau, x, dynamics)


def mode_at(p: ArmParams, q1: float, q2: float, dq1: float, dq2: float, tau: float) -> Mode:
    """:func:`consistent_mode` under the arm's own dynamics at (q1, q2, dq1, dq2) one by one: compiled, called
    natively, nothing boxed (the plant without extra loads selects its modes here)."""
    return _pick(p, q1, q2, dq1, dq2, tau, None, None)


def _pick(p: ArmParams, q1: float, q2: float, v1: float, v2: float, tau: float, x: X | None,
          dynamics: Callable[[X, float, Mode], tuple[float, float, float, float]] | None) -> Mode:
    if v1 != 0.0 and v2 != 0.0:
        return (1 if v1 > 0.0 else -1, 1 if v2 > 0.0 else -1)  # both slide: one mode, whatever the dynamics
    best, best_violation = None, math.inf
    for k1 in _options(v1):
        for k2 in _options(v2):
            if dynamics is None or x is None:  # the model's own, called natively
                a1, a2, f1, f2 = joint_dynamics(p, q1, q2, v1, v2, tau, (k1, k2))
            else:
                a1, a2, f1, f2 = dynamics(x, tau, (k1, k2))
            violation = _violation(p, k1, k2, v1, v2, a1, a2, f1, f2)
            if violation == 0.0:
                return (k1, k2)
            if violation < best_violation:
                best, best_violation = (k1, k2), violation
    assert best is not None  # some mode has a finite violation
    return best
