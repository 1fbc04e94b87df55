import math

import pytest

from underact2r_ros.controller import ControllerSettings
from underact2r_ros.model import ArmParams

PAPER_START = (math.pi / 5, math.pi / 4)
PAPER_GOAL = (math.pi, math.pi / 6)


@pytest.fixture
def paper_arm() -> ArmParams:
    return ArmParams()


@pytest.fixture
def settings() -> ControllerSettings:
    return ControllerSettings()
