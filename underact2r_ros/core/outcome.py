"""The one result type of a maneuver (docs/DESIGN.md §5 "One result type").

The offline JSON, the harness's return value and the controller's status are
all views of :class:`Outcome`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any


class FaultKind(str, Enum):
    """Why a move faulted, for code that must not parse reason strings (the reason says it in words)."""

    NOT_FINITE = "not_finite"                    # a measured state was NaN or infinite
    STAGE1A_TIMEOUT = "stage1a_timeout"          # link 2 did not reach q2d in time
    BRAKING_INFEASIBLE = "braking_infeasible"    # link 1 too fast to stop inside the friction cone
    STAGE1B_TIMEOUT = "stage1b_timeout"          # link 1 did not stop in time
    EFFORT_LIMIT = "effort_limit"                # Stage 2 would need more torque than allowed
    UNHOLDABLE = "unholdable"                    # gravity on link 2 (tilted base) beyond what its friction holds
    UNMODELLED_TORQUE = "unmodelled_torque"      # the arm pulls with a torque the belief lacks: identify it
    LINK2_SLIPPED = "link2_slipped"              # and no recovery left
    RECOVERY_TIMEOUT = "recovery_timeout"        # the recovery did not bring the arm to rest
    STOP_TIMEOUT = "stop_timeout"                # a cancel's controlled stop did not
    FINAL_ERROR = "final_error"                  # joint error above final_tolerance
    END_EFFECTOR_ERROR = "end_effector_error"    # end-effector error above the request's tolerance
    ABORTED = "aborted"                          # ended from outside: watchdog, state jump, two sources, ...
    MOVE_TIMEOUT = "move_timeout"                # an offline rollout ran past its time budget
    REPLAN_REFUSED = "replan_refused"            # the belief was revised mid-move, and the goal is refused on it


@dataclass
class StageSpan:
    """One executed stage: name and its start/end times (s)."""

    name: str
    t_start: float
    t_end: float | None = None


@dataclass
class LegSpan:
    """One leg of a planned move: its index, the elbow angle it places link 2 at (rad), its times (s).
    Every leg but the last is Stage 1 only (1a, 1b); the last also runs Stage 2 to the goal."""

    index: int
    q2d: float
    t_start: float
    t_end: float | None = None


@dataclass
class Outcome:
    """What a move did. Angles in rad, times in s, torques in N·m.

    ``max_coupling_ratio`` is the largest |m12 q̈1 + c3 sin(q2) q̇1²| / F2 while
    link 2 was meant to be still (Stages 1b and 2), computed from the
    controller's model, the measured state and the torque it applied.
    ``link2_slipped`` is the controller's detection (from what it measures);
    ``plant_link2_slipped`` what the simulated plant knows: link 2 broke away from stuck while
    it was meant to be held (Stages 1b and 2). None when no simulator is behind the move.
    ``outcome`` is "success", "fault", "cancelled" (a controlled stop on request), or
    "running" while the move goes on.
    """

    law: str
    start: tuple[float, float]
    goal: tuple[float, float]
    control_rate_hz: float | None = None
    stages: list[StageSpan] = field(default_factory=list)
    stage2_case: int | None = None
    q10: float | None = None
    alpha: float | None = None
    stage2_time: float | None = None
    maneuver_time: float = 0.0  # s, set when the move ends
    final_error: tuple[float, float, float] | None = None
    peak_torque: float = 0.0
    max_coupling_ratio: float = 0.0
    link2_slipped: bool = False
    plant_link2_slipped: bool | None = None
    recoveries: int = 0
    releases: int = 0  # times link 2 was let go on purpose where the Stage-1b brake turned infeasible (max_releases)
    outcome: str = "running"
    reason: str = ""
    fault_kind: FaultKind | None = None
    tolerances: dict[str, float] = field(default_factory=dict)
    legs: list[LegSpan] = field(default_factory=list)
    replans: int = 0  # times the rest of the move was planned again on a revised belief (disturbance_replan)

    @property
    def succeeded(self) -> bool:
        return self.outcome == "success"

    def to_dict(self, *, t_origin: float | None = None) -> dict[str, Any]:
        """The offline ``--json`` document as a dict: exactly the keys the CLI promises.

        Stage and leg times are s from the move's start (its first stage), as ``simulate --json`` has them;
        ``t_origin`` is that start on the clock the move ran on (ROS: the joint states' stamps, s)."""
        fe = self.final_error
        origin = t_origin if t_origin is not None else (self.stages[0].t_start if self.stages else 0.0)

        def rel(t: float | None) -> float | None:
            return None if t is None else t - origin

        return {
            "t_origin": origin,
            "law": self.law,
            "control_rate_hz": self.control_rate_hz,
            "start": {"q1": self.start[0], "q2": self.start[1]},
            "goal": {"q1": self.goal[0], "q2": self.goal[1]},
            "stages": [{"name": s.name, "t_start": rel(s.t_start), "t_end": rel(s.t_end)} for s in self.stages],
            "stage2_case": self.stage2_case,
            "q10": self.q10,
            "alpha": self.alpha,
            "maneuver_time": self.maneuver_time,
            "final_error": (
                {"q1": fe[0], "q2": fe[1], "end_effector": fe[2]}
                if fe is not None
                else {"q1": None, "q2": None, "end_effector": None}
            ),
            "peak_torque": self.peak_torque,
            "max_coupling_ratio": self.max_coupling_ratio,
            "link2_slipped": self.link2_slipped,
            "plant_link2_slipped": self.plant_link2_slipped,
            "outcome": self.outcome,
            "reason": self.reason,
            "fault_kind": self.fault_kind.value if self.fault_kind is not None else None,
            "replans": self.replans,
            "releases": self.releases,
            "legs": [{"index": g.index, "q2d": g.q2d, "t_start": rel(g.t_start), "t_end": rel(g.t_end),
                      "stages": [s.name for s in self.stages if s.t_start >= g.t_start
                                 and (g.t_end is None or s.t_start < g.t_end)]} for g in self.legs],
        }


class Recorder:
    """The one writer of an :class:`Outcome`: it is told the stage events, the torques and the ends,
    and keeps the record. Times in s, torques in N·m, angles in rad."""

    def __init__(self, law: str, start: tuple[float, float], goal: tuple[float, float],
                 tolerances: dict[str, float]) -> None:
        self.outcome = Outcome(law=law, start=start, goal=goal, tolerances=tolerances)
        self._t_start: float | None = None

    def enter(self, stage: str, t: float, active: bool) -> None:
        """A stage begins at t (the previous one ends there); only active stages get a span."""
        o = self.outcome
        if self._t_start is None:
            self._t_start = t
        if o.stages and o.stages[-1].t_end is None:
            o.stages[-1].t_end = t
        if active:
            o.stages.append(StageSpan(stage, t))

    def leg(self, index: int, t: float, q2d: float) -> None:
        """Leg index begins at t (the previous one ends there), placing link 2 at q2d."""
        legs = self.outcome.legs
        if legs and legs[-1].t_end is None:
            legs[-1].t_end = t
        legs.append(LegSpan(index, q2d, t))

    def release(self) -> None:
        """Link 2 let go on purpose: the Stage-1b brake could not keep it (the controller's max_releases)."""
        self.outcome.releases += 1

    def replan(self) -> None:
        """The rest of the move was planned again (its next leg is recorded as a leg)."""
        self.outcome.replans += 1

    def torque(self, tau: float, coupling_ratio: float | None = None) -> None:
        """A commanded torque, and the coupling ratio it is predicted to put on a held link 2."""
        o = self.outcome
        o.peak_torque = max(o.peak_torque, abs(tau))
        if coupling_ratio is not None:
            o.max_coupling_ratio = max(o.max_coupling_ratio, coupling_ratio)

    def stage2(self, q10: float, alpha: float, T: float, case: int | None) -> None:
        o = self.outcome
        o.q10, o.alpha, o.stage2_time, o.stage2_case = q10, alpha, T, case

    def slip(self, recovered: bool) -> None:
        o = self.outcome
        o.link2_slipped = True
        if recovered:
            o.recoveries += 1

    def end(self, t: float, outcome: str, reason: str = "", kind: FaultKind | None = None,
            final_error: tuple[float, float, float] | None = None) -> None:
        o = self.outcome
        if final_error is not None:
            o.final_error = final_error
        o.outcome, o.reason, o.fault_kind = outcome, reason, kind
        o.maneuver_time = t - (self._t_start if self._t_start is not None else t)
        if o.legs and o.legs[-1].t_end is None:
            o.legs[-1].t_end = t

    def control_rate(self, rate_hz: float) -> None:
        """The control rate the move ran at (Hz)."""
        self.outcome.control_rate_hz = rate_hz

    def plant_slip(self, slipped: bool | None) -> None:
        """What a simulated plant knows of link 2's slips (None: no simulator)."""
        self.outcome.plant_link2_slipped = slipped
