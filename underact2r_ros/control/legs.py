"""A move's legs and its final judgement: pure pieces of the controller that hold no stage logic.

A planned move places link 2 at elbow waypoints first, one leg each (Stage 1a to the waypoint, Stage 1b
brakes link 1 wherever it is); the last leg is the two-stage move to the goal (planning/planner.py).
Angles in rad, errors in rad and m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from underact2r_ros.control.coast import Coast
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams, forward_kinematics, wrap_angle
from underact2r_ros.core.native import picklable
from underact2r_ros.core.outcome import FaultKind


@dataclass(frozen=True)
class Legs:
    """waypoints: elbow angles (rad) of the legs before the last; gains: per leg, a factor on the Stage-1a
    law's gain; place_all: the last leg ends after Stage 1b too (link 1 wherever it stopped); via: q1 (rad) that a
    Stage 2 of its own moves link 1 to first, the elbow held where the move starts (None: no such pre-move); coast:
    a one-leg move whose Stage 1 is that coast (control/coast.py; None: Stage 1a and 1b)."""

    waypoints: tuple[float, ...] = ()
    gains: tuple[float, ...] = (1.0,)
    place_all: bool = False
    via: float | None = None
    coast: Coast | None = None

    @classmethod
    def of(cls, waypoints: Sequence[float], leg_gains: Sequence[float], place_only: bool,
           via: float | None = None, coast: Coast | None = None) -> Legs:
        """Checked legs (ValueError naming the argument): finite waypoints, one gain > 0 per leg (default 1).

        waypoints: elbow angles q2 (rad) to place link 2 at first, one leg each: Stage 1a to the waypoint, Stage 1b
        brakes link 1 wherever it is, then the next leg; the last leg is the two-stage move to the goal (see
        planner.py). place_only: the last leg too ends after Stage 1b, link 1 wherever it stopped (the goal's q1 is
        then ignored; the planner predicts legs so). leg_gains: per leg, a factor on the Stage-1a law's gain: a
        quicker Stage 1a builds up less link-1 speed against link 2's friction near the fold. via: q1 (rad) for a
        pre-move before the first leg (a two-stage move with the elbow where it starts: only Stage 2 moves). coast:
        the Stage 1 of a move of one leg, neither a waypoint nor a via nor place_only beside it.
        """
        wps = tuple(float(w) for w in waypoints)
        if not all(math.isfinite(w) for w in wps):
            raise ValueError(f"waypoints must be finite, got {waypoints!r}")
        gains = tuple(float(g) for g in leg_gains) or (1.0,) * (len(wps) + 1)
        if len(gains) != len(wps) + 1 or not all(math.isfinite(g) and g > 0.0 for g in gains):
            raise ValueError(f"leg_gains must be {len(wps) + 1} factors > 0, got {leg_gains!r}")
        if via is not None and not math.isfinite(via):
            raise ValueError(f"via must be finite, got {via!r}")
        if coast is not None and (wps or via is not None or place_only):
            raise ValueError("a coast is the Stage 1 of a one-leg move: no waypoints, via or place_only beside it")
        return cls(wps, gains, bool(place_only), None if via is None else float(via), coast)

    @property
    def count(self) -> int:
        return len(self.waypoints) + 1

    def place_only(self, leg: int) -> bool:
        """Whether leg ends after Stage 1b (a waypoint leg, or every leg with place_all)."""
        return leg < len(self.waypoints) or self.place_all

    def q2(self, leg: int, goal_q2: float) -> float:
        """The elbow angle leg places link 2 at (rad)."""
        return self.waypoints[leg] if leg < len(self.waypoints) else goal_q2


def stage2_distance(q1d: float, q1: float, wrap: bool) -> float:
    """Signed Stage-2 distance from q1 to q1d (rad): the shortest way round when wrap (wrap_joint1)."""
    d = q1d - q1
    return wrap_angle(d) if wrap else d


def final_error(model: ArmParams, settings: ControllerSettings, goal: tuple[float, float], q1: float,
                q2: float) -> tuple[float, float, float]:
    """(q1 error, q2 error) rad, wrapped as the move counts them, and the end-effector error (m)."""
    q1d, q2d = goal
    e1 = wrap_angle(q1 - q1d) if settings.wrap_joint1 else q1 - q1d
    e2 = wrap_angle(q2 - q2d)
    xd, yd = forward_kinematics(model, q1d, q2d)
    x, y = forward_kinematics(model, q1, q2)
    return e1, e2, math.hypot(x - xd, y - yd)


def judge_final(settings: ControllerSettings, err: tuple[float, float, float],
                ee_tolerance: float | None) -> tuple[FaultKind, str] | None:
    """Why a move that came to rest with these errors failed (kind, reason), or None for success."""
    e1, e2, ee = err
    if max(abs(e1), abs(e2)) > settings.final_tolerance:
        return FaultKind.FINAL_ERROR, (f"final joint error ({e1:.3g}, {e2:.3g}) rad exceeds "
                                       f"final_tolerance={settings.final_tolerance} rad")
    if ee_tolerance is not None and ee > ee_tolerance:
        return FaultKind.END_EFFECTOR_ERROR, f"final end-effector error {ee:.3g} m exceeds {ee_tolerance} m"
    return None


picklable(Legs)
