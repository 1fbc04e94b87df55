"""``simulate --bag``: a run as a rosbag2 recording (MCAP) with the ROS 2 message types the nodes publish, so that
Foxglove, PlotJuggler, ``ros2 bag play`` and RViz open it. Written by ``rosbags`` (pure Python, no ROS install:
the ``bag`` extra), serialized as CDR, as rosbag2 writes it.

Topics (the nodes' names with their default node names): ``/joint_states`` (sensor_msgs/JointState, every
control period), ``/effort_controller/commands`` (std_msgs/Float64MultiArray, labelled with the state each
answers, as the controller labels them), ``/underact2r_controller/status`` (diagnostic_msgs/DiagnosticStatus at
each stage change and at the end), ``/robot_description`` (std_msgs/String, once, transient local),
``/underact2r_plant/markers`` (visualization_msgs/MarkerArray, 10 Hz) and ``/underact2r_plant/end_effector``
(geometry_msgs/PointStamped). No /tf: the nodes publish none (tf2_msgs is not a dependency).

Timestamps (header stamps and log times) are simulation time, ns; the run starts at 0.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from underact2r_ros.control.lifecycle import ENDED
from underact2r_ros.control.monitors import LockstepGate
from underact2r_ros.core.model import ArmParams, forward_kinematics
from underact2r_ros.core.scene import NAMESPACE, arm_scene
from underact2r_ros.core.trajectory import Trajectory
from underact2r_ros.errors import ConfigError

JOINT_STATES = "/joint_states"
COMMANDS = "/effort_controller/commands"
STATUS = "/underact2r_controller/status"
DESCRIPTION = "/robot_description"
MARKERS = "/underact2r_plant/markers"
END_EFFECTOR = "/underact2r_plant/end_effector"
MARKER_PERIOD = 0.1  # s, the plant node's marker timer
ENDED_NAMES = {s.value for s in ENDED}
INSTALL_HINT = "needs rosbags (pure Python, no ROS install): pip install 'underact2r_ros[bag]'"


def check_bag_output(path: str | None, flag: str = "--bag") -> None:
    """Before any simulating: rosbag2 writes a new folder, and the writer is installed."""
    if path is None:
        return
    if os.path.exists(path):
        raise ConfigError(flag, f"{path!r} exists: a rosbag2 recording is a new folder; remove it or name another")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
        raise ConfigError(flag, f"folder {folder!r} does not exist or is not writable")
    try:
        import rosbags  # noqa: F401
    except ImportError:
        raise ConfigError(flag, INSTALL_HINT) from None


class _Messages:
    """Builds the typestore's message objects (rosbags' own classes, one per ROS type)."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.t = self.store.types

    def stamp(self, ns: int) -> Any:
        return self.t["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def header(self, ns: int, frame_id: str) -> Any:
        return self.t["std_msgs/msg/Header"](stamp=self.stamp(ns), frame_id=frame_id)

    def joint_state(self, ns: int, x: Sequence[float], tau: float, names: Sequence[str], frame_id: str) -> Any:
        return self.t["sensor_msgs/msg/JointState"](
            header=self.header(ns, frame_id), name=list(names), position=np.array(x[:2], dtype=np.float64),
            velocity=np.array(x[2:4], dtype=np.float64), effort=np.array([tau, 0.0], dtype=np.float64))

    def command(self, tau: float, answers: int | None) -> Any:
        t = self.t
        dim = t["std_msgs/msg/MultiArrayDimension"](label=LockstepGate.label(answers), size=1, stride=1)
        return t["std_msgs/msg/Float64MultiArray"](layout=t["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0),
                                                   data=np.array([tau], dtype=np.float64))

    def status(self, level: int, message: str, values: dict[str, str]) -> Any:
        t = self.t
        return t["diagnostic_msgs/msg/DiagnosticStatus"](
            level=level, name="underact2r_controller", message=message, hardware_id="",
            values=[t["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in values.items()])

    def point(self, ns: int, xy: tuple[float, float], frame_id: str) -> Any:
        t = self.t
        return t["geometry_msgs/msg/PointStamped"](header=self.header(ns, frame_id),
                                                   point=t["geometry_msgs/msg/Point"](x=xy[0], y=xy[1], z=0.0))

    def markers(self, ns: int, arm: ArmParams, x: Sequence[float], stuck2: bool, frame_id: str) -> Any:
        t = self.t
        Marker: Any = t["visualization_msgs/msg/Marker"]
        Point = t["geometry_msgs/msg/Point"]
        kinds = {"line_strip": Marker.LINE_STRIP, "sphere": Marker.SPHERE}
        out = []
        for spec in arm_scene(arm, x, stuck2):
            line = spec.kind == "line_strip"
            at = (0.0, 0.0) if line else spec.points[0]
            pose = t["geometry_msgs/msg/Pose"](position=Point(x=at[0], y=at[1], z=0.0),
                                              orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            out.append(Marker(
                header=self.header(ns, frame_id), ns=NAMESPACE, id=spec.id, type=kinds[spec.kind], action=Marker.ADD,
                pose=pose, scale=t["geometry_msgs/msg/Vector3"](x=spec.scale, y=spec.scale, z=spec.scale),
                color=t["std_msgs/msg/ColorRGBA"](r=spec.rgba[0], g=spec.rgba[1], b=spec.rgba[2], a=spec.rgba[3]),
                lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
                points=[Point(x=px, y=py, z=0.0) for px, py in spec.points] if line else [], colors=[],
                texture_resource="", texture=t["sensor_msgs/msg/CompressedImage"](
                    header=self.header(0, ""), format="", data=np.zeros(0, dtype=np.uint8)),
                uv_coordinates=[], text="", mesh_resource="",
                mesh_file=t["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
                mesh_use_embedded_materials=False))
        return t["visualization_msgs/msg/MarkerArray"](markers=out)


def stage_statuses(traj: Trajectory, goal: tuple[float, float] | None, outcome: dict
                   ) -> list[tuple[int, int, str, dict]]:
    """(row, level, message, values) of ~/status at each stage change and at the end; the keys and messages are
    the controller node's (node_logic.status.format_status). goal None: an open-loop run."""
    base = {"move_id": "1", "has_state": "true"}
    if goal is not None:
        base.update(goal_q1=repr(goal[0]), goal_q2=repr(goal[1]))
    out = []
    for k, stage in enumerate(traj.stage):
        if (k == 0 or stage != traj.stage[k - 1]) and stage not in ENDED_NAMES:
            out.append((k, 0, f"RUNNING {stage}", {"phase": "RUNNING", "stage": stage, **base}))
    phase = "DONE" if outcome["outcome"] == "success" else "FAULT"
    end = {"phase": phase, "stage": traj.stage[-1], **base, "outcome_json": json.dumps(outcome),
           "end_reason": outcome["reason"] or ""}
    message = phase + (f": {outcome['reason']}" if phase == "FAULT" and outcome["reason"] else "")
    out.append((len(traj.t) - 1, 0 if phase == "DONE" else 2, message, end))
    return out


def write_run_bag(path: str, traj: Trajectory, *, arm: ArmParams, joint_names: Sequence[str], frame_id: str,
                  urdf: str, goal: tuple[float, float] | None, outcome: dict) -> int:
    """Write the run; return the number of messages written. traj: the controller's periods (t s from 0,
    tau N·m commanded at t[k], x the arm's state)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer

    m = _Messages()
    never = QosTime(sec=0, nsec=0)

    def qos(durability: Any) -> list[Any]:
        return [Qos(QosHistory.KEEP_LAST, 1 if durability is QosDurability.TRANSIENT_LOCAL else 10,
                    QosReliability.RELIABLE, durability, never, never, QosLiveliness.AUTOMATIC, never, False)]

    ns = [round(float(t) * 1e9) for t in traj.t]
    count = 0
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        def add(topic: str, msgtype: str, durability: Any = QosDurability.VOLATILE) -> Any:
            return w.add_connection(topic, msgtype, typestore=m.store, offered_qos_profiles=qos(durability))

        def put(conn: Any, at: int, msg: Any) -> None:
            nonlocal count
            w.write(conn, at, m.store.serialize_cdr(msg, conn.msgtype))
            count += 1

        c_desc = add(DESCRIPTION, "std_msgs/msg/String", QosDurability.TRANSIENT_LOCAL)
        c_js, c_cmd = add(JOINT_STATES, "sensor_msgs/msg/JointState"), add(COMMANDS, "std_msgs/msg/Float64MultiArray")
        c_st = add(STATUS, "diagnostic_msgs/msg/DiagnosticStatus")
        c_mk = add(MARKERS, "visualization_msgs/msg/MarkerArray")
        c_ee = add(END_EFFECTOR, "geometry_msgs/msg/PointStamped")
        put(c_desc, ns[0], m.t["std_msgs/msg/String"](data=urdf))
        statuses = {row: (level, text, values) for row, level, text, values in stage_statuses(traj, goal, outcome)}
        next_marker = 0.0
        for k in range(len(ns)):
            x = [float(v) for v in traj.x[k]]
            applied = float(traj.tau[k - 1]) if k else 0.0  # the plant reports the torque it is applying
            put(c_js, ns[k], m.joint_state(ns[k], x, applied, joint_names, frame_id))
            put(c_ee, ns[k], m.point(ns[k], forward_kinematics(arm, x[0], x[1]), frame_id))
            if traj.t[k] >= next_marker - 1e-12 or k == len(ns) - 1:
                put(c_mk, ns[k], m.markers(ns[k], arm, x, x[3] == 0.0, frame_id))
                next_marker += MARKER_PERIOD
            if k in statuses:
                put(c_st, ns[k], m.status(*statuses[k]))
            put(c_cmd, ns[k], m.command(float(traj.tau[k]), ns[k]))
    return count
