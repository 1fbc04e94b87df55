"""An estimate of the torque the belief does not explain, on each joint (ROS-free).

A tilted base nobody identified, a heavier payload, a cable: each adds a slowly varying torque d = (d1, d2) the
controller's model lacks, M q̈ + h + G + f = (τ, 0) + d. Over a control period in which a joint slides the same way
throughout, the model (its exact stick–slip plant) predicts the speed the period ends at under the torque held; the
speed it missed, per period, times the inertia, is the torque it missed.
A stuck joint tells nothing (its static friction absorbs whatever acts on it), so each joint's estimate moves
only while it slides, low-passed over ``time_constant``. Link 2 slides in Stage 1a: that is where a tilt shows.

A tilted base is the common cause, and its torque has a known shape: G1 = a cos q1 + b sin q1 + c cos(q1 + q2) +
d sin(q1 + q2), G2 = c cos(q1 + q2) + d sin(q1 + q2), linear in (a, b, c, d). So the missed torques also feed a
recursive least-squares estimate of those four (forgetting over ``memory`` s, a prior of zero), which the controller
may adopt as its belief's gravity (``disturbance_adapt``): a slightly tilted arm nobody identified then still works.

The controller compares the estimate with what the method can absorb (``disturbance_limit``, N·m on link 2,
scaled by F1/F2 on link 1) and faults early with the reason, instead of a misleading timeout later.
Units: rad, rad/s, rad/s², N·m, s.
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np

from underact2r_ros.control.slide_check import IDENTIFY, SlideCheck
from underact2r_ros.core.model import ArmParams, State, mass_matrix, tilt_of
from underact2r_ros.core.plant import StickSlipPlant

SLIDING: Final = 1e-3  # rad/s: a joint slower than this at either end of a period may have stuck inside it
NOISE_FLOOR: Final = 1e-4  # N m: an exact model's misses are round-off; the RLS weights no period above this
SIGNIFICANT: Final = 0.02  # of F2: a pull smaller than this is not adopted (the paper's arm: 2.3e-3 N m)
# the misses' spread about the fitted tilt, below this share of the limit (or the tilt): a tilt
CONSISTENT: Final = 0.15
# An innovation beyond this many of its own standard deviations is clipped to it (a Huber step): a joint sticking
# inside a period the model had still sliding misses by hundreds of them for one period, and a full RLS step on such
# a miss threw a converged tilt far off (RESULTS §4s).
GATE: Final = 5.0


def _sign(v0: float, v1: float) -> int:
    """The direction a joint slid over a whole period, or 0 if it may have stopped in it."""
    if v0 > SLIDING and v1 > SLIDING:
        return 1
    if v0 < -SLIDING and v1 < -SLIDING:
        return -1
    return 0


def believed_tilt(arm: ArmParams) -> tuple[float, float, float]:
    """The tilt an arm's parameters hold: (g1 N·m, g2 N·m, downhill direction φ rad)."""
    return arm.g1, arm.g2, arm.gravity_phase


class DisturbanceObserver:
    """d̂ = (d̂1, d̂2), N·m: call :meth:`update` once per control period with the state and the torque just held."""

    def __init__(self, model: ArmParams, time_constant: float = 0.3, memory: float = 5.0,
                 prior: float = 0.1) -> None:
        self.model = model
        self.time_constant = time_constant
        self.memory = memory
        self.prior = prior  # N m: the prior spread of each gravity coefficient
        self._plant = StickSlipPlant(model)
        self.reset()

    def reset(self) -> None:
        self.d = [0.0, 0.0]
        self.seen = [0.0, 0.0]  # s each joint has been observed sliding
        self._last: tuple[float, tuple[float, ...]] | None = None
        self.theta = np.zeros(4)  # missed gravity coefficients (a, b, c, d), N m
        self._P = np.eye(4) * self.prior ** 2
        self.noise = 1.0  # N m: the spread of one period's missed torque, learnt as it goes (from doubt)

    def _coefficients(self) -> tuple[float, float, float, float]:
        """The fitted gravity's coefficients (a, b, c, d), N·m, with the belief's own gravity added."""
        p = self.model
        a, b, c, d = (float(v) for v in self.theta)
        cp, sp = math.cos(p.gravity_phase), math.sin(p.gravity_phase)
        return a + p.g1 * cp, b + p.g1 * sp, c + p.g2 * cp, d + p.g2 * sp

    def gravity(self) -> tuple[float, float, float]:
        """The belief's gravity with the missed part added: (g1, g2, φ) of ArmParams (N·m, N·m, rad)."""
        return tilt_of(*self._coefficients())

    def _learn(self, rows: list[tuple[np.ndarray, float]], h: float) -> None:
        """One RLS step per observed joint equation (regressor row, missed torque), forgetting over memory s."""
        lam = math.exp(-h / self.memory)
        self._P /= lam
        for phi, y in rows:
            r = max(self.noise, NOISE_FLOOR) ** 2
            pp = self._P @ phi
            s2 = r + phi @ pp
            gain = pp / s2
            err = float(y - phi @ self.theta)
            bound = GATE * math.sqrt(s2)
            self.theta = self.theta + gain * max(-bound, min(bound, err))
            self._P = self._P - np.outer(gain, pp)
            self._P = 0.5 * (self._P + self._P.T)  # round-off must not break its symmetry
            self.noise += 0.05 * (min(abs(err), 10.0 * self.noise) - self.noise)

    def skip(self, t: float, x: State) -> None:
        """The state x at t (s) is no evidence (the next period is measured from it): the controller's stop, whose
        brake at a sliding elbow the observer misreads."""
        self._last = (t, tuple(x))

    def update(self, t: float, x: State, tau_held: float) -> tuple[float, float]:
        """Take the state x at t (s) reached under tau_held (N·m) since the last call; returns d̂."""
        last, self._last = self._last, (t, tuple(x))
        if last is None or not all(math.isfinite(v) for v in x):
            return self.d[0], self.d[1]
        t0, x0 = last
        h = t - t0
        if not h > 0.0:
            return self.d[0], self.d[1]
        mode = (_sign(x0[2], x[2]), _sign(x0[3], x[3]))
        if mode == (0, 0):
            return self.d[0], self.d[1]
        plant = self._plant
        plant.max_substep = h
        plant.set_state((x0[0], x0[1]), (x0[2], x0[3]))
        events = sum(plant.transitions)
        pred = plant.step(tau_held, h)
        agree = all(_sign(x0[i], pred[i]) == mode[i - 2] for i in (2, 3))
        # A joint not sliding throughout that one of the two ends at rest and the other not: the model let go (or
        # held) where the arm held (or let go), a held elbow the model without the arm's gravity could not hold.
        agree = agree and all(mode[i - 2] or (x[i] == 0.0) == (pred[i] == 0.0) for i in (2, 3))
        if sum(plant.transitions) != events or not agree:
            # The model has a joint stick or break away inside the period, or the arm did and the model not: a
            # miss there is the timing of an event, not a torque.
            return self.d[0], self.d[1]
        e1 = (x[2] - pred[2]) / h if mode[0] else 0.0
        e2 = (x[3] - pred[3]) / h if mode[1] else 0.0
        m11, m12, m22 = mass_matrix(self.model, 0.5 * (x0[1] + x[1]))
        # The missed torque makes the missed acceleration: d = M e on the joints that slide.
        if mode[0] and mode[1]:
            miss = (m11 * e1 + m12 * e2, m12 * e1 + m22 * e2)
        elif mode[0]:
            miss = (m11 * e1, 0.0)
        else:
            miss = (0.0, m22 * e2)
        k = 1.0 - math.exp(-h / self.time_constant)
        for i in (0, 1):
            if mode[i]:
                self.d[i] += k * (miss[i] - self.d[i])
                self.seen[i] += h
        q1, q12 = 0.5 * (x0[0] + x[0]), 0.5 * (x0[0] + x0[1] + x[0] + x[1])
        c1, s1, c12, s12 = math.cos(q1), math.sin(q1), math.cos(q12), math.sin(q12)
        rows = []  # gravity missed on the left side is a torque missed on the right: G = −d
        if mode[0]:
            rows.append((np.array([c1, s1, c12, s12]), -miss[0]))
        if mode[1]:
            rows.append((np.array([0.0, 0.0, c12, s12]), -miss[1]))
        self._learn(rows, h)
        return self.d[0], self.d[1]

    def pulls(self) -> tuple[float, float, float]:
        """The fitted gravity's pull on each link, belief included: (amplitude on link 1 (a, b), on link 2 (c, d), both
        N·m, and the angle between their directions, rad). A tilt pulls both links along one direction; misses of
        another cause read as a tilt (an unknown drive lag, say) point them apart, or leave link 2 none."""
        a, b, c, d = self._coefficients()
        return math.hypot(a, b), math.hypot(c, d), abs(math.remainder(math.atan2(b, a) - math.atan2(d, c), 2 * math.pi))

    def gravity_spread(self) -> float:
        """The standard deviation of the estimated link-2 gravity amplitude (N·m), from the RLS covariance."""
        return float(math.sqrt(max(self._P[2, 2], self._P[3, 3], 0.0)))

    def excess(self, limit2: float, link1: bool = True) -> str:
        """Why the unexplained torque is beyond what the method absorbs (limit2 N·m on link 2, limit2·F1/F2 on
        link 1 unless not link1: the motor takes link 1's once the belief has adopted it), once each joint has been
        watched for a time constant, or ""."""
        p = self.model
        for i, (d, lim) in enumerate(((self.d[0], limit2 * p.F1 / p.F2 if link1 else math.inf), (self.d[1], limit2))):
            if self.seen[i] >= self.time_constant and abs(d) > lim:
                return (f"unmodelled torque {d:+.3g} N·m on link {i + 1} (above {lim:.3g} N·m; a tilted base, a "
                        f"payload or a cable?): {IDENTIFY}")
        return ""


class Adaptation:
    """What the controller does with the observer (settings ``disturbance_adapt``, ``disturbance_limit``): after
    ``settle`` s of evidence, its belief takes the estimated gravity (adapt), and an unexplained torque beyond the
    limit is a reason to fault (limit > 0)."""

    def __init__(self, model: ArmParams, adapt: bool, limit: float, settle: float = 0.3,
                 slide_limit: float = 0.0) -> None:
        self.observer = DisturbanceObserver(model)
        self.adapt, self.limit, self.settle = adapt, limit, settle
        self.slides = SlideCheck(slide_limit)
        self._adopted = believed_tilt(model)

    @classmethod
    def for_sensors(cls, model: ArmParams, settings: Any, exact: bool) -> Adaptation:
        """As the settings ask, for sensors believed exact. For others the observer is off (per-period
        accelerations from quantised or noisy positions are far too noisy to tell a tilt, docs/real_arm.md), and the
        limit is checked on link 2's own equation over each Stage-1a slide instead (slide_check.py)."""
        limit = settings.disturbance_limit
        return cls(model, settings.disturbance_adapt and exact, limit if exact else 0.0,
                   slide_limit=0.0 if exact else limit)

    def start(self) -> None:
        self.observer.reset()
        self.slides.start()
        self._adopted = believed_tilt(self.observer.model)

    def update(self, t: float, x: tuple[float, float, float, float], tau_held: float, belief: ArmParams,
               evidence: bool = True, measured: State | None = None,
               sliding: bool = False) -> tuple[ArmParams, str]:
        """The belief to use from now on, and why the move must fault ("" if it need not); a sample that is no
        evidence (not evidence) changes neither. measured: the state as measured (its positions, rad, for the
        slide check); sliding: link 2 is driven (Stage 1a)."""
        if measured is not None and self.slides.limit > 0.0:
            return belief, self.slides.update(belief, t, measured[0], measured[1], x[3], sliding and evidence)
        if not (self.adapt or self.limit > 0.0):
            return belief, ""
        ob = self.observer
        if not evidence:
            ob.skip(t, x)
            return belief, ""
        ob.update(t, x, tau_held)
        if max(ob.seen) < self.settle:
            return belief, ""
        # Misses the shape of a tilt explains (small RLS residual) count; scattered ones (an unknown drive delay, say)
        # are not a torque the belief could adopt, nor a reason to fault.
        consistent = ob.noise < CONSISTENT * max(self.limit, ob.gravity()[1], 1e-3)
        reason = ob.excess(self.limit, link1=not self.adapt) if self.limit > 0.0 and consistent else ""
        if self.limit > 0.0 and self.adapt and consistent and not reason:
            g2 = ob.gravity()[1] - ob.model.g2
            if g2 > self.limit and ob.gravity_spread() < 0.3 * self.limit:
                reason = (f"unmodelled gravity on link 2: {g2:.3g} N·m (above {self.limit:.3g} N·m; a tilted base?): "
                          f"{IDENTIFY}")
        if self.adapt and consistent and not reason:
            g = ob.gravity()
            old = self._adopted
            # A tilt the evidence shows (its direction means nothing while the pull is nil), changed enough to matter.
            shown = max(g[0], g[1]) > max(SIGNIFICANT * belief.F2, 3.0 * ob.gravity_spread())
            moved = abs(g[0] - old[0]) + abs(g[1] - old[1]) > 2e-3 * belief.F2 or abs(g[2] - old[2]) > 0.02
            if shown and moved:
                self._adopted = g
                belief = belief.replace(g1=g[0], g2=g[1], gravity_phase=g[2])
        return belief, reason
