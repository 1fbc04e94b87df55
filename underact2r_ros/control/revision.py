"""A planned move whose belief is revised on the way: stop, and plan the rest again (``disturbance_replan``).

A plan made for a level arm builds link-1 speed that a tilted arm's brake cannot take: the plan's Stage-1a
maneuvers are chosen near the cone's edge on the belief, and the unmodelled gravity on link 1 speeds it up (on
the 100 seeded pairs at a 0.25° tilt nobody identified, 17 moves faulted "braking infeasible"). The disturbance
observer knows the tilt within Stage 1a, but the plan cannot use it. So once the belief adopts a tilt in Stage 1,
link 1 is brought to rest (the cancel's brake, at the current elbow) and the rest of the move is planned again
from where the arm stopped, on the revised belief. The controller does not plan: whoever started the move gives
it the replanner (planning/planner.py's :func:`~underact2r_ros.planning.planner.replanner`), and a move started
without one keeps its plan and adapts as before (the planner's own predictions, the controller node).
"""

from __future__ import annotations

import math
from typing import Final

from underact2r_ros.control.disturbance import SIGNIFICANT, DisturbanceObserver, believed_tilt
from underact2r_ros.control.legs import Legs
from underact2r_ros.core.interfaces import Replan
from underact2r_ros.core.model import ArmParams

# The observer's spread of link 2's gravity (× F2) under which its tilt is taken as known and the move planned again.
# Its first adoption comes at a spread near F2 (0.3 s into Stage 1a): replanned on that, a 0.5° tilt's moves were
# refused or faulted on estimates 10–15% off; at this spread, 0.1–0.2 s later, they are within about 1%.
REVISION_SPREAD: Final = 0.05
# A tilt pulls both links along one direction: the fitted pulls must agree within this (rad), and link 2's be
# significant. An unknown drive lag and delay read as a "tilt" too, with the two directions 25–165° apart or no pull
# on link 2; planned again on it, that condition's 100 seeded pairs fell from 48% to 14%.
REVISION_ANGLE: Final = math.radians(10.0)
# The revision's stop may take this many stage1b_timeouts. It comes in Stage 1a, wherever the tilt became known, and
# often where gravity on link 2 takes most of the cone, so the brake decelerates link 1 only slowly: at a 0.5° tilt
# three such stops took 10.3–11.5 s, and each move then reached its goal. A stop that does not end is still a fault.
REVISION_STOP_SPANS: Final = 2.0


class Revision:
    """Whether, and how, the move under way is planned again once (one revision per move: the revised plan's own
    refinements of the tilt are small and are adopted as the move goes)."""

    def __init__(self) -> None:
        self._replan: Replan | None = None
        self.pending = False  # stopping, to plan again at rest
        self._spent = False

    def start(self, replan: Replan | None, enabled: bool) -> None:
        """A new move: replan is used only if enabled (the settings' disturbance_replan: its one gate)."""
        self._replan = replan if enabled else None
        self.pending = self._spent = False

    def due(self, in_stage1: bool, model: ArmParams, belief: ArmParams, observer: DisturbanceObserver) -> str:
        """Why the move should stop now to be planned again ("" if not): the belief adopted a tilt in Stage 1, the
        observer knows it well enough, and it has a tilt's shape."""
        if self._replan is None or self._spent or not in_stage1 or believed_tilt(belief) == believed_tilt(model):
            return ""
        if observer.gravity_spread() > REVISION_SPREAD * model.F2:
            return ""
        _, pull2, apart = observer.pulls()
        if pull2 < SIGNIFICANT * model.F2 or apart > REVISION_ANGLE:
            return ""
        self._spent = self.pending = True
        g1, g2, phi = believed_tilt(belief)
        return (f"belief revised: a tilt's gravity adopted (g1 {g1:.3g} N·m, g2 {g2:.3g} N·m, downhill "
                f"{phi:.3g} rad): link 1 brought to rest to plan the rest of the move again")

    def legs(self, q: tuple[float, float], belief: ArmParams, place_all: bool) -> Legs | None:
        """The rest of the move from rest at q (rad) on the revised belief (GoalRefused with the reasons); None while
        a replanner that plans off the loop has no answer yet (ask again next period)."""
        assert self._replan is not None, "a pending revision has a replanner"
        plan = self._replan(q, belief)
        if plan is None:
            return None
        self.pending = False
        return Legs.of(plan[0], plan[1], place_all)
