"""What the arm looks like (ROS-free): the markers of the arm at a state, one description shared by the plant
node's MarkerArray and the recordings (``simulate --bag``).

Points in m in the base frame (the arm's plane, z = 0); colours RGBA in [0, 1]; scale m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from underact2r_ros.core.model import ArmParams, forward_kinematics
from underact2r_ros.core.native import picklable

NAMESPACE = "underact2r_arm"
STUCK, SLIDING = (0.1, 0.8, 0.2, 1.0), (0.9, 0.1, 0.1, 1.0)


@dataclass(frozen=True)
class MarkerSpec:
    """One marker: kind "line_strip" (through points) or "sphere" (at points[0])."""

    id: int
    kind: str
    scale: float
    rgba: tuple[float, float, float, float]
    points: tuple[tuple[float, float], ...]


def arm_scene(arm: ArmParams, x: Sequence[float], stuck2: bool) -> list[MarkerSpec]:
    """The two links as a line strip, joint 1 grey, joint 2 green while stuck and red while sliding, and the
    end effector."""
    elbow = (arm.l1 * math.cos(x[0]), arm.l1 * math.sin(x[0]))
    tip = forward_kinematics(arm, x[0], x[1])
    return [
        MarkerSpec(0, "line_strip", 0.02, (0.2, 0.4, 0.8, 1.0), ((0.0, 0.0), elbow, tip)),
        MarkerSpec(1, "sphere", 0.05, (0.5, 0.5, 0.5, 1.0), ((0.0, 0.0),)),
        MarkerSpec(2, "sphere", 0.045, STUCK if stuck2 else SLIDING, (elbow,)),
        MarkerSpec(3, "sphere", 0.03, (0.9, 0.6, 0.1, 1.0), (tip,)),
    ]


picklable(MarkerSpec)
