"""plant_sim: the exact stick–slip arm as a ROS 2 node (node name ``underact2r_plant``).

Publishes joint_states, robot_description (latched), ~/end_effector, ~/markers,
~/status and /diagnostics (and /clock in lockstep); takes
effort_controller/commands (std_msgs/Float64MultiArray, [τ joint 1]); ~/reset.
Names are relative: ``-r __ns:=/arm1`` moves them all.
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from underact2r_ros.config.nodes import plant_config
from underact2r_ros.config.table import CONTROLLER_SPECS, PLANT_NODE, PLANT_SPECS
from underact2r_ros.core.urdf import arm_urdf
from underact2r_ros.errors import ConfigError
from underact2r_ros.node_logic.driver import PlantDriver
from underact2r_ros.ros import convert as rc
from underact2r_ros.ros.runtime import SafeNode, run_nodes

# In lockstep, re-send the latest state after this long (wall s) without its answer, so that a
# controller that joins late (or missed it) gets the loop going. A re-send keeps its stamp.
LOCKSTEP_KICK_S = 0.25
# In realtime, never integrate more than this many publish periods in one timer tick.
MAX_CATCH_UP = 10


class PlantNode(SafeNode):
    def __init__(self, params_files: tuple[str, ...] = (), **kwargs) -> None:
        super().__init__(PLANT_NODE, **kwargs)
        self._values = rc.declare_specs(self, PLANT_SPECS, also_known=[s.name for s in CONTROLLER_SPECS])
        self.cfg = plant_config(self._values)
        if self.cfg.sample_jitter > 0.0:
            raise ConfigError("sample_jitter", "is simulated offline only (simulate, predict, benchmarks); this "
                                               "node's states carry the real timing jitter of its machine: set 0.0")
        lockstep = self.cfg.step_mode == "lockstep"
        # Simulation-time stamps need /clock to mean anything to RViz or rosbag; realtime states
        # are stamped on the ROS clock instead (its value at start + simulation time).
        self.sim_stamps = lockstep or self.cfg.publish_clock
        offset = 0 if self.sim_stamps else self.get_clock().now().nanoseconds
        self.driver = PlantDriver(self.cfg, stamp_offset_ns=offset)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._after_set)

        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._js_pub = self.create_publisher(JointState, "joint_states", 10)
        self._ee_pub = self.create_publisher(PointStamped, "~/end_effector", 10)
        self._marker_pub = self.create_publisher(MarkerArray, "~/markers", 10)
        self._status_pub = self.create_publisher(DiagnosticStatus, "~/status", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if self.sim_stamps else None
        self._urdf_pub = self.create_publisher(String, "robot_description", latched)
        self._urdf_pub.publish(String(data=arm_urdf(self.cfg.arm, self.cfg.joint_names, self.cfg.frame_id,
                                                       physical=self.cfg.physical)))
        self.create_subscription(Float64MultiArray, "effort_controller/commands", self._on_command, 10)
        self.create_service(Trigger, "~/reset", self._on_reset)

        self._last_answer_wall = time.monotonic()
        self._wall0 = time.monotonic()
        self._steps = 0
        self.overruns = 0
        self.published = 0
        self.worst_gap = 0.0
        self._last_pub_wall: float | None = None
        self._last_status: tuple[int, str] | None = None
        if lockstep:
            self.create_timer(0.05, self._kick)
        else:
            self.create_timer(1.0 / self.cfg.publish_rate, self._tick)
        self.create_timer(0.5, lambda: self._publish_status(force=True))
        self.create_timer(0.1, self._publish_markers)
        self._publish_state()
        # Logged here, not by the process: every setup gets it (and rclpy's first log line, which scans
        # every loaded module for its caller, happens now rather than in the middle of a move).
        self.get_logger().info(self.startup_line(params_files))

    def startup_line(self, params_files) -> str:
        stamps = "simulation time, /clock published" if self.sim_stamps else "ROS clock (no /clock)"
        return (f"plant_sim: step_mode {self.cfg.step_mode}, physics {self.cfg.physics_rate:g} Hz, "
                f"states {self.cfg.publish_rate:g} Hz stamped on {stamps}; params files: "
                f"{', '.join(params_files) or 'none (built-in defaults)'}")

    # ------------------------------------------------------------ loop
    def _on_command(self, msg: Float64MultiArray) -> None:
        if self._stopped:
            return
        reason, advance = self.driver.on_command(list(msg.data), rc.command_answers(msg))
        if reason:
            self.get_logger().warning(f"refused command: {reason}; zero torque", throttle_duration_sec=1.0)
            self._publish_status()
        if advance:
            self._last_answer_wall = time.monotonic()
            self.driver.advance(self.cfg.physics_per_publish)
            self._publish_state()

    def _kick(self) -> None:
        if time.monotonic() - self._last_answer_wall > LOCKSTEP_KICK_S:
            self._last_answer_wall = time.monotonic()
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
        x = d.plant.x
        ns = d.published()
        self._js_pub.publish(rc.joint_state(ns, d.measured(), d.applied, cfg.joint_names, cfg.frame_id))
        self._ee_pub.publish(rc.end_effector_point(ns, cfg.arm, x, cfg.frame_id))
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=rc.stamp_from_ns(ns)))
        now = time.monotonic()
        if self._last_pub_wall is not None:
            self.worst_gap = max(self.worst_gap, now - self._last_pub_wall)
        self._last_pub_wall = now
        self.published += 1
        self._publish_status()

    def _publish_markers(self) -> None:
        d = self.driver
        self._marker_pub.publish(rc.arm_markers(d.stamp_ns(), self.cfg.arm, d.plant.x, d.arm.stuck[1],
                                                self.cfg.frame_id))

    def _publish_status(self, force: bool = False) -> None:
        """~/status and /diagnostics: on a timer, and at once when level or message change."""
        d = self.driver
        c = d.counters
        wd = d.watchdog_active()
        level = 1 if (wd or c.rejected) else 0
        msg = "zero torque: no command within command_timeout" if wd else "running"
        if c.last_rejection:
            msg += f"; last refused command: {c.last_rejection}"
        if not force and (level, msg) == self._last_status:
            return
        self._last_status = (level, msg)
        values = {
            "sim_time": repr(d.t),
            "step_mode": self.cfg.step_mode,
            "applied_torque": repr(d.applied),
            "rejected_commands": str(c.rejected),
            "clamped_commands": str(c.clamped),
            "stale_commands": str(c.stale),
            "watchdog_trips": str(c.watchdog_trips),
            "watchdog_active": str(wd).lower(),
            "overruns": str(self.overruns),
            "published": str(self.published),
            "worst_gap_s": repr(self.worst_gap),
        }
        status = rc.diagnostic(self.get_fully_qualified_name(), level, msg, values)
        self._status_pub.publish(status)
        self._diag_pub.publish(rc.diagnostic_array(d.stamp_ns(), [status]))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        # In lockstep the reset state replaces the one awaiting its answer: one period at rest (zero
        # torque, both joints stuck: exactly still) gives it a stamp of its own, and the answer to
        # the old state is then stale. One state stays in flight. In realtime the next tick shows it.
        self.driver.reset()
        if self.driver.lockstep:
            self.driver.advance(self.cfg.physics_per_publish)
            self._publish_state()
        q = self.cfg.initial_positions
        response.success = True
        response.message = f"arm at rest at initial_positions ({q[0]:.6g}, {q[1]:.6g}) rad"
        self.get_logger().info(f"reset: {response.message}")
        return response

    # ------------------------------------------------------------ exit
    def _put_safe_state(self) -> None:
        """Zero torque and a last state that shows it."""
        self.driver.stop()
        self._publish_state()

    # ------------------------------------------------------------ parameters
    def _on_set(self, params):
        return rc.check_update(self._values, params, plant_config)

    def _after_set(self, params) -> None:
        self._values = rc.merged_values(self._values, params)
        self.cfg = plant_config(self._values)
        self.driver.reconfigure(self.cfg)


def main(args=None) -> None:
    sys.exit(run_nodes([PlantNode], (PLANT_NODE,), "the simulated arm (plant_sim)", args))


if __name__ == "__main__":
    main()
