"""Stage-2 motion profiles of link 1 with link 2 held at q2d by static friction.

Every profile gives, in closed form, the reference q(t) − q10, q̇1(t), q̈1(t)
over 0 <= t <= T, the continuous feed-forward torque, and its exact mean over
any interval (what a zero-order hold must apply so the model's velocity at the
end of the period matches the profile; switch instants fall out exactly).

Coupling on link 2 with it at rest: m12 q̈1 + k q̇1², k = c3 sin q2d; it must
stay within ±L, L = F2 − c. Units: rad, rad/s, rad/s², N·m, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from underact2r_ros.core.model import ArmParams, centripetal, joint1_load, joint1_torque, mass_matrix, sliding_friction
from underact2r_ros.core.native import picklable

PROFILES = ("paper", "time_optimal")
# The Riccati closed forms' functions, as Finals: compiled, a static each, no lookup in math per call (none of the
# three has a native form).
_tanh: Final = math.tanh
_atanh: Final = math.atanh
_atan: Final = math.atan


def stage2_case(s: float, q2d: float) -> int:
    """The paper's Stage 2 case: 1 (s>0, sin q2d>=0), 2 (s<0, sin>=0), 3 (s>0, sin<0), 4 (s<0, sin<0)."""
    up = s > 0.0
    if math.sin(q2d) >= 0.0:
        return 1 if up else 2
    return 3 if up else 4


@dataclass(frozen=True)
class Profile:
    """Common part: distance s (rad), held elbow q2d (rad), duration T (s), paper case (0 if s = 0)."""

    s: float
    q2d: float
    T: float
    case: int

    def state(self, t: float) -> tuple[float, float, float]:
        """(q − q10, q̇1, q̈1) of the reference at t (s since Stage 2 began); at rest outside [0, T]."""
        if self.T == 0.0 or t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= self.T:
            return self.s, 0.0, 0.0
        return self._state(t)

    def _state(self, t: float) -> tuple[float, float, float]:
        raise NotImplementedError

    def torque(self, p: ArmParams, t: float, *, q10: float | None = None) -> float:
        """Continuous feed-forward torque at t (link 2 fixed, so h1 = 0); 0 outside [0, T).
        Given the start q10 (rad), an arm with real-arm effects adds its gravity and ripple along the path."""
        if self.T == 0.0 or t < 0.0 or t >= self.T:
            return 0.0
        q, w, a = self._state(t if t > 0.0 else 1e-12 * self.T)  # at t = 0: the acceleration just after
        return joint1_torque(p, self.q2d, w, 0.0, a, 0.0, math.copysign(1.0, self.s),
                             q1=None if q10 is None else q10 + q)

    def mean_torque(self, p: ArmParams, t0: float, t1: float, *, q10: float | None = None) -> float:
        """Exact mean of the feed-forward torque over [t0, t1] (s), zero outside [0, T].

        ∫τ dt = m11 Δq̇1 + F1 sign(s) Δt + b1 Δq over the part of [t0, t1] inside [0, T]
        (the integral of model.joint1_torque with link 2 held). With real-arm effects and q10 given, the
        position- and speed-dependent part (gravity, ripple, Stribeck friction) is integrated by Simpson's rule.
        """
        if t1 <= t0:
            return self.torque(p, t0, q10=q10)
        a, b = max(t0, 0.0), min(t1, self.T)
        if b <= a:
            return 0.0
        m11 = mass_matrix(p, self.q2d)[0]
        qa, wa, _ = self.state(a)
        qb, wb, _ = self.state(b)
        sg = math.copysign(1.0, self.s)
        if q10 is None or p.textbook:
            integral = m11 * (wb - wa) + sg * p.F1 * (b - a) + p.b1 * (qb - qa)
        else:
            qm, wm, _ = self.state(0.5 * (a + b))
            ends = [self._loads(p, q10 + q, w, sg) for q, w in ((qa, wa), (qm, wm), (qb, wb))]
            integral = m11 * (wb - wa) + p.b1 * (qb - qa) + (b - a) * (ends[0] + 4.0 * ends[1] + ends[2]) / 6.0
        return integral / (t1 - t0)

    def _loads(self, p: ArmParams, q1: float, w: float, sg: float) -> float:
        """Friction (Stribeck level) + gravity − ripple on link 1 at q1 (rad), speed w (rad/s), N·m."""
        return sg * sliding_friction(p, w, 0.0)[0] + joint1_load(p, q1, self.q2d)

    def peak_torque(self, p: ArmParams, samples: int = 400) -> float:
        """Largest |feed-forward torque| over the profile (N·m)."""
        if self.T == 0.0:
            return 0.0
        ts = [self.T * (i + 0.5) / samples for i in range(samples)]
        ts += [0.0, self.T * (1.0 - 1e-12)]
        return max(abs(self.torque(p, t)) for t in ts)

    def effort_reason(self, p: ArmParams, effort_limit: float) -> str:
        """Why the move cannot be made within effort_limit (N·m), or "" if it can."""
        peak = self.peak_torque(p)
        return f"stage 2 needs {peak:.4g} N·m, above effort_limit={effort_limit} N·m" if peak > effort_limit else ""


@dataclass(frozen=True)
class PaperProfile(Profile):
    """The paper's move: q̈1 = α for T/2, then −α; α = sign(s) L / (m12 + c3|s sin q2d|)."""

    alpha: float = 0.0

    def _state(self, t: float) -> tuple[float, float, float]:
        al, T = self.alpha, self.T
        if t < 0.5 * T:
            return 0.5 * al * t * t, al * t, al
        r = T - t
        return self.s - 0.5 * al * r * r, al * r, -al


def plan_paper(p: ArmParams, s: float, q2d: float, margin: float) -> PaperProfile:
    """α = sign(s)(F2 − c)/(m12 + c3|s sin q2d|), T = 2√(s/α): all four cases in one formula."""
    if s == 0.0:
        return PaperProfile(s=0.0, q2d=q2d, T=0.0, case=0, alpha=0.0)
    m12 = mass_matrix(p, q2d)[1]
    alpha = math.copysign((p.F2 - margin) / (m12 + abs(s * centripetal(p, q2d))), s)
    return PaperProfile(s=s, q2d=q2d, T=2.0 * math.sqrt(s / alpha), case=stage2_case(s, q2d), alpha=alpha)


def _riccati(w0: float, c: float, lim: float, m: float, t: float, sign: float) -> float:
    """Solution of m ẇ = sign·L − c w² at time t from w0 (the closed forms tan / tanh / linear).

    For sign = +1 this accelerates from w0, for sign = −1 it decelerates; c may be of either sign.
    """
    if c == 0.0:
        return w0 + sign * lim * t / m
    r = math.sqrt(lim / abs(c))          # speed scale
    beta = math.sqrt(lim * abs(c)) / m   # rate scale
    u0 = w0 / r
    # m ẇ = sign L − c w²  =>  u̇ = beta (sign − sgn(c) u²)
    if sign > 0 and c > 0:
        return r * _tanh(_atanh(min(u0, 1.0 - 1e-16)) + beta * t)
    if sign > 0 and c < 0:
        return r * math.tan(_atan(u0) + beta * t)
    if sign < 0 and c > 0:
        return r * math.tan(_atan(u0) - beta * t)
    return r * _tanh(_atanh(min(u0, 1.0 - 1e-16)) - beta * t)


def _riccati_time(w0: float, w1: float, c: float, lim: float, m: float, sign: float) -> float:
    """Time for m ẇ = sign·L − c w² to go from w0 to w1."""
    if c == 0.0:
        return (w1 - w0) * m / (sign * lim)
    r = math.sqrt(lim / abs(c))
    beta = math.sqrt(lim * abs(c)) / m
    f = math.atanh if (sign * c) > 0 else math.atan
    return sign * (f(w1 / r) - f(w0 / r)) / beta


def _distance(w0: float, w1: float, c: float, lim: float, m: float, sign: float) -> float:
    """Distance covered by m ẇ = sign·L − c w² going from w0 to w1 (from d(w²)/dq = 2ẇ)."""
    if c == 0.0:
        return sign * m * (w1 * w1 - w0 * w0) / (2.0 * lim)
    # d(w²)/dq = 2 (sign L − c w²)/m  =>  q = −m/(2c) ln((sign L − c w1²)/(sign L − c w0²))
    return -m / (2.0 * c) * math.log((sign * lim - c * w1 * w1) / (sign * lim - c * w0 * w0))


@dataclass(frozen=True)
class TimeOptimalProfile(Profile):
    """Fastest rest-to-rest move with |m12 q̈1 + k q̇1²| <= L at every instant.

    With the motion mirrored to s > 0 (k' = k sign s), the acceleration phase
    keeps m12 q̈ = L − k' q̇² and the braking phase m12 q̈ = −L − k' q̇²; both are
    Riccati equations with closed-form solutions. They meet at the switch speed
    ω*² = (L/k') tanh(k' s / m12) (ω*² = L s/m12 when k' = 0).
    """

    k: float = 0.0           # k' = c3 sin(q2d) sign(s)
    m12: float = 1.0
    lim: float = 0.0         # L = F2 − c
    w_star: float = 0.0      # switch speed, rad/s (mirrored, >= 0)
    t_switch: float = 0.0    # s

    def _state(self, t: float) -> tuple[float, float, float]:
        sg = 1.0 if self.s > 0 else -1.0
        k, m, lim = self.k, self.m12, self.lim
        if t < self.t_switch:
            w = _riccati(0.0, k, lim, m, t, 1.0)
            q = _distance(0.0, w, k, lim, m, 1.0)
            a = (lim - k * w * w) / m
        else:
            w = max(0.0, _riccati(self.w_star, k, lim, m, t - self.t_switch, -1.0))
            q = abs(self.s) - _distance(w, 0.0, k, lim, m, -1.0)
            a = (-lim - k * w * w) / m
        return sg * q, sg * w, sg * a


def plan_time_optimal(p: ArmParams, s: float, q2d: float, margin: float) -> TimeOptimalProfile:
    """The time-optimal Stage 2 at the coupling bound, for all four sign cases and sin q2d = 0."""
    if s == 0.0:
        return TimeOptimalProfile(s=0.0, q2d=q2d, T=0.0, case=0)
    m12 = mass_matrix(p, q2d)[1]
    lim = p.F2 - margin
    k = centripetal(p, q2d) * math.copysign(1.0, s)
    d = abs(s)
    if k == 0.0:
        w2 = lim * d / m12
    else:
        w2 = (lim / k) * math.tanh(k * d / m12)
    w_star = math.sqrt(w2)
    t1 = _riccati_time(0.0, w_star, k, lim, m12, 1.0)
    t2 = _riccati_time(w_star, 0.0, k, lim, m12, -1.0)
    return TimeOptimalProfile(s=s, q2d=q2d, T=t1 + t2, case=stage2_case(s, q2d), k=k, m12=m12, lim=lim,
                              w_star=w_star, t_switch=t1)


def path_gravity(p: ArmParams, q10: float, s: float, q2d: float) -> float:
    """The largest |G2| (N·m) on link 2 held at q2d (rad) while link 1 goes from q10 by s (rad): Stage 2
    keeps |m12 q̈1 + c3 sin q2d q̇1²| within F2 − c − this, so the cone holds with gravity anywhere on it."""
    if p.g2 == 0.0:
        return 0.0
    a, b = sorted((q10 + q2d - p.gravity_phase, q10 + s + q2d - p.gravity_phase))
    # |cos| peaks at the ends or at a multiple of π inside.
    inner = math.floor(b / math.pi) * math.pi >= a
    return abs(p.g2) * (1.0 if inner else max(abs(math.cos(a)), abs(math.cos(b))))


def plan_stage2(p: ArmParams, s: float, q2d: float, margin: float, profile: str = "paper") -> Profile:
    """The Stage-2 profile by name ('paper' or 'time_optimal')."""
    if profile == "paper":
        return plan_paper(p, s, q2d, margin)
    if profile == "time_optimal":
        return plan_time_optimal(p, s, q2d, margin)
    raise ValueError(f"stage2_profile must be one of {PROFILES}, got {profile!r}")


picklable(Profile, PaperProfile, TimeOptimalProfile)
