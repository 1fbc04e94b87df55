"""Robustness sweep, as a study (underact2r_ros/study.py): the controller keeps the nominal model; the plant
(or the sensors, the command path) varies one factor at a time, over seeded random goals that every compared
strategy accepts.

The goal set is screened here (section 4's pairs), written into the study files
``robustness.study.yaml`` and ``robustness_heldout.study.yaml`` beside this script, and run by the study tool
(``underact2r_study run``: Dask, results in ``robustness.sqlite``); the tables and the heat map are its report,
rendered from the database. Success (issue 4): outcome success, true final joint errors <= 1e-2 rad, link 2 never
slipped; the strict column asks 1e-3 rad (issue 5's target for feedback).

    python benchmarks/bench_robustness.py [--quick] [--pairs N]     # N start/goal pairs (default 200; quick 4)
"""

from __future__ import annotations

import os
from dataclasses import replace

import yaml
from common import HERE, ROOT, SEED, STRATEGIES, goal_set, table

from underact2r_ros.study import db as study_db
from underact2r_ros.study.cli import heatmap, render, run_study

RATE = 250.0  # the ROS publish rate the nodes run at
COMPARED = {
    "paper": STRATEGIES["paper"],
    "recommended, open loop": replace(STRATEGIES["recommended"], stage2_tracking="open_loop"),
    "recommended": STRATEGIES["recommended"],
}
RECOMMENDED_FILE = os.path.relpath(ROOT / "config" / "recommended.yaml", HERE)
STUDY_STRATEGIES = {
    "paper": {},
    "recommended, open loop": {"params": [RECOMMENDED_FILE], "overlay": {"stage2_tracking": "open_loop"}},
    "recommended": {"params": [RECOMMENDED_FILE]},
}
# recommended.yaml was tuned on the SEED goal set; the held-out one it has never seen.
HELD_OUT_SEED = SEED + 1
PARAMS = ("F2", "F1", "b1", "b2", "c1", "c2", "c3")


def conditions() -> dict[str, dict]:
    out: dict[str, dict] = {"nominal": {}}
    for name in PARAMS:
        for pct in (-25, -10, 10, 25):
            out[f"{name} {pct:+d}%"] = {"param": {name: 1 + pct / 100}}
    # The controller is told nothing of these sensors (the 'before' picture of section 4b).
    for sigma in (1e-4, 1e-3):
        out[f"encoder σ={sigma:g} rad"] = {"sensors": {"position_noise": [sigma, sigma]},
                                           "controller_knows_sensors": False}
    out["encoder σ=1e-4 rad, velocity by differencing"] = {
        "sensors": {"position_noise": [1e-4, 1e-4], "velocity_source": "difference"},
        "controller_knows_sensors": False}
    for ms in (1, 2, 5):
        out[f"command delay {ms} ms"] = {"delay": ms * 1e-3}
    for sd in (0.01, 0.05):
        out[f"torque noise σ={sd:g} N m"] = {"torque_noise": sd}
    return out


def _valid(conds: dict[str, dict]) -> tuple[dict, list]:
    from underact2r_ros.core.model import ArmParams
    from underact2r_ros.errors import ConfigError

    ok, skipped = {}, []
    for name, c in conds.items():
        try:
            ArmParams().replace(**{k: getattr(ArmParams(), k) * f for k, f in c.get("param", {}).items()})
            ok[name] = c
        except ConfigError as exc:
            skipped.append((name, str(exc).split(";")[0]))
    return ok, skipped


def write_study(path, name: str, conds: dict, pairs: list) -> None:
    doc = {"study": {"name": name, "rate": RATE, "success": {"final_tolerance": 1e-2, "strict_tolerance": 1e-3},
                     "strategies": STUDY_STRATEGIES, "conditions": conds,
                     "goals": {"list": [[float(s[0]), float(s[1]), float(g[0]), float(g[1])] for s, g in pairs]}}}
    header = ("# Written by benchmarks/bench_robustness.py (the goals: its screened goal set). Run with\n"
              f"#   underact2r_study run {os.path.basename(path)} --db robustness.sqlite\n")
    with open(path, "w", encoding="utf-8") as f:
        f.write(header + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=200))


def _mismatch_10(conds) -> list[str]:
    return [c for c in conds if c.split(" ")[0] in PARAMS and ("-10%" in c or "+10%" in c)]


def _summary(rows, conds) -> list:
    out = []
    for s in COMPARED:
        sub = [r for r in rows if r["strategy"] == s and r["condition"] in conds]
        if sub:
            out.append((s, f"{100 * sum(r['success'] for r in sub) / len(sub):.1f}%",
                        f"{100 * sum(r['strict_success'] for r in sub) / len(sub):.1f}%", len(sub)))
    return out


def run(quick: bool, pairs_n: int | None = None) -> tuple[str, dict]:
    n = pairs_n or (4 if quick else 200)
    pairs, stats = goal_set(n, COMPARED)
    held_pairs, held_stats = goal_set(n // 2, COMPARED, seed=HELD_OUT_SEED)
    conds, skipped = _valid(conditions())
    if quick:  # one row of each kind and every ±10% mismatch (the summary's rows): minutes, not a quarter hour
        keep = ("nominal", "encoder σ=0.0001 rad", "command delay 2 ms", "torque noise σ=0.01 N m")
        conds = {k: v for k, v in conds.items() if k in keep or k in _mismatch_10(conds)}
    suffix = "_quick" if quick else ""
    main_file = HERE / f"robustness{suffix}.study.yaml"
    held_file = HERE / f"robustness_heldout{suffix}.study.yaml"
    write_study(main_file, f"robustness{suffix}", conds, pairs)
    write_study(held_file, f"robustness_heldout{suffix}", {c: conds[c] for c in _mismatch_10(conds)}, held_pairs)
    db = HERE / f"robustness{suffix}.sqlite"
    for f in (main_file, held_file):
        code = run_study(str(f), str(db), workers=os.cpu_count() or 1, quiet=True, replace=True)  # its own file
        if code != 0:
            raise RuntimeError(f"the study {f.name} ended with exit code {code}")
    conn = study_db.connect(str(db))
    main_rows = study_db.study_rows(conn, f"robustness{suffix}")
    held_rows = study_db.study_rows(conn, f"robustness_heldout{suffix}")
    conn.close()
    order = (list(conds), list(COMPARED))
    heat_path = HERE / ("robustness_heatmap_quick.png" if quick else "robustness_heatmap.png")
    heatmap(main_rows, str(heat_path), order)
    head = (f"{len(pairs)} start/goal pairs (seed {SEED}) out of {stats['candidates']} candidates; nominal refusals "
            f"per strategy (each screens what every strategy named after it accepted): "
            + ", ".join(f"{k} {v}" for k, v in stats["refused"].items())
            + f". Stage-2 cases (paper method): {stats['cases']}; elbow: {stats['buckets']}. Control {RATE:g} Hz. "
            f"Run by the study tool from `benchmarks/{main_file.name}` into `{db.name}`; the tables below are its "
            f"report (`underact2r_study report`).")
    body = render(main_rows, "", order)
    if skipped:
        body += "\n\nNot run (the perturbed arm is invalid): " + "; ".join(f"{n}: {w}" for n, w in skipped)
    share = 100 * stats["accepted_by_all"] / stats["candidates"]
    held_share = 100 * held_stats["accepted_by_all"] / held_stats["candidates"]
    mm = _mismatch_10(conds)
    summary = (
        f"Goal set: only start/goal pairs that every compared strategy accepts (its nominal prediction "
        f"succeeds): {stats['accepted_by_all']} of {stats['candidates']} random candidates ({share:.0f}%), "
        f"seed {SEED}, {len(pairs)} used. `config/recommended.yaml` was tuned on this set.\n\n"
        + table(["strategy", "success (≤1e-2 rad)", "success ≤1e-3 rad", "runs"], _summary(main_rows, mm))
        + f"\n\nHeld out: the same ±10% conditions on {len(held_pairs)} pairs of another seed "
        f"({HELD_OUT_SEED}; accepted by every strategy: {held_stats['accepted_by_all']} of "
        f"{held_stats['candidates']}, {held_share:.0f}%), never used for tuning (`benchmarks/{held_file.name}`):\n\n"
        + table(["strategy", "success (≤1e-2 rad)", "success ≤1e-3 rad", "runs"], _summary(held_rows, mm)))
    return head + "\n\n" + body, {"summary": summary, "heatmap": heat_path.name}


if __name__ == "__main__":
    import sys

    from common import machine_info

    print(f"Machine: {machine_info()}\n")
    n = int(sys.argv[sys.argv.index("--pairs") + 1]) if "--pairs" in sys.argv else None
    text, extra = run("--quick" in sys.argv, n)
    print(text)
    print(extra["summary"])
