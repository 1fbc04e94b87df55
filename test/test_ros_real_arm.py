"""What a real setup does to the ROS layer: load, extra messages, signals, bad input, a second
plant, a drive that clamps, namespaces. Real rclpy and DDS on localhost; several tests run
with a CPU-burning process beside them."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from helpers import PAPER_GOAL, PAPER_START, harness, requires_ros, wait_until

pytestmark = [requires_ros, pytest.mark.ros]
ROOT = Path(__file__).resolve().parent.parent



def record_commands(h):
    """(wall time, data, layout label) of every command on the arm's topic."""
    from std_msgs.msg import Float64MultiArray

    rows = []
    h.client.create_subscription(
        Float64MultiArray, h.name("effort_controller/commands"),
        lambda m: rows.append((time.monotonic(), list(m.data), m.layout.dim[0].label if m.layout.dim else "")),
        100)
    return rows


# ---------------------------------------------------------------- 1. goals under load
def test_vetting_never_stalls_the_loop_under_load_at_expected_rate_1000(cpu_hog):
    """Vetting that takes several times state_timeout: the loop keeps answering states meanwhile,
    and the accepted goal runs. Robust vetting makes it long by count, not by the machine's load:
    the paper's move is a 21 s rollout at 1 kHz (~0.1 s compiled on this machine), and it fails on
    one of the perturbed arms, so under 'prefer' vetting spends all plan_rollouts=8 rollouts and
    keeps it, marked fragile."""
    with harness(step_mode="realtime", plant={"command_timeout": 0.1},
                 controller={"expected_rate": 1000.0, "state_timeout": 0.2, "vet_uncertainty": 0.05,
                             "vet_policy": "prefer", "plan_rollouts": 8}) as h:
        cmds = record_commands(h)
        time.sleep(0.5)

        def worst_gap(a, b):
            during = [c[0] for c in cmds if a <= c[0] <= b]
            return max(y - x for x, y in zip([a, *during], [*during, b], strict=True)), len(during)

        # The machine's own scheduling jitter, same loop, no goal: this virtual machine alone can hold a
        # process back for 100-190 ms now and then (measured with the earlier code too), so the bounds
        # below tell a loop held by vetting (stalled for all of it) from one that keeps answering.
        b0 = time.monotonic()
        time.sleep(0.5)
        b1 = time.monotonic()
        base_gap, base_n = worst_gap(b0, b1)
        base_rate = base_n / (b1 - b0)  # the loop's own rate on this machine now (250 Hz when idle)
        trips = int(h.plant_status()["watchdog_trips"])
        t0 = time.monotonic()
        r = h.move_to_joints(*PAPER_GOAL, wait=False)
        t1 = time.monotonic()
        assert r.accepted, r.reason
        assert t1 - t0 > 0.2  # vetting took longer than state_timeout: the old design dropped this goal
        gap, n = worst_gap(t0, t1)
        # A loop held by vetting stalls for the whole of it; this one keeps answering at rate.
        assert gap < 0.5 * (t1 - t0), (gap, t1 - t0)
        assert n > 0.5 * min(250.0, base_rate) * (t1 - t0), (n, base_rate, t1 - t0)
        st = h.wait_for_stage(("STAGE1A", "FAULT", "DONE"), 5)
        if st["phase"] == "FAULT":
            # The accepted goal ran; a stall of the machine's own (see base_gap) may then end it, visibly.
            assert json.loads(st["outcome_json"])["stages"][0]["name"] == "STAGE1A", st
            assert st["end_reason"].startswith(("no joint state", "applied torque differs", "the drive held zero")), st
            return
        assert st["phase"] == "RUNNING" and st["stage"] == "STAGE1A", st
        if base_gap < 0.1 and gap < 0.1:  # the plant's watchdog trips on the machine's own stalls too
            assert int(h.plant_status()["watchdog_trips"]) == trips
        assert h.cancel().success
        assert h.wait_for_stage("CANCELLED", 10)["phase"] == "CANCELLED"


def test_goal_on_a_dead_plant_is_refused():
    # Realtime: in lockstep the state-age checks are liveness checks of at least 5 s (test_ros_nodes).
    with harness(step_mode="realtime", controller={"state_timeout": 0.3}) as h:
        h.executor.remove_node(h.plant)
        time.sleep(0.6)
        r = h.move_to_joints(*PAPER_GOAL)
        assert not r.accepted and "old" in r.reason and "state_timeout" in r.reason


# ---------------------------------------------------------------- 2. lockstep one to one
def test_lockstep_stays_one_state_per_command_after_resets_cancels_and_kicks(cpu_hog):
    from underact2r_ros.control.settings import ControllerSettings
    from underact2r_ros.core.model import ArmParams
    from underact2r_ros.planning.rollout import predict

    with harness() as h:
        for _ in range(5):
            assert h.reset().success
        for _ in range(4):
            assert not h.cancel().success  # idle: nothing to cancel
        h.executor.remove_node(h.controller)  # the controller stalls: the plant re-sends (kicks)
        time.sleep(0.7)
        h.executor.add_node(h.controller)
        wait_until(lambda: h.status().get("has_state") == "true", 5, "the loop again")
        r = h.move_to_joints(*PAPER_GOAL)
        assert r.accepted and r.outcome["outcome"] == "success", r
        t_end = r.outcome["t_origin"] + r.outcome["stages"][-1]["t_end"]  # lockstep: stamps are simulation time
        wait_until(lambda: h.last_state()[0] > t_end + 0.5, 10, "states after the move")
        final = h.last_state()
        stale = int(h.plant_status()["stale_commands"])
    off = predict(PAPER_START, PAPER_GOAL, ArmParams(), ControllerSettings(), rate_hz=250.0, max_substep=5e-4)
    q_off = off.trajectory.x[-1]
    assert abs(final[1] - q_off[0]) < 1e-9 and abs(final[2] - q_off[1]) < 1e-9, (final, q_off)
    assert r.outcome["maneuver_time"] == pytest.approx(off.outcome.maneuver_time, abs=1e-9)
    assert stale >= 1, stale  # the re-sent states' extra answers were recognised and ignored


# ---------------------------------------------------------------- 3. zero torque on every way out
SCRIPTS = {"plant_node": "plant_sim", "controller_node": "controller", "bringup": "bringup"}


def _node_process(module: str, *args: str) -> subprocess.Popen:
    """A node started as `ros2 run` would: its console script (or python -m where none is installed)."""
    path = Path(sys.executable).with_name(SCRIPTS[module])
    cmd = [str(path)] if path.exists() else [sys.executable, "-m", f"underact2r_ros.{module}"]
    return subprocess.Popen(cmd + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), start_new_session=True)


class Probe:
    """A client of our own in the test process: commands, joint states, move service."""

    def __init__(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from underact2r_ros.ros.runtime import make_executor, spin_until

        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
        self.node = Node("probe", context=self.ctx)
        from diagnostic_msgs.msg import DiagnosticStatus

        from underact2r_ros.ros import convert as rc

        self.cmds, self.answers, self.states, self.status = [], [], [], {}

        def command(m) -> None:
            self.cmds.append(list(m.data))
            self.answers.append(rc.command_answers(m))

        self.node.create_subscription(Float64MultiArray, "/effort_controller/commands", command, 100)
        self.node.create_subscription(DiagnosticStatus, "/underact2r_controller/status",
                                      lambda m: self.status.update(rc.diagnostic_values(m)), 10)
        self.node.create_subscription(JointState, "/joint_states", self.states.append, 100)
        self.ex = make_executor(self.ctx)
        self.ex.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=spin_until, args=(self.ex, self._stop), daemon=True,
                                       kwargs={"timeout_sec": 0.05, "context": self.ctx})
        self.thread.start()

    def move(self, q1, q2):
        from nav_msgs.srv import GetPlan
        from rclpy.qos import QoSProfile

        if not hasattr(self, "cli"):  # one client for the probe's life (a new one per call races discovery)
            self.cli = self.node.create_client(GetPlan, "/move_to_joints", qos_profile=QoSProfile(depth=100))
        cli = self.cli
        assert cli.wait_for_service(timeout_sec=20.0)
        wait_until(lambda: self.status.get("has_state") == "true", 20, "the controller's first joint state")
        # Discovery matches each topic on its own; under load the probe's own joint-state subscription can
        # lag the others by seconds, and the checks below read it.
        wait_until(lambda: len(self.states) > 0, 20, "the probe's first joint state")
        req = GetPlan.Request()
        req.goal.pose.position.x, req.goal.pose.position.y = q1, q2
        fut = cli.call_async(req)
        wait_until(fut.done, 30, "the move service")
        return fut.result()

    def close(self):
        import rclpy

        self._stop.set()
        self.thread.join(timeout=5.0)
        self.ex.shutdown(timeout_sec=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _end(probe, *procs) -> None:
    """Whatever a test left running: killed, and the probe closed."""
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.communicate()
    probe.close()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT])
def test_a_signal_mid_move_leaves_zero_torque_and_exits_0(sig, cpu_hog):
    params = str(ROOT / "config" / "params.yaml")
    plant = _node_process("plant_node", "--ros-args", "--params-file", params)
    ctrl = _node_process("controller_node", "--ros-args", "--params-file", params, "-p", "law:=bhat_bernstein")
    probe = Probe()
    try:
        assert probe.move(*PAPER_GOAL).plan.poses  # accepted
        wait_until(lambda: len(probe.cmds) > 20 and abs(probe.cmds[-1][0]) > 0.05, 10, "torque on the arm")
        ctrl.send_signal(sig)
        out, err = ctrl.communicate(timeout=20)
        assert ctrl.returncode == 0, err
        assert "Traceback" not in err and "RCLError" not in err, err
        time.sleep(0.3)
        assert probe.cmds[-1] == [0.0]  # the last word on the command topic
        wait_until(lambda: probe.states[-1].effort[0] == 0.0, 5, "the plant to apply it")
        plant.send_signal(sig)
        out, err = plant.communicate(timeout=20)
        assert plant.returncode == 0 and "Traceback" not in err, err
        assert probe.states[-1].effort[0] == 0.0  # the plant's own last state: zero torque
    finally:
        _end(probe, ctrl, plant)


def test_a_killed_and_restarted_plant_is_usable_at_once(cpu_hog):
    # DDS keeps the killed plant's publisher in the graph for 18-37 s; the states themselves say there is one.
    params = str(ROOT / "config" / "params.yaml")
    lockstep = ("--ros-args", "--params-file", params, "-p", "step_mode:=lockstep")
    plant = _node_process("plant_node", *lockstep)
    ctrl = _node_process("controller_node", "--ros-args", "--params-file", params, "-p", "law:=bhat_bernstein")
    probe = Probe()
    try:
        wait_until(lambda: len(probe.states) > 10, 30, "the first plant's states")
        plant.send_signal(signal.SIGKILL)
        plant.communicate(timeout=10)
        seen = len(probe.states)
        answered = len(probe.answers)
        plant = _node_process("plant_node", *lockstep)
        # In lockstep the restarted plant advances only on the controller's answers: three new stamps mean the
        # controller is in the loop with it (discovery between two processes takes its time on a loaded host).
        try:
            wait_until(lambda: len({m.header.stamp.nanosec for m in probe.states[seen:]}) >= 3, 60,
                       "the controller answering the restarted plant")
        except AssertionError:
            raise AssertionError(_restart_report(probe, seen, answered, ctrl, plant)) from None
        # At the restarted plant's first state the arm is usable: the first goal is accepted, not refused as
        # "two sources" (the killed publisher stays in the graph for 18-37 s). The answer's time is vetting's.
        resp = probe.move(1.2, 0.9)  # a near goal: a short move
        assert resp.plan.poses, resp.plan.header.frame_id
        try:
            wait_until(lambda: probe.status.get("phase") in ("DONE", "FAULT"), 60, "the move's end")
        except AssertionError:
            raise AssertionError(f"the move did not end within 60 s: {probe.status}") from None
        assert probe.status["phase"] == "DONE", probe.status.get("end_reason")
    finally:
        _end(probe, ctrl, plant)


def _restart_report(probe, seen: int, answered: int, ctrl, plant) -> str:
    """What the probe saw after the restart, and both processes' last words (they are stopped for them)."""
    from underact2r_ros.ros.convert import stamp_ns

    stamps = sorted({stamp_ns(m.header.stamp) for m in probe.states[seen:]})
    answers = probe.answers[answered:]
    lines = [f"no three stamps from the restarted plant within 60 s: {len(probe.states) - seen} states, stamps (ns) "
             f"{stamps[:5]}; {len(answers)} commands answering {sorted(set(map(str, answers)))[:5]}; controller "
             f"status {dict((k, probe.status.get(k)) for k in ('phase', 'has_state', 'sources'))}"]
    for name, p in (("controller", ctrl), ("plant", plant)):
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
        try:
            _, err = p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            _, err = p.communicate()
        lines.append(f"{name} stderr (last 1500 characters): {err[-1500:]}")
    return "\n".join(lines)


def test_an_exception_in_the_loop_faults_the_move_with_zero_torque():
    with harness() as h:
        cmds = record_commands(h)
        assert h.move_to_joints(*PAPER_GOAL, wait=False).accepted
        wait_until(lambda: h.status().get("stage") == "STAGE1A", 5, "the move")

        class Broken:
            """The move's controller, whose update raises (a compiled controller takes no patched method)."""

            def __init__(self, inner):
                self._inner = inner

            def __getattr__(self, name):
                return getattr(self._inner, name)

            def update(self, *a, **k):
                raise RuntimeError("boom")

        h.controller.sup.run.ctrl = Broken(h.controller.sup.run.ctrl)
        st = h.wait_for_stage("FAULT", 5)
        assert "internal error" in st["end_reason"] and "boom" in st["end_reason"]
        n = len(cmds)
        wait_until(lambda: len(cmds) > n + 5, 5, "more commands")
        assert all(c[1] == [0.0] for c in cmds[n:])


# ---------------------------------------------------------------- 4. reset mid-move
def test_a_reset_mid_move_ends_it_with_state_jumped():
    with harness() as h:
        cmds = record_commands(h)
        assert h.move_to_joints(*PAPER_GOAL, wait=False).accepted
        # Far enough from the reset position for the jump to exceed jump_tolerance (0.05 rad).
        wait_until(lambda: abs(h.last_state()[1] - PAPER_START[0]) > 0.2, 20, "motion")
        assert h.status()["phase"] == "RUNNING"
        h.reset()
        st = h.wait_for_stage("FAULT", 5)
        assert st["end_reason"].startswith("state jumped"), st
        assert json.loads(st["outcome_json"])["outcome"] == "fault"
        n = len(cmds)
        wait_until(lambda: len(cmds) > n + 200, 10, "more commands")
        assert all(c[1] == [0.0] for c in cmds[n:])  # it does not drive on to the old goal


# ---------------------------------------------------------------- 5. strict parameters at start
@pytest.mark.parametrize("exe, text, extra, words", [
    ("plant_node", "underact2r_plant:\n  ros__parameters:\n    efort_limit: 1.0\n", [], "efort_limit"),
    ("controller_node", "underact2r_controller:\n  ros__parameters:\n    F_2: 0.5\n", [], "F_2"),
    ("controller_node", "underact2r_controler:\n  ros__parameters:\n    F2: 0.5\n", [], "underact2r_controler"),
    ("controller_node", None, ["-p", "state_timeot:=1.0"], "state_timeot"),
    ("plant_node", "underact2r_plant:\n  ros__parameters:\n    joint_names: [j, j]\n", [], "unique"),
    ("plant_node", "underact2r_plant: {ros__parameters: {F2: [\n", [], "not valid YAML"),
    ("plant_node", "MISSING", [], "cannot read"),
])
def test_bad_parameters_stop_a_node_with_one_line_and_exit_2(tmp_path, exe, text, extra, words):
    args = ["--ros-args"]
    if text is not None:
        f = tmp_path / "p.yaml"
        if text != "MISSING":
            f.write_text(text)
        args += ["--params-file", str(f)]
    p = _node_process(exe, *args, *extra)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], err
    assert "known" in lines[0] or words in ("unique", "not valid YAML", "cannot read")


def test_help_prints_usage_and_starts_nothing():
    p = _node_process("controller_node", "--help")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0 and "usage:" in out and "--params-file" in out
    assert "controller:" not in err  # the node's start-up line never came


class Lines:
    """A process's stderr read as it comes (a thread), so that a test can wait for a line, not a guess."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc, self.lines = proc, []
        self.thread = threading.Thread(target=lambda: self.lines.extend(iter(proc.stderr.readline, "")), daemon=True)
        self.thread.start()

    def wait_for(self, text: str, timeout: float) -> None:
        wait_until(lambda: any(text in ln for ln in self.lines), timeout, repr(text))

    def end(self, timeout: float = 20.0) -> str:
        self.proc.wait(timeout)
        self.thread.join(timeout)
        return "".join(self.lines)


def test_an_empty_params_file_warns_and_runs(tmp_path, cpu_hog):
    f = tmp_path / "empty.yaml"
    f.write_text("")
    p = _node_process("plant_node", "--ros-args", "--params-file", str(f))
    err = Lines(p)
    err.wait_for("plant_sim: step_mode", 60)  # up and running: its start-up line (however loaded the machine)
    p.send_signal(signal.SIGINT)
    err = err.end()
    assert p.returncode == 0, err
    assert "warning:" in err and "sets no parameter" in err
    assert "plant_sim: step_mode realtime" in err  # the start-up line names the mode and the file
    assert str(f) in err


@pytest.mark.parametrize("delay", [0.3, 0.8])
def test_ctrl_c_during_start_up_is_one_line_and_exit_0(delay, cpu_hog):
    # Importing rclpy and the messages takes a second or more beside a hog: a Ctrl-C then is no traceback.
    p = _node_process("plant_node")
    try:
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:  # a node that ignored the signal must not live on to publish into later tests
            p.kill()
            p.communicate()
    assert p.returncode == 0 and "Traceback" not in err and "KeyboardInterrupt" not in err, err


# ---------------------------------------------------------------- 6. every request gets an answer
def test_fifty_concurrent_calls_get_fifty_answers(cpu_hog):
    from nav_msgs.srv import GetPlan

    with harness() as h:
        clients = [h.client.create_client(GetPlan, h.name("move_to_joints")) for _ in range(50)]
        for c in clients:
            assert c.wait_for_service(timeout_sec=10.0)
        futures = []
        for k, c in enumerate(clients):
            req = GetPlan.Request()
            req.goal.pose.position.x, req.goal.pose.position.y = PAPER_START[0] + 0.01 * (k + 1), PAPER_START[1]
            futures.append(c.call_async(req))
        wait_until(lambda: all(f.done() for f in futures), 60, "50 answers")
        accepted = sum(1 for f in futures if f.result().plan.poses)
        assert accepted >= 1
        wait_until(lambda: int(h.status()["refusals"]) == 50 - accepted, 5, "every refusal counted")


def test_a_thousand_calls_from_one_deep_client_are_all_answered(cpu_hog):
    import math as m

    from nav_msgs.srv import GetPlan
    from rclpy.qos import QoSProfile

    with harness() as h:
        cli = h.client.create_client(GetPlan, h.name("move_to_joints"), qos_profile=QoSProfile(depth=1000))
        assert cli.wait_for_service(timeout_sec=10.0)
        req = GetPlan.Request()
        req.goal.pose.position.x = m.nan  # refused at once: the burst measures the queues, not the vetting
        futures = [cli.call_async(req) for _ in range(1000)]
        wait_until(lambda: all(f.done() for f in futures), 120, "1000 answers")
        assert all(f.result().plan.header.frame_id.startswith("refused: ") for f in futures)
        wait_until(lambda: int(h.status()["refusals"]) == 1000, 10, "every refusal counted")


# ---------------------------------------------------------------- 7. what a real setup does wrong
def test_a_second_plant_on_the_topic_faults_the_move_quickly():
    from underact2r_ros.ros.plant_node import PlantNode

    with harness(step_mode="realtime", controller={"law": "bhat_bernstein"}) as h:
        assert h.move_to_joints(*PAPER_GOAL, wait=False).accepted
        wait_until(lambda: h.status().get("stage") == "STAGE1A", 5, "the move")
        from rclpy.parameter import Parameter

        second = PlantNode(context=h.context, parameter_overrides=[Parameter("initial_positions",
                                                                             value=[0.0, 0.0])])
        t0 = time.monotonic()
        h.executor.add_node(second)
        try:
            st = h.wait_for_stage("FAULT", 5)
            assert time.monotonic() - t0 < 2.5
            assert "two sources" in st["end_reason"], st
            r = h.move_to_joints(*PAPER_START)
            assert not r.accepted and "two sources" in r.reason
        finally:
            h.executor.remove_node(second)
            # Destroyed only once the spinning thread has built its wait set again without it: a node destroyed while
            # that thread adds its event handlers to a wait set raised there (InvalidHandle, rclpy's executor), seen
            # beside two CPU hogs. A task runs in that thread's next turn; two in a row, and the turn after removal
            # is over.
            for _ in range(2):
                turn = h.executor.create_task(lambda: None)
                wait_until(turn.done, 5, "the executor's next turn")
            second.destroy_node()


def test_a_drive_that_clamps_the_torque_faults_within_a_few_periods():
    with harness(plant={"effort_limit": 0.3}) as h:
        r = h.move_to_joints(*PAPER_GOAL)
        o = r.outcome
        assert o["outcome"] == "fault" and "applied torque differs" in o["reason"], o
        assert o["maneuver_time"] <= 10 * 0.004  # periods, not the 30 s stage-1a timeout


def test_goals_in_another_frame_and_absurd_goals_are_refused():
    with harness() as h:
        for frame in ("map", "tool0"):
            r = h.move_to_point(0.3, 0.3, frame_id=frame)
            assert not r.accepted and f"frame_id {frame!r}" in r.reason
        r = h.move_to_joints(1e300, 0.0)
        assert not r.accepted and "out of range" in r.reason
        r = h.move_to_point(1e300, 1.0)
        assert not r.accepted and "out of range" in r.reason
        from underact2r_ros.core.model import ArmParams, forward_kinematics

        target = forward_kinematics(ArmParams(), PAPER_START[0], 0.6)
        r = h.move_to_point(*target, frame_id="", wait=False)  # empty frame: the configured one
        assert r.accepted or "frame" not in r.reason


# ---------------------------------------------------------------- 8. ROS conventions
def test_two_arms_in_their_namespaces_each_reach_their_own_goal():
    """/arm1 in this process (the harness), /arm2 a `bringup -r __ns:=/arm2` process: one graph."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from nav_msgs.srv import GetPlan
    from sensor_msgs.msg import JointState

    from underact2r_ros.ros import convert as rc

    goals = {"/arm1": (PAPER_START[0] + 0.4, PAPER_START[1]), "/arm2": (PAPER_START[0] - 0.3, PAPER_START[1])}
    arm2 = _node_process("bringup", "--ros-args", "-r", "__ns:=/arm2", "-p", "law:=bhat_bernstein",
                         "-p", "step_mode:=lockstep")
    try:
        with harness(namespace="/arm1", controller={"law": "bhat_bernstein"}) as a:
            names, states2, status2 = set(), [], {}
            c = a.client
            c.create_subscription(DiagnosticArray, "/diagnostics", lambda m: names.update(s.name for s in m.status), 50)
            c.create_subscription(JointState, "/arm2/joint_states", states2.append, 50)
            c.create_subscription(DiagnosticStatus, "/arm2/underact2r_controller/status",
                                  lambda m: status2.update(rc.diagnostic_values(m)), 50)
            cli = c.create_client(GetPlan, "/arm2/move_to_joints")
            assert cli.wait_for_service(timeout_sec=30.0)
            wait_until(lambda: status2.get("has_state") == "true", 20, "arm2's loop")
            req = GetPlan.Request()
            req.goal.pose.position.x, req.goal.pose.position.y = goals["/arm2"]
            fut = cli.call_async(req)
            ra = a.move_to_joints(*goals["/arm1"], wait=False)
            wait_until(fut.done, 30, "arm2's answer")
            assert ra.accepted and fut.result().plan.poses
            st = a.wait_for_stage(("DONE", "FAULT"), 60)
            assert st["stage"] == "DONE", st
            wait_until(lambda: status2.get("stage") in ("DONE", "FAULT"), 60, "arm2's move")
            assert status2["stage"] == "DONE", status2
            last1, last2 = a.last_state(), states2[-1]
            assert last1[1:3] == pytest.approx(goals["/arm1"], abs=1e-2)
            assert tuple(last2.position) == pytest.approx(goals["/arm2"], abs=1e-2)
            assert not any(abs(r[1] - goals["/arm2"][0]) < 1e-2 for r in a.states)  # arm1 never saw arm2's states
            wait_until(lambda: {"/arm1/underact2r_controller", "/arm2/underact2r_plant"} <= names, 5, "diagnostics")
    finally:
        arm2.send_signal(signal.SIGINT)
        out, err = arm2.communicate(timeout=20)
    assert arm2.returncode == 0, err


def test_robot_description_markers_and_realtime_stamps_on_the_ros_clock():
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    with harness(step_mode="realtime") as h:
        time.sleep(0.5)
        urdf, markers = [], []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        h.client.create_subscription(String, h.name("robot_description"), urdf.append, latched)  # joins late
        h.client.create_subscription(MarkerArray, h.name("underact2r_plant/markers"), markers.append, 10)
        wait_until(lambda: urdf and markers, 5, "robot_description and markers")
        assert 'name="joint2"' in urdf[0].data and "passive" in urdf[0].data
        assert len(markers[-1].markers) == 4
        # Realtime states are stamped on the ROS clock (here: the system clock), not from 1970.
        assert abs(h.last_state()[0] - time.time()) < 5.0


def test_plant_status_is_published_per_change_not_per_refused_command():
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_msgs.msg import Float64MultiArray

    with harness(step_mode="realtime", plant={"command_timeout": 0.0}) as h:
        h.executor.remove_node(h.controller)
        seen = []
        h.client.create_subscription(DiagnosticStatus, h.name("underact2r_plant/status"), seen.append, 100)
        pub = h.client.create_publisher(Float64MultiArray, h.name("effort_controller/commands"), 100)
        time.sleep(0.3)
        n, t0 = len(seen), time.monotonic()
        for _ in range(100):
            pub.publish(Float64MultiArray(data=[math.nan]))
            time.sleep(0.002)
        # The command topic keeps the last 10 (a drive wants the latest command): beside CPU hogs some of a burst
        # are dropped before the plant takes them, so count the refusals the plant made, once they stop coming.
        counts = []

        def settled() -> bool:
            counts.append(int(h.plant_status().get("rejected_commands", "0")))
            return len(counts) > 100 and counts[-1] == counts[-100] >= 50

        wait_until(settled, 10, "the refusals to stop coming (at least 50 of 100)")
        refused = counts[-1]
        # One on the change, and the 2 Hz timer over however long a busy machine took (not one per refusal).
        timer = 2.0 * (time.monotonic() - t0) + 1.0
        assert len(seen) - n <= 2 + timer < refused


# ---------------------------------------------------------------- 8. a tilted arm
def test_a_tilted_arm_faults_with_the_reason_and_after_identify_the_same_goal_succeeds(tmp_path):
    # The plant's base tilted by 0.25 degrees; the controller believes a level arm and allows 0.03 N m of
    # unexplained torque on link 2. The first move must fault early, naming the cause, with zero torque after;
    # ~/identify finds the tilt, adopts it, and the same goal is then reached.
    recommended = ["config/params.yaml", "config/recommended.yaml", "config/unknown_tilt.yaml"]
    from underact2r_ros.config.files import read_stack

    ctrl = dict(read_stack([str(ROOT / p) for p in recommended])["underact2r_controller"])
    ctrl.update(disturbance_limit=0.03, identify_duration=25.0, identify_segments=4, identify_adopt=True,
                identify_output=str(tmp_path / "identified.yaml"))
    plant = {"tilt": math.radians(0.25), "mass_moments": [2.0, 1.05], "gravity_phase": 0.3}
    with harness(plant=plant, controller=ctrl) as h:
        r = h.move_to_joints(*PAPER_GOAL)
        assert r.accepted, r.reason
        o = r.outcome
        assert o["outcome"] == "fault" and o["fault_kind"] == "unmodelled_torque", o["reason"]
        assert "identify the arm" in o["reason"] and o["maneuver_time"] < 3.0
        wait_until(lambda: h.last_state()[5] == 0.0, 5, "zero torque after the fault")
        resp, st = h.identify()
        assert st["phase"] == "DONE", st.get("_message")
        fx = json.loads(st["identified_json"])["effects"]
        assert fx["gravity_significant"] and fx["g2"] == pytest.approx(1.05 * 9.81 * math.sin(math.radians(0.25)),
                                                                      rel=0.1)
        # The excitation's last coast may still be settling: a goal is vetted on an arm at rest.
        wait_until(lambda: h.last_state()[3:5] == (0.0, 0.0), 20, "the arm at rest after the excitation")
        r = h.move_to_joints(*PAPER_GOAL)
        assert r.accepted, r.reason
        assert r.outcome["outcome"] == "success", r.outcome["reason"]
        assert not r.outcome["plant_link2_slipped"]


def test_a_tilt_nobody_identified_is_planned_again_at_the_node_and_the_goal_is_reached(cpu_hog):
    # A 0.5 degree tilt the controller does not know, config/unknown_tilt.yaml stacked (disturbance_replan): the
    # plan for a level arm faults "braking infeasible" on this arm (test_replan.py). At the node, once the tilt is
    # known the arm is brought to rest, the rest of the move is planned again in the vetting worker, and the goal
    # is reached with link 2 held (the plant's own count).
    from test_replan import GOAL, START

    stack = ["config/params.yaml", "config/recommended.yaml", "config/unknown_tilt.yaml"]
    from underact2r_ros.config.files import read_stack

    ctrl = dict(read_stack([str(ROOT / p) for p in stack])["underact2r_controller"])
    plant = {"tilt": math.radians(0.5), "mass_moments": [2.0, 1.05], "gravity_phase": 0.0,
             "initial_positions": list(START)}
    with harness(plant=plant, controller=ctrl) as h:
        r = h.move_to_joints(*GOAL)
        assert r.accepted, r.reason
        o = r.outcome
        assert o["outcome"] == "success", o["reason"]
        assert o["replans"] == 1 and not o["plant_link2_slipped"]
        assert "STOPPING" in [s["name"] for s in o["stages"]]


def test_robust_vetting_through_the_move_service_names_the_arm_that_breaks_a_plan():
    # A seeded pair whose single maneuver succeeds on the belief, and on an arm with c3 5% lower reaches Stage 1b
    # too fast to brake (test_robust_vetting.py's FRAGILE_BRAKE). With one leg allowed, 'require' refuses it naming
    # the arm; 'prefer' accepts it (fragile) and the move runs.
    from underact2r_ros.config.files import read_stack

    start, goal = (1.7815485065785488, -0.0903907374258277), (-0.5084289929635717, 1.7620245428911305)
    stack = [str(ROOT / p) for p in ("config/params.yaml", "config/recommended.yaml", "config/robust.yaml")]
    ctrl = dict(read_stack(stack)["underact2r_controller"])
    ctrl.update(plan_max_legs=1, vet_policy="require")
    with harness(plant={"initial_positions": list(start)}, controller=ctrl) as h:
        r = h.move_to_joints(*goal, wait=False)
        assert not r.accepted and re.search(r"fails on an arm with \S+ [+-]5%: ", r.reason), r.reason
    ctrl.update(vet_policy="prefer")
    with harness(plant={"initial_positions": list(start)}, controller=ctrl) as h:
        r = h.move_to_joints(*goal)
        assert r.accepted, r.reason
        assert r.outcome["outcome"] == "success", r.outcome["reason"]
