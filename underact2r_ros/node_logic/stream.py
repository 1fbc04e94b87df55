"""The joint-state stream as the controller node sees it: the last state, its age, and what the stream
says about itself (a second source, a jump, the arm's reported effort against the commands).

ROS-free and not thread-safe on its own: the MoveSupervisor calls it under its lock. Stamps in s; ages
from the injected monotonic clock (s); torques N·m.
"""

from __future__ import annotations

from collections.abc import Callable

from underact2r_ros.control.monitors import EffortMonitor, PublisherStreams, SourceMonitor, state_jump

State = tuple[float, tuple[float, float, float, float]]  # (stamp, [q1, q2, dq1, dq2])
# s between two watchdog checks (the node checks at 20 Hz) beyond which the check itself was stalled.
STALL_S = 0.2


class StateStream:
    """The latest state and the stream's health. ``sources`` is why the states are believed to come from
    two sources ("" if not): from the states themselves (numbering, stamps) or from the graph's count."""

    def __init__(self, clock: Callable[[], float], log: Callable[[str, str], None], effort_tolerance: float,
                 jump_tolerance: float, zero_grace: float = 0.0) -> None:
        self._clock, self._log = clock, log
        self.state: State | None = None
        self.rx_time: float | None = None
        self._from_stream = ""
        self._from_graph = ""
        self._streams = PublisherStreams()
        self._numbered = False  # the middleware numbers the messages: the streams, not the graph, tell
        self._graph_noted = 0
        self._last_check: float | None = None
        self.reconfigure(effort_tolerance, jump_tolerance, zero_grace)

    def reconfigure(self, effort_tolerance: float, jump_tolerance: float, zero_grace: float = 0.0) -> None:
        """New tolerances: the monitors start afresh (the last state and the graph's verdict are kept).
        zero_grace: s a drive's watchdog zero is ridden through (the controller's state_timeout)."""
        self._monitor = SourceMonitor()
        self.effort = EffortMonitor(effort_tolerance, zero_grace=zero_grace)
        self._jump_tolerance = jump_tolerance

    @property
    def sources(self) -> str:
        return self._from_graph or self._from_stream

    def judged_age(self) -> float | None:
        """The last state's age for the state watchdog (s); None before the first state, and when this check
        itself comes late: the process was stalled (a busy host), its queue may hold states that arrived
        meanwhile, and the next check, after they are taken, judges."""
        now = self._clock()
        late = self._last_check is not None and now - self._last_check > STALL_S
        self._last_check = now
        return None if late or self.rx_time is None else now - self.rx_time

    def age(self) -> float | None:
        """Seconds since the last state arrived (None before the first)."""
        return None if self.rx_time is None else self._clock() - self.rx_time

    def receive(self, t: float, x: tuple[float, float, float, float], seq: int | None,
                idle: bool) -> tuple[State | None, bool]:
        """Take a state; returns the previous one and whether this one repeats it (a re-sent message, which
        counts as arrived but is not news). idle: no move under way (a second source seen while idle clears
        once the stream is clean again, since it only blocks new goals)."""
        prev = self.state
        self.rx_time = self._clock()
        if prev is not None and prev == (t, x):
            return prev, True
        self.state = (t, x)
        reason = self._monitor.update(t, seq)
        if seq:
            self._numbered = True
            if self._streams.update(seq, self.rx_time) and not reason:
                reason = "joint states from two sources: two publishers' numbered states interleave"
        if reason and not self._from_stream:
            self._from_stream = reason
            self._log("error", reason)
        if self._from_stream and idle and self._monitor.clean:
            self._from_stream = ""
        return prev, False

    def fault_reason(self, prev: State | None, t: float, x, effort: float | None, *, move: bool) -> str:
        """Why a running move (move=True) or excitation must end at this state ("" if it may go on): a
        second source, a jump its velocity does not explain, or the reported effort far from every recent
        command. In a move, a jump with the numbering going back names the second source."""
        jump = state_jump(*prev, t, x, self._jump_tolerance) if prev is not None else None
        if move and jump and self._monitor.went_back:
            # A jump with the numbering going backwards: another publisher, not a reset.
            self._from_stream = (f"joint states from two sources: {jump}, from a state numbered "
                                 f"or stamped before the previous one")
            self._log("error", self._from_stream)
        return self.sources or jump or self.effort.update(effort, t) or ""

    def publishers(self, count: int, topic: str) -> str:
        """The graph's publisher count on the joint-state topic; returns the two-source reason ("" if one).

        With numbered messages the graph is not the judge: a killed and restarted plant stays in the graph until
        DDS expires it, sending nothing. Then more publishers than live streams is noted once, and only two live
        streams (receive) are two sources; a pause of every state (a stalled host) leaves none live, and silence is
        the state watchdog's to judge. Without numbers, the graph's count is all there is."""
        if count <= 1:
            self._from_graph = ""
            self._graph_noted = 0
            return ""
        if self._numbered and self.rx_time is not None:
            live = self._streams.live(self._clock())
            if live <= 1:
                self._from_graph = ""
                if self._graph_noted != count:
                    self._graph_noted = count
                    self._log("warning", f"{count} publishers on {topic} in the graph, states arrive from {live}: "
                                         "a stopped or restarted publisher not yet expired by DDS; not a fault")
                return ""
        reason = f"joint states from two sources: {count} publishers on {topic}"
        if not self._from_graph:
            self._log("error", reason)
        self._from_graph = reason
        return reason

    def restart_effort(self, last_tau: float) -> None:
        """A new move or excitation: the effort check starts from the torque last commanded."""
        self.effort.reset()
        self.effort.commanded(last_tau)
