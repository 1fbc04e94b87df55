import math
import os
import subprocess
import sys
import time

import pytest

# Every ROS test process keeps DDS on this machine, on a domain of its own, before rclpy.init.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))

from underact2r_ros.control.controller import ControllerSettings
from underact2r_ros.core.model import ArmParams

PAPER_START = (math.pi / 5, math.pi / 4)
PAPER_GOAL = (math.pi, math.pi / 6)


@pytest.fixture
def paper_arm() -> ArmParams:
    return ArmParams()


@pytest.fixture
def settings() -> ControllerSettings:
    return ControllerSettings()


def ros_available() -> bool:
    try:
        import rclpy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
    except ImportError:
        if os.environ.get("UNDERACT2R_REQUIRE_ROS") == "1":
            raise
        return False
    return True


requires_ros = pytest.mark.skipif(not ros_available(), reason="rclpy and the ROS messages are not installed")


@pytest.fixture
def cpu_hog():
    """A process burning one of the machine's cores for the length of the test."""
    p = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    yield p
    p.kill()
    p.wait()


def harness(**kw):
    """A launch-free Harness (imported late: only ROS tests use it)."""
    from underact2r_ros.ros.harness import Harness

    return Harness(**kw)


def wait_until(pred, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)
