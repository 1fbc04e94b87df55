"""Message and parameter translation between ROS 2 and the core (pure functions).

Times: builtin_interfaces/Time <-> float seconds. States: [q1, q2, dq1, dq2] in
rad, rad/s. Torques in N·m.
"""

from __future__ import annotations

import array
import math
import os
import sys
from collections.abc import Iterable, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from underact2r_ros.config.table import ParamSpec
from underact2r_ros.control.monitors import LockstepGate
from underact2r_ros.core.model import ArmParams, forward_kinematics
from underact2r_ros.core.scene import NAMESPACE, MarkerSpec, arm_scene
from underact2r_ros.core.trajectory import Trajectory
from underact2r_ros.errors import ConfigError
from underact2r_ros.node_logic.status import StatusSnapshot, format_status
from underact2r_ros.ros.args import ROS_OWN_PARAMS

_BIG = sys.float_info.max


def ros_environment(domain_id: int | None = None) -> None:
    """Keep DDS on this machine (and optionally pick a domain) before rclpy.init.

    A value the user already set for ROS_AUTOMATIC_DISCOVERY_RANGE wins.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(int(domain_id))


# ---------------------------------------------------------------- time
def to_stamp(t: float) -> Time:
    """Seconds (>= 0) to a Time message, rounded to the nanosecond."""
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_stamp(stamp: Time, epoch_sec: int = 0) -> float:
    """Seconds since epoch_sec (a whole second, so that nearby stamps keep full float precision)."""
    return (stamp.sec - epoch_sec) + stamp.nanosec * 1e-9


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp_from_ns(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# ---------------------------------------------------------------- states and commands
def joint_state(ns: int, x: Sequence[float], tau: float, names: Sequence[str], frame_id: str) -> JointState:
    """JointState for the arm stamped ns: positions not wrapped, effort = [applied τ, 0.0]; no velocity
    array (empty) when x's velocities are NaN (a sensor that reports none)."""
    msg = JointState()
    msg.header.stamp = stamp_from_ns(ns)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(x[0]), float(x[1])]
    msg.velocity = [float(x[2]), float(x[3])] if math.isfinite(x[2]) and math.isfinite(x[3]) else []
    msg.effort = [float(tau), 0.0]
    return msg


class MissingJoints(ValueError):
    """A JointState that does not carry our joints (another device's states on the topic)."""


def state_from_joint_state(msg: JointState, names: Sequence[str], epoch_sec: int = 0
                           ) -> tuple[float, tuple[float, float, float, float], float | None]:
    """(t s since epoch_sec, [q1, q2, dq1, dq2], joint-1 effort or None) from a JointState, by joint name.

    An empty velocity array (a drive that reports none) gives NaN velocities: the controller's
    estimator supplies them. Raises MissingJoints when our joints are not in it, ValueError saying
    what else is wrong (short arrays, not finite).
    """
    idx = []
    for n in names:
        try:
            idx.append(list(msg.name).index(n))
        except ValueError:
            raise MissingJoints(f"joint state has no joint {n!r} (names: {list(msg.name)})") from None
    pos, vel = msg.position, msg.velocity
    if max(idx) >= len(pos) or (len(vel) and max(idx) >= len(vel)):
        raise ValueError(f"joint state needs positions (and velocities, or none) for {list(names)}: "
                         f"got {len(pos)} positions, {len(vel)} velocities for {len(msg.name)} names")
    v = (vel[idx[0]], vel[idx[1]]) if len(vel) else (math.nan, math.nan)
    x = (pos[idx[0]], pos[idx[1]], v[0], v[1])
    if not all(math.isfinite(u) for u in (x[:2] if not len(vel) else x)):
        raise ValueError(f"joint state is not finite: {x}")
    effort = float(msg.effort[idx[0]]) if idx[0] < len(msg.effort) else None
    return from_stamp(msg.header.stamp, epoch_sec), x, effort


def effort_command(tau: float, answers: int | None = None) -> Float64MultiArray:
    """The JointGroupEffortController command: one element, τ for joint 1 (N·m).

    Its one layout dimension is labelled with the stamp (ns) of the joint state it answers
    (``LockstepGate.label``), so that a lockstep plant advances once per state. ros2_control reads only ``data``.
    """
    msg = Float64MultiArray(data=[float(tau)])
    msg.layout.dim = [MultiArrayDimension(label=LockstepGate.label(answers), size=1, stride=1)]
    return msg


def command_answers(msg: Float64MultiArray) -> int | str | None:
    """What a command answers: a state stamp (ns), ``LockstepGate.UNSOLICITED``, or None (unlabelled)."""
    return LockstepGate.answers_of([d.label for d in msg.layout.dim])


def end_effector_point(ns: int, arm: ArmParams, x: Sequence[float], frame_id: str) -> PointStamped:
    msg = PointStamped()
    msg.header.stamp = stamp_from_ns(ns)
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y = forward_kinematics(arm, x[0], x[1])
    return msg


def plan_path(traj: Trajectory, arm: ArmParams, t0: float, frame_id: str, max_poses: int = 1000) -> Path:
    """The predicted end-effector path (at most max_poses + 1 poses, the last one included),
    poses stamped at t0 + their predicted times (s)."""
    path = Path()
    path.header.stamp = to_stamp(t0)
    path.header.frame_id = frame_id
    if len(traj.t) == 0:
        return path
    traj = traj.thinned(max_poses)
    tstart = traj.t[0]
    for k in range(len(traj.t)):
        ps = PoseStamped()
        ps.header.stamp = to_stamp(t0 + float(traj.t[k] - tstart))
        ps.header.frame_id = frame_id
        ps.pose.position.x, ps.pose.position.y = forward_kinematics(arm, traj.x[k, 0], traj.x[k, 1])
        ps.pose.orientation.w = 1.0
        path.poses.append(ps)
    return path


REFUSED = "refused: "
MAX_REASON = 1000  # characters of a refusal's reason in the response (the full reason is on ~/status and the log)


def refused_plan(response: Any, reason: str) -> Any:
    """A refused goal's answer: an empty path whose header.frame_id is ``"refused: <reason>"`` (GetPlan has no
    field for it; an empty path is never drawn, so the frame is never looked up)."""
    response.plan = Path()
    response.plan.header.frame_id = REFUSED + " ".join(reason.split())[:MAX_REASON]
    return response


def refusal_of(plan: Path) -> str | None:
    """The reason a move service gave for refusing (None: accepted)."""
    fid = plan.header.frame_id
    return fid[len(REFUSED):] if not plan.poses and fid.startswith(REFUSED) else None


def diagnostic(name: str, level: int, message: str, values: dict[str, str], hardware_id: str = "") -> DiagnosticStatus:
    levels = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)
    return DiagnosticStatus(
        level=levels[level],
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )


def controller_status(name: str, snapshot: StatusSnapshot) -> DiagnosticStatus:
    """The controller's ~/status message from the supervisor's snapshot."""
    level, message, values = format_status(snapshot)
    return diagnostic(name, level, message, values)


def diagnostic_array(ns: int, statuses: Sequence[DiagnosticStatus]) -> DiagnosticArray:
    """/diagnostics: what rqt_robot_monitor and diagnostic_aggregator read."""
    msg = DiagnosticArray(status=list(statuses))
    msg.header.stamp = stamp_from_ns(ns)
    return msg


def arm_markers(ns: int, arm: ArmParams, x: Sequence[float], stuck2: bool, frame_id: str) -> MarkerArray:
    """The arm for RViz (core.scene's description): the two links, joint 1, joint 2 green while stuck and red
    while sliding, and the end effector."""
    stamp = stamp_from_ns(ns)
    kinds = {"line_strip": Marker.LINE_STRIP, "sphere": Marker.SPHERE}

    def marker(spec: MarkerSpec) -> Marker:
        m = Marker(ns=NAMESPACE, id=spec.id, type=kinds[spec.kind], action=Marker.ADD)
        m.header.stamp, m.header.frame_id = stamp, frame_id
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = spec.scale
        m.color = ColorRGBA(r=spec.rgba[0], g=spec.rgba[1], b=spec.rgba[2], a=spec.rgba[3])
        if spec.kind == "line_strip":
            m.points = [Point(x=float(px), y=float(py)) for px, py in spec.points]
        else:
            m.pose.position.x, m.pose.position.y = float(spec.points[0][0]), float(spec.points[0][1])
        return m

    return MarkerArray(markers=[marker(spec) for spec in arm_scene(arm, x, stuck2)])


def diagnostic_values(msg: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.values}


# ---------------------------------------------------------------- parameters
def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """A ParameterDescriptor from a ParamSpec: description, range and read_only."""
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.range_text():
        d.additional_constraints = spec.range_text()
    if spec.type == "double" and (spec.lo is not None or spec.hi is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.lo) if spec.lo is not None else -_BIG,
            to_value=float(spec.hi) if spec.hi is not None else _BIG,
            step=0.0,
        )]
    if spec.type == "int" and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    return d


def plain(value: Any) -> Any:
    """A parameter value as a plain Python value (arrays as lists)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    return value


def declare_specs(node, specs: Iterable[ParamSpec], also_known: Iterable[str] = ()) -> dict[str, Any]:
    """Declare every spec on node; return name -> value. Raises ConfigError naming the parameter,
    also for an override (params file or -p) of a name that is neither a spec nor in also_known
    (the parameters of the other nodes that share the process's arguments)."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    values = {}
    for spec in specs:
        try:
            p = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except InvalidParameterTypeException as exc:
            raise ConfigError(spec.name, f"must be of type {spec.type} ({exc.args[0]})") from None
        except InvalidParameterValueException:
            raise ConfigError(spec.name, f"must be in {spec.range_text()}") from None
        values[spec.name] = plain(p.value)
    known = {s.name for s in specs} | set(ROS_OWN_PARAMS) | set(also_known)
    unknown = sorted(k for k in node._parameter_overrides if k not in known and not k.startswith("qos_overrides."))
    if unknown:
        raise ConfigError(unknown[0], f"is not a parameter of {node.get_name()} (known: {', '.join(sorted(known))})")
    return values


def set_result(ok: bool, reason: str = "") -> SetParametersResult:
    return SetParametersResult(successful=ok, reason=reason)


def merged_values(values: dict[str, Any], params) -> dict[str, Any]:
    """The current parameter values with a requested change (list of rclpy Parameters) applied."""
    out = dict(values)
    out.update({p.name: plain(p.value) for p in params})
    return out


def check_update(values: dict[str, Any], params, validate) -> SetParametersResult:
    """Accept a parameter change only if the whole set still validates; the reason names the field."""
    try:
        validate(merged_values(values, params))
    except ConfigError as exc:
        return set_result(False, str(exc))
    return set_result(True)
