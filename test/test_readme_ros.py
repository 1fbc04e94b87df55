"""README's ROS commands, run as written: colcon build, ros2 run of both nodes with the installed
params file, ros2 topic echo --once, ros2 service call; then the arm must reach the goal.

The `ros2` command line comes from ../shared/ros2cli (installed into the venv by .ci/run); the
only substitutions are the environment a ROS install would provide: the setup file, the
workspace path and this test's private ROS_DOMAIN_ID.
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import requires_ros

pytestmark = [requires_ros, pytest.mark.ros]
ROOT = Path(__file__).resolve().parent.parent
VENV = Path(sys.prefix)


def ros2_cli() -> bool:
    ok = (VENV / "bin" / "ros2").exists() and (VENV / "ros2_setup.sh").exists()
    if not ok and os.environ.get("UNDERACT2R_REQUIRE_ROS") == "1":
        raise AssertionError(f"no ros2 command line in {VENV}: run bash ../shared/ros2cli/install.sh {VENV}")
    return ok


def readme_block(marker: str) -> list[str]:
    """The command lines of the bash block that follows <!-- marker --> in README.md."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(rf"<!-- {re.escape(marker)}[^>]*-->\s*```bash\n(.*?)```", text, re.S)
    assert m, f"README.md has no bash block marked <!-- {marker} -->"
    return [line for line in m.group(1).splitlines() if line.strip() and not line.lstrip().startswith("#")]


@pytest.mark.skipif(not ros2_cli(), reason="the ros2 command line is not installed in this venv")
def test_readme_ros_commands_build_run_and_reach_the_goal(tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.context import Context
    from rclpy.node import Node

    from underact2r_ros.ros import convert as rc
    from underact2r_ros.ros.runtime import make_executor

    ws = tmp_path / "ws"
    src = ws / "src" / "underact2r_ros"
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    build = [line for line in readme_block("colcon-build") if line.startswith("colcon build")]
    run = readme_block("ros2-commands")
    domain = os.environ["ROS_DOMAIN_ID"]
    setup = f'. "{VENV}/ros2_setup.sh"'

    def as_here(line: str) -> str:
        return (line.replace("source /opt/ros/jazzy/setup.bash", setup).replace("~/ws", str(ws))
                .replace("ROS_DOMAIN_ID=42", f"ROS_DOMAIN_ID={domain}"))

    script = "\n".join(["set -e", setup, f'cd "{ws}"', *build, *map(as_here, run), "echo README-COMMANDS-DONE", "wait"])
    log = tmp_path / "out.txt"
    with open(log, "w") as out:
        proc = subprocess.Popen(["bash", "-c", script], stdout=out, stderr=subprocess.STDOUT, text=True,
                                cwd=tmp_path, start_new_session=True, env=dict(os.environ))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(domain))
    status = {}
    try:
        node = Node("readme_probe", context=ctx)
        node.create_subscription(DiagnosticStatus, "/underact2r_controller/status",
                                 lambda m: status.update(rc.diagnostic_values(m)), 10)
        ex = make_executor(ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            ex.spin_once(timeout_sec=0.1)
            if status.get("phase") in ("DONE", "FAULT", "CANCELLED", "DROPPED"):
                break
        text = log.read_text()
        assert proc.poll() is None, f"the README commands stopped early:\n{text}"
        assert status.get("phase") == "DONE", f"{status}\n{text}"
        o = json.loads(status["outcome_json"])
        assert o["outcome"] == "success" and abs(o["final_error"]["q1"]) < 1e-2 and abs(o["final_error"]["q2"]) < 1e-2
        assert "README-COMMANDS-DONE" in text
        assert re.search(r"name:\s*\n- joint1\n- joint2", text), text  # ros2 topic echo --once /joint_states
        assert "nav_msgs.srv.GetPlan_Response" in text and "poses=[" in text  # the service call's answer
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        subprocess.run(["bash", "-c", f"{setup} && ROS_DOMAIN_ID={domain} ros2 daemon stop"], capture_output=True,
                       timeout=30)
