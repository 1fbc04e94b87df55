"""Run every benchmark and write benchmarks/RESULTS.md (and the PNGs beside it).

    python benchmarks/run.py            # full: about an hour on 2 cores
    python benchmarks/run.py --quick    # short version: about 2 minutes, fewer goals and repeats

Each section prints markdown tables; the full run also writes RESULTS.md. Needs the `bench` extra
(matplotlib, mujoco) and, for the ROS rows, the `ros` extra.
"""

from __future__ import annotations

import math
import sys
import time

import bench_accuracy as accuracy
import bench_identification as identification
import bench_peer_mujoco as peer_mujoco
import bench_planner as planner
import bench_robustness as robustness
import bench_sensing as sensing
import bench_speed as speed
import bench_strategies as strategies
import bench_study as study_bench
from common import ARM, HERE, PAPER_GOAL, PAPER_START, machine_info

from underact2r_ros.cli.plot import animate_arm, plot_trajectory
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.planning.rollout import predict


def pictures() -> str:
    lines = []
    for law in ("paper", "bhat_bernstein"):
        pred = predict(PAPER_START, PAPER_GOAL, ARM, ControllerSettings(law=law), rate_hz=1000.0, max_substep=5e-4)
        name = f"fig3_{law}.png"
        o = pred.outcome
        s = ControllerSettings(law=law)
        plot_trajectory(pred.trajectory, str(HERE / name),
                        f"{law} law, 1 kHz: case {o.stage2_case}, q10 = {o.q10:.3f} rad", ARM, PAPER_GOAL, s.margin)
        lines.append(f"![{law} law on the paper's scenario]({name})")
    animate_arm(pred.trajectory, ARM, str(HERE / "arm_bhat_bernstein.gif"), PAPER_GOAL)
    lines.append("![the arm moving (bhat_bernstein law); the elbow is green while stuck]"
                 "(arm_bhat_bernstein.gif)")
    return "\n\n".join(lines)


def main() -> int:
    quick = "--quick" in sys.argv
    t0 = time.monotonic()
    out = [f"# Benchmark results{' (quick run)' if quick else ''}\n", f"Machine: {machine_info()}.\n",
           "Command: `python benchmarks/run.py" + (" --quick" if quick else "") + "`. Seeded; every number below is "
           "from this run.\n"]
    sections = [("1. Speed", speed.run), ("2. Accuracy", accuracy.run)]
    for title, fn in sections:
        print(f"[{title}]", file=sys.stderr, flush=True)
        out.append(f"## {title}\n\n" + fn(quick))
    print("[strategies]", file=sys.stderr, flush=True)
    out.append("## 3. Beyond the paper, side by side\n\n" + strategies.run(quick))
    print("[robustness]", file=sys.stderr, flush=True)
    text, extra = robustness.run(quick)
    out.append("## 4. Robustness sweep\n\n"
               "The controller keeps the nominal model while one factor varies. Encoder noise is added to the "
               "positions the controller sees (velocities as the drive reports them, except in the 'by differencing' "
               "row); command delay shifts every torque in time; torque noise is added per control period.\n\n"
               "Success under ±10% mismatch of any single parameter (F1, F2, b1, b2, c1–c3):\n\n"
               + extra["summary"] + "\n\n" + f"![success-rate heat map]({extra['heatmap']})\n\n" + text)
    print("[sensing]", file=sys.stderr, flush=True)
    out.append("## 4b. Real sensors: encoder counts, noise, differenced or no velocity\n\n" + sensing.run(quick))
    print("[identification]", file=sys.stderr, flush=True)
    out.append("## 4c. Identify the arm: excitation, fit, and what it buys\n\n" + identification.run(quick))
    print("[planner]", file=sys.stderr, flush=True)
    out.append("## 4d. Reaching every goal: multi-leg plans\n\n" + planner.run(quick))
    print("[study tool]", file=sys.stderr, flush=True)
    out.append("## 4e. The study tool: Dask, SQLite, resume\n\n" + study_bench.run(quick))
    print("[mujoco]", file=sys.stderr, flush=True)
    out.append("## 5. MuJoCo side by side\n\n" + peer_mujoco.run(quick))
    out.append("## 6. Pictures\n\n" + pictures())
    out.append(f"\nTotal benchmark time: {time.monotonic() - t0:.0f} s.\n")
    doc = "\n\n".join(out)
    print(doc)
    path = HERE / ("RESULTS_quick.md" if quick else "RESULTS.md")
    path.write_text(doc)
    print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    math.isfinite(0.0)
    sys.exit(main())
