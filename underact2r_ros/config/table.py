"""The parameter table: one definition, one validation, for the YAML file, the nodes and the CLI.

Every parameter is a :class:`ParamSpec` (name, type, default, range,
description, read_only). The nodes declare ROS parameters from the same specs,
so the YAML, the descriptors and the checks cannot drift apart. Validation
raises :class:`~underact2r_ros.errors.ConfigError` naming the parameter and the
allowed range.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

from underact2r_ros.control import laws, profiles
from underact2r_ros.control.estimation import ESTIMATORS
from underact2r_ros.control.settings import VET_POLICIES
from underact2r_ros.control.strategies import FEEDFORWARDS, TRACKINGS
from underact2r_ros.core.sensors import VELOCITY_SOURCES
from underact2r_ros.errors import ConfigError

PLANT_NODE = "underact2r_plant"
CONTROLLER_NODE = "underact2r_controller"
STEP_MODES = ("realtime", "lockstep")
# Largest effort_limit (N m): far above any drive this method suits, far below where the dynamics overflow.
MAX_EFFORT = 1000.0


@dataclass(frozen=True)
class ParamSpec:
    """One parameter. type is double | int | bool | string | double_array | string_array.

    lo/hi bound numbers (inclusive unless lo_open/hi_open); choices bound strings;
    length fixes an array's length.
    """

    name: str
    type: str  # double | int | bool | string | double_array | int_array | string_array
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    length: int | None = None
    read_only: bool = False
    unique: bool = False
    max_len: int = 256  # longest string (or string element): a frame_id is published in every message

    def range_text(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.lo is None and self.hi is None:
            return ""
        lo = "-inf" if self.lo is None else repr(self.lo)
        hi = "inf" if self.hi is None else repr(self.hi)
        return f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}"

    def check(self, value: Any) -> Any:
        """Return the value if it has the right type and range; else raise ConfigError."""
        n, t = self.name, self.type
        if t == "double":
            if isinstance(value, bool) or not isinstance(value, float):
                hint = f" (write {value}.0)" if isinstance(value, int) and not isinstance(value, bool) else ""
                raise ConfigError(n, f"must be a float{hint}, got {value!r}")
            self._check_number(value)
        elif t == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(n, f"must be an integer, got {value!r}")
            self._check_number(value)
        elif t == "bool":
            if not isinstance(value, bool):
                raise ConfigError(n, f"must be true or false, got {value!r}")
        elif t == "string":
            if not isinstance(value, str):
                raise ConfigError(n, f"must be a string, got {value!r}")
            if len(value) > self.max_len:
                raise ConfigError(n, f"must be at most {self.max_len} characters, got {len(value)}")
            if self.choices and value not in self.choices:
                raise ConfigError(n, f"must be {self.range_text()}, got {value!r}")
        elif t in ("double_array", "int_array", "string_array"):
            if not isinstance(value, (list, tuple)):
                raise ConfigError(n, f"must be a list, got {value!r}")
            if self.length is not None and len(value) != self.length:
                raise ConfigError(n, f"must have exactly {self.length} elements, got {len(value)}")
            for v in value:
                if t == "double_array" and (isinstance(v, bool) or not isinstance(v, float) or not math.isfinite(v)):
                    raise ConfigError(n, f"elements must be finite floats (write 1.0, not 1), got {v!r}")
                if t == "int_array":
                    if isinstance(v, bool) or not isinstance(v, int):
                        raise ConfigError(n, f"elements must be integers, got {v!r}")
                    self._check_number(v)
                if t == "string_array" and isinstance(v, str) and len(v) > self.max_len:
                    raise ConfigError(n, f"elements must be at most {self.max_len} characters, got {len(v)}")
                if t == "string_array" and (not isinstance(v, str) or not v):
                    raise ConfigError(n, f"elements must be non-empty strings, got {v!r}")
            if self.unique and len(set(value)) != len(value):
                raise ConfigError(n, f"elements must be unique, got {list(value)!r}")
            value = list(value)
        else:  # pragma: no cover - a bug in the tables below
            raise AssertionError(t)
        return value

    def _check_number(self, v: float) -> None:
        if not math.isfinite(v):
            raise ConfigError(self.name, f"must be finite, got {v!r}")
        bad = (
            (self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)))
            or (self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)))
        )
        if bad:
            raise ConfigError(self.name, f"must be in {self.range_text()}, got {v!r}")


def _arm_specs(role: str) -> list[ParamSpec]:
    d = f"({role})"
    pos: dict[str, Any] = dict(lo=0.0, lo_open=True)
    nonneg: dict[str, Any] = dict(lo=0.0)
    return [
        ParamSpec("inertia_source", "string", "constants",
                  f"{d} 'constants': use c1 c2 c3; 'physical': compute them from m1 m2 r1 r2 I1 I2 and l1",
                  choices=("constants", "physical"), read_only=True),
        # The paper's arm (Section 3): the one place these numbers are written.
        ParamSpec("c1", "double", 0.725, f"{d} c1 = m1 r1^2 + m2 l1^2 + I1, kg m^2", **pos, read_only=True),
        ParamSpec("c2", "double", 0.3179, f"{d} c2 = m2 r2^2 + I2, kg m^2; c1*c2 > c3^2 (M positive definite)"
                  + ("" if role == "true plant" else "; the method needs c2 > c3"), **pos, read_only=True),
        ParamSpec("c3", "double", 0.3147, f"{d} c3 = m2 l1 r2, kg m^2", **pos, read_only=True),
        ParamSpec("m1", "double", 0.0, f"{d} mass of link 1, kg (inertia_source physical)", **nonneg, read_only=True),
        ParamSpec("m2", "double", 0.0, f"{d} mass of link 2, kg (inertia_source physical)", **nonneg, read_only=True),
        ParamSpec("r1", "double", 0.0, f"{d} joint 1 to centre of mass of link 1, m", **nonneg, read_only=True),
        ParamSpec("r2", "double", 0.0, f"{d} joint 2 to centre of mass of link 2, m", **nonneg, read_only=True),
        ParamSpec("I1", "double", 0.0, f"{d} inertia of link 1 about its centre of mass, kg m^2", **nonneg,
                  read_only=True),
        ParamSpec("I2", "double", 0.0, f"{d} inertia of link 2 about its centre of mass, kg m^2", **nonneg,
                  read_only=True),
        ParamSpec("F1", "double", 0.26, f"{d} Coulomb/static friction of joint 1, N m", **nonneg, read_only=True),
        ParamSpec("F2", "double", 0.116, f"{d} Coulomb/static friction of joint 2, N m", **pos, read_only=True),
        ParamSpec("b1", "double", 0.6236, f"{d} viscous friction of joint 1, N m s/rad", **nonneg, read_only=True),
        ParamSpec("b2", "double", 0.1223, f"{d} viscous friction of joint 2, N m s/rad", **nonneg, read_only=True),
        ParamSpec("l1", "double", 0.3, f"{d} length of link 1, m", **pos, read_only=True),
        ParamSpec("l2", "double", 0.3, f"{d} length of link 2 (to the end effector), m", **pos, read_only=True),
        # Real-arm effects (core/model.py), every one off by default.
        ParamSpec("Fs1", "double", 0.0, f"{d} static (breakaway) friction of joint 1, N m; >= F1, 0 = equal to F1",
                  lo=0.0, hi=100.0, read_only=True),
        ParamSpec("Fs2", "double", 0.0, f"{d} static (breakaway) friction of joint 2, N m; >= F2, 0 = equal to F2",
                  lo=0.0, hi=100.0, read_only=True),
        ParamSpec("stribeck_velocity", "double", 0.01, f"{d} Stribeck velocity of the friction's fall from Fs to F, "
                  "rad/s", lo=0.0, hi=10.0, lo_open=True, read_only=True),
        ParamSpec("g1", "double", 0.0, f"{d} gravity of a tilted base on joint 1, N m: (m1 r1 + m2 l1) g sin(tilt); "
                  "or give tilt", lo=0.0, hi=100.0, read_only=True),
        ParamSpec("g2", "double", 0.0, f"{d} gravity of a tilted base on link 2, N m: m2 r2 g sin(tilt); or give tilt",
                  lo=0.0, hi=100.0, read_only=True),
        ParamSpec("gravity_phase", "double", 0.0, f"{d} downhill direction of the tilted base in the arm's plane, "
                  "rad (from the base x axis)", lo=-math.pi, hi=math.pi, read_only=True),
        ParamSpec("tilt", "double", 0.0, f"{d} tilt of the base, rad: sets g1 and g2 from mass_moments (leave g1, g2 "
                  "at 0)", lo=0.0, hi=0.5 * math.pi, hi_open=True, read_only=True),
        ParamSpec("mass_moments", "double_array", [0.0, 0.0], f"{d} with tilt: [m1 r1 + m2 l1, m2 r2], kg m (from "
                  "m1 m2 r1 r2 l1 when inertia_source is physical and these are 0)", lo=0.0, length=2,
                  read_only=True),
        ParamSpec("ripple_amplitude", "double", 0.0, f"{d} torque ripple / cogging on joint 1, N m: "
                  "A sin(n q1 + phase)", lo=0.0, hi=100.0, read_only=True),
        ParamSpec("ripple_periods", "int", 12, f"{d} ripple periods per turn of joint 1", lo=1, hi=1000,
                  read_only=True),
        ParamSpec("ripple_phase", "double", 0.0, f"{d} ripple phase, rad", lo=-math.pi, hi=math.pi, read_only=True),
    ]


def _sensor_specs(role: str) -> list[ParamSpec]:
    """The sensors (sensors.SensorModel): what the plant simulates, or what the controller believes."""
    return [
        ParamSpec("encoder_counts", "int_array", [0, 0],
                  f"{role}: encoder counts per revolution [joint1, joint2]; 0 = ideal (no quantization)",
                  lo=0, hi=2 ** 40, length=2, read_only=True),
        ParamSpec("position_noise", "double_array", [0.0, 0.0],
                  f"{role}: Gaussian noise sigma on the positions [joint1, joint2], rad", lo=0.0, hi=1.0,
                  length=2, read_only=True),
        ParamSpec("velocity_source", "string", "exact",
                  f"{role}: 'exact', 'difference' (backward difference of measured positions) or 'none' "
                  "(JointState without velocity)", choices=VELOCITY_SOURCES, read_only=True),
    ]


def _joint_names() -> ParamSpec:
    return ParamSpec("joint_names", "string_array", ["joint1", "joint2"],
                     "names of the active and the passive joint in JointState", length=2, read_only=True,
                     unique=True)


PLANT_SPECS: tuple[ParamSpec, ...] = tuple(_arm_specs("true plant") + [
    _joint_names(),
    ParamSpec("initial_positions", "double_array", [math.pi / 5, math.pi / 4],
              "start and reset angles [q1, q2], rad", length=2),
    ParamSpec("physics_rate", "double", 1000.0, "physics (zero-order-hold) rate, Hz", lo=1.0, hi=100000.0,
              read_only=True),
    ParamSpec("publish_rate", "double", 250.0,
              "joint-state publish rate, Hz; physics_rate must be a whole multiple of it", lo=1.0, hi=100000.0,
              read_only=True),
    ParamSpec("step_mode", "string", "realtime",
              "'realtime': advance with the wall clock; 'lockstep': advance one publish period per command",
              choices=STEP_MODES, read_only=True),
    ParamSpec("publish_clock", "bool", False, "publish /clock from simulation time", read_only=True),
    # Bounded to a drive's range: a 1e308 limit let a finite command overflow the dynamics.
    ParamSpec("effort_limit", "double", 10.0, "clamp on the applied joint-1 torque, N m", lo=0.0, hi=MAX_EFFORT,
              lo_open=True),
    # 0.5 s outlasts the 100-300 ms stalls of a busy host (a 0.1 s watchdog trips on them: zero torque mid-move).
    ParamSpec("command_timeout", "double", 0.5,
              "apply zero torque when no command arrived for this long, s (sim time); 0 disables", lo=0.0),
    ParamSpec("max_substep", "double", 5e-4, "largest RK4 substep of the plant, s", lo=1e-6, hi=0.01),
    ParamSpec("drive_delay", "double", 0.0, "transport delay of the drive: a command reaches the joint this long "
              "after it arrives, s (any value, not only whole periods)", lo=0.0, hi=1.0, read_only=True),
    ParamSpec("drive_lag", "double", 0.0, "time constant of the drive's first-order torque lag, s (0 = none)",
              lo=0.0, hi=1.0, read_only=True),
    ParamSpec("frame_id", "string", "base_link", "frame of the joint states and the end-effector point",
              read_only=True),
    ParamSpec("nice", "int", -10, "CPU priority the node's process asks for at start (a nice value: lower gets more "
              "of a busy machine, as ros2_control's controller_manager raises its own); needs the permission "
              "(root or CAP_SYS_NICE), else a warning and the priority it has", lo=-20, hi=19, read_only=True),
    *_sensor_specs("simulated sensors"),
    ParamSpec("sample_jitter", "double", 0.0,
              "each state is sampled up to +- this far from its nominal time (uniform), s; < half a publish "
              "period", lo=0.0, read_only=True),
    ParamSpec("sensor_seed", "int", 0, "seed of the simulated sensor noise and jitter", lo=0, hi=2 ** 31 - 1,
              read_only=True),
])

CONTROLLER_SPECS: tuple[ParamSpec, ...] = tuple(_arm_specs("controller's model") + [
    _joint_names(),
    ParamSpec("law", "string", "paper", "Stage-1a law: 'paper' (as printed) or 'bhat_bernstein' (exact)",
              choices=laws.LAWS),
    ParamSpec("a", "double", 1.0 / 3.0, "Bhat-Bernstein exponent", lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    ParamSpec("gain", "double", 1.0, "time-scale gain of the Stage-1a law (settling time / gain)",
              lo=0.0, hi=100.0, lo_open=True),
    ParamSpec("margin", "double", 0.01, "c: friction margin kept below F2 in Stages 1b and 2, N m; < F2", lo=0.0),
    ParamSpec("goal_margin_share", "double", 0.0, "where gravity on link 2 at the goal (tilted belief) leaves less "
              "room than margin below its static friction, the whole move keeps this share of that room as its "
              "margin; 0 = such goals keep margin (and are refused)", lo=0.0, hi=1.0, hi_open=True),
    ParamSpec("deadband", "double", 0.01, "epsilon: Stage-1b dead band on |dq1|, rad/s", lo=0.0),
    ParamSpec("drive_delay", "double", 0.0, "the drive's transport delay as the controller believes it, s: torques are "
              "decided on the state predicted for when they arrive", lo=0.0, hi=0.1),
    ParamSpec("drive_lag", "double", 0.0, "the drive's first-order torque lag as the controller believes it, s: "
              "the predicted state follows the lagged torque", lo=0.0, hi=0.1),
    ParamSpec("disturbance_adapt", "bool", False, "estimate the torque the belief misses (as a tilted base's "
              "gravity) while the joints slide, and take it into the belief"),
    ParamSpec("disturbance_limit", "double", 0.0, "fault when the missed torque exceeds this on link 2 (x F1/F2 on "
              "link 1), N m: 'unmodelled torque ... identify the arm'; with sensors that are not ideal (encoder "
              "counts, noise), checked on link 2's own equation over each Stage-1a slide (slide_check.py); "
              "0 = never", lo=0.0, hi=100.0),
    ParamSpec("disturbance_replan", "bool", False, "with disturbance_adapt, in a planned move: once the belief adopts "
              "a tilt in Stage 1, stop link 1 and plan the rest of the move again on the revised belief"),
    ParamSpec("stop_stiction", "double", 0.0, "inside the dead band: 0 coasts (the paper); a ratio >= 1 brakes to "
              "rest keeping link 2 held while joint 1's friction rises up to this x F1 as it stops", lo=0.0,
              hi=10.0),
    ParamSpec("steady_brake", "bool", False, "the Stage-1b brake decelerates link 1 only as hard as it can down to "
              "rest, so its torque does not fall as link 1 slows: for a drive (lag, delay) the belief does not know"),
    ParamSpec("settle_start", "bool", True, "from a start where gravity on link 2 (a tilted belief) is beyond its "
              "static friction, hold link 1 and let link 2 swing to rest first, then begin the move from that rest"),
    ParamSpec("effort_limit", "double", 10.0, "largest |torque| commanded, N m", lo=0.0, hi=MAX_EFFORT,
              lo_open=True),
    ParamSpec("q2_tolerance", "double", 1e-4, "Stage-1a exit: |q2 - q2d|, rad", lo=0.0, lo_open=True),
    ParamSpec("dq2_tolerance", "double", 1e-3, "Stage-1a exit: |dq2|, rad/s", lo=0.0, lo_open=True),
    ParamSpec("rest_velocity", "double", 1e-4, "|dq1| below which link 1 is at rest, rad/s", lo=0.0),
    ParamSpec("slip_tolerance", "double", 1e-3, "drift of link 2 in Stages 1b/2 that counts as a slip, rad",
              lo=0.0, lo_open=True),
    ParamSpec("slip_velocity", "double", 0.02, "|dq2| in Stages 1b/2 that counts as a slip, rad/s",
              lo=0.0, lo_open=True),
    ParamSpec("final_tolerance", "double", 1e-2, "largest final joint error for success, rad", lo=0.0, lo_open=True),
    ParamSpec("goal_tolerance", "double", 0.01,
              "default end-effector tolerance of /move_to_point when the request gives 0, m", lo=0.0, lo_open=True),
    ParamSpec("stage1a_timeout", "double", 30.0, "Stage-1a time limit, s", lo=0.0, lo_open=True),
    ParamSpec("stage1b_timeout", "double", 10.0, "Stage-1b time limit, s (see stop_grace)", lo=0.0, lo_open=True),
    ParamSpec("stop_grace", "double", 2.0, "once stage1b_timeout is spent, a brake to rest still slowing steadily "
              "goes on while it would rest within this many times it; 1 = a fixed limit", lo=1.0, hi=10.0),
    ParamSpec("settle_timeout", "double", 2.0, "wait for rest after the Stage-2 profile ends, s", lo=0.0),
    ParamSpec("wrap_joint1", "bool", True, "move link 1 the shortest way round (Stage-2 distance wrapped)"),
    ParamSpec("max_recoveries", "int", 0, "slips after which Stage 1 is re-entered before FAULT", lo=0, hi=100),
    ParamSpec("max_releases", "int", 0, "times a move may let link 2 go on purpose where the Stage-1b brake turns "
              "infeasible or will not stop link 1 in time (link 1 stopped, the leg placed again) before FAULT; plans "
              "never count on it", lo=0, hi=100),
    ParamSpec("recovery_factor", "double", 0.8, "after a slip the controller believes F2 = factor * (F2 - margin)",
              lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    ParamSpec("stage2_profile", "string", "paper",
              "'paper' (constant acceleration) or 'time_optimal' (coupling at the bound throughout)",
              choices=profiles.PROFILES),
    ParamSpec("feedforward", "string", "zoh",
              "'zoh' (torque sampled at the period start) or 'sampled_exact' (exact mean over the period)",
              choices=FEEDFORWARDS),
    ParamSpec("stage2_tracking", "string", "open_loop",
              "'open_loop' (the paper) or 'feedback' (PID on the Stage-2 reference within the coupling bound)",
              choices=TRACKINGS),
    ParamSpec("tracking_bandwidth", "double", 3.0, "Stage-2 feedback natural frequency, rad/s",
              lo=0.0, hi=100.0, lo_open=True),
    ParamSpec("tracking_reserve", "double", 0.0,
              "with feedback, fraction of the coupling bound the Stage-2 profile leaves for corrections",
              lo=0.0, hi=0.9),
    ParamSpec("settle_tolerance", "double", 1e-4, "with feedback, |q1 - q1d| at which link 1 may stop, rad",
              lo=0.0, lo_open=True),
    ParamSpec("state_timeout", "double", 0.5, "FAULT with zero torque when no joint state arrives for this long, s; "
              "0 disables", lo=0.0),
    ParamSpec("effort_tolerance", "double", 0.01,
              "FAULT when the joint-1 effort the arm reports stays this far from every recent command, N m; "
              "0 disables (for drives that report no or a measured effort)", lo=0.0),
    ParamSpec("jump_tolerance", "double", 0.05,
              "FAULT when a joint moves this much more than its reported velocity explains between states, rad",
              lo=0.0, lo_open=True),
    ParamSpec("expected_rate", "double", 250.0, "rate of incoming joint states, Hz, used by the move rollout",
              lo=1.0, hi=100000.0),
    ParamSpec("frame_id", "string", "base_link", "frame of goals and plans", read_only=True),
    ParamSpec("nice", "int", -10, "CPU priority the node's process asks for at start (a nice value: lower gets more "
              "of a busy machine, as ros2_control's controller_manager raises its own); needs the permission "
              "(root or CAP_SYS_NICE), else a warning and the priority it has", lo=-20, hi=19, read_only=True),
    ParamSpec("sampled_law", "bool", False,
              "Stage-1a law designed for the sample period (no chatter near the target); false = as printed"),
    *_sensor_specs("the sensors as the controller believes them"),
    ParamSpec("estimator", "string", "auto",
              "state estimator: 'auto' (none for ideal sensors, else model), 'none', 'model' (Kalman filter "
              "around the stick-slip model) or 'lsq' (windowed least squares)", choices=ESTIMATORS,
              read_only=True),
    ParamSpec("estimator_accel_noise", "double", 2.0,
              "model estimator: acceleration uncertainty of the model, rad/s^2", lo=0.0, lo_open=True,
              read_only=True),
    ParamSpec("plan_max_legs", "int", 24,
              "most legs of a planned move (planner.py): waypoints for the elbow, then the two-stage move; "
              "1 = the single maneuver only (the paper's method)", lo=1, hi=64),
    ParamSpec("plan_poses", "int", 100, "most poses of the path a move service returns (the predicted end-effector "
              "path, thinned; the last pose is always included)", lo=2, hi=100000),
    ParamSpec("vet_uncertainty", "double", 0.0, "robust vetting: a plan is kept only if it also succeeds on arms with "
              "each parameter this fraction off the belief, the drive delay one period off and its lag doubled "
              "(planning/robust.py); 0 = vetted on the belief only", lo=0.0, hi=0.5),
    ParamSpec("vet_policy", "string", "require", "a goal no plan holds on every perturbed arm: 'require' refuses it "
              "(naming the arm that broke the plan), 'prefer' keeps the plan that succeeds on the belief, marked "
              "fragile", choices=VET_POLICIES),
    ParamSpec("plan_rollouts", "int", 300, "most rollouts a goal's planning may use (each predicted leg or plan "
              "is one): a deterministic budget, the same plan or refusal under any load", lo=1, hi=100000),
    ParamSpec("plan_budget", "double", 30.0, "outer wall-time limit of a goal's planning, s (a safety limit "
              "only: plan_rollouts is the budget; a refusal that hits this limit says so)", lo=0.0, hi=600.0),
    # Identification (~/identify and the identify command): the excitation and the fit.
    ParamSpec("identify_duration", "double", 50.0, "length of the identification excitation, s", lo=1.0,
              hi=3600.0),
    ParamSpec("identify_excitations", "int", 1, "excitations run back to back, each identify_duration long with "
              "its own phases, and fitted together: more breakaways and more dither for the static levels and the "
              "drive's split through coarse encoders", lo=1, hi=20),
    ParamSpec("identify_segments", "int", 8, "segments of the excitation (each starts at rest)", lo=1, hi=1000),
    ParamSpec("identify_dwell", "double", 1.5, "zero-torque rest at the start of each segment, s; shorter than "
              "a segment", lo=0.0, hi=60.0),
    ParamSpec("identify_rest_wait", "double", 2.0, "longest a dwell waits, beyond identify_dwell, for both joints "
              "to come to rest, s (0 = never): a segment that starts at rest dates a breakaway; the waits shorten "
              "the experiment's last segment", lo=0.0, hi=60.0),
    ParamSpec("identify_speed_limit", "double", 4.0,
              "largest joint speed of the excitation, rad/s (beyond it: zero torque and FAULT)", lo=0.05, hi=100.0),
    ParamSpec("identify_seed", "int", 0, "seed of the excitation's multisine phases", lo=0, hi=2 ** 31 - 1),
    ParamSpec("identify_dither", "double", 5.0, "peak of the 8-34 Hz torque added in mid-segment, N m, which tells "
              "the drive's delay from its lag (0 = none: then only their sum is found)", lo=0.0, hi=1e6),
    ParamSpec("identify_cutoff", "double", 6.0, "low-pass corner of the fit's zero-phase filter, Hz; under 0.8 "
              "x Nyquist of the state rate", lo=0.0, hi=10000.0, lo_open=True),
    ParamSpec("identify_adopt", "bool", False, "after ~/identify, control with the identified arm"),
    ParamSpec("identify_output", "string", "", "after ~/identify, write the identified controller section "
              "to this YAML file ('' = do not write)", max_len=4096),
])

SPECS = {PLANT_NODE: PLANT_SPECS, CONTROLLER_NODE: CONTROLLER_SPECS}


def defaults(node: str) -> dict[str, Any]:
    """Default values of a node's parameters."""
    return {s.name: s.default for s in SPECS[node]}


def suggest(name: str, known: Any) -> str:
    """ ' (did you mean F2?)' for a near miss of a known name, else ''."""
    by_lower = {str(k).lower(): str(k) for k in known}
    close = difflib.get_close_matches(str(name).lower(), sorted(by_lower), n=1, cutoff=0.6)
    return f" (did you mean {by_lower[close[0]]}?)" if close else ""


def check_values(node: str, values: dict[str, Any]) -> dict[str, Any]:
    """Defaults overlaid with values, each checked for type and range. Unknown names are an error."""
    specs = {s.name: s for s in SPECS[node]}
    out = defaults(node)
    for k, v in values.items():
        if k not in specs:
            raise ConfigError(k, f"is not a parameter of {node}{suggest(k, specs)} (known: {', '.join(sorted(specs))})")
        out[k] = specs[k].check(v)
    return out
