"""A swing on a steeply tilted base: with link 2 held folded, link 1 turning carries its attitude from the band
around its stable rest up to the band around its inverted one, the centripetal push offsetting gravity on the way
(control/gravity_profile.py, docs/real_arm.md).

Held at q2d, link 2 feels C = m12 q̈1 + c3 sin q2d q̇1² + G2 and stays put while |C| <= F2 − c. Between the bands
|G2| reaches g2, three times F2 at a 2° tilt: no slow move gets there, yet one turning link 1 fast enough the right
way round does, the push c3 sin q2d q̇1² cancelling G2 along the way."""

from __future__ import annotations

import math

import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.gravity_profile import Unholdable, plan_with_gravity, stage2_on_tilt, swing_start
from underact2r_ros.control.strategies import make_tracker
from underact2r_ros.core.model import ArmParams, centripetal, gravity, mass_matrix, wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.planning.plans import rollout_settings
from underact2r_ros.planning.rollout import rollout

RECOMMENDED = rollout_settings(load_params_file("config/recommended.yaml")[1].settings)
RATE = 250.0
STEEP = ArmParams().with_tilt(math.radians(2.0), 0.0, 2.0, 1.05)  # g2 = 0.36 N·m = 3.1 F2
Q2D = -2.3  # folded: c3 sin q2d / m12 = -2.2 per rad
# Attitudes θ = q1 + q2 (φ = 0): link 2's stable rest under gravity at −π/2, its inverted one at +π/2.
GOAL = (math.pi / 2 + 0.1 - Q2D, Q2D)


def margins() -> tuple[float, float]:
    return make_tracker(RECOMMENDED).planning_margin(STEEP, RECOMMENDED.margin), RECOMMENDED.margin


def held_coupling(q1: float, w: float, a: float) -> float:
    return mass_matrix(STEEP, Q2D)[1] * a + centripetal(STEEP, Q2D) * w * w + gravity(STEEP, q1, Q2D)[1]


def test_the_short_way_up_is_unholdable_and_the_other_way_round_keeps_link2_inside_its_cone():
    q10 = -math.pi / 2 - 0.15 - Q2D  # near the stable rest: |G2| = 0.15 g2
    short = wrap_angle(GOAL[0] - q10)  # -π + 0.25: turning that way, the centripetal push adds to gravity
    assert short < 0.0
    with pytest.raises(Unholdable):
        stage2_on_tilt(STEEP, short, Q2D, margins(), q10, "time_optimal")
    prof = stage2_on_tilt(STEEP, short, Q2D, margins(), q10, "time_optimal", turn=True)
    assert prof.s == pytest.approx(short + 2.0 * math.pi, abs=1e-12)
    lim = STEEP.F2 - RECOMMENDED.margin
    worst = steepest = 0.0
    for i in range(1, 4000):
        q, w, a = prof.state(prof.T * i / 4000)
        worst = max(worst, abs(held_coupling(q10 + q, w, a)))
        steepest = max(steepest, abs(gravity(STEEP, q10 + q, Q2D)[1]))
    assert worst <= lim * (1 + 1e-6)
    assert steepest > 2.9 * STEEP.F2  # the path crosses attitudes where link 2 could never rest
    q, w, _ = prof.state(prof.T * (1 - 1e-12))
    assert q == pytest.approx(prof.s, abs=1e-9) and w == pytest.approx(0.0, abs=1e-9)


def test_a_held_link2_is_swung_up_into_its_inverted_band_and_never_breaks_away():
    start = (-math.pi / 2 - 0.15 - Q2D, Q2D)
    plant = StickSlipPlant(STEEP, start, max_substep=1e-3)
    pred = rollout(plant, TwoStageController(STEEP, RECOMMENDED), GOAL, RATE)
    o = pred.outcome
    assert o.succeeded and not o.plant_link2_slipped, o.reason
    x = plant.x
    assert abs(wrap_angle(x[0] - GOAL[0])) <= RECOMMENDED.final_tolerance
    assert abs(wrap_angle(x[1] - Q2D)) <= RECOMMENDED.final_tolerance
    # Link 2 never moved relative to link 1 while link 1 carried it over, through gravity of 3 F2 (the plant's truth).
    tr = pred.trajectory
    assert max(abs(wrap_angle(q2 - Q2D)) for q2 in tr.x[:, 1]) <= RECOMMENDED.final_tolerance
    assert max(abs(gravity(STEEP, q1, q2)[1]) for q1, q2 in tr.x[:, :2]) > 2.9 * STEEP.F2


def test_from_where_no_swing_starts_link1_first_moves_within_its_band_to_where_one_does():
    # Past the stable rest (the way the swing goes), gravity gives link 1 too little run-up to pass the steepest
    # attitudes either way round; a rest not past it does.
    q10 = -math.pi / 2 + 0.2 - Q2D
    with pytest.raises(Unholdable):
        stage2_on_tilt(STEEP, wrap_angle(GOAL[0] - q10), Q2D, margins(), q10, "time_optimal", turn=True)
    q1v = swing_start(STEEP, q10, GOAL[0], Q2D, margins(), "time_optimal", effort_limit=RECOMMENDED.effort_limit)
    assert q1v is not None and q1v <= q10 - 0.2 + 1e-9  # not past the stable rest
    assert abs(gravity(STEEP, q1v, Q2D)[1]) < STEEP.F2 - RECOMMENDED.margin  # a rest that holds link 2
    plant = StickSlipPlant(STEEP, (q10, Q2D), max_substep=1e-3)
    pred = rollout(plant, TwoStageController(STEEP, RECOMMENDED), GOAL, RATE)
    o = pred.outcome
    assert o.succeeded and not o.plant_link2_slipped, o.reason
    assert [s.name for s in o.stages].count("STAGE2") == 2  # to the swing's start, then the swing
    assert abs(wrap_angle(plant.x[0] - GOAL[0])) <= RECOMMENDED.final_tolerance


def test_where_the_pushs_reserve_leaves_no_brake_the_stage2_keeps_the_reserve_gravity_alone_leaves():
    # Goal 20 of real_arm_tilt_known.study.yaml at a known 1° tilt: where its plan's Stage 2 begins, the swing the
    # other way round has a brake only with the reserve kept where gravity alone leaves room (as before the swing).
    tilt1 = ArmParams().with_tilt(0.0174533, 0.0, 2.0, 1.05)
    q10, q2d, q1d = -2.3920694369466893, -2.1187797535592825, 0.7093485809258464
    tight = (make_tracker(RECOMMENDED).planning_margin(tilt1, RECOMMENDED.margin), RECOMMENDED.margin)
    reserve = tight[0] - tight[1]
    short = wrap_angle(q1d - q10)
    for s in (short, short - 2.0 * math.pi):
        with pytest.raises(Unholdable):
            plan_with_gravity(tilt1, s, q2d, tight[1], q10, reserve)  # the push's room counted
    prof = stage2_on_tilt(tilt1, short, q2d, tight, q10, "time_optimal", turn=True)
    assert prof.s == pytest.approx(short - 2.0 * math.pi, abs=1e-12)
    m12, k, lim = mass_matrix(tilt1, q2d)[1], centripetal(tilt1, q2d), tilt1.F2 - tight[1]
    for i in range(1, 4000):
        q, w, a = prof.state(prof.T * i / 4000)
        # (on the edge where gravity leaves no reserve: to the interpolation between knots, 1e-3 of it by the switch)
        assert abs(m12 * a + k * w * w + gravity(tilt1, q10 + q, q2d)[1]) <= lim * (1 + 2e-3)
    q, w, _ = prof.state(prof.T * (1 - 1e-12))
    assert q == pytest.approx(prof.s, abs=1e-9) and w == pytest.approx(0.0, abs=1e-9)
