"""Excitation for identification (ROS-free): torque on joint 1 only, designed so that both joints slide
in both directions, stick, and link 2 sweeps its whole circle.

The experiment is a sequence of segments. Each starts with a dwell at zero torque (the arm coasts to
rest and both joints stick, so that every segment begins with a breakaway; a dwell whose end finds a joint still
moving waits up to ``rest_wait`` longer for rest, and the rest of the experiment moves later), then link 1 follows a
velocity reference: a windowed multisine (Schroeder phases, frequencies spread over a decade) or a
spin-and-stop (link 1 runs up one way and stops hard, which throws link 2 round). The torque is a
velocity-tracking law on the model the controller holds, inside the effort limit; what identification
needs is the torque actually commanded, which is recorded, so the model may be far off.

Joint speeds: the reference keeps link 1 under ``speed_margin`` of the speed limit. Link 2 is not
actuated: if either joint exceeds the limit the experiment stops with zero torque (a fault, reported).

Times in s, angles in rad, speeds in rad/s, torques in N·m.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from underact2r_ros.core.model import ArmParams, mass_matrix
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.recording import Recording
from underact2r_ros.identification.settings import ExcitationSettings

# Segment kinds in turn (the first is always a multisine).
KINDS = ("multisine", "sweep", "multisine", "spin")
# Amplitude of segment k (of speed_margin x speed_limit): small first, so that the governor learns how
# fast link 2 swings before the large segments.
LEVELS = (0.3, 0.55, 0.8, 1.0, 0.45, 0.9, 0.65, 1.0)


class Reference:
    """Link 1's velocity reference over the whole experiment, before the governor's gain.

    Segment k (of ``segments``, each duration / segments long) rests for ``dwell``, then moves:
    a multisine of harmonics 1..5-7 of the moving window (0.2-1.5 Hz for the defaults: well under the
    fit's 6 Hz filter), Schroeder phases, under a sin² window; a sweep (one slow period: link 1
    reverses under a steady acceleration, which drives link 2 round its circle); or a spin (up one way,
    hold, a hard stop that throws link 2 on). Each is scaled to peak speed_margin · speed_limit · LEVELS[k].
    """

    def __init__(self, s: ExcitationSettings) -> None:
        self.s = s
        rng = np.random.default_rng(s.seed)
        self.length = s.duration / s.segments
        self.moving = self.length - s.dwell
        self.kinds = [KINDS[k % len(KINDS)] if k > 0 else "multisine" for k in range(s.segments)]
        self.sines = []
        for k in range(s.segments):
            harm = np.unique(np.round(np.geomspace(1.0, 5.0 + k % 3, 6)))
            n = len(harm)
            phase = -np.pi * np.arange(n) * (np.arange(n) + 1) / n + rng.uniform(0.0, 0.5)
            sign = float(rng.choice([-1.0, 1.0]))
            if self.kinds[k] == "spin":  # alternate, so that link 2 is thrown round both ways
                sign = 1.0 if self.kinds[:k].count("spin") % 2 == 0 else -1.0
            self.sines.append((2.0 * np.pi * harm / self.moving, phase, sign))
        grid = np.linspace(0.0, self.moving, 4001)
        self.peak = [max(max(abs(self._raw(k, u)) for u in grid), 1e-9) for k in range(s.segments)]

    def _raw(self, k: int, u: float) -> float:
        w, phase, sign = self.sines[k]
        x = u / self.moving
        if self.kinds[k] == "spin":
            return sign * (math.sin(0.5 * math.pi * x / 0.4) ** 2 if x < 0.4 else 1.0 if x < 0.7
                           else 0.5 * (1.0 + math.cos(math.pi * (x - 0.7) / 0.3)))
        if self.kinds[k] == "sweep":
            return sign * math.sin(2.0 * math.pi * x)
        return math.sin(math.pi * x) ** 2 * float(np.sum(np.sin(w * u + phase)))

    def moving_fraction(self, t: float) -> float:
        """How far into its segment's moving window time t is (0-1), or -1 in a dwell or outside the run."""
        if t < 0.0 or t >= self.s.duration:
            return -1.0
        u = t - self.segment(t) * self.length - self.s.dwell
        return u / self.moving if u >= 0.0 else -1.0

    def segment(self, t: float) -> int:
        """The segment at time t into the experiment."""
        return min(int(max(t, 0.0) // self.length), self.s.segments - 1)

    def __call__(self, t: float) -> tuple[float, float, bool]:
        """(r rad/s, dr/dt rad/s², moving) at time t into the experiment; moving is False in a dwell
        and outside [0, duration)."""
        s = self.s
        if t < 0.0 or t >= s.duration:
            return 0.0, 0.0, False
        k = self.segment(t)
        u = t - k * self.length - s.dwell
        if u < 0.0:
            return 0.0, 0.0, False
        scale = s.speed_margin * s.speed_limit * LEVELS[k % len(LEVELS)] / self.peak[k]
        d = 1e-4
        r0 = self._raw(k, u)
        return scale * r0, scale * (self._raw(k, min(u + d, self.moving)) - r0) / d, True


# Peak joint speed (of speed_limit) the governor aims a segment at.
GOVERN = 0.7
# Peak joint speed of a spin, of its reference's peak, before one has been run.
SPIN_RATIO = 1.2
# A joint above SOFT x speed_limit ends the segment's motion (zero torque until the next one).
SOFT = 0.8
# The dither's frequencies (Hz): above the fit's filter and the arm's own motion, and where a lag of a few ms
# attenuates (a delay does not). Those above DITHER_RATE x the control rate are left out.
DITHER_HZ = (8.0, 13.0, 21.0, 34.0)
DITHER_RATE = 0.2
# The dither covers this part of each segment's motion (of the moving window): after the breakaway that dates
# joint 1's static friction, before the stop. It fades in and out over DITHER_FADE of the window.
DITHER_SPAN = (0.25, 0.95)
DITHER_FADE = 0.05
# A dwell's end finds the arm at rest once both measured angles have stayed within STILL_SPAN of where they were
# STILL_TIME ago: the rest a breakaway is dated from (effects.breakaway_starts asks 0.5 s of it, the segment's
# first samples of motion included). STILL_SPAN is above a count of a 14-bit encoder, so that a count flickering
# at its edge is still.
STILL_TIME = 0.5
STILL_SPAN = 5e-4


def dither_wave(freqs: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, float]:
    """(angular frequencies rad/s, Schroeder phases rad, the sum's peak) of a dither of these frequencies (Hz)."""
    n = len(freqs)
    w = 2.0 * np.pi * np.asarray(freqs, dtype=float)
    phase = -np.pi * np.arange(n) * (np.arange(n) + 1) / max(n, 1)
    grid = np.linspace(0.0, 1.0, 20001)  # the frequencies are whole Hz: one second is a common period
    peak = float(np.max(np.abs(np.sin(np.outer(grid, w) + phase).sum(axis=1)))) if n else 1.0
    return w, phase, max(peak, 1e-9)


class Excitation:
    """The excitation as a controller: ``start(t0)``, ``update(t, y) -> τ``; ``done`` at the end,
    ``fault`` (text) if a joint exceeded the speed limit (torque 0 from then on).

    y = measured (q1, q2, dq1, dq2); a NaN velocity is replaced by the difference of positions.
    model: the arm as believed (only the tracking law uses it).
    """

    def __init__(self, settings: ExcitationSettings, model: ArmParams) -> None:
        self.settings = settings
        self.model = model
        self.reference = Reference(settings)
        self.t0 = 0.0
        self.done = False
        self.fault = ""
        self._prev: tuple[float, float, float] | None = None

    def start(self, t0: float) -> None:
        self.t0 = float(t0)
        self.done = False
        self.fault = ""
        self._prev = None
        self._tlast: float | None = None
        self._v1f = 0.0
        self.gain = 1.0
        self._segment = 0
        self._peak = 0.0
        self._ratio: dict[str, float] = {}
        self._period = math.inf
        self._wave: tuple[np.ndarray, np.ndarray, float] | None = None
        # The reference runs _waited s behind the experiment's clock; segments whose dwell has ended.
        self._waited = 0.0
        self._released = -1
        self._began: float | None = None
        self._still: tuple[float, float, float] | None = None

    def _stillness(self, t: float, y) -> float:
        """How long (s) both measured angles have stayed within STILL_SPAN of where that stretch began."""
        q1, q2 = float(y[0]), float(y[1])
        a = self._still
        if a is None or not (abs(q1 - a[1]) <= STILL_SPAN and abs(q2 - a[2]) <= STILL_SPAN):
            self._still = a = (t, q1, q2)
        return t - a[0]

    def _reference_time(self, t: float, u: float, y) -> tuple[float, bool]:
        """(the reference's time for u s into the experiment, whether a dwell's wait for rest holds it). At a dwell's
        end a segment is released at once if the arm has been still for STILL_TIME, so that an arm that comes to rest
        in its dwells gets the same experiment as without the wait; else the reference stops at the dwell's end
        until it is, or for rest_wait at most."""
        still = self._stillness(t, y)
        ref = self.reference
        ur = u - self._waited
        k = ref.segment(ur)
        if k <= self._released or ref.moving_fraction(ur) < 0.0:
            return ur, False
        if self._began is None:
            self._began = u
        if still >= STILL_TIME or u - self._began >= self.settings.rest_wait:
            self._released, self._began = k, None
            return ur, False
        end = k * ref.length + self.settings.dwell
        self._waited = u - end
        return end, True

    def _dither(self, t: float, u: float) -> float:
        """The dither at time t, u s into the experiment (N·m): its frequencies are chosen by the control period
        once it is known (the first few updates), so that each is at most DITHER_RATE x the rate."""
        x = self.reference.moving_fraction(u)
        lo, hi = DITHER_SPAN
        if self.settings.dither == 0.0 or not (lo < x < hi) or not math.isfinite(self._period):
            return 0.0
        if self._wave is None:
            self._wave = dither_wave(tuple(f for f in DITHER_HZ if f <= DITHER_RATE / self._period))
        w, phase, peak = self._wave
        fade = min(1.0, (x - lo) / DITHER_FADE, (hi - x) / DITHER_FADE)
        return self.settings.dither * fade * float(np.sum(np.sin(w * u + phase))) / peak

    def _velocities(self, t: float, y) -> tuple[float, float]:
        v1, v2 = float(y[2]), float(y[3])
        p = self._prev
        if not (math.isfinite(v1) and math.isfinite(v2)):
            if p is None or t <= p[0]:
                v1 = v2 = 0.0
            else:
                v1, v2 = (y[0] - p[1]) / (t - p[0]), (y[1] - p[2]) / (t - p[0])
        self._prev = (t, float(y[0]), float(y[1]))
        return v1, v2

    def _next_segment(self, k: int) -> None:
        """The governor: the peak joint speed per unit of reference amplitude, per kind of segment,
        sets segment k's gain so that its peak lands near GOVERN x speed_limit. A kind not run yet
        takes a guess (the worst ratio of any kind; a spin's own), which the in-segment coast guards."""
        ref, s = self.reference, self.settings
        done = ref.kinds[self._segment]
        level = self.gain * LEVELS[self._segment % len(LEVELS)]
        if level > 0.0:
            self._ratio[done] = max(self._ratio.get(done, 0.0), self._peak / level)
        kind = ref.kinds[k]
        # A spin's stop leaves link 2 with about link 1's speed: that is its first guess.
        guess = max(self._ratio.values(), default=0.0)
        if kind == "spin":
            guess = SPIN_RATIO * s.speed_margin * s.speed_limit
        ratio = self._ratio.get(kind, guess)
        want = GOVERN * s.speed_limit / (ratio * LEVELS[k % len(LEVELS)]) if ratio > 0.0 else 1.0
        self.gain = min(1.0, want)
        self._segment, self._peak = k, 0.0

    def update(self, t: float, y) -> float:
        s, m = self.settings, self.model
        v1, v2 = self._velocities(t, y)
        if self.done or self.fault:
            return 0.0
        if max(abs(v1), abs(v2)) > s.speed_limit:
            self.fault = (f"joint speed {max(abs(v1), abs(v2)):.3g} rad/s above speed_limit={s.speed_limit} rad/s; "
                          f"excitation stopped with zero torque")
            return 0.0
        u = t - self.t0
        if u >= s.duration:
            self.done = True
            return 0.0
        u, waiting = self._reference_time(t, u, y)
        k = self.reference.segment(u)
        if k != self._segment:
            self._next_segment(k)
        self._peak = max(self._peak, abs(v1), abs(v2))
        if self._peak > SOFT * s.speed_limit:
            # Near the limit: coast (zero torque) to the end of the segment; friction slows both links.
            self.gain = 0.0
        r, dr, moving = self.reference(u)
        if waiting or not moving or self.gain == 0.0:
            return 0.0
        r, dr = self.gain * r, self.gain * dr
        m11 = mass_matrix(m, float(y[1]))[0]
        # A smooth torque: its low-frequency content is what the fit uses, and the filter treats a
        # smooth input exactly. Velocity feedback is low-passed (the differenced speed is noisy) and the
        # friction feed-forward is a smooth sign.
        a = 1.0 - math.exp(-s.bandwidth * 4.0 * (t - self._tlast)) if self._tlast is not None else 1.0
        if self._tlast is not None and t > self._tlast:
            self._period = min(self._period, t - self._tlast)
        self._tlast = t
        self._v1f += a * (v1 - self._v1f)
        tau = m11 * (dr + s.bandwidth * (r - self._v1f)) + m.b1 * r + m.F1 * math.tanh(r / 0.05)
        tau += self._dither(t, u)
        return max(-s.effort_limit, min(s.effort_limit, tau))


def experiment(plant, excitation: Excitation, rate_hz: float, sensor=None) -> Recording:
    """Run the excitation against a plant (``step(tau, dt)``, ``x``, ``t``: the exact plant) at rate_hz,
    torque held per period, measuring through sensor (:class:`~underact2r_ros.core.sensors.Sensor`, None =
    exact). The recording holds the measured positions and the true states."""
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ConfigError("rate", f"must be > 0 Hz, got {rate_hz!r}")
    h = 1.0 / rate_hz
    if sensor is not None:
        sensor.reset()
        sensor.model.check_period(h, "excitation period")
    t0 = plant.t
    excitation.start(t0)
    n = int(math.ceil(excitation.settings.duration * rate_hz)) + 1
    ts, taus, qs, xs = np.empty(n), np.empty(n), np.empty((n, 2)), np.empty((n, 4))
    for k in range(n):
        t = t0 + k * h
        x = plant.x
        y = sensor.measure(t, x) if sensor is not None else x
        tau = excitation.update(t, y)
        ts[k], taus[k], qs[k], xs[k] = t, tau, y[:2], x
        if k + 1 < n:
            plant.step(tau, h)
    return Recording(ts, taus, qs, xs, excitation.fault)


def held_out(settings: ExcitationSettings) -> ExcitationSettings:
    """A shorter experiment with other phases, for validation: 40% of the duration and of the segments."""
    segments = max(1, round(0.4 * settings.segments))
    return replace(settings, seed=settings.seed + 1, duration=0.4 * settings.duration, segments=segments)


def nth_excitation(settings: ExcitationSettings, k: int) -> ExcitationSettings:
    """The k-th of several excitations fitted together (k = 0: settings itself): the same design with other
    phases, none of them the held-out run's (:func:`held_out` takes seed + 1)."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ConfigError("excitations", f"an excitation's index must be an integer >= 0, got {k!r}")
    return settings if k == 0 else replace(settings, seed=settings.seed + 1 + k)
