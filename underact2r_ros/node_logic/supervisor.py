"""The controller as a node runs it: the goal lifecycle, cancel, watchdogs, source checks.

ROS-free, so the node stays a translator. ``t`` is the time stamped on the
joint states (s); watchdog times come from an injected monotonic clock (s).

A goal goes VETTING → ACCEPTED → RUNNING → DONE | FAULT | CANCELLED, or ends
DROPPED (accepted but could not start) or REFUSED. Vetting (the rollout of the
goal, vetting.py) runs off the control loop (in a worker process) between
:meth:`MoveSupervisor.begin` and :meth:`MoveSupervisor.complete`, so states keep
being answered at rate. ~/identify is an :class:`IdentifySession` the supervisor
steps under the same checks as a move.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable

from underact2r_ros.config.nodes import ControllerConfig
from underact2r_ros.control.controller import ENDED, Stage, TwoStageController
from underact2r_ros.control.monitors import EffortMonitor, SourceMonitor, state_jump
from underact2r_ros.core.trajectory import Prediction
from underact2r_ros.errors import GoalRefused
from underact2r_ros.identification.fit import Identified
from underact2r_ros.node_logic.identify_session import IdentifySession
from underact2r_ros.node_logic.status import BUSY, Phase, StatusSnapshot
from underact2r_ros.node_logic.vetting import FitJob, VetJob
from underact2r_ros.planning.goals import check_joint_goal, check_point_goal
from underact2r_ros.planning.planner import Plan

_END = {Stage.DONE: Phase.DONE, Stage.FAULT: Phase.FAULT, Stage.CANCELLED: Phase.CANCELLED}


@dataclasses.dataclass(frozen=True)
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
        self.identify = IdentifySession()
        self._fit_job: FitJob | None = None
        self._stream_sources = ""  # from the states themselves (numbering, stamps)
        self._graph_sources = ""   # from the graph (publisher count)
        self._apply_config(cfg)

    @property
    def sources_reason(self) -> str:
        """Why the joint states are believed to come from two sources ("" if they are not)."""
        return self._graph_sources or self._stream_sources

    def _apply_config(self, cfg: ControllerConfig) -> None:
        if self.identify.adopted is not None:  # an identified arm, adopted: it stays until the node restarts
            cfg = dataclasses.replace(cfg, arm=self.identify.adopted)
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
                        self.ctrl.set_measured_rate(n / (t - t_first))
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
        step = self.identify.step(t, x, self.cfg)
        self._effort.commanded(step.tau)
        if step.fault:
            self._identify_end(Phase.FAULT, step.fault)
        elif step.fit_job is not None:
            self._fit_job = step.fit_job
            self.phase = Phase.FITTING
            self._log("info", step.note)
        return step.tau

    def _identify_end(self, phase: Phase, reason: str) -> None:
        self.phase = phase
        self.end_reason = reason
        self.identify.stop()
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
            msg = self.identify.start(self._state[0], self.cfg)
            self._effort.reset()
            self._effort.commanded(self._last_tau)
            self.phase = Phase.IDENTIFYING
            self.end_reason = ""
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
            if self.phase is not Phase.FITTING or not self.identify.is_current(job):
                return  # cancelled meanwhile
            if isinstance(result, Exception):
                self._identify_end(Phase.FAULT, f"fit failed: {result}")
                return
            adopted = self.identify.adopted
            self.end_reason = self.identify.complete(result, self.cfg)
            if self.identify.adopted is not adopted:
                self._apply_config(self.cfg)
            self.phase = Phase.DONE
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
            if moved > self.cfg.settings.in_sensor_terms().slip_tolerance:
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

    def snapshot(self) -> StatusSnapshot:
        """The status as plain values (status.format_status turns it into the status topic's fields)."""
        with self._lock:
            st, ph, goal = self.ctrl.stage, self.phase, self.ctrl.goal
            o = self.ctrl.outcome if self.move_id else None
            error = elapsed = None
            if self._state is not None and goal is not None:
                t, x = self._state
                error = (x[0] - goal[0], x[1] - goal[1])
                if o is not None and o.stages:
                    elapsed = (self._t_end if self._t_end is not None else t) - o.stages[0].t_start
            acc = self.accepted
            progress = None
            if ph is Phase.IDENTIFYING and self._state is not None:
                progress = self.identify.progress(self._state[0])
            return StatusSnapshot(
                phase=ph, stage=st.value, move_id=self.move_id, has_state=self._state is not None,
                goal=goal, error=error, elapsed=elapsed,
                predicted_time=acc.prediction.outcome.maneuver_time if acc is not None else None,
                legs=len(acc.waypoints) + 1 if acc is not None else None,
                leg=(self.ctrl.leg + 1, self.ctrl.legs) if self.ctrl.busy else None,
                recoveries=o.recoveries if o is not None else None,
                outcome=o.to_dict() if o is not None and st in ENDED else None,
                refusal=self.last_refusal, refusals=self.refusals, dropped=self.dropped,
                bad_states=self.bad_states, end_reason=self.end_reason, sources=self.sources_reason,
                identify=progress, identified=self.identify.identified_summary())
