"""Robust vetting (issue 21, planning/robust.py): what it costs in planning and what it changes in the plans.

The 100 seeded pairs of the real-arm studies (seed 20061), the recommended strategy at 250 Hz on the textbook arm,
planned one goal at a time in this process (no other work of the benchmark's beside it): without vetting, with
config/robust.yaml (vet_uncertainty 0.05, vet_policy prefer) and with vet_policy require. Planning time is wall time
per goal; rollouts are the planner's own count (the deterministic budget, plan_rollouts = 300). "fragile kept" are
the goals where prefer found no plan that holds on every perturbed arm and kept the one that succeeds on the belief.

    python benchmarks/bench_vetting.py [--quick]
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np
from common import table

from underact2r_ros.config.files import load_params_file
from underact2r_ros.core.model import ArmParams
from underact2r_ros.errors import GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.study.spec import random_pair

RATE = 250.0
ARM = ArmParams()


def main() -> int:
    n = 20 if "--quick" in sys.argv else 100
    rng = np.random.default_rng(20061)
    pairs = [random_pair(rng) for _ in range(n)]
    base = load_params_file(["config/params.yaml", "config/recommended.yaml"])[1].settings
    robust = load_params_file(["config/params.yaml", "config/recommended.yaml", "config/robust.yaml"])[1].settings
    rows = []
    for name, settings in (("no vetting", base), ("robust.yaml (prefer)", robust),
                           ("vet_policy require", replace(robust, vet_policy="require"))):
        times, rollouts, moves, legs = [], [], [], []
        refused = fragile = 0
        for start, goal in pairs:
            t0 = time.perf_counter()
            try:
                p = plan_joint_goal(goal, PlanRequest(start, ARM, settings, RATE, budget=1e9))
            except GoalRefused as exc:
                times.append(time.perf_counter() - t0)
                rollouts.append(exc.rollouts)
                refused += 1
                continue
            times.append(time.perf_counter() - t0)
            rollouts.append(p.rollouts)
            moves.append(p.prediction.outcome.maneuver_time)
            legs.append(p.legs)
            fragile += bool(p.fragile)
        t = np.array(times)
        rows.append([name, str(n), str(refused), str(fragile), f"{np.median(t):.3f}", f"{np.percentile(t, 95):.3f}",
                     f"{t.max():.2f}", f"{np.median(rollouts):.0f}", f"{max(rollouts)}", f"{np.median(moves):.2f}",
                     f"{np.mean(legs):.2f}"])
        print(f"  {name} done", file=sys.stderr, flush=True)
    print(table(["planning", "goals", "refused", "fragile kept", "plan s median", "plan s p95", "plan s max",
                 "rollouts median", "rollouts max", "predicted move s median", "legs mean"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
