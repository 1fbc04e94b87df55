"""A coast on a steeply tilted base: link 1 throws link 2 and holds, link 2 coasts to rest at the goal's elbow
(control/coast.py, planning/coast_search.py, docs/real_arm.md).

At a 2° tilt gravity on link 2 reaches 3.1 F2 and its held attitudes are two bands 0.66 rad wide, one across the top
of its swing (the inverted band). Free, link 2 climbing into that band decelerates under gravity and friction both,
and inside it friction exceeds gravity: where it stops it stays. Link 1, fully actuated, decides how fast it climbs."""

from __future__ import annotations

import math

import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.coast import Coast, coast_torque, reference
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.legs import Legs
from underact2r_ros.core.model import ArmParams, gravity, joint_dynamics, wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning import coast_search
from underact2r_ros.planning.coast_search import find_coasts, land
from underact2r_ros.planning.plans import PlanRequest, rollout_settings
from underact2r_ros.planning.premove import wanted as coasts  # coasts are searched where pre-moves are
from underact2r_ros.planning.rollout import rollout

RECOMMENDED = rollout_settings(load_params_file("config/recommended.yaml")[1].settings)
RATE = 250.0
STEEP = ArmParams().with_tilt(math.radians(2.0), 0.0, 2.0, 1.05)  # g2 = 0.36 N·m = 3.1 F2, φ = 0
# Goal 79 of real_arm_tilt_known.study.yaml at its 2° tilt, from where link 2 settles after that run's start: the
# goal's attitude θ = q1 + q2 = 1.736 rad lies in the inverted band (its top at π/2), the rest's near the stable one.
REST = (0.011878686288014669, -1.7777572964640205)
GOAL = (1.4064035498173197, 0.32943678962148626)


def test_the_reference_is_rest_to_rest_and_its_derivatives_are_its_own():
    travel, bump, T = 1.3, 0.8, 2.0
    assert reference(travel, bump, T, 0.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    assert reference(travel, bump, T, T) == (travel, 0.0, 0.0)
    end = reference(travel, bump, T, T * (1.0 - 1e-9))
    assert end == pytest.approx((travel, 0.0, 0.0), abs=1e-6)
    h = 1e-6
    for t in (0.3, 0.9, 1.0, 1.7):
        q, w, a = reference(travel, bump, T, t)
        qp, wp, _ = reference(travel, bump, T, t + h)
        qm, wm, _ = reference(travel, bump, T, t - h)
        assert (qp - qm) / (2 * h) == pytest.approx(w, rel=1e-6, abs=1e-8)
        assert (wp - wm) / (2 * h) == pytest.approx(a, rel=1e-6, abs=1e-6)
    # The bump is a swing within the move: midway it adds its whole amplitude.
    assert reference(travel, bump, T, T / 2)[0] == pytest.approx(travel / 2 + bump, abs=1e-12)


@pytest.mark.parametrize("dq2, stuck2", [(1.7, False), (-0.4, False), (0.0, True)])
def test_the_coast_torque_gives_link_1_the_acceleration_asked_with_link_2_sliding_or_stuck(dq2, stuck2):
    q1, q2, dq1, want = 0.4, -1.1, -0.8, 3.2
    tau = coast_torque(STEEP, q1, q2, dq1, dq2, want, stuck2=stuck2)
    mode = (-1, 0 if stuck2 else (1 if dq2 > 0 else -1))
    assert joint_dynamics(STEEP, q1, q2, dq1, dq2, tau, mode)[0] == pytest.approx(want, rel=1e-12)


def test_a_coast_and_its_legs_are_checked_naming_the_field():
    with pytest.raises(ValueError, match="throw_time"):
        Coast.of(1.0, 0.0)
    with pytest.raises(ValueError, match="carry"):
        Coast.of(1.0, 1.0, carry=math.nan)
    with pytest.raises(ValueError, match="one-leg move"):
        Legs.of((0.3,), (), False, coast=Coast.of(1.0, 1.0))
    with pytest.raises(ValueError, match="one-leg move"):
        TwoStageController(STEEP, RECOMMENDED).start(GOAL, 0.0, (*REST, 0.0, 0.0), via=0.2, coast=Coast.of(1.0, 1.0))


def test_coasts_are_searched_only_on_a_tilted_belief_from_a_held_rest_in_a_planned_move():
    tilted = PlanRequest(REST, STEEP, RECOMMENDED, RATE)
    assert coasts(tilted, GOAL)
    level = PlanRequest(REST, ArmParams(), RECOMMENDED, RATE)
    assert not coasts(level, GOAL)
    assert not coasts(PlanRequest(REST, STEEP, RECOMMENDED, RATE, max_legs=1), GOAL)
    assert not coasts(PlanRequest(REST, STEEP, RECOMMENDED, RATE, premove=False), GOAL)  # a pre-move's rest
    assert not coasts(PlanRequest((0.0, 0.0), STEEP, RECOMMENDED, RATE), GOAL)  # link 2 cannot rest there
    assert not coasts(tilted, (0.0, 0.0))  # nor at that goal


@pytest.fixture(scope="module")
def first_coast() -> Coast:
    coast, slope = next(find_coasts(STEEP, RECOMMENDED, RATE, REST, GOAL, spent=lambda: False))
    assert slope != 0.0
    return coast


def test_a_throw_found_on_the_belief_rests_link_2_in_its_inverted_band_at_the_goal(first_coast):
    coast = first_coast
    g = land(STEEP, RECOMMENDED, RATE, REST, coast)
    assert g.rested and g.peak <= 0.9 * RECOMMENDED.effort_limit
    assert abs(wrap_angle(g.q[1] - GOAL[1])) <= coast_search.TOLERANCE
    # The controller runs it on the exact plant: link 2 comes to rest at the goal in the band across the top of its
    # swing, where gravity alone would tip it over (sin(θ − φ) near 1) and friction holds it (|G2| < Fs2).
    plant = StickSlipPlant(STEEP, REST, max_substep=min(1.0 / RATE, 4e-3))
    pred = rollout(plant, TwoStageController(STEEP, RECOMMENDED), GOAL, RATE, coast=coast)
    o = pred.outcome
    assert o.succeeded and not o.plant_link2_slipped, o.reason
    x = plant.x
    assert abs(wrap_angle(x[0] - GOAL[0])) <= 1e-3 and abs(wrap_angle(x[1] - GOAL[1])) <= 1e-3
    assert x[3] == 0.0 and plant.stuck[1] and abs(x[2]) <= RECOMMENDED.rest_velocity
    theta = x[0] + x[1] - STEEP.gravity_phase
    assert math.sin(theta) > 0.9 and abs(gravity(STEEP, x[0], x[1])[1]) < STEEP.static2
    names = [s.name for s in o.stages]
    assert names[0] == "COAST" and "STAGE1A" not in names and "STAGE1B" not in names
    assert max(abs(t) for t in pred.trajectory.tau) <= RECOMMENDED.effort_limit
    # Link 2 swung free across attitudes where gravity on it is 3 F2.
    assert max(abs(gravity(STEEP, q1, q2)[1]) for q1, q2 in pred.trajectory.x[:, :2]) > 3.0 * STEEP.F2


def test_a_throw_a_little_off_ends_in_a_fault_that_names_the_final_error_never_in_a_success(first_coast):
    coast = first_coast
    off = Coast.of(coast.throw, 1.02 * coast.throw_time, coast.carry, coast.bump)
    plant = StickSlipPlant(STEEP, REST, max_substep=min(1.0 / RATE, 4e-3))
    o = rollout(plant, TwoStageController(STEEP, RECOMMENDED), GOAL, RATE, coast=off, record=False).outcome
    miss = abs(wrap_angle(plant.x[1] - GOAL[1]))
    assert miss > RECOMMENDED.final_tolerance
    assert not o.succeeded and o.fault_kind is not None and o.reason, o.reason


def test_with_coast_plans_the_goal_the_other_searches_refused_and_names_them_when_none_is_found(monkeypatch):
    refused = GoalRefused("no plan found: (the other searches)", rollouts=7)
    request = PlanRequest(REST, STEEP, RECOMMENDED, RATE, budget=math.inf)
    plan = coast_search.with_coast(GOAL, request, refused, 0.0, saturation_limit=6.0)
    assert plan.coast is not None and plan.waypoints == () and plan.via is None
    assert plan.prediction.outcome.succeeded and plan.rollouts > 7
    assert abs(wrap_angle(plan.prediction.trajectory.x[-1][1] - GOAL[1])) <= 0.1 * RECOMMENDED.final_tolerance
    monkeypatch.setattr(coast_search, "SIMULATIONS", 3)
    with pytest.raises(GoalRefused, match=r"the other searches.*coasts: none found in 3 leg simulations"):
        coast_search.with_coast(GOAL, request, refused, 0.0, saturation_limit=6.0)


def test_a_coast_plan_survives_a_pickle_as_the_vetting_worker_hands_it_to_the_node():
    import pickle

    coast = Coast.of(1.39, 2.73, carry=0.4, bump=1.0)
    assert pickle.loads(pickle.dumps(coast)) == coast
    assert pickle.loads(pickle.dumps(Legs.of((), (), False, coast=coast))).coast == coast


def test_the_node_logic_hands_a_planned_coast_from_the_vetting_worker_to_the_controller(first_coast):
    import pickle

    from underact2r_ros.control.lifecycle import Stage
    from underact2r_ros.node_logic.move_run import MoveRun
    from underact2r_ros.node_logic.vetting import VetJob
    from underact2r_ros.planning.plans import Plan

    pred = rollout(StickSlipPlant(STEEP, REST), TwoStageController(STEEP, RECOMMENDED), GOAL, RATE, coast=first_coast,
                   record=False)
    plan = pickle.loads(pickle.dumps(Plan(GOAL, (), pred, 1, 0.0, coast=first_coast)))  # as the worker returns it
    ctrl = TwoStageController(STEEP, RECOMMENDED)
    run = MoveRun(ctrl, lambda _level, _text: None)
    run.accept(plan, VetJob(1, "joints", GOAL, None, (*REST, 0.0, 0.0), 0.0, STEEP, RECOMMENDED, RATE, max_legs=24))
    run.start(0.0, (*REST, 0.0, 0.0))
    assert ctrl.stage is Stage.COAST


def test_a_coast_that_ends_at_the_goal_needs_no_stage_2_where_gravity_leaves_a_moving_link_1_no_room():
    # Goal 89 of real_arm_tilt_known.study.yaml at its 1° tilt, from its settle's rest: gravity on link 2 there is
    # 0.92 F2, beyond F2 - c but within Fs2. No Stage 2 can start or stop link 1 with link 2 held there, yet link 2
    # at rest, link 1 at rest, needs only Fs2 >= |G2|.
    from underact2r_ros.control.gravity_profile import Unholdable, stage2_on_tilt
    from underact2r_ros.control.strategies import make_tracker

    tilt1 = ArmParams().with_tilt(0.0174533, 0.0, 2.0, 1.05)
    rest, goal = (0.4601161714024333, -1.500853636248234), (0.22950641004326666, 0.7072612538379266)
    g2 = abs(gravity(tilt1, *goal)[1])
    assert tilt1.F2 - RECOMMENDED.margin < g2 < tilt1.static2
    margins = (make_tracker(RECOMMENDED).planning_margin(tilt1, RECOMMENDED.margin), RECOMMENDED.margin)
    with pytest.raises(Unholdable):
        stage2_on_tilt(tilt1, 1e-3, goal[1], margins, goal[0] - 1e-3, "time_optimal")
    request = PlanRequest(rest, tilt1, RECOMMENDED, RATE, budget=math.inf)
    plan = coast_search.with_coast(goal, request, GoalRefused("(the other searches)"), 0.0, saturation_limit=6.0)
    assert plan.coast is not None and plan.coast.carry != 0.0  # carried first, then thrown
    plant = StickSlipPlant(tilt1, rest, max_substep=min(1.0 / RATE, 4e-3))
    o = rollout(plant, TwoStageController(tilt1, RECOMMENDED), goal, RATE, coast=plan.coast, record=False).outcome
    assert o.succeeded and not o.plant_link2_slipped, o.reason
    assert [s.name for s in o.stages] == ["COAST"]  # and nothing after it: no Stage 2
    x = plant.x
    assert abs(wrap_angle(x[0] - goal[0])) <= 1e-3 and abs(wrap_angle(x[1] - goal[1])) <= 1e-3
    assert x[3] == 0.0 and plant.stuck[1]
