"""underact2r_ros: point-to-point control of a 2R arm whose elbow has no motor.

The core (model, plant, laws, controller, predict, params) imports only
numpy, scipy and yaml; the ROS shells live in ``*_node.py``, ``bringup.py``,
``harness.py`` and ``ros_convert.py``.
"""

from .controller import ControllerSettings, Stage, TwoStageController
from .model import ArmParams, ConfigError, forward_kinematics, inverse_kinematics
from .outcome import Outcome
from .plant import StickSlipPlant
from .predict import GoalRefused, predict, rollout

__all__ = [
    "ArmParams",
    "ConfigError",
    "ControllerSettings",
    "GoalRefused",
    "Outcome",
    "Stage",
    "StickSlipPlant",
    "TwoStageController",
    "forward_kinematics",
    "inverse_kinematics",
    "predict",
    "rollout",
]
