"""Identification of the drive and of joint 1's static friction through coarse encoders: the shaped command is
the drive's exact output, the dither tells the delay from the lag, and the motion after each breakaway gives its
level."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from helpers import motion_starts, zeros_before
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.identification.dither import _second_difference
from underact2r_ros.identification.effects import fine_torque
from underact2r_ros.identification.excitation import Excitation, experiment
from underact2r_ros.identification.fit import fit
from underact2r_ros.identification.settings import ExcitationSettings, FitSettings

ENCODERS = SensorModel(encoder_counts=(2 ** 14, 2 ** 14), velocity_source="difference")
RATE = 250.0


def _exact_second_differences(tau: np.ndarray, h: float, delay: float, lag: float) -> np.ndarray:
    """x(t+h) − 2x(t) + x(t−h) at the inner samples for x'' = the drive's torque, on a grid 1000× finer than the
    samples, the lag's exponential in closed form per fine step and x integrated exactly for a held torque."""
    n, f = len(tau), 1000
    d = h / f
    tf = np.arange(n * f) * d
    k = np.floor((tf - delay) / h + 1e-12).astype(int)
    u = np.where(k >= 0, tau[np.clip(k, 0, n - 1)], 0.0)
    y = np.empty_like(u)
    a, acc = (math.exp(-d / lag) if lag > 0.0 else 0.0), 0.0
    for i in range(len(u)):
        acc = u[i] + (acc - u[i]) * a
        y[i] = acc
    v = np.concatenate([[0.0], np.cumsum(y) * d])
    x = np.concatenate([[0.0], np.cumsum(v[:-1] * d + 0.5 * y * d * d)])[::f][:n]
    return x[2:] - 2.0 * x[1:-1] + x[:-2]


@pytest.mark.parametrize("delay,lag", [(0.0043, 0.0051), (0.00125, 0.0), (0.0, 0.0031), (0.0071, 0.0094)])
def test_the_shaped_command_is_the_drives_exact_output_for_any_delay(delay, lag):
    # Delays that are not whole fine steps included: the second differences of joint 1's response to a held,
    # delayed, lagged command match an exact integration to 0.5% of their size.
    h = 0.004
    rng = np.random.default_rng(4)
    t = np.arange(600) * h
    tau = np.sin(2 * np.pi * 21 * t) + 0.5 * np.sin(2 * np.pi * 34 * t + 1.0) + rng.normal(0.0, 0.1, len(t))
    # From the third sample: before the record, a zero delay's drive holds the first command, not zero.
    want = _exact_second_differences(tau, h, delay, lag)[2:]
    got = _second_difference(fine_torque(tau, h, delay, lag), h, len(t))[3:-1]
    assert np.max(np.abs(got - want)) < 5e-3 * np.max(np.abs(want))


def test_the_shaped_command_moves_with_the_delay_continuously():
    # A search over the delay must see a slope, not steps a fine step wide: the mismatch against the command
    # shaped at 3.3 ms grows strictly on both sides of it, in steps of 0.05 ms.
    h = 0.004
    tau = np.sin(2 * np.pi * 13 * np.arange(500) * h)
    ref = fine_torque(tau, h, 0.0033, 0.002)
    miss = [float(np.sum((fine_torque(tau, h, 0.0033 + s, 0.002) - ref) ** 2))
            for s in np.arange(-10, 11) * 5e-5]
    assert miss[10] == 0.0
    assert all(a > b for a, b in zip(miss[:10], miss[1:11], strict=True))
    assert all(a < b for a, b in zip(miss[10:-1], miss[11:], strict=True))


def _real_arm() -> ArmParams:
    return ArmParams().with_tilt(math.radians(0.6), -1.1, 2.0, 1.05).replace(Fs1=1.3 * 0.26, Fs2=1.25 * 0.116)


def _identify(settings: ExcitationSettings, delay: float, lag: float):
    truth = _real_arm()
    rec = experiment(make_arm(truth, (0.3, 0.5), delay=delay, lag=lag), Excitation(settings, ArmParams()), RATE,
                     Sensor(ENCODERS, 7))
    assert not rec.fault
    return fit(rec, ArmParams(), FitSettings(resolution=ENCODERS.resolution(0)))


def test_through_encoders_the_dither_splits_the_drive_and_the_breakaways_give_both_static_levels():
    # 14-bit encoders, 2.5 ms of delay and a 6 ms lag: the accuracy (delay 1 ms, lag 2 ms, Fs 5%), and
    # both static levels are adopted. The first count after a breakaway comes tens of ms after it; the motion after
    # it dates it. Link 2 breaks away once link 1's start pulls it past Fs2.
    delay, lag = 0.0025, 0.006
    ident = _identify(ExcitationSettings(duration=60.0), delay, lag)
    fx = ident.effects
    assert fx is not None and fx.drive.split
    assert abs(fx.drive.delay - delay) <= 1e-3 and abs(fx.drive.lag - lag) <= 2e-3
    assert 0.0 < fx.drive.delay_se < 1e-3 and 0.0 < fx.drive.lag_se < 2e-3
    assert fx.Fs1 == pytest.approx(_real_arm().static1, rel=0.05) and fx.breakaways >= 2
    assert fx.static_above_coulomb and ident.arm.static1 == fx.Fs1
    assert fx.Fs2 == pytest.approx(_real_arm().static2, rel=0.05) and fx.breakaways2 >= 2
    assert fx.static2_above_coulomb and ident.arm.static2 == fx.Fs2
    # The breakaways under different torque rises tell the Stribeck velocity (0.01 rad/s) from the levels here.
    assert fx.stribeck_supported and fx.stribeck_velocity == pytest.approx(0.01, rel=0.1)
    assert fx.stribeck_se <= 0.2 * fx.stribeck_velocity and ident.arm.stribeck_velocity == fx.stribeck_velocity
    # Where they do not (its standard error above 20%), the belief's stands and the fit says so.
    vague = dataclasses.replace(fx, stribeck_velocity=0.02, stribeck_se=0.01, stribeck_supported=False)
    assert "stribeck_velocity" not in vague.arm_changes() and "stribeck_velocity" in fx.arm_changes()
    assert any("Stribeck velocity 0.02" in line and "left out" in line for line in vague.lines())


def test_without_dither_only_the_drives_total_latency_is_claimed():
    delay, lag = 0.0025, 0.006
    ident = _identify(ExcitationSettings(duration=60.0, dither=0.0), delay, lag)
    fx = ident.effects
    assert fx is not None and not fx.drive.split
    assert abs(fx.drive.delay + fx.drive.lag - delay - lag) <= 1e-3
    assert any("not told apart" in line for line in fx.lines())


def test_both_static_levels_and_the_stribeck_velocity_are_found_where_each_moves_the_others_breakaway():
    # Both joints stick well above Coulomb, so link 2's breakaway changes joint 1's motion after its own and the
    # other way round. Each level fitted once behind the other's first guess (Coulomb on joint 2) came out 13% high
    # and 16% low on this arm; fitted behind each other to their fixed point, and then together with the Stribeck
    # velocity (0.004 rad/s here, the belief's 0.01), all three are found with exact positions.
    truth = ArmParams(c1=0.697, c2=0.334, c3=0.390, F1=0.337, F2=0.117, b1=0.524, b2=0.147).with_tilt(
        math.radians(0.8), 1.62, 2.0, 1.05).replace(Fs1=1.23 * 0.337, Fs2=1.3 * 0.117, stribeck_velocity=0.004)
    rec = experiment(make_arm(truth, (0.3, 0.5), delay=0.0027, lag=0.0053),
                     Excitation(ExcitationSettings(duration=60.0), ArmParams()), RATE)
    ident = fit(rec, ArmParams(), FitSettings())
    fx = ident.effects
    assert fx is not None
    assert fx.Fs1 == pytest.approx(truth.static1, rel=0.02) and fx.Fs2 == pytest.approx(truth.static2, rel=0.02)
    assert fx.breakaways >= 3 and fx.breakaways2 >= 3
    assert fx.static_above_coulomb and fx.static2_above_coulomb
    assert fx.stribeck_supported and fx.stribeck_velocity == pytest.approx(0.004, rel=0.05)
    assert ident.arm.stribeck_velocity == fx.stribeck_velocity


@pytest.fixture(scope="module")
def arm16():
    """(truth, recording, fit) of the bench's arm 16 (rounded) through 14-bit encoders, fixed dwells: joint 1's static
    level only 0.6% above Coulomb's, its Stribeck velocity twice the belief's."""
    truth = ArmParams(c1=0.607, c2=0.307, c3=0.287, F1=0.2724, F2=0.1101, b1=0.618, b2=0.1544, Fs1=0.274,
                      Fs2=0.1586, stribeck_velocity=0.0204, g1=0.2216, g2=0.1180, gravity_phase=-0.913)
    rec = experiment(make_arm(truth, (0.3, 0.5), delay=0.0059, lag=0.0057),
                     Excitation(ExcitationSettings(duration=60.0, rest_wait=0.0), ArmParams()), RATE,
                     Sensor(ENCODERS, 32))
    return truth, rec, fit(rec, ArmParams(), FitSettings(resolution=ENCODERS.resolution(0)))


def test_a_level_at_coulombs_leaves_the_joint_fit_its_covariance_and_the_stribeck_velocity_is_found(arm16):
    # An arm of bench_identification_effects.py (arm 16, rounded) through 14-bit encoders, fixed dwells: joint 1's
    # static level is only 0.6% above Coulomb's, its Stribeck velocity twice the belief's. The joint fit of the two
    # levels with vs ends with Fs1 within two of its curvature steps of the clamp at F1, where the cost is flat on
    # one side; the Hessian came out indefinite, the fit had no covariance, and the levels were the fixed point's at
    # the belief's vs: Fs2 6% high, its error widened by what vs might be, left out. The curvature is now taken
    # where the stencil is above the clamp: vs is found, and Fs2 with it.
    truth, _, ident = arm16
    fx = ident.effects
    assert fx is not None and fx.stribeck_supported
    assert fx.stribeck_velocity == pytest.approx(truth.stribeck_velocity, rel=0.1)
    assert fx.Fs2 == pytest.approx(truth.static2, rel=0.02) and fx.static2_above_coulomb
    assert abs(fx.Fs1 - truth.static1) <= 2.0 * fx.Fs1_se
    assert not fx.static_above_coulomb  # 0.6% above F1 is not above it beyond doubt


def test_a_hinted_breakaway_search_finds_the_full_grids_least_and_searches_it_all_when_the_hint_is_far():
    """A fixed point's later rounds search a breakaway's level near the round before's (breakaway._least): where
    the cost has one valley the hinted search lands on the full grid's point with fewer costs, and a hint far from
    the valley (its window's least at an edge) falls back to every point, running none of the window's again."""
    from underact2r_ros.identification.breakaway import GRID, NEAR, _least

    grid = np.linspace(1.0, 2.5, GRID)
    calls: list[float] = []

    def cost(level: float) -> float:
        calls.append(level)
        return (level - 1.62) ** 2

    full = _least(cost, grid, None)
    assert len(calls) == GRID and abs(grid[full] - 1.62) <= 0.5 * (grid[1] - grid[0])
    calls.clear()
    assert _least(cost, grid, 1.6) == full
    assert len(calls) == 2 * NEAR + 1
    calls.clear()
    assert _least(cost, grid, 2.3) == full  # the window's least at its lower edge: the whole grid
    assert len(calls) == GRID and len(set(calls)) == GRID  # each point once: the window's costs not run again


def test_where_encoders_hardly_tell_the_stribeck_velocity_a_weak_prior_keeps_it_and_the_levels_from_roaming():
    # An arm of bench_identification_effects.py --issue-arms (arm 13, its values as drawn: rounded to four digits
    # the fit lands elsewhere) through 14-bit encoders. Its Stribeck velocity is the belief's, which the arms
    # do not vary. The joint fit of (Fs1, Fs2, vs) by the misfit alone let vs wander to 1.8 times the belief's (the
    # misfit hardly changes with it) and took Fs2 with it, 5.2% low, adopted. With the belief's vs known to a factor
    # of 2.5, vs stays nearer it and Fs2 within 5%.
    truth = ArmParams(c1=0.8531044181581917, c2=0.2375945444080736, c3=0.3473015840286559, F1=0.2518206871517958,
                      F2=0.13076309916413642, b1=0.5261390151474284, b2=0.1240559193770418, Fs1=0.26227052186565286,
                      Fs2=0.18349034137344128, g1=0.22598696011236918, g2=0.10549370929597114,
                      gravity_phase=-0.025334149947700446)
    rec = experiment(make_arm(truth, (0.3, 0.5), delay=0.007929184322393692, lag=0.007459311772314228),
                     Excitation(ExcitationSettings(duration=60.0), ArmParams()), RATE, Sensor(ENCODERS, 26))
    fx = fit(rec, ArmParams(), FitSettings(resolution=ENCODERS.resolution(0))).effects
    assert fx is not None and fx.static2_above_coulomb
    assert fx.Fs2 == pytest.approx(truth.static2, rel=0.05)
    assert abs(math.log(fx.stribeck_velocity / truth.stribeck_velocity)) <= math.log(2.5)


def _at_rest_before(rec, k: int, seconds: float) -> bool:
    n = int(round(seconds * RATE))
    return bool(np.all(rec.x[k - n:k + 1, 2:] == 0.0))


def test_a_dwell_that_ends_in_motion_waits_for_rest_and_one_that_ends_at_rest_changes_nothing():
    from underact2r_ros.identification.effects import breakaway_starts

    # Gravity on link 1 above its static level at most attitudes (1.5 deg): under zero torque link 1 swings on, and
    # a fixed 1.5 s dwell often ends with it moving, so that segment's start dates no breakaway.
    tilted = ArmParams().with_tilt(math.radians(1.5), 0.4, 2.0, 1.05).replace(Fs1=0.3)
    assert tilted.g1 > tilted.static1
    runs = {}
    for wait in (0.0, 2.0):
        settings = ExcitationSettings(duration=60.0, rest_wait=wait)
        runs[wait] = experiment(make_arm(tilted, (0.3, 0.5)), Excitation(settings, ArmParams()), RATE)
    fixed, waited = runs[0.0], runs[2.0]
    assert len(fixed.t) == len(waited.t)  # the waits do not lengthen the experiment
    moving = [k for k in motion_starts(fixed.tau) if not _at_rest_before(fixed, k, 0.5)]
    assert moving, "the fixed dwells must leave a segment starting in motion for this test to mean anything"
    # With the wait every segment starts after 0.5 s of rest, or after the longest wait (dwell + 2 s of zeros).
    for k in motion_starts(waited.tau):
        assert _at_rest_before(waited, k, 0.5) or zeros_before(waited.tau, k) / RATE >= 1.5 + 2.0 - 2.0 / RATE
    starts = {w: len(breakaway_starts(r.q, r.t, r.tau, 1e-6)) for w, r in runs.items()}
    assert starts[2.0] > starts[0.0]
    # With 3.5 s dwells the level paper arm rests within every one (with 1.5 s, link 2 still whirls after each spin):
    # the same experiment, sample for sample.
    level = {w: experiment(make_arm(ArmParams(), (0.3, 0.5)),
                           Excitation(ExcitationSettings(dwell=3.5, rest_wait=w), ArmParams()), RATE)
             for w in (0.0, 2.0)}
    assert all(_at_rest_before(level[0.0], k, 0.5) for k in motion_starts(level[0.0].tau))
    np.testing.assert_array_equal(level[0.0].tau, level[2.0].tau)
    np.testing.assert_array_equal(level[0.0].x, level[2.0].x)


def test_on_the_true_arm_with_exact_positions_the_dithers_misfit_is_least_at_the_true_drive():
    from underact2r_ros.identification.dither import DitherResponse
    from underact2r_ros.identification.fit import _uniform

    # An arm of bench_identification_effects.py (arm 17, rounded, level, no static friction above Coulomb). The
    # predicted response is the arm's own, so only the rows it is compared on can move the least misfit off the
    # truth. With rows 0.15 s from a stick, stop or reversal it lay 0.6 ms of lag off (the delay as much the other
    # way): the fit's high-pass carries what friction does at those events further than that into the rows.
    truth = ArmParams(c1=0.907, c2=0.379, c3=0.404, F1=0.2755, F2=0.0860, b1=0.592, b2=0.1305)
    delay, lag = 0.00644, 0.00326
    rec = experiment(make_arm(truth, (0.3, 0.5), delay=delay, lag=lag),
                     Excitation(ExcitationSettings(duration=60.0), ArmParams()), RATE)
    h, _, q, tau = _uniform(rec)
    response = DitherResponse(h, tau, q, truth)
    lags = np.arange(lag - 2e-3, lag + 2e-3 + 1e-9, 1e-4)
    costs = [response.cost(delay + lag - g, g) for g in lags]
    assert abs(float(lags[int(np.argmin(costs))]) - lag) <= 1.5e-4


def test_the_dithers_rows_leave_out_where_it_could_reverse_a_joint_so_a_long_lags_misfit_is_least_at_the_truth(
        monkeypatch):
    from underact2r_ros.identification import dither
    from underact2r_ros.identification.fit import _uniform

    # Arm 10 of bench_identification_effects.py --issue-arms (rounded, level, no static friction above Coulomb), its
    # drive nearly all lag. Where a joint slides slower than the dither can swing it, friction flips within a dither
    # cycle, which the sliding arm's response (the prediction) does not do. Those rows left in, the least misfit
    # along the drive's total lies at the search's edge, 2 ms of lag off; left out, at the truth.
    truth = ArmParams(c1=0.549, c2=0.325, c3=0.394, F1=0.335, F2=0.140, b1=0.716, b2=0.116)
    delay, lag = 0.00032, 0.00991
    rec = experiment(make_arm(truth, (0.3, 0.5), delay=delay, lag=lag),
                     Excitation(ExcitationSettings(duration=60.0), ArmParams()), RATE)
    h, _, q, tau = _uniform(rec)
    lags = np.arange(lag - 2e-3, lag + 2e-3 + 1e-9, 1e-4)

    def least() -> float:
        response = dither.DitherResponse(h, tau, q, truth)
        return float(lags[int(np.argmin([response.cost(delay + lag - g, g) for g in lags]))]) - lag

    assert abs(least()) <= 1.5e-4
    monkeypatch.setattr(dither, "DITHER_PEAK", 0.0)  # rows compared wherever both joints slide, as before
    assert abs(least()) >= 1e-3


def test_a_split_on_the_search_bound_reports_how_far_along_the_total_the_misfit_stays_within_the_noise():
    from underact2r_ros.identification import fit as F
    from underact2r_ros.identification.dither import split_drive

    # Arm 1 of bench_identification_effects.py --issue-arms (delay 6.1 ms, lag 2.5 ms) through 14-bit encoders with
    # the 3 N·m dither of before: the split lands on the search's bound (no lag), 2.5 ms from the truth. The curvature
    # there is the total's (a standard error of 0.2 ms); the one reported must cover the miss within 2.5 of itself.
    truth = ArmParams(c1=0.7739787939279286, c2=0.22552470723205004, c3=0.25572954590684593, F1=0.3158308500684155,
                      F2=0.08650342494503988, b1=0.5117599258616999, b2=0.13184681133399564, Fs1=0.47123810118516535,
                      Fs2=0.10772362266888816, g1=0.026707906366354634, g2=0.014319766065195161,
                      gravity_phase=-2.3126621443952597)
    delay, lag = 0.0061212256894475165, 0.0025346791474054743
    rec = experiment(make_arm(truth, (0.3, 0.5), delay=delay, lag=lag),
                     Excitation(ExcitationSettings(duration=60.0, dither=3.0), ArmParams()), RATE, Sensor(ENCODERS, 2))
    fs = FitSettings(resolution=ENCODERS.resolution(0))
    total = F._drive((rec,), fs)
    theta = F._linear((rec,), fs, total.delay, total.lag)[1][0]
    found = ArmParams().replace(**dict(zip(F.NAMES, map(float, theta[:7]), strict=True)))
    h, _, q, tau = F._uniform(rec)
    split = split_drive([(h, tau, q)], found, total)
    assert split is not None and split.lag < 4e-4  # on the bound
    assert abs(split.lag - lag) <= 2.5 * split.lag_se and abs(split.delay - delay) <= 2.5 * split.delay_se
    assert split.lag_se < 3e-3  # and still says something


def test_a_level_fitted_at_a_stribeck_velocity_the_data_did_not_fit_reports_what_that_velocity_moves_it_by(arm16):
    from underact2r_ros.identification.arm_effects import _fixed_point, _unsure_of_vs, adopted
    from underact2r_ros.identification.breakaway import static_friction_fit

    # The fallback where the joint fit of the levels with vs has no covariance: the levels are the fixed point's at
    # the belief's vs. Arm 16 of the bench (vs twice the belief's) through 14-bit encoders, its levels fitted so:
    # Fs2 comes out about 6% high with a standard error that counts the noise alone, a belief that link 2 holds more
    # than it does. The error then includes what halving and doubling vs moves each level by: it covers the true
    # error, and the level is left out.
    truth, rec, ident = arm16
    count = ENCODERS.resolution(0)
    assert ident.effects is not None
    drive = ident.effects.drive
    arm = ident.arm.replace(Fs1=0.0, Fs2=0.0, stribeck_velocity=0.01)  # the fit's arm at the belief's vs

    def level(a, joint, hint):
        return static_friction_fit(a, [rec], delay=drive.delay, lag=drive.lag, count=count,
                                   joint=joint, hints=hint[4] if hint else None)

    j1, j2 = _fixed_point(level, arm)
    assert j2[0] - truth.static2 > 3.0 * j2[1]  # at the belief's vs: off by far more than its noise says
    l1, l2 = _unsure_of_vs(level, arm, j1[:3], j2[:3], 0.01, hints=(j1, j2))
    assert l2[0] == j2[0] and l2[1] > j2[1] and l1[1] >= j1[1]
    assert abs(l2[0] - truth.static2) <= 2.0 * l2[1]
    assert not adopted(*l2, arm.F2)
