"""The controller as a node runs it: goal lifecycle, vetting, cancel, watchdogs, status.

ROS-free, so the node stays a translator. ``t`` is the time stamped on the
joint states (s); watchdog times come from an injected monotonic clock (s).

A goal goes VETTING → ACCEPTED → RUNNING → DONE | FAULT | CANCELLED, or ends
DROPPED (accepted but could not start) or REFUSED. Vetting (the rollout of the
goal) is a pure function, :func:`vet`, that the node runs off the control loop
(in a worker process) between :meth:`MoveSupervisor.begin` and
:meth:`MoveSupervisor.complete`, so states keep being answered at rate.
"""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from underact2r_ros.config.nodes import ControllerConfig
from underact2r_ros.control.controller import ENDED, ControllerSettings, Stage, TwoStageController
from underact2r_ros.control.monitors import EffortMonitor, SourceMonitor, state_jump
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.trajectory import Prediction
from underact2r_ros.errors import GoalRefused
from underact2r_ros.identification.excitation import Excitation
from underact2r_ros.identification.fit import NAMES, Identified, Recording, controller_yaml, fit
from underact2r_ros.identification.settings import FitSettings
from underact2r_ros.planning.goals import check_joint_goal, check_point_goal
from underact2r_ros.planning.planner import Plan, plan_joint_goal, plan_point_goal

# Vetting returns the predicted trajectory thinned to this many rows: the plan's poses, not every
# period (a 1 kHz rollout is ~20,000 rows, and unpickling them would cost the loop's process time).
PLAN_ROWS = 1000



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
_END = {Stage.DONE: Phase.DONE, Stage.FAULT: Phase.FAULT, Stage.CANCELLED: Phase.CANCELLED}


@dataclass(frozen=True)
class VetJob:
    """Everything vetting needs (picklable, so it can run in another process).

    kind "joints": target = (q1d, q2d) rad; kind "point": target = (x, y) m with
    ee_tolerance (m). start = [q1, q2, dq1, dq2] (rad, rad/s) at stamp t_request (s).
    """

    ticket: int
    kind: str
    target: tuple[float, float]
    ee_tolerance: float | None
    start: tuple[float, float, float, float]
    t_request: float
    arm: ArmParams
    settings: ControllerSettings
    rate_hz: float
    max_legs: int = 1
    budget: float = 2.0


def vet(job: VetJob) -> Plan:
    """Plan the goal against the controller's model (planner.py: the single maneuver when it is
    predicted to succeed, else legs): the plan, its prediction's trajectory thinned to PLAN_ROWS; or
    raise GoalRefused."""
    start, v = job.start[:2], job.start[2:]
    if not all(math.isfinite(u) for u in v):  # a JointState without velocity: the vetted start is at rest
        v = (0.0, 0.0)
    args = (start, job.arm, job.settings, job.rate_hz, v, job.max_legs, job.budget)
    if job.kind == "joints":
        plan = plan_joint_goal(job.target, *args)
    else:
        plan = plan_point_goal(job.target, *args)
        err = plan.prediction.outcome.final_error[2]
        if err > job.ee_tolerance:
            raise GoalRefused(f"predicted end-effector error {err:.3g} m exceeds tolerance {job.ee_tolerance:.3g} m")
    pred = plan.prediction
    plan.prediction = Prediction(pred.outcome, pred.trajectory.thinned(PLAN_ROWS))
    return plan


@dataclass(frozen=True)
class FitJob:
    """The fit of a finished ~/identify excitation (picklable, to run in the worker process)."""

    ticket: int
    recording: Recording
    prior: ArmParams
    settings: FitSettings


def identify_fit(job: FitJob) -> Identified:
    return fit(job.recording, job.prior, job.settings)


@dataclass
class Accepted:
    """A goal that was accepted: its joint target (rad), the prediction, and the move number."""

    goal: tuple[float, float]
    prediction: Prediction
    t_request: float
    move_id: int
    waypoints: tuple[float, ...] = ()
    gains: tuple[float, ...] = ()


Log = Callable[[str, str], None]  # (level "info" | "warning" | "error", text)


class MoveSupervisor:
    """Runs the two-stage controller on incoming states; goals are vetted off the loop.

    Thread-safe: states, goal requests, vetting results and the watchdog may
    come from different threads.
    """

    def __init__(self, cfg: ControllerConfig, clock: Callable[[], float] = time.monotonic,
                 log: Log | None = None) -> None:
        self._clock = clock
        self._log = log or (lambda level, text: None)
        self._lock = threading.Lock()
        self._state: tuple[float, tuple[float, float, float, float]] | None = None
        self._rx_time: float | None = None
        self._last_tau = 0.0
        self._move_samples = (0.0, 0)
        self._ticket = 0
        self._vetting: VetJob | None = None
        self._cancel_vetting = False
        self._pending: tuple[tuple[float, float], float | None] | None = None
        self._t_end: float | None = None
        self.phase = Phase.IDLE
        self.move_id = 0
        self.last_refusal = ""
        self.refusals = 0
        self.dropped = 0
        self.end_reason = ""
        self.accepted: Accepted | None = None
        self.bad_states = 0
        self._excitation: Excitation | None = None
        self._samples: list[tuple[float, float, float, float]] = []  # (t, tau, q1, q2) of the excitation
        self._fit_job: FitJob | None = None
        self.identified: Identified | None = None
        self.adopted: ArmParams | None = None
        self.identify_note = ""
        self._stream_sources = ""  # from the states themselves (numbering, stamps)
        self._graph_sources = ""   # from the graph (publisher count)
        self._apply_config(cfg)

    @property
    def sources_reason(self) -> str:
        """Why the joint states are believed to come from two sources ("" if they are not)."""
        return self._graph_sources or self._stream_sources

    def _apply_config(self, cfg: ControllerConfig) -> None:
        if self.adopted is not None:  # an identified arm, adopted: it stays until the node restarts
            cfg = dataclasses.replace(cfg, arm=self.adopted)
        self.cfg = cfg
        self.ctrl = TwoStageController(cfg.arm, cfg.settings)
        self._sources = SourceMonitor()
        self._effort = EffortMonitor(cfg.effort_tolerance)

    # --------------------------------------------------------------- the loop
    def on_state(self, t: float, x: tuple[float, float, float, float], effort: float | None = None,
                 seq: int | None = None) -> float:
        """A measured state at stamp t (s), with the reported joint-1 effort (N·m) and the
        publication sequence number if known: returns the torque to command (N·m).

        The same state delivered again (a re-sent message) gets the same answer and does
        not step the controller.
        """
        x = tuple(float(v) for v in x)
        with self._lock:
            prev = self._state
            self._rx_time = self._clock()
            if prev is not None and prev == (t, x):
                return self._last_tau
            self._state = (t, x)
            reason = self._sources.update(t, seq)
            if reason and not self._stream_sources:
                self._stream_sources = reason
                self._log("error", reason)
            if self._stream_sources and not self.ctrl.busy and self._sources.clean:
                # While idle a second source only blocks new goals; it clears once the stream is clean.
                self._stream_sources = ""
            if self.phase is Phase.IDENTIFYING:
                self._last_tau = self._excite(prev, t, x, effort)
                return self._last_tau
            if self.phase is Phase.ACCEPTED:
                self._start_pending(t, x)
            if self.phase is Phase.RUNNING:
                jump = state_jump(*prev, t, x, self.cfg.jump_tolerance) if prev is not None else None
                if jump and self._sources.went_back:
                    # A jump with the numbering going backwards: another publisher, not a reset.
                    self._stream_sources = (f"joint states from two sources: {jump}, from a state numbered "
                                            f"or stamped before the previous one")
                    self._log("error", self._stream_sources)
                why = self.sources_reason or jump or self._effort.update(effort)
                if why:
                    self.ctrl.abort(t, why)
                    self._ended(t)
                    self._last_tau = 0.0
                    return 0.0
            was_busy = self.ctrl.busy
            tau = self.ctrl.update(t, x)
            if was_busy:
                self._effort.commanded(tau)
                t_first, n = self._move_samples
                self._move_samples = (t_first, n + 1)
                if not self.ctrl.busy:
                    if n > 0 and t > t_first:
                        # The rate the move actually ran at, from the state stamps.
                        self.ctrl.recorder.rate(n / (t - t_first))
                    self._ended(t)
            self._last_tau = tau
            return tau

    def _excite(self, prev, t: float, x, effort: float | None) -> float:
        """One state of a ~/identify excitation (the lock held): the same checks as a move, the torque."""
        jump = state_jump(*prev, t, x, self.cfg.jump_tolerance) if prev is not None else None
        why = self.sources_reason or jump or self._effort.update(effort)
        if why:
            self._identify_end(Phase.FAULT, why)
            return 0.0
        ex = self._excitation
        tau = ex.update(t, x)
        self._effort.commanded(tau)
        self._samples.append((t, tau, x[0], x[1]))
        if ex.fault:
            self._identify_end(Phase.FAULT, ex.fault)
        elif ex.done:
            a = self._samples
            try:
                rec = Recording([r[0] for r in a], [r[1] for r in a], [(r[2], r[3]) for r in a])
            except ValueError as exc:  # e.g. repeated stamps: nothing to fit
                self._identify_end(Phase.FAULT, f"recording unusable: {exc}")
                return 0.0
            self._ticket += 1
            self._fit_job = FitJob(self._ticket, rec, self.cfg.arm, self.cfg.fit)
            self.phase = Phase.FITTING
            self._log("info", f"identification: excitation done ({len(a)} states over {a[-1][0] - a[0][0]:.1f} s), "
                              f"fitting")
        return tau

    def _identify_end(self, phase: Phase, reason: str) -> None:
        self.phase = phase
        self.end_reason = reason
        self._excitation = None
        self._samples = []
        self._fit_job = None
        self._log("error" if phase is Phase.FAULT else "info",
                  f"identification {phase.value.lower()}: {reason}" + ("; zero torque" if phase is Phase.FAULT else ""))

    def begin_identify(self) -> tuple[bool, str]:
        """~/identify: start the excitation at the next state. (success, message)."""
        with self._lock:
            if self._state is None:
                return False, "no joint state received yet"
            if self.phase in BUSY:
                return False, f"busy: {self.phase.value.lower()}"
            age = self._clock() - self._rx_time
            if self.cfg.state_timeout > 0.0 and age > self.cfg.state_timeout:
                return False, f"last joint state is {age:.3f} s old (state_timeout={self.cfg.state_timeout} s)"
            if self.sources_reason:
                return False, self.sources_reason
            self._excitation = Excitation(self.cfg.excitation, self.cfg.arm)
            self._excitation.start(self._state[0])
            self._samples = []
            self._effort.reset()
            self._effort.commanded(self._last_tau)
            self.phase = Phase.IDENTIFYING
            self.end_reason = ""
            self.identify_note = ""
            e = self.cfg.excitation
            msg = (f"identification started: {e.duration:g} s excitation on joint 1 ({e.segments} segments, speed "
                   f"limit {e.speed_limit:g} rad/s), then the fit; watch ~/status")
            self._log("info", msg)
            return True, msg

    def take_fit_job(self) -> FitJob | None:
        """The fit to run off the loop, once, when an excitation has just ended."""
        with self._lock:
            job, self._fit_job = self._fit_job, None
            return job

    def complete_identify(self, job: FitJob, result: Identified | Exception) -> None:
        """The fit's result: report it, adopt it (identify_adopt), write it (identify_output)."""
        with self._lock:
            if self.phase is not Phase.FITTING or job.ticket != self._ticket:
                return  # cancelled meanwhile
            if isinstance(result, Exception):
                self._identify_end(Phase.FAULT, f"fit failed: {result}")
                return
            self.identified = result
            notes = []
            if self.cfg.identify_output:
                try:
                    with open(self.cfg.identify_output, "w", encoding="utf-8") as f:
                        f.write(controller_yaml(result, "identified by the controller node's ~/identify"))
                    notes.append(f"written to {self.cfg.identify_output}")
                except OSError as exc:
                    notes.append(f"not written to {self.cfg.identify_output}: {exc.strerror}")
            if self.cfg.identify_adopt:
                try:
                    self.cfg.settings.validate(result.arm)
                except ValueError as exc:
                    notes.append(f"not adopted: {exc}")
                else:
                    self.adopted = result.arm
                    self._apply_config(self.cfg)
                    notes.append("adopted")
            self.identify_note = "; ".join(notes)
            text = ", ".join(f"{n} {v:.4g}" for n, v in zip(NAMES, result.theta, strict=True))
            self.phase = Phase.DONE
            self.end_reason = f"identified {text}" + (f" ({self.identify_note})" if notes else "")
            self._excitation = None
            self._samples = []
            self._log("info", self.end_reason)

    def _start_pending(self, t: float, x) -> None:
        goal, ee_tol, waypoints, gains = self._pending
        self._pending = None
        self.ctrl.start(goal, t, x, ee_tolerance=ee_tol, waypoints=waypoints, leg_gains=gains)
        self._effort.reset()
        self._effort.commanded(self._last_tau)
        self._move_samples = (t, 0)
        self._t_end = None
        self.phase = Phase.RUNNING

    def _ended(self, t: float) -> None:
        o = self.ctrl.outcome
        self.phase = _END[self.ctrl.stage]
        self._t_end = t
        self.end_reason = o.reason
        mid = self.move_id
        if self.phase is Phase.DONE:
            e = o.final_error
            self._log("info", f"move {mid} succeeded in {o.maneuver_time:.3f} s: final error q1 {e[0]:.3g} rad, "
                              f"q2 {e[1]:.3g} rad, end effector {e[2]:.3g} m")
        elif self.phase is Phase.CANCELLED:
            self._log("info", f"move {mid} cancelled after {o.maneuver_time:.3f} s ({o.reason}); arm at rest")
        else:
            self._log("error", f"move {mid} FAULT after {o.maneuver_time:.3f} s: {o.reason}; zero torque")

    # --------------------------------------------------------------- goals
    def begin(self, kind: str, a: float, b: float, tolerance: float = 0.0, frame_id: str = "") -> VetJob:
        """Check a request at once and take the vetting slot; raises GoalRefused with the reason.

        kind "joints": (a, b) = (q1d, q2d) rad. kind "point": (a, b) = (x, y) m in frame_id
        (empty: the configured frame), tolerance (m) <= 0 meaning goal_tolerance.
        """
        with self._lock:
            ee_tol = None
            try:
                if kind == "joints":
                    target = check_joint_goal(a, b)
                elif kind == "point":
                    if frame_id not in ("", self.cfg.frame_id):
                        raise GoalRefused(f"goal frame_id {frame_id!r} is not {self.cfg.frame_id!r}: give the "
                                          f"point in {self.cfg.frame_id!r} (or leave frame_id empty)")
                    target = check_point_goal(a, b)
                else:  # pragma: no cover - a bug in the node
                    raise ValueError(kind)
            except GoalRefused as exc:
                raise self._refused(str(exc)) from None
            if kind == "point":
                if not math.isfinite(tolerance) or tolerance < 0.0:
                    raise self._refused(f"tolerance must be a finite number >= 0 m, got {tolerance!r}")
                ee_tol = tolerance if tolerance > 0.0 else self.cfg.goal_tolerance
            if self._state is None:
                raise self._refused("no joint state received yet")
            if self.phase in BUSY:
                raise self._refused(f"busy: a goal is {self.phase.value.lower()} ({self.ctrl.stage.value})")
            age = self._clock() - self._rx_time
            if self.cfg.state_timeout > 0.0 and age > self.cfg.state_timeout:
                raise self._refused(f"last joint state is {age:.3f} s old (state_timeout="
                                    f"{self.cfg.state_timeout} s): is the arm running?")
            if self.sources_reason:
                raise self._refused(self.sources_reason)
            t, x = self._state
            self._ticket += 1
            job = VetJob(self._ticket, kind, target, ee_tol, x, t, self.cfg.arm, self.cfg.settings,
                         self.cfg.expected_rate, self.cfg.plan_max_legs, self.cfg.plan_budget)
            self._vetting = job
            self._cancel_vetting = False
            self.phase = Phase.VETTING
            return job

    def complete(self, job: VetJob, result: Plan | GoalRefused) -> Accepted:
        """Take vetting's result for job: the accepted goal, or GoalRefused with the reason.

        Refuses also when, meanwhile, the goal was cancelled, the joint states stopped or the
        arm moved from where vetting started it.
        """
        with self._lock:
            if self._vetting is None or job.ticket != self._vetting.ticket:  # pragma: no cover - a node bug
                raise GoalRefused("vetting result for a goal that is no longer vetting")
            self._vetting = None
            self.phase = Phase.IDLE
            if self._cancel_vetting:
                raise self._refused("cancelled while vetting")
            if isinstance(result, GoalRefused):
                raise self._refused(str(result))
            age = self._clock() - self._rx_time
            if self.cfg.state_timeout > 0.0 and age > self.cfg.state_timeout:
                raise self._refused(f"joint states stopped while vetting (last one {age:.3f} s old, "
                                    f"state_timeout={self.cfg.state_timeout} s)")
            x = self._state[1]
            moved = max(abs(a - b) for a, b in zip(x[:2], job.start[:2], strict=True))
            if moved > self.cfg.settings.in_sensor_terms()["slip_tolerance"]:
                raise self._refused(f"the arm moved {moved:.3g} rad while the goal was vetted")
            goal, pred = result.goal, result.prediction
            self._pending = (goal, job.ee_tolerance, result.waypoints, result.gains)
            self.phase = Phase.ACCEPTED
            self.move_id += 1
            self.last_refusal = ""
            self.end_reason = ""
            self.accepted = Accepted(goal, pred, job.t_request, self.move_id, result.waypoints, result.gains)
            o = pred.outcome
            legs = f", {result.legs} legs (planned in {result.planning_time:.2f} s)" if result.legs > 1 else ""
            self._log("info", f"move {self.move_id} accepted: goal ({goal[0]:.4f}, {goal[1]:.4f}) rad, "
                              f"predicted {o.maneuver_time:.2f} s, stage-2 case {o.stage2_case}{legs}")
            return self.accepted

    def _refused(self, reason: str) -> GoalRefused:
        """Record a refusal (caller holds the lock) and return the exception to raise."""
        self.last_refusal = reason
        self.refusals += 1
        self._log("warning", f"goal refused: {reason}")
        return GoalRefused(reason)

    def cancel(self) -> tuple[bool, str]:
        """Cancel the goal: a running move brakes to rest (controlled stop). Returns (success, message)."""
        with self._lock:
            if self.phase is Phase.VETTING:
                self._cancel_vetting = True
                return True, "goal cancelled while vetting; it will not start"
            if self.phase is Phase.ACCEPTED:
                self._pending = None
                self._drop("cancelled before it started", level="info", phase=Phase.CANCELLED)
                return True, "goal cancelled before it started"
            if self.phase in (Phase.IDENTIFYING, Phase.FITTING):
                self._identify_end(Phase.CANCELLED, "identification cancelled on request")
                return True, "identification cancelled: zero torque, the arm coasts to rest"
            if not self.ctrl.busy:
                return False, "no move in progress"
            if self.ctrl.stage is Stage.STOPPING:
                return True, "already stopping"
            self.ctrl.cancel(self._state[0], "cancelled on request")
            return True, "stopping: braking link 1 inside the friction cone until the arm rests"

    def _drop(self, reason: str, level: str = "error", phase: Phase = Phase.DROPPED) -> None:
        self.phase = phase
        self.end_reason = reason
        if phase is Phase.DROPPED:
            self.dropped += 1
        self._log(level, f"move {self.move_id} {phase.value.lower()}: {reason}")

    def check_watchdog(self) -> str | None:
        """If no state arrived for state_timeout: FAULT a running move, DROP an accepted one, and
        return the reason (None while states arrive)."""
        timeout = self.cfg.state_timeout
        with self._lock:
            if timeout <= 0.0 or self._rx_time is None:
                return None
            age = self._clock() - self._rx_time
            if age <= timeout:
                return None
            reason = f"no joint state for {age:.3f} s (state_timeout={timeout} s): zero torque"
            if self.ctrl.busy:
                self.ctrl.abort(self._state[0], reason)
                self._ended(self._state[0])
            elif self.phase is Phase.ACCEPTED:
                self._pending = None
                self._drop(reason)
            elif self.phase is Phase.IDENTIFYING:
                self._identify_end(Phase.FAULT, reason)
            return reason

    def publishers(self, count: int, topic: str) -> None:
        """The number of publishers the graph shows on the joint-state topic: more than one is a fault."""
        with self._lock:
            if count <= 1:
                self._graph_sources = ""
                return
            reason = f"joint states from two sources: {count} publishers on {topic}"
            if not self._graph_sources:
                self._log("error", reason)
            self._graph_sources = reason
            if self.ctrl.busy:
                self.ctrl.abort(self._state[0], reason)
                self._ended(self._state[0])
            elif self.phase is Phase.IDENTIFYING:
                self._identify_end(Phase.FAULT, reason)

    def fault(self, reason: str) -> None:
        """End any move now with zero torque and the given reason."""
        with self._lock:
            if self.phase is Phase.ACCEPTED:
                self._pending = None
                self._drop(reason)
            elif self.phase in (Phase.IDENTIFYING, Phase.FITTING):
                self._identify_end(Phase.FAULT, reason)
            elif self.ctrl.busy:
                t = self._state[0] if self._state else 0.0
                self.ctrl.abort(t, reason)
                self._ended(t)

    def reconfigure(self, cfg: ControllerConfig) -> None:
        """New parameters; only while no goal is under way (a move keeps the settings it started with)."""
        with self._lock:
            if self.phase in BUSY:
                raise RuntimeError("cannot reconfigure during a move")
            self._apply_config(cfg)

    @property
    def busy(self) -> bool:
        with self._lock:
            return self.phase in BUSY

    # --------------------------------------------------------------- status
    @property
    def stage(self) -> Stage:
        return self.ctrl.stage

    def status(self) -> tuple[int, str, dict[str, str]]:
        """(level 0 OK | 1 WARN | 2 ERROR, message, key-values) for the status topic."""
        with self._lock:
            st, ph = self.ctrl.stage, self.phase
            o = self.ctrl.outcome if self.move_id else None
            values = {"phase": ph.value, "stage": st.value, "move_id": str(self.move_id),
                      "has_state": str(self._state is not None).lower()}
            if self.ctrl.goal is not None:
                values["goal_q1"], values["goal_q2"] = (repr(v) for v in self.ctrl.goal)
            if self._state is not None and self.ctrl.goal is not None:
                t, x = self._state
                values["error_q1"] = repr(x[0] - self.ctrl.goal[0])
                values["error_q2"] = repr(x[1] - self.ctrl.goal[1])
                if o is not None and o.stages:
                    values["elapsed"] = repr((self._t_end if self._t_end is not None else t) - o.stages[0].t_start)
            if self.accepted is not None:
                values["predicted_time"] = repr(self.accepted.prediction.outcome.maneuver_time)
                values["legs"] = str(len(self.accepted.waypoints) + 1)
            if self.ctrl.busy:
                values["leg"] = f"{self.ctrl.leg + 1} of {self.ctrl.legs}"
            if o is not None:
                values["recoveries"] = str(o.recoveries)
                if st in ENDED:
                    values["outcome_json"] = json.dumps(o.to_dict())
            values["refusal"] = self.last_refusal
            values["refusals"] = str(self.refusals)
            values["dropped"] = str(self.dropped)
            values["bad_states"] = str(self.bad_states)
            values["end_reason"] = self.end_reason
            if self.sources_reason:
                values["sources"] = self.sources_reason
            if ph is Phase.IDENTIFYING and self._excitation is not None and self._state is not None:
                ex = self._excitation
                u = self._state[0] - ex.t0
                values["identify_elapsed"] = repr(u)
                values["identify_duration"] = repr(ex.settings.duration)
                values["identify_segment"] = f"{ex.reference.segment(u) + 1} of {ex.settings.segments}"
            if self.identified is not None:
                r = self.identified
                values["identified_json"] = json.dumps({
                    "value": dict(zip(NAMES, map(float, r.theta), strict=True)),
                    "std_error": dict(zip(NAMES, map(float, r.std_error), strict=True)),
                    "residual_rms": list(r.residual_rms), "condition": r.condition, "rows": list(r.rows),
                    "adopted": self.adopted == r.arm, "note": self.identify_note})
            level = 2 if ph in (Phase.FAULT, Phase.DROPPED) or self.sources_reason else 0
            msg = ph.value if ph not in (Phase.RUNNING,) else f"{ph.value} {st.value}"
            if ph is Phase.RUNNING and self.ctrl.legs > 1:
                msg += " leg " + values["leg"]
            if "identify_segment" in values:
                msg += " segment " + values["identify_segment"]
            if ph in (Phase.FAULT, Phase.DROPPED, Phase.CANCELLED) and self.end_reason:
                msg += ": " + self.end_reason
            elif self.sources_reason:
                msg += ": " + self.sources_reason
            return level, msg, values
