"""Robustness studies (ROS-free): a declarative study file, expanded into runs with a deterministic identity.

A study file (YAML)::

    study:
      name: robustness
      rate: 250.0                    # control rate, Hz
      plan: false                    # true: each goal is planned (planner.py) before it runs
      success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}   # true final joint errors, rad
      strategies:                    # name: params files (relative to the study file) and/or an overlay
        paper: {}
        recommended: {params: [../config/recommended.yaml]}
        open_loop: {params: [../config/recommended.yaml], overlay: {stage2_tracking: open_loop}}
      conditions:                    # what differs from the controller's belief, one entry per condition
        nominal: {}
        F2 -25%: {param: {F2: 0.75}}              # the plant's parameter = belief x factor
        2^14 counts: {sensors: {encoder_counts: [16384, 16384], velocity_source: difference}}
        delay 2 ms: {delay: 0.002}                # s, a transport delay of the drive
        lag 5 ms: {lag: 0.005}                    # s, the drive's first-order torque lag
        torque noise: {torque_noise: 0.01}        # N m, Gaussian per control period
      goals:
        random: {count: 200, seed: 20061}         # or  list: [[q1s, q2s, q1g, q2g], ...]  (rad)

Every run is (strategy, condition, goal). Its identity is the SHA-256 of its inputs written canonically (the
resolved controller settings and model, the plant, the condition, start and goal, rate, plan, criteria), and its
noise seed is taken from that identity, so a run gives the same row wherever and whenever it executes.
``execute(run)`` is that row. A sensors condition is also told to the controller (its thresholds and estimator
follow its sensors) unless ``controller_knows_sensors: false``.

Angles in rad, times in s, torques in N·m, rates in Hz.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from underact2r_ros.config import yaml_text
from underact2r_ros.config.files import read_stack
from underact2r_ros.config.nodes import controller_config
from underact2r_ros.config.table import CONTROLLER_NODE
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.legs import final_error
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.errors import ConfigError, GoalRefused
from underact2r_ros.planning.robust import truth_reason
from underact2r_ros.planning.rollout import rollout

CONDITION_KEYS = ("param", "sensors", "controller_knows_sensors", "delay", "lag", "torque_noise", "effects",
                  "controller_knows_effects")
# Real-arm effects a condition sets on the plant, as absolute values (core/model.py); tilt (rad) with
# mass_moments [m1 r1 + m2 l1, m2 r2] (kg m) sets g1 and g2.
EFFECT_KEYS = ("Fs1", "Fs2", "stribeck_velocity", "g1", "g2", "gravity_phase", "ripple_amplitude", "ripple_periods",
               "ripple_phase", "tilt", "mass_moments")
SENSOR_KEYS = ("encoder_counts", "position_noise", "velocity_source")
ARM_KEYS = ("c1", "c2", "c3", "F1", "F2", "b1", "b2")


@dataclass(frozen=True)
class Run:
    """One run's inputs (picklable: it is shipped to a worker). run_id: hex identity; seed: from it."""

    run_id: str
    study: str
    strategy: str
    condition: str
    goal_index: int
    settings: ControllerSettings
    model: ArmParams
    plant: ArmParams
    start: tuple[float, float]
    goal: tuple[float, float]
    rate_hz: float
    plan: bool
    sensors: SensorModel
    delay: float
    torque_noise: float
    final_tolerance: float
    strict_tolerance: float
    lag: float = 0.0

    @property
    def seed(self) -> int:
        return int(self.run_id[:16], 16)


@dataclass
class Study:
    name: str
    runs: list[Run] = field(default_factory=list)
    text: str = ""  # the study file as read


def random_pair(rng: np.random.Generator) -> tuple[tuple[float, float], tuple[float, float]]:
    """A start and goal at rest; the elbow kept 0.6 rad away from the fold q2 = ±π (m12 ≈ 0 there)."""
    def q2():
        while True:
            q = rng.uniform(-math.pi, math.pi)
            if math.pi - abs(q) > 0.6:
                return q

    return (rng.uniform(-math.pi, math.pi), q2()), (rng.uniform(-math.pi, math.pi), q2())


def _need(d: Any, key: str, where: str, kind=dict):
    if not isinstance(d, dict) or key not in d:
        raise ConfigError(where, f"needs '{key}'")
    v = d[key]
    if not isinstance(v, kind):
        raise ConfigError(f"{where}.{key}", f"must be a {kind.__name__}, got {v!r}")
    return v


def _number(v: Any, where: str, lo: float, hi: float, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < lo or v > hi \
            or (lo_open and v == lo):
        raise ConfigError(where, f"must be a number in {'(' if lo_open else '['}{lo}, {hi}], got {v!r}")
    return float(v)


def _strategy(name: str, spec: Any, folder: str):
    where = f"strategies.{name}"
    if spec is None:
        spec = {}
    if not isinstance(spec, dict) or set(spec) - {"params", "overlay"}:
        raise ConfigError(where, "must be a mapping with 'params' (a list of files) and/or 'overlay' (parameters)")
    files = spec.get("params", [])
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise ConfigError(f"{where}.params", f"must be a list of params files, got {files!r}")
    paths = [f if os.path.isabs(f) else os.path.normpath(os.path.join(folder, f)) for f in files]
    values = dict(read_stack(paths).get(CONTROLLER_NODE, {})) if paths else {}
    overlay = spec.get("overlay", {})
    if not isinstance(overlay, dict):
        raise ConfigError(f"{where}.overlay", f"must be a mapping of controller parameters, got {overlay!r}")
    values.update(overlay)
    try:
        cfg = controller_config(values)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc.field}", str(exc).split(": ", 1)[1]) from None
    return cfg.settings, cfg.arm


def _sensor_fields(sensors: dict) -> dict[str, Any]:
    """A study's sensors section as SensorModel's keyword arguments (YAML lists become tuples)."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in sensors.items()}


def with_effects(arm: ArmParams, effects: dict[str, Any]) -> ArmParams:
    """arm with a condition's real-arm effects (absolute values; tilt with mass_moments sets g1 and g2)."""
    fx = dict(effects)
    tilt, moments = fx.pop("tilt", 0.0), fx.pop("mass_moments", None)
    arm = arm.replace(**fx) if fx else arm
    if tilt:
        if not (isinstance(moments, list) and len(moments) == 2):
            raise ConfigError("mass_moments", "must be [m1 r1 + m2 l1, m2 r2] (kg m) with tilt")
        arm = arm.with_tilt(float(tilt), arm.gravity_phase, float(moments[0]), float(moments[1]))
    return arm


def _identity(obj: Any, later: tuple[str, ...]) -> dict[str, Any]:
    """A dataclass as a run's identity sees it: the fields named in later, added after studies existed, are left
    out at their defaults, so that runs keep the identity they had before those fields existed (old databases
    resume)."""
    d = {k: v for k, v in asdict(obj).items() if obj.__dataclass_fields__[k].init}  # derived fields are not identity
    for f in fields(obj):
        if f.name in later and d[f.name] == f.default:
            del d[f.name]
    return d


def arm_inputs(arm: ArmParams) -> dict[str, Any]:
    """The arm as a run's identity sees it: effects at their defaults are left out (a textbook arm keeps the
    identity it had before the effects existed)."""
    return _identity(arm, EFFECT_KEYS)


# Settings added after studies existed: left out of a run's identity at their defaults.
LATER_SETTINGS = ("vet_uncertainty", "vet_policy", "disturbance_replan", "settle_start", "goal_margin_share")


def settings_inputs(settings: ControllerSettings) -> dict[str, Any]:
    """The settings as a run's identity sees them (see LATER_SETTINGS)."""
    return _identity(settings, LATER_SETTINGS)


def _condition(name: str, spec: Any, model: ArmParams) -> dict:
    where = f"conditions.{name}"
    spec = spec or {}
    if not isinstance(spec, dict) or set(spec) - set(CONDITION_KEYS):
        raise ConfigError(where, f"keys must be among {', '.join(CONDITION_KEYS)}, got {spec!r}")
    out: dict[str, Any] = {"param": {}, "sensors": {}, "controller_knows_sensors": True, "delay": 0.0,
                           "torque_noise": 0.0, "effects": {}, "controller_knows_effects": False}
    param = spec.get("param", {})
    if not isinstance(param, dict) or set(param) - set(ARM_KEYS):
        raise ConfigError(f"{where}.param", f"must map parameters among {', '.join(ARM_KEYS)} to factors")
    for k, f in param.items():
        out["param"][k] = _number(f, f"{where}.param.{k}", 0.0, 100.0, lo_open=True)
    try:
        model.replace(**{k: getattr(model, k) * f for k, f in out["param"].items()})
    except ConfigError as exc:
        raise ConfigError(f"{where}.param", f"the perturbed arm is not physical: {exc}") from None
    sensors = spec.get("sensors", {})
    if not isinstance(sensors, dict) or set(sensors) - set(SENSOR_KEYS):
        raise ConfigError(f"{where}.sensors", f"keys must be among {', '.join(SENSOR_KEYS)}")
    try:
        SensorModel(**_sensor_fields(sensors))
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where}.sensors", str(exc)) from None
    out["sensors"] = sensors
    knows = spec.get("controller_knows_sensors", True)
    if not isinstance(knows, bool):
        raise ConfigError(f"{where}.controller_knows_sensors", f"must be true or false, got {knows!r}")
    out["controller_knows_sensors"] = knows
    effects = spec.get("effects", {})
    if not isinstance(effects, dict) or set(effects) - set(EFFECT_KEYS):
        raise ConfigError(f"{where}.effects", f"must map effects among {', '.join(EFFECT_KEYS)} to values")
    out["effects"] = dict(effects)
    try:
        with_effects(model, out["effects"])
    except (ConfigError, TypeError, ValueError) as exc:
        raise ConfigError(f"{where}.effects", f"not a physical arm: {exc}") from None
    knows_fx = spec.get("controller_knows_effects", False)
    if not isinstance(knows_fx, bool):
        raise ConfigError(f"{where}.controller_knows_effects", f"must be true or false, got {knows_fx!r}")
    out["controller_knows_effects"] = knows_fx
    out["delay"] = _number(spec.get("delay", 0.0), f"{where}.delay", 0.0, 1.0)
    out["lag"] = _number(spec.get("lag", 0.0), f"{where}.lag", 0.0, 1.0)
    out["torque_noise"] = _number(spec.get("torque_noise", 0.0), f"{where}.torque_noise", 0.0, 100.0)
    return out


def _goals(spec: Any) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in ("random", "list"):
        raise ConfigError("goals", "must be {random: {count: N, seed: S}} or {list: [[q1s, q2s, q1g, q2g], ...]}")
    if "random" in spec:
        r = spec["random"]
        count, seed = _need(r, "count", "goals.random", int), _need(r, "seed", "goals.random", int)
        if not 1 <= count <= MAX_RUNS:
            raise ConfigError("goals.random.count", f"must be in [1, {MAX_RUNS}], got {count}")
        if not 0 <= seed < 2**63:
            raise ConfigError("goals.random.seed", f"must be in [0, 2^63), got {seed}")
        rng = np.random.default_rng(seed)
        return [random_pair(rng) for _ in range(count)]
    rows = spec["list"]
    if not isinstance(rows, list) or not rows:
        raise ConfigError("goals.list", "must be a non-empty list of [q1s, q2s, q1g, q2g]")
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != 4:
            raise ConfigError(f"goals.list[{i}]", f"must be [q1s, q2s, q1g, q2g] (rad), got {row!r}")
        v = [_number(x, f"goals.list[{i}]", -100.0, 100.0) for x in row]
        out.append(((v[0], v[1]), (v[2], v[3])))
    return out


MAX_RUNS = 100_000  # runs in one study: at ~0.1 s each, a day on 2 cores; its expansion stays within ~100 MB


def run_id(inputs: dict) -> str:
    """SHA-256 of the inputs, written as canonical JSON (sorted keys, floats as repr)."""
    return hashlib.sha256(json.dumps(inputs, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def load_study(path: str) -> Study:
    """Read and check a study file; every run expanded with its identity. ConfigError names the field."""
    text = yaml_text.read_text(path, "study")
    doc = yaml_text.parse(text, repr(path), "study")
    s = _need(doc, "study", path)
    known = {"name", "rate", "plan", "success", "strategies", "conditions", "goals"}
    if set(s) - known:
        raise ConfigError("study", f"unknown keys {sorted(set(s) - known)}; known: {sorted(known)}")
    name = s.get("name", os.path.splitext(os.path.basename(path))[0])
    if not isinstance(name, str) or not name:
        raise ConfigError("name", f"must be a non-empty string, got {name!r}")
    rate = _number(s.get("rate", 250.0), "rate", 1.0, 100_000.0)
    plan = s.get("plan", False)
    if not isinstance(plan, bool):
        raise ConfigError("plan", f"must be true or false, got {plan!r}")
    success = s.get("success", {}) or {}
    if not isinstance(success, dict) or set(success) - {"final_tolerance", "strict_tolerance"}:
        raise ConfigError("success", "keys: final_tolerance, strict_tolerance (rad)")
    final_tol = _number(success.get("final_tolerance", 1e-2), "success.final_tolerance", 0.0, 10.0, True)
    strict_tol = _number(success.get("strict_tolerance", 1e-3), "success.strict_tolerance", 0.0, 10.0, True)
    strategies = _need(s, "strategies", "study")
    conditions = _need(s, "conditions", "study")
    if not strategies or not conditions:
        raise ConfigError("study", "needs at least one strategy and one condition")
    folder = os.path.dirname(os.path.abspath(path))
    goals = _goals(s.get("goals"))
    if len(strategies) * len(conditions) * len(goals) > MAX_RUNS:
        raise ConfigError("study", f"{len(strategies)} strategies x {len(conditions)} conditions x {len(goals)} goals "
                                   f"is more than {MAX_RUNS} runs: split it into several studies")
    study = Study(name, [], text)
    for sname, sspec in strategies.items():
        settings, model = _strategy(str(sname), sspec, folder)
        for cname, cspec in conditions.items():
            c = _condition(str(cname), cspec, model)
            plant = with_effects(model.replace(**{k: getattr(model, k) * f for k, f in c["param"].items()}),
                                 c["effects"])
            belief = with_effects(model, c["effects"]) if c["controller_knows_effects"] else model
            sensors = SensorModel(**_sensor_fields(c["sensors"]))
            run_settings = settings
            if c["sensors"] and c["controller_knows_sensors"]:
                run_settings = replace(settings, encoder_counts=sensors.encoder_counts,
                                       position_noise=sensors.position_noise, velocity_source=sensors.velocity_source)
            for k, (start, goal) in enumerate(goals):
                inputs = {"settings": settings_inputs(run_settings), "model": arm_inputs(belief),
                          "plant": arm_inputs(plant),
                          "sensors": asdict(sensors), "delay": c["delay"], "torque_noise": c["torque_noise"],
                          "start": list(start), "goal": list(goal), "rate": rate, "plan": plan,
                          "final_tolerance": final_tol, "strict_tolerance": strict_tol}
                if c["lag"]:  # only when set, so that the runs of older studies keep their identities
                    inputs["lag"] = c["lag"]
                study.runs.append(Run(run_id(inputs), name, str(sname), str(cname), k, run_settings, belief, plant,
                                      start, goal, rate, plan, sensors, c["delay"], c["torque_noise"], final_tol,
                                      strict_tol, c["lag"]))
    return study


def execute_batch(runs: list[Run]) -> list[dict[str, Any]]:
    """:func:`execute` on each run, in order: one task for several short runs (the study tool's unit of work)."""
    return [execute(r) for r in runs]


def execute(run: Run) -> dict[str, Any]:
    """Run one move; its result row (see study_db.COLUMNS). Judged by the plant's true final state."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(run.seed)
    waypoints: tuple[float, ...] = ()
    gains: tuple[float, ...] = ()
    via: float | None = None
    coast = None
    outcome: tuple[str, str, str] | None = None
    again = None
    if run.plan:
        from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal, replanner

        # Planning is judged by its result, not by the wall clock: a budget would make rows depend on load.
        request = PlanRequest(run.start, run.model, run.settings, run.rate_hz, budget=math.inf)
        again = replanner(run.goal, request)  # used only under disturbance_replan (the controller's one gate)
        try:
            p = plan_joint_goal(run.goal, request)
            waypoints, gains, via, coast = p.waypoints, p.gains, p.via, p.coast
        except GoalRefused as exc:
            outcome = ("refused", "refused", str(exc))
    row: dict[str, Any] = {"run_id": run.run_id, "study": run.study, "strategy": run.strategy,
                           "condition": run.condition, "goal_index": run.goal_index,
                           "start_q1": run.start[0], "start_q2": run.start[1], "goal_q1": run.goal[0],
                           "goal_q2": run.goal[1], "seed": str(run.seed)}
    if outcome is None:
        plant = make_arm(run.plant, run.start, lag=run.lag, max_substep=min(1.0 / run.rate_hz, 4e-3))
        sensor = None if run.sensors.ideal else Sensor(run.sensors, rng)
        actuate = None
        if run.torque_noise > 0.0:
            sd = run.torque_noise

            def actuate(_t, tau):
                return tau + float(rng.normal(0.0, sd))
        o = rollout(plant, TwoStageController(run.model, run.settings), run.goal, run.rate_hz, actuate=actuate,
                    record=False, delay=run.delay, sensor=sensor, waypoints=waypoints, leg_gains=gains,
                    replan=again, via=via, coast=coast).outcome
        x = plant.x
        err = final_error(run.model, run.settings, run.goal, x[0], x[1])  # as the move counts it, on the truth
        e1, e2 = abs(err[0]), abs(err[1])
        # Judged by the truth: the plant's final state, and link 2 never broke away while held (the plant's count).
        ok = not truth_reason(o, x, run.goal, run.model, run.settings, tolerance=run.final_tolerance)
        row.update(outcome=o.outcome, fault_kind=o.fault_kind.value if o.fault_kind else None, reason=o.reason,
                   error_q1=e1, error_q2=e2, success=int(ok),
                   strict_success=int(ok and max(e1, e2) <= run.strict_tolerance),
                   move_time=o.maneuver_time, link2_slipped=int(o.link2_slipped),
                   plant_link2_slipped=None if o.plant_link2_slipped is None else int(o.plant_link2_slipped),
                   recoveries=o.recoveries, legs=max(1, len(o.legs)),
                   stage_times=json.dumps([[s.name, s.t_start, s.t_end] for s in o.stages]))
    else:
        row.update(outcome=outcome[0], fault_kind=outcome[1], reason=outcome[2], error_q1=None, error_q2=None,
                   success=0, strict_success=0, move_time=None, link2_slipped=0, plant_link2_slipped=None,
                   recoveries=0, legs=0, stage_times="[]")
    row["wall_time"] = time.perf_counter() - t0
    return row
