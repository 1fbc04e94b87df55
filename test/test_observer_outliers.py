"""The disturbance observer on a tilt nobody identified, against periods its model cannot explain (RESULTS §4s).

Its model (the belief, level) predicts each period; what it misses feeds a least-squares fit of the tilt. Two kinds
of period miss by hundreds of the fit's own spread for a reason that is no torque: a joint that sticks inside a period
the model had still sliding, and a held elbow the model, lacking the arm's gravity, lets go. One full RLS step on
such a miss threw a converged tilt far off (goal 59 at 0.5°: 1.16 N·m fitted on link 2 against the arm's 0.090),
and the move faulted "unmodelled gravity". Judged against the closed form of the arm's gravity,
g2 = (m2 r2)·g·sin(tilt), and the exact plant's truth."""

import math

import numpy as np
import pytest

from helpers import unknown_tilt_arm
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.disturbance import GATE, DisturbanceObserver
from underact2r_ros.core.drive import make_arm
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal, replanner
from underact2r_ros.planning.rollout import rollout

TILT, MOMENTS = math.radians(0.5), (2.0, 1.05)  # kg m: m1 r1 + m2 l1 and m2 r2
CFG, ARM = unknown_tilt_arm(TILT, MOMENTS)
BELIEF, SETTINGS = CFG.arm, CFG.settings
G2 = MOMENTS[1] * 9.81 * math.sin(TILT)  # N m, the most gravity pulls on link 2
RATE = 250.0
# Goals 44 and 59 of the 100 seeded pairs: both faulted "unmodelled gravity on link 2" (0.355 and 1.16 N m).
PAIRS = {44: ((1.0345906773, 1.45731446204015), (0.753016073192325, 1.51528772871124)),
         59: ((1.87410059224942, 1.00013837180417), (0.648727001723842, 1.09467357061298))}


def test_one_step_moves_the_fit_along_its_row_by_at_most_gate_spreads_of_the_innovation():
    ob = DisturbanceObserver(BELIEF)
    rng = np.random.default_rng(3)
    theta = np.array([0.17, 0.01, 0.09, -0.02])
    for _ in range(400):  # a tilt the rows explain to a noise of 1e-4 N m
        a = rng.uniform(-math.pi, math.pi, 2)
        phi = np.array([math.cos(a[0]), math.sin(a[0]), math.cos(a[1]), math.sin(a[1])])
        ob._learn([(phi, float(phi @ theta) + float(rng.normal(0.0, 1e-4)))], 0.004)
    assert np.allclose(ob.theta, theta, atol=2e-3)
    phi = np.array([0.0, 0.0, math.cos(1.1), math.sin(1.1)])
    before, p = ob.theta.copy(), ob._P.copy()
    spread = math.sqrt(max(ob.noise, 1e-4) ** 2 + phi @ p @ phi)
    ob._learn([(phi, float(phi @ before) + 1.0)], 0.004)  # a miss of 1 N m: thousands of spreads
    moved = float(phi @ (ob.theta - before))
    assert 0.0 < moved <= GATE * spread * (1.0 + 1e-9)
    assert np.allclose(ob.theta, theta, atol=5e-3)


def test_a_period_the_arm_held_link_2_through_and_the_model_let_it_go_is_no_evidence():
    ob = DisturbanceObserver(BELIEF)
    x0 = (1.79, 1.0947, 0.5, 0.0)
    ob.update(0.0, x0, 0.0)
    # A hard brake on link 1: the level model's coupling on link 2 exceeds F2 and its link 2 slides; the arm held it
    # (what gravity pulls on it took the difference), so link 2 reads exactly still at both ends.
    ob.update(0.004, (1.7919, 1.0947, 0.45, 0.0), -3.0)
    assert ob._plant.x[3] != 0.0  # the model did let it go
    assert ob.seen == [0.0, 0.0] and np.all(ob.theta == 0.0)


@pytest.mark.parametrize("goal", sorted(PAIRS))
def test_a_tilt_nobody_identified_is_fitted_near_its_closed_form_throughout_and_the_goal_is_reached(goal):
    start, target = PAIRS[goal]
    request = PlanRequest(start, BELIEF, SETTINGS, RATE, budget=math.inf)
    plan = plan_joint_goal(target, request)
    plant = make_arm(ARM, start, max_substep=1.0 / RATE)
    ctrl = TwoStageController(BELIEF, SETTINGS)
    fitted = []

    def watch(_t, x):
        fitted.append(ctrl._adapt.observer.gravity()[1])
        return x

    pred = rollout(plant, ctrl, target, RATE, observe=watch, waypoints=plan.waypoints, leg_gains=plan.gains,
                   replan=replanner(target, request), record=False)
    o = pred.outcome
    assert o.outcome == "success", o.reason
    assert o.plant_link2_slipped is False
    assert max(fitted) <= 1.2 * G2
    assert ctrl.belief.g2 == pytest.approx(G2, rel=0.1)  # the tilt adopted
    q1, q2 = plant.x[0], plant.x[1]
    assert abs(math.remainder(q1 - target[0], 2 * math.pi)) <= SETTINGS.final_tolerance
    assert abs(q2 - target[1]) <= SETTINGS.final_tolerance
