"""Stage 2 where the belief's friction is off: link 1 held by static friction above what the belief holds, and link 1
stopping inside the velocity band. The tracker's extra push is checked against its closed-form bound (the coupling
it could put on link 2 at a breakaway), its push against a known motion against the friction that forbids a
reversal, and one move of the identified combined arm against the plant's own breakaway count."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from helpers import IDENTIFIED_COMBINED
from underact2r_ros.control import laws
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.profiles import plan_time_optimal
from underact2r_ros.control.strategies import BREAKAWAY_RAMP, BREAKAWAY_SHARE, NO_REVERSAL, STALL_TIME, FeedbackTracker
from underact2r_ros.core.model import ArmParams, gravity, joint1_torque, mass_matrix, mode_dynamics, wrap_angle
from underact2r_ros.core.sensors import Sensor
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.rollout import rollout
from underact2r_ros.study import spec

ROOT = Path(__file__).resolve().parent.parent
ARM = ArmParams()
H = 0.004
MARGIN = 0.02
Q2 = 0.8


def _tracker(band: float = 0.0) -> FeedbackTracker:
    tr = FeedbackTracker(exact=True, settle_timeout=5.0, bandwidth=3.0, settle_tolerance=1e-4, reserve=0.0,
                         margin=MARGIN)
    tr.velocity_band = band
    return tr


def test_a_stalled_link_1_is_pushed_past_the_cone_by_a_ramp_whose_breakaway_keeps_link_2_held():
    tr = _tracker()
    prof = plan_time_optimal(ARM, 1.0, Q2, MARGIN)
    tr.begin(prof, 0.0, Q2)
    m11, m12, _ = mass_matrix(ARM, Q2)
    lim = ARM.F2 - MARGIN
    # Link 1 held at its start (exact sensing: velocity exactly 0): the push the cone allows, and the ramp's cap.
    bound = joint1_torque(ARM, Q2, 0.0, 0.0, lim / m12, 0.0, 1.0)
    cap = BREAKAWAY_SHARE * MARGIN * m11 / m12
    extra = [tr.torque(ARM, k * H, H, 0.0, 0.0, False) - bound for k in range(int(3.0 / H))]
    assert max(extra[: int(STALL_TIME / H)]) <= 1e-12  # nothing beyond the cone before the stall time
    assert max(extra) == pytest.approx(cap, abs=1e-12) and extra[-1] == pytest.approx(cap, abs=1e-12)
    steps = np.diff([max(0.0, x) for x in extra])
    assert steps.max() <= BREAKAWAY_RAMP * H + 1e-12
    # Had link 1 broken away under the largest torque (sliding at Coulomb), link 2 would bear at most
    # F2 − (1 − share)·c: the model's own friction need on the held link 2.
    need2 = mode_dynamics(ARM, (0.0, Q2, 0.0, 0.0), bound + cap, (1, 0))[3]
    assert abs(need2) <= ARM.F2 - (1.0 - BREAKAWAY_SHARE) * MARGIN + 1e-12
    assert abs(need2) > lim  # ... which is beyond the cone: the ramp is what moves it
    # Once it moves, the ramp decays at the rate it grew (on top of the torque the cone allows at that speed).
    dq1 = 0.05
    for n in range(1, 6):
        tt = 3.0 + n * H
        tau = tr.torque(ARM, tt, H, 0.0, dq1, False)
        a_max = (lim - laws.held_push(ARM, Q2, dq1, 0.0)) / m12
        assert tau - joint1_torque(ARM, Q2, dq1, 0.0, a_max, 0.0, 1.0) == pytest.approx(cap - n * BREAKAWAY_RAMP * H,
                                                                                       abs=1e-12)


def test_inside_the_band_a_known_motion_is_never_pushed_back_harder_than_friction_holds():
    band = 0.01
    tr = _tracker(band)
    prof = plan_time_optimal(ARM, 1.0, Q2, MARGIN)
    tr.begin(prof, 0.0, Q2)
    m11, m12, _ = mass_matrix(ARM, Q2)
    lim = ARM.F2 - MARGIN
    tt, q1 = prof.T + 0.1, 1.5  # settling, 0.5 rad past the goal: the feedback asks for the most it can backwards
    tr.torque(ARM, tt, H, q1, 2.0 * band, False)  # seen moving forwards, beyond the band
    for k, dq1 in enumerate((0.4 * band, 0.1 * band, 0.0)):
        tau = tr.torque(ARM, tt + (k + 1) * H, H, q1, dq1, False)
        base = joint1_torque(ARM, Q2, dq1, 0.0, 0.0, 0.0, 0.0)  # all but inertia and friction
        f1 = ARM.F1
        backwards = max(-NO_REVERSAL * f1, m11 * (-lim - laws.held_push(ARM, Q2, dq1, q1)) / m12 + f1)
        assert tau - base == pytest.approx(backwards, abs=1e-12)
        assert tau - base >= -NO_REVERSAL * f1 - 1e-12  # static friction (>= F1) holds it against a reversal


def test_the_identified_combined_arm_starts_a_stage_2_the_cone_alone_could_not_and_link_2_holds():
    """Goal 26 of benchmarks/real_arm_combined_split.study.yaml: at the Stage-2 start gravity on link 2 leaves the
    cone less push beyond Coulomb than the arm's static friction needs, yet the move ends on the goal with link 2
    never broken away (the plant's count)."""
    study = spec.load_study(str(ROOT / "benchmarks" / "real_arm_combined_split.study.yaml"))
    run = next(r for r in study.runs if r.strategy == "recommended + identified, no vetting" and r.goal_index == 26)
    # The fit this goal was traced on (helpers.IDENTIFIED_COMBINED); identify has made the file again since.
    fitted = ("c1", "c2", "c3", "F1", "F2", "b1", "b2", "g1", "g2", "gravity_phase", "Fs1")
    model = run.model.replace(**{n: IDENTIFIED_COMBINED[n] for n in fitted})
    settings = dataclasses.replace(run.settings, drive_delay=IDENTIFIED_COMBINED["drive_delay"],
                                   drive_lag=IDENTIFIED_COMBINED["drive_lag"])
    p = plan_joint_goal(run.goal, PlanRequest(run.start, model, settings, run.rate_hz, budget=math.inf))
    plant = spec.make_arm(run.plant, run.start, lag=run.lag, max_substep=min(1.0 / run.rate_hz, 4e-3))
    res = rollout(plant, TwoStageController(model, settings), run.goal, run.rate_hz, delay=run.delay,
                  sensor=Sensor(run.sensors, np.random.default_rng(run.seed)), waypoints=p.waypoints,
                  leg_gains=p.gains)
    tr = res.trajectory
    k = tr.stage.index("STAGE2")
    q1, q2 = tr.x[k, 0], tr.x[k, 1]
    m, arm = model, run.plant
    m11, m12, _ = mass_matrix(m, q2)
    along = math.copysign(1.0, wrap_angle(run.goal[0] - q1)) * math.copysign(1.0, m12)
    room = m11 * (m.F2 - settings.margin - along * gravity(m, q1, q2)[1]) / abs(m12)
    assert room < arm.static1 - arm.F1  # the premise: inside the cone link 1 would never break away
    o = res.outcome
    assert o.outcome == "success" and not o.plant_link2_slipped
    assert max(abs(e) for e in o.final_error[:2]) <= 1e-2
