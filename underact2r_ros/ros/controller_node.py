"""controller: the two-stage controller as a ROS 2 node (node name ``underact2r_controller``).

Subscribes joint_states; publishes one effort_controller/commands per state
(zero when idle); services move_to_point, move_to_joints (nav_msgs/GetPlan),
~/cancel and ~/identify (std_srvs/Trigger; identify excites the arm, fits its parameters and
reports in ~/status); publishes ~/status and /diagnostics. Names are
relative: ``-r __ns:=/arm1`` moves them all.

A goal is vetted (rolled out against the model) in a worker process while the
service callback awaits it, so the loop keeps answering states at rate.
"""

from __future__ import annotations

import sys
from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from nav_msgs.srv import GetPlan
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from underact2r_ros.config.nodes import controller_config
from underact2r_ros.config.table import CONTROLLER_NODE, CONTROLLER_SPECS, PLANT_SPECS
from underact2r_ros.errors import GoalRefused
from underact2r_ros.node_logic.status import BUSY
from underact2r_ros.node_logic.supervisor import MoveSupervisor
from underact2r_ros.node_logic.vet_worker import VetWorker
from underact2r_ros.node_logic.vetting import identify_fit, vet
from underact2r_ros.ros import convert as rc
from underact2r_ros.ros.runtime import SafeNode, run_nodes

# Every caller gets an answer: requests queue this deep (rmw's default is 10).
# Requests the services hold while busy: 1,000 calls from one client at once are all answered (tested).
SERVICE_QUEUE = 2000
# s: the state watchdog while our simulated plant steps in lockstep (it waits for each answer).
LOCKSTEP_STATE_TIMEOUT = 5.0
# s: a goal that comes before the arm's first joint state waits this long for it (at least; state_timeout if
# longer). At start-up the services are up before discovery has matched the state topic: seen in CI, a README
# goal sent right after `ros2 topic echo --once /joint_states` had returned was refused "no joint state".
FIRST_STATE_WAIT = 2.0


class ControllerNode(SafeNode):
    stop_order = 0
    def __init__(self, params_files: tuple[str, ...] = (), **kwargs) -> None:
        super().__init__(CONTROLLER_NODE, **kwargs)
        self._values = rc.declare_specs(self, CONTROLLER_SPECS, also_known=[s.name for s in PLANT_SPECS])
        self.cfg = controller_config(self._values)
        self.sup = MoveSupervisor(self.cfg, log=self._log)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._after_set)
        self._worker = VetWorker()
        self._worker.start()

        services = QoSProfile(depth=SERVICE_QUEUE)
        # A service awaiting its vetting is "executing" until it answers: in the node's default
        # (mutually exclusive) group it would hold back the joint-state loop, and a cancel.
        calls = ReentrantCallbackGroup()
        self._cmd_pub = self.create_publisher(Float64MultiArray, "effort_controller/commands", 10)
        self._status_pub = self.create_publisher(DiagnosticStatus, "~/status", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # The accepted goal's end-effector point, latched, for RViz (config/underact2r.rviz).
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._goal_pub = self.create_publisher(PointStamped, "~/goal", latched)
        # (msg, MessageInfo) callbacks are rclpy's since Iron; its annotation names the one-argument form only.
        self._js_sub = self.create_subscription(JointState, "joint_states", self._on_state, 10)  # type: ignore[arg-type]
        self.create_service(GetPlan, "move_to_point", self._on_move_to_point, qos_profile=services,
                            callback_group=calls)
        self.create_service(GetPlan, "move_to_joints", self._on_move_to_joints, qos_profile=services,
                            callback_group=calls)
        self.create_service(Trigger, "~/cancel", self._on_cancel, qos_profile=services, callback_group=calls)
        self.create_service(Trigger, "~/identify", self._on_identify, qos_profile=services, callback_group=calls)
        self.create_subscription(DiagnosticStatus, "underact2r_plant/status", self._on_plant_status, 10)
        self.create_timer(0.1, self._publish_status)
        self.create_timer(0.05, self._watchdog)
        self.create_timer(1.0, self._count_sources)
        self._epoch: int | None = None
        self._state_waiters: list[Future] = []
        self._shown: tuple | None = None
        # Logged here, not by the process: every setup gets it (and rclpy's first log line, which scans
        # every loaded module for its caller, happens now rather than while a goal is being answered).
        self._log("info", self.startup_line(params_files))

    def startup_line(self, params_files) -> str:
        s = self.cfg.settings
        return (f"controller: {s.strategy()}, expected_rate {self.cfg.expected_rate:g} Hz; params files: "
                f"{', '.join(params_files) or 'none (built-in defaults)'}")

    def _log(self, level: str, text: str) -> None:
        # One call site per severity: rclpy refuses a call site whose severity changes.
        lg = self.get_logger()
        if level == "error":
            lg.error(text)
        elif level == "warning":
            lg.warning(text)
        else:
            lg.info(text)

    # ------------------------------------------------------------ loop
    def _on_state(self, msg: JointState, info) -> None:
        # Two parameters: rclpy then passes the message info (publication sequence number).
        if self._stopped:
            return
        if self._epoch is None:
            self._epoch = msg.header.stamp.sec
        try:
            t, x, effort = rc.state_from_joint_state(msg, self.cfg.joint_names, self._epoch)
        except rc.MissingJoints as exc:
            # Another device's joints on the same topic: not ours to answer.
            self.sup.bad_states += 1
            self.get_logger().warning(f"ignored joint state: {exc}", throttle_duration_sec=5.0)
            return
        except ValueError as exc:
            self.sup.bad_states += 1
            self.sup.fault(f"bad joint state: {exc}")
            self.get_logger().error(f"bad joint state, zero torque: {exc}", throttle_duration_sec=1.0)
            self._cmd_pub.publish(rc.effort_command(0.0, rc.stamp_ns(msg.header.stamp)))
            return
        seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
        try:
            tau = self.sup.on_state(t, x, effort, seq)
        except Exception as exc:  # never die in the loop: zero torque and FAULT
            self.get_logger().error(f"controller error, zero torque: {exc!r}")
            self.sup.fault(f"internal error: {exc!r}")
            tau = 0.0
        self._cmd_pub.publish(rc.effort_command(tau, rc.stamp_ns(msg.header.stamp)))
        job = self.sup.take_fit_job()
        if job is not None:
            self._fit(job)
        again = self.sup.take_replan_job()
        if again is not None:
            self._replan(again)
        self._publish_status(on_change=True)
        self._wake_state_waiters()

    def _wake_state_waiters(self) -> None:
        waiters, self._state_waiters = self._state_waiters, []
        for fut in waiters:
            if not fut.done():
                fut.set_result(None)

    async def _first_state(self) -> None:
        """Until the first joint state, wait for it (FIRST_STATE_WAIT, or state_timeout if longer)."""
        if self.sup.stream.state is not None or self._stopped:
            return
        fut: Future = Future(executor=self.executor)
        self._state_waiters.append(fut)
        timer = self.create_timer(max(FIRST_STATE_WAIT, self.sup.cfg.state_timeout),
                                  lambda: None if fut.done() else fut.set_result(None))
        try:
            await fut
        finally:
            self.destroy_timer(timer)

    def _replan(self, job) -> None:
        """A move's rest planned again in the worker (disturbance_replan); the controller holds at rest meanwhile."""
        try:
            self._worker.submit(vet, job, lambda result: self.sup.complete_replan(job, result))
        except Exception as exc:  # shut down (exiting) or cannot start: the move faults on the refusal
            self.sup.complete_replan(job, GoalRefused(f"planning unavailable: {exc!r}"))

    def _fit(self, job) -> None:
        """The identification fit, in the worker process (off the loop); its result goes to the supervisor."""
        def finished(result) -> None:
            self.sup.complete_identify(job, result)

        try:
            self._worker.submit(identify_fit, job, finished)
        except Exception as exc:  # shut down (exiting) or cannot start
            self.sup.complete_identify(job, RuntimeError(f"fit unavailable: {exc!r}"))

    def _on_plant_status(self, msg: DiagnosticStatus) -> None:
        # Our simulated plant says when it steps in lockstep: it then waits for each answer, so a host stall only
        # slows the run, and every state-age check (the watchdog, a goal's "last state is old", "stopped while
        # vetting") is a liveness check of at least LOCKSTEP_STATE_TIMEOUT. A real arm publishes no such status.
        lockstep = any(kv.key == "step_mode" and kv.value == "lockstep" for kv in msg.values)
        t = self.cfg.state_timeout
        want = replace(self.cfg, state_timeout=max(t, LOCKSTEP_STATE_TIMEOUT)) if lockstep and t > 0.0 else self.cfg
        if want.state_timeout != self.sup.cfg.state_timeout and not self.sup.busy:
            try:
                self.sup.reconfigure(want)
            except RuntimeError:  # a goal came first: the next status tries again
                pass

    def _watchdog(self) -> None:
        if self.sup.check_watchdog() is not None and not self._stopped:
            self._cmd_pub.publish(rc.effort_command(0.0))
            self._publish_status(on_change=True)

    def _count_sources(self) -> None:
        topic = self._js_sub.topic_name
        self.sup.publishers(self.count_publishers(topic), topic)

    # ------------------------------------------------------------ services
    async def _serve(self, response: GetPlan.Response, kind: str, a: float, b: float, tolerance: float = 0.0,
                     frame_id: str = "") -> GetPlan.Response:
        await self._first_state()
        try:
            job = self.sup.begin(kind, a, b, tolerance, frame_id)
        except GoalRefused as exc:
            self._publish_status()
            return rc.refused_plan(response, str(exc))
        self._publish_status()
        result = await self._vet(job)
        try:
            acc = self.sup.complete(job, result)
        except GoalRefused as exc:
            self._publish_status()
            return rc.refused_plan(response, str(exc))
        t0 = acc.t_request + (self._epoch or 0)
        response.plan = rc.plan_path(acc.prediction.trajectory, self.cfg.arm, t0, self.cfg.frame_id,
                                     max_poses=self.cfg.plan_poses)
        self._goal_pub.publish(rc.end_effector_point(round(t0 * 1e9), self.cfg.arm, acc.goal, self.cfg.frame_id))
        self._publish_status()
        return response

    def _vet(self, job) -> Future:
        """Run vet(job) in the worker process; a Future this executor wakes up for."""
        done = Future(executor=self.executor)

        def finished(result) -> None:
            if isinstance(result, Exception) and not isinstance(result, GoalRefused):
                result = GoalRefused(f"vetting failed: {result!r}")  # the caller still gets an answer
            done.set_result(result)
            ex = self.executor
            if ex is not None:
                ex.wake()

        try:
            self._worker.submit(vet, job, finished)
        except Exception as exc:  # shut down (exiting) or cannot start
            done.set_result(GoalRefused(f"vetting unavailable: {exc!r}"))
        return done

    async def _on_move_to_point(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        p = request.goal.pose.position
        return await self._serve(response, "point", p.x, p.y, request.tolerance, request.goal.header.frame_id)

    async def _on_move_to_joints(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        p = request.goal.pose.position
        return await self._serve(response, "joints", p.x, p.y)

    def _on_cancel(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.sup.cancel()
        self.get_logger().info(f"cancel: {response.message}")
        self._publish_status()
        return response

    def _on_identify(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.sup.begin_identify()
        self._publish_status()
        return response

    def _publish_status(self, on_change: bool = False) -> None:
        """~/status and /diagnostics: 10 Hz, and at once when the phase or stage changes."""
        shown = (self.sup.phase, self.sup.ctrl.stage, self.sup.run.move_id, self.sup.desk.refusals)
        if on_change and shown == self._shown:
            return
        self._shown = shown
        status = rc.controller_status(self.get_fully_qualified_name(), self.sup.snapshot())
        self._status_pub.publish(status)
        self._diag_pub.publish(rc.diagnostic_array(self.get_clock().now().nanoseconds, [status]))

    # ------------------------------------------------------------ exit
    def _put_safe_state(self) -> None:
        """End any goal and put zero torque on the command topic, waiting (briefly) until it is delivered."""
        self.sup.fault("controller shutting down")
        self._cmd_pub.publish(rc.effort_command(0.0))
        self._cmd_pub.wait_for_all_acked(Duration(seconds=1.0))
        self._worker.shutdown()

    # ------------------------------------------------------------ parameters
    def _on_set(self, params):
        if self.sup.phase in BUSY:
            return rc.set_result(False, "cannot change parameters during a move or an identification; cancel it first")
        return rc.check_update(self._values, params, controller_config)

    def _after_set(self, params) -> None:
        self._values = rc.merged_values(self._values, params)
        self.cfg = controller_config(self._values)
        self.sup.reconfigure(self.cfg)


def main(args=None) -> None:
    sys.exit(run_nodes([ControllerNode], (CONTROLLER_NODE,), "the two-stage controller", args))


if __name__ == "__main__":
    main()
