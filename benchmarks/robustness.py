"""Robustness sweep: the controller keeps the nominal model; the plant (or the sensors, the command path)
varies one factor at a time, over seeded random goals that every compared strategy accepts.

Success (issue 4): outcome success, final joint errors <= 1e-2 rad, link 2 never slipped after Stage 1a.
The stricter column also asks final joint errors <= 1e-3 rad (issue 5's target for feedback).
"""

from __future__ import annotations

import zlib
from collections import Counter
from dataclasses import replace

import numpy as np
from common import ARM, HERE, SEED, STRATEGIES, goal_set, percentile, pool_map, table

from underact2r_ros.controller import TwoStageController
from underact2r_ros.model import ConfigError
from underact2r_ros.outcome import FaultKind
from underact2r_ros.plant import StickSlipPlant
from underact2r_ros.predict import rollout

RATE = 250.0  # the ROS publish rate the nodes run at
COMPARED = {
    "paper": STRATEGIES["paper"],
    "recommended, open loop": replace(STRATEGIES["recommended"], stage2_tracking="open_loop"),
    "recommended": STRATEGIES["recommended"],
}


def conditions() -> list[tuple[str, dict]]:
    out = [("nominal", {})]
    for name in ("F2", "F1", "b1", "b2", "c1", "c2", "c3"):
        for pct in (-25, -10, 10, 25):
            out.append((f"{name} {pct:+d}%", {"param": (name, 1 + pct / 100)}))
    for sigma in (1e-4, 1e-3):
        out.append((f"encoder σ={sigma:g} rad", {"noise": sigma}))
    out.append(("encoder σ=1e-4 rad, velocity by differencing", {"noise": 1e-4, "diff": True}))
    for ms in (1, 2, 5):
        out.append((f"command delay {ms} ms", {"delay": ms * 1e-3}))
    for sd in (0.01, 0.05):
        out.append((f"torque noise σ={sd:g} N m", {"tau_noise": sd}))
    return out


LABELS = {
    FaultKind.BRAKING_INFEASIBLE: "braking infeasible", FaultKind.STAGE1A_TIMEOUT: "stage 1a timeout",
    FaultKind.STAGE1B_TIMEOUT: "stage 1b timeout", FaultKind.FINAL_ERROR: "final error > tolerance",
    FaultKind.EFFORT_LIMIT: "torque limit", FaultKind.MOVE_TIMEOUT: "move timeout",
    FaultKind.RECOVERY_TIMEOUT: "recovery timeout",
}


def classify(o) -> str:
    """A short label for a fault, from its kind (never from the reason's words)."""
    if o.fault_kind is FaultKind.LINK2_SLIPPED:
        return "link 2 slipped in " + o.stages[-1].name  # the stage it slipped in: the last one entered
    return LABELS.get(o.fault_kind, o.fault_kind.value if o.fault_kind else o.reason[:40])


def _run(args):
    strat, cond, k, start, goal = args
    kind = dict(cond)
    settings = COMPARED[strat]
    plant_arm = ARM
    if "param" in kind:
        name, f = kind["param"]
        plant_arm = ARM.replace(**{name: getattr(ARM, name) * f})
    # str hash() is salted per process: use a stable checksum so every run draws the same noise.
    rng = np.random.default_rng([SEED, k, zlib.crc32(strat.encode()), zlib.crc32(repr(cond).encode())])
    observe = actuate = None
    if "noise" in kind:
        sigma, diff = kind["noise"], kind.get("diff", False)
        prev = {}

        def observe(t, x):
            q1, q2 = x[0] + rng.normal(0, sigma), x[1] + rng.normal(0, sigma)
            if diff:
                p = prev.get("q")
                v1, v2 = ((q1 - p[0]) * RATE, (q2 - p[1]) * RATE) if p else (0.0, 0.0)
                prev["q"] = (q1, q2)
                return (q1, q2, v1, v2)
            return (q1, q2, x[2], x[3])
    if "tau_noise" in kind:
        sd = kind["tau_noise"]

        def actuate(t, tau):
            return tau + rng.normal(0, sd)
    plant = StickSlipPlant(plant_arm, start, max_substep=1.0 / RATE)
    pred = rollout(plant, TwoStageController(ARM, settings), goal, RATE, observe=observe, actuate=actuate,
                   delay=kind.get("delay", 0.0), record=False)
    o = pred.outcome
    # Judge by the true final state, not by what the (noisy) controller believes.
    x = plant.x
    from underact2r_ros.model import wrap_angle

    e = max(abs(wrap_angle(x[0] - goal[0])), abs(wrap_angle(x[1] - goal[1])))
    ok = o.outcome == "success" and e <= 1e-2 and not o.link2_slipped
    if ok:
        why = ""
    elif o.outcome == "success" and o.link2_slipped:
        why = f"slipped, recovered ({o.recoveries}×)"
    elif o.outcome == "success":
        why = "true final error > 1e-2"
    else:
        why = classify(o)
    return strat, cond, ok, ok and e <= 1e-3, o.maneuver_time, e, why


# recommended.yaml was tuned on the SEED goal set; this one it has never seen.
HELD_OUT_SEED = SEED + 1


def _mismatch_10(valid) -> list:
    return [c for cname, c in valid if cname.split(" ")[0] in ("F1", "F2", "b1", "b2", "c1", "c2", "c3")
            and ("-10%" in cname or "+10%" in cname)]


def _summary(agg, valid) -> list:
    out = []
    for s in COMPARED:
        cs = _mismatch_10(valid)
        tot = sum(agg[(s, c)]["n"] for c in cs)
        out.append((s, f"{100 * sum(agg[(s, c)]['ok'] for c in cs) / tot:.1f}%",
                    f"{100 * sum(agg[(s, c)]['ok3'] for c in cs) / tot:.1f}%", tot))
    return out


def _aggregate(results) -> dict:
    agg: dict = {}
    for strat, cond, ok, ok3, T, e, why in results:
        a = agg.setdefault((strat, cond), {"ok": 0, "ok3": 0, "T": [], "e": [], "why": Counter(), "n": 0})
        a["n"] += 1
        a["ok"] += ok
        a["ok3"] += ok3
        if T is not None:
            a["T"].append(T)
        a["e"].append(e)
        if why:
            a["why"][why] += 1
    return agg


def run(quick: bool) -> tuple[str, dict]:
    n = 16 if quick else 200
    pairs, stats = goal_set(n, COMPARED)
    conds = conditions()
    valid = []
    skipped = []
    for name, kind in conds:
        if "param" in kind:
            pn, f = kind["param"]
            try:
                ARM.replace(**{pn: getattr(ARM, pn) * f})
            except ConfigError as exc:
                skipped.append((name, str(exc).split(";")[0]))
                continue
        valid.append((name, tuple(sorted(kind.items()))))
    items = [(s, c, k, st, g) for s in COMPARED for _, c in valid for k, (st, g) in enumerate(pairs)]
    agg = _aggregate(pool_map(_run, items, label="robustness"))
    # The same ±10% conditions on a goal set (another seed) the tuning never saw.
    held_pairs, held_stats = goal_set(n // 2, COMPARED, seed=HELD_OUT_SEED)
    items = [(s, c, k, st, g) for s in COMPARED for c in _mismatch_10(valid) for k, (st, g) in enumerate(held_pairs)]
    held = _aggregate(pool_map(_run, items, label="robustness, held-out goals"))
    rows = []
    heat = np.zeros((len(valid), len(COMPARED)))
    for i, (cname, c) in enumerate(valid):
        for j, s in enumerate(COMPARED):
            a = agg[(s, c)]
            heat[i, j] = a["ok"] / a["n"]
            why = ", ".join(f"{w} ({m})" for w, m in a["why"].most_common(3))
            rows.append((cname, s, f"{100 * a['ok'] / a['n']:.1f}%", f"{100 * a['ok3'] / a['n']:.1f}%",
                         float(np.median(a["T"])), percentile(a["T"], 95), float(np.median(a["e"])),
                         percentile(a["e"], 95), why or "–"))
    heat_path = HERE / ("robustness_heatmap_quick.png" if quick else "robustness_heatmap.png")
    _heatmap(heat, [v[0] for v in valid], list(COMPARED), heat_path)
    head = (f"{len(pairs)} start/goal pairs (seed {SEED}) out of {stats['candidates']} candidates; nominal refusals "
            f"per strategy: " + ", ".join(f"{k} {v}" for k, v in stats["refused"].items())
            + f". Stage-2 cases (paper method): {stats['cases']}; elbow: {stats['buckets']}. Control {RATE:g} Hz.")
    body = table(["condition", "strategy", "success", "success ≤1e-3 rad", "median move s", "p95 move s",
                  "median error rad", "p95 error rad", "fault reasons (count)"], rows)
    if skipped:
        body += "\n\nNot run (the perturbed arm is invalid): " + "; ".join(f"{n}: {w}" for n, w in skipped)
    share = 100 * stats["accepted_by_all"] / stats["candidates"]
    held_share = 100 * held_stats["accepted_by_all"] / held_stats["candidates"]
    summary = (
        f"Goal set: only start/goal pairs that every compared strategy accepts (its nominal prediction "
        f"succeeds): {stats['accepted_by_all']} of {stats['candidates']} random candidates ({share:.0f}%), "
        f"seed {SEED}, {len(pairs)} used. `config/recommended.yaml` was tuned on this set.\n\n"
        + table(["strategy", "success (≤1e-2 rad)", "success ≤1e-3 rad", "runs"], _summary(agg, valid))
        + f"\n\nHeld out: the same ±10% conditions on {len(held_pairs)} pairs of another seed "
        f"({HELD_OUT_SEED}; accepted by every strategy: {held_stats['accepted_by_all']} of "
        f"{held_stats['candidates']}, {held_share:.0f}%), never used for tuning:\n\n"
        + table(["strategy", "success (≤1e-2 rad)", "success ≤1e-3 rad", "runs"], _summary(held, valid)))
    return head + "\n\n" + body, {"summary": summary, "heatmap": heat_path.name}


def _heatmap(z, rows, cols, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(cols), 0.32 * len(rows) + 1.5))
    im = ax.imshow(z, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(cols)), cols, rotation=20, ha="right", fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    for i in range(len(rows)):
        for j in range(len(cols)):
            ax.text(j, i, f"{100 * z[i, j]:.0f}", ha="center", va="center", fontsize=7)
    fig.colorbar(im, ax=ax, label="success rate")
    ax.set_title("Success rate under one perturbation at a time (controller keeps the nominal model)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    import sys

    from common import machine_info

    print(f"Machine: {machine_info()}\n")
    text, extra = run("--quick" in sys.argv)
    print(text)
    print(extra["summary"])
