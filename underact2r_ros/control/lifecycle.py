"""What every move of the controller shares, apart from its control law: the stage it is in, the Recorder
that alone writes its Outcome, entering stages, faulting, aborting, a controlled stop and the plan that may follow
it (a revised belief's), the legs of a planned move, the Stage 1 each begins with and the Stage-1a law each leg
runs, and the final judgement.

Times in s (the measurement stamps), angles rad, errors rad and m.
"""

from __future__ import annotations

from enum import Enum
from typing import Final

from underact2r_ros.control.coast import CoastRun
from underact2r_ros.control.legs import Legs, final_error, judge_final, stage2_distance
from underact2r_ros.control.revision import REVISION_STOP_SPANS, Revision
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.control.strategies import FiniteTimeLaw, make_law
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.native import mypyc_attr
from underact2r_ros.core.outcome import FaultKind, Outcome, Recorder
from underact2r_ros.errors import GoalRefused


class Stage(str, Enum):
    IDLE = "IDLE"
    SETTLE = "SETTLE"
    STAGE1A = "STAGE1A"
    COAST = "COAST"
    STAGE1B = "STAGE1B"
    STAGE2 = "STAGE2"
    RECOVER = "RECOVER"
    STOPPING = "STOPPING"
    DONE = "DONE"
    FAULT = "FAULT"
    CANCELLED = "CANCELLED"


ACTIVE: Final = (Stage.SETTLE, Stage.STAGE1A, Stage.COAST, Stage.STAGE1B, Stage.STAGE2, Stage.RECOVER, Stage.STOPPING)
ENDED: Final = (Stage.DONE, Stage.FAULT, Stage.CANCELLED)


@mypyc_attr(allow_interpreted_subclasses=True)
class MoveLifecycle:
    """The stage, the record, the legs and the end of a move; a controller sets ``goal`` and ``ee_tolerance`` at
    its start and decides the stages."""

    def __init__(self, model: ArmParams, settings: ControllerSettings) -> None:
        self.model = model
        self.settings = settings
        self.stage = Stage.IDLE
        self.recorder: Recorder | None = None
        self.goal: tuple[float, float] | None = None
        self.ee_tolerance: float | None = None
        self._t_stage = 0.0
        self._stop_reason = ""
        self.leg = 0  # index of the leg under way (0 .. len(waypoints))
        self._legs = Legs()
        self._law = self._leg_law(0)
        # A pre-move under way (Legs.via): link 1 to this q1 (rad), the elbow held at _via_q2 (rad), then leg 0.
        self._via: float | None = None
        self._via_q2 = 0.0
        # A swing under way (controller.py): the move's Stage 2 first moves link 1 to this q1 (rad) within its band.
        self._swing_to: float | None = None
        self._swung = False  # this Stage 2 has chosen a swing's start (once: no search again from it)
        self._coast: CoastRun | None = None  # a planned coast (Legs.coast) not yet begun, or under way
        self.belief = model  # the model in use (the controller's: F2 lowered after each slip, a tilt adopted)
        self._revision = Revision()

    @property
    def _rec(self) -> Recorder:
        """The move's recorder (a move has started)."""
        if self.recorder is None:
            raise RuntimeError("no move started")
        return self.recorder

    @property
    def _target(self) -> tuple[float, float]:
        """The move's goal (a move has started)."""
        if self.goal is None:
            raise RuntimeError("no move started")
        return self.goal

    @property
    def busy(self) -> bool:
        return self.stage in ACTIVE

    @property
    def outcome(self) -> Outcome | None:
        return self.recorder.outcome if self.recorder is not None else None

    def set_measured_rate(self, rate_hz: float) -> None:
        """The rate (Hz) the move actually ran at, as whoever drove it measured it (the outcome records it)."""
        if self.recorder is not None:
            self.recorder.control_rate(rate_hz)

    def set_plant_truth(self, link2_slipped: bool | None) -> None:
        """What a simulated plant knows of link 2's slips while held (None: no simulator knows)."""
        if self.recorder is not None:
            self.recorder.plant_slip(link2_slipped)

    def cancel(self, t: float, reason: str = "cancelled on request") -> None:
        """Controlled stop: the controller brings the arm to rest (STOPPING), then zero torque and outcome
        "cancelled" with the reason. A stop already under way goes on."""
        if self.busy and self.stage is not Stage.STOPPING:
            self._stop_reason = reason
            self._enter(Stage.STOPPING, t)

    def abort(self, t: float, reason: str, kind: FaultKind = FaultKind.ABORTED) -> None:
        """End the move now: zero torque from now on, outcome "fault" with the reason."""
        if self.busy:
            self._fault(t, kind, reason)

    @property
    def legs(self) -> int:
        """Legs of the move under way: the waypoints and the goal."""
        return self._legs.count

    @property
    def _place_only(self) -> bool:
        return self._via is None and self._legs.place_only(self.leg)

    @property
    def _leg_q2(self) -> float:
        """The elbow angle the current leg places link 2 at (rad)."""
        return self._via_q2 if self._via is not None else self._legs.q2(self.leg, self._target[1])

    def _stage2_distance(self, q1: float) -> float:
        """Signed Stage-2 distance from q1 to the goal (rad); 0 in a leg that has no Stage 2."""
        if self._swing_to is not None:
            return stage2_distance(self._swing_to, q1, self.settings.wrap_joint1)
        if self._via is not None:
            return stage2_distance(self._via, q1, self.settings.wrap_joint1)
        return 0.0 if self._place_only else stage2_distance(self._target[0], q1, self.settings.wrap_joint1)

    def _leg_law(self, leg: int) -> FiniteTimeLaw:
        """The Stage-1a law of leg ``leg``: the law's own gain times the leg's factor on it."""
        s = self.settings
        return make_law(s.law, s.a, s.gain * self._legs.gains[leg], s.sampled_law)

    def _begin_leg(self, t: float, leg: int, stage: Stage = Stage.STAGE1A) -> None:
        """Leg ``leg`` of the legs in hand begins at t with Stage 1a (or a settle before it), under its own law; the
        record gets a leg."""
        self.leg = leg
        self._law = self._leg_law(leg)
        self._enter(stage, t)
        self._rec.leg(len(self._rec.outcome.legs), t, self._leg_q2)

    def _take_legs(self, legs: Legs, q2: float) -> None:
        """The legs in hand from now on, from a rest with the elbow at q2 (rad): no swing chosen, its coast not
        begun."""
        self._legs = legs
        self._via, self._via_q2, self._swing_to, self._swung = legs.via, q2, None, False
        self._coast = None if legs.coast is None else CoastRun(legs.coast)

    def _stop_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """Cancel: the Stage-1b brake at the current q2 (a sliding link 2 stops on its friction), then CANCELLED."""
        if self._at_rest(dq1, dq2):
            if self._revision.pending:
                return self._plan_again(t, q1, q2, dq1, dq2)
            self._enter(Stage.CANCELLED, t)
            self._rec.end(t, "cancelled", self._stop_reason, final_error=self._final_error(q1, q2))
            return 0.0
        return self._brake(t, q1, q2, dq1, FaultKind.STOP_TIMEOUT, f"{self._stop_reason}: the arm did not come to rest",
                           REVISION_STOP_SPANS if self._revision.pending else 1.0)

    def _plan_again(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """At rest after a revision: the rest of the move, planned on the revised belief, from its first leg."""
        try:
            legs = self._revision.legs((q1, q2), self.belief, self._legs.place_all)
        except GoalRefused as exc:
            return self._fault(t, FaultKind.REPLAN_REFUSED, f"{self._stop_reason}; refused on it: {exc}")
        if legs is None:  # planned off the loop (the node's worker): link 1 is held at rest until the plan comes
            return self._brake(t, q1, q2, dq1, FaultKind.REPLAN_REFUSED, f"{self._stop_reason}: no plan came",
                               REVISION_STOP_SPANS)
        self._take_legs(legs, self._via_q2)
        self._rec.replan()
        self._begin_leg(t, 0)
        return self._stage_torque(t, q1, q2, dq1, dq2)

    def _stage1(self, t: float, q1: float) -> Stage:
        """The Stage 1 that begins at t with link 1 at q1 (rad): a planned coast not yet begun, else Stage 1a."""
        run = self._coast
        if run is None or run.begun:
            return Stage.STAGE1A
        run.begin(t, q1)
        return Stage.COAST

    def _end_stage2(self, t: float, q1: float, q2: float) -> bool:
        """Stage 2 has ended at rest: one to a swing's start, and the swing begins (True while it runs); a pre-move's,
        and the planned legs begin (True); the move's own, judged."""
        if self._swing_to is not None:
            self._swing_to = None
            self._begin_stage2(t, q1, q2)
            return self.stage is Stage.STAGE2
        self._swung = False  # each Stage 2 (a pre-move's, the move's own) may swing once
        if self._via is None:
            self._finish(t, q1, q2)
            return False
        self._via = None
        self._begin_leg(t, 0)
        return True

    def _begin_stage2(self, t: float, q1: float, q2: float) -> None:
        """Stage 2 begins at rest at (q1, q2) rad (the controller's)."""
        raise NotImplementedError

    def _stage_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """The torque of the stage the move is in (N·m; the controller's)."""
        raise NotImplementedError

    def _brake(self, t: float, q1: float, q2: float, dq1: float, kind: FaultKind, what: str,
               spans: float = 1.0) -> float:
        """The Stage-1b brake at q2 (rad), or FAULT kind once spans of it are spent (the controller's)."""
        raise NotImplementedError

    def _at_rest(self, dq1: float, dq2: float) -> bool:
        """Both links at rest (the controller's: it knows its estimator)."""
        raise NotImplementedError

    def _enter(self, stage: Stage, t: float) -> None:
        self.stage = stage
        self._t_stage = t
        self._rec.enter(stage.value, t, stage in ACTIVE)

    def _fault(self, t: float, kind: FaultKind, reason: str) -> float:
        """FAULT with zero torque from now on; returns that torque, 0."""
        self._enter(Stage.FAULT, t)
        self._rec.end(t, "fault", reason, kind)
        return 0.0

    def _final_error(self, q1: float, q2: float) -> tuple[float, float, float]:
        return final_error(self.model, self.settings, self._target, q1, q2)

    def _finish(self, t: float, q1: float, q2: float) -> None:
        err = self._final_error(q1, q2)
        failed = judge_final(self.settings, err, self.ee_tolerance)
        if failed is not None:
            self._enter(Stage.FAULT, t)
            self._rec.end(t, "fault", failed[1], failed[0], err)
        else:
            self._enter(Stage.DONE, t)
            self._rec.end(t, "success", "", None, err)
