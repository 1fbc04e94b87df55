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
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from underact2r_ros.control import laws, profiles
from underact2r_ros.control.estimation import ESTIMATORS, Estimate, make_estimator
from underact2r_ros.control.strategies import (
    FEEDFORWARDS,
    TRACKINGS,
    RecoveryPolicy,
    SlipMonitor,
    make_law,
    make_tracker,
)
from underact2r_ros.core.model import ArmParams, centripetal, forward_kinematics, held_link2_coupling, wrap_angle
from underact2r_ros.core.outcome import FaultKind, Outcome, Recorder
from underact2r_ros.core.sensors import VELOCITY_SOURCES, SensorModel
from underact2r_ros.errors import ConfigError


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


# Multiple of the velocity estimate's spread under which its sign is not trusted (Stage-2 feedback).
VELOCITY_BAND = 1.0

ACTIVE = (Stage.STAGE1A, Stage.STAGE1B, Stage.STAGE2, Stage.RECOVER, Stage.STOPPING)
ENDED = (Stage.DONE, Stage.FAULT, Stage.CANCELLED)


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
    sampled_law: the Stage-1a law designed for the sample period (no chatter near the target and its
        switching curve; :class:`~underact2r_ros.control.strategies.FiniteTimeLaw`), or (False) as printed.
    encoder_counts, position_noise, velocity_source: the sensors as the controller believes them
        (:class:`~underact2r_ros.core.sensors.SensorModel`); its thresholds are widened to them.
    estimator: ``auto`` (none for ideal sensors, else model), ``none``, ``model`` or ``lsq``
        (:mod:`underact2r_ros.control.estimation`).
    estimator_accel_noise: the model's acceleration uncertainty the ``model`` estimator allows, rad/s².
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
    sampled_law: bool = False
    encoder_counts: tuple[int, int] = (0, 0)
    position_noise: tuple[float, float] = (0.0, 0.0)
    velocity_source: str = "exact"
    estimator: str = "auto"
    estimator_accel_noise: float = 2.0

    def sensors(self) -> SensorModel:
        """The sensors as the controller believes them."""
        return SensorModel(tuple(self.encoder_counts), tuple(self.position_noise), self.velocity_source)

    def in_sensor_terms(self) -> dict[str, float]:
        """The position thresholds widened to what the sensors resolve (rad): a count and the noise's
        spread. q2_tolerance: Stage-1a exit; slip_tolerance: a drift of link 2 that noise alone cannot
        make (two counts and 6σ); settle_tolerance: how close link 1 can be known to settle. Ideal
        sensors leave them as set."""
        sm = self.sensors()
        r1, r2 = sm.resolution(0), sm.resolution(1)
        return {
            "q2_tolerance": max(self.q2_tolerance, r2 + 2.0 * sm.position_noise[1]),
            "slip_tolerance": max(self.slip_tolerance, 2.0 * r2 + 6.0 * sm.position_std(1)),
            "settle_tolerance": max(self.settle_tolerance, r1 + 2.0 * sm.position_noise[0]),
        }

    def validate(self, model: ArmParams) -> None:
        """The controller's cross-field rules, for this belief of the arm: raises ConfigError naming the field.

        (Each field's own type and range is the parameter table's job: :mod:`underact2r_ros.config.table`.)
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
                              ("feedforward", FEEDFORWARDS), ("stage2_tracking", TRACKINGS),
                              ("estimator", ESTIMATORS), ("velocity_source", VELOCITY_SOURCES)):
            if getattr(self, name) not in allowed:
                raise ConfigError(name, f"must be one of {', '.join(map(repr, allowed))}, "
                                        f"got {getattr(self, name)!r}")
        if self.estimator == "none" and self.velocity_source == "none":
            raise ConfigError("estimator", "must not be 'none' when velocity_source is 'none' (nothing would "
                                           "give the controller a velocity): use 'auto', 'model' or 'lsq'")
        self.sensors()  # its own checks (counts >= 0, noise >= 0)

    def tolerances(self) -> dict[str, float]:
        """The thresholds in force (position ones in the sensor's terms: :meth:`in_sensor_terms`)."""
        tol = self.in_sensor_terms()
        return {
            "q2_tolerance": tol["q2_tolerance"],
            "dq2_tolerance": self.dq2_tolerance,
            "rest_velocity": self.rest_velocity,
            "slip_tolerance": tol["slip_tolerance"],
            "final_tolerance": self.final_tolerance,
            "margin": self.margin,
            "deadband": self.deadband,
            "settle_tolerance": tol["settle_tolerance"],
        }

    def strategy(self) -> str:
        """One line naming every choice that changes the behaviour."""
        text = (f"law={self.law} stage2_profile={self.stage2_profile} feedforward={self.feedforward} "
                f"stage2_tracking={self.stage2_tracking} max_recoveries={self.max_recoveries}")
        sm = self.sensors()
        if self.sampled_law:
            text += " sampled_law=true"
        if not sm.ideal:
            text += f" estimator={self.estimator} (sensors: {sm.describe()})"
        return text


class TwoStageController:
    """State machine of the Mahindrakar–Rao–Banavar method over a model of the arm.

    It decides the stage; the strategies chosen from the settings (:mod:`underact2r_ros.control.strategies`:
    Stage-1a law, Stage-2 tracker, slip monitor, recovery policy) give the torque, and a
    :class:`~underact2r_ros.core.outcome.Recorder` keeps the Outcome.

    Args:
        model: the controller's belief of the arm (may differ from the plant).
        settings: tuning; checked by ``settings.validate(model)``.
    """

    def __init__(self, model: ArmParams, settings: ControllerSettings | None = None) -> None:
        self.model = model
        self.settings = s = settings or ControllerSettings()
        s.validate(model)
        self.leg = 0                         # index of the leg under way (0 .. len(waypoints))
        self.leg_gains: tuple[float, ...] = (1.0,)
        self._set_law()
        sensors = s.sensors()
        self._estimator = make_estimator(s.estimator, model, sensors, s.estimator_accel_noise)
        self._est = Estimate((0.0, 0.0, 0.0, 0.0))
        self._tau = 0.0
        tol = s.in_sensor_terms()  # thresholds in the sensor's terms
        self._q2_tolerance = tol["q2_tolerance"]
        self._tracker = make_tracker(s, tol["settle_tolerance"])
        self._slip = SlipMonitor(tol["slip_tolerance"], s.slip_velocity)
        self._recovery = RecoveryPolicy(s.max_recoveries, s.recovery_factor, s.margin)
        self.stage = Stage.IDLE
        self.recorder: Recorder | None = None
        self.goal: tuple[float, float] | None = None
        self.waypoints: tuple[float, ...] = ()
        self._place_all = False              # the last leg is Stage 1 only too
        self.ee_tolerance: float | None = None
        self.profile: profiles.Profile | None = None
        self.belief = model                  # the model in use: F2 lowered after each slip
        self._t_stage = 0.0
        self._t_last: float | None = None
        self._h = 0.0                        # last sample interval, s (the period ahead is taken alike)
        self._stop_reason = ""
        self._just_slipped = False

    # ---------------------------------------------------------------- public
    @property
    def busy(self) -> bool:
        return self.stage in ACTIVE

    @property
    def outcome(self) -> Outcome | None:
        return self.recorder.outcome if self.recorder is not None else None

    def start(self, goal: tuple[float, float], t: float, x, ee_tolerance: float | None = None,
              waypoints: Sequence[float] = (), place_only: bool = False,
              leg_gains: Sequence[float] = ()) -> Outcome:
        """Begin a move from measured state x = [q1, q2, dq1, dq2] at time t (s) to goal (q1d, q2d) rad.

        ee_tolerance (m), when given, is also required of the final end-effector error for success.
        waypoints: elbow angles q2 (rad) to place link 2 at first, one leg each: Stage 1a to the
        waypoint, Stage 1b brakes link 1 wherever it is, then the next leg; the last leg is the
        two-stage move to the goal (see planner.py). place_only: the last leg too ends after Stage 1b,
        link 1 wherever it stopped (the goal's q1 is then ignored; the planner predicts legs so).
        leg_gains: per leg, a factor on the Stage-1a law's gain (default 1 for every leg): a quicker
        Stage 1a builds up less link-1 speed against link 2's friction near the fold.
        """
        q1d, q2d = float(goal[0]), float(goal[1])
        if not (math.isfinite(q1d) and math.isfinite(q2d)):
            raise ValueError(f"goal must be finite, got {goal!r}")
        wps = tuple(float(w) for w in waypoints)
        if not all(math.isfinite(w) for w in wps):
            raise ValueError(f"waypoints must be finite, got {waypoints!r}")
        if self.busy:
            raise RuntimeError(f"controller is busy in {self.stage.value}")
        self.goal = (q1d, q2d)
        gains = tuple(float(g) for g in leg_gains) or (1.0,) * (len(wps) + 1)
        if len(gains) != len(wps) + 1 or not all(math.isfinite(g) and g > 0.0 for g in gains):
            raise ValueError(f"leg_gains must be {len(wps) + 1} factors > 0, got {leg_gains!r}")
        self.waypoints = wps
        self.leg_gains = gains
        self.leg = 0
        self._place_all = bool(place_only)
        self._set_law()
        self.ee_tolerance = ee_tolerance
        self.profile = None
        self.belief = self.model
        self.recorder = Recorder(self.settings.law, (float(x[0]), float(x[1])), self.goal,
                                 self.settings.tolerances())
        self._tau = 0.0
        self._est = self._estimator.start(t, x)
        self._enter(Stage.STAGE1A, t)
        self.recorder.leg(0, t, self._leg_q2)
        return self.outcome

    def _set_law(self) -> None:
        s = self.settings
        self._law = make_law(s.law, s.a, s.gain * self.leg_gains[self.leg], s.sampled_law)

    @property
    def legs(self) -> int:
        """Legs of the move under way: the waypoints and the goal."""
        return len(self.waypoints) + 1

    @property
    def _place_only(self) -> bool:
        return self.leg < len(self.waypoints) or self._place_all

    @property
    def _leg_q2(self) -> float:
        """The elbow angle the current leg places link 2 at (rad)."""
        return self.waypoints[self.leg] if self.leg < len(self.waypoints) else self.goal[1]

    def cancel(self, t: float, reason: str = "cancelled on request") -> None:
        """Controlled stop: brake link 1 inside the friction cone until both links rest, then
        zero torque and outcome "cancelled" with the reason. A stop already under way goes on."""
        if self.busy and self.stage is not Stage.STOPPING:
            self._stop_reason = reason
            self._enter(Stage.STOPPING, t)

    def abort(self, t: float, reason: str, kind: FaultKind = FaultKind.ABORTED) -> None:
        """End the move now: zero torque from now on, outcome "fault" with the reason."""
        if self.busy:
            self._fault(t, kind, reason)

    def update(self, t: float, x) -> float:
        """Torque (N·m) to hold from t until the next sample, given x = [q1, q2, dq1, dq2]."""
        if not self.busy:
            return 0.0
        y = tuple(float(v) for v in x)
        if self._t_last is not None and t > self._t_last:
            self._h = t - self._t_last
        self._t_last = t
        # Velocities may be absent (NaN) when an estimator, not the sensor, supplies them.
        needed = y if self._estimator.name == "none" else y[:2]
        if not all(math.isfinite(v) for v in needed):
            self._fault(t, FaultKind.NOT_FINITE, "measured state is not finite")
            return 0.0
        self._est = est = self._estimator.update(t, y, self._tau)
        q1, q2, dq1, dq2 = est.x
        self._just_slipped = False
        tau = self._stage_torque(t, q1, q2, dq1, dq2)
        if not self.busy:
            self._tau = 0.0
            return 0.0
        lim = self.settings.effort_limit
        tau = max(-lim, min(lim, tau))
        self._tau = tau
        # The coupling ratio counts while link 2 is meant to be held, not on the sample a slip was seen.
        held = self.stage in (Stage.STAGE1B, Stage.STAGE2) and not self._just_slipped
        self.recorder.torque(tau, self._coupling_ratio(tau, q2, dq1) if held else None)
        return tau

    # --------------------------------------------------------------- stages
    def _stage_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        s, m = self.settings, self.belief
        if self.stage is Stage.STAGE1A:
            e = wrap_angle(q2 - self._leg_q2)
            if abs(e) <= self._q2_tolerance and self._still_enough(dq2):
                self._enter(Stage.STAGE1B, t)
                self._slip.hold(q2)
            elif t - self._t_stage > s.stage1a_timeout:
                return self._fault(t, FaultKind.STAGE1A_TIMEOUT,
                                   f"stage 1a did not converge within stage1a_timeout={s.stage1a_timeout} s")
            else:
                return laws.pfl_torque(m, q2, dq1, dq2, self._law(e, dq2, self._h))[0]

        if self.stage is Stage.RECOVER:
            return self._recover_torque(t, q1, q2, dq1, dq2)
        if self.stage is Stage.STOPPING:
            return self._stop_torque(t, q1, q2, dq1, dq2)

        # A speed test only as sharp as the speed estimate: slip_velocity, or 4 spreads of the estimate.
        if self._slip.slipped(q2, dq2, 4.0 * self._estimator.velocity_std(1)):
            return self._on_slip(t, q1, q2, dq1, dq2)

        if self.stage is Stage.STAGE1B:
            return self._stage1b_torque(t, q1, q2, dq1, dq2)
        if self.stage is Stage.STAGE2:
            return self._stage2_torque(t, q1, q2, dq1, dq2)
        return 0.0

    def _stage1b_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        s, m, q2_hold = self.settings, self.belief, self._slip.q2_hold
        # Both links at rest: link 2 may still coast on what Stage 1a left it (<= dq2_tolerance).
        # Link 1 must not creep against the coming move either: Stage 2's feed-forward assumes its
        # Coulomb friction opposes the move, and a creep the other way would get 2 F1 too much
        # torque for a moment, enough to drag link 2. Inside the dead band it stops on its own.
        creeping_back = dq1 * self._stage2_distance(q1) < 0.0
        if self._at_rest(dq1, dq2) and not creeping_back:
            if self._place_only and self.leg == len(self.waypoints):  # place_only: done where link 1 stopped
                self.goal = (q1, self.goal[1])
                self._finish(t, q1, q2)
                return 0.0
            if self._place_only:
                # A waypoint leg ends at rest wherever link 1 stopped: the next leg's Stage 1a begins.
                self.leg += 1
                self._set_law()
                self._enter(Stage.STAGE1A, t)
                self.recorder.leg(self.leg, t, self._leg_q2)
                return self._stage_torque(t, q1, q2, dq1, dq2)
            self._begin_stage2(t, q1, q2)
            return self._stage2_torque(t, q1, q2, dq1, dq2) if self.stage is Stage.STAGE2 else 0.0
        if not laws.brake_feasible(m, q2_hold, dq1, s.margin):
            cent = abs(centripetal(m, q2_hold)) * dq1 * dq1
            return self._fault(t, FaultKind.BRAKING_INFEASIBLE,
                               f"braking infeasible: centripetal push c3|sin q2d|dq1^2 = {cent:.4g} N·m "
                               f">= F2 - c = {m.F2 - s.margin:.4g} N·m at dq1 = {dq1:.4g} rad/s")
        if t - self._t_stage > s.stage1b_timeout:
            return self._fault(t, FaultKind.STAGE1B_TIMEOUT,
                               f"link 1 did not stop within stage1b_timeout={s.stage1b_timeout} s")
        return laws.brake_torque(m, q2_hold, dq1, s.margin, s.deadband)

    def _stage2_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        tt = t - self._t_stage
        at_rest = self._at_rest(dq1, dq2)
        if self._tracker.done(tt, q1, at_rest):
            self._finish(t, q1, q2)
            return 0.0
        return self._tracker.torque(self.belief, tt, self._h, q1, dq1, at_rest, self._est.stuck[0])

    def _recover_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """Bring link 1 to rest with the coupling at the lowered limit, then Stage 1 again."""
        s, m = self.settings, self.belief
        if self._at_rest(dq1, dq2):
            self._enter(Stage.STAGE1A, t)
            return self._stage_torque(t, q1, q2, dq1, dq2)
        if t - self._t_stage > s.stage1b_timeout:
            return self._fault(t, FaultKind.RECOVERY_TIMEOUT, "recovery did not bring the arm to rest within "
                                                              f"stage1b_timeout={s.stage1b_timeout} s")
        return laws.brake_torque(m, q2, dq1, s.margin, s.deadband)

    def _stop_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """Cancel: the Stage-1b brake at the current q2 (link 2 sliding, if it is, stops on its own
        friction, since the coupling stays below F2 - c), then CANCELLED once both links rest."""
        s, m = self.settings, self.belief
        if self._at_rest(dq1, dq2):
            self._enter(Stage.CANCELLED, t)
            self.recorder.end(t, "cancelled", self._stop_reason, final_error=self._final_error(q1, q2))
            return 0.0
        if t - self._t_stage > s.stage1b_timeout:
            return self._fault(t, FaultKind.STOP_TIMEOUT, f"{self._stop_reason}: the arm did not come to rest "
                                                          f"within stage1b_timeout={s.stage1b_timeout} s")
        return laws.brake_torque(m, q2, dq1, s.margin, s.deadband)

    def _at_rest(self, dq1: float, dq2: float) -> bool:
        """Both links at rest: known stuck (the estimator's evidence), or slower than rest_velocity."""
        if self._estimator.name != "none":
            # An estimated speed near zero says little (the estimate lags a creep); the stuck test says it.
            return self._est.stuck[0] and self._est.stuck[1]
        r = self.settings.rest_velocity
        return abs(dq1) <= r and abs(dq2) <= r

    def _still_enough(self, dq2: float) -> bool:
        """Stage-1a exit on link 2's speed: stuck (the estimator's confirmed evidence), or under
        dq2_tolerance."""
        return self._est.stuck[1] or abs(dq2) <= self.settings.dq2_tolerance

    def _stage2_distance(self, q1: float) -> float:
        """Signed Stage-2 distance from q1 to the goal, rad (the shortest way round with wrap_joint1);
        0 in a leg that has no Stage 2."""
        if self._place_only:
            return 0.0
        d = self.goal[0] - q1
        return wrap_angle(d) if self.settings.wrap_joint1 else d

    def _begin_stage2(self, t: float, q1: float, q2: float) -> None:
        s, m = self.settings, self.belief
        q2d = q2  # where link 2 actually came to rest
        margin = self._tracker.planning_margin(m, s.margin)
        prof = profiles.plan_stage2(m, self._stage2_distance(q1), q2d, margin, s.stage2_profile)
        alpha = prof.state(1e-9 * prof.T)[2] if prof.T > 0.0 else 0.0
        self.recorder.stage2(q1, alpha, prof.T, prof.case or None)
        self.profile = prof
        self._tracker.begin(prof, q1, self._slip.q2_hold)
        self._tracker.velocity_band = VELOCITY_BAND * self._estimator.velocity_std(0)
        if prof.T == 0.0 and not self._tracker.feedback:
            self._finish(t, q1, q2)
            return
        self._enter(Stage.STAGE2, t)
        peak = prof.peak_torque(m)
        if peak > s.effort_limit:
            self._fault(t, FaultKind.EFFORT_LIMIT,
                        f"stage 2 needs {peak:.4g} N·m, above effort_limit={s.effort_limit} N·m")

    def _on_slip(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        stage = self.stage.value
        self._just_slipped = True
        lowered = self._recovery.lowered(self.belief, self.outcome.recoveries)
        self.recorder.slip(recovered=lowered is not None)
        if lowered is not None:
            # The elbow's static friction is weaker than believed: ask less of it from now on.
            self.belief = lowered
            self._enter(Stage.RECOVER, t)
            return self._recover_torque(t, q1, q2, dq1, dq2)
        drift = self._slip.drift(q2)
        return self._fault(t, FaultKind.LINK2_SLIPPED,
                           f"link 2 slipped in {stage}: drift {drift:.3g} rad, dq2 {dq2:.3g} rad/s")

    def _coupling_ratio(self, tau: float, q2: float, dq1: float) -> float:
        """|coupling torque| / F2 (of the model as configured) predicted for tau with link 2 still."""
        return abs(held_link2_coupling(self.belief, q2, dq1, tau)) / self.model.F2

    # ------------------------------------------------------------ bookkeeping
    def _enter(self, stage: Stage, t: float) -> None:
        self.stage = stage
        self._t_stage = t
        self.recorder.enter(stage.value, t, stage in ACTIVE)

    def _fault(self, t: float, kind: FaultKind, reason: str) -> float:
        """FAULT with zero torque from now on; returns that torque, 0."""
        self._enter(Stage.FAULT, t)
        self.recorder.end(t, "fault", reason, kind)
        return 0.0

    def _final_error(self, q1: float, q2: float) -> tuple[float, float, float]:
        s, m = self.settings, self.model
        q1d, q2d = self.goal
        e1 = wrap_angle(q1 - q1d) if s.wrap_joint1 else q1 - q1d
        e2 = wrap_angle(q2 - q2d)
        xd, yd = forward_kinematics(m, q1d, q2d)
        x, y = forward_kinematics(m, q1, q2)
        return e1, e2, math.hypot(x - xd, y - yd)

    def _finish(self, t: float, q1: float, q2: float) -> None:
        s = self.settings
        err = self._final_error(q1, q2)
        e1, e2, ee = err
        if max(abs(e1), abs(e2)) > s.final_tolerance:
            self._enter(Stage.FAULT, t)
            self.recorder.end(t, "fault", f"final joint error ({e1:.3g}, {e2:.3g}) rad exceeds "
                                          f"final_tolerance={s.final_tolerance} rad", FaultKind.FINAL_ERROR, err)
        elif self.ee_tolerance is not None and ee > self.ee_tolerance:
            self._enter(Stage.FAULT, t)
            self.recorder.end(t, "fault", f"final end-effector error {ee:.3g} m exceeds {self.ee_tolerance} m",
                              FaultKind.END_EFFECTOR_ERROR, err)
        else:
            self._enter(Stage.DONE, t)
            self.recorder.end(t, "success", "", None, err)
