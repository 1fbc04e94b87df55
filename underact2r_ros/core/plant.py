"""Exact stick–slip plant of the 2R arm (switch model, docs/DESIGN.md §2).

Friction is set-valued: a joint at exactly zero velocity is *stuck* while the
friction it needs is within its static level F_i, and then its velocity stays
exactly 0 and its angle exactly constant. Each integration step keeps one
friction *mode* (stuck, or sliding in a fixed direction, per joint); every
change of mode is an event that is located (to ``event_tol`` s) and the step is
split there, so Runge–Kutta stages never average through a reversal.

The torque on joint 1 is held constant over each call to :meth:`StickSlipPlant.step`
(zero-order hold). Inside the period the plant takes RK4 substeps of at most
``max_substep`` s.

Units: rad, rad/s, N·m, s, J. State order ``[q1, q2, dq1, dq2]``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from functools import partial

from underact2r_ros.core.events import dip_inside, locate
from underact2r_ros.core.friction import consistent_mode, mode_at
from underact2r_ros.core.model import ArmParams, Mode, finite, joint_dynamics, sliding_friction
from underact2r_ros.core.native import mypyc_attr, picklable

# d/dt of [q1, q2, dq1, dq2, work in, friction losses]
Deriv = tuple[float, float, float, float, float, float]
# The integrated state (q1, q2, dq1, dq2, work in, friction losses, the torque on joint 1 behind a drive lag; 0 and
# unused without one). A fixed-length tuple, not a list: compiled, its floats are held unboxed.
Full = tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True)
class PlantState:
    """Snapshot of the plant.

    t (s); q = (q1, q2) rad, not wrapped; dq = (dq1, dq2) rad/s;
    stuck = (joint1, joint2) true while that joint is held by static friction;
    work_in: ∫ τ q̇1 dt (J); dissipated: friction losses ∫ Σ f_i q̇_i dt (J).
    """

    t: float
    q: tuple[float, float]
    dq: tuple[float, float]
    stuck: tuple[bool, bool]
    work_in: float
    dissipated: float


# Written out, not comprehensions over range(6): compiled (docs/speed.md), a tuple indexed by a constant stays
# unboxed. The float operations are those of x[i] + a * k[i] and of RK4's weighted sum, in that order.
def _advanced(x: Full, a: float, k: Deriv, u: float) -> Full:
    """x + a k over the six integrated components, with u the lag's torque there."""
    return (x[0] + a * k[0], x[1] + a * k[1], x[2] + a * k[2], x[3] + a * k[3], x[4] + a * k[4], x[5] + a * k[5], u)


def _rk4_end(x: Full, h6: float, k1: Deriv, k2: Deriv, k3: Deriv, k4: Deriv, u: float) -> Full:
    """RK4's end of step: x + (h/6)(k1 + 2 k2 + 2 k3 + k4), h6 = h/6, with u the lag's torque there."""
    return (x[0] + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x[1] + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            x[2] + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            x[3] + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            x[4] + h6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            x[5] + h6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]), u)


def _same(a: Full, b: Full) -> bool:
    """a and b hold the same state (a cache key: what is computed from a state depends on nothing else)."""
    return (a[0] == b[0] and a[1] == b[1] and a[2] == b[2] and a[3] == b[3] and a[4] == b[4] and a[5] == b[5]
            and a[6] == b[6])


@mypyc_attr(allow_interpreted_subclasses=True)
class StickSlipPlant:
    """Switch-model simulator of the arm with Coulomb + viscous friction on both joints.

    Args:
        params: the arm (true plant values).
        q: initial angles (q1, q2) in rad.
        dq: initial velocities (dq1, dq2) in rad/s.
        max_substep: largest RK4 substep in s.
        event_tol: width in s to which stick/slip events are located.
        t0: initial time in s.
        pos_tol, vel_tol: local error allowed per substep (rad, rad/s); a substep whose error estimate
            exceeds them is cut into smaller pieces (error control: fast motion gets finer steps,
            moderate motion keeps max_substep).
        fast_speed: joint speed (rad/s) above which substeps are error-controlled. Below it the fixed
            0.5 ms substep is within ~2e-11 rad of a converged run (measured up to 6 rad/s) and the
            check's extra evaluation is not spent, so moderate moves cost what they did.
    """

    def __init__(self, params: ArmParams, q: tuple[float, float] = (0.0, 0.0), dq: tuple[float, float] = (0.0, 0.0),
                 *, max_substep: float = 5e-4, event_tol: float = 1e-11, t0: float = 0.0, pos_tol: float = 1e-12,
                 vel_tol: float = 1e-10, fast_speed: float = 3.0) -> None:
        if not (max_substep > 0.0 and math.isfinite(max_substep)):
            raise ValueError(f"max_substep must be > 0 s, got {max_substep!r}")
        if not (event_tol > 0.0):
            raise ValueError(f"event_tol must be > 0 s, got {event_tol!r}")
        self.params = params
        self.max_substep = float(max_substep)
        self.event_tol = float(event_tol)
        self.pos_tol = float(pos_tol)
        self.vel_tol = float(vel_tol)
        self.fast_speed = float(fast_speed)
        self._near = 0.05 * min(params.F1, params.F2)
        # A subclass that adds a load overrides _dynamics; mode selection must then ask it.
        self._model_dynamics = type(self)._dynamics is StickSlipPlant._dynamics
        # Reused evaluations, each valid for one state under one torque and mode, in separate fields so that
        # compiled they are stored unboxed: f at the last substep's end (RK4's first same as last), and the stuck
        # joints' margins there.
        zero: Full = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._f_ok, self._f_x, self._f_tau, self._f_mode = False, zero, 0.0, (0, 0)
        self._f_k: Deriv = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._m_ok, self._m_x, self._m_tau, self._m_mode = False, zero, 0.0, (0, 0)
        self._m_g: list[float] = []
        self._k4: Deriv = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # the last _rk4's k4 (for the error estimate)
        self.reset(q, dq, t0)

    # ------------------------------------------------------------------ state
    def reset(
        self,
        q: tuple[float, float],
        dq: tuple[float, float] = (0.0, 0.0),
        t0: float = 0.0,
    ) -> None:
        """Put the arm at (q, dq) at time t0 and clear energy and event counters."""
        vals = (float(q[0]), float(q[1]), float(dq[0]), float(dq[1]))
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"initial state must be finite, got q={q!r}, dq={dq!r}")
        self.t = float(t0)
        self._x: Full = (vals[0], vals[1], vals[2], vals[3], 0.0, 0.0, 0.0)
        self._tau = 0.0
        # transitions[i]: stick<->slip changes of joint i since reset
        self.transitions = [0, 0]
        # breakaways[i]: stuck -> sliding changes of joint i since reset
        self.breakaways = [0, 0]
        # (t, joint index 0/1, "stick" | "slip"), the most recent ones
        self.events: deque[tuple[float, int, str]] = deque(maxlen=10000)
        self._mode = self._select_mode(self._x, 0.0)

    def set_state(self, q: tuple[float, float], dq: tuple[float, float]) -> None:
        """Move the arm to (q, dq) now, keeping time, counters and the held torque (an observer's
        correction). A joint set exactly still sticks if its static friction holds it."""
        x = self._x
        self._x = x = (float(q[0]), float(q[1]), float(dq[0]), float(dq[1]), x[4], x[5], x[6])
        self._mode = self._select_mode(x, self._tau)

    @property
    def state(self) -> PlantState:
        x = self._x
        return PlantState(t=self.t, q=(x[0], x[1]), dq=(x[2], x[3]), stuck=(self._mode[0] == 0, self._mode[1] == 0),
                          work_in=x[4], dissipated=x[5])

    @property
    def x(self) -> tuple[float, float, float, float]:
        """Current state (q1, q2, dq1, dq2) in rad, rad/s."""
        x = self._x
        return (x[0], x[1], x[2], x[3])

    @property
    def stuck(self) -> tuple[bool, bool]:
        return (self._mode[0] == 0, self._mode[1] == 0)

    # -------------------------------------------------------------- dynamics
    _lagged = False  # LaggedPlant (core/drive.py): the applied torque is a seventh state, x[6]

    def _applied(self, now: float, tau: float, h: float) -> float:
        """The torque on the joint h s after it was ``now`` under command tau (a drive lag's closed form)."""
        return tau

    def _dynamics(self, x: Full, tau: float, mode: Mode) -> tuple[float, float, float, float]:
        """(a1, a2, f1, f2) in one mode: model.mode_dynamics (a subclass may add a load)."""
        return joint_dynamics(self.params, x[0], x[1], x[2], x[3], x[6] if self._lagged else tau, mode)

    def _deriv(self, x: Full, tau: float, mode: Mode) -> Deriv:
        if self._lagged:
            tau = x[6]
        acc = self._dynamics(x, tau, mode)  # indexed, not unpacked into `_`: compiled, `_` boxes what it takes
        a1, a2 = acc[0], acc[1]
        p = self.params
        dq1 = x[2] if mode[0] else 0.0
        dq2 = x[3] if mode[1] else 0.0
        F1, F2 = (p.F1, p.F2) if p.textbook else sliding_friction(p, dq1, dq2)
        loss = F1 * abs(dq1) + p.b1 * dq1 * dq1 + F2 * abs(dq2) + p.b2 * dq2 * dq2
        return (dq1, dq2, a1, a2, tau * dq1, loss)

    def _rk4(self, x: Full, tau: float, mode: Mode, h: float) -> Full:
        """One RK4 step of h from x in one mode; its k4 is kept in self._k4 (for the error estimate). k1 is
        reused when x is the end of the last accepted step (first same as last)."""
        # self._deriv called as a method each time, not bound to a local: compiled, a bound method is called the
        # Python way (arguments and the result boxed).
        hit = self._f_ok and self._f_tau == tau and self._f_mode == mode and _same(self._f_x, x)
        k1 = self._f_k if hit else self._deriv(x, tau, mode)
        lagged = self._lagged  # a drive lag's torque rides in x[6], in closed form at each stage's time
        hh = 0.5 * h
        x2 = _advanced(x, hh, k1, self._applied(x[6], tau, hh) if lagged else x[6])
        k2 = self._deriv(x2, tau, mode)
        x3 = _advanced(x, hh, k2, x2[6])
        k3 = self._deriv(x3, tau, mode)
        x4 = _advanced(x, h, k3, self._applied(x[6], tau, h) if lagged else x[6])
        k4 = self._deriv(x4, tau, mode)
        self._k4 = k4
        h6 = h / 6.0
        out = _rk4_end(x, h6, k1, k2, k3, k4, x4[6])
        # A stuck joint is exactly still, not merely still to round-off.
        if mode[0] == 0:
            out = (x[0], out[1], 0.0, out[3], out[4], out[5], out[6])
        if mode[1] == 0:
            out = (out[0], x[1], out[2], 0.0, out[4], out[5], out[6])
        return out

    def _event_margins(self, x: Full, tau: float, mode: Mode) -> tuple[bool, float, list[float]]:
        """(holds, g, stuck) of :func:`mode_margins` at x under this plant's dynamics."""
        d = self._dynamics(x, tau, mode)
        return mode_margins(self.params, mode, x[2], x[3], d[2], d[3])

    def _select_mode(self, x: Full, tau: float) -> Mode:
        """The mode the set-valued friction law picks at x, under this plant's own dynamics (consistent_mode)."""
        if self._model_dynamics:  # the model's own: called natively (compiled), nothing boxed
            return mode_at(self.params, x[0], x[1], x[2], x[3], x[6] if self._lagged else tau)
        return consistent_mode(self.params, x, tau, self._dynamics)

    def _set_mode(self, mode: Mode) -> None:
        old = self._mode
        if (old[0] == 0) != (mode[0] == 0):  # per joint, written out: called every period
            self._count(0, mode[0])
        if (old[1] == 0) != (mode[1] == 0):
            self._count(1, mode[1])
        self._mode = mode

    def _count(self, i: int, k: int) -> None:
        """Joint i sticks (k = 0) or slips now."""
        self.transitions[i] += 1
        if k != 0:
            self.breakaways[i] += 1
        self.events.append((self.t, i, "stick" if k == 0 else "slip"))

    def _accuracy_split(self, x1: Full, tau: float, mode: Mode, h: float, k4: Deriv) -> int:
        """Into how many equal pieces an event-free substep h must be cut (:func:`accuracy_pieces`)."""
        k5 = self._deriv(x1, tau, mode)
        # f(y1) is the next step's k1
        self._f_ok, self._f_x, self._f_tau, self._f_mode, self._f_k = True, x1, tau, mode, k5
        return accuracy_pieces(k4, k5, h, self.pos_tol, self.vel_tol)

    # ------------------------------------------------------------ integration
    def _probes(self, x0: Full, tau: float, mode: Mode) -> tuple[partial[Full],
                                                                  partial[tuple[bool, float, list[float]]]]:
        """(trial, value) for the event search: the state s into a substep from x0, and the mode's margins there.
        Built only where an event may be near (an object per substep otherwise)."""
        return partial(self._rk4, x0, tau, mode), partial(self._event_margins, tau=tau, mode=mode)

    def _advance(self, tau: float, h: float) -> None:
        """Integrate h seconds at torque tau, splitting at every mode change."""
        remaining = h
        guard = 0
        while remaining > 0.0:
            guard += 1
            if guard > 100000:
                raise RuntimeError("stick-slip events do not stop accumulating (Zeno behaviour)")
            mode = self._mode
            x0 = self._x
            x1 = self._rk4(x0, tau, mode, remaining)
            k4 = self._k4  # (the event search below runs _rk4 again)
            holds, gb, g1 = self._event_margins(x1, tau, mode)
            b = remaining
            if holds:
                inside = None
                if g1 and _least(g1) <= self._near:
                    # The start's margins only matter when the end is near the limit too: at the start the
                    # mode was just chosen (or held through the last substep), so it holds there.
                    trial, value = self._probes(x0, tau, mode)
                    same = self._m_ok and self._m_tau == tau and self._m_mode == mode and _same(self._m_x, x0)
                    g0 = self._m_g if same else value(x0)[2]
                    inside = dip_inside(trial, value, g0, g1, remaining)
                self._m_ok, self._m_x, self._m_g, self._m_tau, self._m_mode = True, x1, g1, tau, mode
                fast = abs(x1[2]) > self.fast_speed or abs(x1[3]) > self.fast_speed
                if inside is None:
                    pieces = self._accuracy_split(x1, tau, mode, remaining, k4) if fast else 1
                    if pieces == 1:
                        self._x = x1
                        self.t += remaining
                        return
                    # Too coarse for the tolerance (fast motion): the same interval in smaller pieces,
                    # each checked again (events included).
                    self._f_ok = False
                    for _ in range(pieces):
                        self._advance(tau, remaining / pieces)
                    return
                b, x1 = inside
                gb = self._event_margins(x1, tau, mode)[1]
            # Bracket [0, b]: the mode holds at 0, has failed by b.
            trial, value = self._probes(x0, tau, mode)
            ga = max(value(x0)[1], 0.0)  # 0: starts on the boundary
            b, xb = locate(trial, value, ga, b, x1, gb, self.event_tol)
            self.t += b
            remaining -= b
            # A velocity that reached zero is set to exactly zero.
            if mode[0] and mode[0] * xb[2] <= 0.0:
                xb = (xb[0], xb[1], 0.0, xb[3], xb[4], xb[5], xb[6])
            if mode[1] and mode[1] * xb[3] <= 0.0:
                xb = (xb[0], xb[1], xb[2], 0.0, xb[4], xb[5], xb[6])
            self._x = xb
            self._set_mode(self._select_mode(xb, tau))

    def step(self, tau: float, dt: float) -> tuple[float, float, float, float]:
        """Hold torque tau (N·m) on joint 1 for dt seconds; return (q1, q2, dq1, dq2)."""
        tau = float(tau)
        if not finite(tau):
            raise ValueError(f"tau must be finite, got {tau!r}")
        if not (dt > 0.0):
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        if tau != self._tau:
            # The torque is discontinuous at the period start: re-decide who is stuck.
            self._tau = tau
            self._set_mode(self._select_mode(self._x, tau))
        n = max(1, math.ceil(dt / self.max_substep - 1e-9))
        h = dt / n
        t_end = self.t + dt
        for _ in range(n):
            self._advance(tau, h)
        self.t = t_end
        return self.x


def _least(values: list[float]) -> float:
    """min(values) as the builtin takes it (the first of equals, a NaN where it comes first): compiled, no generic
    call and no boxing of the comparison."""
    lo = values[0]
    for v in values:
        if v < lo:
            lo = v
    return lo


def accuracy_pieces(k4: Deriv, k5: Deriv, h: float, pos_tol: float, vel_tol: float) -> int:
    """Into how many equal pieces an RK4 substep h must be cut to meet the error tolerance (rad, rad/s).

    The estimate is the embedded third-order partner of RK4 that reuses its stages plus f at the
    end point (weights 1/6, 1/3, 1/3, 0, 1/6): y4 − y3 = h/6 (k4 − f(y1)), k5 = f(y1). It overstates RK4's own
    error, is free (f(y1) is the next step's k1), and scales as h⁴, so n pieces cut it by n⁴.
    """
    # Written out, the largest as max() takes it (the first of equals, a NaN where it comes first): compiled, a
    # generator over the components boxed every float, and `**` (typed Any) boxed the rest: a third of a rollout.
    ratio = abs(k4[0] - k5[0]) * h / 6.0 / pos_tol
    r = abs(k4[1] - k5[1]) * h / 6.0 / pos_tol
    if r > ratio:
        ratio = r
    r = abs(k4[2] - k5[2]) * h / 6.0 / vel_tol
    if r > ratio:
        ratio = r
    r = abs(k4[3] - k5[3]) * h / 6.0 / vel_tol
    if r > ratio:
        ratio = r
    if ratio <= 1.0:
        return 1
    pieces: int = min(1000, math.ceil(1.2 * math.pow(ratio, 0.25)))  # math.pow: the C pow that `**` calls
    return pieces


def mode_margins(p: ArmParams, mode: Mode, dq1: float, dq2: float, f1: float,
                 f2: float) -> tuple[bool, float, list[float]]:
    """(holds, g, stuck): whether a mode is still valid at joint speeds (dq1, dq2) rad/s, a continuous margin g,
    and the stuck joints' own margins F_i − |f_i| (N·m), f_i the friction each needs. A stuck joint holds while its
    need |f_i| <= F_i (margin F_i − |f_i|); a sliding joint while its velocity keeps the sliding sign (margin
    k_i q̇_i > 0). Written out per joint (no loop over a tuple of tuples: compiled, the floats stay unboxed)."""
    k1, k2 = mode
    stuck: list[float] = []
    if k1:
        ga = k1 * dq1
        holds = ga > 0.0
    else:
        ga = p.static1 - abs(f1)
        holds = ga >= 0.0
        stuck.append(ga)
    if k2:
        gb = k2 * dq2
        holds = holds and gb > 0.0
    else:
        gb = p.static2 - abs(f2)
        holds = holds and gb >= 0.0
        stuck.append(gb)
    g = ga if ga < math.inf else math.inf  # min(inf, ga), then min(g, gb), NaN as min() takes it
    g = gb if gb < g else g
    return holds, g, stuck


picklable(PlantState)
