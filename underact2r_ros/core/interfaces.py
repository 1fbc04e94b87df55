"""The two interfaces a rollout needs, as Protocols: any plant, any controller (ROS-free).

The exact :class:`~underact2r_ros.core.plant.StickSlipPlant`, the MuJoCo peer in ``benchmarks/``, a
baseline controller or :class:`~underact2r_ros.control.controller.TwoStageController` fit them without
inheriting anything. States are x = [q1, q2, dq1, dq2] (rad, rad/s), times s, torques N·m.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from underact2r_ros.core.outcome import FaultKind, Outcome, Recorder


@runtime_checkable
class Plant(Protocol):
    """Holds a torque on joint 1 for dt seconds per step (zero-order hold)."""

    t: float

    @property
    def x(self) -> tuple[float, float, float, float]: ...

    def step(self, tau: float, dt: float) -> tuple[float, float, float, float]: ...


@runtime_checkable
class Controller(Protocol):
    """(t, x) -> τ with a start, an end, and an Outcome kept by its Recorder."""

    settings: object
    recorder: Recorder | None
    stage: object  # an Enum whose .value names the stage (recorded per sample)

    @property
    def busy(self) -> bool: ...

    @property
    def outcome(self) -> Outcome | None: ...

    def start(self, goal: tuple[float, float], t: float, x, ee_tolerance: float | None = None) -> Outcome: ...

    def update(self, t: float, x) -> float: ...

    def abort(self, t: float, reason: str, kind: FaultKind = FaultKind.ABORTED) -> None: ...
