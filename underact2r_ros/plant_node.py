"""plant_sim: the exact stick–slip arm as a ROS 2 node (node name ``underact2r_plant``).

Publishes /joint_states, ~/end_effector, ~/status (and /clock if asked); takes
/effort_controller/commands (std_msgs/Float64MultiArray, [τ joint 1]); ~/reset.
"""

from __future__ import annotations

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from . import ros_convert as rc
from .driver import PlantDriver
from .model import ConfigError
from .params import PLANT_NODE, PLANT_SPECS, plant_config

# In lockstep, re-publish the state after this long (wall s) without a command, so that a
# controller that joins late (or missed the first state) gets the loop going.
LOCKSTEP_KICK_S = 0.25
# In realtime, never integrate more than this many publish periods in one timer tick.
MAX_CATCH_UP = 10


class PlantNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(PLANT_NODE, **kwargs)
        self._values = rc.declare_specs(self, PLANT_SPECS)
        self.cfg = plant_config(self._values)
        self.driver = PlantDriver(self.cfg)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._after_set)

        self._js_pub = self.create_publisher(JointState, "/joint_states", 10)
        self._ee_pub = self.create_publisher(PointStamped, "~/end_effector", 10)
        self._status_pub = self.create_publisher(DiagnosticStatus, "~/status", 10)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if self.cfg.publish_clock else None
        self.create_subscription(Float64MultiArray, "/effort_controller/commands", self._on_command, 10)
        self.create_service(Trigger, "~/reset", self._on_reset)

        self._last_cmd_wall = None
        self._wall0 = time.monotonic()
        self._steps = 0
        self.overruns = 0
        self.published = 0
        self.worst_gap = 0.0
        self._last_pub_wall = None
        if self.cfg.step_mode == "lockstep":
            self.create_timer(0.05, self._kick)
        else:
            self.create_timer(1.0 / self.cfg.publish_rate, self._tick)
        self.create_timer(0.5, self._publish_status)
        self._publish_state()

    # ------------------------------------------------------------ loop
    def _on_command(self, msg: Float64MultiArray) -> None:
        reason = self.driver.command(list(msg.data))
        if reason:
            self.get_logger().warning(f"refused command: {reason}; zero torque", throttle_duration_sec=1.0)
            self._publish_status()
        self._last_cmd_wall = time.monotonic()
        if self.cfg.step_mode == "lockstep":
            self.driver.advance(self.cfg.physics_per_publish)
            self._publish_state()

    def _kick(self) -> None:
        if self._last_cmd_wall is None or time.monotonic() - self._last_cmd_wall > LOCKSTEP_KICK_S:
            self._publish_state()

    def _tick(self) -> None:
        due = int((time.monotonic() - self._wall0) * self.cfg.physics_rate) - self._steps
        limit = MAX_CATCH_UP * self.cfg.physics_per_publish
        if due > limit:
            # Fell behind the wall clock: drop the backlog rather than spiral.
            self.overruns += 1
            self._steps += due - limit
            due = limit
        if due > 0:
            self.driver.advance(due)
            self._steps += due
            self._publish_state()

    def _publish_state(self) -> None:
        d, cfg = self.driver, self.cfg
        t, x = d.t, d.plant.x
        self._js_pub.publish(rc.joint_state(t, x, d.applied, cfg.joint_names, cfg.frame_id))
        self._ee_pub.publish(rc.end_effector_point(t, cfg.arm, x, cfg.frame_id))
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=rc.to_stamp(t)))
        now = time.monotonic()
        if self._last_pub_wall is not None:
            self.worst_gap = max(self.worst_gap, now - self._last_pub_wall)
        self._last_pub_wall = now
        self.published += 1

    def _publish_status(self) -> None:
        d = self.driver
        c = d.counters
        wd = d.watchdog_active()
        level = 1 if (wd or c.rejected) else 0
        msg = "zero torque: no command within command_timeout" if wd else "running"
        if c.last_rejection:
            msg += f"; last refused command: {c.last_rejection}"
        values = {
            "sim_time": repr(d.t),
            "step_mode": self.cfg.step_mode,
            "applied_torque": repr(d.applied),
            "rejected_commands": str(c.rejected),
            "clamped_commands": str(c.clamped),
            "watchdog_trips": str(c.watchdog_trips),
            "watchdog_active": str(wd).lower(),
            "overruns": str(self.overruns),
            "published": str(self.published),
            "worst_gap_s": repr(self.worst_gap),
        }
        self._status_pub.publish(rc.diagnostic(PLANT_NODE, level, msg, values))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.driver.reset()
        q = self.cfg.initial_positions
        response.success = True
        response.message = f"arm at rest at initial_positions ({q[0]:.6g}, {q[1]:.6g}) rad"
        self._publish_state()
        return response

    # ------------------------------------------------------------ parameters
    def _on_set(self, params):
        return rc.check_update(self._values, params, plant_config)

    def _after_set(self, params) -> None:
        self._values = rc.merged_values(self._values, params)
        self.cfg = plant_config(self._values)
        self.driver.reconfigure(self.cfg)


def make_executor(context=None):
    """The executor every process of ours spins.

    SingleThreadedExecutor on purpose: rclpy's MultiThreadedExecutor in the
    Jazzy wheels re-yields tasks still queued in its thread pool and spins
    without waiting, starving the workers (ros2/rclpy#1452, fixed by #1547).
    Measured here with plant and controller in one process, lockstep: 2271
    round trips/s single-threaded, 1.6 to 6 with MultiThreadedExecutor. No
    callback of ours waits on another, and a goal's rollout takes tens of ms,
    so one thread suffices; the controller's callback groups still keep the
    loop apart from the services for users who spin a MultiThreadedExecutor.
    """
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def run_nodes(factories, args=None) -> int:
    """Init ROS, build nodes (a bad parameter stops with one line), spin, shut down."""
    rc.ros_environment()
    rclpy.init(args=args)
    nodes = []
    try:
        try:
            nodes = [f() for f in factories]
        except ConfigError as exc:
            print(f"error: invalid parameter {exc}", file=sys.stderr)
            return 2
        from rclpy.executors import ExternalShutdownException

        executor = make_executor()
        for n in nodes:
            executor.add_node(n)
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        return 0
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()


def main(args=None) -> None:
    sys.exit(run_nodes([PlantNode], args))


if __name__ == "__main__":
    main()
