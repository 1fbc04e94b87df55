"""Start-up of the plant node: wall time from launching `plant_sim` to its first /joint_states message.

    python benchmarks/bench_startup.py [--runs 5] [--exe PATH]

A subscriber in this process waits for the message (ROS on localhost, a private domain), the node is
started as a user starts it and stopped with SIGINT after each run. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--cmd", nargs="+", help="the command that starts the node (default: the installed plant_sim)")
    a = p.parse_args(argv)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("startup_probe")
    got = threading.Event()
    node.create_subscription(JointState, "/joint_states", lambda _m: got.set(), 10)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    cmd = a.cmd or [shutil.which("plant_sim", path=os.path.dirname(sys.executable)) or "plant_sim"]
    times = []
    for _ in range(a.runs):
        got.clear()
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        ok = got.wait(30.0)
        times.append(time.perf_counter() - t0 if ok else float("nan"))
        proc.send_signal(signal.SIGINT)
        proc.wait(10)
        time.sleep(0.5)
    ex.shutdown()
    spinner.join(5.0)
    node.destroy_node()
    rclpy.shutdown()
    print("| measure | min | median | max |\n|---|---|---|---|")
    print(f"| plant_sim start to first joint state, s ({a.runs} runs) | {min(times):.2f} | "
          f"{statistics.median(times):.2f} | {max(times):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
