"""The controller's strategies, each chosen once from the settings (ROS-free).

- Stage-1a law: ``paper`` (as printed) or ``bhat_bernstein``: (e, ė) → v2 (rad/s²);
- Stage-2 tracker: ``zoh`` / ``sampled_exact`` feed-forward, open loop or ``feedback``;
- slip monitor: when link 2, meant to be held, counts as slipped;
- recovery policy: what to believe of F2 after a slip, and whether to try again.

:class:`~underact2r_ros.controller.TwoStageController` is the state machine that
asks them; new strategies plug in through the registries here (``LAWS``,
``FEEDFORWARDS``, ``TRACKINGS``), which the parameter table reads its choices from.
Angles in rad, velocities in rad/s, torques in N·m, times in s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from . import laws, profiles
from .model import ArmParams, centripetal, joint1_torque, mass_matrix, wrap_angle

# ---------------------------------------------------------------- Stage-1a laws
Law = Callable[[float, float], float]  # (e rad, ė rad/s) -> v2 rad/s²


def make_law(name: str, a: float, gain: float) -> Law:
    """The Stage-1a law named ``name`` with its exponent a and time-scale gain."""
    if name == "paper":
        return lambda e, de: laws.paper_v2(e, de, gain)
    if name == "bhat_bernstein":
        return lambda e, de: laws.bhat_bernstein_v2(e, de, a, gain)
    raise ValueError(f"law must be one of {laws.LAWS}, got {name!r}")


# ---------------------------------------------------------------- Stage-2 trackers
FEEDFORWARDS = ("zoh", "sampled_exact")
TRACKINGS = ("open_loop", "feedback")


class OpenLoopTracker:
    """The profile's feed-forward alone (the paper): sampled at the period start (zoh), or its exact
    mean over the coming period (sampled_exact). Done once the profile has ended and the arm rests."""

    feedback = False

    def __init__(self, exact: bool, settle_timeout: float) -> None:
        self.exact = exact
        self.settle_timeout = settle_timeout

    def planning_margin(self, model: ArmParams, margin: float) -> float:
        """The friction margin the profile is planned with (N·m)."""
        return margin

    def begin(self, profile: profiles.Profile, q10: float, q2_hold: float) -> None:
        self.profile, self.q10, self.q2_hold = profile, q10, q2_hold

    def done(self, tt: float, q1: float, at_rest: bool) -> bool:
        prof = self.profile
        return tt >= prof.T and (at_rest or tt >= prof.T + self.settle_timeout)

    def torque(self, m: ArmParams, tt: float, h: float, q1: float, dq1: float, at_rest: bool) -> float:
        prof = self.profile
        return prof.mean_torque(m, tt, tt + h) if self.exact and h > 0.0 else prof.torque(m, tt)


class FeedbackTracker(OpenLoopTracker):
    """PD on the Stage-2 reference around the exact feed-forward, its acceleration clamped to the coupling
    bound at the measured speed; after the profile, PD to the goal plus an integral that grows only while
    link 1 is stuck or creeping, to beat the friction a model error leaves."""

    feedback = True

    def __init__(self, exact: bool, settle_timeout: float, bandwidth: float, settle_tolerance: float,
                 reserve: float, margin: float) -> None:
        super().__init__(exact, settle_timeout)
        self.bandwidth = bandwidth
        self.settle_tolerance = settle_tolerance
        self.reserve = reserve
        self.margin = margin
        self.integral = 0.0

    def planning_margin(self, model: ArmParams, margin: float) -> float:
        if self.reserve > 0.0:
            return model.F2 - (1.0 - self.reserve) * (model.F2 - margin)
        return margin

    def begin(self, profile: profiles.Profile, q10: float, q2_hold: float) -> None:
        super().begin(profile, q10, q2_hold)
        self.integral = 0.0

    def done(self, tt: float, q1: float, at_rest: bool) -> bool:
        prof = self.profile
        if tt < prof.T:
            return False
        settled = abs(self.q10 + prof.s - q1) <= self.settle_tolerance
        return (at_rest and settled) or tt >= prof.T + self.settle_timeout

    def torque(self, m: ArmParams, tt: float, h: float, q1: float, dq1: float, at_rest: bool) -> float:
        prof = self.profile
        exact = self.exact and h > 0.0
        qr, wr, ar = prof.state(tt)
        if exact and tt < prof.T:
            ar = (prof.state(tt + h)[1] - wr) / h
        e = self.q10 + qr - q1
        wn = self.bandwidth
        a_cmd = ar + wn * wn * e + 2.0 * wn * (wr - dq1)
        if tt >= prof.T:
            if at_rest and abs(e) <= self.settle_tolerance:
                return 0.0
            if e * self.integral < 0.0:
                self.integral = 0.0
            # Integrate while link 1 approaches slower than half the PD's own pace (stuck or creeping).
            if dq1 * math.copysign(1.0, e) < 0.5 * wn * abs(e) and h > 0.0:
                self.integral += e * h
            a_cmd += wn ** 3 * self.integral
        m12 = mass_matrix(m, self.q2_hold)[1]
        cent = centripetal(m, self.q2_hold) * dq1 * dq1
        lim = m.F2 - self.margin
        a_cmd = max((-lim - cent) / m12, min((lim - cent) / m12, a_cmd))
        sg = math.copysign(1.0, dq1) if dq1 != 0.0 else (math.copysign(1.0, a_cmd) if a_cmd != 0.0 else 0.0)
        return joint1_torque(m, self.q2_hold, dq1, 0.0, a_cmd, 0.0, sg)


def make_tracker(settings) -> OpenLoopTracker:
    """The Stage-2 tracker the settings choose (``stage2_tracking``, ``feedforward`` and their tuning)."""
    exact = settings.feedforward == "sampled_exact"
    if settings.stage2_tracking == "feedback":
        return FeedbackTracker(exact, settings.settle_timeout, settings.tracking_bandwidth,
                               settings.settle_tolerance, settings.tracking_reserve, settings.margin)
    return OpenLoopTracker(exact, settings.settle_timeout)


# ---------------------------------------------------------------- slips and recovery
@dataclass
class SlipMonitor:
    """Link 2, meant to be held at q2_hold, has slipped once it drifts by more than slip_tolerance (rad)
    or moves faster than slip_velocity (rad/s)."""

    slip_tolerance: float
    slip_velocity: float
    q2_hold: float = 0.0

    def hold(self, q2: float) -> None:
        self.q2_hold = q2

    def drift(self, q2: float) -> float:
        return wrap_angle(q2 - self.q2_hold)

    def slipped(self, q2: float, dq2: float) -> bool:
        return abs(self.drift(q2)) > self.slip_tolerance or abs(dq2) > self.slip_velocity


@dataclass(frozen=True)
class RecoveryPolicy:
    """After a slip: believe F2 = factor · (F2 − c), since the elbow let go under at most the coupling
    F2 − c it was asked to bear, and run Stage 1 again; at most max_recoveries times, and only while the
    lowered F2 still exceeds the margin c."""

    max_recoveries: int
    factor: float
    margin: float

    def lowered(self, belief: ArmParams, done: int) -> ArmParams | None:
        """The belief to recover with after `done` recoveries so far, or None: give up (FAULT)."""
        f2 = (belief.F2 - self.margin) * self.factor
        if done < self.max_recoveries and f2 > self.margin:
            return belief.replace(F2=f2)
        return None
