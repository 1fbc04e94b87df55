"""A rosbag2 recorder for the harness (``Harness(bag=PATH)``): the arm's topics as they cross DDS, serialized
(CDR, as received: raw subscriptions), logged at their receive time, written as MCAP by ``rosbags`` on close, the
way ``ros2 bag record`` writes them. Needs the ``bag`` extra.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

# (relative name, message class, ROS type name, latched)
TOPICS = (
    ("joint_states", JointState, "sensor_msgs/msg/JointState", False),
    ("effort_controller/commands", Float64MultiArray, "std_msgs/msg/Float64MultiArray", False),
    ("underact2r_controller/status", DiagnosticStatus, "diagnostic_msgs/msg/DiagnosticStatus", False),
    ("underact2r_plant/markers", MarkerArray, "visualization_msgs/msg/MarkerArray", False),
    ("robot_description", String, "std_msgs/msg/String", True),
)


class BagRecorder:
    """Subscribes on node to the arm's topics under namespace; write(path) stores what arrived."""

    def __init__(self, node: Node, namespace: str = "") -> None:
        try:
            import rosbags  # noqa: F401
        except ImportError:
            raise ImportError("Harness(bag=...) needs rosbags: pip install 'underact2r_ros[bag]'") from None
        self._lock = threading.Lock()
        self._messages: list[tuple[str, int, bytes]] = []
        self.types: dict[str, str] = {}
        for rel, cls, name, latched in TOPICS:
            topic = f"{namespace}/{rel}"
            self.types[topic] = name
            qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL) if latched else 100
            node.create_subscription(cls, topic, self._callback(topic), qos, raw=True)

    def _callback(self, topic: str) -> Any:
        def keep(raw: bytes) -> None:
            with self._lock:
                self._messages.append((topic, time.time_ns(), bytes(raw)))
        return keep

    def write(self, path: str) -> int:
        """Write the MCAP recording (a new folder); return the number of messages."""
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        with self._lock:
            messages = sorted(self._messages, key=lambda m: m[1])
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conns = {t: w.add_connection(t, kind, typestore=store) for t, kind in self.types.items()}
            for topic, ns, raw in messages:
                w.write(conns[topic], ns, raw)
        return len(messages)
