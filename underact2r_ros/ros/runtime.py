"""The process around our nodes: argument checks, one executor, signals, a safe exit.

``run_nodes`` is what ``plant_sim``, ``controller`` and ``bringup`` run:

- arguments are checked before ROS starts, with the same validation as
  ``simulate`` (params files, -p names): a problem is one line and exit 2;
  ``--help`` prints usage and exits 0;
- SIGINT, SIGTERM, SIGHUP and SIGQUIT end the spin loop, not the ROS context, so
  each node can still put its safe state on the wire (zero torque) before the
  context goes; any exception does the same; the exit code is 0 on a signal, 1 on
  an error, 2 when rcl itself refuses an argument (one line).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from underact2r_ros.errors import ConfigError, one_line
from underact2r_ros.ros import convert as rc
from underact2r_ros.ros.args import check_ros_args

USAGE = """usage: {prog} [--help] [--ros-args [--params-file FILE]... [-p NAME:=VALUE]... [-r __ns:=/NS] ...]

Starts {what}. Parameters come from ROS params files (repeat --params-file to stack
them, later ones win) and -p overrides; every name and value is checked before the
node starts (exit 2 naming the parameter and its allowed range). The package's
config/params.yaml documents every parameter; see README.md and docs/.
"""


def _ask_priority(nice: int) -> None:
    """Raise (never lower) this process's CPU priority to `nice`: a realtime loop on a shared machine.
    Without the permission, one warning line and the priority it has."""
    try:
        now = os.getpriority(os.PRIO_PROCESS, 0)
        if nice < now:
            os.setpriority(os.PRIO_PROCESS, 0, nice)
    except PermissionError:
        print(f"warning: nice {nice} needs root or CAP_SYS_NICE; running at {now} (set nice: 0 to silence this)",
              file=sys.stderr)
    except (OSError, AttributeError):  # pragma: no cover - not POSIX
        pass


def make_executor(context=None) -> SingleThreadedExecutor:
    """The executor every process of ours spins.

    SingleThreadedExecutor on purpose: rclpy's MultiThreadedExecutor in the
    Jazzy wheels re-yields tasks still queued in its thread pool and spins
    without waiting, starving the workers (ros2/rclpy#1452, fixed by #1547).
    Nothing of ours blocks a callback:
    a goal's vetting runs in a worker process and the service awaits it.
    """
    return SingleThreadedExecutor(context=context)


def spin_until(executor: SingleThreadedExecutor, stop: threading.Event, *, timeout_sec: float,
               context=None) -> None:
    """spin_once until ``stop`` is set (or ``context``, if given, shuts down). The flag is looked at between waits:
    a Python signal handler runs only there, and a spinning thread stopped so and joined before the executor's
    shutdown is never inside the wait that shutdown breaks (ros2/rclpy#968)."""
    while not stop.is_set() and (context is None or context.ok()):
        executor.spin_once(timeout_sec=timeout_sec)


class SafeNode(Node):
    """A node with a safe state to put out before it goes (zero torque): ``safe_stop`` does it once,
    whichever comes first of a signal, an error and the node's destruction."""

    _stopped = False
    # Lower stops first: a controller's zero torque must go out before the plant stops listening.
    stop_order = 1

    def _put_safe_state(self) -> None:  # pragma: no cover - every node of ours overrides it
        raise NotImplementedError

    def safe_stop(self) -> None:
        if not self._stopped:
            self._stopped = True
            self._put_safe_state()

    def destroy_node(self) -> None:
        try:
            self.safe_stop()
        except Exception:  # the context may already be gone; nothing left to tell
            pass
        super().destroy_node()


def safe_stop(nodes: Sequence[Node]) -> None:
    """Every node puts its safe state out (zero torque), in the order given."""
    for n in nodes:
        stop = getattr(n, "safe_stop", None)
        if stop is not None:
            try:
                stop()
            except Exception as exc:  # one node's failure must not keep the others from stopping
                print(f"error: {n.get_name()} could not publish its safe state: {exc!r}", file=sys.stderr)


STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, n))


def run_nodes(factories: Sequence[Callable[..., Node]], node_names: tuple[str, ...], what: str,
              args: list[str] | None = None) -> int:
    """Check the arguments, init ROS, build the nodes (each called with params_files=...), spin until a
    signal or an error, stop safely."""
    argv = list(sys.argv if args is None else args)
    try:
        ros_args, warnings = check_ros_args(argv[1:], node_names)
    except ConfigError as exc:
        print(f"error: invalid parameter {exc}", file=sys.stderr)
        return 2
    if ros_args.help:
        print(USAGE.format(prog=argv[0].rsplit("/", 1)[-1] if argv else "node", what=what))
        return 0
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    rc.ros_environment()
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    # A closed terminal (SIGHUP) or Ctrl-\ (SIGQUIT) ends a node like SIGTERM: safely, zero torque last.
    old = {s: signal.signal(s, on_signal) for s in STOP_SIGNALS}
    nodes: list[Node] = []
    code = 0
    try:
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # rcl's own refusal of an argument or file it parses itself
            print(f"error: ROS refused the arguments: {one_line(str(exc))}", file=sys.stderr)
            return 2
        try:
            nodes = [f(params_files=ros_args.params_files) for f in factories]
        except ConfigError as exc:
            print(f"error: invalid parameter {exc}", file=sys.stderr)
            return 2
        _ask_priority(min(n.cfg.nice for n in nodes))  # type: ignore[attr-defined]
        executor = make_executor()
        for n in nodes:
            executor.add_node(n)
        try:
            spin_until(executor, stop, timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        except Exception:
            import traceback

            traceback.print_exc()
            code = 1
        safe_stop(sorted(nodes, key=lambda n: getattr(n, "stop_order", 1)))
        return code
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
