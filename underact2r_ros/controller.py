"""The two-stage point-to-point controller as a pure state machine (SPEC §3).

Feed it the measured state, get the torque to hold until the next sample:

    ctrl = TwoStageController(model, settings)
    ctrl.start(goal=(q1d, q2d), t=t0, x=x0)
    tau = ctrl.update(t, x)      # x = [q1, q2, dq1, dq2] in rad, rad/s

It never sees the plant, so it runs unchanged against hardware. Stages:
IDLE → STAGE1A (place link 2 at q2d by partial feedback linearisation)
→ STAGE1B (brake link 1, link 2 held by static friction) → STAGE2 (move link 1
with link 2 held) → DONE, or FAULT (zero torque, with a reason). With
``max_recoveries`` > 0 a slip of link 2 leads to RECOVER (brake link 1 with a
lowered coupling limit) and back to STAGE1A. ``cancel`` is a controlled stop:
STOPPING (brake link 1 inside the friction cone until both links rest) → CANCELLED;
``abort`` ends a move at once with zero torque (FAULT).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from . import laws, profiles
from .model import (
    ArmParams,
    ConfigError,
    centripetal,
    forward_kinematics,
    held_link2_coupling,
    joint1_torque,
    mass_matrix,
    wrap_angle,
)
from .outcome import Outcome, StageSpan


class Stage(str, Enum):
    IDLE = "IDLE"
    STAGE1A = "STAGE1A"
    STAGE1B = "STAGE1B"
    STAGE2 = "STAGE2"
    RECOVER = "RECOVER"
    STOPPING = "STOPPING"
    DONE = "DONE"
    FAULT = "FAULT"
    CANCELLED = "CANCELLED"


ACTIVE = (Stage.STAGE1A, Stage.STAGE1B, Stage.STAGE2, Stage.RECOVER, Stage.STOPPING)
ENDED = (Stage.DONE, Stage.FAULT, Stage.CANCELLED)
FEEDFORWARDS = ("zoh", "sampled_exact")
TRACKINGS = ("open_loop", "feedback")


@dataclass(frozen=True)
class ControllerSettings:
    """Tuning of the two-stage controller.

    law: "paper" (v2 as printed) or "bhat_bernstein" (exact finite-time law).
    a: Bhat–Bernstein exponent, 0 < a < 1. gain: time scale λ of the Stage-1a law.
    margin: c, friction margin kept in Stages 1b and 2 (N·m), 0 <= c < F2.
    deadband: ε, Stage-1b velocity dead band (rad/s).
    effort_limit: largest |τ| commanded (N·m).
    q2_tolerance, dq2_tolerance: Stage-1a exit, |q2 − q2d| (rad) and |q̇2| (rad/s).
    rest_velocity: |q̇1| (rad/s) under which link 1 counts as at rest.
    slip_tolerance, slip_velocity: drift of link 2 (rad) or its speed (rad/s)
        in Stages 1b/2 that counts as a slip.
    final_tolerance: largest final joint error (rad) for "success".
    stage1a_timeout, stage1b_timeout, settle_timeout: s.
    wrap_joint1: move link 1 the shortest way round (s wrapped to (−π, π]).
    max_recoveries: slips after which Stage 1 is re-entered before FAULT.
    recovery_factor: after a slip the controller believes F2 = factor × (F2 − c): the elbow let go
        under at most the coupling F2 − c it was asked to bear. Every later stage uses that F2.
    stage2_profile: "paper" (constant ±α) or "time_optimal" (coupling at the bound throughout).
    feedforward: "zoh" (torque sampled at the period start, the paper) or
        "sampled_exact" (the profile's exact mean torque over the coming period).
    stage2_tracking: "open_loop" (the paper) or "feedback" (PID on the Stage-2 reference,
        its acceleration clamped to the coupling bound at the measured q̇1).
    tracking_bandwidth: natural frequency of the feedback, rad/s.
    tracking_reserve: with feedback, the fraction of the coupling bound F2 − c that the Stage-2
        profile leaves unused, so that corrections have room (the clamp still allows all of it).
    settle_tolerance: with feedback, |q1 − q1d| (rad) at which link 1 may stop.
    """

    law: str = "paper"
    a: float = 1.0 / 3.0
    gain: float = 1.0
    margin: float = 0.01
    deadband: float = 0.01
    effort_limit: float = 10.0
    q2_tolerance: float = 1e-4
    dq2_tolerance: float = 1e-3
    rest_velocity: float = 1e-4
    slip_tolerance: float = 1e-3
    slip_velocity: float = 0.02
    final_tolerance: float = 1e-2
    stage1a_timeout: float = 30.0
    stage1b_timeout: float = 10.0
    settle_timeout: float = 2.0
    wrap_joint1: bool = True
    max_recoveries: int = 0
    recovery_factor: float = 0.8
    stage2_profile: str = "paper"
    feedforward: str = "zoh"
    stage2_tracking: str = "open_loop"
    tracking_bandwidth: float = 3.0
    settle_tolerance: float = 1e-4
    tracking_reserve: float = 0.0

    def validate(self, model: ArmParams) -> None:
        """The controller's cross-field rules, for this belief of the arm: raises ConfigError naming the field.

        (Each field's own type and range is the parameter table's job: :mod:`underact2r_ros.params`.)
        """
        why = model.method_applies()
        if why:
            raise ConfigError("c2", why)
        if not 0.0 <= self.margin < model.F2:
            raise ConfigError("margin", f"must be in [0, F2={model.F2}) N m, got {self.margin!r}")
        if self.dq2_tolerance >= self.slip_velocity:
            raise ConfigError("dq2_tolerance", f"must be below slip_velocity={self.slip_velocity} rad/s, "
                                               f"got {self.dq2_tolerance!r}")
        for name, allowed in (("law", laws.LAWS), ("stage2_profile", profiles.PROFILES),
                              ("feedforward", FEEDFORWARDS), ("stage2_tracking", TRACKINGS)):
            if getattr(self, name) not in allowed:
                raise ConfigError(name, f"must be one of {', '.join(map(repr, allowed))}, "
                                        f"got {getattr(self, name)!r}")

    def tolerances(self) -> dict[str, float]:
        return {
            "q2_tolerance": self.q2_tolerance,
            "dq2_tolerance": self.dq2_tolerance,
            "rest_velocity": self.rest_velocity,
            "slip_tolerance": self.slip_tolerance,
            "final_tolerance": self.final_tolerance,
            "margin": self.margin,
            "deadband": self.deadband,
            "settle_tolerance": self.settle_tolerance,
        }

    def strategy(self) -> str:
        """One line naming every choice that changes the behaviour."""
        return (f"law={self.law} stage2_profile={self.stage2_profile} feedforward={self.feedforward} "
                f"stage2_tracking={self.stage2_tracking} max_recoveries={self.max_recoveries}")


class TwoStageController:
    """State machine of the Mahindrakar–Rao–Banavar method over a model of the arm.

    Args:
        model: the controller's belief of the arm (may differ from the plant).
        settings: tuning; validated by :mod:`underact2r_ros.params`.
    """

    def __init__(self, model: ArmParams, settings: ControllerSettings | None = None) -> None:
        self.model = model
        self.settings = settings or ControllerSettings()
        self.settings.validate(model)
        self.stage = Stage.IDLE
        self.outcome: Outcome | None = None
        self.goal: tuple[float, float] | None = None
        self.ee_tolerance: float | None = None
        self.profile: profiles.Profile | None = None
        self._t_stage = 0.0
        self._t_start = 0.0
        self._q2_hold = 0.0
        self._q10 = 0.0
        self.belief = model                  # the model in use: F2 lowered after each slip
        self._t_last: float | None = None
        self._h = 0.0                        # last sample interval, s (the period ahead is taken alike)
        self._integral = 0.0
        self._just_slipped = False
        self._stop_reason = ""

    # ---------------------------------------------------------------- public
    @property
    def busy(self) -> bool:
        return self.stage in ACTIVE

    def start(self, goal: tuple[float, float], t: float, x, ee_tolerance: float | None = None) -> Outcome:
        """Begin a move from measured state x = [q1, q2, dq1, dq2] at time t (s) to goal (q1d, q2d) rad.

        ee_tolerance (m), when given, is also required of the final end-effector error for success.
        """
        q1d, q2d = float(goal[0]), float(goal[1])
        if not (math.isfinite(q1d) and math.isfinite(q2d)):
            raise ValueError(f"goal must be finite, got {goal!r}")
        if self.busy:
            raise RuntimeError(f"controller is busy in {self.stage.value}")
        self.goal = (q1d, q2d)
        self.ee_tolerance = ee_tolerance
        self.profile = None
        self._t_start = float(t)
        self.belief = self.model
        self._integral = 0.0
        self.outcome = Outcome(
            law=self.settings.law,
            start=(float(x[0]), float(x[1])),
            goal=self.goal,
            tolerances=self.settings.tolerances(),
        )
        self._enter(Stage.STAGE1A, t)
        return self.outcome

    def cancel(self, t: float, reason: str = "cancelled on request") -> None:
        """Controlled stop: brake link 1 inside the friction cone until both links rest, then
        zero torque and outcome "cancelled" with the reason. A stop already under way goes on."""
        if self.busy and self.stage is not Stage.STOPPING:
            self._stop_reason = reason
            self._enter(Stage.STOPPING, t)

    def abort(self, t: float, reason: str) -> None:
        """End the move now: zero torque from now on, outcome "fault" with the reason."""
        if self.busy:
            self._fault(t, reason)

    def update(self, t: float, x) -> float:
        """Torque (N·m) to hold from t until the next sample, given x = [q1, q2, dq1, dq2]."""
        if not self.busy:
            return 0.0
        q1, q2, dq1, dq2 = (float(v) for v in x)
        if self._t_last is not None and t > self._t_last:
            self._h = t - self._t_last
        self._t_last = t
        if not all(math.isfinite(v) for v in (q1, q2, dq1, dq2)):
            self._fault(t, "measured state is not finite")
            return 0.0
        self._just_slipped = False
        tau = self._stage_torque(t, q1, q2, dq1, dq2)
        if not self.busy:
            return 0.0
        lim = self.settings.effort_limit
        tau = max(-lim, min(lim, tau))
        o = self.outcome
        o.peak_torque = max(o.peak_torque, abs(tau))
        if self.stage in (Stage.STAGE1B, Stage.STAGE2) and not self._just_slipped:
            o.max_coupling_ratio = max(o.max_coupling_ratio, self._coupling_ratio(tau, q2, dq1))
        return tau

    # --------------------------------------------------------------- stages
    def _stage_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        s, m = self.settings, self.belief
        q1d, q2d = self.goal
        if self.stage is Stage.STAGE1A:
            e = wrap_angle(q2 - q2d)
            if abs(e) <= s.q2_tolerance and abs(dq2) <= s.dq2_tolerance:
                self._enter(Stage.STAGE1B, t)
                self._q2_hold = q2
            elif t - self._t_stage > s.stage1a_timeout:
                self._fault(t, f"stage 1a did not converge within stage1a_timeout={s.stage1a_timeout} s")
                return 0.0
            else:
                v2 = laws.finite_time_v2(s.law, e, dq2, s.a, s.gain)
                return laws.pfl_torque(m, q2, dq1, dq2, v2)[0]

        if self.stage is Stage.RECOVER:
            return self._recover_torque(t, q1, q2, dq1, dq2)
        if self.stage is Stage.STOPPING:
            return self._stop_torque(t, q1, q2, dq1, dq2)

        if self._slipped(q2, dq2):
            return self._on_slip(t, q1, q2, dq1, dq2)

        if self.stage is Stage.STAGE1B:
            # Both links at rest: link 2 may still coast on what Stage 1a left it (<= dq2_tolerance).
            # Link 1 must not creep against the coming move either: Stage 2's feed-forward assumes its
            # Coulomb friction opposes the move, and a creep the other way would get 2 F1 too much
            # torque for a moment, enough to drag link 2. Inside the dead band it stops on its own.
            creeping_back = dq1 * self._stage2_distance(q1) < 0.0
            if abs(dq1) <= s.rest_velocity and abs(dq2) <= s.rest_velocity and not creeping_back:
                self._begin_stage2(t, q1, q2)
            elif not laws.brake_feasible(m, self._q2_hold, dq1, s.margin):
                cent = abs(centripetal(m, self._q2_hold)) * dq1 * dq1
                self._fault(
                    t,
                    f"braking infeasible: centripetal push c3|sin q2d|dq1^2 = {cent:.4g} N·m "
                    f">= F2 - c = {m.F2 - s.margin:.4g} N·m at dq1 = {dq1:.4g} rad/s",
                )
                return 0.0
            elif t - self._t_stage > s.stage1b_timeout:
                self._fault(t, f"link 1 did not stop within stage1b_timeout={s.stage1b_timeout} s")
                return 0.0
            else:
                return laws.brake_torque(m, self._q2_hold, dq1, s.margin, s.deadband)

        if self.stage is Stage.STAGE2:
            return self._stage2_torque(t, q1, q2, dq1, dq2)
        return 0.0

    def _stage2_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        s, m, prof = self.settings, self.belief, self.profile
        tt = t - self._t_stage
        h = self._h
        at_rest = abs(dq1) <= s.rest_velocity and abs(dq2) <= s.rest_velocity
        feedback = s.stage2_tracking == "feedback"
        if tt >= prof.T:
            error = self._q10 + prof.s - q1
            settled = not feedback or abs(error) <= s.settle_tolerance
            if (at_rest and settled) or tt >= prof.T + s.settle_timeout:
                self._finish(t, q1, q2)
                return 0.0
        exact = s.feedforward == "sampled_exact" and h > 0.0
        if not feedback:
            return prof.mean_torque(m, tt, tt + h) if exact else prof.torque(m, tt)
        # Feedback, acceleration clamped to the coupling bound at the measured speed. While the profile
        # runs: critically damped PD around the exact feed-forward. After it: PD to the goal plus an
        # integral that grows only while link 1 is stuck or creeping, to beat the friction a model error leaves.
        qr, wr, ar = prof.state(tt)
        if exact and tt < prof.T:
            ar = (prof.state(tt + h)[1] - wr) / h
        e = self._q10 + qr - q1
        wn = s.tracking_bandwidth
        a_cmd = ar + wn * wn * e + 2.0 * wn * (wr - dq1)
        if tt >= prof.T:
            if at_rest and abs(e) <= s.settle_tolerance:
                return 0.0
            if e * self._integral < 0.0:
                self._integral = 0.0
            # Integrate while link 1 approaches slower than half the PD's own pace (stuck or creeping).
            if dq1 * math.copysign(1.0, e) < 0.5 * wn * abs(e) and h > 0.0:
                self._integral += e * h
            a_cmd += wn ** 3 * self._integral
        m12 = mass_matrix(m, self._q2_hold)[1]
        cent = centripetal(m, self._q2_hold) * dq1 * dq1
        lim = m.F2 - s.margin
        a_cmd = max((-lim - cent) / m12, min((lim - cent) / m12, a_cmd))
        sg = math.copysign(1.0, dq1) if dq1 != 0.0 else (math.copysign(1.0, a_cmd) if a_cmd != 0.0 else 0.0)
        return joint1_torque(m, self._q2_hold, dq1, 0.0, a_cmd, 0.0, sg)

    def _recover_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """Bring link 1 to rest with the coupling at the lowered limit, then Stage 1 again."""
        s, m = self.settings, self.belief
        if abs(dq1) <= s.rest_velocity and abs(dq2) <= s.rest_velocity:
            self._enter(Stage.STAGE1A, t)
            return self._stage_torque(t, q1, q2, dq1, dq2)
        if t - self._t_stage > s.stage1b_timeout:
            self._fault(t, f"recovery did not bring the arm to rest within stage1b_timeout={s.stage1b_timeout} s")
            return 0.0
        return laws.brake_torque(m, q2, dq1, s.margin, s.deadband)

    def _stop_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """Cancel: the Stage-1b brake at the current q2 (link 2 sliding, if it is, stops on its own
        friction, since the coupling stays below F2 - c), then CANCELLED once both links rest."""
        s, m = self.settings, self.belief
        if abs(dq1) <= s.rest_velocity and abs(dq2) <= s.rest_velocity:
            self._end_cancelled(t, q1, q2)
            return 0.0
        if t - self._t_stage > s.stage1b_timeout:
            self._fault(t, f"{self._stop_reason}: the arm did not come to rest within "
                           f"stage1b_timeout={s.stage1b_timeout} s")
            return 0.0
        return laws.brake_torque(m, q2, dq1, s.margin, s.deadband)

    def _stage2_distance(self, q1: float) -> float:
        """Signed Stage-2 distance from q1 to the goal, rad (the shortest way round with wrap_joint1)."""
        d = self.goal[0] - q1
        return wrap_angle(d) if self.settings.wrap_joint1 else d

    def _begin_stage2(self, t: float, q1: float, q2: float) -> None:
        s, m = self.settings, self.belief
        q2d = q2  # where link 2 actually came to rest
        dist = self._stage2_distance(q1)
        margin = s.margin
        if s.stage2_tracking == "feedback" and s.tracking_reserve > 0.0:
            margin = m.F2 - (1.0 - s.tracking_reserve) * (m.F2 - s.margin)
        prof = profiles.plan_stage2(m, dist, q2d, margin, s.stage2_profile)
        o = self.outcome
        self._q10 = q1
        o.q10 = q1
        o.alpha = prof.state(1e-9 * prof.T)[2] if prof.T > 0.0 else 0.0
        o.stage2_time = prof.T
        o.stage2_case = prof.case or None
        self.profile = prof
        self._integral = 0.0
        if prof.T == 0.0 and s.stage2_tracking == "open_loop":
            self._finish(t, q1, q2)
            return
        self._enter(Stage.STAGE2, t)
        peak = prof.peak_torque(m)
        if peak > s.effort_limit:
            self._fault(t, f"stage 2 needs {peak:.4g} N·m, above effort_limit={s.effort_limit} N·m")

    def _slipped(self, q2: float, dq2: float) -> bool:
        s = self.settings
        return abs(wrap_angle(q2 - self._q2_hold)) > s.slip_tolerance or abs(dq2) > s.slip_velocity

    def _on_slip(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        o = self.outcome
        o.link2_slipped = True
        stage = self.stage.value
        self._just_slipped = True
        # It let go under at most the coupling we asked of it, F2 - c: believe less than that.
        lowered = (self.belief.F2 - self.settings.margin) * self.settings.recovery_factor
        if o.recoveries < self.settings.max_recoveries and lowered > self.settings.margin:
            o.recoveries += 1
            # The elbow's static friction is weaker than believed: ask less of it from now on.
            self.belief = self.belief.replace(F2=lowered)
            self._enter(Stage.RECOVER, t)
            return self._recover_torque(t, q1, q2, dq1, dq2)
        drift = wrap_angle(q2 - self._q2_hold)
        self._fault(t, f"link 2 slipped in {stage}: drift {drift:.3g} rad, dq2 {dq2:.3g} rad/s")
        return 0.0

    def _coupling_ratio(self, tau: float, q2: float, dq1: float) -> float:
        """|coupling torque| / F2 (of the model as configured) predicted for tau with link 2 still."""
        return abs(held_link2_coupling(self.belief, q2, dq1, tau)) / self.model.F2

    # ------------------------------------------------------------ bookkeeping
    def _enter(self, stage: Stage, t: float) -> None:
        o = self.outcome
        if o.stages and o.stages[-1].t_end is None:
            o.stages[-1].t_end = t
        self.stage = stage
        self._t_stage = t
        if stage in ACTIVE:
            o.stages.append(StageSpan(stage.value, t))

    def _fault(self, t: float, reason: str) -> None:
        self._enter(Stage.FAULT, t)
        o = self.outcome
        o.outcome = "fault"
        o.reason = reason
        o.maneuver_time = t - self._t_start

    def _final_error(self, q1: float, q2: float) -> tuple[float, float, float]:
        s, m = self.settings, self.model
        q1d, q2d = self.goal
        e1 = wrap_angle(q1 - q1d) if s.wrap_joint1 else q1 - q1d
        e2 = wrap_angle(q2 - q2d)
        xd, yd = forward_kinematics(m, q1d, q2d)
        x, y = forward_kinematics(m, q1, q2)
        return e1, e2, math.hypot(x - xd, y - yd)

    def _end_cancelled(self, t: float, q1: float, q2: float) -> None:
        self._enter(Stage.CANCELLED, t)
        o = self.outcome
        o.final_error = self._final_error(q1, q2)
        o.outcome = "cancelled"
        o.reason = self._stop_reason
        o.maneuver_time = t - self._t_start

    def _finish(self, t: float, q1: float, q2: float) -> None:
        s = self.settings
        o = self.outcome
        o.final_error = self._final_error(q1, q2)
        e1, e2, _ = o.final_error
        if max(abs(e1), abs(e2)) > s.final_tolerance:
            self._fault(
                t,
                f"final joint error ({e1:.3g}, {e2:.3g}) rad exceeds final_tolerance={s.final_tolerance} rad",
            )
            return
        if self.ee_tolerance is not None and o.final_error[2] > self.ee_tolerance:
            self._fault(t, f"final end-effector error {o.final_error[2]:.3g} m exceeds {self.ee_tolerance} m")
            return
        self._enter(Stage.DONE, t)
        o.outcome = "success"
        o.reason = ""
        o.maneuver_time = t - self._t_start
