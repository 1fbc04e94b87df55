"""Realtime moves beside a CPU hog: plant_sim and controller started as a user starts them (two processes,
realtime stepping, config/params.yaml + config/recommended.yaml), one process burning a core beside them, and
goals sent one after another from a client in this process.

    python benchmarks/bench_realtime.py [--moves 30] [--hogs 1] [-p command_timeout:=0.1 ...]
    python benchmarks/run.py --only realtime          # before/after side by side into RESULTS.md §4f

A move counts as a success when it ends DONE; a refused goal (the planner's verdict, as on an idle machine) is
not a move and is replaced by the next. Prints a markdown table and every fault's reason.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
ROOT = Path(__file__).resolve().parent.parent


MODULES = {"plant_sim": "plant_node", "controller": "controller_node"}


def _start(exe: str, files: list[str], extra: list[str], code: str | None = None) -> subprocess.Popen:
    """The node as a user starts it; with `code`, another checkout's package (a baseline: python -m, PYTHONPATH)."""
    args = ["--ros-args"] + [a for f in files for a in ("--params-file", f)] + [a for e in extra for a in ("-p", e)]
    env = dict(os.environ)
    if code:
        cmd = [sys.executable, "-m", f"underact2r_ros.ros.{MODULES[exe]}"]
        env["PYTHONPATH"] = code
    else:
        cmd = [str(Path(sys.executable).with_name(exe))]
    return subprocess.Popen([*cmd, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def measure(moves: int, hogs: int, params: list[str], seed: int = 7, code: str | None = None
            ) -> tuple[list, list[str]]:
    """Run `moves` realtime moves with `hogs` CPU hogs beside; (table row, fault reasons). code: a checkout
    whose nodes to run instead of this one's."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from nav_msgs.srv import GetPlan
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from underact2r_ros.study.spec import random_pair

    base = Path(code) if code else ROOT  # a baseline checkout runs on its own files (and its defaults)
    files = [str(base / "config" / "params.yaml"), str(base / "config" / "recommended.yaml")]
    hog_procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(hogs)]
    from underact2r_ros.config.table import CONTROLLER_SPECS, PLANT_SPECS

    def own(specs) -> list[str]:  # -p names are checked per node: each gets its own
        names = {sp.name for sp in specs}
        return [e for e in params if e.split(":=")[0] in names]

    plant = _start("plant_sim", files, own(PLANT_SPECS), code)
    ctrl = _start("controller", files, own(CONTROLLER_SPECS), code)
    rclpy.init()
    node = rclpy.create_node("realtime_bench")
    status: dict[str, str] = {}
    lock = threading.Condition()

    def on_status(m) -> None:
        with lock:
            status.clear()
            status.update({kv.key: kv.value for kv in m.values})
            lock.notify_all()

    node.create_subscription(DiagnosticStatus, "/underact2r_controller/status", on_status, 50)
    cli = node.create_client(GetPlan, "/move_to_joints", qos_profile=QoSProfile(depth=100))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    threading.Thread(target=ex.spin, daemon=True).start()
    rng = np.random.default_rng(seed)
    ends: Counter[str] = Counter()
    reasons: list[str] = []
    times = []
    refused = 0
    try:
        assert cli.wait_for_service(timeout_sec=30.0), "no move service"
        with lock:
            lock.wait_for(lambda: status.get("has_state") == "true", 30.0)
        while sum(ends.values()) < moves:
            goal = random_pair(rng)[1]
            req = GetPlan.Request()
            req.goal.pose.position.x, req.goal.pose.position.y = goal
            with lock:
                before = int(status.get("move_id", "0"))
            fut = cli.call_async(req)
            t0 = time.monotonic()
            while not fut.done() and time.monotonic() - t0 < 60.0:
                time.sleep(0.01)
            resp = fut.result() if fut.done() else None
            if resp is None or not resp.plan.poses:
                refused += 1
                continue
            with lock:
                lock.wait_for(lambda b=before: int(status.get("move_id", "0")) > b
                              and status.get("phase") in ("DONE", "FAULT", "CANCELLED", "DROPPED"), 180.0)
                phase, why = status.get("phase", "?"), status.get("end_reason", "")
            ends[phase] += 1
            times.append(time.monotonic() - t0)
            if phase != "DONE":
                reasons.append(f"{phase}: {why}")
            print(f"  {' '.join(params) or 'defaults'}: move {sum(ends.values())}/{moves}: {phase} {why[:100]}",
                  file=sys.stderr, flush=True)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown()
        for p in (ctrl, plant, *hog_procs):
            p.terminate()
        for p in (ctrl, plant, *hog_procs):
            p.wait(20)
    n = sum(ends.values())
    row = [" ".join(params) or "defaults", hogs, n, ends["DONE"], ends["FAULT"], n - ends["DONE"] - ends["FAULT"],
           refused, float(np.median(times)) if times else math.nan]
    return row, reasons


HEAD = ["parameters", "CPU hogs", "moves", "DONE", "FAULT", "other", "refused goals (the planner's)",
        "median wall s per move"]


def run(quick: bool) -> str:
    from common import table

    moves = 2 if quick else 30
    row, reasons = measure(moves, 1, [])
    return (f"{moves} realtime moves, plant_sim and controller as two processes (params.yaml + recommended.yaml, "
            "today's defaults: command_timeout 0.5 s, nice -10, a drive's watchdog zero ridden through for "
            "state_timeout, a late state-watchdog check waiting for the queue), one `while True: pass` beside them "
            "on this 2-core machine; seeded random goals one after another from wherever the arm stopped. A "
            "baseline of another checkout's nodes: `python benchmarks/bench_realtime.py --code DIR`.\n\n"
            + table(HEAD, [row]) + ("\n\nEvery move that did not end DONE:\n\n" + "\n".join(f"- {r}" for r in reasons)
                                    if reasons else ""))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=30)
    ap.add_argument("--hogs", type=int, default=1)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("-p", action="append", default=[], metavar="NAME:=VALUE", help="a parameter for both nodes")
    ap.add_argument("--code", metavar="DIR", help="run the nodes of this checkout (e.g. a git worktree of an older "
                                                  "commit) instead of the installed ones")
    a = ap.parse_args(argv)
    from common import table

    row, reasons = measure(a.moves, a.hogs, a.p, a.seed, a.code)
    if a.code:
        row[0] = f"{row[0]} (code of {a.code})"
    print(table(HEAD, [row]))
    for r in reasons:
        print(f"- {r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
