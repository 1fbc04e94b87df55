"""Controller strategies beyond the paper: time-optimal Stage 2, sampled-data-exact
feed-forward, feedback tracking, recovery, and the Bhat–Bernstein settling prediction."""

import math
from dataclasses import replace

import numpy as np
import pytest

from helpers import PAPER_GOAL, PAPER_START
from underact2r_ros.control import laws, profiles
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.model import coupling_torque, mass_matrix
from underact2r_ros.planning.rollout import predict

CASES = [(2.7, 0.52, 1), (-2.7, 0.52, 2), (2.7, -0.52, 3), (-2.7, -0.52, 4), (1.3, 0.0, 1), (0.4, 1.5, 1),
         (-3.0, -1.5, 4)]


def numeric_min_time(p, s, q2d, lim, n=20000):
    """Time-optimal T by brute force: the largest admissible speed profile ω(q) is the lower
    envelope of the fastest forward (accelerate at the bound) and backward (brake at the bound)
    curves of d(ω²)/dq = 2 q̈; T = ∫ dq / ω. Independent of the closed forms."""
    m12 = mass_matrix(p, q2d)[1]
    k = p.c3 * math.sin(q2d) * math.copysign(1.0, s)
    d = abs(s)
    q = np.linspace(0.0, d, n + 1)
    dq = q[1] - q[0]
    fwd, bwd = np.zeros(n + 1), np.zeros(n + 1)
    for i in range(n):  # RK2 on v = ω²
        f = lambda v: 2.0 * (lim - k * v) / m12  # noqa: E731
        v = fwd[i]
        fwd[i + 1] = v + dq * f(v + 0.5 * dq * f(v))
        g = lambda v: 2.0 * (lim + k * v) / m12  # noqa: E731
        v = bwd[n - i]
        bwd[n - i - 1] = v + dq * g(v + 0.5 * dq * g(v))
    w = np.sqrt(np.minimum(fwd, bwd))
    # ∫ dq/ω with the square-root singularities at both ends integrated exactly on the end cells
    mid = 0.5 * (w[1:] + w[:-1])
    inner = np.sum(dq / mid[1:-1])
    ends = 2.0 * dq / w[1] + 2.0 * dq / w[-2]
    return inner + ends


@pytest.mark.parametrize("s,q2d,case", CASES)
def test_time_optimal_profile_is_at_the_bound_and_beats_the_paper(s, q2d, case, paper_arm):
    c = 0.01
    lim = paper_arm.F2 - c
    to = profiles.plan_time_optimal(paper_arm, s, q2d, c)
    pa = profiles.plan_paper(paper_arm, s, q2d, c)
    assert to.case == pa.case == case
    assert to.state(to.T)[0] == s and to.state(to.T * (1 - 1e-12))[0] == pytest.approx(s, abs=1e-9)
    couplings = [coupling_torque(paper_arm, q2d, *to.state(to.T * i / 997)[1:]) for i in range(1, 997)]
    assert max(abs(x) for x in couplings) == pytest.approx(lim, rel=1e-9)  # at the bound throughout
    assert min(abs(x) for x in couplings) == pytest.approx(lim, rel=1e-9)
    assert to.T <= pa.T * (1 + 1e-12)
    assert to.T == pytest.approx(numeric_min_time(paper_arm, s, q2d, lim), rel=2e-4)
    # consistency of the closed forms: q̇ = dq/dt, q̈ = dq̇/dt
    t, h = 0.43 * to.T, 1e-6
    assert (to.state(t + h)[0] - to.state(t - h)[0]) / (2 * h) == pytest.approx(to.state(t)[1], abs=1e-6)
    assert (to.state(t + h)[1] - to.state(t - h)[1]) / (2 * h) == pytest.approx(to.state(t)[2], abs=1e-6)


def test_paper_profile_slower_than_bound_by_the_expected_factor(paper_arm):
    ratios = [profiles.plan_paper(paper_arm, s, q, 0.01).T / profiles.plan_time_optimal(paper_arm, s, q, 0.01).T
              for s, q, _ in CASES]
    assert min(ratios) >= 1.0 - 1e-12
    assert max(ratios) > 1.2
    # With sin q2d = 0 the bound is the same in both halves: the paper's profile is already optimal.
    assert profiles.plan_paper(paper_arm, 1.3, 0.0, 0.01).T == pytest.approx(
        profiles.plan_time_optimal(paper_arm, 1.3, 0.0, 0.01).T, rel=1e-12)


@pytest.mark.parametrize("q10,q1d,q2d", [(0.0, 2.0, 0.8), (2.0, 0.0, 0.8), (0.0, 2.0, -0.8), (2.0, 0.0, -0.8),
                                         (0.0, 1.0, 0.0)])
def test_time_optimal_stage2_on_the_plant_within_one_percent_of_the_bound(q10, q1d, q2d, paper_arm):
    st = ControllerSettings(stage2_profile="time_optimal", feedforward="sampled_exact")
    pred = predict((q10, q2d), (q1d, q2d), paper_arm, st, rate_hz=250.0)
    o = pred.outcome
    assert o.outcome == "success", o.reason
    span = [x for x in o.stages if x.name == "STAGE2"][0]
    assert (span.t_end - span.t_start) <= 1.01 * o.stage2_time
    assert np.all(pred.trajectory.x[:, 1] == q2d)  # link 2 exactly still at the bound
    assert abs(o.final_error[0]) < 1e-4


def test_mean_torque_is_the_exact_average(paper_arm):
    prof = profiles.plan_paper(paper_arm, 1.5, 0.7, 0.01)
    t0 = prof.T / 2 - 0.003  # straddles the switch
    ts = np.linspace(t0, t0 + 0.01, 200001)
    taus = np.array([prof.torque(paper_arm, t) for t in ts])
    assert prof.mean_torque(paper_arm, t0, t0 + 0.01) == pytest.approx(np.trapezoid(taus, ts) / 0.01, abs=1e-6)
    assert prof.mean_torque(paper_arm, prof.T + 1, prof.T + 2) == 0.0


@pytest.mark.parametrize("profile", ["paper", "time_optimal"])
@pytest.mark.parametrize("rate", [100.0, 250.0])
def test_sampled_exact_feedforward_cuts_the_sampling_error_tenfold(profile, rate, paper_arm):
    base = ControllerSettings(law="bhat_bernstein", stage2_profile=profile)
    zoh = predict(PAPER_START, PAPER_GOAL, paper_arm, base, rate_hz=rate).outcome
    exact = predict(PAPER_START, PAPER_GOAL, paper_arm, replace(base, feedforward="sampled_exact"),
                    rate_hz=rate).outcome
    assert zoh.succeeded and exact.succeeded
    assert abs(exact.final_error[0]) * 10 <= abs(zoh.final_error[0])


@pytest.mark.parametrize("name,factor", [("c1", 1.1), ("F1", 1.1), ("b1", 0.9), ("F1", 0.9)])
def test_feedback_removes_model_error_that_open_loop_keeps(name, factor, paper_arm):
    plant = paper_arm.replace(**{name: getattr(paper_arm, name) * factor})
    start, goal = (0.0, 0.8), (1.5, 0.8)
    ol = predict(start, goal, paper_arm, ControllerSettings(final_tolerance=1.0), plant_arm=plant).outcome
    fb_settings = ControllerSettings(stage2_tracking="feedback", feedforward="sampled_exact", tracking_reserve=0.3,
                                     settle_timeout=5.0)
    fb = predict(start, goal, paper_arm, fb_settings, rate_hz=250.0, plant_arm=plant).outcome
    assert abs(ol.final_error[0]) > 1e-3
    assert fb.outcome == "success", fb.reason
    assert abs(fb.final_error[0]) <= 1e-3 and not fb.link2_slipped
    assert fb.max_coupling_ratio <= (paper_arm.F2 - 0.01) / paper_arm.F2 + 1e-3


def test_recovery_from_an_overestimated_F2(paper_arm):
    plant = paper_arm.replace(F2=0.8 * paper_arm.F2)  # 20% weaker than the controller believes
    start, goal = (0.0, 0.8), (1.5, 0.8)
    no = predict(start, goal, paper_arm, ControllerSettings(), plant_arm=plant).outcome
    assert no.outcome == "fault" and no.link2_slipped
    # The exact finite-time law: the printed one converges only asymptotically from the small error a
    # recovery leaves, and link 1 speeds up meanwhile (see README, weaknesses).
    pred = predict(start, goal, paper_arm, ControllerSettings(law="bhat_bernstein", max_recoveries=3), plant_arm=plant)
    o = pred.outcome
    assert o.outcome == "success", o.reason
    assert o.recoveries >= 1 and o.link2_slipped  # it slipped, and says so
    assert "RECOVER" in [s.name for s in o.stages]
    assert max(abs(v) for v in o.final_error[:2]) <= 1e-2
    # After the last recovery link 2 is held exactly through Stage 2 (it must be at rest to enter it).
    k = max(i for i, st in enumerate(pred.trajectory.stage) if st == "STAGE1B")
    assert pred.trajectory.x[k + 1, 3] == 0.0
    held = pred.trajectory.x[k + 1:, 1]
    assert np.all(held == held[-1])


@pytest.mark.parametrize("weaker", [0.7, 0.6])
def test_recovery_repeats_as_needed(weaker, paper_arm):
    plant = paper_arm.replace(F2=weaker * paper_arm.F2)
    o = predict((0.0, 0.8), (1.5, 0.8), paper_arm, ControllerSettings(law="bhat_bernstein", max_recoveries=3),
                plant_arm=plant).outcome
    assert o.outcome == "success" and o.recoveries >= 1, o.reason


def test_recoveries_are_bounded(paper_arm):
    plant = paper_arm.replace(F2=0.5 * paper_arm.F2)
    o = predict((0.0, 0.8), (1.5, 0.8), paper_arm, ControllerSettings(law="bhat_bernstein", max_recoveries=1),
                plant_arm=plant).outcome
    assert o.outcome == "fault" and o.recoveries == 1 and o.reason


def test_unit_settling_time_matches_a_brute_force_integration():
    e, de, h, t = 1.0, 0.0, 2e-5, 0.0
    while abs(e) > 1e-10 or abs(de) > 1e-7:
        v = laws.finite_time_v2("bhat_bernstein", e, de)
        em, dem = e + 0.5 * h * de, de + 0.5 * h * v
        e, de, t = e + h * dem, de + h * laws.finite_time_v2("bhat_bernstein", em, dem), t + h
    assert laws.unit_settling_time() == pytest.approx(t, rel=1e-3)


@pytest.mark.parametrize("e0,gain,a", [(math.pi / 4 - math.pi / 6, 1.0, 1 / 3), (1.0, 1.0, 1 / 3), (0.5, 2.0, 1 / 3),
                                       (-0.8, 1.5, 1 / 3)])
def test_stage1a_duration_follows_the_homogeneity_prediction(e0, gain, a, paper_arm):
    s = ControllerSettings(law="bhat_bernstein", gain=gain, a=a)
    o = predict((0.3, math.pi / 6 + e0), (1.0, math.pi / 6), paper_arm, s, rate_hz=1000.0).outcome
    span = o.stages[0]
    assert span.name == "STAGE1A"
    assert span.t_end - span.t_start == pytest.approx(laws.stage1a_time(e0, a, gain), rel=0.02)


def test_paper_defaults_are_unchanged(paper_arm):
    # The default settings keep the paper's method: constant-alpha profile, ZOH, open loop, no recovery.
    s = ControllerSettings()
    assert (s.law, s.stage2_profile, s.feedforward, s.stage2_tracking, s.max_recoveries) == (
        "paper", "paper", "zoh", "open_loop", 0)
    o = predict(PAPER_START, PAPER_GOAL, paper_arm, s).outcome
    # Open loop: Stage 2 lasts the planned T, to the control period (1 ms), and ends at rest.
    span = next(sp for sp in o.stages if sp.name == "STAGE2")
    assert span.t_end - span.t_start == pytest.approx(o.stage2_time, abs=1.5e-3)


def test_settings_are_validated(paper_arm):
    from underact2r_ros.control.controller import TwoStageController

    for field, value in [("stage2_profile", "fast"), ("feedforward", "foh"), ("stage2_tracking", "mpc"), ("law", "x")]:
        with pytest.raises(ValueError, match=field):
            TwoStageController(paper_arm, replace(ControllerSettings(), **{field: value}))


def test_recovery_lowers_the_belief_and_the_next_move_starts_from_the_model(paper_arm):
    from underact2r_ros.control.controller import TwoStageController
    from underact2r_ros.core.plant import StickSlipPlant
    from underact2r_ros.planning.rollout import rollout

    ctrl = TwoStageController(paper_arm, ControllerSettings(law="bhat_bernstein", max_recoveries=2))
    plant = StickSlipPlant(paper_arm.replace(F2=0.75 * paper_arm.F2), (0.0, 0.8))
    rollout(plant, ctrl, (1.5, 0.8), 1000.0)
    assert ctrl.outcome.recoveries >= 1 and ctrl.belief.F2 < paper_arm.F2
    ctrl.start((0.0, 0.8), 0.0, plant.x)
    assert ctrl.belief is paper_arm
