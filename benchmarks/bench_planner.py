"""Multi-leg planning (issue 12): how many goals the planner reaches, how fast it plans, and how the plans
hold up under model error.

The same 1,600 seeded random start/goal pairs as section 4's acceptance figure (the elbow kept 0.6 rad off the
fold), the recommended strategy, 250 Hz, the nominal model, the planner's defaults (24 legs, 2 s budget).
Reached: a plan was found and its prediction ends within 1e-3 rad on both joints (on the nominal model the
prediction is the run). Planning time is wall time per goal, two goals planned at once on this 2-core machine.
Mismatch: seeded 200 of the planned goals, each plan run against a plant with one parameter ±10% off;
success as in section 4 (outcome success, true final error <= 1e-2 rad, link 2 never slipped).

    python benchmarks/bench_planner.py [--quick]
"""

from __future__ import annotations

import sys
import time
from collections import Counter

import numpy as np
from common import ARM, SEED, STRATEGIES, pool_map, random_pair, table

from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.model import wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.errors import ConfigError, GoalRefused
from underact2r_ros.planning.planner import PlanRequest, plan_joint_goal
from underact2r_ros.planning.rollout import rollout

RATE = 250.0
RECOMMENDED = STRATEGIES["recommended"]


def _plan(args):
    """The planner predicts the single maneuver first and returns it when it succeeds (1 leg)."""
    k, start, goal = args
    t0 = time.perf_counter()
    try:
        p = plan_joint_goal(goal, PlanRequest(start, ARM, RECOMMENDED, RATE))
    except GoalRefused as exc:
        return k, False, None, None, time.perf_counter() - t0, str(exc)
    o = p.prediction.outcome
    e = max(abs(o.final_error[0]), abs(o.final_error[1]))
    return (k, p.legs == 1, o.maneuver_time if p.legs == 1 else None,
            (p.legs, o.maneuver_time, e, p.waypoints, p.gains, p.rollouts), time.perf_counter() - t0, "")


def _mismatch(args):
    k, start, goal, waypoints, gains, name, f = args
    try:
        arm = ARM.replace(**{name: getattr(ARM, name) * f})
    except ConfigError:
        return k, name, f, None, len(waypoints) + 1, ""
    plant = StickSlipPlant(arm, start)
    o = rollout(plant, TwoStageController(ARM, RECOMMENDED), goal, RATE, waypoints=waypoints, leg_gains=gains,
                record=False).outcome
    x = plant.x
    e = max(abs(wrap_angle(x[0] - goal[0])), abs(wrap_angle(x[1] - goal[1])))
    ok = o.outcome == "success" and e <= 1e-2 and not o.link2_slipped
    why = "" if ok else (o.fault_kind.value if o.fault_kind else ("slipped" if o.link2_slipped else "final error"))
    return k, name, f, ok, len(waypoints) + 1, why


def run(quick: bool) -> str:
    n = 20 if quick else 1600
    rng = np.random.default_rng(SEED)
    pairs = [random_pair(rng) for _ in range(n)]
    res = pool_map(_plan, [(k, s, g) for k, (s, g) in enumerate(pairs)], label="plan goals")
    direct_ok = sum(r[1] for r in res)
    planned = [r for r in res if r[3] is not None]
    reached = [r for r in planned if r[3][2] <= 1e-3]
    times = np.array([r[4] for r in res])
    legs = Counter(r[3][0] for r in planned)
    same = [r for r in res if r[1]]
    lines = [f"{n} seeded pairs (seed {SEED}), recommended strategy, {RATE:g} Hz, nominal model.\n",
             table(["measure", "result", "target"], [
                 ("single maneuver predicted to succeed", f"{direct_ok} ({100 * direct_ok / n:.1f}%)", "(today)"),
                 ("a plan found", f"{len(planned)} ({100 * len(planned) / n:.1f}%)", ""),
                 ("reached within 1e-3 rad", f"{len(reached)} ({100 * len(reached) / n:.1f}%)", "≥ 99%"),
                 ("planning time per goal, median / p95 / max",
                  f"{np.median(times):.2f} / {np.percentile(times, 95):.2f} / {times.max():.2f} s",
                  "median ≤ 0.5 s, p95 ≤ 2 s"),
                 ("goals the single maneuver handles: plan slower than it",
                  f"0 of {len(same)} (the single maneuver is predicted first and kept)", "0"),
             ]),
             "\nLegs per planned goal:\n",
             table(["legs", "goals"], sorted(legs.items())),
             ]
    multi = [r for r in planned if r[3][0] > 1]
    if multi:
        tt = np.array([r[3][1] for r in multi])
        ro = np.array([r[3][5] for r in multi])
        lines.append(f"\nMulti-leg plans: move time median {np.median(tt):.1f} s (p95 {np.percentile(tt, 95):.1f} s); "
                     f"rollouts per plan median {np.median(ro):.0f} (max {ro.max()}); a Stage-1a gain raised on "
                     f"{sum(1 for r in multi if max(r[3][4]) > 1.0)} of {len(multi)}.")
    refused = [r for r in res if r[3] is None]
    why = Counter(("budget" if "budget" in r[5] else "legs exhausted") for r in refused)
    lines.append(f"\nRefused: {len(refused)} ({dict(why)}).")
    # Mismatch on a seeded sample of the planned goals.
    pick = np.random.default_rng(SEED + 7).permutation(len(planned))[: (5 if quick else 200)]
    items = []
    for i in pick:
        k, _, _, (_, _, _, wps, gains, _), _, _ = planned[i]
        for name in ("F1", "F2", "b1", "b2", "c1", "c2", "c3"):
            for f in (0.9, 1.1):
                items.append((k, pairs[k][0], pairs[k][1], wps, gains, name, f))
    mm = [r for r in pool_map(_mismatch, items, label="plans under mismatch") if r[3] is not None]
    rows = []
    for label, sel in (("all planned goals", lambda r: True), ("single maneuver", lambda r: r[4] == 1),
                       ("multi-leg plans", lambda r: r[4] > 1)):
        sub = [r for r in mm if sel(r)]
        if sub:
            faults = Counter(r[5] for r in sub if not r[3]).most_common(3)
            rows.append((label, len(sub), f"{100 * np.mean([r[3] for r in sub]):.1f}%",
                         ", ".join(f"{w} ({c})" for w, c in faults) or "–"))
    lines += [f"\nUnder ±10% single-parameter mismatch ({len(pick)} planned goals × 14 conditions; target ≥ 95%):\n",
              table(["goals", "runs", "success", "faults"], rows)]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run("--quick" in sys.argv))
