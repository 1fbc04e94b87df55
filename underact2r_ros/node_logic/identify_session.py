"""One ~/identify on the arm: the excitation state by state, the recording, the fit's job and its result.

ROS-free and not thread-safe on its own: the MoveSupervisor calls it under its lock and owns the phase
(IDENTIFYING, FITTING, then DONE | FAULT | CANCELLED). Times are the joint states' stamps (s), torques N·m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from underact2r_ros.config.nodes import ControllerConfig
from underact2r_ros.core.model import ArmParams
from underact2r_ros.identification.excitation import Excitation, nth_excitation
from underact2r_ros.identification.fit import NAMES, Identified, controller_yaml
from underact2r_ros.identification.recording import Recording
from underact2r_ros.node_logic.vetting import FitJob


@dataclass(frozen=True)
class Progress:
    """Where a running excitation is: elapsed and total time (s), segment k of n (from 1)."""

    elapsed: float
    duration: float
    segment: int
    segments: int


@dataclass(frozen=True)
class Step:
    """One state's answer: the torque (N·m), and a fault reason, or fitting once the excitation is done (its job
    then waits in the session: take_fit_job)."""

    tau: float
    fault: str = ""
    fitting: bool = False
    note: str = ""


class IdentifySession:
    """The excitation, its recording and, after the fit, what was identified and what became of it."""

    def __init__(self) -> None:
        self._excitation: Excitation | None = None
        self._samples: list[tuple[float, float, float, float]] = []  # (t, tau, q1, q2)
        self._done: list[Recording] = []  # the excitations finished so far in this ~/identify
        self._ticket = 0
        self._fit_job: FitJob | None = None  # the finished excitation's fit, until the node takes it
        self.identified: Identified | None = None
        self.adopted: ArmParams | None = None
        self.note = ""

    @property
    def running(self) -> bool:
        return self._excitation is not None

    def start(self, t: float, cfg: ControllerConfig) -> str:
        """Start the excitation at stamp t; returns the message to log and answer."""
        self._excitation = Excitation(cfg.excitation, cfg.arm)
        self._excitation.start(t)
        self._samples, self._done = [], []
        self.note = ""
        e = cfg.excitation
        runs = (f"{e.excitations} excitations of {e.duration:g} s" if e.excitations > 1 else
                f"{e.duration:g} s excitation")
        return (f"identification started: {runs} on joint 1 ({e.segments} segments, speed "
                f"limit {e.speed_limit:g} rad/s), then the fit; watch ~/status")

    def step(self, t: float, x, cfg: ControllerConfig) -> Step:
        """The excitation's torque at a state; at its end, the recording becomes a fit job."""
        ex = self._excitation
        if ex is None:  # pragma: no cover - the supervisor steps only a running session
            return Step(0.0, fault="no excitation running")
        tau = ex.update(t, x)
        self._samples.append((t, tau, x[0], x[1]))
        if ex.fault:
            return Step(tau, fault=ex.fault)
        if not ex.done:
            return Step(tau)
        a = self._samples
        try:
            rec = Recording(np.array([r[0] for r in a]), np.array([r[1] for r in a]),
                            np.array([(r[2], r[3]) for r in a]))
        except ValueError as exc:  # e.g. repeated stamps: nothing to fit
            return Step(0.0, fault=f"recording unusable: {exc}")
        self._done.append(rec)
        self._samples = []
        done = f"({len(a)} states over {a[-1][0] - a[0][0]:.1f} s)"
        if len(self._done) < cfg.excitation.excitations:
            # The next one starts at once: its first dwell (zero torque) is the rest between them.
            self._excitation = Excitation(nth_excitation(cfg.excitation, len(self._done)), cfg.arm)
            self._excitation.start(t)
            return Step(tau, note=f"identification: excitation {len(self._done)} of {cfg.excitation.excitations} "
                                  f"done {done}, the next begins")
        self._ticket += 1
        self._excitation = None
        self._fit_job = FitJob(self._ticket, tuple(self._done), cfg.arm, cfg.fit)
        self._done = []
        return Step(tau, fitting=True, note=f"identification: excitation done {done}, fitting")

    def take_fit_job(self) -> FitJob | None:
        """The fit to run off the loop, once, when an excitation has just ended."""
        job, self._fit_job = self._fit_job, None
        return job

    def stop(self) -> None:
        """Drop the excitation and its recording (cancel, fault, or a fit that will not be taken)."""
        self._excitation, self._samples, self._fit_job, self._done = None, [], None, []
        self._ticket += 1  # a fit still running for the old ticket is ignored when it returns

    def is_current(self, job: FitJob) -> bool:
        return job.ticket == self._ticket

    def complete(self, result: Identified, cfg: ControllerConfig) -> str:
        """The fit's result: keep it, write it (identify_output), adopt it (identify_adopt, when the
        controller accepts the arm). Returns the end reason; ``adopted`` holds the arm if it was adopted."""
        self.identified = result
        notes = []
        if cfg.identify_output:
            try:
                with open(cfg.identify_output, "w", encoding="utf-8") as f:
                    f.write(controller_yaml(result, "identified by the controller node's ~/identify"))
                notes.append(f"written to {cfg.identify_output}")
            except OSError as exc:
                notes.append(f"not written to {cfg.identify_output}: {exc.strerror}")
        if cfg.identify_adopt:
            try:
                cfg.settings.validate(result.arm)
            except ValueError as exc:
                notes.append(f"not adopted: {exc}")
            else:
                self.adopted = result.arm
                notes.append("adopted")
        self.note = "; ".join(notes)
        text = ", ".join(f"{n} {v:.4g}" for n, v in zip(NAMES, result.theta, strict=True))
        a = result.arm
        if not a.textbook:
            text += f"; g1 {a.g1:.4g}, g2 {a.g2:.4g}, phase {a.gravity_phase:.4g}, Fs1 {a.static1:.4g}"
        return f"identified {text}" + (f" ({self.note})" if notes else "")

    def progress(self, t: float) -> Progress | None:
        ex = self._excitation
        if ex is None:
            return None
        # Over every excitation of this ~/identify: those done count whole.
        u, s, n = t - ex.t0, ex.settings, len(self._done)
        return Progress(u + n * s.duration, s.duration * s.excitations, ex.reference.segment(u) + 1 + n * s.segments,
                        s.segments * s.excitations)

    def identified_summary(self) -> dict | None:
        """What was identified, as plain values (None before the first fit)."""
        r = self.identified
        if r is None:
            return None
        return {"value": dict(zip(NAMES, map(float, r.theta), strict=True)),
                "std_error": dict(zip(NAMES, map(float, r.std_error), strict=True)),
                "residual_rms": list(r.residual_rms), "condition": r.condition, "rows": list(r.rows),
                "adopted": self.adopted == r.arm, "note": self.note, "effects": _effects_summary(r)}


def _effects_summary(r: Identified) -> dict | None:
    """The real-arm effects found, as plain values (and what the arm took of them)."""
    fx = r.effects
    if fx is None:
        return None
    return {"g1": fx.g1, "g2": fx.g2, "gravity_phase": fx.gravity_phase, "g1_se": fx.g1_se, "g2_se": fx.g2_se,
            "gravity_significant": fx.gravity_significant, "Fs1": fx.Fs1, "Fs1_se": fx.Fs1_se,
            "Fs1_adopted": fx.static_above_coulomb, "drive_delay": fx.drive.delay, "drive_lag": fx.drive.lag}
