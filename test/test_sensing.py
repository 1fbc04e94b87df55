"""Real sensors (ROS-free): the sensor model, the estimators, thresholds in the sensor's terms, the sampled law.

Checked against what the physics and the sensor's definition say, not against earlier output.
"""

import copy
import math
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.config.nodes import controller_config, plant_config
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.estimation import CUSUM_H, CUSUM_K, Estimate, ModelObserver, WindowedLsq, kalman_gains
from underact2r_ros.control.settings import ControllerSettings, SensorTerms
from underact2r_ros.control.strategies import FiniteTimeLaw
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.errors import ConfigError
from underact2r_ros.planning.rollout import predict, rollout

ROOT = Path(__file__).resolve().parent.parent
ARM = ArmParams()
START, GOAL = (math.pi / 5, math.pi / 4), (math.pi, math.pi / 6)
Q14 = 2 ** 14
RES14 = 2 * math.pi / Q14


def real_arm(**changes) -> ControllerSettings:
    files = [str(ROOT / "config" / f) for f in ("params.yaml", "recommended.yaml", "real_arm.yaml")]
    return replace(load_params_file(files)[1].settings, **changes)


# ---------------------------------------------------------------- the sensor model
def test_encoder_readings_are_the_nearest_count_and_differences_are_backward():
    s = Sensor(SensorModel((Q14, 4096), (0.0, 0.0), "difference"))
    rng = np.random.default_rng(1)
    prev = None
    for k in range(200):
        t = 0.004 * k
        x = (rng.uniform(-7, 7), rng.uniform(-3, 3), 5.0, -5.0)
        y = s.measure(t, x)
        for i, r in enumerate((RES14, 2 * math.pi / 4096)):
            assert abs(y[i] / r - round(y[i] / r)) < 1e-9  # a whole number of counts
            assert abs(y[i] - x[i]) <= 0.5 * r + 1e-12    # the nearest one
        if prev is None:
            assert y[2:] == (0.0, 0.0)  # nothing to difference yet
        else:
            assert y[2] == pytest.approx((y[0] - prev[0]) / 0.004) and y[3] == pytest.approx((y[1] - prev[1]) / 0.004)
        prev = y


def test_noise_has_the_configured_spread_and_none_gives_no_velocity():
    s = Sensor(SensorModel((0, 0), (1e-3, 2e-3), "none"), seed=7)
    ys = np.array([s.measure(0.001 * k, (0.5, -0.5, 1.0, 1.0)) for k in range(4000)])
    assert np.all(np.isnan(ys[:, 2:]))
    # the sample standard deviation of 4000 Gaussian draws is within 5% of sigma with overwhelming odds
    assert np.std(ys[:, 0]) == pytest.approx(1e-3, rel=0.05) and np.std(ys[:, 1]) == pytest.approx(2e-3, rel=0.05)
    assert abs(np.mean(ys[:, 0]) - 0.5) < 5 * 1e-3 / math.sqrt(4000)


def test_ideal_sensor_passes_the_state_through_and_jitter_is_bounded():
    assert Sensor().measure(0.0, (0.1, 0.2, 0.3, 0.4)) == (0.1, 0.2, 0.3, 0.4)
    s = Sensor(SensorModel(sample_jitter=1e-3), seed=3)
    t = s.sample_times(0.0, 0.004, 1000)
    assert t[0] == 0.0 and np.max(np.abs(t - 0.004 * np.arange(1000))) <= 1e-3
    with pytest.raises(ConfigError, match="sample_jitter"):
        Sensor(SensorModel(sample_jitter=2e-3)).sample_times(0.0, 0.004, 3)
    for bad, field in (({"encoder_counts": (-1, 0)}, "encoder_counts"), ({"position_noise": (0.0, -1.0)},
                       "position_noise"), ({"velocity_source": "guess"}, "velocity_source")):
        with pytest.raises(ConfigError, match=field):
            SensorModel(**bad)


# ---------------------------------------------------------------- the estimators
def test_stuck_arm_is_reported_exactly_still_and_noise_never_releases_it():
    """Both joints at rest under zero torque: static friction holds them, so the estimate must be
    exactly still, and 20,000 samples of σ = 1e-3 rad noise must not release them (the CUSUM and creep
    tests fire on noise with negligible probability)."""
    sm = SensorModel((0, 0), (1e-3, 1e-3), "none")
    obs = ModelObserver(ARM, sm)
    sensor = Sensor(sm, seed=11)
    x = (0.3, 1.2, 0.0, 0.0)
    obs.start(0.0, sensor.measure(0.0, x))
    stuck_from = None
    for k in range(1, 20001):
        e = obs.update(0.004 * k, sensor.measure(0.004 * k, x), 0.0)
        assert not any(e.released)
        assert e.x[2] == 0.0 and e.x[3] == 0.0
        if all(e.stuck) and stuck_from is None:
            stuck_from = k
    assert stuck_from is not None and stuck_from < 100
    assert abs(e.x[0] - 0.3) < 4 * 1e-3 / math.sqrt(50) and abs(e.x[1] - 1.2) < 4 * 1e-3 / math.sqrt(50)


def test_a_joint_the_model_wrongly_holds_is_released_within_a_few_periods():
    """The belief's F1 is too high to let link 1 move under 0.35 N·m; the real one (F1 = 0.26) moves.
    Readings of 2^14 counts show it, and the stuck test must let it go soon after the first count
    changes, and not before (there is nothing to see before)."""
    belief = ARM.replace(F1=0.5)
    sm = SensorModel((Q14, Q14), (0.0, 0.0), "none")
    plant = StickSlipPlant(ARM, (0.0, 1.0), max_substep=5e-4)
    obs = ModelObserver(belief, sm)
    sensor = Sensor(sm)
    h, tau = 0.004, 0.35
    obs.start(0.0, sensor.measure(0.0, plant.x))
    moved_counts, released_at = None, None
    for k in range(1, 500):
        plant.step(tau, h)
        y = sensor.measure(k * h, plant.x)
        if moved_counts is None and abs(y[0]) >= RES14:
            moved_counts = k
        e = obs.update(k * h, y, tau)
        if e.released[0]:
            released_at = k
            break
    assert moved_counts is not None and released_at is not None
    assert 0 <= released_at - moved_counts <= 5


def test_model_estimator_tracks_a_sliding_joint_from_counts_alone():
    """Constant torque from rest on the exact plant, 2^14 counts, no velocity: after the start the
    estimated velocities stay within a few counts per period of the truth, and the sign is never wrong."""
    sm = SensorModel((Q14, Q14), (0.0, 0.0), "none")
    plant = StickSlipPlant(ARM, (0.0, 1.0), max_substep=5e-4)
    obs, sensor = ModelObserver(ARM, sm), Sensor(sm)
    h, tau = 0.004, 0.6
    obs.start(0.0, sensor.measure(0.0, plant.x))
    errs = []
    for k in range(1, 500):
        plant.step(tau, h)
        e = obs.update(k * h, sensor.measure(k * h, plant.x), tau)
        errs.append((e.x[2] - plant.x[2], e.x[3] - plant.x[3]))
        assert abs(e.x[0] - plant.x[0]) <= RES14 and abs(e.x[1] - plant.x[1]) <= RES14
    errs = np.abs(np.array(errs[50:]))
    assert errs.max() < 0.25 * RES14 / h  # a quarter count per period


def test_kalman_gains_are_the_steady_state_of_the_riccati_equation():
    h, r, q = 0.004, 1e-4, 2.0
    kq, kv, sq, sv = kalman_gains(h, r, q)
    # iterate the filter's covariance until it converges and compare
    a = np.array([[1, h], [0, 1]])
    g = np.array([[h * h / 2], [h]])
    p = np.eye(2)
    for _ in range(20000):
        p = a @ p @ a.T + q * q * (g @ g.T)
        k = p[:, :1] / (p[0, 0] + r * r)
        p = (np.eye(2) - k @ np.array([[1.0, 0.0]])) @ p
    assert (kq, kv) == pytest.approx((k[0, 0], k[1, 0]), rel=1e-6)
    assert (sq, sv) == pytest.approx((math.sqrt(p[0, 0]), math.sqrt(p[1, 1])), rel=1e-6)


def test_cusum_false_alarm_constants_are_conservative():
    # Siegmund: ARL0 ~ exp(2 k h) / (2 k^2) for unit-variance noise; at least a million samples.
    assert math.exp(2 * CUSUM_K * CUSUM_H) / (2 * CUSUM_K ** 2) > 1e6


def test_lsq_differentiator_recovers_a_quadratic_exactly():
    lsq = WindowedLsq(SensorModel((0, 0), (0.0, 0.0), "none"), window=10)
    lsq.start(0.0, (0.0, 0.0, math.nan, math.nan))
    for k in range(1, 20):
        t = 0.004 * k
        e = lsq.update(t, (0.2 * t + 1.5 * t * t, -t, math.nan, math.nan), 0.0)
    assert e.x[2] == pytest.approx(0.2 + 3.0 * t, abs=1e-9) and e.x[3] == pytest.approx(-1.0, abs=1e-9)


# ---------------------------------------------------------------- the controller on real sensors
@pytest.mark.parametrize("velocity_source", ["difference", "none"])
def test_paper_scenario_on_2_14_counts_succeeds_without_dragging_link_2(velocity_source):
    s = real_arm(velocity_source=velocity_source)
    sm = SensorModel((Q14, Q14), (0.0, 0.0), velocity_source)
    plant = StickSlipPlant(ARM, START, max_substep=1 / 250)
    o = rollout(plant, TwoStageController(ARM, s), GOAL, 250.0, sensor=Sensor(sm)).outcome
    assert o.outcome == "success", o.reason
    assert o.plant_link2_slipped is False and not o.link2_slipped
    assert abs(plant.x[0] - GOAL[0]) < 1e-3 and abs(plant.x[1] - GOAL[1]) < 1e-3
    assert plant.stuck == (True, True)


def test_without_an_estimator_differenced_counts_drag_link_2():
    """Today's behaviour the estimator replaces: the drive's differenced counts taken as velocity."""
    s = replace(real_arm(), estimator="none", sampled_law=False)
    sm = SensorModel((Q14, Q14), (0.0, 0.0), "difference")
    plant = StickSlipPlant(ARM, START, max_substep=1 / 250)
    o = rollout(plant, TwoStageController(ARM, s), GOAL, 250.0, sensor=Sensor(sm)).outcome
    assert o.outcome != "success" or o.plant_link2_slipped or o.link2_slipped


def test_thresholds_are_widened_to_the_sensor():
    s = real_arm()
    tol = s.in_sensor_terms()
    std = RES14 / math.sqrt(12)
    assert tol.slip_tolerance == pytest.approx(2 * RES14 + 6 * std)
    assert tol.q2_tolerance == pytest.approx(RES14) and tol.settle_tolerance == pytest.approx(RES14)
    ideal = ControllerSettings()
    assert ideal.in_sensor_terms() == SensorTerms(ideal.q2_tolerance, ideal.slip_tolerance, ideal.settle_tolerance)


# ---------------------------------------------------------------- the sampled Stage-1a law
def _torque_reversals(settings):
    p = predict(START, GOAL, ARM, settings, rate_hz=250.0)
    tr, o = p.trajectory, p.outcome
    t1b = next(s.t_start for s in o.stages if s.name == "STAGE1B")
    tau = tr.tau[(tr.t >= t1b - 0.25) & (tr.t < t1b)]
    d = np.diff(tau)
    return int(np.sum(d[1:] * d[:-1] < 0)), len(d) - 1, o


def test_sampled_law_removes_the_chatter_at_the_end_of_stage_1a():
    rec = load_params_file([str(ROOT / "config" / "recommended.yaml")])[1].settings
    printed, n, _ = _torque_reversals(rec)
    sampled, _, o = _torque_reversals(replace(rec, sampled_law=True))
    assert printed > n / 2        # the printed law alternates the torque most periods
    assert sampled <= 3 and o.outcome == "success"


def test_sampled_law_is_the_printed_law_away_from_the_target_and_contracts_near_it():
    for name in ("paper", "bhat_bernstein"):
        law, printed = FiniteTimeLaw(name, 1 / 3, 2.0, sampled=True), FiniteTimeLaw(name, 1 / 3, 2.0)
        assert law(0.5, 0.3, 0.004) == printed(0.5, 0.3, 0.004)
        assert law(-1.0, 2.0, 0.004) == printed(-1.0, 2.0, 0.004)
        # on the double integrator near the origin, sampled at h, the state shrinks instead of cycling
        h, e, de = 0.004, 1e-5, 0.0
        for _ in range(2000):
            v = law(e, de, h)
            e, de = e + h * de + 0.5 * h * h * v, de + h * v
        assert abs(e) < 1e-7 and abs(de) < 1e-5


# ---------------------------------------------------------------- parameters
def test_real_arm_file_and_sensor_parameters_validate():
    files = [str(ROOT / "config" / f) for f in ("params.yaml", "recommended.yaml", "real_arm.yaml")]
    plant, ctrl = load_params_file(files)
    assert plant.sensors == SensorModel((Q14, Q14), (0.0, 0.0), "difference")
    assert ctrl.settings.sensors() == plant.sensors and ctrl.settings.estimator == "model"
    with pytest.raises(ConfigError, match="estimator"):
        controller_config({"velocity_source": "none", "estimator": "none"})
    with pytest.raises(ConfigError, match="encoder_counts"):
        controller_config({"encoder_counts": [16384.0, 0]})
    with pytest.raises(ConfigError, match="encoder_counts"):
        plant_config({"encoder_counts": [-4, 0]})
    with pytest.raises(ConfigError, match="sample_jitter"):
        plant_config({"sample_jitter": 0.003})  # above half of the 4 ms publish period


def test_an_estimate_is_a_value_that_cannot_be_changed_and_survives_a_pickle():
    # Estimate is a plain class (a dataclass's generated __init__ runs as Python even compiled): it must still
    # behave as the frozen value it was, in whichever implementation runs here.
    e = Estimate((0.1, 0.2, 0.0, -0.3), (True, False), (False, True))
    same = Estimate((0.1, 0.2, 0.0, -0.3), (True, False), (False, True))
    assert e == same and hash(e) == hash(same)
    assert e != Estimate((0.1, 0.2, 0.0, -0.3)) and e != (0.1, 0.2, 0.0, -0.3)
    assert Estimate((0.0, 0.0, 0.0, 0.0)).stuck == (False, False) == Estimate((0.0, 0.0, 0.0, 0.0)).released
    with pytest.raises(AttributeError):
        e.x = (0.0, 0.0, 0.0, 0.0)  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(e)) == e and copy.deepcopy(e) == e
    assert repr(e) == "Estimate(x=(0.1, 0.2, 0.0, -0.3), stuck=(True, False), released=(False, True))"
