"""Fixtures and the test process's setup; shared constants and helpers are in helpers.py."""

import os
import subprocess
import sys

import pytest

# Every ROS test process keeps DDS on this machine, on a domain of its own, before rclpy.init. An exported
# ROS_DOMAIN_ID wins (a shared machine's user picks theirs).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))

from underact2r_ros.control.settings import ControllerSettings  # noqa: E402
from underact2r_ros.core.model import ArmParams  # noqa: E402


@pytest.fixture
def paper_arm() -> ArmParams:
    return ArmParams()


@pytest.fixture
def settings() -> ControllerSettings:
    return ControllerSettings()


@pytest.fixture
def cpu_hog():
    """A process burning one of the machine's cores for the length of the test."""
    p = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    yield p
    p.kill()
    p.wait()
