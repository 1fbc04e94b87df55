"""The Stage-1b stop where gravity on link 2 leaves it little room: the friction it allows for (laws.stop_cover)
against the exact plant's own breakaway of link 2, and robust vetting holding a plan to the promise of stop_stiction
(planning.robust.stop_reason)."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from underact2r_ros.control import laws
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.model import ArmParams, centripetal, gravity, mass_matrix, sliding_friction
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.robust import stop_reason
from underact2r_ros.planning.rollout import predict, rollout
from underact2r_ros.study import spec

ROOT = Path(__file__).resolve().parents[1]
TILTED = ArmParams().with_tilt(math.radians(0.5), 0.0, 2.0, 1.05)


def _tight_attitude(dq1: float) -> tuple[float, float, float]:
    """(q1, q2, cover) where the stop's room allows for a friction between 1.1 F1 and 1.4 F1 (the stop's push at
    its cap): gravity on link 2 there adds to the deceleration's pull."""
    lim = TILTED.F2  # no margin: the cone is the plant's own
    for q2 in np.linspace(-2.5, 2.5, 51):
        for q1 in np.linspace(-math.pi, math.pi, 73):
            cover = laws.stop_cover(TILTED, q2, dq1, lim, q1=q1)
            if 1.1 * TILTED.F1 < cover < 1.4 * TILTED.F1:
                return float(q1), float(q2), cover
    raise AssertionError("no such attitude on this arm")


@pytest.mark.parametrize("dq1", [0.03, -0.03])
def test_the_stop_cover_is_the_friction_at_which_a_held_link_2_lets_go(dq1):
    # The stop believes the arm's Coulomb friction and allows for a rise to 1.5 F1, more than the room there allows.
    # The plant's friction rises (Stribeck) to a static level 3% under the cover, then 3% over it: link 2 holds
    # under, and breaks away over.
    q1, q2, cover = _tight_attitude(dq1)
    broke = {}
    for name, level in (("under", 0.97 * cover), ("over", 1.03 * cover)):
        plant = StickSlipPlant(TILTED.replace(Fs1=level, stribeck_velocity=0.005), (q1, q2), (dq1, 0.0))
        for _ in range(1000):
            x = plant.x
            plant.step(laws.brake_torque(TILTED, q2, x[2], 0.0, 0.01, q1=x[0], stop_friction=1.5 * TILTED.F1), 1e-3)
        broke[name] = plant.breakaways[1]
        assert plant.x[2] == 0.0 or name == "over"  # link 1 stopped
    assert broke["under"] == 0 and broke["over"] >= 1


@pytest.mark.parametrize("dq1", [0.01, -0.01])
def test_a_stop_that_follows_the_believed_rise_covers_that_rise_plus_the_room_it_spares(dq1):
    # The belief knows joint 1's rise (Fs1 = 1.45 F1) where the room beyond the capped push is too short for it (and
    # for the 1.5 F1 the stop allows for): the stop follows the rise, and its cover at a speed is the believed
    # friction there plus half the room. The
    # plant's rise ends 10% of that half under the cover at rest, then 10% over it: link 2 holds under, breaks over.
    q1, q2, _ = _tight_attitude(dq1)
    belief = TILTED.replace(Fs1=1.45 * TILTED.F1, stribeck_velocity=0.005)
    lim, stop = TILTED.F2, 1.5 * TILTED.F1  # no margin: the cone is the plant's own
    cover = laws.stop_cover(belief, q2, dq1, lim, q1=q1, stop_friction=stop, stop_lim=lim)
    assert laws.stop_cover(belief, q2, dq1, lim, q1=q1) < belief.static1  # the capped push: not even the belief's
    spare = cover - sliding_friction(belief, dq1, 0.0)[0]  # beyond the believed friction at this speed
    m11, m12, _ = mass_matrix(belief, q2)
    push = centripetal(belief, q2) * dq1 * dq1 + gravity(belief, q1, q2)[1]
    room = (m11 / m12) * (lim + math.copysign(1.0, dq1) * push)
    assert spare == pytest.approx((1.0 - laws.STOP_SPARE) * room, rel=1e-12)
    broke = {}
    for name, level in (("under", belief.static1 + 0.9 * spare), ("over", belief.static1 + 1.1 * spare)):
        plant = StickSlipPlant(belief.replace(Fs1=level), (q1, q2), (dq1, 0.0))
        for _ in range(3000):
            x = plant.x
            plant.step(laws.brake_torque(belief, q2, x[2], 0.0, 0.01, q1=x[0], stop_friction=stop), 1e-3)
        broke[name] = plant.breakaways[1]
        assert plant.x[2] == 0.0 or name == "over"  # link 1 stopped
    assert broke["under"] == 0 and broke["over"] >= 1


def test_vetting_refuses_a_move_whose_stop_gravity_leaves_too_little_room_and_the_arm_confirms_it():
    """Goal 52 of benchmarks/real_arm_combined.study.yaml, a belief identified without joint-1's static friction
    (test/data/combined_arm_without_fs1.yaml; the arm's is 1.2 F1), vetting required. The single maneuver succeeds
    on the belief, but its stop holds link 2 only for less friction than stop_stiction allows for; the planner finds
    no plan whose stops do and refuses, naming that. On the arm the single maneuver loses link 2 unseen. All that
    with the brake at the cone's edge (steady_brake false); the steady brake recommended since reaches the stop
    with the room, and on the arm link 2 stays held."""
    study = spec.load_study(str(ROOT / "test" / "data" / "stop_room.study.yaml"))
    strategy = "recommended + identified (vetting, require)"
    run = next(r for r in study.runs if r.strategy == strategy and r.goal_index == 52)
    assert run.settings.vet_uncertainty > 0.0 and run.settings.vet_policy == "require"
    on_arm = {}
    for steady in (False, True):
        settings = replace(run.settings, steady_brake=steady)
        direct = predict(run.start, run.goal, run.model, settings, run.rate_hz)
        assert direct.outcome.outcome == "success" and not direct.outcome.plant_link2_slipped
        why = stop_reason(direct.trajectory, run.model, settings)
        assert ("gravity on link 2 leaves room for" in why) == (not steady), why
        if not steady:  # (the pre-moves of premove.py are left out: one of them finds a plan whose stops hold)
            with pytest.raises(GoalRefused, match="direct: succeeds on the belief but loses link 2 on an arm whose"):
                plan_joint_goal(run.goal, PlanRequest(run.start, run.model, settings, run.rate_hz, budget=math.inf,
                                                      premove=False))
        plant = spec.make_arm(run.plant, run.start, lag=run.lag, max_substep=min(1.0 / run.rate_hz, 4e-3))
        res = rollout(plant, TwoStageController(run.model, settings), run.goal, run.rate_hz, delay=run.delay,
                      sensor=Sensor(run.sensors, np.random.default_rng(run.seed)))
        assert res.outcome.outcome == "success"
        on_arm[steady] = res.outcome.plant_link2_slipped
    assert on_arm == {False: True, True: False}  # what the refusal spared; and what the steady brake does not risk
