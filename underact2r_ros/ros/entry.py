"""The console scripts' entry points (``plant_sim``, ``controller``, ``bringup``), kept light on purpose.

Importing rclpy, the messages and numpy takes a second or more on a loaded machine. A Ctrl-C in that time
used to end in a KeyboardInterrupt traceback; here it is one line and exit 0: nothing had started, so
there is no torque to take off the arm. Once the node module is loaded, ``run_nodes`` owns the signals.
"""

from __future__ import annotations

import importlib
import signal
import sys


def _interrupted() -> None:
    print("interrupted during start-up: nothing was started", file=sys.stderr)
    sys.exit(0)


def _run(module: str) -> None:
    # While the modules load, a stop signal is only noted: raised as KeyboardInterrupt in the middle of an import,
    # it can be swallowed by the library being imported, and the node then started and ran with the signal lost
    # (seen in CI: two plant_sim processes still spinning minutes after a Ctrl-C 0.3 s into start-up).
    caught: list[int] = []
    stops = [getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, n)]
    for s in stops:
        signal.signal(s, lambda signum, frame: caught.append(signum))
    main = importlib.import_module(f"underact2r_ros.ros.{module}").main
    if caught:
        _interrupted()

    def stop_now(signum, frame):
        raise KeyboardInterrupt

    # From here until run_nodes owns the signals, only our own code runs: a stop raises and ends start-up here.
    for s in stops:
        signal.signal(s, stop_now)
    try:
        main()
    except KeyboardInterrupt:
        _interrupted()


def plant_sim() -> None:
    _run("plant_node")


def controller() -> None:
    _run("controller_node")


def bringup() -> None:
    _run("bringup")
