"""The two-stage point-to-point controller as a pure state machine (docs/DESIGN.md §3).

Feed it the measured state, get the torque to hold until the next sample:

    ctrl = TwoStageController(model, settings)
    ctrl.start(goal=(q1d, q2d), t=t0, x=x0)
    tau = ctrl.update(t, x)      # x = [q1, q2, dq1, dq2] in rad, rad/s

It never sees the plant, so it runs unchanged against hardware. Stages:
IDLE → (SETTLE: on a tilted belief, from a start where link 2 cannot rest, link 1 is held and link 2 let
settle under gravity) → STAGE1A (place link 2 at q2d by partial feedback linearisation; or, in a planned coast,
COAST: link 1 throws link 2 and holds, and link 2 coasts to rest at q2d)
→ STAGE1B (brake link 1, link 2 held by static friction) → STAGE2 (move link 1
with link 2 held) → DONE, or FAULT (zero torque, with a reason). With
``max_recoveries`` > 0 a slip of link 2 leads to RECOVER (brake link 1 with a
lowered coupling limit) and back to STAGE1A; with ``max_releases`` > 0 a Stage 1b whose
brake cannot keep link 2 (or keeps it but will not stop link 1 in time) lets link 2 go on
purpose: RECOVER brakes link 1 freely, then STAGE1A again. ``cancel`` is a controlled stop:
STOPPING (brake link 1 inside the friction cone until both links rest) → CANCELLED;
``abort`` ends a move at once with zero torque (FAULT).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

from underact2r_ros.control import laws, profiles
from underact2r_ros.control.coast import Coast
from underact2r_ros.control.disturbance import Adaptation
from underact2r_ros.control.drive_predictor import DrivePredictor
from underact2r_ros.control.estimation import Estimate, make_estimator
from underact2r_ros.control.gravity_profile import Unholdable, stage2_or_swing
from underact2r_ros.control.legs import Legs
from underact2r_ros.control.lifecycle import MoveLifecycle, Stage
from underact2r_ros.control.settings import ControllerSettings, move_settings
from underact2r_ros.control.strategies import (
    LastMotion,
    OpenLoopTracker,
    RecoveryPolicy,
    SlipMonitor,
    StopClock,
    at_rest,
    make_tracker,
)
from underact2r_ros.core.interfaces import Replan
from underact2r_ros.core.model import ArmParams, State, finite, gravity, held_link2_coupling, wrap_angle
from underact2r_ros.core.native import mypyc_attr
from underact2r_ros.core.outcome import FaultKind, Outcome, Recorder

# Multiple of the velocity estimate's spread under which its sign is not trusted (Stage-2 feedback).
VELOCITY_BAND: Final = 1.0
# A settle (link 2 left to swing to rest under gravity) may take this many stage1b_timeouts: 5-12 s at a 1° tilt.
SETTLE_SPANS: Final = 2.0


def falling(model: ArmParams, q1: float, q2: float) -> bool:
    """Whether gravity on link 2 (a tilted base) at (q1, q2) rad is beyond what its static friction holds at rest."""
    return abs(gravity(model, q1, q2)[1]) >= model.static2


def _finite_goal(goal: tuple[float, float]) -> tuple[float, float]:
    q1d, q2d = float(goal[0]), float(goal[1])
    if not (math.isfinite(q1d) and math.isfinite(q2d)):
        raise ValueError(f"goal must be finite, got {goal!r}")
    return q1d, q2d


def _move_parts(s: ControllerSettings) -> tuple[float, OpenLoopTracker, SlipMonitor, RecoveryPolicy]:
    """What a move's settings set up: the Stage-1a exit tolerance (rad), the Stage-2 tracker, the slip monitor and
    the recovery policy, thresholds in the sensor's terms."""
    tol = s.in_sensor_terms()
    return (tol.q2_tolerance, make_tracker(s, tol.settle_tolerance), SlipMonitor(tol.slip_tolerance, s.slip_velocity),
            RecoveryPolicy(s.max_recoveries, s.recovery_factor, s.margin))


def _settling(settings: ControllerSettings, model: ArmParams, x: State) -> tuple[FaultKind, str] | None:
    """A move that starts where link 2 cannot rest settles first (settle_start): Stage 1a from there would chase a
    falling link 2, so link 1 is held (the brake of a link 2 let go) until both rest. The fault a settle that does
    not end stands for, or None."""
    if settings.settle_start and falling(model, float(x[0]), float(x[1])):
        return FaultKind.RECOVERY_TIMEOUT, "link 2 cannot rest where the move starts (tilted base)"
    return None


def _stage1b_trouble(m: ArmParams, s: ControllerSettings, q2_hold: float, q1: float, dq1: float, clock: StopClock,
                     t: float, t_stage: float) -> tuple[FaultKind, str] | None:
    """Why Stage 1b (begun at t_stage, s) cannot go on braking at t: no brake keeps link 2 at q2_hold (rad), or the
    one that does will not stop link 1 in time (the clock); None while it can."""
    feasible = laws.brake_feasible(m, q2_hold, dq1, s.margin, q1=q1)
    if not feasible:
        return FaultKind.BRAKING_INFEASIBLE, laws.brake_infeasible_reason(m, q2_hold, dq1, s.margin, q1=q1)
    if clock.expired(t, dq1, t_stage, s.stage1b_timeout):
        return FaultKind.STAGE1B_TIMEOUT, clock.reason("link 1 did not stop", 1.0, s.stage1b_timeout)
    return None


def _finite(y: tuple[float, float, float, float], *, velocities: bool) -> bool:
    """Whether the measured positions, and the velocities when no estimator supplies them (they may be NaN then),
    are finite."""
    if not (finite(y[0]) and finite(y[1])):
        return False
    return not velocities or (finite(y[2]) and finite(y[3]))


@mypyc_attr(allow_interpreted_subclasses=True)
class TwoStageController(MoveLifecycle):
    """State machine of the Mahindrakar–Rao–Banavar method over ``model``, the controller's belief of the arm (it
    may differ from the plant), tuned by ``settings`` (checked by ``settings.validate(model)``). It decides the stage;
    the strategies the settings choose (:mod:`underact2r_ros.control.strategies`) give the torque, and a
    :class:`~underact2r_ros.core.outcome.Recorder` keeps the Outcome."""

    def __init__(self, model: ArmParams, settings: ControllerSettings | None = None) -> None:
        s = settings or ControllerSettings()
        s.validate(model)
        super().__init__(model, s)
        sensors = s.sensors()
        self._estimator = make_estimator(s.estimator, model, sensors, s.estimator_accel_noise)
        self._motion = LastMotion(estimated=self._estimator.name != "none")  # ideal sensors read an exact rest
        self._stop_clock = StopClock(s.stop_grace)
        self._est, self._tau = Estimate((0.0, 0.0, 0.0, 0.0)), 0.0
        self._adapt = Adaptation.for_sensors(model, s, sensors.ideal)
        self._drive = DrivePredictor(model, s.drive_delay, s.drive_lag)
        self._configured = s
        self._q2_tolerance, self._tracker, self._slip, self._recovery = _move_parts(s)
        self.profile: profiles.Profile | None = None
        self._t_last: float | None = None
        self._h, self._just_slipped = 0.0, False  # the last sample interval (s: the period ahead is taken alike)
        self._released: tuple[FaultKind, str] | None = None  # link 2 let go on purpose: the fault it stands in for

    def start(self, goal: tuple[float, float], t: float, x: State, ee_tolerance: float | None = None, *,
              waypoints: Sequence[float] = (), place_only: bool = False,
              leg_gains: Sequence[float] = (), replan: Replan | None = None, via: float | None = None,
              coast: Coast | None = None) -> Outcome:
        """Begin a move from measured state x = [q1, q2, dq1, dq2] at time t (s) to goal (q1d, q2d) rad;
        ee_tolerance (m), when given, is also required of the final end-effector error for success.
        waypoints, place_only, leg_gains, via, coast: a planned move's legs
        (:meth:`~underact2r_ros.control.legs.Legs.of`).
        replan: plans the rest of the move again on a revised belief (settings ``disturbance_replan``; revision.py).
        """
        q1d, q2d = _finite_goal(goal)
        legs = Legs.of(waypoints, leg_gains, place_only, via, coast)
        if self.busy:
            raise RuntimeError(f"controller is busy in {self.stage.value}")
        self.goal = (q1d, q2d)
        self.settings = s = move_settings(self._configured, self.model, self.goal)
        self._q2_tolerance, self._tracker, self._slip, self._recovery = _move_parts(s)
        self.ee_tolerance = ee_tolerance
        self.profile, self.belief = None, self.model
        self.recorder = Recorder(s.law, (float(x[0]), float(x[1])), self.goal, s.tolerances())
        self._tau, self._stop_clock = 0.0, StopClock(self.settings.stop_grace)
        self._released = _settling(self.settings, self.model, x)
        self._est = self._estimator.start(t, (float(x[0]), float(x[1]), float(x[2]), float(x[3])))
        self._adapt.start()
        self._revision.start(replan, self.settings.disturbance_replan)
        self._drive.reset(t)
        self._take_legs(legs, float(x[1]))
        self._begin_leg(t, 0, self._stage1(t, float(x[0])) if self._released is None else Stage.SETTLE)
        return self._rec.outcome

    def update(self, t: float, x: State) -> float:
        """Torque (N·m) to hold from t until the next sample, given x = [q1, q2, dq1, dq2]."""
        if not self.busy:
            return 0.0
        y = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))  # a fixed tuple: unboxed when compiled
        if self._t_last is not None and t > self._t_last:
            self._h = t - self._t_last
        self._t_last = t
        if not _finite(y, velocities=not self._motion.estimated):  # (estimated: an estimator other than "none")
            return self._fault(t, FaultKind.NOT_FINITE, "measured state is not finite")
        self._est = est = self._estimator.update(t, y, self._tau)
        held = self._drive.applied(t, self._tau)  # the mean torque the joint felt over the last period
        # The torque the belief misses, adopted; not in a stop, whose brake at a sliding elbow the observer misreads.
        self.belief, why = self._adapt.update(t, est.x, held, self.belief, self.stage is not Stage.STOPPING,
                                              y, self.stage in (Stage.STAGE1A, Stage.COAST))
        revise = "" if why else self._revision.due(self.stage in (Stage.STAGE1A, Stage.STAGE1B), self.model,
                                                    self.belief, self._adapt.observer)
        if revise:
            self.cancel(t, revise)
        # Decided on the state the arm will be in when the command arrives (the estimate itself with no delay).
        (q1, q2, dq1, dq2), then = self._drive.predict(t, est.x)
        self._just_slipped = False
        tau = self._fault(t, FaultKind.UNMODELLED_TORQUE, why) if why else self._stage_torque(t, q1, q2, dq1, dq2)
        lim = self.settings.effort_limit
        self._tau = tau = max(-lim, min(lim, self._drive.command(t, tau, self._h, then))) if self.busy else 0.0
        self._drive.sent(t, tau)
        if not self.busy:
            return 0.0
        # |coupling| / F2 (configured model) predicted for tau while link 2 is meant held, not on a slip's sample
        holding = self.stage in (Stage.STAGE1B, Stage.STAGE2) and not self._just_slipped
        ratio = abs(held_link2_coupling(self.belief, q2, dq1, tau)) / self.model.F2 if holding else None
        self._rec.torque(tau, ratio)
        return tau

    # --------------------------------------------------------------- stages
    def _stage_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        s, m = self.settings, self.belief
        if self.stage is Stage.COAST:
            return self._coast_torque(t, q1, q2, dq1, dq2)
        if self.stage is Stage.STAGE1A:
            e = wrap_angle(q2 - self._leg_q2)
            # Exit on link 2's speed: stuck (the estimator's confirmed evidence), or under dq2_tolerance.
            if abs(e) <= self._q2_tolerance and (self._est.stuck[1] or abs(dq2) <= s.dq2_tolerance):
                self._enter(Stage.STAGE1B, t)
                self._slip.hold(q2)
            elif t - self._t_stage > s.stage1a_timeout:
                return self._fault(t, FaultKind.STAGE1A_TIMEOUT,
                                   f"stage 1a did not converge within stage1a_timeout={s.stage1a_timeout} s")
            else:
                return laws.pfl_torque(m, q2, dq1, dq2, self._law(e, dq2, self._h), q1=q1)[0]

        if self.stage is Stage.RECOVER or self.stage is Stage.SETTLE:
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
        # Both links at rest (link 2 may still coast on what Stage 1a left it, <= dq2_tolerance), link 1 not creeping
        # against the coming move: Stage 2 takes its friction as opposing it, 2 F1 too much, enough to drag link 2.
        creeping_back = dq1 * self._stage2_distance(q1) < 0.0
        if self._at_rest(dq1, dq2) and not creeping_back:
            if self._place_only and self.leg == self._legs.count - 1:  # place_only: done where link 1 stopped
                self.goal = (q1, self._target[1])
                self._finish(t, q1, q2)
                return 0.0
            if self._place_only:
                # A waypoint leg ends at rest wherever link 1 stopped: the next leg's Stage 1a begins.
                self._begin_leg(t, self.leg + 1)
                return self._stage_torque(t, q1, q2, dq1, dq2)
            self._begin_stage2(t, q1, q2)
            return self._stage2_torque(t, q1, q2, dq1, dq2) if self.stage is Stage.STAGE2 else 0.0
        # No brake keeps link 2 here, or the one that does won't stop link 1 in time: let it go (max_releases).
        trouble = _stage1b_trouble(m, s, q2_hold, q1, dq1, self._stop_clock, t, self._t_stage)
        if trouble is not None:
            if self._rec.outcome.releases >= s.max_releases:
                return self._fault(t, trouble[0], trouble[1])
            self._rec.release()
            self._released = trouble
            self._enter(Stage.RECOVER, t)
            return self._recover_torque(t, q1, q2, dq1, dq2)
        return self._brake(t, q1, q2_hold, dq1, FaultKind.STAGE1B_TIMEOUT, "link 1 did not stop")

    def _coast_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """The coast (control/coast.py), then Stage 2 from where both links rest (no length at the goal's q1)."""
        run = self._coast
        assert run is not None
        tau = run.torque(self.belief, t, q1, q2, dq1, dq2, at_rest=self._at_rest(dq1, dq2),
                         stuck2=self._est.stuck[1] or dq2 == 0.0)
        late = run.late(t, self.settings.stage1a_timeout)
        if late or not run.done:
            return self._fault(t, FaultKind.STAGE1A_TIMEOUT, late) if late else tau
        self._slip.hold(q2)
        if abs(self._stage2_distance(q1)) <= self.settings.in_sensor_terms().settle_tolerance:
            # Link 1 already rests at the goal: no Stage 2 moves it, so link 2 need only bear gravity (Fs2 holds it).
            self._end_stage2(t, q1, q2)
            return 0.0
        self._begin_stage2(t, q1, q2)
        return self._stage2_torque(t, q1, q2, dq1, dq2) if self.stage is Stage.STAGE2 else 0.0

    def _stage2_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        tt = t - self._t_stage
        at_rest = self._at_rest(dq1, dq2)
        if self._tracker.done(tt, q1, at_rest):
            return self._stage_torque(t, q1, q2, dq1, dq2) if self._end_stage2(t, q1, q2) else 0.0
        return self._tracker.torque(self.belief, tt, self._h, q1, dq1, at_rest, self._est.stuck[0])

    def _recover_torque(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        """Bring link 1 to rest (the coupling at the lowered limit, or link 2 let go: released), then Stage 1 again;
        a settle so too, once link 2 rests where it holds (a pre-move then holds the elbow where it came to rest)."""
        settle = self.stage is Stage.SETTLE
        if self._at_rest(dq1, dq2) and not (settle and falling(self.belief, q1, q2)):
            self._released, self._via_q2 = None, q2 if settle else self._via_q2
            self._enter(self._stage1(t, q1), t)
            return self._stage_torque(t, q1, q2, dq1, dq2)
        if self._released is not None:  # named for the fault it stood in for, and that its own stop did not end
            kind, why = self._released
            return self._brake(t, q1, q2, dq1, kind, f"{why}; link 2 let go to stop link 1, and the arm did not rest",
                               SETTLE_SPANS if settle else 1.0)
        return self._brake(t, q1, q2, dq1, FaultKind.RECOVERY_TIMEOUT, "recovery did not bring the arm to rest")

    def _brake(self, t: float, q1: float, q2: float, dq1: float, kind: FaultKind, what: str,
               spans: float = 1.0) -> float:
        """The Stage-1b brake at q2 (rad), or FAULT kind once spans of it are spent and it is not slowing (StopClock)"""
        s, m = self.settings, self.belief
        if self._stop_clock.expired(t, dq1, self._t_stage, spans * s.stage1b_timeout):
            return self._fault(t, kind, self._stop_clock.reason(what, spans, s.stage1b_timeout))
        sign = self._motion.direction(dq1, self._t_stage)  # an estimated rest may be a creep: brake it as one
        return laws.brake_torque(m, q2, dq1, s.margin, s.deadband, q1=q1, stop_friction=s.stop_friction(m),
                                 direction=sign, free=self._released is not None, steady=s.steady_brake)

    def _at_rest(self, dq1: float, dq2: float) -> bool:
        """Both links at rest (:func:`~underact2r_ros.control.strategies.at_rest`)."""
        return at_rest(self._estimator.name, self._est.stuck, dq1, dq2, self.settings.rest_velocity)

    def _begin_stage2(self, t: float, q1: float, q2: float) -> None:
        s, m = self.settings, self.belief
        margins = (self._tracker.planning_margin(m, s.margin), s.margin)
        try:  # at q2, where link 2 came to rest; from a band that holds it but not its goal's, a swing
            prof, to = stage2_or_swing(m, q1, self._target[0] if self._via is None else self._via,
                                       self._stage2_distance(q1), q2, margins, s.stage2_profile, turn=s.wrap_joint1,
                                       swing=not self._swung and s.wrap_joint1, effort_limit=s.effort_limit)
        except Unholdable as exc:
            self._fault(t, FaultKind.UNHOLDABLE, str(exc))
            return
        self._swing_to, self._swung = to, self._swung or to is not None
        alpha = prof.state(1e-9 * prof.T)[2] if prof.T > 0.0 else 0.0
        self._rec.stage2(q1, alpha, prof.T, prof.case or None)
        self.profile = prof
        self._tracker.begin(prof, q1, self._slip.q2_hold)
        self._tracker.velocity_band = VELOCITY_BAND * self._estimator.velocity_std(0)
        if prof.T == 0.0 and not self._tracker.feedback:
            self._end_stage2(t, q1, q2)
            return
        self._enter(Stage.STAGE2, t)
        why = prof.effort_reason(m, s.effort_limit)
        if why:
            self._fault(t, FaultKind.EFFORT_LIMIT, why)

    def _on_slip(self, t: float, q1: float, q2: float, dq1: float, dq2: float) -> float:
        stage = self.stage.value
        self._just_slipped = True
        lowered = self._recovery.lowered(self.belief, self._rec.outcome.recoveries)
        self._rec.slip(recovered=lowered is not None)
        if lowered is not None:
            # The elbow's static friction is weaker than believed: ask less of it from now on.
            self.belief = lowered
            self._enter(Stage.RECOVER, t)
            return self._recover_torque(t, q1, q2, dq1, dq2)
        return self._fault(t, FaultKind.LINK2_SLIPPED,
                           f"link 2 slipped in {stage}: drift {self._slip.drift(q2):.3g} rad, dq2 {dq2:.3g} rad/s")
