"""underact2r_ros: point-to-point control of a 2R arm whose elbow has no motor.

Subpackages by layer, each importing only those below it: ``core`` (model, plant, sensors,
outcome), ``control``, ``identification`` and ``planning``, ``config``, then ``node_logic``, ``cli``
and ``study``; only ``ros`` imports rclpy and the messages.
"""

from underact2r_ros.control.controller import ControllerSettings, Stage, TwoStageController
from underact2r_ros.core.interfaces import Controller, Plant
from underact2r_ros.core.model import ArmParams, ConfigError, forward_kinematics, inverse_kinematics
from underact2r_ros.core.outcome import FaultKind, Outcome
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.trajectory import Prediction, Trajectory
from underact2r_ros.planning.goals import GoalRefused
from underact2r_ros.planning.rollout import predict, rollout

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
