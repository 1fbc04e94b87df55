"""``identify --bag``: a rosbag2 recording (MCAP or sqlite3, the folder with its metadata.yaml, or one storage
file) read into a :class:`Recording`, with ``rosbags`` (pure Python, no ROS install: the ``bag`` extra).

What a user records on the arm: ``ros2 bag record /joint_states /effort_controller/commands``. The joint states
give t (header stamps, s from the first) and q1, q2 (by joint name); the commands give the torque held over each
period. A command that names the state it answers (this project's controller labels its commands so) is that
period's torque; an unlabelled one (any other controller) is paired by the bag's log times: the torque over
[t_k, t_k+1) is the last command logged before state k+1. Topics are found by their names' ends and types, within
one namespace (``/arm1/joint_states`` goes with ``/arm1/effort_controller/commands``), or given.

The excitation is taken from the commands: the recording is cut to its segments (the first to the last non-zero
command, with a margin of zero-torque rest either side), and the segments are counted.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from underact2r_ros.control.monitors import LockstepGate
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.recording import Recording

STATE_TYPE = "sensor_msgs/msg/JointState"
COMMAND_TYPE = "std_msgs/msg/Float64MultiArray"
INSTALL_HINT = "needs rosbags (pure Python, no ROS install): pip install 'underact2r_ros[bag]'"
MAX_MESSAGES = 5_000_000  # a 5.5 h recording at 250 Hz: beyond it a bag is cut into experiments first


@dataclass(frozen=True)
class BagRecording:
    """The recording, where it came from, and what the commands showed: segments of non-zero torque."""

    recording: Recording
    states_topic: str
    commands_topic: str
    segments: int
    labelled: bool

    def line(self) -> str:
        how = "by the states they answer" if self.labelled else "by log time"
        return (f"bag: {len(self.recording.t)} states on {self.states_topic}, commands on {self.commands_topic} "
                f"(paired {how}), {self.segments} excitation segments")


def _pick(topics: dict[str, str], kind: str, end: str, given: str | None, flag: str) -> list[str]:
    if given is not None:
        if given not in topics:
            raise ConfigError(flag, f"no topic {given!r} in the bag (topics: {', '.join(sorted(topics))})")
        if topics[given] != kind:
            raise ConfigError(flag, f"{given!r} is {topics[given]}, not {kind}")
        return [given]
    return sorted(t for t, k in topics.items() if k == kind and t.endswith(end))


def _namespace(topic: str, end: str) -> str:
    return topic[: len(topic) - len(end)]


def choose_topics(topics: dict[str, str], states: str | None, commands: str | None) -> tuple[str, str]:
    """The (states, commands) pair: given, or the one pair found in one namespace."""
    js = _pick(topics, STATE_TYPE, "joint_states", states, "--states-topic")
    cmd = _pick(topics, COMMAND_TYPE, "commands", commands, "--commands-topic")
    pairs = [(s, c) for s in js for c in cmd
             if states or commands or _namespace(s, "joint_states") == _namespace(c, "effort_controller/commands")]
    if not pairs and len(js) == 1 and len(cmd) == 1:
        pairs = [(js[0], cmd[0])]
    if len(pairs) != 1:
        found = f"joint states {js or 'none'}, commands {cmd or 'none'}"
        raise ConfigError("--bag", f"cannot tell which topics to fit ({found}): name them with --states-topic "
                                   "and --commands-topic")
    return pairs[0]


def _segments(tau: np.ndarray) -> int:
    on = np.abs(tau) > 0.0
    return int(np.count_nonzero(on[1:] & ~on[:-1]) + (1 if on.size and on[0] else 0))


def read_bag(path: str, joint_names: tuple[str, str], *, states_topic: str | None = None,
             commands_topic: str | None = None, margin: float = 0.5) -> BagRecording:
    """The recording in the bag at path. margin: s of zero-torque rest kept before the first and after the last
    non-zero command. Raises ConfigError naming what is wrong (no such bag, no topics, no commands)."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ConfigError("--bag", INSTALL_HINT) from None
    from pathlib import Path

    if not os.path.exists(path):
        raise ConfigError("--bag", f"{path!r} does not exist")
    stamps, q, state_log = [], [], []
    labelled, loose = {}, []
    try:
        with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            s_topic, c_topic = choose_topics(topics, states_topic, commands_topic)
            conns = [c for c in reader.connections if c.topic in (s_topic, c_topic)]
            n = 0
            for conn, log_ns, raw in reader.messages(connections=conns):
                n += 1
                if n > MAX_MESSAGES:
                    raise ConfigError("--bag", f"more than {MAX_MESSAGES} messages on the two topics: cut the "
                                               "recording to the experiment first (ros2 bag convert)")
                msg: Any = reader.deserialize(raw, conn.msgtype)
                if conn.topic == s_topic:
                    names = list(msg.name)
                    if not all(j in names for j in joint_names):
                        continue  # another device's states on the topic
                    i1, i2 = names.index(joint_names[0]), names.index(joint_names[1])
                    stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
                    q.append((float(msg.position[i1]), float(msg.position[i2])))
                    state_log.append(log_ns)
                elif len(msg.data):
                    answers = LockstepGate.answers_of([d.label for d in msg.layout.dim])
                    if isinstance(answers, int):
                        labelled[answers] = float(msg.data[0])
                    loose.append((log_ns, float(msg.data[0])))
    except ConfigError:
        raise
    except Exception as exc:  # rosbags' own errors: not a bag, a damaged file, an unknown storage
        raise ConfigError("--bag", f"cannot read {path!r} as a rosbag2 recording: {' '.join(str(exc).split())[:300]}"
                          ) from None
    if not stamps:
        raise ConfigError("--bag", f"no joint states for joints {list(joint_names)} on {s_topic}")
    if not loose:
        raise ConfigError("--bag", f"no commands on {c_topic}")
    tau = _pair(np.array(stamps), np.array(state_log), labelled, loose)
    on = np.flatnonzero(tau != 0.0)
    if on.size == 0:
        raise ConfigError("--bag", f"every command on {c_topic} is zero: nothing excited the arm")
    t_ns = np.array(stamps)
    t = (t_ns - t_ns[0]) * 1e-9
    keep = (t >= t[on[0]] - margin) & (t <= t[min(on[-1] + 1, len(t) - 1)] + margin)
    rec = Recording(t[keep] - t[keep][0], tau[keep], np.array(q)[keep])
    return BagRecording(rec, s_topic, c_topic, _segments(rec.tau), bool(labelled))


def _pair(stamps: np.ndarray, state_log: np.ndarray, labelled: dict[int, float],
          loose: list[tuple[int, float]]) -> np.ndarray:
    """The torque held over each period: the command answering state k, else the last command logged before
    state k+1 (zero before any)."""
    log = np.array([c[0] for c in loose])
    val = np.array([c[1] for c in loose])
    order = np.argsort(log, kind="stable")
    log, val = log[order], val[order]
    nxt = np.append(state_log[1:], np.iinfo(np.int64).max)
    idx = np.searchsorted(log, nxt, side="left") - 1
    tau = np.where(idx >= 0, val[np.maximum(idx, 0)], 0.0)
    for k, s in enumerate(stamps):
        if int(s) in labelled:
            tau[k] = labelled[int(s)]
    return tau
