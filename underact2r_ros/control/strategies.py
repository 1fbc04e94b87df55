"""The controller's strategies, each chosen once from the settings (ROS-free).

- Stage-1a law: ``paper`` (as printed) or ``bhat_bernstein``: (e, ė) → v2 (rad/s²);
- Stage-2 tracker: ``zoh`` / ``sampled_exact`` feed-forward, open loop or ``feedback``;
- slip monitor: when link 2, meant to be held, counts as slipped;
- recovery policy: what to believe of F2 after a slip, and whether to try again.

:class:`~underact2r_ros.control.controller.TwoStageController` is the state machine that
asks them; new strategies plug in through the registries here (``LAWS``,
``FEEDFORWARDS``, ``TRACKINGS``), which the parameter table reads its choices from.
Angles in rad, velocities in rad/s, torques in N·m, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from underact2r_ros.control import laws, profiles
from underact2r_ros.core.model import ArmParams, joint1_load, joint1_torque, mass_matrix, wrap_angle
from underact2r_ros.core.native import picklable


# ---------------------------------------------------------------- Stage-1a laws
class FiniteTimeLaw:
    """The Stage-1a law named ``name`` ("paper" or "bhat_bernstein") with exponent a and time-scale gain λ,
    as printed or (``sampled``) designed for the sample period.

    Both laws are v = −λ² (sign(w)|w|^a + sign(φ)|φ|^p), w = ė/λ, φ = e + (3/5 or 1/(2−a)) sign(w)|w|^(2−a)
    (p = 1/3 for "paper", a/(2 − a) for "bhat_bernstein"). Their fractional powers have unbounded slope at
    0, so a loop that holds v for a period h overshoots: near w = 0 (once h λ |w|^a > |w|) and across the
    switching curve φ = 0 (once a period's change of φ exceeds φ itself), and the torque alternates every
    period (chatter; with encoder noise, noise amplified without bound). ``sampled`` replaces each power
    by its chord below the size at which one period would overshoot by half: the law is unchanged
    outside, and inside it contracts by at least half per period instead of chattering.
    Call (e rad, ė rad/s, h s) -> v2 rad/s² (it keeps no state).
    """

    def __init__(self, name: str, a: float, gain: float, sampled: bool = False) -> None:
        if name not in laws.LAWS:
            raise ValueError(f"law must be one of {laws.LAWS}, got {name!r}")
        self.name, self.gain, self.sampled = name, gain, sampled
        self.a = 1.0 / 3.0 if name == "paper" else a
        self.p = 1.0 / 3.0 if name == "paper" else a / (2.0 - a)
        self.k = 0.6 if name == "paper" else 1.0 / (2.0 - a)

    def __call__(self, e: float, de: float, h: float = 0.0) -> float:
        if not (self.sampled and h > 0.0):
            return laws.finite_time_v2(self.name, e, de, self.a, self.gain)
        lam, a, p = self.gain, self.a, self.p
        w = de / lam
        phi = e + self.k * _chord(w, 2.0 - a, 0.0)
        # (math.pow, not `**`: the same C pow on these positive bases, unboxed when compiled.)
        # w: w_{k+1} = w_k − h λ sign(w)|w|^a overshoots below (h λ)^(1/(1−a)); the chord at twice that halves w.
        w0 = math.pow(2.0 * h * lam, 1.0 / (1.0 - a))
        # φ moves by dφ/dė · h · v per period, dφ/dė = |w|^(1−a)/λ; its term λ²|φ|^p overshoots below φ0.
        g = math.pow(max(abs(w), w0), 1.0 - a) / lam
        phi0 = max(math.pow(2.0 * lam * lam * h * g, 1.0 / (1.0 - p)), math.pow(lam * h, 2.0 / (1.0 - p)))
        return -lam * lam * (_chord(w, a, w0) + _chord(phi, p, phi0))


def _chord(x: float, p: float, x0: float) -> float:
    """sign(x)|x|^p, replaced below |x| = x0 by the line through 0 and (x0, x0^p)."""
    if abs(x) >= x0:
        return laws._spow(x, p)
    y: float = x * math.pow(x0, p - 1.0)
    return y


def make_law(name: str, a: float, gain: float, sampled: bool = False) -> FiniteTimeLaw:
    """The Stage-1a law named ``name`` with its exponent a and time-scale gain, as printed or sampled."""
    return FiniteTimeLaw(name, a, gain, sampled)


# ---------------------------------------------------------------- Stage-2 trackers
FEEDFORWARDS = ("zoh", "sampled_exact")
TRACKINGS = ("open_loop", "feedback")
# Link 1 stalled at the cone's bound (static friction above what the belief holds, where gravity on link 2 leaves
# the cone little push): after STALL_TIME s the torque along the push is ramped at BREAKAWAY_RAMP N·m/s, up to a
# share of the margin c over k = m12/m11. While link 1 is held that torque does not reach link 2; once it breaks
# away the extra coupling is k times the ramp, so at most BREAKAWAY_SHARE·c beyond the cone's F2 − c.
STALL_TIME: Final = 0.2
BREAKAWAY_RAMP: Final = 0.1
BREAKAWAY_SHARE: Final = 0.75
# Inside the velocity band, the push against link 1's known motion is kept below this share of the belief's
# Coulomb level, which the real static level (≥ Coulomb) holds against: so the motion cannot reverse unseen.
NO_REVERSAL: Final = 0.9


class OpenLoopTracker:
    """The profile's feed-forward alone (the paper): sampled at the period start (zoh), or its exact
    mean over the coming period (sampled_exact). Done once the profile has ended and the arm rests."""

    feedback = False
    velocity_band = 0.0  # rad/s: the feedback tracker's trust in the velocity's sign; unused open loop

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

    def torque(self, m: ArmParams, tt: float, h: float, q1: float, dq1: float, at_rest: bool,
               stuck: bool = False) -> float:
        prof = self.profile
        q10 = self.q10
        return prof.mean_torque(m, tt, tt + h, q10=q10) if self.exact and h > 0.0 else prof.torque(m, tt, q10=q10)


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
        # |q̇1| (rad/s) under which the estimate cannot be trusted with its sign (0: exact velocities)
        self.velocity_band = 0.0
        self._from_rest = False
        self._moving = 0.0  # the sign link 1 was last seen moving with, beyond the band (0: at rest, or unknown)
        self._stall = 0.0  # s link 1 has stalled at the cone's bound
        self._ramp = 0.0  # N·m added to the torque beyond the bound, signed along the push (see STALL_TIME)

    def planning_margin(self, model: ArmParams, margin: float) -> float:
        if self.reserve > 0.0:
            return model.F2 - (1.0 - self.reserve) * (model.F2 - margin)
        return margin

    def begin(self, profile: profiles.Profile, q10: float, q2_hold: float) -> None:
        super().begin(profile, q10, q2_hold)
        self.integral = 0.0
        self._from_rest = False
        self._moving = 0.0
        self._stall = self._ramp = 0.0

    def done(self, tt: float, q1: float, at_rest: bool) -> bool:
        prof = self.profile
        if tt < prof.T:
            return False
        settled = abs(self.q10 + prof.s - q1) <= self.settle_tolerance
        return (at_rest and settled) or tt >= prof.T + self.settle_timeout

    def torque(self, m: ArmParams, tt: float, h: float, q1: float, dq1: float, at_rest: bool,
               stuck: bool = False) -> float:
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
            a_cmd += math.pow(wn, 3.0) * self.integral
        mm = mass_matrix(m, self.q2_hold)  # indexed, not unpacked into `_`: compiled, `_` boxes what it takes
        m11, m12 = mm[0], mm[1]
        cent = laws.held_push(m, self.q2_hold, dq1, q1)  # centripetal, and gravity at the measured attitude
        lim = m.F2 - self.margin
        a_free = a_cmd
        a_cmd = max((-lim - cent) / m12, min((lim - cent) / m12, a_cmd))
        # A slow estimate's sign is in doubt where link 1 may reverse: as the reference slows to its
        # stop, and in the settling after it. Not while the reference drives it away from rest, nor
        # right after a breakaway from (confirmed) rest while it is pushed along: it moves the way
        # it is pushed, until past the band.
        band = self.velocity_band
        if stuck:
            self._from_rest = True
        elif abs(dq1) >= band or a_cmd * dq1 < 0.0:
            self._from_rest = False
        # Last seen moving beyond the band (its sign trusted), link 1 goes on that way or stops, as long as
        # the torque cannot break it away backwards from rest: inside the band the push against the motion is
        # kept under NO_REVERSAL of Coulomb, so the direction stays known until a confirmed stop.
        if stuck:
            self._moving = 0.0
        elif abs(dq1) >= band and dq1 != 0.0:
            self._moving = math.copysign(1.0, dq1)
        moving = self._moving if abs(dq1) < band else 0.0
        extra = self._breakaway(h, a_free, a_cmd, abs(dq1) <= band, abs(m11 / m12))
        if self._stall > STALL_TIME:
            # Pushed at the bound this long without moving, link 1 is held or moves the way it is pushed: a
            # slide against the push would have stopped.
            self._from_rest = True
        if tt < prof.T:
            # Pushed along the move, link 1 moves along it or stays: it cannot be going back.
            along = ar * prof.s
            doubt = along < 0.0 or (along == 0.0 and not self._from_rest)
        else:
            doubt = not self._from_rest
        if moving:  # (never while stuck: a confirmed stop clears the direction above)
            return self._known_direction_torque(m, q1, dq1, a_cmd, m11, moving) + extra
        if abs(dq1) < band and not stuck and doubt:
            hold = 0.0 if m.textbook else joint1_load(m, q1, self.q2_hold)
            return hold + self._robust_torque(m, m11, m12, cent, lim, dq1, a_cmd)
        sg = math.copysign(1.0, dq1) if dq1 != 0.0 else (math.copysign(1.0, a_cmd) if a_cmd != 0.0 else 0.0)
        return joint1_torque(m, self.q2_hold, dq1, 0.0, a_cmd, 0.0, sg, q1=q1) + extra

    def _known_direction_torque(self, m: ArmParams, q1: float, dq1: float, a_cmd: float, m11: float,
                                moving: float) -> float:
        """Inside the band, link 1 last seen moving with sign ``moving``: the torque that slides it along at
        a_cmd (in the cone), with the push against the motion under NO_REVERSAL of Coulomb, so that it cannot
        break away backwards from rest. Once the estimate is at rest the push along is kept under that share
        too: the model then holds link 1 with friction left over, and can confirm the stop."""
        base = joint1_torque(m, self.q2_hold, dq1, 0.0, 0.0, 0.0, 0.0, q1=q1)  # all but inertia and friction
        f1 = joint1_torque(m, self.q2_hold, dq1, 0.0, 0.0, 0.0, 1.0, q1=q1) - base
        push = moving * m11 * a_cmd + f1  # along the motion
        cap = math.inf if dq1 != 0.0 else NO_REVERSAL * m.F1
        return base + moving * max(-NO_REVERSAL * m.F1, min(cap, push))

    def _breakaway(self, h: float, a_free: float, a_cmd: float, stalled: bool, inertia_ratio: float) -> float:
        """The torque (N·m) to add along the push while link 1 stalls with the push at the cone's bound
        (a_free, rad/s², asked beyond the bound a_cmd); inertia_ratio = m11/m12. See STALL_TIME. Once link 1
        moves, the ramp decays at the rate it grew: just past the breakaway, the Stribeck friction is still
        near its static level, and dropping the ramp at once would stop link 1 again within a count."""
        if h <= 0.0:
            return 0.0
        if a_cmd * self._ramp < 0.0:  # the push turned: nothing more along the old one
            self._ramp = 0.0
        if not (stalled and a_cmd * a_free > 0.0 and abs(a_free) > abs(a_cmd)):
            self._stall = 0.0
            self._ramp = math.copysign(max(0.0, abs(self._ramp) - BREAKAWAY_RAMP * h), self._ramp)
            return self._ramp
        self._stall += h
        if self._stall > STALL_TIME:
            cap = BREAKAWAY_SHARE * self.margin * inertia_ratio
            self._ramp = math.copysign(min(abs(self._ramp) + BREAKAWAY_RAMP * h, cap), a_cmd)
        return self._ramp

    def _robust_torque(self, m: ArmParams, m11: float, m12: float, cent: float, lim: float, dq1: float,
                       a_cmd: float) -> float:
        """Near a reversal the estimate cannot tell which way link 1 slides, so its Coulomb friction may
        act either way (2 F1 apart). Take the torque nearest the nominal one whose coupling stays within
        ±lim for both directions and for rest; when none exists (F1 m12/m11 > lim) the one that
        splits the difference: friction alone then decelerates link 1."""
        k = m12 / m11  # coupling per N·m of net torque on link 1 (link 2 held)
        visc = m.b1 * dq1
        # With u = τ − b1 q̇1 the net torque, coupling = k (u ∓ F1) + cent must lie in [−lim, lim] for both signs
        lo_a, hi_a = (-lim - cent) / k, (lim - cent) / k
        lo, hi = (min(lo_a, hi_a) + m.F1, max(lo_a, hi_a) - m.F1)
        if lo > hi:
            return visc + 0.5 * (lo_a + hi_a)
        return visc + max(lo, min(hi, m11 * a_cmd))


def make_tracker(settings: Any, settle_tolerance: float | None = None) -> OpenLoopTracker:
    """The Stage-2 tracker the settings choose (``stage2_tracking``, ``feedforward`` and their tuning);
    settle_tolerance (rad) overrides the settings' (the controller widens it to the sensors)."""
    exact = settings.feedforward == "sampled_exact"
    if settings.stage2_tracking == "feedback":
        settle = settings.settle_tolerance if settle_tolerance is None else settle_tolerance
        return FeedbackTracker(exact, settings.settle_timeout, settings.tracking_bandwidth,
                               settle, settings.tracking_reserve, settings.margin)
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

    def slipped(self, q2: float, dq2: float, speed_floor: float = 0.0) -> bool:
        """speed_floor (rad/s): the speed test is no sharper than the speed measurement (its spread)."""
        return abs(self.drift(q2)) > self.slip_tolerance or abs(dq2) > max(self.slip_velocity, speed_floor)


@dataclass
class LastMotion:
    """The sign of link 1's last motion seen (±1, 0: none yet) in the stage that began at t_stage (s), for the brake.
    With estimated speeds (``estimated``) a rest right after it may still be that motion: a creep inside one count,
    since the estimate's model sticks first when the arm's friction is above the belief's. Without, always 0."""

    estimated: bool = True
    sign: float = 0.0
    t_stage: float = -math.inf

    def direction(self, dq1: float, t_stage: float) -> float:
        if not self.estimated:
            return 0.0
        if t_stage != self.t_stage:
            self.sign, self.t_stage = 0.0, t_stage
        if dq1 != 0.0:
            self.sign = 1.0 if dq1 > 0.0 else -1.0
        return self.sign


STOP_WINDOW: Final = 0.25  # of the time allowed: the window over which a stop's recent deceleration is measured


@dataclass
class StopClock:
    """When a brake to rest (Stage 1b, a recovery, a stop) has run out of time, in the stage that began at t_stage (s).

    A fixed limit faults a stop that is merely slow: where gravity leaves link 2 little room, a stop decelerates by
    half that room and may take all of ``stage1b_timeout`` on the belief, a little more on the arm. So once the time
    allowed is spent, a stop that is still slowing goes on while, at half its deceleration over the last window
    (``STOP_WINDOW`` of the time allowed), it would rest within ``grace`` times the time allowed (settings
    ``stop_grace``; 1: a fixed limit). A stop that does not slow (a push the belief lacks, a creep the estimator
    cannot call a rest) faults when the time allowed is spent, as before, and none runs past grace times it (a limit
    cycle, whose speed has no trend, may look like slowing at the window's marks). Speeds in rad/s, times in s."""

    grace: float = 2.0
    t_stage: float = -math.inf
    t_mark: float = 0.0
    v_mark: float = 0.0
    slowing: float = 0.0  # rad/s²: how fast |dq1| fell over the last whole window (<= 0: not slowing)

    def expired(self, t: float, dq1: float, t_stage: float, allowed: float) -> bool:
        v = abs(dq1)
        if t_stage != self.t_stage:
            self.t_stage, self.t_mark, self.v_mark, self.slowing = t_stage, t, v, 0.0
        if t - self.t_mark >= STOP_WINDOW * allowed:
            self.slowing = (self.v_mark - v) / (t - self.t_mark)
            self.t_mark, self.v_mark = t, v
        elapsed = t - t_stage
        if elapsed <= allowed:
            return False
        if elapsed > self.grace * allowed or self.slowing <= 0.0:
            return True
        return elapsed + 2.0 * v / self.slowing > self.grace * allowed

    def tail(self) -> str:
        """The end of a timed-out stop's reason."""
        return f", nor on course to rest within {self.grace:g} x that" if self.grace > 1.0 else ""

    def reason(self, what: str, spans: float, timeout: float) -> str:
        """A timed-out stop's fault reason: what did not happen within spans times timeout (s, stage1b_timeout)."""
        times = "" if spans == 1.0 else f"{spans:g} x "
        return f"{what} within {times}stage1b_timeout={timeout} s{self.tail()}"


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


picklable(RecoveryPolicy)
picklable(LastMotion)
picklable(StopClock)


def at_rest(estimator: str, stuck: tuple[bool, bool], dq1: float, dq2: float, rest_velocity: float) -> bool:
    """Both links at rest: known stuck (the estimator's evidence, any estimator but "none"), or slower than
    rest_velocity (rad/s). An estimated speed near zero says little (the estimate lags a creep); the stuck test does."""
    if estimator != "none":
        return stuck[0] and stuck[1]
    return abs(dq1) <= rest_velocity and abs(dq2) <= rest_velocity
