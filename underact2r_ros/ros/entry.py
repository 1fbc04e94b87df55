"""The console scripts' entry points (``plant_sim``, ``controller``, ``bringup``), kept light on purpose.

Importing rclpy, the messages and numpy takes a second or more on a loaded machine. A Ctrl-C in that time
used to end in a KeyboardInterrupt traceback; here it is one line and exit 0: nothing had started, so
there is no torque to take off the arm. Once the node module is loaded, ``run_nodes`` owns the signals.
"""

from __future__ import annotations

import importlib
import sys


def _run(module: str) -> None:
    try:
        main = importlib.import_module(f"underact2r_ros.ros.{module}").main
        main()
    except KeyboardInterrupt:
        print("interrupted during start-up: nothing was started", file=sys.stderr)
        sys.exit(0)


def plant_sim() -> None:
    _run("plant_node")


def controller() -> None:
    _run("controller_node")


def bringup() -> None:
    _run("bringup")
