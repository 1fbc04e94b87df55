"""underact2r_ros: point-to-point control of a 2R arm whose elbow has no motor.

Subpackages by layer, each importing only those below it: ``core`` (model, plant, sensors,
outcome), ``control``, ``identification`` and ``planning``, ``config``, then ``node_logic``, ``cli``
and ``study``; only ``ros`` imports rclpy and the messages.

The public names below are importable from here; each loads on first use (PEP 562), so that a node
importing ``underact2r_ros.ros.plant_node`` does not pay for the controller, the planner and scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from underact2r_ros.compiled import use_sources_if_asked

use_sources_if_asked()

_HOME = {
    "ArmParams": "core.model",
    "forward_kinematics": "core.model",
    "inverse_kinematics": "core.model",
    "StickSlipPlant": "core.plant",
    "FaultKind": "core.outcome",
    "Outcome": "core.outcome",
    "Controller": "core.interfaces",
    "Plant": "core.interfaces",
    "Prediction": "core.trajectory",
    "Trajectory": "core.trajectory",
    "ControllerSettings": "control.settings",
    "Stage": "control.lifecycle",
    "TwoStageController": "control.controller",
    "predict": "planning.rollout",
    "rollout": "planning.rollout",
    "ConfigError": "errors",
    "GoalRefused": "errors",
}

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

if TYPE_CHECKING:
    from underact2r_ros.control.controller import TwoStageController
    from underact2r_ros.control.lifecycle import Stage
    from underact2r_ros.control.settings import ControllerSettings
    from underact2r_ros.core.interfaces import Controller, Plant
    from underact2r_ros.core.model import ArmParams, forward_kinematics, inverse_kinematics
    from underact2r_ros.core.outcome import FaultKind, Outcome
    from underact2r_ros.core.plant import StickSlipPlant
    from underact2r_ros.core.trajectory import Prediction, Trajectory
    from underact2r_ros.errors import ConfigError, GoalRefused
    from underact2r_ros.planning.rollout import predict, rollout


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'underact2r_ros' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"underact2r_ros.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOME))
