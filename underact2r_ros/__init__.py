"""underact2r_ros: point-to-point control of a 2R arm whose elbow has no motor.

The core (model, plant, laws, profiles, strategies, controller, outcome,
goals, predict, params, monitors, driver, supervisor, ...) imports only numpy,
scipy and yaml; the ROS shells live in ``*_node.py``, ``bringup.py``,
``harness.py``, ``ros_convert.py`` and ``ros_runtime.py``.
"""

from .controller import ControllerSettings, Stage, TwoStageController
from .goals import GoalRefused
from .interfaces import Controller, Plant
from .model import ArmParams, ConfigError, forward_kinematics, inverse_kinematics
from .outcome import FaultKind, Outcome
from .plant import StickSlipPlant
from .predict import predict, rollout
from .trajectory import Prediction, Trajectory

__all__ = [
    "ArmParams",
    "ConfigError",
    "Controller",
    "ControllerSettings",
    "FaultKind",
    "GoalRefused",
    "Outcome",
    "Plant",
    "Prediction",
    "Stage",
    "StickSlipPlant",
    "Trajectory",
    "TwoStageController",
    "forward_kinematics",
    "inverse_kinematics",
    "predict",
    "rollout",
]
