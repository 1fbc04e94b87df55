"""One move at the controller node after its goal was accepted: the pending start, the running
two-stage controller, the end and its log line, and the move's part of the status.

ROS-free and not thread-safe on its own: the MoveSupervisor calls it under its lock and owns the phase.
Times are the joint states' stamps (s); angles rad; torques N·m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from underact2r_ros.control.coast import Coast
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.lifecycle import ENDED, Stage
from underact2r_ros.core.trajectory import Prediction
from underact2r_ros.node_logic.replan_job import NodeReplanner
from underact2r_ros.node_logic.status import Phase
from underact2r_ros.node_logic.vetting import VetJob
from underact2r_ros.planning.planner import Plan

_END = {Stage.DONE: Phase.DONE, Stage.FAULT: Phase.FAULT, Stage.CANCELLED: Phase.CANCELLED}


@dataclass(frozen=True)
class Accepted:
    """A goal that was accepted: its joint target (rad), the prediction, and the move number."""

    goal: tuple[float, float]
    prediction: Prediction
    t_request: float
    move_id: int
    waypoints: tuple[float, ...] = ()
    gains: tuple[float, ...] = ()


class MoveRun:
    """The controller and the bookkeeping of the moves it runs (move_id counts accepted goals)."""

    def __init__(self, ctrl: TwoStageController, log: Callable[[str, str], None]) -> None:
        self.ctrl = ctrl
        self._log = log
        self.move_id = 0
        self.dropped = 0
        self.accepted: Accepted | None = None
        self._pending: tuple[tuple[float, float], float | None, tuple[float, ...], tuple[float, ...],
                             float | None, Coast | None] | None = None
        self._job: VetJob | None = None
        self.replanner: NodeReplanner | None = None  # the running move's (disturbance_replan)
        self._samples = (0.0, 0)  # (stamp of the first state, states since)
        self.t_end: float | None = None

    def accept(self, plan: Plan, job: VetJob) -> Accepted:
        """The vetted plan becomes the next move, to start at the next state."""
        goal, pred = plan.goal, plan.prediction
        self._pending = (goal, job.ee_tolerance, plan.waypoints, plan.gains, plan.via, plan.coast)
        self._job = job
        self.move_id += 1
        self.accepted = Accepted(goal, pred, job.t_request, self.move_id, plan.waypoints, plan.gains)
        o = pred.outcome
        legs = f", {plan.legs} legs (planned in {plan.planning_time:.2f} s)" if plan.legs > 1 else ""
        self._log("info", f"move {self.move_id} accepted: goal ({goal[0]:.4f}, {goal[1]:.4f}) rad, "
                          f"predicted {o.maneuver_time:.2f} s, stage-2 case {o.stage2_case}{legs}")
        if plan.fragile:
            self._log("warning", f"move {self.move_id}: no plan holds on every perturbed arm (vet_policy prefer): "
                              f"{plan.fragile}")
        return self.accepted

    def start(self, t: float, x) -> None:
        """Start the accepted move at state x, stamp t."""
        if self._pending is None:  # pragma: no cover - the supervisor starts only an accepted move
            raise RuntimeError("no accepted move to start")
        goal, ee_tol, waypoints, gains, via, coast = self._pending
        self._pending = None
        job = self._job
        # Asked only under disturbance_replan (the controller's one gate).
        self.replanner = NodeReplanner(job, goal) if job is not None else None
        self.ctrl.start(goal, t, x, ee_tolerance=ee_tol, waypoints=waypoints, leg_gains=gains, replan=self.replanner,
                        via=via, coast=coast)
        self._samples = (t, 0)
        self.t_end = None

    def step(self, t: float, x) -> tuple[float, bool]:
        """The controller's torque at a state, and whether the move ended on it (its rate then recorded from
        the state stamps: the rate the move actually ran at)."""
        was_busy = self.ctrl.busy
        tau = self.ctrl.update(t, x)
        if not was_busy:
            return tau, False
        t_first, n = self._samples
        self._samples = (t_first, n + 1)
        if self.ctrl.busy:
            return tau, False
        if n > 0 and t > t_first:
            self.ctrl.set_measured_rate(n / (t - t_first))
        return tau, True

    def end(self, t: float) -> tuple[Phase, str]:
        """The move has ended at stamp t: its phase and reason, logged."""
        o = self.ctrl.outcome
        assert o is not None, "a move that ended has an outcome"
        phase = _END[self.ctrl.stage]
        self.t_end = t
        mid = self.move_id
        if phase is Phase.DONE:
            e = o.final_error or (math.nan, math.nan, math.nan)
            self._log("info", f"move {mid} succeeded in {o.maneuver_time:.3f} s: final error q1 {e[0]:.3g} rad, "
                              f"q2 {e[1]:.3g} rad, end effector {e[2]:.3g} m")
        elif phase is Phase.CANCELLED:
            self._log("info", f"move {mid} cancelled after {o.maneuver_time:.3f} s ({o.reason}); arm at rest")
        else:
            said = "zero torque" in o.reason  # the reason may already say it (the watchdog's does)
            self._log("error", f"move {mid} FAULT after {o.maneuver_time:.3f} s: {o.reason}"
                               + ("" if said else "; zero torque"))
        return phase, o.reason

    def cancel(self, t: float) -> tuple[bool, str]:
        """Cancel the running move at stamp t: a controlled stop (brake inside the friction cone until the arm
        rests). Returns (success, message)."""
        if not self.ctrl.busy:
            return False, "no move in progress"
        if self.ctrl.stage is Stage.STOPPING:
            return True, "already stopping"
        self.ctrl.cancel(t, "cancelled on request")
        return True, "stopping: braking link 1 inside the friction cone until the arm rests"

    def drop(self, reason: str, level: str = "error", phase: Phase = Phase.DROPPED) -> None:
        """The accepted move will not start (cancelled, or the states stopped before it could)."""
        self._pending = None
        if phase is Phase.DROPPED:
            self.dropped += 1
        self._log(level, f"move {self.move_id} {phase.value.lower()}: {reason}")

    def status(self, state: tuple[float, tuple[float, ...]] | None) -> dict[str, Any]:
        """The move's fields of the status snapshot, given the last state (stamp, x)."""
        ctrl, acc = self.ctrl, self.accepted
        goal, o = ctrl.goal, (ctrl.outcome if self.move_id else None)
        out: dict[str, Any] = {"stage": ctrl.stage.value, "move_id": self.move_id, "goal": goal,
                               "dropped": self.dropped}
        if state is not None and goal is not None:
            t, x = state
            out["error"] = (x[0] - goal[0], x[1] - goal[1])
            if o is not None and o.stages:
                out["elapsed"] = (self.t_end if self.t_end is not None else t) - o.stages[0].t_start
        if acc is not None:
            out["predicted_time"] = acc.prediction.outcome.maneuver_time
            out["legs"] = len(acc.waypoints) + 1
        if ctrl.busy:
            out["leg"] = (ctrl.leg + 1, ctrl.legs)
        if o is not None:
            out["recoveries"] = o.recoveries
            out["releases"] = o.releases
            if ctrl.stage in ENDED:
                out["outcome"] = o.to_dict()
        return out
