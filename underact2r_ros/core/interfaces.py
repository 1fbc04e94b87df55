"""The two interfaces a rollout needs, as Protocols: any plant, any controller (ROS-free).

The exact :class:`~underact2r_ros.core.plant.StickSlipPlant`, the MuJoCo peer in ``benchmarks/``, a
baseline controller or :class:`~underact2r_ros.control.controller.TwoStageController` fit them without
inheriting anything. States are x = [q1, q2, dq1, dq2] (rad, rad/s), times s, torques N·m.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

from underact2r_ros.core.model import ArmParams, State
from underact2r_ros.core.outcome import FaultKind, Outcome

# What a planned move is given to plan its rest again on a revised belief (control/revision.py): (start (q1, q2) rad
# at rest, revised belief) -> (waypoints rad, leg gains); GoalRefused with the reasons when there is no plan; None
# while a plan made off the loop has not come yet (the move holds at rest and asks again).
Replan = Callable[[tuple[float, float], ArmParams], tuple[Sequence[float], Sequence[float]] | None]


@runtime_checkable
class Plant(Protocol):
    """Holds a torque on joint 1 for dt seconds per step (zero-order hold)."""

    t: float

    @property
    def x(self) -> tuple[float, float, float, float]: ...

    def step(self, tau: float, dt: float) -> tuple[float, float, float, float]: ...


class Named(Protocol):
    @property
    def value(self) -> str: ...


@runtime_checkable
class Controller(Protocol):
    """(t, x) -> τ with a start, an end, and an Outcome kept by its Recorder."""

    @property
    def settings(self) -> Any:
        """The controller's tuning; a rollout's time limit reads its stage timeouts (controller/settings.py)."""
        ...

    @property
    def stage(self) -> Named:
        """The stage now; its .value names it (recorded per sample)."""
        ...

    @property
    def busy(self) -> bool: ...

    @property
    def outcome(self) -> Outcome | None: ...

    def start(self, goal: tuple[float, float], t: float, x: State, ee_tolerance: float | None = None, *,
              waypoints: Sequence[float] = (), place_only: bool = False,
              leg_gains: Sequence[float] = (), replan: Replan | None = None, via: float | None = None,
              coast: Any = None) -> Outcome:
        """Begin a move at time t (s) from measured x; waypoints (rad), place_only, leg_gains and via (a first
        Stage 2 of link 1 to that q1, rad) describe a planned multi-leg move, coast (control/coast.py's Coast, a layer
        above this one) a planned move's Stage 1 thrown, replan how to plan its rest again (a controller without legs
        may ignore them)."""
        ...

    def update(self, t: float, x: State) -> float: ...

    def abort(self, t: float, reason: str, kind: FaultKind = FaultKind.ABORTED) -> None: ...

    def set_measured_rate(self, rate_hz: float) -> None:
        """The rate (Hz) the move ran at, measured by whoever drove it."""
        ...

    def set_plant_truth(self, link2_slipped: bool | None) -> None:
        """Whether link 2 slipped while held, as a simulated plant knows it (None: unknown)."""
        ...
