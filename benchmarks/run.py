"""Run every benchmark and write benchmarks/RESULTS.md (and the PNGs beside it).

    python benchmarks/run.py                      # every section: over an hour on 2 cores
    python benchmarks/run.py --only planner       # one section, replaced in RESULTS.md
    python benchmarks/run.py --quick              # fewer goals and repeats, into RESULTS_quick.md: 5 minutes
                                                  # (305 s measured on 2 cores, MuJoCo not installed)

Each section prints markdown tables and is written to the results file as soon as it finishes, headed by the
command, commit and machine that produced it. Needs the `bench` extra
(matplotlib, mujoco) and, for the ROS rows, the `ros` extra.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time

import bench_accuracy as accuracy
import bench_compiled as compiled
import bench_identification as identification
import bench_peer_mujoco as peer_mujoco
import bench_planner as planner
import bench_realtime as realtime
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


ROBUSTNESS_INTRO = ("The controller keeps the nominal model while one factor varies. Encoder noise is added to the "
                    "positions the controller sees (velocities as the drive reports them, except in the 'by "
                    "differencing' row); command delay shifts every torque in time; torque noise is added per "
                    "control period.\n\n"
                    "Success under ±10% mismatch of any single parameter (F1, F2, b1, b2, c1–c3):\n\n")


def robustness_section(quick: bool) -> str:
    text, extra = robustness.run(quick)
    return (ROBUSTNESS_INTRO + extra["summary"] + "\n\n" + f"![success-rate heat map]({extra['heatmap']})\n\n" + text)


# (key, heading, function): `--only KEY` re-runs one section and replaces it in RESULTS.md.
SECTIONS = [
    ("speed", "1. Speed", speed.run),
    ("compiled", "1b. The compiled inner loop against the Python one", compiled.run),
    ("accuracy", "2. Accuracy", accuracy.run),
    ("strategies", "3. Beyond the paper, side by side", strategies.run),
    ("robustness", "4. Robustness sweep", robustness_section),
    ("sensing", "4b. Real sensors: encoder counts, noise, differenced or no velocity", sensing.run),
    ("identification", "4c. Identify the arm: excitation, fit, and what it buys", identification.run),
    ("planner", "4d. Reaching every goal: multi-leg plans", planner.run),
    ("study", "4e. The study tool: Dask, SQLite, resume", study_bench.run),
    ("realtime", "4f. Realtime beside a CPU hog", realtime.run),
    ("mujoco", "5. MuJoCo side by side", peer_mujoco.run),
    ("pictures", "6. Pictures", lambda quick: pictures()),
]


def commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(HERE), "describe", "--always", "--dirty"], capture_output=True,
                             text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        out = "unknown"
    return out


def split_sections(doc: str) -> tuple[str, dict[str, str]]:
    """RESULTS.md as its head (before the first section) and its sections by heading."""
    parts = re.split(r"^## ", doc, flags=re.M)
    head, body = parts[0], {}
    for part in parts[1:]:
        title = part.split("\n", 1)[0].strip()
        body[title] = "## " + part.rstrip() + "\n"
    return head, body


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Run the benchmarks and write benchmarks/RESULTS.md")
    ap.add_argument("--quick", action="store_true", help="fewer goals and repeats (writes RESULTS_quick.md)")
    ap.add_argument("--only", choices=[k for k, _, _ in SECTIONS], action="append",
                    help="run only this section (repeatable) and replace it in the results file")
    args = ap.parse_args(argv)
    path = HERE / ("RESULTS_quick.md" if args.quick else "RESULTS.md")
    head, done = split_sections(path.read_text()) if path.exists() else ("", {})
    if not head.strip():
        head = "# Benchmark results\n\n"
    flags = " --quick" if args.quick else ""
    for key, title, fn in SECTIONS:
        if args.only and key not in args.only:
            continue
        print(f"[{key}]", file=sys.stderr, flush=True)
        t0 = time.monotonic()
        text = fn(args.quick)
        stamp = (f"_Produced by `python benchmarks/run.py --only {key}{flags}` at commit {commit()}, "
                 f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, in {time.monotonic() - t0:.0f} s; "
                 f"machine: {machine_info()}._")
        done[title] = f"## {title}\n\n{stamp}\n\n{text.rstrip()}\n"
        # Written as each section finishes: an interrupted run keeps what it measured.
        order = [t for _, t, _ in SECTIONS] + [t for t in done if t not in {t for _, t, _ in SECTIONS}]
        path.write_text(head.rstrip() + "\n\n" + "\n\n".join(done[t] for t in order if t in done))
        print(done[title])
    print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
