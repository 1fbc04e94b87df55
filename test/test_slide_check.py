"""Link 2's own equation over a slide, from encoder counts alone (control/slide_check.py): it reads the gravity a
belief lacks on a tilted base, nothing on the arm the belief describes, and nothing from a drive the belief lacks
(link 2's equation holds no command). Checked against the plant's own gravity, G2 = g2 cos(q1 + q2 − φ)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.slide_check import MIN_WINDOW, missed_link2_torque
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import gravity
from underact2r_ros.core.outcome import FaultKind
from underact2r_ros.core.sensors import Sensor
from underact2r_ros.planning.rollout import predict, rollout

COUNT = 2.0 * math.pi / 16384  # one 14-bit count, rad
START, GOAL = (0.2491, 1.6360), (1.6124, 1.4743)


def _slide(traj):
    """The longest Stage-1a stretch in which link 2 slides one way faster than 0.1 rad/s (the truth)."""
    best, i, n = (0, 0), 0, len(traj.t)
    while i < n:
        j = i
        while j < n and traj.stage[j] == "STAGE1A" and abs(traj.x[j][3]) > 0.1 and (
                (traj.x[j][3] > 0) == (traj.x[i][3] > 0)):
            j += 1
        if j - i > best[1] - best[0]:
            best = (i, j)
        i = max(j, i + 1)
    return best


@pytest.mark.parametrize("tilt, direction", [(0.0, 0.0), (0.25, 1.8), (0.5, 2.0), (0.5, -1.2)])
def test_the_slide_reads_the_gravity_the_belief_lacks_through_14_bit_counts(tilt, direction):
    _, cfg = load_params_file(["config/params.yaml", "config/recommended.yaml"])
    arm = cfg.arm.with_tilt(math.radians(tilt), direction, 2.0, 1.05)
    traj = predict(START, GOAL, arm, cfg.settings, 250.0).trajectory  # the move on that arm, its truth recorded
    i, j = _slide(traj)
    t = [float(v) for v in traj.t[i:j]]
    assert t[-1] - t[0] >= MIN_WINDOW
    q1 = [round(float(v) / COUNT) * COUNT for v in traj.x[i:j, 0]]
    q2 = [round(float(v) / COUNT) * COUNT for v in traj.x[i:j, 1]]
    dq2 = [float(v) for v in traj.x[i:j, 3]]
    w = np.sin(math.pi * (np.array(t) - t[0]) / (t[-1] - t[0])) ** 2
    g2 = np.array([gravity(arm, float(a), float(b))[1] for a, b in traj.x[i:j, :2]])
    missed = -float(np.sum(w * g2) / np.sum(w))  # the torque on link 2 the textbook belief lacks (as d = −G2)
    assert missed_link2_torque(cfg.arm, t, q1, q2, dq2) == pytest.approx(missed, abs=2e-3)
    assert abs(missed_link2_torque(arm, t, q1, q2, dq2)) < 2e-3  # a belief that holds the tilt lacks nothing
    if tilt:
        assert abs(missed) > 0.01  # the check is not vacuous: this slide felt the tilt


def test_the_slide_reads_the_same_from_stamps_that_jitter():
    """A realtime loop's samples are not evenly spaced; the window's sums must not turn q2 itself into a torque."""
    _, cfg = load_params_file(["config/params.yaml", "config/recommended.yaml"])
    arm = cfg.arm.with_tilt(math.radians(0.5), 2.0, 2.0, 1.05)
    traj = predict(START, GOAL, arm, cfg.settings, 1000.0).trajectory
    i, j = _slide(traj)
    rng = np.random.default_rng(3)
    t = np.arange(traj.t[i] + 0.004, traj.t[j - 1] - 0.004, 0.004)
    t = t + rng.uniform(-1.5e-3, 1.5e-3, len(t))  # 4 ms periods, each stamp up to 1.5 ms early or late
    q1 = [round(float(np.interp(v, traj.t, traj.x[:, 0])) / COUNT) * COUNT for v in t]
    q2 = [round(float(np.interp(v, traj.t, traj.x[:, 1])) / COUNT) * COUNT for v in t]
    dq2 = [float(np.interp(v, traj.t, traj.x[:, 3])) for v in t]
    g2 = np.array([gravity(arm, float(np.interp(v, traj.t, traj.x[:, 0])), float(np.interp(v, traj.t, traj.x[:, 1])))[1]
                   for v in t])
    w = np.sin(math.pi * (t - t[0]) / (t[-1] - t[0])) ** 2
    dt = np.gradient(t)
    missed = -float(np.sum(w * g2 * dt) / np.sum(w * dt))
    assert abs(missed) > 0.01
    assert missed_link2_torque(cfg.arm, [float(v) for v in t], q1, q2, dq2) == pytest.approx(missed, abs=3e-3)


def _through_encoders(plant_arm, *, delay=0.0, lag=0.0):
    _, cfg = load_params_file(["config/params.yaml", "config/recommended.yaml", "config/real_arm.yaml"])
    settings = replace(cfg.settings, disturbance_limit=0.02)
    plant = make_arm(plant_arm, START, delay=delay, lag=lag, max_substep=4e-3)
    sensor = Sensor(settings.sensors(), np.random.default_rng(1))
    return rollout(plant, TwoStageController(cfg.arm, settings), GOAL, 250.0, record=False, delay=0.0,
                   sensor=sensor).outcome


def test_through_encoders_a_tilt_the_belief_lacks_faults_early_naming_the_torque():
    _, cfg = load_params_file(["config/params.yaml"])
    o = _through_encoders(cfg.arm.with_tilt(math.radians(0.5), 2.0, 2.0, 1.05))
    assert o.fault_kind is FaultKind.UNMODELLED_TORQUE, o.reason
    assert "on link 2 while it slid" in o.reason and "identify the arm" in o.reason
    assert o.stages[-1].name == "STAGE1A" and o.maneuver_time < 3.0  # early, not after a timeout


@pytest.mark.parametrize("delay, lag", [(0.0, 0.0), (0.004, 0.005)])
def test_through_encoders_the_believed_arm_and_a_drive_the_belief_lacks_do_not_trip_it(delay, lag):
    _, cfg = load_params_file(["config/params.yaml"])
    o = _through_encoders(cfg.arm, delay=delay, lag=lag)
    assert o.fault_kind is not FaultKind.UNMODELLED_TORQUE, o.reason
    assert o.outcome == "success", o.reason
