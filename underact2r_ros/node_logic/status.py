"""The controller node's status as plain values: a snapshot the supervisor takes under its lock, which
the ROS shell formats into a DiagnosticStatus (ros/convert.py). Angles rad, times s (joint-state stamps)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from enum import Enum

from underact2r_ros.node_logic.identify_session import Progress


class Phase(str, Enum):
    IDLE = "IDLE"
    VETTING = "VETTING"
    ACCEPTED = "ACCEPTED"
    RUNNING = "RUNNING"
    DONE = "DONE"
    FAULT = "FAULT"
    CANCELLED = "CANCELLED"
    DROPPED = "DROPPED"
    IDENTIFYING = "IDENTIFYING"  # ~/identify: the excitation is running on the arm
    FITTING = "FITTING"          # ~/identify: the excitation is over (zero torque), the fit is running


BUSY = (Phase.VETTING, Phase.ACCEPTED, Phase.RUNNING, Phase.IDENTIFYING, Phase.FITTING)


@dataclass(frozen=True)
class StatusSnapshot:
    """phase and the controller's stage; the goal and the error to it (rad); elapsed: time since the move
    started (s); the accepted move's prediction; leg k of legs while running; the outcome (its dict) once
    a move ended; counters; why the last goal was refused or the last move ended; two-source reason;
    the excitation's progress; what the last ~/identify found."""

    phase: Phase
    stage: str
    move_id: int
    has_state: bool
    goal: tuple[float, float] | None = None
    error: tuple[float, float] | None = None
    elapsed: float | None = None
    predicted_time: float | None = None
    legs: int | None = None
    leg: tuple[int, int] | None = None  # (k, n): leg k of n, while a move runs
    recoveries: int | None = None
    releases: int | None = None  # link 2 let go on purpose where the brake could not keep it (max_releases)
    outcome: dict | None = None
    refusal: str = ""
    refusals: int = 0
    dropped: int = 0
    bad_states: int = 0
    end_reason: str = ""
    sources: str = ""
    identify: Progress | None = None
    identified: dict | None = None


def format_status(s: StatusSnapshot) -> tuple[int, str, dict[str, str]]:
    """(level 0 OK | 2 ERROR, message, key-values) of the status topic; numbers written with repr (full
    precision), outcome and identification as JSON."""
    values = {"phase": s.phase.value, "stage": s.stage, "move_id": str(s.move_id),
              "has_state": str(s.has_state).lower()}
    if s.goal is not None:
        values["goal_q1"], values["goal_q2"] = (repr(v) for v in s.goal)
    if s.error is not None:
        values["error_q1"], values["error_q2"] = (repr(v) for v in s.error)
    if s.elapsed is not None:
        values["elapsed"] = repr(s.elapsed)
    if s.predicted_time is not None:
        values["predicted_time"] = repr(s.predicted_time)
        values["legs"] = str(s.legs)
    if s.leg is not None:
        values["leg"] = f"{s.leg[0]} of {s.leg[1]}"
    if s.recoveries is not None:
        values["recoveries"] = str(s.recoveries)
    if s.releases is not None:
        values["releases"] = str(s.releases)
    if s.outcome is not None:
        values["outcome_json"] = json.dumps(s.outcome)
    values["refusal"] = s.refusal
    values["refusals"] = str(s.refusals)
    values["dropped"] = str(s.dropped)
    values["bad_states"] = str(s.bad_states)
    values["end_reason"] = s.end_reason
    if s.sources:
        values["sources"] = s.sources
    if s.identify is not None:
        p = s.identify
        values["identify_elapsed"] = repr(p.elapsed)
        values["identify_duration"] = repr(p.duration)
        values["identify_segment"] = f"{p.segment} of {p.segments}"
    if s.identified is not None:
        values["identified_json"] = json.dumps(s.identified)
    level = 2 if s.phase in (Phase.FAULT, Phase.DROPPED) or s.sources else 0
    msg = s.phase.value if s.phase is not Phase.RUNNING else f"{s.phase.value} {s.stage}"
    if s.phase is Phase.RUNNING and s.leg is not None and s.leg[1] > 1:
        msg += " leg " + values["leg"]
    if "identify_segment" in values:
        msg += " segment " + values["identify_segment"]
    if s.phase in (Phase.FAULT, Phase.DROPPED, Phase.CANCELLED) and s.end_reason:
        msg += ": " + s.end_reason
    elif s.sources:
        msg += ": " + s.sources
    return level, msg, values
