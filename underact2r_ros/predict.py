"""Rollouts: the controller against a plant, offline, with no hardware touched.

``predict`` runs the controller against its own model (what the move services
use to refuse goals and to return the predicted path); ``rollout`` runs any
controller against any plant, with optional sensor and actuator hooks for
robustness studies.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .controller import ControllerSettings, Stage, TwoStageController
from .model import ArmParams, forward_kinematics, inverse_kinematics
from .outcome import Outcome
from .plant import StickSlipPlant

Observe = Callable[[float, tuple], tuple]
Actuate = Callable[[float, float], float]


@dataclass
class Trajectory:
    """A sampled run. t (N,) s; tau (N,) N·m held from t[k] to t[k+1];
    x (N, 4) [q1, q2, dq1, dq2] rad, rad/s at t[k]; stage (N,) names after the update at t[k]."""

    t: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    stage: list[str]

    def thinned(self, max_rows: int) -> Trajectory:
        """Every k-th row (k = ceil(N / max_rows)) and the last: at most max_rows + 1 rows."""
        n = len(self.t)
        if n <= max_rows:
            return self
        rows = list(range(0, n, math.ceil(n / max_rows)))
        if rows[-1] != n - 1:
            rows.append(n - 1)
        return Trajectory(self.t[rows], self.tau[rows], self.x[rows], [self.stage[k] for k in rows])

    def end_effector(self, arm: ArmParams) -> np.ndarray:
        """(N, 2) end-effector positions, m."""
        return np.array([forward_kinematics(arm, q1, q2) for q1, q2 in self.x[:, :2]])


@dataclass
class Prediction:
    outcome: Outcome
    trajectory: Trajectory


def time_budget(settings: ControllerSettings) -> float:
    """Upper bound on a move's duration (s) implied by the stage timeouts, plus a slack for Stage 2."""
    return settings.stage1a_timeout + settings.stage1b_timeout + settings.settle_timeout + 120.0


def rollout(
    plant: StickSlipPlant,
    controller: TwoStageController,
    goal: tuple[float, float],
    rate_hz: float,
    observe: Observe | None = None,
    actuate: Actuate | None = None,
    t_max: float | None = None,
    record: bool = True,
    delay: float = 0.0,
) -> Prediction:
    """Run controller against plant at rate_hz (zero-order hold) until the move ends.

    observe(t, x) -> x' maps the true state to what the controller measures;
    actuate(t, tau) -> tau' maps the command to the torque the plant receives;
    delay (s, >= 0): a command computed at t reaches the plant at t + delay
    (zero torque before the first one arrives). ``tau`` in the trajectory is
    what the controller commanded.
    """
    if not (rate_hz > 0.0 and math.isfinite(rate_hz)):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
    if not (delay >= 0.0 and math.isfinite(delay)):
        raise ValueError(f"delay must be >= 0 s, got {delay!r}")
    h = 1.0 / rate_hz
    # delay = lag whole periods + part (s); a delay within round-off of a whole period counts as whole.
    lag = math.floor(delay / h + 1e-9)
    part = max(0.0, delay - lag * h)
    if part <= 1e-12 * h:
        part = 0.0
    sent: list[float] = [0.0] * (lag + 2)  # commands in flight, oldest first
    t0 = plant.t
    t_max = time_budget(controller.settings) if t_max is None else t_max
    ts, taus, xs, stages = [], [], [], []
    x = plant.x
    controller.start(goal, t0, observe(t0, x) if observe else x)
    held = {Stage.STAGE1B.value, Stage.STAGE2.value}
    true_slip = False
    k = 0
    while True:
        t = t0 + k * h
        x = plant.x
        tau = controller.update(t, observe(t, x) if observe else x)
        if record:
            ts.append(t)
            taus.append(tau)
            xs.append(x)
            stages.append(controller.stage.value)
        if not controller.busy:
            break
        if t - t0 > t_max:
            controller.abort(t, f"move did not end within {t_max:.1f} s")
            break
        applied = actuate(t, tau) if actuate else tau
        breakaways = plant.breakaways[1]
        if delay == 0.0:
            plant.step(applied, h)
        else:
            sent.append(applied)
            sent.pop(0)
            # Over [t, t + h): the command of lag + 1 periods ago until t + part, then that of lag ago.
            if part > 0.0:
                plant.step(sent[-lag - 2], part)
            plant.step(sent[-lag - 1], h - part)
        true_slip = true_slip or (plant.breakaways[1] > breakaways and controller.stage.value in held)
        k += 1
    controller.outcome.control_rate_hz = rate_hz
    controller.outcome.plant_link2_slipped = true_slip
    traj = Trajectory(np.array(ts), np.array(taus), np.array(xs).reshape(-1, 4), stages)
    return Prediction(controller.outcome, traj)


def predict(
    start: tuple[float, float],
    goal: tuple[float, float],
    model: ArmParams,
    settings: ControllerSettings,
    rate_hz: float = 1000.0,
    plant_arm: ArmParams | None = None,
    start_velocity: tuple[float, float] = (0.0, 0.0),
    max_substep: float | None = None,
) -> Prediction:
    """Predicted outcome and trajectory of a move from start (rad) to goal (rad).

    The controller uses ``model``; the simulated plant uses ``plant_arm``
    (default: the same model, i.e. a prediction). max_substep (s) defaults to
    one RK4 step per control period, at most 4 ms: stick/slip events are still
    located exactly, and on the paper's arm the result agrees with a 0.5 ms
    substep to about 1e-11 rad at a fifth of the cost.
    """
    if max_substep is None:
        max_substep = min(1.0 / rate_hz, 4e-3)
    plant = StickSlipPlant(plant_arm or model, start, start_velocity, max_substep=max_substep)
    return rollout(plant, TwoStageController(model, settings), goal, rate_hz)


class GoalRefused(ValueError):
    """A goal that cannot or should not be attempted; the message says why."""


def choose_joint_goal(
    point: tuple[float, float],
    start: tuple[float, float],
    model: ArmParams,
    settings: ControllerSettings,
    rate_hz: float,
    start_velocity: tuple[float, float] = (0.0, 0.0),
) -> tuple[tuple[float, float], Prediction]:
    """Pick the joint goal for an end-effector point (m).

    Rule: predict every IK solution (elbow q2 >= 0 and q2 < 0); keep those
    predicted to succeed; take the shortest predicted maneuver. Raises
    GoalRefused with the reasons when the point is unreachable or no
    solution is predicted to succeed.
    """
    try:
        solutions = inverse_kinematics(model, float(point[0]), float(point[1]))
    except ValueError as exc:
        raise GoalRefused(str(exc)) from exc
    best, reasons = None, []
    for q in solutions:
        pred = predict(start, q, model, settings, rate_hz, start_velocity=start_velocity)
        if pred.outcome.succeeded:
            if best is None or pred.outcome.maneuver_time < best[1].outcome.maneuver_time:
                best = (q, pred)
        else:
            reasons.append(f"elbow q2={q[1]:.4f} rad: {pred.outcome.reason}")
    if best is None:
        raise GoalRefused("no joint solution is predicted to succeed: " + "; ".join(reasons))
    return best


def check_joint_goal(
    goal: tuple[float, float],
    start: tuple[float, float],
    model: ArmParams,
    settings: ControllerSettings,
    rate_hz: float,
    start_velocity: tuple[float, float] = (0.0, 0.0),
) -> Prediction:
    """Predict a joint goal (rad); raise GoalRefused if it is not finite or predicted to fail."""
    if not all(math.isfinite(float(v)) for v in goal):
        raise GoalRefused(f"goal ({goal[0]!r}, {goal[1]!r}) is not finite")
    pred = predict(start, (float(goal[0]), float(goal[1])), model, settings, rate_hz, start_velocity=start_velocity)
    if not pred.outcome.succeeded:
        raise GoalRefused(f"predicted to fail: {pred.outcome.reason}")
    return pred


__all__ = [
    "GoalRefused",
    "Prediction",
    "Stage",
    "Trajectory",
    "check_joint_goal",
    "choose_joint_goal",
    "predict",
    "rollout",
]
