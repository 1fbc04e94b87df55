"""Checks on the measurement stream that a real setup gets wrong (ROS-free).

Each monitor sees one joint state at a time and says, in words, what is wrong:

- :func:`state_jump`: a position change the reported velocities cannot explain
  (a reset of the plant, an encoder re-zeroed, another arm's states);
- :class:`SourceMonitor`: joint states from more than one publisher;
- :class:`EffortMonitor`: the torque the arm reports applying is not one the
  controller commanded (clamped by the drive, a second controller on the topic).

States are x = [q1, q2, dq1, dq2] in rad, rad/s; times in s; torques in N·m.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import ClassVar


def state_jump(t0: float, x0: Sequence[float], t1: float, x1: Sequence[float], tolerance: float) -> str | None:
    """The reason, if the move from (t0, x0) to (t1, x1) cannot be explained by the velocities.

    The trapezoid rule predicts each position change from the two velocities; its error is
    of order h^2 |q̈|, far below ``tolerance`` (rad) for any motion this arm makes at the
    sample rates it runs at, so an excess is a jump, not dynamics.
    """
    h = max(0.0, t1 - t0)
    for j in (0, 1):
        dq = x1[j] - x0[j]
        if not (math.isfinite(x0[j + 2]) and math.isfinite(x1[j + 2])):
            continue  # no velocity reported (JointState without it): nothing to check against
        explained = 0.5 * h * (x0[j + 2] + x1[j + 2])
        if abs(dq - explained) > tolerance:
            return (f"state jumped: q{j + 1} changed by {dq:.4g} rad in {h:.4g} s, "
                    f"the velocities explain {explained:.4g} rad (jump_tolerance={tolerance} rad)")
    return None


class SourceMonitor:
    """Notices joint states that come from two publishers at once.

    One publisher numbers its messages in increasing order and stamps them in
    increasing time. Two interleave: the numbers (when the middleware gives
    them) and the stamps then go backwards again and again. ``anomalies`` of
    those within the last ``window`` states mean two sources.
    """

    def __init__(self, anomalies: int = 3, window: int = 50) -> None:
        self.anomalies = anomalies
        self.window = window
        self.reset()

    def reset(self) -> None:
        self._seq: int | None = None
        self._t: float | None = None
        self._recent: deque[int] = deque(maxlen=self.window)
        self.went_back = False  # the latest state's number or stamp went backwards

    @property
    def clean(self) -> bool:
        """A full window of states without an anomaly."""
        return len(self._recent) == self.window and not any(self._recent)

    def update(self, t: float, seq: int | None = None) -> str | None:
        """Take one state's stamp t (s) and publication sequence number; the reason when two sources."""
        back = (seq is not None and self._seq is not None and seq <= self._seq) or (
            self._t is not None and t < self._t)
        self.went_back = back
        self._recent.append(1 if back else 0)
        self._seq = seq if seq is not None else self._seq
        self._t = t
        if sum(self._recent) >= self.anomalies:
            return (f"joint states from two sources: stamps or sequence numbers went backwards "
                    f"{sum(self._recent)} times in the last {len(self._recent)} states")
        return None


class PublisherStreams:
    """Which publishers' states are arriving, told apart by their publication sequence numbers.

    Each publisher numbers its messages 1, 2, 3, ... A message continues the stream whose last number is the
    largest below its own; one numbered at or below every stream's last starts a new stream (a restarted
    publisher starts again at 1). A stream that has been silent for ``expiry`` s is gone. Two sources are two
    streams that both go on: a message continuing a stream after a newer one began. A dead publisher the graph
    still lists (until DDS expires it, 18 to 37 s) sends nothing, so it never counts.
    """

    def __init__(self, expiry: float = 1.0) -> None:
        self.expiry = expiry
        self._streams: list[list[float]] = []  # [last number, last arrival s, created order]
        self._created = 0

    def update(self, seq: int, now: float) -> bool:
        """Take one message's number at arrival time now (s); True when a second stream goes on."""
        self._streams = [s for s in self._streams if now - s[1] <= self.expiry]
        below = [s for s in self._streams if s[0] < seq]
        if not below:
            self._created += 1
            self._streams.append([float(seq), now, float(self._created)])
            return False
        head = max(below, key=lambda s: s[0])
        head[0], head[1] = float(seq), now
        return any(s[2] > head[2] for s in self._streams)

    def live(self, now: float | None = None) -> int:
        """Streams heard from within the expiry of now (s; default: as of the last update)."""
        if now is None:
            return len(self._streams)
        return sum(1 for s in self._streams if now - s[1] <= self.expiry)


class EffortMonitor:
    """Compares the torque the arm reports applying with the torques commanded.

    A reported effort counts as matching when it is within ``tolerance`` (N·m)
    of any of the last ``history`` commands (the drive may apply a command one
    or more periods late). ``periods`` mismatches in a row give the reason.

    A reported zero is the drive's command watchdog holding the safe state while commands were late: a host
    stall of this class of machine (100-300 ms) trips a 0.1 s watchdog. For up to ``zero_grace`` s it is a known
    disturbance, not an effort fault (the move's own checks judge its effect: slip, braking, settling); longer,
    it ends the move with that reason. Times in s.
    """

    def __init__(self, tolerance: float, history: int = 25, periods: int = 5, zero_grace: float = 0.0) -> None:
        self.tolerance = tolerance
        self.periods = periods
        self.zero_grace = zero_grace
        self._sent: deque[float] = deque(maxlen=history)
        self._bad = 0
        self._zero_since: float | None = None
        self.zero_holds = 0  # watchdog intervals ridden through

    def reset(self) -> None:
        self._sent.clear()
        self._bad = 0
        self._zero_since = None

    def commanded(self, tau: float) -> None:
        self._sent.append(float(tau))

    def update(self, effort: float | None, t: float | None = None) -> str | None:
        """Take the reported joint-1 effort (None: not reported) at stamp t (s); the reason on a persistent
        mismatch."""
        if effort is None or self.tolerance <= 0.0 or not self._sent or not math.isfinite(effort):
            return None
        nearest = min(self._sent, key=lambda c: abs(c - effort))
        if abs(nearest - effort) <= self.tolerance:
            self._bad = 0
            self._zero_since = None
            return None
        if effort == 0.0 and t is not None and self.zero_grace > 0.0:
            if self._zero_since is None:
                self._zero_since, self._bad = t, 0
                self.zero_holds += 1
            held = t - self._zero_since
            if held <= self.zero_grace:
                return None
            return (f"the drive held zero torque for {held:.3f} s (> {self.zero_grace:g} s, state_timeout) while "
                    f"{nearest:.4g} N m was commanded: its command watchdog, commands arriving late")
        self._bad += 1
        if self._bad >= self.periods:
            return (f"applied torque differs from the commanded one: the arm reports {effort:.4g} N m, "
                    f"the nearest recent command is {nearest:.4g} N m (effort_tolerance={self.tolerance} N m), "
                    f"{self._bad} states in a row: clamped by the drive, zeroed by its command watchdog "
                    f"(commands arriving late?), or another controller on the topic")
        return None


class LockstepGate:
    """The plant's side of lockstep: advance once per published state, on its answer.

    A command carries the stamp (ns) of the state it answers, or ``UNSOLICITED``
    (the controller's zero torque on a fault or at exit), or nothing (``None``,
    a foreign controller). Only the first answer to the latest published state
    advances the plant; an answer to an older state is stale and ignored, so
    extra messages on either side never leave a second exchange in flight.
    """

    UNSOLICITED: ClassVar[str] = "unsolicited"
    _ANSWERS: ClassVar[str] = "answers "

    @classmethod
    def label(cls, answers: int | None) -> str:
        """The command's label: ``"answers <ns>"`` (the stamp of the state it answers) or ``UNSOLICITED`` (None:
        a zero on a fault or at exit)."""
        return cls.UNSOLICITED if answers is None else f"{cls._ANSWERS}{int(answers)}"

    @classmethod
    def answers_of(cls, labels: Sequence[str]) -> int | str | None:
        """What a command with these layout labels answers: a stamp (ns), ``UNSOLICITED``, or None (not ours)."""
        if len(labels) != 1:
            return None
        if labels[0] == cls.UNSOLICITED:
            return cls.UNSOLICITED
        if labels[0].startswith(cls._ANSWERS):
            try:
                return int(labels[0][len(cls._ANSWERS):])
            except ValueError:
                return None
        return None

    def __init__(self) -> None:
        self.latest: int | None = None
        self.answered = True

    def published(self, stamp_ns: int) -> None:
        """A state with this stamp went out (the same stamp again, a re-send, changes nothing)."""
        if stamp_ns != self.latest:
            self.answered = False
        self.latest = stamp_ns

    def verdict(self, answers: int | str | None) -> str:
        """'answer' (the first answer to the latest state: apply, then step), 'apply' (take the
        torque, do not step) or 'stale' (ignore: it answers an older state, or one already answered)."""
        if answers == self.UNSOLICITED:
            return "apply"
        if answers is None or answers == self.latest:
            if not self.answered:
                return "answer"
            return "apply" if answers is None else "stale"
        return "stale"

    def consume(self) -> None:
        """The latest state got its answer."""
        self.answered = True
