"""A Stage 2 whose fastest move needs more torque than the drive has is made slower, not refused
(control/gravity_profile.py).

Link 2 held at q2d, link 1 moves under τ = m11 q̈1 + friction + b1 q̇1 + G1 − ripple. Near the fold m12 is small,
so the coupling cone |m12 q̈1 + c3 sin q2d q̇1² + G2| <= F2 − c allows large accelerations, and the time-optimal
move asks more of joint 1 than the effort limit (q2d = 3.0 on the paper's arm: 11.4 N·m for 1 rad). Bounded by
both the cone and EFFORT_SHARE of the limit, the move rides whichever binds, keeps link 2 inside its cone, and ends
at rest on the goal; the exact plant holds link 2 still all the way."""

from __future__ import annotations

import math

import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.gravity_profile import EFFORT_SHARE, Unholdable, plan_with_gravity, stage2_one_way
from underact2r_ros.control.strategies import make_tracker
from underact2r_ros.core.model import ArmParams, centripetal, gravity, joint1_torque, mass_matrix
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.planning.plans import rollout_settings
from underact2r_ros.planning.rollout import rollout

LEVEL = ArmParams()
TILTED = LEVEL.with_tilt(math.radians(0.5), 0.7, 2.0, 1.05).replace(Fs1=0.3, ripple_amplitude=0.01)
Q2D, LIMIT, MARGIN = 3.0, 10.0, 0.02


def feed_forward(p: ArmParams, prof, q10: float, t: float) -> float:
    q, w, a = prof.state(t)
    return joint1_torque(p, Q2D, w, 0.0, a, 0.0, math.copysign(1.0, prof.s), q1=q10 + q)


@pytest.mark.parametrize("p, s, q10", [(LEVEL, 1.0, 0.0), (LEVEL, -1.4, 0.5), (TILTED, 1.2, -0.3)])
def test_a_stage2_the_drive_cannot_make_fastest_is_planned_within_its_effort_and_link2s_cone(p, s, q10):
    fast = stage2_one_way(p, s, Q2D, (MARGIN,), q10, "time_optimal")
    assert fast.effort_reason(p, LIMIT)  # the premise: the fastest move needs more than the drive has
    slow = stage2_one_way(p, s, Q2D, (MARGIN,), q10, "time_optimal", effort_limit=LIMIT)
    assert slow.T > fast.T and not slow.effort_reason(p, LIMIT)
    m12, k, lim = mass_matrix(p, Q2D)[1], centripetal(p, Q2D), p.F2 - MARGIN
    most = worst = 0.0
    for i in range(1, 4000):
        t = slow.T * i / 4000
        q, w, a = slow.state(t)
        assert w * s >= 0.0  # never backwards
        worst = max(worst, abs(m12 * a + k * w * w + gravity(p, q10 + q, Q2D)[1]))
        most = max(most, abs(feed_forward(p, slow, q10, t)))
    # (to the knots' interpolation: where the effort bound hands over to the cone's, RK4 steps over a corner in the
    # acceleration, 1e-3 of the cone, 1e-4 N·m against a margin c of 0.02 N·m)
    assert worst <= lim * (1 + 2e-3)
    # Within the share of the limit, and on it where it binds (the fastest move the drive can make, not any slower one).
    assert EFFORT_SHARE * LIMIT * (1 - 1e-3) <= most <= EFFORT_SHARE * LIMIT * (1 + 1e-4)
    q, w, _ = slow.state(slow.T * (1 - 1e-12))
    assert q == pytest.approx(s, abs=1e-9) and w == pytest.approx(0.0, abs=1e-9)


def test_a_move_within_the_effort_limit_is_the_fastest_one_unchanged():
    for q2d in (0.8, 2.6):
        fast = stage2_one_way(LEVEL, 1.0, q2d, (MARGIN,), 0.0, "time_optimal")
        assert not fast.effort_reason(LEVEL, LIMIT)
        assert stage2_one_way(LEVEL, 1.0, q2d, (MARGIN,), 0.0, "time_optimal", effort_limit=LIMIT) == fast


def test_an_effort_that_leaves_no_acceleration_inside_the_cone_is_refused_and_the_fast_move_names_its_need():
    # 0.2 N·m is below joint 1's friction (F1 = 0.26 N·m): link 1 cannot start, so no move exists; the fast move is
    # returned for the caller's effort check to name what it needs.
    with pytest.raises(Unholdable, match="effort limit .* no torque to start"):
        plan_with_gravity(LEVEL, 1.0, Q2D, MARGIN, 0.0, effort=0.2)
    prof = stage2_one_way(LEVEL, 1.0, Q2D, (MARGIN,), 0.0, "time_optimal", effort_limit=0.2)
    assert "stage 2 needs" in prof.effort_reason(LEVEL, 0.2)


def test_the_controller_moves_link1_within_the_effort_limit_and_the_exact_plant_holds_link2_still():
    settings = rollout_settings(load_params_file("config/recommended.yaml")[1].settings)
    assert settings.stage2_profile == "time_optimal" and settings.effort_limit == LIMIT
    q2d = 3.1  # the controller keeps its tracker's reserve: nearer the fold than Q2D for the fastest move to need more
    margins = (make_tracker(settings).planning_margin(LEVEL, settings.margin), settings.margin)
    assert stage2_one_way(LEVEL, 1.0, q2d, margins, 0.0, "time_optimal").effort_reason(LEVEL, LIMIT)  # the premise
    start, goal = (0.0, q2d), (1.0, q2d)  # link 2 already at its goal elbow: the move is Stage 2 alone
    plant = StickSlipPlant(LEVEL, start, max_substep=1e-3)
    pred = rollout(plant, TwoStageController(LEVEL, settings), goal, 250.0)
    o = pred.outcome
    assert o.succeeded and not o.plant_link2_slipped, o.reason
    assert max(abs(x) for x in pred.trajectory.tau) <= LIMIT
    assert max(abs(q2 - q2d) for q2 in pred.trajectory.x[:, 1]) == 0.0  # stuck: exactly still
    assert abs(plant.x[0] - goal[0]) <= settings.final_tolerance
