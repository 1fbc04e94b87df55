"""State estimation from real sensors (ROS-free): q, q̇ and which joint is stuck, from measured positions.

Three estimators behind one interface (``start(t, y)``, ``update(t, y, tau) -> Estimate``), where
y = (q1, q2, dq1, dq2) is the measurement (NaN velocities when the sensor gives none) and tau the
joint-1 torque held since the previous sample:

- ``none``: the measurement as it is (ideal sensors, exact velocities: the paper's setting);
- ``model``: a Kalman filter whose prediction is the controller's own exact stick–slip model fed the
  applied torque. A joint the model holds stuck stays exactly still until a CUSUM test on its
  position innovations says it moved: stiction is strong evidence that a low-pass filter throws away;
- ``lsq``: model-free, a causal least-squares quadratic over a window of positions, with velocity 0
  while the count has not changed (for comparison: benchmarks/RESULTS.md).

Angles in rad, velocities in rad/s, torques in N·m, times in s.
"""

from __future__ import annotations

import math
from collections import deque
from functools import lru_cache
from typing import Final

import numpy as np

from underact2r_ros.core.model import ArmParams, mass_matrix, mode_dynamics, sliding_friction
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import SensorModel

ESTIMATORS = ("auto", "none", "model", "lsq")

# CUSUM on standardised innovations: drift k and threshold h. Noise alone (Gaussian, unit variance)
# raises an alarm about once in e^(2 k h) / (2 k²) ~ 1e8 samples (Siegmund's approximation): a year of
# moves at 250 Hz; a shift of 3σ is caught in h / (3 − k) = 5 samples.
CUSUM_K: Final = 1.0
CUSUM_H: Final = 10.0
# A joint the model has just stopped counts as stuck only once its readings confirm it: right after
# the model's stop the real joint may still creep (the model's friction or inertia a little off), and a
# controller that took it for stuck would push with static friction on its side when it is not.
# SLOPE_Z: a creep test at 5 standard errors; MAX_FIT: readings the test learns from.
SLOPE_Z: Final = 5.0
MAX_FIT: Final = 200


class Estimate:
    """x = (q1, q2, dq1, dq2) estimated; stuck[i]: joint i is held by static friction (known to be
    exactly still: the model holds it and its readings have confirmed it); released[i]: joint i was
    stuck and this sample showed it moving. A joint with velocity exactly 0 that is not stuck has just
    stopped in the model, unconfirmed: which way it may still creep is unknown. Immutable, compared by value:
    not a dataclass, whose generated __init__ runs as Python even compiled (one a period: a tenth of a rollout)."""

    def __init__(self, x: tuple[float, float, float, float], stuck: tuple[bool, bool] = (False, False),
                 released: tuple[bool, bool] = (False, False)) -> None:
        self._x, self._stuck, self._released = x, stuck, released

    @property
    def x(self) -> tuple[float, float, float, float]:
        return self._x

    @property
    def stuck(self) -> tuple[bool, bool]:
        return self._stuck

    @property
    def released(self) -> tuple[bool, bool]:
        return self._released

    def _key(self) -> tuple[tuple[float, float, float, float], tuple[bool, bool], tuple[bool, bool]]:
        return self._x, self._stuck, self._released
    def __eq__(self, other: object) -> bool:
        return isinstance(other, Estimate) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return f"Estimate(x={self._x!r}, stuck={self._stuck!r}, released={self._released!r})"

    def __reduce__(self) -> tuple[type, tuple[object, ...]]:
        return Estimate, self._key()


@lru_cache(maxsize=256)
def kalman_gains(h: float, position_std: float, accel_std: float) -> tuple[float, float, float, float]:
    """Steady-state Kalman filter of a double integrator sampled every h s, position measured with
    noise position_std (rad), acceleration uncertain by accel_std (rad/s², white over a period).

    Returns (k_q, k_v, std_q, std_v): the gains on the position innovation (1, 1/s) and the standard
    deviations of the corrected position (rad) and velocity (rad/s).
    """
    r = max(position_std, 1e-9) ** 2
    a = np.array([[1.0, h], [0.0, 1.0]])
    g = np.array([[0.5 * h * h], [h]])
    q = (accel_std ** 2) * (g @ g.T) + 1e-30 * np.eye(2)
    c = np.array([[1.0, 0.0]])
    from scipy.linalg import solve_discrete_are  # only a model estimator needs it: not at import

    p = solve_discrete_are(a.T, c.T, q, np.array([[r]]))  # prior covariance
    k = p @ c.T / (p[0, 0] + r)
    post = (np.eye(2) - k @ c) @ p
    return float(k[0, 0]), float(k[1, 0]), math.sqrt(max(post[0, 0], 0.0)), math.sqrt(max(post[1, 1], 0.0))


class _Cusum:
    """Two-sided CUSUM of standardised values; alarm when either side exceeds CUSUM_H."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.hi = self.lo = 0.0
        self.n = 0  # samples since the statistic last sat at zero

    def add(self, z: float) -> bool:
        self.hi = max(0.0, self.hi + z - CUSUM_K)
        self.lo = max(0.0, self.lo - z - CUSUM_K)
        self.n = self.n + 1 if (self.hi > 0.0 or self.lo > 0.0) else 0
        return self.hi > CUSUM_H or self.lo > CUSUM_H


class Estimator:
    """What the controller asks of an estimator; each one below is one. A common base, not a union of the three:
    compiled, a method of a union is called the Python way. The measurement y = (q1, q2, dq1, dq2) is a fixed
    tuple (the controller's; compiled, a tuple of four floats passes unboxed where a sequence would be built)."""

    name = ""

    def start(self, t: float, y: tuple[float, float, float, float]) -> Estimate:
        raise NotImplementedError

    def update(self, t: float, y: tuple[float, float, float, float], tau: float) -> Estimate:
        raise NotImplementedError

    def velocity_std(self, i: int = 1) -> float:
        """The spread of the velocity estimate of joint i (0 or 1), rad/s."""
        raise NotImplementedError


class PassThrough(Estimator):
    """The measurement is the estimate (exact velocities required)."""

    name = "none"

    def start(self, t: float, y: tuple[float, float, float, float]) -> Estimate:
        return self.update(t, y, 0.0)

    def update(self, t: float, y: tuple[float, float, float, float], tau: float) -> Estimate:
        return Estimate((float(y[0]), float(y[1]), float(y[2]), float(y[3])))

    def velocity_std(self, i: int = 1) -> float:
        """0: the sensor's velocities are taken as they come."""
        return 0.0


class _StuckTest:
    """Per joint, while the model holds it stuck: do its readings agree?

    Three tests, each of which noise alone passes with negligible probability: a reading more than two
    counts (and 6σ) from the readings' mean (a jump); a CUSUM on the deviations from that mean (a step);
    the least-squares slope of the readings since the stop, more than SLOPE_Z of its own standard error
    (a creep). The stop is *confirmed* once even a creep the readings cannot rule out would have been
    stopped by friction: over the n readings the mean speed is at most |slope| + 3 standard errors,
    and a joint still sliding at their end, decelerated by at least ``decel`` (friction left over
    beyond what the torque needs), would have averaged more than decel·n·h/2.
    """

    def __init__(self, std: float, resolution: float) -> None:
        self.std = max(std, 1e-12)
        self.hard = 2.0 * resolution + 6.0 * std
        self.cusum = _Cusum()
        self.begin(0.0)

    def begin(self, q: float) -> None:
        self.first = q
        self.n = 0
        self.sy = self.sky = 0.0  # sums of (y - first) and k (y - first), k = 0, 1, ... the sample index
        self.slope = 0.0  # rad per sample
        self.cusum.reset()

    def mean(self) -> float:
        return self.first + self.sy / self.n if self.n else self.first

    def slope_std(self) -> float:
        """Standard error of the slope of n readings, rad per sample (inf below 3 readings)."""
        n = self.n
        return self.std * math.sqrt(12.0 / (n * (n * n - 1.0))) if n >= 3 else math.inf

    def speed_bound(self, h: float) -> float:
        """The fastest creep the readings cannot rule out (rad/s; inf below 3 readings)."""
        return (abs(self.slope) + 3.0 * self.slope_std()) / h

    def confirmed(self, decel: float, h: float) -> bool:
        """Stopped beyond doubt, given the least deceleration decel (rad/s²) friction puts on a creep."""
        if self.n < 3 or decel <= 0.0:
            return False
        return 0.5 * decel * self.n * h >= (abs(self.slope) + 3.0 * self.slope_std()) / h

    def moved(self, y: float) -> bool:
        """Add reading y of the still joint; True once the readings say it moves."""
        d = y - self.mean()
        if self.cusum.add(d / self.std) or abs(d) > self.hard:
            return True
        if self.n >= MAX_FIT:  # enough: learning on would let a slow creep drag the mean along
            return False
        k, r = self.n, y - self.first
        self.n += 1
        self.sy += r
        self.sky += k * r
        n = self.n
        if n >= 4:
            sk, skk = n * (n - 1) / 2.0, (n - 1) * n * (2 * n - 1) / 6.0
            self.slope = (n * self.sky - sk * self.sy) / (n * skk - sk * sk)
            return abs(self.slope) > SLOPE_Z * self.slope_std()
        return False


class ModelObserver(Estimator):
    """Kalman filter around the controller's exact stick–slip model of the arm (see module docstring).

    Args:
        model: the controller's belief of the arm.
        sensors: the sensor model (noise and counts set the filter's measurement noise).
        accel_std: acceleration uncertainty of the model, rad/s² (model error, unmodelled loads).

    Measured velocities are not used: the estimator is for sensors whose velocity cannot be trusted.

    The gains are the steady-state ones for the sample interval seen (cached per 10 µs of interval).
    """

    name = "model"

    def __init__(self, model: ArmParams, sensors: SensorModel, accel_std: float = 2.0) -> None:
        self.model = model
        self.sensors = sensors
        self.accel_std = accel_std
        self._tests = [_StuckTest(sensors.position_std(i), sensors.resolution(i)) for i in (0, 1)]
        self._half = [0.5 * sensors.resolution(i) for i in (0, 1)]
        self._plant: StickSlipPlant | None = None
        self._t = 0.0
        self._tau = 0.0
        self.h = 4e-3
        self.gains = self._gains(self.h)

    def _gains(self, h: float) -> list[tuple[float, float, float, float]]:
        h = max(round(h, 5), 1e-5)
        return [kalman_gains(h, self.sensors.position_std(i), self.accel_std) for i in (0, 1)]

    def velocity_std(self, i: int = 1) -> float:
        """Standard deviation of a sliding joint i's velocity estimate (Gaussian figure), rad/s."""
        return self.gains[i][3]

    def start(self, t: float, y: tuple[float, float, float, float]) -> Estimate:
        """Begin at the measured positions, at rest."""
        self._plant = StickSlipPlant(self.model, (float(y[0]), float(y[1])), (0.0, 0.0), max_substep=self.h, t0=t)
        self._t = t
        for i in (0, 1):
            self._tests[i].begin(float(y[i]))
        return self._estimate((False, False))

    def update(self, t: float, y: tuple[float, float, float, float], tau: float) -> Estimate:
        p = self._plant
        assert p is not None, "start() first"
        if p is None:
            return self.start(t, y)
        dt = t - self._t
        self._t = t
        self._tau = tau
        if dt > 0.0:
            if abs(dt - self.h) > 1e-5:
                self.h = dt
                self.gains = self._gains(dt)
            p.max_substep = min(dt, 4e-3)
            was = p.stuck
            p.step(tau, dt)
            for i in (0, 1):
                if p.stuck[i] and not was[i]:
                    self._tests[i].begin(p.x[i])
        x = list(p.x)
        released = [False, False]
        for i in (0, 1):
            yi = float(y[i])
            if p.stuck[i]:
                test = self._tests[i]
                if not test.moved(yi):
                    x[i] = test.mean()
                    x[2 + i] = 0.0
                    continue
                # It moved: slide from the reading, at the pace the deviation built up over.
                released[i] = True
                n = max(test.cusum.n, 1)
                x[2 + i] = (yi - test.mean()) / (n * self.h)
                x[i] = yi
                continue
            kq, kv = self.gains[i][0], self.gains[i][1]
            e = yi - x[i]
            # A reading says only that the joint is inside its count's cell: a prediction inside it
            # is consistent and left alone; one outside is pulled towards the cell (set membership).
            half = self._half[i]
            if half:
                e = e - max(-half, min(half, e))
            x[i] += kq * e
            v0 = x[2 + i]
            x[2 + i] += kv * e
            # A correction that reverses the velocity passes through rest, where static friction grabs:
            # 0 exactly lets the model decide whether the joint sticks.
            if x[2 + i] * v0 < 0.0:
                x[2 + i] = 0.0
        if released[0] or released[1]:
            # Set a released joint's velocity exactly non-zero so that the model lets it slide.
            for i in (0, 1):
                if released[i] and x[2 + i] == 0.0:
                    x[2 + i] = 1e-9
        before = p.stuck
        p.set_state((x[0], x[1]), (x[2], x[3]))
        for i in (0, 1):
            if p.stuck[i] and not before[i]:  # the correction brought it to rest
                self._tests[i].begin(x[i])
        return self._estimate((released[0], released[1]))

    def _estimate(self, released: tuple[bool, bool]) -> Estimate:
        p = self._plant
        assert p is not None, "start() first"
        st = p.stuck
        if not (st[0] or st[1]):
            return Estimate(p.x, (False, False), released)
        x = p.x
        d = mode_dynamics(self.model, x, self._tau, (0 if st[0] else 1, 0 if st[1] else 1))
        m = mass_matrix(self.model, x[1])
        f1, f2, m11, m22 = d[2], d[3], m[0], m[2]
        tests = self._tests
        # Half the friction the torque leaves over: the model's F may be a little high. A creep no faster than the
        # readings allow meets at least the friction at that speed (above Coulomb where the belief has a rise).
        level = sliding_friction(self.model, tests[0].speed_bound(self.h), tests[1].speed_bound(self.h))
        decel = (0.5 * (level[0] - abs(f1)) / m11, 0.5 * (level[1] - abs(f2)) / m22)
        stuck = (st[0] and tests[0].confirmed(decel[0], self.h), st[1] and tests[1].confirmed(decel[1], self.h))
        return Estimate(x, stuck, released)


class WindowedLsq(Estimator):
    """Causal least-squares differentiator: a quadratic through the last ``window`` positions, its slope
    at the newest one; velocity 0 (and the joint reported stuck) while the reading has not changed for
    ``still_samples`` samples. Model-free; uses the actual sample times."""

    name = "lsq"

    def __init__(self, sensors: SensorModel, window: int = 12, still_samples: int = 8) -> None:
        self.sensors = sensors
        self.window = window
        self.still_samples = still_samples
        self._hist: deque[tuple[float, float, float]] = deque(maxlen=window)

    def velocity_std(self, i: int = 1) -> float:
        """Standard deviation of the window's slope at its newest sample (quadratic fit, white errors,
        nominal 4 ms samples), rad/s."""
        n, h = self.window, 4e-3
        return 2.0 * self.sensors.position_std(i) * math.sqrt(12.0 / (n * (n * n - 1.0))) / h

    def start(self, t: float, y: tuple[float, float, float, float]) -> Estimate:
        self._hist.clear()
        return self.update(t, y, 0.0)

    def update(self, t: float, y: tuple[float, float, float, float], tau: float) -> Estimate:
        self._hist.append((t, float(y[0]), float(y[1])))
        h = np.array(self._hist)
        n = len(h)
        v = [0.0, 0.0]
        q = [float(y[0]), float(y[1])]
        stuck = [False, False]
        for i in (0, 1):
            col = h[:, 1 + i]
            k = min(n, self.still_samples)
            if n >= 2 and np.all(col[-k:] == col[-1]) and k == self.still_samples:
                stuck[i] = True
                continue
            if n >= 3:
                tt = h[:, 0] - h[-1, 0]
                a = np.vander(tt, 3)  # [t², t, 1]
                coef, *_ = np.linalg.lstsq(a, col, rcond=None)
                v[i], q[i] = float(coef[1]), float(coef[2])
            elif n == 2 and h[1, 0] > h[0, 0]:
                v[i] = float((col[1] - col[0]) / (h[1, 0] - h[0, 0]))
        return Estimate((q[0], q[1], v[0], v[1]), (stuck[0], stuck[1]))


def make_estimator(name: str, model: ArmParams, sensors: SensorModel,
                   accel_std: float = 2.0) -> Estimator:
    """The estimator ``name`` (``auto``: none for exact positions and velocities, else model).
    ``none`` takes the measured velocities as they come (differenced ones too: today's baseline)."""
    if name == "auto":
        name = "none" if sensors.exact_positions and sensors.velocity_source == "exact" else "model"
    if name == "none":
        if sensors.velocity_source == "none":
            raise ValueError("estimator 'none' needs measured velocities: velocity_source is 'none'")
        return PassThrough()
    if name == "model":
        return ModelObserver(model, sensors, accel_std)
    if name == "lsq":
        return WindowedLsq(sensors)
    raise ValueError(f"estimator must be one of {ESTIMATORS}, got {name!r}")

