"""The one result type of a maneuver (SPEC §3 "Outcomes").

The offline JSON, the harness's return value and the controller's status are
all views of :class:`Outcome`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any


@dataclass
class StageSpan:
    """One executed stage: name and its start/end times (s)."""

    name: str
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
    maneuver_time: float | None = None
    final_error: tuple[float, float, float] | None = None
    peak_torque: float = 0.0
    max_coupling_ratio: float = 0.0
    link2_slipped: bool = False
    plant_link2_slipped: bool | None = None
    recoveries: int = 0
    outcome: str = "running"
    reason: str = ""
    tolerances: dict[str, float] = field(default_factory=dict)

    @property
    def succeeded(self) -> bool:
        return self.outcome == "success"

    def to_json(self) -> str:
        """The offline ``--json`` document as JSON text."""
        return json.dumps(self.to_dict(), indent=2)

    def to_dict(self) -> dict[str, Any]:
        """The offline ``--json`` document as a dict: exactly the keys the CLI promises."""
        fe = self.final_error
        return {
            "law": self.law,
            "control_rate_hz": self.control_rate_hz,
            "start": {"q1": self.start[0], "q2": self.start[1]},
            "goal": {"q1": self.goal[0], "q2": self.goal[1]},
            "stages": [{"name": s.name, "t_start": s.t_start, "t_end": s.t_end} for s in self.stages],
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
        }
