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
import threading
import time
from collections.abc import Callable

from underact2r_ros.config.nodes import ControllerConfig
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.errors import GoalRefused
from underact2r_ros.identification.fit import Identified
from underact2r_ros.node_logic.goal_desk import GoalDesk
from underact2r_ros.node_logic.identify_session import IdentifySession
from underact2r_ros.node_logic.move_run import Accepted, MoveRun
from underact2r_ros.node_logic.status import BUSY, Phase, StatusSnapshot
from underact2r_ros.node_logic.stream import StateStream
from underact2r_ros.node_logic.vetting import FitJob, VetJob
from underact2r_ros.planning.planner import Plan

Log = Callable[[str, str], None]  # (level "info" | "warning" | "error", text)


class MoveSupervisor:
    """Runs the two-stage controller on incoming states; goals are vetted off the loop. Thread-safe: states, goal
    requests, vetting results and the watchdog may come from different threads."""

    def __init__(self, cfg: ControllerConfig, clock: Callable[[], float] = time.monotonic,
                 log: Log | None = None) -> None:
        self._log = log or (lambda level, text: None)
        self._lock = threading.Lock()
        self._last_tau = 0.0
        self.desk = GoalDesk(self._log)
        self.phase = Phase.IDLE
        self.end_reason = ""
        self.bad_states = 0
        self.identify = IdentifySession()
        self.cfg = cfg  # (nothing is adopted yet: _apply_config's work, done once)
        self.stream = StateStream(clock, self._log, cfg.effort_tolerance, cfg.jump_tolerance, cfg.state_timeout)
        self.run = MoveRun(TwoStageController(cfg.arm, cfg.settings), self._log)

    @property
    def sources_reason(self) -> str:  # why the joint states are believed to come from two sources ("" if not)
        return self.stream.sources

    def _apply_config(self, cfg: ControllerConfig) -> None:
        if self.identify.adopted is not None:  # an identified arm, adopted: it stays until the node restarts
            cfg = dataclasses.replace(cfg, arm=self.identify.adopted)
        self.cfg = cfg
        self.run.ctrl = TwoStageController(cfg.arm, cfg.settings)
        self.stream.reconfigure(cfg.effort_tolerance, cfg.jump_tolerance, cfg.state_timeout)

    # --------------------------------------------------------------- the loop
    def on_state(self, t: float, x: tuple[float, float, float, float], effort: float | None = None,
                 seq: int | None = None) -> float:
        """A measured state at stamp t (s), with the reported joint-1 effort (N·m) and the publication sequence
        number if known: returns the torque to command (N·m). The same state delivered again (a re-sent message) gets
        the same answer and does not step the controller."""
        x = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
        with self._lock:
            prev, repeated = self.stream.receive(t, x, seq, idle=not self.ctrl.busy)
            if repeated:
                return self._last_tau
            if self.phase is Phase.IDENTIFYING:
                self._last_tau = self._excite(prev, t, x, effort)
                return self._last_tau
            if self.phase is Phase.ACCEPTED:
                self.run.start(t, x)
                self.stream.restart_effort(self._last_tau)
                self.phase = Phase.RUNNING
            if self.phase is Phase.RUNNING:
                why = self.stream.fault_reason(prev, t, x, effort, move=True)
                if why:
                    self._end_now(why)
                    self._last_tau = 0.0
                    return 0.0
                tau, ended = self.run.step(t, x)
                self.stream.effort.commanded(tau)
                if ended:
                    self._ended(t)
            else:
                tau = self.ctrl.update(t, x)
            self._last_tau = tau
            return tau

    def _excite(self, prev, t: float, x, effort: float | None) -> float:
        """One state of a ~/identify excitation (the lock held): the same checks as a move, the torque."""
        why = self.stream.fault_reason(prev, t, x, effort, move=False)
        if why:
            self._identify_end(Phase.FAULT, why)
            return 0.0
        step = self.identify.step(t, x, self.cfg)
        self.stream.effort.commanded(step.tau)
        if step.fault:
            self._identify_end(Phase.FAULT, step.fault)
        elif step.fitting:
            self.phase = Phase.FITTING
        if step.note:  # an excitation done: the fit begins, or the next excitation
            self._log("info", step.note)
        return step.tau

    def _identify_end(self, phase: Phase, reason: str) -> None:
        self.phase = phase
        self.end_reason = reason
        self.identify.stop()
        tail = "; zero torque" if phase is Phase.FAULT and "zero torque" not in reason else ""
        self._log("error" if phase is Phase.FAULT else "info", f"identification {phase.value.lower()}: {reason}{tail}")

    def begin_identify(self) -> tuple[bool, str]:
        """~/identify: start the excitation at the next state. (success, message)."""
        with self._lock:
            why = self._not_ready("excitation")
            if why:
                return False, why
            assert self.stream.state is not None  # _not_ready said so
            msg = self.identify.start(self.stream.state[0], self.cfg)
            self.stream.restart_effort(self._last_tau)
            self.phase = Phase.IDENTIFYING
            self.end_reason = ""
            self._log("info", msg)
            return True, msg

    def take_fit_job(self) -> FitJob | None:
        """The fit to run off the loop, once, when an excitation has just ended."""
        with self._lock:
            return self.identify.take_fit_job()

    def take_replan_job(self) -> VetJob | None:
        """The plan to make off the loop, once, for a move whose belief was revised on the way (disturbance_replan);
        the worker's answer goes to :meth:`complete_replan`, and the move holds at rest until it comes."""
        with self._lock:
            return self.run.replanner.take_job() if self.run.replanner is not None else None

    def complete_replan(self, job: VetJob, result: Plan | Exception) -> None:
        with self._lock:
            if self.run.replanner is not None:
                self.run.replanner.complete(job, result)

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

    @property
    def ctrl(self) -> TwoStageController:
        return self.run.ctrl

    def _ended(self, t: float) -> None:
        self.phase, self.end_reason = self.run.end(t)

    def _end_now(self, reason: str, *, drop_accepted: bool = True,
                 identify_phases: tuple[Phase, ...] = (Phase.IDENTIFYING, Phase.FITTING)) -> None:
        """End what is under way with zero torque and the reason (the lock held): a running move FAULTs,
        an accepted one is DROPPED, an excitation (or its fit) FAULTs."""
        if self.ctrl.busy:
            t = self.stream.state[0] if self.stream.state else 0.0
            self.ctrl.abort(t, reason)
            self._ended(t)
        elif self.phase is Phase.ACCEPTED and drop_accepted:
            self._drop(reason)
        elif self.phase in identify_phases:
            self._identify_end(Phase.FAULT, reason)

    # --------------------------------------------------------------- goals
    def _not_ready(self, what: str) -> str:
        """Why no goal or excitation can start now ("" if one can)."""
        if self.stream.state is None:
            return "no joint state received yet"
        if self.phase in BUSY:
            return f"busy: a goal is {self.phase.value.lower()} ({self.ctrl.stage.value})" if what == "goal" \
                else f"busy: {self.phase.value.lower()}"
        age = self.stream.age()
        if self.cfg.state_timeout > 0.0 and age is not None and age > self.cfg.state_timeout:
            hint = ": is the arm running?" if what == "goal" else ""
            return f"last joint state is {age:.3f} s old (state_timeout={self.cfg.state_timeout} s){hint}"
        return self.sources_reason

    def begin(self, kind: str, a: float, b: float, tolerance: float = 0.0, frame_id: str = "") -> VetJob:
        """Check a request at once and take the vetting slot; raises GoalRefused with the reason.

        kind "joints": (a, b) = (q1d, q2d) rad. kind "point": (a, b) = (x, y) m in frame_id
        (empty: the configured frame), tolerance (m) <= 0 meaning goal_tolerance."""
        with self._lock:
            job = self.desk.request(self.cfg, kind, a, b, tolerance, frame_id, not_ready=self._not_ready("goal"),
                                    state=self.stream.state)
            self.phase = Phase.VETTING
            return job

    def complete(self, job: VetJob, result: Plan | GoalRefused) -> Accepted:
        """Take vetting's result for job: the accepted goal, or GoalRefused with the reason. Refuses also when,
        meanwhile, the goal was cancelled, the joint states stopped or the arm moved from where vetting started it."""
        with self._lock:
            self.phase = Phase.IDLE
            plan = self.desk.result(self.cfg, job, result, age=self.stream.age(), state=self.stream.state)
            self.phase = Phase.ACCEPTED
            self.end_reason = ""
            return self.run.accept(plan, job)

    def cancel(self) -> tuple[bool, str]:
        """Cancel the goal: a running move brakes to rest (controlled stop). Returns (success, message)."""
        with self._lock:
            if self.phase is Phase.VETTING:
                self.desk.cancelled = True
                return True, "goal cancelled while vetting; it will not start"
            if self.phase is Phase.ACCEPTED:
                self._drop("cancelled before it started", level="info", phase=Phase.CANCELLED)
                return True, "goal cancelled before it started"
            if self.phase in (Phase.IDENTIFYING, Phase.FITTING):
                self._identify_end(Phase.CANCELLED, "identification cancelled on request")
                return True, "identification cancelled: zero torque, the arm coasts to rest"
            return self.run.cancel(self.stream.state[0] if self.stream.state else 0.0)

    def _drop(self, reason: str, level: str = "error", phase: Phase = Phase.DROPPED) -> None:
        self.phase, self.end_reason = phase, reason
        self.run.drop(reason, level, phase)

    def check_watchdog(self) -> str | None:
        """If no state arrived for state_timeout: FAULT a running move, DROP an accepted one; the reason, or None."""
        timeout = self.cfg.state_timeout
        with self._lock:
            age = self.stream.judged_age()
            if timeout <= 0.0 or age is None or age <= timeout:
                return None
            reason = f"no joint state for {age:.3f} s (state_timeout={timeout} s): zero torque"
            self._end_now(reason, identify_phases=(Phase.IDENTIFYING,))  # a fit needs no states
            return reason

    def publishers(self, count: int, topic: str) -> None:
        """The number of publishers the graph shows on the joint-state topic: more than one is a fault."""
        with self._lock:
            reason = self.stream.publishers(count, topic)
            if reason:  # an accepted goal is kept: it is refused its start while the reason stands
                self._end_now(reason, drop_accepted=False, identify_phases=(Phase.IDENTIFYING,))

    def fault(self, reason: str) -> None:
        """End any move now with zero torque and the given reason."""
        with self._lock:
            self._end_now(reason)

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
    def snapshot(self) -> StatusSnapshot:
        """The status as plain values (status.format_status turns it into the status topic's fields)."""
        with self._lock:
            progress = None
            if self.phase is Phase.IDENTIFYING and self.stream.state is not None:
                progress = self.identify.progress(self.stream.state[0])
            return StatusSnapshot(
                phase=self.phase, has_state=self.stream.state is not None, **self.run.status(self.stream.state),
                refusal=self.desk.last_refusal, refusals=self.desk.refusals, bad_states=self.bad_states,
                end_reason=self.end_reason, sources=self.sources_reason, identify=progress,
                identified=self.identify.identified_summary())
