"""Routes over held rests on a tilted base (ROS-free, pure): elbow waypoints whose brakes each leave link 2 held.

On a level arm any rest holds link 2, so the leg search of planner.py only asks how far each leg may go. On a
tilted one gravity pulls link 2 with G2 = g2 cos(q1 + q2 − φ), and only the attitudes θ = q1 + q2 in a band around
link 2's stable and its inverted rest hold it (|G2| < F2). Every leg's brake must end inside one, the final one
inside the goal's own or the other (Stage 2 moves θ with link 1, and crosses between the bands only as a swing:
control/gravity_profile.py), and where a leg's brake lands
depends on where link 1 starts it: gravity acts through Stage 1a. Evenly split legs rarely manage all of that at a
known 1° tilt (RESULTS §4x), so where the leg search of planner.py refuses, this search looks for such rests:

- breadth first from the start (at rest; where link 2 cannot rest there, the first leg's Stage 1a starts with it
  sliding and its brake must catch it), up to DEPTH legs deep, the KEEP rests nearest the goal's elbow kept per
  level (those on the goal's side of link 2's gravity first);
- from each rest, the final leg to the goal first; then legs to elbow steps of a grid (STEP, the short way round,
  as Stage 1a turns) and to fractions of the way to the goal's elbow, nearest the goal's first, each kept only if
  its brake leaves link 2 held by the belief plant's count with |G2| within BAND_SHARE of F2 − c.

Each final leg that reaches the goal yields its waypoints; the planner predicts them as one move with the settings'
own limits and judges that prediction like any other plan. The legs are predicted by the planner's own ``leg``
(its budget of rollouts counts them). Angles in rad.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

from underact2r_ros.core.model import ArmParams, gravity, wrap_angle
from underact2r_ros.core.trajectory import Prediction

# Legs deep (the final leg's own rest not counted) and rests kept per level.
DEPTH = 3
KEEP = 6
# The elbow steps tried from a rest (rad), the short way round, and the fractions of the way to the goal's elbow.
STEP = 0.35
FRACTIONS = (0.25, 0.5, 0.75)
# A leg's rest is kept where |G2| is within this share of F2 − c: the next leg's brake starts with room to spare.
BAND_SHARE = 0.9

Leg = Callable[[tuple[float, float], tuple[float, float], bool], Prediction]


def on_tilt(model: ArmParams) -> bool:
    """Whether gravity pulls the held link 2 at all (a tilted belief): only then is a route searched."""
    return model.g2 != 0.0


def routes(start: tuple[float, float], goal: tuple[float, float], *, model: ArmParams, margin: float, leg: Leg,
           spent: Callable[[], bool]) -> Iterator[tuple[float, ...]]:
    """Waypoints (elbow angles, rad) of each route found from the start rest to the goal, best first as searched.

    leg(at, target, place_only) predicts one leg from rest at ``at`` (a waypoint leg to target's elbow when
    place_only, else the whole final move to target); spent() says the budget is gone. margin: the c of F2 − c."""
    side = _side(model, goal[0] + goal[1])
    room = BAND_SHARE * (model.static2 - margin)
    frontier: list[tuple[tuple[float, float], tuple[float, ...]]] = [(start, ())]
    for depth in range(DEPTH + 1):
        found: list[tuple[tuple[float, float], tuple[float, ...]]] = []
        for rest, wps in frontier:
            if spent():
                return
            if held(leg(rest, goal, False)):
                yield wps
            if depth == DEPTH:
                continue
            for step in _steps(wrap_angle(goal[1] - rest[1])):
                if spent():
                    return
                pred = leg(rest, (rest[0], rest[1] + step), True)
                x = pred.trajectory.x[-1]
                end = (float(x[0]), float(x[1]))
                if held(pred) and abs(gravity(model, *end)[1]) <= room:
                    found.append((end, (*wps, rest[1] + step)))
        found.sort(key=lambda r: (_side(model, r[0][0] + r[0][1]) != side, abs(wrap_angle(goal[1] - r[0][1]))))
        frontier = found[:KEEP]
        if not frontier:
            return


def _steps(remaining: float) -> list[float]:
    """The elbow steps from a rest (rad) whose elbow is ``remaining`` short of the goal's, nearest that first."""
    n = int(math.pi / STEP)
    grid = [k * STEP for k in range(-n, n + 1) if k != 0]
    steps = sorted({round(v, 9) for v in [remaining * f for f in FRACTIONS] + grid}, key=lambda d: abs(d - remaining))
    return [d for d in steps if d != 0.0]


def _side(model: ArmParams, theta: float) -> bool:
    """Whether attitude theta (rad) lies on the side of link 2's stable rest (gravity pulls it back to the band)."""
    return math.sin(theta - model.gravity_phase) < 0.0


def held(pred: Prediction) -> bool:
    """A predicted leg that succeeded with link 2 held throughout (the belief plant's count); the leg search of
    planner.py splits one whose link 2 broke away unseen like a failed one, since shorter legs brake from lower
    speeds."""
    return pred.outcome.succeeded and not pred.outcome.plant_link2_slipped
