"""controller: the two-stage controller as a ROS 2 node (node name ``underact2r_controller``).

Subscribes /joint_states; publishes one /effort_controller/commands per state
(zero when idle); services /move_to_point, /move_to_joints (nav_msgs/GetPlan),
~/cancel (std_srvs/Trigger); publishes ~/status (diagnostic_msgs/DiagnosticStatus).
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.srv import GetPlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from . import ros_convert as rc
from .params import CONTROLLER_NODE, CONTROLLER_SPECS, controller_config
from .predict import GoalRefused
from .supervisor import MoveSupervisor


class ControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(CONTROLLER_NODE, **kwargs)
        self._values = rc.declare_specs(self, CONTROLLER_SPECS)
        self.cfg = controller_config(self._values)
        self.sup = MoveSupervisor(self.cfg)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._after_set)

        # The loop, the services and the timers each get a group, so a goal's
        # rollout never holds up the joint-state loop (MultiThreadedExecutor).
        loop, services, timers = (MutuallyExclusiveCallbackGroup() for _ in range(3))
        self._cmd_pub = self.create_publisher(Float64MultiArray, "/effort_controller/commands", 10)
        self._status_pub = self.create_publisher(DiagnosticStatus, "~/status", 10)
        self.create_subscription(JointState, "/joint_states", self._on_state, 10, callback_group=loop)
        self.create_service(GetPlan, "/move_to_point", self._on_move_to_point, callback_group=services)
        self.create_service(GetPlan, "/move_to_joints", self._on_move_to_joints, callback_group=services)
        self.create_service(Trigger, "~/cancel", self._on_cancel, callback_group=services)
        self.create_timer(0.1, self._publish_status, callback_group=timers)
        self.create_timer(0.05, self._watchdog, callback_group=timers)
        self._stage = self.sup.stage

    # ------------------------------------------------------------ loop
    def _on_state(self, msg: JointState) -> None:
        try:
            t, x = rc.state_from_joint_state(msg, self.cfg.joint_names)
        except ValueError as exc:
            self.sup.bad_states += 1
            self.get_logger().warning(f"ignored joint state: {exc}", throttle_duration_sec=1.0)
            return
        try:
            tau = self.sup.on_state(t, x)
        except Exception as exc:  # never die in the loop: zero torque and FAULT
            self.get_logger().error(f"controller error, zero torque: {exc!r}")
            self.sup.fault(f"internal error: {exc!r}")
            tau = 0.0
        self._cmd_pub.publish(rc.effort_command(tau))
        if self.sup.stage is not self._stage:
            self._stage = self.sup.stage
            self._publish_status()

    def _watchdog(self) -> None:
        reason = self.sup.check_watchdog()
        if reason is not None:
            self._cmd_pub.publish(rc.effort_command(0.0))
            if self.sup.stage is not self._stage:
                self._stage = self.sup.stage
                self.get_logger().error(reason)
                self._publish_status()

    # ------------------------------------------------------------ services
    def _answer(self, request, response, accept) -> GetPlan.Response:
        try:
            acc = accept()
        except GoalRefused as exc:
            self.get_logger().warning(f"goal refused: {exc}")
            self._publish_status()
            return response  # an empty plan means refused
        response.plan = rc.plan_path(acc.prediction.trajectory, self.cfg.arm, acc.t_request, self.cfg.frame_id)
        o = acc.prediction.outcome
        self.get_logger().info(
            f"move {acc.move_id} accepted: goal ({acc.goal[0]:.4f}, {acc.goal[1]:.4f}) rad, "
            f"predicted {o.maneuver_time:.2f} s, stage-2 case {o.stage2_case}")
        self._publish_status()
        return response

    def _on_move_to_point(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        p = request.goal.pose.position
        return self._answer(request, response, lambda: self.sup.request_point(p.x, p.y, request.tolerance))

    def _on_move_to_joints(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        p = request.goal.pose.position
        return self._answer(request, response, lambda: self.sup.request_joints(p.x, p.y))

    def _on_cancel(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.sup.cancel()
        self._cmd_pub.publish(rc.effort_command(0.0))
        self._publish_status()
        return response

    def _publish_status(self) -> None:
        level, message, values = self.sup.status()
        self._status_pub.publish(rc.diagnostic(CONTROLLER_NODE, level, message, values))

    # ------------------------------------------------------------ parameters
    def _on_set(self, params):
        if self.sup.busy:
            return rc.set_result(False, "cannot change parameters during a move; cancel it first")
        return rc.check_update(self._values, params, controller_config)

    def _after_set(self, params) -> None:
        self._values = rc.merged_values(self._values, params)
        self.cfg = controller_config(self._values)
        self.sup.reconfigure(self.cfg)


def main(args=None) -> None:
    from .plant_node import run_nodes

    sys.exit(run_nodes([ControllerNode], args))


if __name__ == "__main__":
    main()
