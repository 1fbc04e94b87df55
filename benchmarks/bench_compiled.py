"""The compiled inner loop against the Python one, side by side in one run (docs/speed.md).

Each measure runs in child processes, one importing the sources (UNDERACT2R_PURE_PYTHON=1, today's Python loop)
and one the mypyc extensions, alternated A B A B; the best of the repeats counts. Also: the 18 reference runs and
the planned seeded pairs compared between the two, outcome for outcome.

    python benchmarks/bench_compiled.py [--quick] [--pairs N]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from common import ARM, HERE, PAPER_GOAL, PAPER_START, ROOT, SEED, STRATEGIES, percentile, random_pair, table

from underact2r_ros.compiled import PURE_ENV

STACK = [str(ROOT / "config" / "params.yaml"), str(ROOT / "config" / "recommended.yaml")]


# ------------------------------------------------------------------ child side
def _predict_ms() -> dict:
    from underact2r_ros.planning.rollout import predict

    best, o = float("inf"), None
    for _ in range(15):  # best of 15: on a shared machine a few runs in five can all be slowed
        t0 = time.perf_counter()
        o = predict(PAPER_START, PAPER_GOAL, ARM, STRATEGIES["recommended"], rate_hz=250.0).outcome
        best = min(best, time.perf_counter() - t0)
    return {"ms": 1e3 * best, "outcome": o.outcome, "maneuver_time": o.maneuver_time}


def _wall_per_sim(plant_name: str) -> dict:
    from underact2r_ros.control.controller import TwoStageController
    from underact2r_ros.control.settings import ControllerSettings
    from underact2r_ros.core.plant import StickSlipPlant
    from underact2r_ros.planning.rollout import rollout

    best, outcome = float("inf"), ""
    for _ in range(2):
        if plant_name == "mujoco":
            from bench_peer_mujoco import MujocoPlant

            plant = MujocoPlant(PAPER_START, 0)
        else:
            plant = StickSlipPlant(ARM, PAPER_START, max_substep=5e-4)
        t0 = time.perf_counter()
        pred = rollout(plant, TwoStageController(ARM, ControllerSettings()), PAPER_GOAL, 1000.0, t_max=60.0)
        wall = time.perf_counter() - t0
        sim = float(pred.trajectory.t[-1] - pred.trajectory.t[0])
        best, outcome = min(best, wall / max(sim, 1e-9)), pred.outcome.outcome
    return {"wall_per_sim": best, "outcome": outcome}


def _plan(n: int) -> dict:
    from underact2r_ros.config.files import load_params_file
    from underact2r_ros.planning.batch import plan_move

    _, cc = load_params_file(STACK)
    rng = np.random.default_rng(SEED)
    rows, times = [], []
    for pair in [random_pair(rng) for _ in range(n)]:
        t0 = time.perf_counter()
        r = plan_move(pair, cc.arm, cc.settings, 250.0)
        times.append(time.perf_counter() - t0)
        rows.append([r.outcome, r.reason, [list(s) for s in r.stage_times], list(r.final_state), r.legs, r.rollouts])
    return {"rows": rows, "times": times}


def child(measure: str, arg: str) -> None:
    from underact2r_ros.compiled import implementation

    out = {"predict": _predict_ms, "exact": lambda: _wall_per_sim("exact"), "mujoco": lambda: _wall_per_sim("mujoco"),
           "plan": lambda: _plan(int(arg))}[measure]()
    out["implementation"] = implementation()
    print(json.dumps(out))


# ------------------------------------------------------------------ parent side
def _run(measure: str, pure: bool, arg: str = "") -> dict:
    env = dict(os.environ)
    env.pop(PURE_ENV, None)
    if pure:
        env[PURE_ENV] = "1"
    proc = subprocess.run([sys.executable, str(HERE / "bench_compiled.py"), "--child", measure, arg],
                          capture_output=True, text=True, env=env, cwd=HERE, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"bench_compiled: child {measure} (pure={pure}) failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _side_by_side(measure: str, key: str, reps: int, arg: str = "") -> tuple[dict, dict]:
    best: dict[bool, dict] = {}
    for _ in range(reps):
        for pure in (True, False):
            r = _run(measure, pure, arg)
            if pure not in best or r[key] < best[pure][key]:
                best[pure] = r
    return best[True], best[False]


def _reference_runs() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        saved = os.path.join(tmp, "pure.txt")
        env = dict(os.environ, **{PURE_ENV: "1"})
        script = str(HERE / "reference_runs.py")
        subprocess.run([sys.executable, script, "--save", saved], env=env, capture_output=True, check=True)
        env.pop(PURE_ENV)
        proc = subprocess.run([sys.executable, script, "--check", saved], env=env, capture_output=True, text=True,
                              check=False)
    return [ln for ln in proc.stdout.splitlines() if "reference runs identical" in ln][0]


def _same(a, b) -> bool:
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return (np.isnan(a) and np.isnan(b)) or abs(a - b) <= 1e-12
    return a == b


def run(quick: bool = False, pairs: int | None = None) -> str:
    n = pairs or (20 if quick else 200)
    reps = 1 if quick else 2
    p_pred, c_pred = _side_by_side("predict", "ms", reps + 1)
    if c_pred["implementation"] != "compiled (mypyc)":
        return f"(skipped: the extensions are not built, {c_pred['implementation']}; see docs/speed.md)"
    p_ex, c_ex = _side_by_side("exact", "wall_per_sim", reps)
    try:
        _, c_mj = _side_by_side("mujoco", "wall_per_sim", 1)
        mujoco = f"{c_mj['wall_per_sim']:.4f} ({c_mj['outcome']})"
    except SystemExit as exc:
        mujoco = f"not measured ({str(exc).splitlines()[-1][:80]})"
    t0 = time.perf_counter()
    p_plan, c_plan = _run("plan", True, str(n)), _run("plan", False, str(n))
    plan_wall = time.perf_counter() - t0
    same = sum(_same(a, b) for a, b in zip(p_plan["rows"], c_plan["rows"], strict=True))
    same_outcome = sum(a[:2] == b[:2] for a, b in zip(p_plan["rows"], c_plan["rows"], strict=True))
    reached = sum(r[0] == "success" for r in c_plan["rows"])

    def med_p95(ts):
        return f"{np.median(ts):.3f} / {percentile(ts, 95):.3f}"

    rows = [
        ("one predict(), recommended, 250 Hz, paper scenario (ms)", f"{p_pred['ms']:.1f}", f"{c_pred['ms']:.1f}",
         f"{p_pred['ms'] / c_pred['ms']:.2f}×"),
        ("wall s per simulated s, paper law, 1 kHz, 0.5 ms substeps (exact plant)", f"{p_ex['wall_per_sim']:.4f}",
         f"{c_ex['wall_per_sim']:.4f}", f"{p_ex['wall_per_sim'] / c_ex['wall_per_sim']:.2f}×"),
        ("the same through MuJoCo (defaults), our compiled controller", "", mujoco, ""),
        (f"planning time per goal, median / p95 s ({n} seeded pairs, one process)", med_p95(p_plan["times"]),
         med_p95(c_plan["times"]), f"{np.median(p_plan['times']) / np.median(c_plan['times']):.2f}×"),
        (f"pairs reached ({n} seeded pairs)", f"{sum(r[0] == 'success' for r in p_plan['rows'])}",
         f"{reached}", ""),
    ]
    text = table(["measure", "Python (sources)", "compiled (mypyc)", "speed-up"], rows)
    agree = table(["check", "result"], [
        ("18 reference runs (`simulate --json`, every number, bit for bit)", _reference_runs()),
        (f"{n} planned seeded pairs: outcome and reason", f"{same_outcome} of {n} equal"),
        (f"{n} planned seeded pairs: stage times, final state, legs, rollouts within 1e-12", f"{same} of {n}"),
    ])
    return (text + "\n\n" + agree + f"\n\n(planning both ways took {plan_wall:.0f} s; seeds from {SEED})")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else "")
    else:
        from common import machine_info

        args = sys.argv[1:]
        npairs = int(args[args.index("--pairs") + 1]) if "--pairs" in args else None
        print(f"Machine: {machine_info()}\n")
        print(run("--quick" in args, npairs))
