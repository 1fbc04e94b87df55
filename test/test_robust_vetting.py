"""Robust vetting (planning/robust.py): a plan is kept only if it also succeeds, by the plant's truth, on arms a
little off the belief; a fragile plan is replaced by one that does, or the refusal names what breaks it."""

from __future__ import annotations

import re
from dataclasses import replace

import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.core.model import ArmParams
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.robust import PARAMETERS, breaking_reason, perturbations

RECOMMENDED = load_params_file("config/recommended.yaml")[1].settings
VETTED = replace(RECOMMENDED, vet_uncertainty=0.05)
ARM = ArmParams()
RATE = 250.0
# Seeded random pairs (the studies' seed 20061, goals 11, 31 and 0). On the belief, the first is planned in two legs
# across the fold that saturate the effort limit for ~150 periods; the second's single maneuver succeeds, and on an
# arm with c3 5% lower reaches Stage 1b too fast to brake; the third's single maneuver has room to spare. (Goal 6,
# whose single maneuver braked for ~10 s, at its Stage-1b limit, was the second until a stop still slowing was
# allowed to go on past that limit: its perturbed arms now stop too.)
ACROSS_THE_FOLD = ((1.1719267790534262, -1.2674837454732426), (1.4516874769581003, 1.2113655582608782))
FRAGILE_BRAKE = ((1.7815485065785488, -0.0903907374258277), (-0.5084289929635717, 1.7620245428911305))
EASY = ((0.2491144792645077, 1.6360181907253972), (1.6123540408491959, 1.474314993139811))


def _plan(pair, settings, **kw):
    start, goal = pair
    return plan_joint_goal(goal, PlanRequest(start, ARM, settings, RATE, budget=120.0, **kw))


def _breaks(pair, plan, settings=VETTED):
    start, goal = pair
    return {p.name: why for p in perturbations(ARM, settings, RATE)
            if (why := breaking_reason(p, start, goal, ARM, settings, RATE, waypoints=plan.waypoints,
                                       leg_gains=plan.gains))}


def test_the_perturbed_arms_are_each_parameter_the_drive_and_the_tilt():
    assert perturbations(ARM, RECOMMENDED, RATE) == ()  # vet_uncertainty 0: the belief only
    ps = perturbations(ARM, VETTED, RATE)
    assert {p.name for p in ps} == ({f"{n} {s}5%" for n in PARAMETERS for s in "+-"}
                                    | {"drive delay 4 ms (one period more)"})
    for p in ps:
        changed = [n for n in PARAMETERS if getattr(p.arm, n) != getattr(ARM, n)]
        if p.name.startswith("drive"):
            assert changed == [] and p.delay == pytest.approx(1.0 / RATE) and p.lag == 0.0
        else:
            (name,) = changed
            factor = 1.05 if "+" in p.name else 0.95
            assert getattr(p.arm, name) == pytest.approx(getattr(ARM, name) * factor, rel=1e-12)
    # A belief with a drive, a tilt and static friction: those are perturbed too.
    arm = ARM.replace(Fs1=0.39).with_tilt(0.0087, 0.3, 2.0, 1.05)
    s = replace(VETTED, drive_delay=0.008, drive_lag=0.005)
    by_name = {p.name: p for p in perturbations(arm, s, RATE)}
    assert by_name["drive delay 12 ms (one period more)"].delay == pytest.approx(0.012)
    assert by_name["drive delay 4 ms (one period less)"].delay == pytest.approx(0.004)
    assert by_name["drive lag 10 ms (twice the belief)"].lag == pytest.approx(0.010)
    assert by_name["tilt +5%"].arm.g2 == pytest.approx(arm.g2 * 1.05)
    assert by_name["tilt -5%"].arm.g1 == pytest.approx(arm.g1 * 0.95)
    assert by_name["Fs1 -5%"].arm.Fs1 == pytest.approx(0.39 * 0.95)
    assert all(p.delay == pytest.approx(0.008) and p.lag == pytest.approx(0.005)
               for n, p in by_name.items() if not n.startswith("drive"))
    # No perturbation makes an arm that is not physical (an inertia matrix not positive definite for every q2).
    tight = ArmParams(c1=0.32)  # c1 c2 = 0.1017 against c3^2 = 0.0990
    names = {p.name for p in perturbations(tight, VETTED, RATE)}
    assert {"c3 +5%", "c1 -5%", "c2 -5%"}.isdisjoint(names) and {"c3 -5%", "c1 +5%"} <= names


def test_a_robust_plan_is_kept_and_its_vetting_is_counted_in_the_budget():
    plain, vetted = _plan(EASY, RECOMMENDED), _plan(EASY, VETTED)
    assert plain.legs == vetted.legs == 1
    assert vetted.prediction.outcome.maneuver_time == plain.prediction.outcome.maneuver_time
    assert vetted.rollouts == plain.rollouts + len(perturbations(ARM, VETTED, RATE))
    assert _breaks(EASY, vetted) == {}


def test_a_plan_that_breaks_on_a_perturbed_arm_is_replaced_by_one_that_holds_on_every_one():
    fragile = _plan(ACROSS_THE_FOLD, RECOMMENDED)
    assert fragile.prediction.outcome.succeeded
    assert _breaks(ACROSS_THE_FOLD, fragile)  # it succeeds on the belief and fails on arms 5% off
    robust = _plan(ACROSS_THE_FOLD, VETTED)
    assert robust.prediction.outcome.succeeded and robust.waypoints != fragile.waypoints
    assert _breaks(ACROSS_THE_FOLD, robust) == {}


def test_a_refusal_names_the_perturbation_that_breaks_the_plan_and_that_arm_does_break_it():
    start, goal = FRAGILE_BRAKE
    assert _plan(FRAGILE_BRAKE, RECOMMENDED, max_legs=1).prediction.outcome.succeeded
    with pytest.raises(GoalRefused) as refused:
        _plan(FRAGILE_BRAKE, VETTED, max_legs=1)
    m = re.search(r"fails on an arm with (.+?): (.+)$", str(refused.value))
    assert m, str(refused.value)
    (p,) = [p for p in perturbations(ARM, VETTED, RATE) if p.name == m.group(1)]
    assert breaking_reason(p, start, goal, ARM, VETTED, RATE) == m.group(2)
    # Given legs, the planner finds a plan that holds on every perturbed arm instead.
    plan = _plan(FRAGILE_BRAKE, VETTED)
    assert plan.legs > 1 and _breaks(FRAGILE_BRAKE, plan) == {}


def test_under_prefer_the_plan_that_succeeds_on_the_belief_is_kept_and_marked_fragile():
    prefer = load_params_file(["config/params.yaml", "config/recommended.yaml", "config/robust.yaml"])[1].settings
    assert prefer == replace(VETTED, vet_policy="prefer")  # the shipped stack is this
    plain = _plan(FRAGILE_BRAKE, RECOMMENDED, max_legs=1)
    kept = _plan(FRAGILE_BRAKE, prefer, max_legs=1)  # no plan holds on every arm with a single leg: kept, fragile
    assert kept.waypoints == plain.waypoints and kept.vetted == 0
    assert kept.prediction.outcome.maneuver_time == plain.prediction.outcome.maneuver_time
    m = re.search(r"fails on an arm with (.+?): ", kept.fragile)
    assert m and _breaks(FRAGILE_BRAKE, kept, prefer)[m.group(1)]
    # When a robust plan exists it is the one kept, exactly as under 'require'.
    robust = _plan(FRAGILE_BRAKE, prefer)
    assert robust.fragile == "" and robust.waypoints == _plan(FRAGILE_BRAKE, VETTED).waypoints
