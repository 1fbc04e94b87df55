"""A delayed, lagged drive with the controller knowing it (drive_delay, drive_lag in its section, as identify writes
them) or not (issue 21's "lag 5 ms + one period delay" and "lag 10 ms" rows, which a study file cannot express for the
controller's side).

The recommended strategy with the planner (planned on the belief), 250 Hz, the project's seeded pairs (seed 20061, as
the studies); success = outcome success and link 2 never broke away while held (the plant's count).

    python benchmarks/bench_drive.py [--pairs N]
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
from common import pool_map, table

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.drive import make_arm
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.rollout import rollout
from underact2r_ros.study.spec import random_pair

DRIVES = {"lag 5 ms + one period delay": (0.004, 0.005), "lag 10 ms": (0.0, 0.010)}


def one(args: tuple[int, str]) -> dict:
    k, name = args
    _, cfg = load_params_file(["config/params.yaml", "config/recommended.yaml"])
    rng = np.random.default_rng(20061)
    for _ in range(k + 1):
        start, goal = random_pair(rng)
    delay, lag = DRIVES[name]
    out = {"k": k, "drive": name}
    try:
        plan = plan_joint_goal(goal, PlanRequest(start, cfg.arm, cfg.settings, 250.0, budget=math.inf))
    except GoalRefused:
        return {**out, "refused": True}
    for belief, s in (("nominal", cfg.settings), ("knows", replace(cfg.settings, drive_delay=delay, drive_lag=lag))):
        plant = make_arm(cfg.arm, start, delay=delay, lag=lag, max_substep=4e-3)
        o = rollout(plant, TwoStageController(cfg.arm, s), goal, 250.0, record=False, waypoints=plan.waypoints,
                    leg_gains=plan.gains).outcome
        out[belief] = (o.outcome == "success" and not o.plant_link2_slipped, o.maneuver_time,
                       o.fault_kind.value if o.fault_kind else ("held slip" if o.plant_link2_slipped else ""))
    return {**out, "refused": False}


def main() -> int:
    n = int(sys.argv[sys.argv.index("--pairs") + 1]) if "--pairs" in sys.argv else 100
    rows = pool_map(one, [(k, d) for d in DRIVES for k in range(n)])
    body = []
    for d in DRIVES:
        rs = [r for r in rows if r["drive"] == d]
        planned = [r for r in rs if not r["refused"]]
        for belief in ("knows", "nominal"):
            ok = [r[belief][0] for r in planned]
            why: dict[str, int] = {}
            for r in planned:
                if not r[belief][0]:
                    why[r[belief][2] or "final error"] = why.get(r[belief][2] or "final error", 0) + 1
            body.append([d, belief, len(rs), len(rs) - len(planned), f"{100.0 * sum(ok) / len(rs):.1f}%",
                         f"{np.median([r[belief][1] for r in planned]):.3g}",
                         ", ".join(f"{w} ({c})" for w, c in sorted(why.items(), key=lambda kv: -kv[1])) or "–"])
    print(table(["drive", "controller", "pairs", "refused", "success", "median move s", "failures"], body))
    return 0


if __name__ == "__main__":
    sys.exit(main())
