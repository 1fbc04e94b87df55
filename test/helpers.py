"""Constants and helpers shared by the tests (conftest.py keeps only fixtures and the process setup)."""

import math
import os
import time

import pytest

PAPER_START = (math.pi / 5, math.pi / 4)
PAPER_GOAL = (math.pi, math.pi / 6)


def ros_available() -> bool:
    try:
        import rclpy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
    except ImportError:
        if os.environ.get("UNDERACT2R_REQUIRE_ROS") == "1":
            raise
        return False
    return True


requires_ros = pytest.mark.skipif(not ros_available(), reason="rclpy and the ROS messages are not installed")


def harness(**kw):
    """A launch-free Harness (imported late: only ROS tests use it)."""
    from underact2r_ros.ros.harness import Harness

    return Harness(**kw)


def wait_until(pred, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


# What identify found on issue 21's combined arm through its 14-bit encoders (benchmarks/identified/combined_arm.yaml
# before commit adfc72f; written out here so that the file may be made again: it now holds Fs1 0.3144), with those
# encoders, and no vetting.
IDENTIFIED_COMBINED = {
    "c1": 0.7246641155275952, "c2": 0.31782997369899046, "c3": 0.3146243095551662, "F1": 0.2594887628045651,
    "F2": 0.11584303056993721, "b1": 0.6236862032166701, "b2": 0.12232542895725104, "g1": 0.17111435506665712,
    "g2": 0.08968817697590947, "gravity_phase": -0.001832203747425665, "Fs1": 0.3141031878268511,
    "drive_delay": 0.004039914990874047, "drive_lag": 0.004886389353913723, "encoder_counts": [16384, 16384],
    "velocity_source": "difference", "vet_uncertainty": 0.0}


def unknown_tilt_arm(tilt: float, moments: tuple[float, float] = (2.0, 1.05)):
    """(config, arm): the controller config of params.yaml + recommended.yaml + unknown_tilt.yaml (a level belief, the
    disturbance observer on), and its arm on a base tilted by tilt (rad) nobody identified, with mass moments
    (m1 r1 + m2 l1, m2 r2) in kg m, downhill along phase 0."""
    from pathlib import Path

    from underact2r_ros.config.files import load_params_file

    root = Path(__file__).resolve().parent.parent
    _, cfg = load_params_file([str(root / "config" / f) for f in ("params.yaml", "recommended.yaml",
                                                                  "unknown_tilt.yaml")])
    return cfg, cfg.arm.with_tilt(tilt, 0.0, *moments)


def identified_combined_arm():
    """(belief, settings): config/recommended.yaml with IDENTIFIED_COMBINED on top, as the study runs it."""
    from underact2r_ros.config.files import read_stack
    from underact2r_ros.config.nodes import controller_config
    from underact2r_ros.config.table import CONTROLLER_NODE

    cfg = controller_config({**read_stack(["config/recommended.yaml"])[CONTROLLER_NODE], **IDENTIFIED_COMBINED})
    return cfg.arm, cfg.settings


def motion_starts(tau) -> list[int]:
    """The samples of an excitation's command (N m per sample) where a segment's motion begins: the command leaves a
    stretch of exact zeros."""
    return [k for k in range(1, len(tau)) if tau[k - 1] == 0.0 and tau[k] != 0.0]


def zeros_before(tau, k: int) -> int:
    """How many samples of exact zero command come just before sample k."""
    n = 0
    while n < k and tau[k - 1 - n] == 0.0:
        n += 1
    return n


def run_plan(arm, start, goal, plan, settings, rate: float):
    """A plan run by the controller on the exact plant of arm (rad, Hz): (the rollout, the true final joint error
    in rad)."""
    from underact2r_ros.control.controller import TwoStageController
    from underact2r_ros.core.model import wrap_angle
    from underact2r_ros.core.plant import StickSlipPlant
    from underact2r_ros.planning.rollout import rollout

    plant = StickSlipPlant(arm, start, max_substep=min(1.0 / rate, 4e-3))
    pred = rollout(plant, TwoStageController(arm, settings), goal, rate, waypoints=plan.waypoints,
                   leg_gains=plan.gains, via=plan.via)
    x = plant.x
    return pred, max(abs(wrap_angle(x[0] - goal[0])), abs(wrap_angle(x[1] - goal[1])))
