"""The controller as a node runs it: goals, refusals, cancel, state watchdog, status.

ROS-free, so the node stays a translator. ``t`` is the time stamped on the
joint states (s); watchdog times come from an injected monotonic clock (s).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from .controller import Stage, TwoStageController
from .params import ControllerConfig
from .predict import GoalRefused, Prediction, check_joint_goal, choose_joint_goal


@dataclass
class Accepted:
    """A goal that was accepted: its joint target (rad), the prediction, and the move number."""

    goal: tuple[float, float]
    prediction: Prediction
    t_request: float
    move_id: int


class MoveSupervisor:
    """Runs the two-stage controller on incoming states and vets goals before they start.

    Thread-safe: states, goal requests and the watchdog may come from
    different threads. The prediction of a goal runs outside the lock.
    """

    def __init__(self, cfg: ControllerConfig, clock: Callable[[], float] = time.monotonic) -> None:
        self.cfg = cfg
        self.ctrl = TwoStageController(cfg.arm, cfg.settings)
        self._clock = clock
        self._lock = threading.Lock()
        self._state: tuple[float, tuple[float, float, float, float]] | None = None
        self._rx_time: float | None = None
        self._pending: tuple[tuple[float, float], float | None] | None = None
        self._predicting = False
        self._move_samples = (0.0, 0)
        self.move_id = 0
        self.last_refusal = ""
        self.refusals = 0
        self.fault_reason = ""
        self.accepted: Accepted | None = None
        self.bad_states = 0

    # --------------------------------------------------------------- inputs
    def on_state(self, t: float, x: tuple[float, float, float, float]) -> float:
        """A measured state at stamp t (s): returns the torque to command (N·m)."""
        with self._lock:
            self._state = (t, tuple(x))
            self._rx_time = self._clock()
            if self._pending is not None:
                goal, ee_tol = self._pending
                self._pending = None
                self.ctrl.start(goal, t, x, ee_tolerance=ee_tol)
                self._move_samples = (t, 0)
            was_busy = self.ctrl.busy
            tau = self.ctrl.update(t, x)
            if was_busy:
                t_first, n = self._move_samples
                self._move_samples = (t_first, n + 1)
                if not self.ctrl.busy and n > 0 and t > t_first:
                    # The rate the move actually ran at, from the state stamps.
                    self.ctrl.outcome.control_rate_hz = n / (t - t_first)
            if self.ctrl.stage is Stage.FAULT:
                self.fault_reason = self.ctrl.outcome.reason
            return tau

    def request_joints(self, q1d: float, q2d: float) -> Accepted:
        """Vet and queue a joint goal (rad). Raises GoalRefused with the reason."""
        return self._request(lambda start, v: (
            (q1d, q2d),
            check_joint_goal((q1d, q2d), start, self.cfg.arm, self.cfg.settings, self.cfg.expected_rate, v),
        ), None)

    def request_point(self, x: float, y: float, tolerance: float = 0.0) -> Accepted:
        """Vet and queue an end-effector goal (m); tolerance (m) <= 0 means goal_tolerance."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise self._refuse(f"goal point ({x!r}, {y!r}) is not finite")
        if not math.isfinite(tolerance) or tolerance < 0.0:
            raise self._refuse(f"tolerance must be a finite number >= 0 m, got {tolerance!r}")
        tol = tolerance if tolerance > 0.0 else self.cfg.goal_tolerance

        def plan(start, v):
            goal, pred = choose_joint_goal((x, y), start, self.cfg.arm, self.cfg.settings, self.cfg.expected_rate, v)
            err = pred.outcome.final_error[2]
            if err > tol:
                raise GoalRefused(f"predicted end-effector error {err:.3g} m exceeds tolerance {tol:.3g} m")
            return goal, pred

        return self._request(plan, tol)

    def _refuse(self, reason: str) -> GoalRefused:
        with self._lock:
            return self._refused(reason)

    def _refused(self, reason: str) -> GoalRefused:
        """Record a refusal (caller holds the lock) and return the exception to raise."""
        self.last_refusal = reason
        self.refusals += 1
        return GoalRefused(reason)

    def _request(self, plan, ee_tol: float | None) -> Accepted:
        with self._lock:
            if self._state is None:
                raise self._refused("no joint state received yet")
            if self.ctrl.busy or self._pending is not None or self._predicting:
                raise self._refused(f"busy: a move is in progress ({self.ctrl.stage.value})")
            self._predicting = True
            t, x = self._state
        try:
            goal, pred = plan((x[0], x[1]), (x[2], x[3]))
        except GoalRefused as exc:
            with self._lock:
                raise self._refused(str(exc)) from None
        finally:
            with self._lock:
                self._predicting = False
        with self._lock:
            self._pending = (goal, ee_tol)
            self.move_id += 1
            self.last_refusal = ""
            self.fault_reason = ""
            self.accepted = Accepted(goal, pred, t, self.move_id)
            return self.accepted

    def cancel(self) -> tuple[bool, str]:
        """Stop any move (zero torque). Returns (success, message)."""
        with self._lock:
            if self._pending is not None:
                self._pending = None
                return True, "pending goal dropped"
            if not self.ctrl.busy:
                return False, "no move in progress"
            t = self._state[0] if self._state else 0.0
            self.ctrl.cancel(t, "cancelled on request")
            self.fault_reason = "cancelled on request"
            return True, "move cancelled; zero torque"

    def check_watchdog(self) -> str | None:
        """If no state arrived for state_timeout, FAULT the move and return the reason."""
        timeout = self.cfg.state_timeout
        with self._lock:
            if timeout <= 0.0 or self._rx_time is None:
                return None
            age = self._clock() - self._rx_time
            if age <= timeout:
                return None
            reason = f"no joint state for {age:.3f} s (state_timeout={timeout} s): zero torque"
            if self.ctrl.busy:
                self.ctrl.cancel(self._state[0], reason)
                self.fault_reason = reason
            self._pending = None
            return reason

    def fault(self, reason: str) -> None:
        """End any move now with zero torque and the given reason."""
        with self._lock:
            self._pending = None
            if self.ctrl.busy:
                self.ctrl.cancel(self._state[0] if self._state else 0.0, reason)
            self.fault_reason = reason

    def reconfigure(self, cfg: ControllerConfig) -> None:
        """New parameters; only while idle (a move keeps the settings it started with)."""
        with self._lock:
            if self.ctrl.busy or self._pending is not None:
                raise RuntimeError("cannot reconfigure during a move")
            self.cfg = cfg
            self.ctrl = TwoStageController(cfg.arm, cfg.settings)

    @property
    def busy(self) -> bool:
        with self._lock:
            return self.ctrl.busy or self._pending is not None or self._predicting

    # --------------------------------------------------------------- status
    @property
    def stage(self) -> Stage:
        return self.ctrl.stage

    def status(self) -> tuple[int, str, dict[str, str]]:
        """(level 0 OK | 1 WARN | 2 ERROR, message, key-values) for the status topic."""
        with self._lock:
            st = self.ctrl.stage
            o = self.ctrl.outcome
            values = {"stage": st.value, "move_id": str(self.move_id),
                      "has_state": str(self._state is not None).lower()}
            if self.ctrl.goal is not None:
                values["goal_q1"], values["goal_q2"] = (repr(v) for v in self.ctrl.goal)
            if self._state is not None and self.ctrl.goal is not None:
                t, x = self._state
                values["error_q1"] = repr(x[0] - self.ctrl.goal[0])
                values["error_q2"] = repr(x[1] - self.ctrl.goal[1])
                if o is not None and o.stages:
                    values["elapsed"] = repr(t - o.stages[0].t_start)
            if self.accepted is not None:
                values["predicted_time"] = repr(self.accepted.prediction.outcome.maneuver_time)
            if o is not None:
                values["recoveries"] = str(o.recoveries)
            if o is not None and st in (Stage.DONE, Stage.FAULT):
                values["outcome_json"] = json.dumps(o.to_json())
            values["refusal"] = self.last_refusal
            values["refusals"] = str(self.refusals)
            values["bad_states"] = str(self.bad_states)
            values["fault"] = self.fault_reason
            level = 2 if st is Stage.FAULT else (1 if self.last_refusal else 0)
            msg = st.value
            if st is Stage.FAULT and self.fault_reason:
                msg += ": " + self.fault_reason
            elif self.last_refusal:
                msg += " (refused: " + self.last_refusal + ")"
            return level, msg, values
