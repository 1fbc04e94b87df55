"""Rollouts: the controller against a plant, offline, with no hardware touched.

``predict`` runs the controller against its own model (what the move services
use to refuse goals and to return the predicted path); ``rollout`` runs any
controller against any plant, with optional sensor and actuator hooks for
robustness studies.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from itertools import chain

import numpy as np

from underact2r_ros.control.coast import Coast
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.lifecycle import Stage
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.drive import lagged_arm
from underact2r_ros.core.interfaces import Controller, Plant, Replan
from underact2r_ros.core.model import ArmParams, State
from underact2r_ros.core.outcome import FaultKind
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.core.trajectory import Prediction, Trajectory

# A command this close to the effort limit (a fraction of it) is at the limit.
AT_LIMIT = 0.999

Observe = Callable[[float, State], State]
Actuate = Callable[[float, float], float]


def time_budget(settings: ControllerSettings) -> float:
    """Upper bound on a move's duration (s) implied by the stage timeouts, plus a slack for Stage 2."""
    return settings.stage1a_timeout + settings.stage1b_timeout + settings.settle_timeout + 120.0


def rollout(
    plant: Plant,
    controller: Controller,
    goal: tuple[float, float],
    rate_hz: float,
    *,
    observe: Observe | None = None,
    actuate: Actuate | None = None,
    t_max: float | None = None,
    record: bool = True,
    delay: float = 0.0,
    sensor: Sensor | None = None,
    waypoints: Sequence[float] = (),
    place_only: bool = False,
    leg_gains: Sequence[float] = (),
    replan: Replan | None = None,
    saturation_limit: float = 0.0,
    via: float | None = None,
    coast: Coast | None = None,
) -> Prediction:
    """Run controller against plant at rate_hz (zero-order hold) until the move ends.

    observe(t, x) -> x' maps the true state to what the controller measures;
    actuate(t, tau) -> tau' maps the command to the torque the plant receives;
    delay (s, >= 0): a command computed at t reaches the plant at t + delay
    (zero torque before the first one arrives). ``tau`` in the trajectory is
    what the controller commanded. sensor (:class:`~underact2r_ros.core.sensors.Sensor`) measures what
    observe returns (encoder counts, noise, velocity source) at its jittered sample times; the
    trajectory keeps the true states at those times. waypoints: elbow angles of a planned move's
    first legs, place_only, leg_gains, replan, via, coast: see TwoStageController.start (a planned move, planner.py).
    record: keep every period's sample; without it the trajectory holds the last one alone (a recorded run's last
    row: the end state), which is all a search needs, at about four fifths of the cost.
    saturation_limit (s, 0: none): the move is aborted as a Stage-1a timeout once its Stage 1a has commanded the
    effort limit for longer than this in all (the planner's judgement of a maneuver with no effort margin; a
    controller on the arm has no such limit).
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

    def measure(t: float, x: State) -> State:
        y = observe(t, x) if observe else x
        return sensor.measure(t, y) if sensor is not None else y

    if sensor is not None:
        sensor.reset()
        sensor.model.check_period(h, "control period")
    x: State = plant.x  # (boxed once each period below, recorded and measured)
    if replan is None and via is None and coast is None:  # (a controller that cannot replan need not take them)
        controller.start(goal, t0, measure(t0, x), waypoints=waypoints, place_only=place_only, leg_gains=leg_gains)
    elif coast is None:
        controller.start(goal, t0, measure(t0, x), waypoints=waypoints, place_only=place_only, leg_gains=leg_gains,
                         replan=replan, via=via)
    else:
        controller.start(goal, t0, measure(t0, x), waypoints=waypoints, place_only=place_only, leg_gains=leg_gains,
                         replan=replan, via=via, coast=coast)
    held = {Stage.STAGE1B.value, Stage.STAGE2.value}
    # A simulator that counts breakaways (the exact plant) tells the truth about link 2; others cannot.
    counts = getattr(plant, "breakaways", None)
    true_slip: bool | None = False if counts is not None else None
    k = 0
    t = t0
    # An enum's .value runs Python code (compiled or not): read once per stage, not once per period.
    shown, label = controller.stage, controller.stage.value
    # Plant and controller are Protocols here, so each call is a Python call. The package's own are called directly
    # (compiled: a native call, nothing boxed); any other through the Protocol, its methods bound once.
    arm = plant if isinstance(plant, StickSlipPlant) else None
    ctrl = controller if isinstance(controller, TwoStageController) else None
    update, step = controller.update, plant.step
    direct = observe is None and sensor is None
    # (a controller of another kind may have no settings: asked only with a limit, which only the planner sets)
    edge = AT_LIMIT * controller.settings.effort_limit if saturation_limit > 0.0 else math.inf
    saturated = 0.0  # s of Stage 1a at the effort limit
    while True:
        x = arm.x if arm is not None else plant.x
        y = x if direct else measure(t, x)
        tau = ctrl.update(t, y) if ctrl is not None else update(t, y)
        stage = ctrl.stage if ctrl is not None else controller.stage
        if record:
            ts.append(t)
            taus.append(tau)
            xs.append(x)
            if stage is not shown:
                shown, label = stage, stage.value
            stages.append(label)
        if not (ctrl.busy if ctrl is not None else controller.busy):
            break
        if t - t0 > t_max:
            controller.abort(t, f"move did not end within {t_max:.1f} s", FaultKind.MOVE_TIMEOUT)
            break
        if abs(tau) >= edge and stage is Stage.STAGE1A:  # (never with no limit: the edge is then infinite)
            saturated += h
            if saturated > saturation_limit:
                controller.abort(t, f"stage 1a at the effort limit for more than {saturation_limit:g} s in all (the "
                                    "planner's limit: a maneuver with no effort margin)", FaultKind.STAGE1A_TIMEOUT)
                break
        applied = actuate(t, tau) if actuate else tau
        breakaways = counts[1] if counts is not None else 0
        if sensor is None or sensor.model.sample_jitter == 0.0:
            t_next, dt = t0 + (k + 1) * h, h
        else:
            t_next = sensor.jittered(t0 + (k + 1) * h)
            dt = t_next - t
        if delay == 0.0:
            if arm is not None:
                arm.step(applied, dt)
            else:
                step(applied, dt)
        else:
            sent.append(applied)
            sent.pop(0)
            # Over [t, t + dt): the command of lag + 1 periods ago until t + part, then that of lag ago.
            p = min(part, 0.5 * dt)
            if p > 0.0:
                step(sent[-lag - 2], p)
            step(sent[-lag - 1], dt - p)
        if counts is not None:
            true_slip = true_slip or (counts[1] > breakaways and controller.stage.value in held)  # (rare: a slip)
        k += 1
        t = t_next
    if not record:  # the end alone: where the move left the arm, as a recorded run's last row
        ts, taus, xs, stages = [t], [tau], [x], [stage.value]
    controller.set_measured_rate(rate_hz)
    controller.set_plant_truth(true_slip)
    # fromiter over the flattened states: np.array on a list of tuples spends as long discovering their shape.
    states = np.fromiter(chain.from_iterable(xs), dtype=float, count=4 * len(xs)).reshape(-1, 4)
    traj = Trajectory(np.array(ts), np.array(taus), states, stages)
    outcome = controller.outcome
    assert outcome is not None, "a started controller has an outcome"
    return Prediction(outcome, traj)


def predict(
    start: tuple[float, float],
    goal: tuple[float, float],
    model: ArmParams,
    settings: ControllerSettings,
    rate_hz: float = 1000.0,
    *,
    plant_arm: ArmParams | None = None,
    start_velocity: tuple[float, float] = (0.0, 0.0),
    max_substep: float | None = None,
    sensors: SensorModel | None = None,
    seed: int = 0,
    waypoints: Sequence[float] = (),
    place_only: bool = False,
    leg_gains: Sequence[float] = (),
    t0: float = 0.0,
    saturation_limit: float = 0.0,
    record: bool = True,
    via: float | None = None,
    coast: Coast | None = None,
) -> Prediction:
    """Predicted outcome and trajectory of a move from start (rad) to goal (rad).

    The measurements come through ``sensors`` (default: the ones the settings believe in,
    ``settings.sensors()``; ideal by default), their noise drawn from ``seed``.

    The controller uses ``model``; the simulated plant uses ``plant_arm``
    (default: the same model, i.e. a prediction), behind the drive the settings believe (``drive_delay``,
    ``drive_lag``; none by default). max_substep (s) defaults to
    one RK4 step per control period, at most 4 ms: stick/slip events are still
    located exactly, and on the paper's arm the result agrees with a 0.5 ms
    substep to about 1e-11 rad at a fifth of the cost. saturation_limit, record, via, coast: see :func:`rollout`.
    """
    if max_substep is None:
        max_substep = min(1.0 / rate_hz, 4e-3)
    # The arm as believed includes its drive: a controller that predicts over a delay must be run behind one, or
    # it acts a delay early on a plant that has none and the prediction is of some other move.
    plant = lagged_arm(plant_arm or model, start, start_velocity, lag=settings.drive_lag, max_substep=max_substep,
                       t0=t0)
    sensors = settings.sensors() if sensors is None else sensors
    sensor = None if sensors.ideal else Sensor(sensors, seed)
    return rollout(plant, TwoStageController(model, settings), goal, rate_hz, sensor=sensor, waypoints=waypoints,
                   place_only=place_only, leg_gains=leg_gains, delay=settings.drive_delay,
                   saturation_limit=saturation_limit, record=record, via=via, coast=coast)
