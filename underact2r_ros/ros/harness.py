"""Launch-free test harness: plant, controller and a client in one process.

    from underact2r_ros.ros.harness import Harness

    with Harness(controller={"law": "bhat_bernstein"}) as h:      # lockstep by default
        result = h.move_to_joints(3.14159, 0.5236)
        assert result.accepted and result.outcome["outcome"] == "success"
        print(result.outcome["final_error"], len(result.plan.poses), h.last_state())

Each harness has its own rclpy Context on a ROS_DOMAIN_ID (the exported one, or
a private one derived from the process id), with discovery kept on localhost,
and spins one executor in a background thread (ros_runtime.make_executor says
why one thread). ``namespace`` puts the arm under a namespace, so several
harnesses can share one graph. ``result.outcome`` has the same fields as the
offline ``simulate --json`` document.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from underact2r_ros.ros import convert as rc
from underact2r_ros.ros.bag_recorder import BagRecorder
from underact2r_ros.ros.controller_node import ControllerNode
from underact2r_ros.ros.plant_node import PlantNode
from underact2r_ros.ros.runtime import make_executor, spin_until

CLIENT_DEPTH = 1000  # a service client's queue: answers of a burst of calls wait here
LOST_ANSWER_S = 3.0  # s after ~/status shows a move request served without its answer: the answer was lost


@dataclass
class MoveResult:
    """What a move request did. accepted: the plan was non-empty; reason: why not;
    plan: the predicted end-effector path; outcome: the offline-JSON fields (None if refused)."""

    accepted: bool
    reason: str = ""
    plan: Path = field(default_factory=Path)
    outcome: dict[str, Any] | None = None


def default_domain_id() -> int:
    """A private domain per process (10..99), so parallel runs do not meet."""
    return 10 + os.getpid() % 90


def answer(client, request, timeout: float, instead: Callable[[], Any] = lambda: None) -> Any:
    """The service's answer to request, waited for up to timeout s; or what `instead` returns first (not None)."""
    future = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done():
        got = instead()
        if got is not None:
            return got
        if time.monotonic() > deadline:
            raise TimeoutError(f"service {client.srv_name} did not answer within {timeout} s")
        time.sleep(0.002)
    return future.result()


def call_move(client, request, status: Callable[[], dict[str, str]], before: dict[str, str],
              timeout: float = 120.0) -> tuple[Any, bool]:
    """(answer, accepted). Fast DDS can lose a client's answer (the server answers before its response writer
    has matched the client's reader); the request was still served, and ~/status says how. An answer that has
    not come LOST_ANSWER_S after ~/status shows the request served (a refusal counted, or a new move) is taken
    from ~/status: the refusal's reason, or accepted with the plan unknown (an empty path)."""
    n0, m0 = int(before.get("refusals", "0")), int(before.get("move_id", "0"))
    served_at: list[float] = []

    def from_status() -> tuple[Any, bool] | None:
        st = status()
        refused, started = int(st.get("refusals", "0")) > n0, int(st.get("move_id", "0")) > m0
        if not served_at and (refused or started):
            served_at.append(time.monotonic())
        if not served_at or time.monotonic() - served_at[0] <= LOST_ANSWER_S:
            return None
        resp = GetPlan.Response()
        return (rc.refused_plan(resp, st.get("refusal", "")), False) if refused else (resp, True)

    got = answer(client, request, timeout, from_status)
    return got if isinstance(got, tuple) else (got, bool(got.plan.poses))


class Harness:
    """Context manager running PlantNode, ControllerNode and a client node.

    Args:
        params_file: ROS params YAML (default: built-in defaults = the paper's values).
        plant, controller: parameter overrides, name -> value (they win over the file).
        step_mode: "lockstep" (deterministic, as fast as possible; the controller then treats its state watchdog
            as a liveness check, at least 5 s) or "realtime".
        domain_id: ROS_DOMAIN_ID to use (default: the exported ROS_DOMAIN_ID, else one derived
            from the process id). The environment is restored on exit.
        record: keep every joint state seen, as (t, q1, q2, dq1, dq2, effort1).
        namespace: e.g. "/arm1": both nodes and every name of theirs go under it.
        bag: write the arm's topics (joint states, commands, status, markers, robot_description) as they
            crossed DDS to this rosbag2 folder (MCAP) on exit, as ``ros2 bag record`` would; needs rosbags.
    """

    def __init__(
        self,
        params_file: str | None = None,
        plant: dict[str, Any] | None = None,
        controller: dict[str, Any] | None = None,
        step_mode: str = "lockstep",
        domain_id: int | None = None,
        record: bool = True,
        namespace: str = "",
        bag: str | None = None,
    ) -> None:
        self.params_file = params_file
        self.bag = bag
        self._recorder: BagRecorder | None = None
        self.plant_overrides = dict(plant or {})
        self.plant_overrides.setdefault("step_mode", step_mode)
        self.controller_overrides = dict(controller or {})
        if domain_id is None:
            env = os.environ.get("ROS_DOMAIN_ID", "")
            domain_id = int(env) if env.isdigit() else default_domain_id()
        self.domain_id = domain_id
        self.namespace = namespace.rstrip("/")
        self.record = record
        self.states: list[tuple[float, float, float, float, float, float]] = []
        self._lock = threading.Lock()
        self._status: dict[str, str] = {}
        self._plant_status: dict[str, str] = {}
        self._status_event = threading.Condition(self._lock)
        self.context: Context | None = None

    # ------------------------------------------------------------ lifecycle
    def name(self, relative: str) -> str:
        """The absolute name of one of the arm's topics or services ("joint_states" → "/arm1/joint_states")."""
        return f"{self.namespace}/{relative}"

    def __enter__(self) -> Harness:
        self._saved_env = {k: os.environ.get(k) for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")}
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = str(self.domain_id)
        self.context = Context()
        args = ["--ros-args", "--params-file", self.params_file] if self.params_file else None
        rclpy.init(args=args, context=self.context, domain_id=self.domain_id)
        ns = self.namespace or None
        files = (self.params_file,) if self.params_file else ()
        try:
            self.plant = PlantNode(files, context=self.context, namespace=ns,
                                   parameter_overrides=_overrides(self.plant_overrides))
            self.controller = ControllerNode(files, context=self.context, namespace=ns,
                                             parameter_overrides=_overrides(self.controller_overrides))
            self.client = Node("underact2r_harness", context=self.context, namespace=ns)
        except BaseException:
            rclpy.try_shutdown(context=self.context)
            self._restore_env()
            raise
        c, n = self.client, self.name
        self._recorder = BagRecorder(c, self.namespace) if self.bag else None
        c.create_subscription(JointState, n("joint_states"), self._on_state, 50)
        c.create_subscription(DiagnosticStatus, n("underact2r_controller/status"), self._on_status, 50)
        c.create_subscription(DiagnosticStatus, n("underact2r_plant/status"), self._on_plant_status, 10)
        # One client per service for the harness's life, deep enough for bursts: a client made just before
        # its call can miss the answer (Fast DDS matches the server's response writer to a new client's reader
        # after the graph shows the service), and the default depth of 10 drops answers of a burst.
        burst = QoSProfile(depth=CLIENT_DEPTH)
        self._cli_point = c.create_client(GetPlan, n("move_to_point"), qos_profile=burst)
        self._cli_joints = c.create_client(GetPlan, n("move_to_joints"), qos_profile=burst)
        self._cli_cancel = c.create_client(Trigger, n("underact2r_controller/cancel"), qos_profile=burst)
        self._cli_reset = c.create_client(Trigger, n("underact2r_plant/reset"), qos_profile=burst)
        self._cli_identify = c.create_client(Trigger, n("underact2r_controller/identify"), qos_profile=burst)
        self.executor = make_executor(self.context)
        for node in (self.plant, self.controller, self.client):
            self.executor.add_node(node)
        self._stop_spin = threading.Event()
        self._thread = threading.Thread(target=spin_until, args=(self.executor, self._stop_spin), daemon=True,
                                        kwargs={"timeout_sec": 0.05, "context": self.context})
        self._thread.start()
        try:
            for cli in (self._cli_point, self._cli_joints, self._cli_cancel, self._cli_reset, self._cli_identify):
                if not cli.wait_for_service(timeout_sec=10.0):
                    raise TimeoutError(f"service {cli.srv_name} did not appear")
            self.wait_for(lambda: self._status.get("has_state") == "true", 10.0, "the first joint state")
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self.context is None:
            return
        # Stop spinning before anything it waits on is destroyed, and join before the executor's shutdown
        # (runtime.spin_until says why).
        self._stop_spin.set()
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=5.0)
        if self._recorder is not None and self.bag:
            self._recorder.write(self.bag)
        for n in (self.client, self.controller, self.plant):
            n.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.context = None
        self._restore_env()

    def _restore_env(self) -> None:
        for k, v in self._saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

    # ------------------------------------------------------------ callbacks
    def _on_state(self, msg: JointState) -> None:
        if self.record and len(msg.position) >= 2:
            t = rc.from_stamp(msg.header.stamp)
            v = msg.velocity[:2] if len(msg.velocity) >= 2 else (math.nan, math.nan)  # a sensor without velocity
            row = (t, float(msg.position[0]), float(msg.position[1]), float(v[0]), float(v[1]),
                   float(msg.effort[0]) if msg.effort else 0.0)
            with self._lock:
                self.states.append(row)

    def _on_status(self, msg: DiagnosticStatus) -> None:
        with self._lock:
            self._status = rc.diagnostic_values(msg)
            self._status["_message"] = msg.message
            self._status_event.notify_all()

    def _on_plant_status(self, msg: DiagnosticStatus) -> None:
        with self._lock:
            self._plant_status = rc.diagnostic_values(msg)
            self._plant_status["_message"] = msg.message

    # ------------------------------------------------------------ helpers
    def wait_for(self, pred, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        with self._lock:
            while not pred():
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
                self._status_event.wait(min(left, 0.05))

    def wait_for_stage(self, stages, timeout: float = 60.0) -> dict[str, str]:
        """Block until the controller's ~/status reports one of `stages` (names like "DONE", "FAULT");
        return that status."""
        wanted = {stages} if isinstance(stages, str) else set(stages)
        self.wait_for(lambda: self._status.get("stage") in wanted, timeout, f"stage in {sorted(wanted)}")
        return self.status()

    def status(self) -> dict[str, str]:
        """The latest controller ~/status values (plus '_message')."""
        with self._lock:
            return dict(self._status)

    def plant_status(self) -> dict[str, str]:
        with self._lock:
            return dict(self._plant_status)

    def last_state(self) -> tuple[float, float, float, float, float, float] | None:
        with self._lock:
            return self.states[-1] if self.states else None

    # ------------------------------------------------------------ API
    def move_to_joints(self, q1: float, q2: float, timeout: float = 120.0, wait: bool = True) -> MoveResult:
        """Ask for joint goal (q1, q2) rad; with wait, return when the move has ended."""
        return self._move(self._cli_joints, q1, q2, 0.0, timeout, wait)

    def move_to_point(self, x: float, y: float, tolerance: float = 0.0, timeout: float = 120.0,
                      wait: bool = True, frame_id: str = "base_link") -> MoveResult:
        """Ask for end-effector point (x, y) m in frame_id; tolerance m (0: the controller's goal_tolerance)."""
        return self._move(self._cli_point, x, y, tolerance, timeout, wait, frame_id)

    def _move(self, client, a: float, b: float, tolerance: float, timeout: float, wait: bool,
              frame_id: str = "base_link") -> MoveResult:
        before = self.status()
        req = GetPlan.Request()
        req.goal = PoseStamped()
        req.goal.header.frame_id = frame_id
        req.goal.pose.position.x, req.goal.pose.position.y = float(a), float(b)
        req.tolerance = float(tolerance)
        resp, accepted = call_move(client, req, self.status, before)
        if not accepted:
            # The reason is in the answer itself (the empty path's frame_id).
            return MoveResult(False, rc.refusal_of(resp.plan) or "", resp.plan)
        result = MoveResult(True, "", resp.plan)
        if wait:
            mid = int(before.get("move_id", "0")) + 1
            self.wait_for(
                lambda: int(self._status.get("move_id", "0")) >= mid and "outcome_json" in self._status
                and self._status.get("stage") in ("DONE", "FAULT", "CANCELLED"),
                timeout, "the move to end")
            result.outcome = json.loads(self.status()["outcome_json"])
        return result

    def cancel(self) -> Trigger.Response:
        return answer(self._cli_cancel, Trigger.Request(), 30.0)

    def identify(self, timeout: float = 300.0, wait: bool = True) -> tuple[Trigger.Response, dict[str, str]]:
        """Call ~/identify; with wait, return once it has ended (DONE, FAULT or CANCELLED) with the status."""
        resp = answer(self._cli_identify, Trigger.Request(), 30.0)
        if resp.success and wait:
            self.wait_for(lambda: self._status.get("phase") == "IDENTIFYING", 10.0, "the excitation to start")
            self.wait_for(lambda: self._status.get("phase") in ("DONE", "FAULT", "CANCELLED"), timeout,
                          "the identification to end")
        return resp, self.status()

    def reset(self, timeout: float = 10.0) -> Trigger.Response:
        """Reset the plant; returns once a joint state showing the reset (at rest at the initial
        positions, stamped after the request) has arrived."""
        q0 = tuple(self.plant.cfg.initial_positions)
        with self._lock:
            n0 = len(self.states)
        resp = answer(self._cli_reset, Trigger.Request(), 30.0)
        if resp.success:
            def arrived():
                rows = self.states[n0:]
                return any(r[1:5] == (*q0, 0.0, 0.0) for r in rows)

            self.wait_for(arrived, timeout, "the reset state")
        return resp


def _overrides(values: dict[str, Any]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]
