"""Message translation with the real ROS 2 message classes."""

import math

import numpy as np
import pytest

from helpers import requires_ros

pytestmark = [requires_ros, pytest.mark.ros]


def test_joint_state_round_trip():
    from underact2r_ros.ros import convert as rc

    ns = 1_797_000_012_345_678_901  # a ROS-clock stamp, 2026
    msg = rc.joint_state(ns, (1.0, -7.5, 0.25, -0.125), 0.4, ("joint1", "joint2"), "base_link")
    assert msg.header.frame_id == "base_link" and list(msg.name) == ["joint1", "joint2"]
    assert list(msg.effort) == [0.4, 0.0]
    assert list(msg.position) == [1.0, -7.5]  # not wrapped
    assert rc.stamp_ns(msg.header.stamp) == ns
    t, x, effort = rc.state_from_joint_state(msg, ("joint1", "joint2"), epoch_sec=1_797_000_000)
    # Seconds since a whole-second epoch keep nanosecond resolution (as seconds since 1970 could not).
    assert t == 12.345678901 and x == (1.0, -7.5, 0.25, -0.125) and effort == 0.4


def test_joint_state_by_name_in_any_order():
    from sensor_msgs.msg import JointState

    from underact2r_ros.ros import convert as rc

    msg = JointState(name=["elbow", "other", "shoulder"], position=[2.0, 9.0, 1.0], velocity=[0.2, 9.0, 0.1])
    _, x, effort = rc.state_from_joint_state(msg, ("shoulder", "elbow"))
    assert x == (1.0, 2.0, 0.1, 0.2) and effort is None  # no effort reported


def test_commands_carry_the_stamp_they_answer():
    from std_msgs.msg import Float64MultiArray

    from underact2r_ros.control.monitors import LockstepGate
    from underact2r_ros.ros import convert as rc

    ns = 1_797_000_012_345_678_901
    cmd = rc.effort_command(0.5, ns)
    assert list(cmd.data) == [0.5] and rc.command_answers(cmd) == ns
    assert rc.command_answers(rc.effort_command(0.0)) == LockstepGate.UNSOLICITED
    assert rc.command_answers(Float64MultiArray(data=[0.5])) is None  # e.g. ros2 topic pub


def test_markers_put_the_elbow_and_tip_where_kinematics_says():
    from visualization_msgs.msg import Marker

    from underact2r_ros.core.model import ArmParams, forward_kinematics
    from underact2r_ros.ros import convert as rc

    arm = ArmParams()
    m = rc.arm_markers(0, arm, (0.3, 1.1, 0.0, 0.0), True, "base_link").markers
    strip = m[0]
    assert strip.type == Marker.LINE_STRIP and strip.header.frame_id == "base_link"
    assert (strip.points[1].x, strip.points[1].y) == pytest.approx((arm.l1 * math.cos(0.3), arm.l1 * math.sin(0.3)))
    assert (strip.points[2].x, strip.points[2].y) == pytest.approx(forward_kinematics(arm, 0.3, 1.1))
    stuck, sliding = m[2].color, rc.arm_markers(0, arm, (0.3, 1.1, 0.0, 0.0), False, "base_link").markers[2].color
    assert stuck.g > stuck.r and sliding.r > sliding.g


@pytest.mark.parametrize(
    "kwargs,words",
    [
        ({"name": ["joint1"], "position": [0.0], "velocity": [0.0]}, "no joint 'joint2'"),
        ({"name": ["joint1", "joint2"], "position": [0.0, 0.0], "velocity": [0.0]}, "velocit"),
        ({"name": ["joint1", "joint2"], "position": [0.0], "velocity": []}, "position"),
        ({"name": ["joint1", "joint2"], "position": [math.nan, 0.0], "velocity": [0.0, 0.0]}, "not finite"),
    ],
)
def test_bad_joint_states_raise_with_the_reason(kwargs, words):
    from sensor_msgs.msg import JointState

    from underact2r_ros.ros import convert as rc

    with pytest.raises(ValueError, match=words):
        rc.state_from_joint_state(JointState(**kwargs), ("joint1", "joint2"))


def test_joint_state_without_velocity_round_trips_as_nan():
    """A drive that reports no velocity: an empty array out, NaN velocities in (the estimator's job)."""
    from underact2r_ros.ros import convert as rc

    msg = rc.joint_state(4_000_000, (0.25, -1.5, math.nan, math.nan), 0.3, ("joint1", "joint2"), "base_link")
    assert list(msg.velocity) == [] and list(msg.position) == [0.25, -1.5]
    t, x, effort = rc.state_from_joint_state(msg, ("joint1", "joint2"))
    assert t == pytest.approx(0.004) and x[:2] == (0.25, -1.5) and effort == 0.3
    assert math.isnan(x[2]) and math.isnan(x[3])
    with_v = rc.joint_state(0, (0.25, -1.5, 0.1, 0.2), 0.0, ("joint1", "joint2"), "base_link")
    assert rc.state_from_joint_state(with_v, ("joint1", "joint2"))[1] == (0.25, -1.5, 0.1, 0.2)


def test_stamps():
    from underact2r_ros.ros import convert as rc

    for t in (0.0, 0.004, 1.999999999, 12345.5):
        assert rc.from_stamp(rc.to_stamp(t)) == pytest.approx(t, abs=1e-9)
    assert rc.to_stamp(1.9999999999).sec == 2


def test_plan_path_is_stamped_at_predicted_times():
    from underact2r_ros.core.model import ArmParams, forward_kinematics
    from underact2r_ros.core.trajectory import Trajectory
    from underact2r_ros.ros import convert as rc

    n = 2500
    t = np.arange(n) * 0.004
    x = np.column_stack([np.linspace(0, 1, n), np.full(n, 0.5), np.zeros(n), np.zeros(n)])
    traj = Trajectory(t + 3.0, np.zeros(n), x, ["STAGE2"] * n)
    arm = ArmParams()
    path = rc.plan_path(traj, arm, 100.0, "base_link", max_poses=1000)
    assert 0 < len(path.poses) <= 1001
    assert rc.from_stamp(path.poses[0].header.stamp) == pytest.approx(100.0)
    assert rc.from_stamp(path.poses[-1].header.stamp) == pytest.approx(100.0 + t[-1])
    end = forward_kinematics(arm, 1.0, 0.5)
    assert (path.poses[-1].pose.position.x, path.poses[-1].pose.position.y) == pytest.approx(end)


def test_descriptors_carry_range_and_read_only():
    from underact2r_ros.config.table import CONTROLLER_SPECS, PLANT_SPECS
    from underact2r_ros.ros import convert as rc

    specs = {s.name: s for s in CONTROLLER_SPECS}
    d = rc.descriptor(specs["a"])
    assert d.floating_point_range[0].from_value == 0.0 and d.floating_point_range[0].to_value == 1.0
    assert "(0.0, 1.0)" in d.additional_constraints and d.description
    assert rc.descriptor(specs["c1"]).read_only and not rc.descriptor(specs["margin"]).read_only
    assert "lockstep" in rc.descriptor({s.name: s for s in PLANT_SPECS}["step_mode"]).additional_constraints


def test_effort_command_and_diagnostic():
    from diagnostic_msgs.msg import DiagnosticStatus

    from underact2r_ros.ros import convert as rc

    assert list(rc.effort_command(0.25).data) == [0.25]
    d = rc.diagnostic("n", 2, "FAULT: x", {"stage": "FAULT"})
    assert d.level == DiagnosticStatus.ERROR and rc.diagnostic_values(d) == {"stage": "FAULT"}
