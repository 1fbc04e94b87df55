"""The settings of identification, apart from the numerics: the parameter table and the nodes read
them without loading scipy's signal processing (a plant node has no fit to run)."""

from __future__ import annotations

from dataclasses import dataclass

from underact2r_ros.errors import ConfigError

MAX_EXCITATIONS = 20


@dataclass(frozen=True)
class ExcitationSettings:
    """duration: length of the experiment (s); speed_limit: largest |q̇| of either joint (rad/s);
    effort_limit: largest |τ| (N·m); segments: number of segments; dwell: zero-torque rest at each
    segment start (s); bandwidth: velocity-tracking bandwidth (rad/s); seed: the multisine phases;
    dither: peak of the high-frequency torque added in mid-segment (N·m, 0 = none), which tells the drive's
    delay from its lag; rest_wait: the most a dwell is lengthened (s, 0 = never) while either joint still moves at
    its end, so that the segment starts from rest and dates a breakaway (the experiment's length stays duration:
    the waits shorten its last segment); excitations: how many such experiments run back to back (the k-th with
    other phases, excitation.nth_excitation) and are fitted together."""

    duration: float = 50.0
    speed_limit: float = 4.0
    effort_limit: float = 10.0
    segments: int = 8
    dwell: float = 1.5
    bandwidth: float = 3.0
    speed_margin: float = 0.6
    seed: int = 0
    dither: float = 5.0
    rest_wait: float = 2.0
    excitations: int = 1

    def __post_init__(self) -> None:
        checks = (
            ("duration", self.duration, 1.0, 3600.0),
            ("speed_limit", self.speed_limit, 0.05, 100.0),
            ("effort_limit", self.effort_limit, 1e-6, 1e6),
            ("dwell", self.dwell, 0.0, 60.0),
            ("bandwidth", self.bandwidth, 0.1, 200.0),
            ("speed_margin", self.speed_margin, 0.05, 0.95),
            ("dither", self.dither, 0.0, 1e6),
            ("rest_wait", self.rest_wait, 0.0, 60.0),
        )
        for name, v, lo, hi in checks:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
                raise ConfigError(name, f"must be in [{lo}, {hi}], got {v!r}")
        if isinstance(self.segments, bool) or not isinstance(self.segments, int) or not 1 <= self.segments <= 1000:
            raise ConfigError("segments", f"must be an integer in [1, 1000], got {self.segments!r}")
        if isinstance(self.excitations, bool) or not isinstance(self.excitations, int) or not (
                1 <= self.excitations <= MAX_EXCITATIONS):
            raise ConfigError("excitations", f"must be an integer in [1, {MAX_EXCITATIONS}], got {self.excitations!r}")
        if self.dwell >= self.duration / self.segments:
            raise ConfigError("dwell", f"must be shorter than a segment ({self.duration / self.segments:.3g} s), "
                                       f"got {self.dwell!r}")


@dataclass(frozen=True)
class FitSettings:
    """cutoff: low-pass corner (Hz); order: Butterworth order (zero-phase, so twice in effect);
    guard: samples within this long (s) of a stop or reversal of a joint leave that joint's rows;
    slide_speed: |q̇| (rad/s, filtered) above which a joint counts as sliding;
    effects: also identify the real-arm effects (a tilted base, the drive's delay and lag, joint 1's static
    friction), or only the seven textbook parameters;
    resolution: the encoders' count (rad), for dating joint 1's breakaways (0: ideal positions)."""

    cutoff: float = 6.0
    order: int = 4
    guard: float = 0.15
    slide_speed: float = 0.05
    effects: bool = True
    resolution: float = 0.0
