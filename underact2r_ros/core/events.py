"""Locating a stick/slip event inside one integration substep (pure; the plant supplies the step).

Within a substep the torque is constant and the friction mode fixed, so the state is a smooth function
of the time s into the substep, ``trial(s)``, and each joint has a continuous margin that is >= 0 while the
mode holds (``value(x) -> (holds, g, stuck)``: whether it holds, the least margin, and the stuck joints'
own margins). Times in s, margins in the units of the plant (N·m or rad/s).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

S = TypeVar("S")  # the plant's state, whatever it holds; passed through, never looked into


def locate(trial: Callable[[float], S], value: Callable[[S], tuple[bool, float, list[float]]], ga: float, b: float,
           xb: S, gb: float, tol: float) -> tuple[float, S]:
    """The first failure of the mode in (0, b], to within tol (s): (s, x there, just past it).

    The mode holds at 0 with margin ga >= 0 and has failed by b (state xb, margin gb < 0). Illinois regula
    falsi on the margin, each trial kept well inside the bracket so that it always shrinks.
    """
    a, side = 0.0, 0
    while b - a > tol:
        m = b - gb * (b - a) / (gb - ga) if ga > 0.0 and gb < 0.0 else 0.5 * (a + b)
        m = min(max(m, a + 0.1 * (b - a) * (side == 1) + 0.25 * tol),
                b - 0.1 * (b - a) * (side == -1) - 0.25 * tol)
        xm = trial(m)
        hm, gm, _ = value(xm)
        if hm:
            a, ga = m, max(gm, 0.0)
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            b, xb, gb = m, xm, gm
            if side == 1:
                ga *= 0.5
            side = 1
    return b, xb


def dip_inside(trial: Callable[[float], S], value: Callable[[S], tuple[bool, float, list[float]]],
               g0: Sequence[float], g1: Sequence[float], h: float) -> tuple[float, S] | None:
    """A point (s, x) inside a substep of h s where a stuck joint's margin dips below 0 although both ends
    hold, or None. g0, g1: the stuck joints' margins F_i − |need_i| at the ends. The need is smooth within
    the substep, so a quadratic through its margin at the start, middle and end finds a short excursion."""
    xm = trial(0.5 * h)
    gm = value(xm)[2]
    if min(gm) < 0.0:
        return 0.5 * h, xm
    for a, b, m in zip(g0, g1, gm, strict=True):
        c = 2.0 * (a + b - 2.0 * m)
        if c <= 0.0:
            continue
        u = -(b - a - c) / (2.0 * c)  # the quadratic a + (b − a − c) u + c u², u in (0, 1)
        if 0.0 < u < 1.0 and a + (b - a - c) * u + c * u * u < 0.0:
            xs = trial(u * h)
            if not value(xs)[0]:
                return u * h, xs
    return None
