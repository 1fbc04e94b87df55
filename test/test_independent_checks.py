"""What a review's surviving mutants showed was not checked: each reported quantity against an
independent computation (a closed form, or the trajectory itself), not against copied output."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from helpers import PAPER_GOAL, PAPER_START
from underact2r_ros.config.nodes import plant_config
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import ArmParams, centripetal, forward_kinematics, inverse_kinematics, mass_matrix
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.errors import GoalRefused
from underact2r_ros.node_logic.driver import PlantDriver
from underact2r_ros.node_logic.vetting import VetJob, vet
from underact2r_ros.planning.planner import PlanRequest, plan_point_goal
from underact2r_ros.planning.rollout import predict


def test_link2_breakaway_under_constant_torque_at_the_closed_form_time(paper_arm):
    """Link 1 from rest under constant τ with link 2 held: q̇1 = v∞(1 − e^(−t/T)), T = m11/b1. Link 2 lets
    go when m12 q̈1 + c3 sin q2 q̇1² reaches F2; solve that for t independently of the plant."""
    p, q2, v_inf = paper_arm, 2.0, 0.7
    tau = p.F1 + p.b1 * v_inf
    m11, m12, _ = mass_matrix(p, q2)
    k, T = centripetal(p, q2), m11 / p.b1

    def excess(t):
        e = math.exp(-t / T)
        return m12 * (v_inf / T) * e + k * (v_inf * (1.0 - e)) ** 2 - p.F2

    assert excess(0.0) < 0.0  # held at first
    t_closed = brentq(excess, 0.01, 20.0, xtol=1e-14)
    plant = StickSlipPlant(p, (0.0, q2))
    while plant.t < 10.0 and not plant.breakaways[1]:
        plant.step(tau, 1e-3)
    t_plant = next(t for t, joint, kind in plant.events if joint == 1 and kind == "slip")
    assert t_plant == pytest.approx(t_closed, abs=1e-9)


@pytest.mark.parametrize("law", ["paper", "bhat_bernstein"])
def test_reported_coupling_ratio_and_peak_torque_agree_with_the_trajectory(paper_arm, law):
    s = ControllerSettings(law=law)
    pred = predict(PAPER_START, PAPER_GOAL, paper_arm, s, rate_hz=1000.0)
    o, tr = pred.outcome, pred.trajectory
    assert o.peak_torque == float(np.max(np.abs(tr.tau)))
    # Coupling on link 2 from the trajectory alone: mean q̈1 over each period held, at the mean speed.
    h = tr.t[1] - tr.t[0]
    held = np.array([st in ("STAGE1B", "STAGE2") for st in tr.stage[:-1]])
    held &= (tr.x[:-1, 3] == 0.0) & (tr.x[1:, 3] == 0.0)
    ddq1 = (tr.x[1:, 2] - tr.x[:-1, 2]) / h
    w = 0.5 * (tr.x[1:, 2] + tr.x[:-1, 2])
    q2 = tr.x[:-1, 1]
    coupling = (paper_arm.c2 + paper_arm.c3 * np.cos(q2)) * ddq1 + paper_arm.c3 * np.sin(q2) * w * w
    independent = float(np.max(np.abs(coupling[held]))) / paper_arm.F2
    assert o.max_coupling_ratio == pytest.approx(independent, abs=0.01)
    assert independent < 1.0  # link 2 held, as the plant agrees
    assert o.plant_link2_slipped is False


def test_end_effector_error_is_the_distance_from_the_true_final_state(paper_arm):
    goal = (-1.4, 0.2)
    pred = predict((1.9, 0.8), goal, paper_arm, ControllerSettings(law="bhat_bernstein"), rate_hz=250.0)
    o = pred.outcome
    assert o.outcome == "success"
    q1, q2 = pred.trajectory.x[-1, :2]
    reached = forward_kinematics(paper_arm, q1, q2)
    assert o.final_error[2] == pytest.approx(math.dist(reached, forward_kinematics(paper_arm, *goal)), abs=1e-15)
    assert o.final_error[2] > 0.0


@pytest.mark.parametrize("wrap, travel", [(True, 2 * math.pi - 6.0), (False, -6.0)])
def test_a_move_across_plus_minus_pi_goes_the_way_wrap_joint1_says(paper_arm, wrap, travel):
    s = ControllerSettings(law="bhat_bernstein", wrap_joint1=wrap, stage2_tracking="feedback",
                           feedforward="sampled_exact", settle_timeout=5.0)
    pred = predict((3.0, 0.8), (-3.0, 0.8), paper_arm, s, rate_hz=250.0)
    assert pred.outcome.outcome == "success", pred.outcome.reason
    q1 = pred.trajectory.x[:, 0]
    assert q1[-1] - q1[0] == pytest.approx(travel, abs=1e-3)  # unwrapped: the plant's own angle
    assert np.all(np.sign(np.diff(q1)[np.abs(np.diff(q1)) > 1e-9]) == np.sign(travel))  # one way, no reversal


def test_feedback_keeps_the_coupling_inside_the_bound_under_a_wrong_model(paper_arm):
    """The controller believes F1 25% lower than it is: link 1 lags, the PD asks for more, and the clamp
    must keep the coupling it plans (with its own model) at or below F2 - c at every sample."""
    s = ControllerSettings(law="bhat_bernstein", stage2_tracking="feedback", feedforward="sampled_exact",
                           settle_timeout=5.0)
    belief = paper_arm.replace(F1=0.75 * paper_arm.F1)
    pred = predict((0.0, 0.8), (2.0, 0.8), belief, s, rate_hz=250.0, plant_arm=paper_arm)
    o = pred.outcome
    bound = (belief.F2 - s.margin) / belief.F2
    assert o.max_coupling_ratio <= bound + 1e-12
    assert o.max_coupling_ratio == pytest.approx(bound, abs=1e-9)  # the clamp was active: it held at the bound
    assert not o.link2_slipped and o.plant_link2_slipped is False


def test_the_elbow_with_the_shorter_predicted_move_is_chosen(paper_arm):
    s = ControllerSettings(law="bhat_bernstein")
    start, point = (0.8, -1.6), forward_kinematics(paper_arm, -1.7, 0.1)  # the other elbow is faster
    times = {}
    for q in inverse_kinematics(paper_arm, *point):
        o = predict(start, q, paper_arm, s, rate_hz=250.0).outcome
        if o.succeeded:
            times[q] = o.maneuver_time
    assert len(times) == 2 and abs(np.diff(list(times.values()))[0]) > 0.1  # a real choice
    plan = plan_point_goal(point, PlanRequest(start, paper_arm, s, 250.0, max_legs=1))
    goal, pred = plan.goal, plan.prediction
    assert goal == min(times, key=times.get)
    assert pred.outcome.maneuver_time == min(times.values())


def test_move_to_point_refuses_a_predicted_error_above_the_tolerance(paper_arm):
    point = forward_kinematics(paper_arm, 0.8, 0.1)
    job = VetJob(1, "point", point, 1e-9, (0.4, 0.7, 0.0, 0.0), 0.0, paper_arm, ControllerSettings(), 250.0)
    with pytest.raises(GoalRefused, match="exceeds tolerance"):
        vet(job)
    loose = VetJob(1, "point", point, 0.01, (0.4, 0.7, 0.0, 0.0), 0.0, paper_arm, ControllerSettings(), 250.0)
    assert vet(loose).prediction.outcome.final_error[2] <= 0.01


@pytest.mark.parametrize("timeout", [0.1, 0.0105, 0.05])
def test_command_watchdog_fires_within_one_period_after_its_timeout(timeout):
    d = PlantDriver(plant_config({"command_timeout": timeout, "physics_rate": 1000.0}))
    d.command([0.5])
    applied = []
    for _ in range(200):
        d.advance(1)
        applied.append(d.applied)
    period = d.period
    first_zero = applied.index(0.0)  # period k runs over [k h, (k + 1) h)
    t_off = first_zero * period
    assert timeout - 1e-12 <= t_off <= timeout + period + 1e-12
    assert all(a == 0.5 for a in applied[:first_zero]) and all(a == 0.0 for a in applied[first_zero:])


def test_paper_arm_defaults_come_from_the_paper():
    # Section 3 of the paper, not a copy of our own output.
    assert (ArmParams().c1, ArmParams().c2, ArmParams().c3) == (0.725, 0.3179, 0.3147)
    assert (ArmParams().F1, ArmParams().F2, ArmParams().b1, ArmParams().b2) == (0.26, 0.116, 0.6236, 0.1223)
