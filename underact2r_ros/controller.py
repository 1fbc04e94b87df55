"""The two-stage point-to-point controller as a pure state machine (SPEC §3).

Feed it the measured state, get the torque to hold until the next sample:

    ctrl = TwoStageController(model, settings)
    ctrl.start(goal=(q1d, q2d), t=t0, x=x0)
    tau = ctrl.update(t, x)      # x = [q1, q2, dq1, dq2] in rad, rad/s

It never sees the plant, so it runs unchanged against hardware. Stages:
IDLE → STAGE1A (place link 2 at q2d by partial feedback linearisation)
→ STAGE1B (brake link 1, link 2 held by static friction) → STAGE2 (move link 1
with link 2 held) → DONE, or FAULT (zero torque, with a reason).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum

from . import laws
from .model import ArmParams, forward_kinematics, mass_matrix, wrap_angle
from .outcome import Outcome, StageSpan


class Stage(str, Enum):
    IDLE = "IDLE"
    STAGE1A = "STAGE1A"
    STAGE1B = "STAGE1B"
    STAGE2 = "STAGE2"
    DONE = "DONE"
    FAULT = "FAULT"


ACTIVE = (Stage.STAGE1A, Stage.STAGE1B, Stage.STAGE2)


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

    def tolerances(self) -> dict[str, float]:
        return {
            "q2_tolerance": self.q2_tolerance,
            "dq2_tolerance": self.dq2_tolerance,
            "rest_velocity": self.rest_velocity,
            "slip_tolerance": self.slip_tolerance,
            "final_tolerance": self.final_tolerance,
            "margin": self.margin,
            "deadband": self.deadband,
        }


class TwoStageController:
    """State machine of the Mahindrakar–Rao–Banavar method over a model of the arm.

    Args:
        model: the controller's belief of the arm (may differ from the plant).
        settings: tuning; validated by :mod:`underact2r_ros.params`.
    """

    def __init__(self, model: ArmParams, settings: ControllerSettings | None = None) -> None:
        self.model = model
        self.settings = settings or ControllerSettings()
        if not 0.0 <= self.settings.margin < model.F2:
            raise ValueError(f"margin must be in [0, F2={model.F2}) N·m, got {self.settings.margin}")
        self.stage = Stage.IDLE
        self.outcome: Outcome | None = None
        self.goal: tuple[float, float] | None = None
        self.ee_tolerance: float | None = None
        self.profile: laws.Stage2Profile | None = None
        self._t_stage = 0.0
        self._t_start = 0.0
        self._q2_hold = 0.0
        self._q1_at_stage2 = 0.0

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
        self.outcome = Outcome(
            law=self.settings.law,
            start=(float(x[0]), float(x[1])),
            goal=self.goal,
            tolerances=self.settings.tolerances(),
        )
        self._enter(Stage.STAGE1A, t)
        return self.outcome

    def cancel(self, t: float, reason: str = "cancelled") -> None:
        """Stop the move: zero torque from now on, outcome "fault" with the reason."""
        if self.busy:
            self._fault(t, reason)

    def update(self, t: float, x) -> float:
        """Torque (N·m) to hold from t until the next sample, given x = [q1, q2, dq1, dq2]."""
        if not self.busy:
            return 0.0
        q1, q2, dq1, dq2 = (float(v) for v in x)
        if not all(math.isfinite(v) for v in (q1, q2, dq1, dq2)):
            self._fault(t, "measured state is not finite")
            return 0.0
        tau = self._stage_torque(t, q1, q2, dq1, dq2)
        if not self.busy:
            return 0.0
        lim = self.settings.effort_limit
        tau = max(-lim, min(lim, tau))
        o = self.outcome
        o.peak_torque = max(o.peak_torque, abs(tau))
        if self.stage in (Stage.STAGE1B, Stage.STAGE2):
            o.max_coupling_ratio = max(o.max_coupling_ratio, self._coupling_ratio(tau, q2, dq1))
        return tau

    # --------------------------------------------------------------- stages
    def _stage_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        s, m = self.settings, self.model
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

        if self._slipped(q2, dq2):
            return self._on_slip(t, q1, q2, dq1, dq2)

        if self.stage is Stage.STAGE1B:
            if abs(dq1) <= s.rest_velocity:
                self._begin_stage2(t, q1)
            elif not laws.brake_feasible(m, self._q2_hold, dq1, s.margin):
                cent = m.c3 * abs(math.sin(self._q2_hold)) * dq1 * dq1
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
            tau_t = t - self._t_stage
            prof = self.profile
            if tau_t >= prof.T and abs(dq1) <= s.rest_velocity and abs(dq2) <= s.rest_velocity:
                self._finish(t, q1, q2)
                return 0.0
            if tau_t >= prof.T + s.settle_timeout:
                self._finish(t, q1, q2)
                return 0.0
            return prof.torque(m, tau_t)
        return 0.0

    def _begin_stage2(self, t: float, q1: float) -> None:
        s, m = self.settings, self.model
        q1d, _ = self.goal
        q2d = self._q2_hold
        dist = wrap_angle(q1d - q1) if s.wrap_joint1 else q1d - q1
        prof = laws.plan_stage2(m, dist, q2d, s.margin)
        o = self.outcome
        o.q10 = q1
        o.alpha = prof.alpha
        o.stage2_time = prof.T
        o.stage2_case = prof.case or None
        self.profile = prof
        if prof.T == 0.0:
            self._finish(t, q1, self.outcome.goal[1] + wrap_angle(q2d - self.outcome.goal[1]))
            return
        m11, _, _ = mass_matrix(m, q2d)
        peak = m11 * abs(prof.alpha) + m.F1 + m.b1 * abs(prof.alpha) * 0.5 * prof.T
        if peak > s.effort_limit:
            self._enter(Stage.STAGE2, t)
            self._fault(t, f"stage 2 needs {peak:.4g} N·m, above effort_limit={s.effort_limit} N·m")
            return
        self._enter(Stage.STAGE2, t)

    def _slipped(self, q2: float, dq2: float) -> bool:
        s = self.settings
        return abs(wrap_angle(q2 - self._q2_hold)) > s.slip_tolerance or abs(dq2) > s.slip_velocity

    def _on_slip(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        o = self.outcome
        o.link2_slipped = True
        stage = self.stage.value
        if o.recoveries < self.settings.max_recoveries:
            o.recoveries += 1
            self._enter(Stage.STAGE1A, t)
            return self._stage_torque(t, q1, q2, dq1, dq2)
        drift = wrap_angle(q2 - self._q2_hold)
        self._fault(t, f"link 2 slipped in {stage}: drift {drift:.3g} rad, dq2 {dq2:.3g} rad/s")
        return 0.0

    def _coupling_ratio(self, tau: float, q2: float, dq1: float) -> float:
        """|coupling torque| / F2 the model predicts for tau with link 2 still."""
        m = self.model
        m11, m12, _ = mass_matrix(m, q2)
        if dq1 != 0.0:
            ddq1 = (tau - math.copysign(m.F1, dq1) - m.b1 * dq1) / m11
        elif abs(tau) > m.F1:
            ddq1 = (tau - math.copysign(m.F1, tau)) / m11
        else:
            ddq1 = 0.0
        coupling = m12 * ddq1 + m.c3 * math.sin(q2) * dq1 * dq1
        return abs(coupling) / m.F2 if m.F2 > 0.0 else math.inf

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

    def _finish(self, t: float, q1: float, q2: float) -> None:
        s, m = self.settings, self.model
        q1d, q2d = self.goal
        e1 = wrap_angle(q1 - q1d) if s.wrap_joint1 else q1 - q1d
        e2 = wrap_angle(q2 - q2d)
        xd, yd = forward_kinematics(m, q1d, q2d)
        x, y = forward_kinematics(m, q1, q2)
        o = self.outcome
        o.final_error = (e1, e2, math.hypot(x - xd, y - yd))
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


def with_settings(ctrl: TwoStageController, **changes) -> TwoStageController:
    """A fresh controller with the same model and some settings changed."""
    return TwoStageController(ctrl.model, replace(ctrl.settings, **changes))
