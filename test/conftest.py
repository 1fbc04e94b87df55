"""Fixtures and the test process's setup; shared constants and helpers are in helpers.py."""

import os
import subprocess
import sys

import pytest


def _test_domain() -> int:
    """This test process's ROS domain: an exported ROS_DOMAIN_ID (a shared machine's user picks theirs), else one
    from the process id. Under pytest-xdist each worker takes one of its own (the exported one + its index, or one
    from the run's process id), so that two workers' nodes never meet. The run's main process sets ROS_DOMAIN_ID
    first and its workers inherit it, so what was exported is kept aside for them."""
    if "UNDERACT2R_TEST_DOMAIN_BASE" not in os.environ:
        os.environ["UNDERACT2R_TEST_DOMAIN_BASE"] = os.environ.get("ROS_DOMAIN_ID", "")
    exported = os.environ["UNDERACT2R_TEST_DOMAIN_BASE"]
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    index = int(worker[2:]) if worker.startswith("gw") and worker[2:].isdigit() else 0
    count = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    if exported:
        return int(exported) + index
    run = os.getppid() if worker else os.getpid()
    return 10 + (run % max(1, 90 // count)) * count + index


# Every ROS test process keeps DDS on this machine, on a domain of its own, before rclpy.init.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(_test_domain())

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
