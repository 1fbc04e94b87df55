"""Where gravity on a held link 2 leaves little of its cone (a known tilt): Stage 2 keeps part of that room for the
tracker, the stop follows the static friction the belief knows, and the estimator confirms such a stop."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from helpers import identified_combined_arm
from underact2r_ros.control import laws
from underact2r_ros.control.gravity_profile import RESERVE_SHARE, Unholdable, plan_with_gravity, stage2_on_tilt
from underact2r_ros.core.model import ArmParams, centripetal, gravity, mass_matrix
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.planning.rollout import predict

ARM = ArmParams()
TILTED = ARM.with_tilt(math.radians(0.5), 0.7, 2.0, 1.05)  # g2 = 0.090 N m: 94% of F2 - c
RATE = 250.0


@pytest.mark.parametrize("s, q2d, q10", [(1.0, 0.4, 0.0), (1.0, 0.4, 2.5), (1.0, 1.0, -1.5)])
def test_where_gravity_takes_the_trackers_reserve_stage2_still_keeps_half_the_room_it_leaves(s, q2d, q10):
    margin = 0.02
    lim = TILTED.F2 - margin
    reserved = TILTED.F2 - 0.7 * lim  # a 30% tracking reserve, as a margin
    with pytest.raises(Unholdable):
        plan_with_gravity(TILTED, s, q2d, reserved, q10)  # gravity leaves less than the reserve somewhere
    prof = stage2_on_tilt(TILTED, s, q2d, (reserved, margin), q10, "time_optimal")
    m12, k = mass_matrix(TILTED, q2d)[1], centripetal(TILTED, q2d)
    least_kept = math.inf
    for i in range(1, 3000):
        q, w, a = prof.state(prof.T * i / 3000)
        g2 = gravity(TILTED, q10 + q, q2d)[1]
        kept = lim - abs(m12 * a + k * w * w + g2)  # what the tracker has left beyond the planned coupling
        want = min(reserved - margin, RESERVE_SHARE * max(0.0, lim - abs(g2)))
        assert kept >= want - 1e-3 * lim
        least_kept = min(least_kept, kept / want if want > 0.0 else math.inf)
    assert least_kept == pytest.approx(1.0, abs=1e-2)  # on the reduced bound, not beyond it
    q, w, _ = prof.state(prof.T * (1 - 1e-12))
    assert q == pytest.approx(s, abs=1e-9) and w == pytest.approx(0.0, abs=1e-9)


def test_a_stage2_whose_goal_gravity_loads_to_the_cones_edge_reaches_its_goal_on_its_own_belief():
    # Seeded pair 62 (study seed 20061) on what identify found on issue 21's combined arm, through 14-bit encoders
    # behind the identified drive: gravity on link 2 at the goal takes 85% of F2 - c. Planned on the cone's very
    # edge (no reserve anywhere), link 1 caught up with its reference, could not shed the speed, and stopped 1.5 rad
    # past the goal.
    belief, settings = identified_combined_arm()
    s = replace(settings, disturbance_adapt=False, disturbance_limit=0.0)
    start, goal = (0.41737708020848174, -2.1730068829484077), (0.01407747282896743, 0.4258215010409341)
    assert abs(gravity(belief, *goal)[1]) > 0.8 * (belief.F2 - s.margin)
    p = predict(start, goal, belief, s, RATE)
    o = p.outcome
    assert o.succeeded and not o.plant_link2_slipped, o.reason
    x = p.trajectory.x[-1]
    assert abs(math.remainder(x[0] - goal[0], 2 * math.pi)) <= s.final_tolerance


def _short_room_stop(belief: ArmParams, plant_arm: ArmParams, q: tuple[float, float], dq1: float):
    """A brake from dq1 (rad/s) with link 2 held at q[1]: (link-2 breakaways, time to rest s, distance rad, stuck)."""
    plant = StickSlipPlant(plant_arm, q, (dq1, 0.0))
    stop = max(belief.static1, 1.5 * belief.F1)
    t_rest = math.inf
    for k in range(2500):
        x = plant.x
        plant.step(laws.brake_torque(belief, q[1], x[2], 0.02, 0.01, q1=x[0], stop_friction=stop), 4e-3)
        if t_rest == math.inf and plant.x[2] == 0.0:
            t_rest = (k + 1) * 4e-3
    return plant.breakaways[1], t_rest, plant.x[0] - q[0], plant.stuck[0]


def test_where_gravity_leaves_the_stop_too_little_room_a_belief_that_knows_the_rise_stops_by_it_and_keeps_link_2():
    # Link 1 moves +, and gravity pulls the held link 2 - (G2 = -0.086 N m of F2 - c = 0.096): the stop may shed
    # friction beyond its push along by only room = (m11/m12)(F2 - c + G2), far less than joint 1's rise from F1 to
    # Fs1 = 1.2 F1 (and the 1.5 F1 the stop allows for when it does not know it).
    arm = ARM.with_tilt(math.radians(0.5), 0.0, 2.0, 1.05).replace(Fs1=1.2 * ARM.F1, stribeck_velocity=0.01)
    q, dq1 = (3.6586, -0.817), 0.02
    m11, m12, _ = mass_matrix(arm, q[1])
    room = (m11 / m12) * (arm.F2 - 0.02 + gravity(arm, *q)[1])
    assert 0.0 < room < max(arm.static1, 1.5 * arm.F1) - laws.STOP_PUSH * arm.F1  # the stop's range does not fit
    assert _short_room_stop(arm.replace(Fs1=0.0), arm, q, dq1)[0] >= 1  # the mechanism is real: it drags link 2
    held, t_rest, distance, stuck = _short_room_stop(arm, arm, q, dq1)
    assert held == 0 and stuck
    # Link 2 held, the stop decelerates link 1 by STOP_SPARE of that room beyond the friction the belief knows, so
    # it rests after v m11 / (STOP_SPARE room) s and v² m11 / (2 STOP_SPARE room) rad (to the change in room as
    # link 1 turns: gravity and the centripetal term).
    a = laws.STOP_SPARE * room / m11
    assert t_rest == pytest.approx(dq1 / a, rel=0.1) and distance == pytest.approx(dq1 * dq1 / (2 * a), rel=0.1)


def test_through_encoders_a_stop_pushed_along_above_coulomb_is_confirmed_and_holds_link_2():
    # A short leg of a plan on the identified combined arm (14-bit encoders, a 4 + 5 ms drive), from rest where
    # gravity takes 80% of link 2's cone. The stop pushes link 1 along by more than Coulomb (its static friction,
    # known, is above it): a creep still stops there, so the estimator must confirm the rest, not wait for ever.
    belief, settings = identified_combined_arm()
    s = replace(settings, disturbance_adapt=False, disturbance_limit=0.0, stage1a_timeout=1.03)
    at = (3.417, -0.817)
    o = predict(at, (at[0], -0.818), belief, s, RATE, place_only=True).outcome
    assert o.succeeded and o.plant_link2_slipped is False, o.reason
    assert o.stages[-1].name == "STAGE1B" and o.stages[-1].t_end - o.stages[-1].t_start < 0.5 * s.stage1b_timeout
