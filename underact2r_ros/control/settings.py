"""The two-stage controller's settings: every tuning choice, with the cross-field rules that need the
controller's belief of the arm. (Each field's own type and range is the parameter table's job.)"""

from __future__ import annotations

from dataclasses import dataclass, replace

from underact2r_ros.control import laws, profiles
from underact2r_ros.control.estimation import ESTIMATORS
from underact2r_ros.control.strategies import FEEDFORWARDS, TRACKINGS
from underact2r_ros.core.model import ArmParams, gravity
from underact2r_ros.core.native import picklable
from underact2r_ros.core.sensors import VELOCITY_SOURCES, SensorModel
from underact2r_ros.errors import ConfigError

# What robust vetting does with a goal no plan holds on every perturbed arm (planning/robust.py).
VET_POLICIES = ("require", "prefer")


@dataclass(frozen=True)
class SensorTerms:
    """Position thresholds in the sensor's terms (rad). q2_tolerance: Stage-1a exit; slip_tolerance: a drift
    of link 2 that noise alone cannot make (two counts and 6σ); settle_tolerance: how close link 1 can be
    known to settle."""

    q2_tolerance: float
    slip_tolerance: float
    settle_tolerance: float


@dataclass(frozen=True)
class ControllerSettings:
    """Tuning of the two-stage controller.

    law: "paper" (v2 as printed) or "bhat_bernstein" (exact finite-time law).
    a: Bhat–Bernstein exponent, 0 < a < 1. gain: time scale λ of the Stage-1a law.
    margin: c, friction margin kept in Stages 1b and 2 (N·m), 0 <= c < F2.
    goal_margin_share: where gravity on link 2 at the goal (a tilted belief) leaves less room than c below its static
        level, the whole move keeps only this share of that room as its margin (:func:`move_settings`); 0: such a goal
        keeps c, and no stop can end there (the planner refuses it).
    deadband: ε, Stage-1b velocity dead band (rad/s).
    stop_stiction: inside the dead band, 0 coasts at zero torque (the paper); a ratio >= 1 brakes to rest under
        a torque that keeps link 2 held while joint 1's friction rises up to stop_stiction × F1 as it stops (or
        to the belief's static level Fs1, if higher), and holds link 1 against gravity there
        (:func:`~underact2r_ros.control.laws.stop_torque`).
    steady_brake: the Stage-1b brake (and a stop's) decelerates link 1 only as hard as it can down to rest, never
        counting on a centripetal push that vanishes as link 1 slows, so its torque does not fall
        (:func:`~underact2r_ros.control.laws.steady_push`): for a drive the belief does not know.
    settle_start: a move from a start where the belief's gravity on link 2 is beyond its static friction (a tilted
        base) first holds link 1 and lets link 2 swing to rest (SETTLE), then begins its legs from that rest.
    effort_limit: largest |τ| commanded (N·m).
    q2_tolerance, dq2_tolerance: Stage-1a exit, |q2 − q2d| (rad) and |q̇2| (rad/s).
    rest_velocity: |q̇1| (rad/s) under which link 1 counts as at rest.
    slip_tolerance, slip_velocity: drift of link 2 (rad) or its speed (rad/s)
        in Stages 1b/2 that counts as a slip.
    final_tolerance: largest final joint error (rad) for "success".
    stage1a_timeout, stage1b_timeout, settle_timeout: s.
    stop_grace: once stage1b_timeout is spent, a brake to rest still slowing steadily goes on while it would rest
        within this many times it (:class:`~underact2r_ros.control.strategies.StopClock`); 1 = a fixed limit.
    wrap_joint1: move link 1 the shortest way round (s wrapped to (−π, π]).
    max_recoveries: slips after which Stage 1 is re-entered before FAULT.
    max_releases: times a move may let link 2 go on purpose where the Stage-1b brake turns infeasible (what already
        pushes on link 2 uses up F2 − c, so stopping link 1 drags it whatever the brake does) or, holding link 2,
        will not stop link 1 in time (stop_grace): link 1 is stopped (RECOVER) and the leg placed again from Stage 1a.
        0 = FAULT (braking_infeasible, stage1b_timeout) at once; a release whose stop does not end faults so too. A plan
        never counts on it: the planner's rollouts run with 0.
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
    disturbance_adapt: estimate the torque the belief misses while the joints slide, as a tilted base's gravity, and
        take it into the belief (:mod:`underact2r_ros.control.disturbance`).
    disturbance_limit: fault once the missed torque exceeds this on link 2 (N·m; this × F1/F2 on link 1), with the
        reason "unmodelled torque ... identify the arm"; 0 = never. With sensors that are not ideal the observer is
        off, and the limit is checked on link 2's own equation over each Stage-1a slide
        (:mod:`underact2r_ros.control.slide_check`), on link 2 only.
    disturbance_replan: with disturbance_adapt, in a move started with a replanner (planned moves offline): once
        the belief adopts a tilt in Stage 1, link 1 is brought to rest and the rest of the move is planned again on
        the revised belief (:mod:`underact2r_ros.control.revision`).
    drive_delay, drive_lag: the drive as the controller believes it (s): each torque is decided on the state the
        arm will be in when it arrives, predicted through the model and the lagged torques in flight
        (:mod:`underact2r_ros.control.drive_predictor`).
    vet_uncertainty: robust vetting (:mod:`underact2r_ros.planning.robust`): a plan is kept only if it also succeeds
        on arms with each parameter this fraction off the belief, the drive delay one period off and its lag
        doubled; 0 = on the belief only.
    vet_policy: ``require`` (a goal with no plan that holds on every perturbed arm is refused, naming the arm that
        broke it) or ``prefer`` (then the plan that succeeds on the belief is kept, marked fragile with that reason).
    """

    law: str = "paper"
    a: float = 1.0 / 3.0
    gain: float = 1.0
    margin: float = 0.01
    goal_margin_share: float = 0.0
    deadband: float = 0.01
    stop_stiction: float = 0.0
    steady_brake: bool = False
    settle_start: bool = True
    effort_limit: float = 10.0
    q2_tolerance: float = 1e-4
    dq2_tolerance: float = 1e-3
    rest_velocity: float = 1e-4
    slip_tolerance: float = 1e-3
    slip_velocity: float = 0.02
    final_tolerance: float = 1e-2
    stage1a_timeout: float = 30.0
    stage1b_timeout: float = 10.0
    stop_grace: float = 2.0
    settle_timeout: float = 2.0
    wrap_joint1: bool = True
    max_recoveries: int = 0
    max_releases: int = 0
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
    disturbance_adapt: bool = False
    disturbance_limit: float = 0.0
    disturbance_replan: bool = False
    drive_delay: float = 0.0
    drive_lag: float = 0.0
    vet_uncertainty: float = 0.0
    vet_policy: str = "require"

    def stop_friction(self, model: ArmParams) -> float | None:
        """The most joint 1's friction is taken to rise to as it stops (N·m), or None: coast."""
        if not self.stop_stiction:
            return None
        return max(model.static1, self.stop_stiction * model.F1)

    def sensors(self) -> SensorModel:
        """The sensors as the controller believes them."""
        return SensorModel(tuple(self.encoder_counts), tuple(self.position_noise),  # type: ignore[arg-type]
                           self.velocity_source)  # (SensorModel checks the lengths itself)

    def in_sensor_terms(self) -> SensorTerms:
        """The position thresholds widened to what the sensors resolve (rad): a count and the noise's
        spread. Ideal sensors leave them as set."""
        sm = self.sensors()
        r1, r2 = sm.resolution(0), sm.resolution(1)
        return SensorTerms(
            q2_tolerance=max(self.q2_tolerance, r2 + 2.0 * sm.position_noise[1]),
            slip_tolerance=max(self.slip_tolerance, 2.0 * r2 + 6.0 * sm.position_std(1)),
            settle_tolerance=max(self.settle_tolerance, r1 + 2.0 * sm.position_noise[0]),
        )

    def validate(self, model: ArmParams) -> None:
        """The controller's cross-field rules, for this belief of the arm: raises ConfigError naming the field.

        (Each field's own type and range is the parameter table's job: :mod:`underact2r_ros.config.table`.)
        """
        why = model.method_applies()
        if why:
            raise ConfigError("c2", why)
        if not 0.0 <= self.margin < model.F2:
            raise ConfigError("margin", f"must be in [0, F2={model.F2}) N m, got {self.margin!r}")
        if self.stop_stiction != 0.0 and self.stop_stiction < 1.0:
            raise ConfigError("stop_stiction", f"must be 0 (coast) or >= 1 (a ratio of static to Coulomb friction), "
                                               f"got {self.stop_stiction!r}")
        if self.dq2_tolerance >= self.slip_velocity:
            raise ConfigError("dq2_tolerance", f"must be below slip_velocity={self.slip_velocity} rad/s, "
                                               f"got {self.dq2_tolerance!r}")
        for name, allowed in (("law", laws.LAWS), ("stage2_profile", profiles.PROFILES),
                              ("feedforward", FEEDFORWARDS), ("stage2_tracking", TRACKINGS),
                              ("estimator", ESTIMATORS), ("velocity_source", VELOCITY_SOURCES),
                              ("vet_policy", VET_POLICIES)):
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
            "q2_tolerance": tol.q2_tolerance,
            "dq2_tolerance": self.dq2_tolerance,
            "rest_velocity": self.rest_velocity,
            "slip_tolerance": tol.slip_tolerance,
            "final_tolerance": self.final_tolerance,
            "margin": self.margin,
            "deadband": self.deadband,
            "settle_tolerance": tol.settle_tolerance,
        }

    def strategy(self) -> str:
        """One line naming every choice that changes the behaviour."""
        text = (f"law={self.law} stage2_profile={self.stage2_profile} feedforward={self.feedforward} "
                f"stage2_tracking={self.stage2_tracking} max_recoveries={self.max_recoveries}")
        sm = self.sensors()
        if self.stop_stiction:
            text += f" stop_stiction={self.stop_stiction:g}"
        if self.steady_brake:
            text += " steady_brake=true"
        if not self.settle_start:
            text += " settle_start=false"
        if self.goal_margin_share:
            text += f" goal_margin_share={self.goal_margin_share:g}"
        if self.drive_delay or self.drive_lag:
            text += f" drive_delay={self.drive_delay:g} drive_lag={self.drive_lag:g}"
        if self.vet_uncertainty:
            text += f" vet_uncertainty={self.vet_uncertainty:g} vet_policy={self.vet_policy}"
        if self.disturbance_adapt or self.disturbance_limit:
            text += f" disturbance_adapt={str(self.disturbance_adapt).lower()} limit={self.disturbance_limit:g}"
        if self.disturbance_replan:
            text += " disturbance_replan=true"
        if self.sampled_law:
            text += " sampled_law=true"
        if not sm.ideal:
            text += f" estimator={self.estimator} (sensors: {sm.describe()})"
        return text


picklable(SensorTerms, ControllerSettings)


def move_settings(settings: ControllerSettings, model: ArmParams, goal: tuple[float, float]) -> ControllerSettings:
    """The settings one move to goal (rad) runs with: with goal_margin_share > 0, where gravity on link 2 at the goal
    leaves less room below its static level than the margin c, the margin is that share of the room (N·m), for the
    whole move (its stops and Stage 2 alike); otherwise the settings as they are. The result has no share of its
    own, so that a move planned with it runs alike."""
    if settings.goal_margin_share <= 0.0:
        return settings
    room = model.static2 - abs(gravity(model, goal[0], goal[1])[1])
    # Only where c itself leaves no stop at the goal: a goal with room for c keeps c, as without the share.
    margin = settings.goal_margin_share * room if 0.0 < room < settings.margin else settings.margin
    return replace(settings, margin=margin, goal_margin_share=0.0)
