"""plant_sim and controller with real rclpy and DDS (on localhost), driven through the harness."""

import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import PAPER_GOAL, PAPER_START, harness, requires_ros, wait_until
from underact2r_ros.node_logic.status import format_status

pytestmark = [requires_ros, pytest.mark.ros]
ROOT = Path(__file__).resolve().parent.parent



def test_paper_scenario_through_ros_matches_offline_run():
    from underact2r_ros.control.settings import ControllerSettings
    from underact2r_ros.core.model import ArmParams
    from underact2r_ros.planning.rollout import predict

    with harness() as h:
        r = h.move_to_joints(*PAPER_GOAL)
        assert r.accepted, r.reason
        o = r.outcome
        assert o["outcome"] == "success", o["reason"]
        assert not o["link2_slipped"] and o["stage2_case"] == 2
        assert o["control_rate_hz"] == pytest.approx(250.0)
        t_end = o["t_origin"] + o["stages"][-1]["t_end"]  # lockstep: stamps are simulation time
        wait_until(lambda: h.last_state()[0] > t_end + 0.5, 10, "states after DONE")
        final = h.last_state()
    # The offline simulator at the same control rate (250 Hz), same plant substep (0.5 ms).
    off = predict(PAPER_START, PAPER_GOAL, ArmParams(), ControllerSettings(), rate_hz=250.0, max_substep=5e-4)
    assert off.outcome.outcome == "success"
    q_off = off.trajectory.x[-1]
    # Lockstep is the offline run, period for period.
    assert abs(final[1] - q_off[0]) < 1e-9 and abs(final[2] - q_off[1]) < 1e-9
    assert final[3] == 0.0 and final[4] == 0.0  # at rest, both joints stuck
    assert o["final_error"]["q1"] == pytest.approx(off.outcome.final_error[0], abs=1e-9)
    # The plan is the predicted end-effector path, stamped over the maneuver.
    from underact2r_ros.ros.convert import from_stamp

    span = from_stamp(r.plan.poses[-1].header.stamp) - from_stamp(r.plan.poses[0].header.stamp)
    assert span == pytest.approx(off.outcome.maneuver_time, abs=0.01)
    assert r.plan.header.frame_id == "base_link"


def test_move_to_point_and_refusals():
    from underact2r_ros.core.model import ArmParams, forward_kinematics

    arm = ArmParams()
    target = forward_kinematics(arm, 1.2, 0.9)
    with harness(controller={"law": "bhat_bernstein"}) as h:
        for bad, words in [((5.0, 0.0), "unreachable"), ((math.nan, 0.1), "not finite"), ((0.0, 0.0), "predicted")]:
            r = h.move_to_point(*bad)
            assert not r.accepted and not r.plan.poses
            # The caller reads the reason from the answer itself; ~/status says the same.
            assert r.plan.header.frame_id.startswith("refused: ") and words in r.reason, r.plan.header.frame_id
            wait_until(lambda w=words: w in h.status().get("refusal", ""), 5, "the refusal on ~/status")
        r = h.move_to_joints(math.nan, 0.0)
        assert not r.accepted and "not finite" in r.reason

        r = h.move_to_point(*target, tolerance=0.002, wait=False)
        assert r.accepted and 10 < len(r.plan.poses) <= 101  # plan_poses (100) and the last one
        busy = h.move_to_joints(0.0, 0.0)
        assert not busy.accepted and "busy" in busy.reason
        import json

        o = json.loads(h.wait_for_stage(("DONE", "FAULT"), 60)["outcome_json"])
        assert o["outcome"] == "success", o["reason"]
        assert o["final_error"]["end_effector"] <= 0.002
        last = h.last_state()
        reached = forward_kinematics(arm, last[1], last[2])
        assert math.dist(reached, target) <= 0.002


def test_goal_before_any_joint_state_waits_for_one_then_is_refused():
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.srv import GetPlan
    from rclpy.context import Context
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from underact2r_ros.ros import convert as rc
    from underact2r_ros.ros.controller_node import FIRST_STATE_WAIT, ControllerNode
    from underact2r_ros.ros.runtime import make_executor

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    try:
        ctrl = ControllerNode(context=ctx)
        client = Node("probe", context=ctx)
        cli = client.create_client(GetPlan, "/move_to_joints")
        states = client.create_publisher(JointState, "/joint_states", 10)
        ex = make_executor(ctx)
        ex.add_node(ctrl)
        ex.add_node(client)
        assert cli.wait_for_service(timeout_sec=5.0)
        req = GetPlan.Request(goal=PoseStamped())
        req.goal.pose.position.x = 1.0
        t0 = time.monotonic()
        fut = cli.call_async(req)
        ex.spin_until_future_complete(fut, timeout_sec=FIRST_STATE_WAIT + 10.0)
        # No state comes: the goal waited for one, then was refused with the reason.
        assert fut.done() and not fut.result().plan.poses
        assert time.monotonic() - t0 >= FIRST_STATE_WAIT
        assert format_status(ctrl.sup.snapshot())[2]["refusal"] == "no joint state received yet"

        # A state that comes while a goal waits (start-up: the services are up first) lets it be vetted.
        fut = cli.call_async(req)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert not fut.done()
        names = ctrl.cfg.joint_names
        states.publish(rc.joint_state(time.time_ns(), (0.0, 0.0, 0.0, 0.0), 0.0, names, "base_link"))
        ex.spin_until_future_complete(fut, timeout_sec=30.0)
        assert fut.done()
        assert "no joint state" not in fut.result().plan.header.frame_id, fut.result().plan.header.frame_id
        ex.shutdown()
        ctrl.destroy_node()
        client.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_bad_commands_leave_the_plant_running_at_zero_torque():
    from std_msgs.msg import Float64MultiArray

    with harness(step_mode="realtime", plant={"command_timeout": 0.0}) as h:
        # Take the controller out of the loop: only our commands reach the plant.
        h.executor.remove_node(h.controller)
        pub = h.client.create_publisher(Float64MultiArray, "/effort_controller/commands", 10)
        time.sleep(0.3)
        pub.publish(Float64MultiArray(data=[0.8]))
        wait_until(lambda: h.last_state()[5] == 0.8, 5, "the valid command to apply")
        for data in ([], [0.1, 0.2], [math.nan], [math.inf], [-math.inf]):
            pub.publish(Float64MultiArray(data=data))
            time.sleep(0.05)
        wait_until(lambda: h.plant_status().get("rejected_commands") == "5", 5, "5 refusals on ~/status")
        n = len(h.states)
        time.sleep(0.3)
        assert len(h.states) > n + 20  # still publishing at ~250 Hz
        assert h.last_state()[5] == 0.0  # zero torque after a refused command
        assert "last refused command" in h.plant_status()["_message"]


def test_effort_is_clamped_and_command_watchdog_zeroes_torque():
    from std_msgs.msg import Float64MultiArray

    with harness(step_mode="realtime", plant={"command_timeout": 0.1, "effort_limit": 0.5}) as h:
        h.executor.remove_node(h.controller)
        pub = h.client.create_publisher(Float64MultiArray, "/effort_controller/commands", 10)
        time.sleep(0.3)
        trips = int(h.plant_status()["watchdog_trips"])  # the controller's commands stopped: one trip
        pub.publish(Float64MultiArray(data=[3.0]))
        wait_until(lambda: h.last_state()[5] == 0.5, 5, "the clamped command")
        wait_until(lambda: h.last_state()[5] == 0.0, 5, "the watchdog")
        # In simulation time, from the first state with the command applied to the first with zero torque:
        # command_timeout, give or take one publish gap (up to 10 periods when the machine is loaded).
        with h._lock:
            rows = list(h.states)
        on = next(r[0] for r in rows if r[5] == 0.5)
        off = next(r[0] for r in rows if r[0] > on and r[5] == 0.0)
        assert 0.06 <= off - on <= 0.15
        # At least one more trip: under load the controller's own (first) trip can land after `trips` was read.
        wait_until(lambda: int(h.plant_status().get("watchdog_trips", "0")) >= trips + 1, 5, "the trip count")
        assert h.plant_status()["clamped_commands"] == "1"


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_state_watchdog_faults_the_move_with_zero_torque(mode):
    # In lockstep (the plant says so on its status) the plant waits for each answer: the watchdog is then a
    # liveness check of at least 5 s, so a loaded host's stall never faults a lockstep move.
    from std_msgs.msg import Float64MultiArray

    cmds = []
    with harness(step_mode=mode, controller={"state_timeout": 0.3}) as h:
        h.client.create_subscription(Float64MultiArray, "/effort_controller/commands",
                                     lambda m: cmds.append(list(m.data)), 50)
        r = h.move_to_joints(*PAPER_GOAL, wait=False)
        for _ in range(10):
            # A loaded host can stall the states past the 0.3 s asked here before the move begins; the controller
            # then rightly refuses the goal (seen in CI: "last joint state is 0.349 s old"). Asked again, it starts.
            if r.accepted or "state_timeout=0.3 s" not in r.reason:
                break
            time.sleep(0.1)
            r = h.move_to_joints(*PAPER_GOAL, wait=False)
        assert r.accepted, r.reason
        wait_until(lambda: h.status().get("stage") == "STAGE1A", 5, "the move to start")
        h.executor.remove_node(h.plant)  # the arm stops reporting
        t0 = time.monotonic()
        h.wait_for_stage("FAULT", 10)
        waited = time.monotonic() - t0
        assert "no joint state" in h.status()["end_reason"]
        assert ("state_timeout=0.3 s" in h.status()["end_reason"]) == (mode == "realtime")
        assert waited >= 5.0 if mode == "lockstep" else waited < 5.0
        n = len(cmds)
        wait_until(lambda: len(cmds) > n, 2, "a command after the fault")
        assert cmds[-1] == [0.0]


def test_cancel_is_a_controlled_stop_and_reset_starts_afresh():
    with harness(controller={"law": "bhat_bernstein"}) as h:
        r = h.move_to_joints(*PAPER_GOAL, wait=False)
        assert r.accepted
        # Cancel with link 1 moving. Synchronised on the states themselves (every lockstep state is recorded),
        # not on a status poll: a lockstep move runs several times faster than real time.
        wait_until(lambda: any(abs(row[3]) > 0.1 for row in h.states), 10, "link 1 moving")
        resp = h.cancel()
        assert resp.success and "braking" in resp.message
        st = h.wait_for_stage("CANCELLED", 10)
        assert st["phase"] == "CANCELLED" and "cancelled on request" in st["_message"]
        import json

        o = json.loads(st["outcome_json"])
        assert o["outcome"] == "cancelled"
        wait_until(lambda: h.last_state()[3:6] == (0.0, 0.0, 0.0), 5, "rest at zero torque")
        n = len(h.states)
        wait_until(lambda: len(h.states) > n + 50, 5, "more states")
        assert all(row[3:6] == (0.0, 0.0, 0.0) for row in h.states[n:])  # it stays at rest, no torque
        assert h.reset().success
        assert h.last_state()[1:5] == (*PAPER_START, 0.0, 0.0)  # reset() returns after the reset state
        # A new move is accepted after a cancel.
        assert h.move_to_joints(PAPER_START[0], 0.6, wait=False).accepted


def test_invalid_parameters_are_rejected_at_startup():
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from underact2r_ros.errors import ConfigError
    from underact2r_ros.ros.controller_node import ControllerNode
    from underact2r_ros.ros.plant_node import PlantNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    try:
        for cls, name, value, words in [
            (PlantNode, "F2", -1.0, "F2"),
            (PlantNode, "c1", 1, "c1"),
            (PlantNode, "publish_rate", 300.0, "whole multiple"),
            (ControllerNode, "margin", 0.5, "margin"),
            (ControllerNode, "law", "pid", "law"),
            (ControllerNode, "c2", 0.2, "c2 > c3"),
        ]:
            with pytest.raises(ConfigError) as exc:
                cls(context=ctx, parameter_overrides=[Parameter(name, value=value)])
            assert words in str(exc.value)
    finally:
        rclpy.try_shutdown(context=ctx)


def test_invalid_parameters_are_rejected_at_runtime():
    from rclpy.parameter import Parameter

    with harness() as h:
        res = h.controller.set_parameters([Parameter("margin", value=0.2)])
        assert not res[0].successful and "margin" in res[0].reason
        res = h.controller.set_parameters([Parameter("c1", value=1.0)])
        assert not res[0].successful and "read-only" in res[0].reason
        res = h.plant.set_parameters([Parameter("effort_limit", value=-1.0)])
        assert not res[0].successful
        res = h.plant.set_parameters([Parameter("effort_limit", value=2.0)])
        assert res[0].successful and h.plant.driver.cfg.effort_limit == 2.0
        res = h.controller.set_parameters([Parameter("law", value="bhat_bernstein")])
        assert res[0].successful and h.controller.sup.ctrl.settings.law == "bhat_bernstein"
        r = h.move_to_joints(*PAPER_GOAL, wait=False)
        assert r.accepted
        res = h.controller.set_parameters([Parameter("gain", value=2.0)])
        assert not res[0].successful and "during a move" in res[0].reason
        h.cancel()


def test_realtime_smoke_move_at_250_hz():
    # Wall-clock timing is never exact, so close the loop in Stage 2 (open loop turns a starved
    # period into final error; measured 1.08e-2 rad with both cores busy).
    fb = {"stage2_tracking": "feedback", "feedforward": "sampled_exact", "tracking_reserve": 0.3,
          "settle_timeout": 5.0}
    with harness(step_mode="realtime", plant={"initial_positions": [0.0, 0.8]}, controller=fb) as h:
        n0 = len(h.states)
        r = h.move_to_joints(0.3, 0.8, timeout=30.0)
        assert r.accepted, r.reason
        o = r.outcome
        assert o["outcome"] == "success", o["reason"]
        assert abs(o["final_error"]["q1"]) < 1e-3 and abs(o["final_error"]["q2"]) < 1e-3
        # The loop answers every state the plant managed to publish: its rate is the plant's, which is 250 Hz on
        # an idle machine and what the machine allows on a loaded one (a plant starved below 100 Hz is a bug).
        rows = h.states[n0:]
        published = (len(rows) - 1) / (rows[-1][0] - rows[0][0])
        assert o["control_rate_hz"] == pytest.approx(published, rel=0.1) and 100.0 < published < 260.0


def test_bad_params_file_stops_bringup_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("underact2r_controller:\n  ros__parameters:\n    deadband: -0.5\n")
    r = subprocess.run([sys.executable, "-m", "underact2r_ros.ros.bringup", "--ros-args", "--params-file", str(bad)],
                       capture_output=True, text=True, timeout=60, env=dict(os.environ))
    assert r.returncode == 2
    assert "deadband" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_plant_sim_script_runs_with_the_shipped_params_file():
    """`plant_sim --ros-args --params-file config/params.yaml`, as ros2 run would start it."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from underact2r_ros.ros.runtime import make_executor

    exe = Path(sys.executable).with_name("plant_sim")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "underact2r_ros.ros.plant_node"]
    proc = subprocess.Popen(cmd + ["--ros-args", "--params-file", str(ROOT / "config" / "params.yaml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    got = []
    try:
        node = Node("echo", context=ctx)
        node.create_subscription(JointState, "/joint_states", got.append, 10)
        ex = make_executor(ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 20
        while len(got) < 20 and time.monotonic() < deadline and proc.poll() is None:
            ex.spin_once(timeout_sec=0.1)
        assert len(got) >= 20, proc.stderr.read() if proc.poll() is not None else "no joint states"
        assert list(got[-1].name) == ["joint1", "joint2"] and got[-1].header.frame_id == "base_link"
        assert tuple(got[-1].position) == pytest.approx((math.pi / 5, math.pi / 4))
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert proc.returncode == 0, proc.stderr.read()


def test_clock_and_end_effector_topics():
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock

    from underact2r_ros.core.model import ArmParams, forward_kinematics
    from underact2r_ros.ros.convert import from_stamp

    clocks, points = [], []
    with harness(plant={"publish_clock": True}) as h:
        h.client.create_subscription(Clock, "/clock", clocks.append, 50)
        h.client.create_subscription(PointStamped, "/underact2r_plant/end_effector", points.append, 50)
        wait_until(lambda: len(clocks) > 20 and len(points) > 20, 10, "clock and end-effector messages")
        p = points[-1]
        assert p.header.frame_id == "base_link"
        assert (p.point.x, p.point.y) == pytest.approx(forward_kinematics(ArmParams(), *PAPER_START))
        ts = [from_stamp(c.clock) for c in clocks[-10:]]
        assert all(np.diff(ts) > 0)  # simulation time, advancing
        assert ts[-1] - ts[-2] == pytest.approx(0.004, abs=1e-9)  # one publish period per lockstep step


def test_harness_honours_the_exported_domain_and_restores_the_environment(monkeypatch):
    # The domain this test process runs on (the exported one when there is one: a shared machine's user picked
    # it), and a harness that would pick another were it not to honour it.
    from underact2r_ros.ros import harness as harness_module

    domain = int(os.environ["ROS_DOMAIN_ID"])
    monkeypatch.setattr(harness_module, "default_domain_id", lambda: (domain + 1) % 100)
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    with harness() as h:
        assert h.domain_id == domain and h.context.get_domain_id() == domain
        assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = "3"  # whatever happens meanwhile, exit restores what was exported
    assert os.environ["ROS_DOMAIN_ID"] == str(domain) and "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ


def test_real_arm_sensors_through_ros_match_the_offline_rollout():
    """config/real_arm.yaml's sensors through ROS: the plant publishes 2^14-count positions and no velocity
    (here 'none', the harder case), the controller estimates, and lockstep agrees with the offline rollout
    through the same sensor model."""
    from underact2r_ros.config.files import load_params_file
    from underact2r_ros.control.controller import TwoStageController
    from underact2r_ros.core.plant import StickSlipPlant
    from underact2r_ros.core.sensors import Sensor
    from underact2r_ros.planning.rollout import rollout

    files = [str(ROOT / "config" / f) for f in ("params.yaml", "recommended.yaml", "real_arm.yaml")]
    plant_cfg, ctrl_cfg = load_params_file(files)
    counts = list(plant_cfg.sensors.encoder_counts)
    sensors = {"encoder_counts": counts, "velocity_source": "none"}
    fields = {f.name: getattr(ctrl_cfg.settings, f.name) for f in dataclasses.fields(ctrl_cfg.settings)}
    ctrl = {k: v for k, v in fields.items()
            if k in ("law", "gain", "margin", "settle_timeout", "max_recoveries", "stage2_profile", "feedforward",
                     "stage2_tracking", "tracking_reserve", "sampled_law", "estimator", "stop_stiction", "steady_brake",
                     "disturbance_adapt", "disturbance_limit")}
    with harness(plant={**sensors, "max_substep": 5e-4}, controller={**ctrl, **sensors}) as h:
        r = h.move_to_joints(*PAPER_GOAL)
        assert r.accepted, r.reason
        o = r.outcome
        assert o["outcome"] == "success", o["reason"]
        assert not o["link2_slipped"]
        t_end = o["t_origin"] + o["stages"][-1]["t_end"]
        wait_until(lambda: h.last_state()[0] > t_end + 0.2, 10, "states after DONE")
        states = np.array(h.states)
    res = 2 * math.pi / counts[0]
    assert np.all(np.isnan(states[:, 3:5]))  # no velocity published
    assert np.allclose(np.round(states[:, 1:3] / res) * res, states[:, 1:3], atol=1e-12, rtol=0)
    # Offline: the same plant, sensors and controller, at the same rate (no noise: the readings are exact counts).
    settings = dataclasses.replace(ctrl_cfg.settings, velocity_source="none")
    plant = StickSlipPlant(plant_cfg.arm, PAPER_START, max_substep=5e-4)
    off = rollout(plant, TwoStageController(ctrl_cfg.arm, settings), PAPER_GOAL, 250.0,
                  sensor=Sensor(plant_cfg.sensors.__class__(tuple(counts), (0.0, 0.0), "none")))
    assert off.outcome.outcome == "success" and off.outcome.plant_link2_slipped is False
    # Not bit for bit: the ROS move starts at whatever stamp vetting ends on, and the estimator's model steps
    # over stamp differences rounded to the ns, so a count boundary or a confirmation can fall one period
    # apart. The same move, then: within a few periods and within a count of the offline end.
    assert abs(o["maneuver_time"] - off.outcome.maneuver_time) <= 0.02
    assert abs(states[-1, 1] - np.round(plant.x[0] / res) * res) <= res + 1e-9
    assert abs(states[-1, 2] - np.round(plant.x[1] / res) * res) <= res + 1e-9


def test_identify_through_ros_finds_the_arm_adopts_it_and_then_moves(tmp_path):
    import json

    from underact2r_ros.config.files import read_sections
    from underact2r_ros.config.nodes import controller_config

    truth = {"c1": 0.8, "F1": 0.3, "b2": 0.1}
    out = tmp_path / "identified.yaml"
    # A shorter excitation than the default (CI time), so a looser check than the benchmark's 2%/3%.
    ctrl = {"identify_duration": 25.0, "identify_segments": 4, "identify_adopt": True,
            "identify_output": str(out), "law": "bhat_bernstein"}
    with harness(plant=truth, controller=ctrl) as h:
        resp, st = h.identify()
        assert resp.success and "identification started" in resp.message
        assert st["phase"] == "DONE", st.get("_message")
        got = json.loads(st["identified_json"])
        assert got["adopted"] is True
        for name, v in {**{"c2": 0.3179, "c3": 0.3147, "F2": 0.116, "b1": 0.6236}, **truth}.items():
            assert got["value"][name] == pytest.approx(v, rel=0.05), name
        arm = controller_config(read_sections(str(out))["underact2r_controller"]).arm
        assert arm.c1 == pytest.approx(got["value"]["c1"], rel=1e-12)
        # The excitation stayed within its limits, and the arm was left at rest at zero torque.
        wait_until(lambda: h.last_state()[3:6] == (0.0, 0.0, 0.0), 20, "rest at zero torque")
        assert max(abs(r[3]) for r in h.states) < 4.0 and max(abs(r[4]) for r in h.states) < 4.0
        # The adopted model drives the arm it was identified on.
        r = h.move_to_joints(*PAPER_GOAL)
        assert r.accepted, r.reason
        assert r.outcome["outcome"] == "success", r.outcome["reason"]
        assert not r.outcome["link2_slipped"] and not r.outcome["plant_link2_slipped"]


def test_a_bag_recorded_from_the_nodes_during_identify_fits_as_its_csv_and_as_the_node(tmp_path, capsys):
    # What a user does on a real arm: record the topics while ~/identify runs, then identify --bag offline.
    import json

    from underact2r_ros.cli.identify import main as identify_main
    from underact2r_ros.config.files import read_sections

    bag = tmp_path / "identify_bag"
    ctrl = {"identify_duration": 25.0, "identify_segments": 4}
    with harness(plant={"c1": 0.8, "F2": 0.1}, controller=ctrl, bag=str(bag)) as h:
        resp, st = h.identify()
        assert resp.success and st["phase"] == "DONE", st.get("_message")
        node = json.loads(st["identified_json"])["value"]
    from_bag, from_csv, csv = tmp_path / "bag.yaml", tmp_path / "csv.yaml", tmp_path / "rec.csv"
    assert identify_main(["--bag", str(bag), "--out", str(from_bag), "--record-csv", str(csv)]) == 0
    out = capsys.readouterr().out
    assert "paired by the states they answer" in out and "4 excitation segments" in out
    assert identify_main(["--csv", str(csv), "--out", str(from_csv)]) == 0
    assert read_sections(str(from_bag)) == read_sections(str(from_csv))
    got = read_sections(str(from_bag))["underact2r_controller"]
    for name in ("c1", "c2", "c3", "F1", "F2", "b1", "b2"):
        assert got[name] == pytest.approx(node[name], rel=0.01), name
    assert got["c1"] == pytest.approx(0.8, rel=0.05) and got["F2"] == pytest.approx(0.1, rel=0.05)


def test_the_rviz_config_names_topics_the_nodes_publish_and_the_goal_is_latched():
    import yaml
    from geometry_msgs.msg import PointStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from underact2r_ros.core.model import ArmParams, forward_kinematics

    view = yaml.safe_load((ROOT / "config" / "underact2r.rviz").read_text())
    displays = view["Visualization Manager"]["Displays"]
    wanted = {d.get("Topic", d.get("Description Topic", {})).get("Value") for d in displays} - {None}
    with harness() as h:
        r = h.move_to_joints(*PAPER_GOAL, wait=False)
        assert r.accepted, r.reason
        got = []
        # A late subscriber. It goes with the client node at the harness's exit: destroying it here, under the
        # spinning thread's wait set, raised there under load ("cannot use Destroyable because destruction was
        # requested").
        h.client.create_subscription(PointStamped, "/underact2r_controller/goal", got.append,
                                     QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        wait_until(lambda: got, 10, "the latched goal")
        topics = dict(h.client.get_topic_names_and_types())
    assert wanted <= set(topics), wanted - set(topics)
    assert (got[0].point.x, got[0].point.y) == pytest.approx(forward_kinematics(ArmParams(), *PAPER_GOAL), abs=1e-12)
    assert view["Visualization Manager"]["Global Options"]["Fixed Frame"] == got[0].header.frame_id == "base_link"


def test_identify_cancel_leaves_zero_torque():
    with harness(controller={"identify_duration": 25.0, "identify_segments": 4}) as h:
        resp, _ = h.identify(wait=False)
        assert resp.success
        wait_until(lambda: h.status().get("phase") == "IDENTIFYING" and abs(h.last_state()[3]) > 0.2, 30,
                   "link 1 moving under the excitation")
        c = h.cancel()
        assert c.success and "identification cancelled" in c.message
        wait_until(lambda: h.status().get("phase") == "CANCELLED", 5, "CANCELLED on status")
        st = h.status()
        wait_until(lambda: h.last_state()[3:6] == (0.0, 0.0, 0.0), 20, "rest at zero torque")
        n = len(h.states)
        wait_until(lambda: len(h.states) > n + 50, 5, "more states")
        assert all(row[5] == 0.0 for row in h.states[n:])
        assert "identified_json" not in st


def test_a_multi_leg_plan_through_ros():
    from underact2r_ros.ros.convert import from_stamp

    start, goal = (-1.8346, 0.1436), (-0.5571, -0.8975)  # the single maneuver: braking infeasible
    recommended = {"law": "bhat_bernstein", "gain": 2.0, "margin": 0.02, "settle_timeout": 5.0,
                   "max_recoveries": 2, "stage2_profile": "time_optimal", "feedforward": "sampled_exact",
                   "stage2_tracking": "feedback", "tracking_reserve": 0.3, "plan_budget": 60.0}
    with harness(plant={"initial_positions": list(start)}, controller=recommended) as h:
        r = h.move_to_joints(*goal, wait=False)
        assert r.accepted, r.reason
        seen = set()
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            st = h.status()
            if st.get("leg"):
                seen.add(st["leg"])
            if st.get("stage") in ("DONE", "FAULT", "CANCELLED") and "outcome_json" in st:
                break
            time.sleep(0.01)
        import json

        o = json.loads(h.status()["outcome_json"])
        assert o["outcome"] == "success", o["reason"]
        assert len(o["legs"]) == 2 and o["legs"][0]["stages"] == ["STAGE1A", "STAGE1B"]
        assert {"1 of 2", "2 of 2"} <= seen
        assert not o["link2_slipped"]
        # The plan returned is the whole path, both legs: its poses span the predicted move.
        span = from_stamp(r.plan.poses[-1].header.stamp) - from_stamp(r.plan.poses[0].header.stamp)
        assert span == pytest.approx(o["maneuver_time"], abs=0.05)
