"""The nodes' configurations, built from the parameter table: a validated PlantConfig or
ControllerConfig from parameter values (missing ones take their defaults), with the cross-field rules.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from underact2r_ros.config.table import CONTROLLER_NODE, CONTROLLER_SPECS, PLANT_NODE, PLANT_SPECS, check_values
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.sensors import SensorModel
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.settings import ExcitationSettings, FitSettings


@dataclass(frozen=True)
class PlantConfig:
    """Validated settings of the simulated plant (rates in Hz, times in s, torque in N·m)."""

    arm: ArmParams = field(default_factory=ArmParams)
    joint_names: tuple[str, str] = ("joint1", "joint2")
    initial_positions: tuple[float, float] = (math.pi / 5, math.pi / 4)
    physics_rate: float = 1000.0
    publish_rate: float = 250.0
    step_mode: str = "realtime"
    publish_clock: bool = False
    effort_limit: float = 10.0
    command_timeout: float = 0.5
    drive_delay: float = 0.0
    drive_lag: float = 0.0
    max_substep: float = 5e-4
    frame_id: str = "base_link"
    nice: int = -10
    sensors: SensorModel = field(default_factory=SensorModel)
    sample_jitter: float = 0.0
    sensor_seed: int = 0
    # (m1 r1 I1 m2 r2 I2: kg, m, kg m^2) with inertia_source physical, for the URDF's inertials; else None.
    physical: tuple[float, float, float, float, float, float] | None = None

    @property
    def physics_per_publish(self) -> int:
        return round(self.physics_rate / self.publish_rate)


@dataclass(frozen=True)
class ControllerConfig:
    """Validated settings of the controller node: its model of the arm and its tuning."""

    arm: ArmParams = field(default_factory=ArmParams)
    settings: ControllerSettings = field(default_factory=ControllerSettings)
    joint_names: tuple[str, str] = ("joint1", "joint2")
    goal_tolerance: float = 0.01
    state_timeout: float = 0.5
    effort_tolerance: float = 0.01
    jump_tolerance: float = 0.05
    expected_rate: float = 250.0
    frame_id: str = "base_link"
    nice: int = -10
    plan_max_legs: int = 24
    plan_poses: int = 100
    plan_rollouts: int = 300
    plan_budget: float = 30.0
    excitation: ExcitationSettings = field(default_factory=ExcitationSettings)
    fit: FitSettings = field(default_factory=FitSettings)
    identify_adopt: bool = False
    identify_output: str = ""


# ControllerConfig.excitation / .fit fields and the parameters they come from.
IDENTIFY_FIELDS = {"duration": "identify_duration", "segments": "identify_segments", "dwell": "identify_dwell",
                   "speed_limit": "identify_speed_limit", "seed": "identify_seed", "cutoff": "identify_cutoff",
                   "dither": "identify_dither", "rest_wait": "identify_rest_wait",
                   "excitations": "identify_excitations"}


def _check_defaults_against_the_table() -> None:
    """Every dataclass default that has a parameter must equal the table's: defaults cannot drift.

    Runs at import, so a drift fails every test (and every tool) at once.
    """
    table = {**{s.name: s.default for s in PLANT_SPECS}, **{s.name: s.default for s in CONTROLLER_SPECS}}
    plant = {s.name: s.default for s in PLANT_SPECS}
    ctrl = {s.name: s.default for s in CONTROLLER_SPECS}
    ident = {f: ctrl[p] for f, p in IDENTIFY_FIELDS.items()}
    for cls, specs in ((ArmParams, table), (ControllerSettings, ctrl), (PlantConfig, plant),
                       (ControllerConfig, ctrl), (ExcitationSettings, ident), (FitSettings, ident)):
        for f in dataclasses.fields(cls):
            if f.name not in specs or f.default is dataclasses.MISSING:
                continue
            want = specs[f.name]
            got = list(f.default) if isinstance(f.default, tuple) else f.default
            if got != want:
                raise AssertionError(f"default of {cls.__name__}.{f.name} is {f.default!r}, the parameter table "
                                     f"says {want!r}: change the table (params.py) and the dataclass together")


_check_defaults_against_the_table()


ARM_EFFECTS = ("Fs1", "Fs2", "stribeck_velocity", "g1", "g2", "gravity_phase", "ripple_amplitude", "ripple_periods",
               "ripple_phase")


def _arm(v: dict[str, Any]) -> ArmParams:
    friction = {k: v[k] for k in ("F1", "F2", "b1", "b2", *ARM_EFFECTS)}
    if v["inertia_source"] == "physical":
        for k in ("m2", "r2"):
            if v[k] <= 0.0:
                raise ConfigError(k, f"must be > 0 when inertia_source is 'physical', got {v[k]!r}")
        arm = ArmParams.from_physical(v["m1"], v["m2"], v["l1"], v["r1"], v["r2"], v["I1"], v["I2"], v["l2"],
                                      **friction)
    else:
        arm = ArmParams(c1=v["c1"], c2=v["c2"], c3=v["c3"], l1=v["l1"], l2=v["l2"], **friction)
    if v["tilt"] == 0.0:
        return arm
    if v["g1"] or v["g2"]:
        raise ConfigError("tilt", "give either tilt (with mass_moments) or g1 and g2, not both")
    moments = tuple(v["mass_moments"])
    if moments == (0.0, 0.0) and v["inertia_source"] == "physical":
        moments = (v["m1"] * v["r1"] + v["m2"] * v["l1"], v["m2"] * v["r2"])
    if moments == (0.0, 0.0):
        raise ConfigError("mass_moments", "must be given with tilt ([m1 r1 + m2 l1, m2 r2], kg m), or set "
                                          "inertia_source physical with the masses and lengths")
    return arm.with_tilt(v["tilt"], v["gravity_phase"], moments[0], moments[1])


def plant_config(values: dict[str, Any] | None = None) -> PlantConfig:
    """Validate the plant node's parameters (missing ones take their defaults)."""
    v = check_values(PLANT_NODE, values or {})
    # The plant's one cross-field rule (the arm's own, c1 c2 > c3^2, is ArmParams').
    ratio = v["physics_rate"] / v["publish_rate"]
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
        raise ConfigError("publish_rate", f"physics_rate ({v['physics_rate']}) must be a whole multiple of "
                                          f"publish_rate ({v['publish_rate']})")
    return PlantConfig(
        arm=_arm(v),
        joint_names=tuple(v["joint_names"]),
        initial_positions=tuple(v["initial_positions"]),
        physics_rate=v["physics_rate"],
        publish_rate=v["publish_rate"],
        step_mode=v["step_mode"],
        publish_clock=v["publish_clock"],
        effort_limit=v["effort_limit"],
        command_timeout=v["command_timeout"],
        drive_delay=v["drive_delay"],
        drive_lag=v["drive_lag"],
        max_substep=v["max_substep"],
        frame_id=v["frame_id"],
        nice=v["nice"],
        sensors=_sensors(v, 1.0 / v["publish_rate"]),
        sample_jitter=v["sample_jitter"],
        sensor_seed=v["sensor_seed"],
        physical=(tuple(float(v[k]) for k in ("m1", "r1", "I1", "m2", "r2", "I2"))  # type: ignore[arg-type]
                  if v["inertia_source"] == "physical" else None),
    )


def _sensors(v: dict[str, Any], period: float) -> SensorModel:
    sm = SensorModel(tuple(v["encoder_counts"]), tuple(v["position_noise"]), v["velocity_source"], v["sample_jitter"])
    sm.check_period(period, "publish period")
    return sm


def controller_config(values: dict[str, Any] | None = None) -> ControllerConfig:
    """Validate the controller node's parameters (missing ones take their defaults)."""
    v = check_values(CONTROLLER_NODE, values or {})
    arm = _arm(v)
    names = {f.name for f in ControllerSettings.__dataclass_fields__.values()}
    fields: dict[str, Any] = {k: tuple(v[k]) if isinstance(v[k], list) else v[k] for k in names}
    settings = ControllerSettings(**fields)
    # The controller's cross-field rules (its belief must be an arm the method fits, margin < F2, ...)
    # live with the settings, so the Python API and the params files run the same checks.
    settings.validate(arm)
    try:
        excitation = ExcitationSettings(duration=v["identify_duration"], segments=v["identify_segments"],
                                        dwell=v["identify_dwell"], speed_limit=v["identify_speed_limit"],
                                        effort_limit=v["effort_limit"], seed=v["identify_seed"],
                                        dither=v["identify_dither"], rest_wait=v["identify_rest_wait"],
                                        excitations=v["identify_excitations"])
    except ConfigError as exc:
        name = IDENTIFY_FIELDS.get(exc.field, exc.field)
        raise ConfigError(name, str(exc).split(": ", 1)[1]) from None
    nyquist = 0.5 * v["expected_rate"]
    if v["identify_cutoff"] >= 0.8 * nyquist:
        raise ConfigError("identify_cutoff", f"must be below 0.8 x Nyquist of expected_rate ({0.8 * nyquist:g} Hz), "
                                             f"got {v['identify_cutoff']!r}")
    return ControllerConfig(
        arm=arm,
        settings=settings,
        joint_names=tuple(v["joint_names"]),
        goal_tolerance=v["goal_tolerance"],
        state_timeout=v["state_timeout"],
        effort_tolerance=v["effort_tolerance"],
        jump_tolerance=v["jump_tolerance"],
        expected_rate=v["expected_rate"],
        frame_id=v["frame_id"],
        nice=v["nice"],
        plan_max_legs=v["plan_max_legs"],
        plan_poses=v["plan_poses"],
        plan_rollouts=v["plan_rollouts"],
        plan_budget=v["plan_budget"],
        excitation=excitation,
        # The breakaways of the excitation are dated to the encoder count the controller believes in.
        fit=FitSettings(cutoff=v["identify_cutoff"], resolution=settings.sensors().resolution(0)),
        identify_adopt=v["identify_adopt"],
        identify_output=v["identify_output"],
    )
