"""What a plan is asked for and what it is (ROS-free, pure): the planner's request and its answer.

Angles in rad, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from underact2r_ros.control.coast import Coast
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.trajectory import Prediction


@dataclass(frozen=True)
class PlanRequest:
    """Where a plan starts and what it may use: start (q1, q2) rad at start_velocity (rad/s), the
    controller's model and settings, the control rate (Hz), at most max_legs legs. The budget is
    deterministic: at most max_rollouts rollouts (each predicted leg or plan is one), so the same goal gets
    the same plan or the same refusal on any machine under any load. budget (s of wall time) is only an
    outer safety limit; a refusal that hit it says so."""

    start: tuple[float, float]
    model: ArmParams
    settings: ControllerSettings
    rate_hz: float
    start_velocity: tuple[float, float] = (0.0, 0.0)
    max_legs: int = 24
    budget: float = 30.0
    max_rollouts: int = 300
    premove: bool = True


@dataclass
class Plan:
    """waypoints: the elbow angles of the legs before the last (rad, along the path: unwrapped); gains:
    per leg, the factor on the Stage-1a law's gain (empty: 1 for every leg);
    prediction: the whole planned move against the controller's model; rollouts: predictions made;
    planning_time: wall time spent (s); vetted: the perturbed arms it also succeeds on (robust.py; 0: vetted on the
    belief only); fragile: why it is not robust ("" when it is: kept under vet_policy 'prefer' when no plan is);
    via: the q1 (rad) of a pre-move of link 1 before the legs (premove.py; the controller's ``via``), or None;
    coast: the move's Stage 1 as a coast (coast_search.py; the controller's ``coast``), or None."""

    goal: tuple[float, float]
    waypoints: tuple[float, ...]
    prediction: Prediction
    rollouts: int
    planning_time: float
    gains: tuple[float, ...] = ()
    vetted: int = 0
    fragile: str = ""
    via: float | None = None
    coast: Coast | None = None

    @property
    def legs(self) -> int:
        return len(self.waypoints) + 1


def rollout_settings(settings: ControllerSettings) -> ControllerSettings:
    """The settings a plan's predictions run with. Rolled out on the belief itself, the disturbance observer finds
    nothing to adopt: its cost is spared. A plan never counts on letting link 2 go (max_releases): that is the arm's
    fallback, not the plan's."""
    return replace(settings, disturbance_adapt=False, disturbance_limit=0.0, max_releases=0)
