"""Constants and helpers shared by the tests (conftest.py keeps only fixtures and the process setup)."""

import math
import os
import time

import pytest

PAPER_START = (math.pi / 5, math.pi / 4)
PAPER_GOAL = (math.pi, math.pi / 6)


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
