"""Shared pieces of the benchmarks: machine info, tables, strategies, seeded goal sets, a process pool."""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from underact2r_ros.config.files import load_params_file  # noqa: E402
from underact2r_ros.control.settings import ControllerSettings  # noqa: E402
from underact2r_ros.core.model import ArmParams  # noqa: E402
from underact2r_ros.planning.rollout import predict  # noqa: E402
from underact2r_ros.study.cli import percentile, table  # noqa: E402,F401  (the one table format)
from underact2r_ros.study.spec import random_pair  # noqa: E402,F401  (the one definition of a random pair)

HERE = Path(__file__).resolve().parent
SEED = 20061
PAPER_START = (math.pi / 5, math.pi / 4)
PAPER_GOAL = (math.pi, math.pi / 6)
ARM = ArmParams()

# The strategies compared side by side. "paper" is the paper's method exactly.
STRATEGIES: dict[str, ControllerSettings] = {
    "paper": ControllerSettings(),
    # No fallback: without the file there is nothing to call "recommended" (load_params_file says so).
    "recommended": load_params_file(str(ROOT / "config" / "recommended.yaml"))[1].settings,
}


def machine_info() -> str:
    import numpy
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (f"{platform.system()} {platform.release()}, {cpu}, {os.cpu_count()} cores; "
            f"Python {platform.python_version()}, numpy {numpy.__version__}, scipy {scipy.__version__}; "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")


def pool_map(fn: Callable, items: list, processes: int | None = None, label: str = "") -> list:
    """Map over items on all cores, printing progress to stderr."""
    n = len(items)
    out = [None] * n
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=processes or os.cpu_count()) as ex:
        futures = {ex.submit(fn, it): i for i, it in enumerate(items)}
        from concurrent.futures import as_completed

        for done, fut in enumerate(as_completed(futures), 1):
            out[futures[fut]] = fut.result()
            if done % max(1, n // 20) == 0 or done == n:
                el = time.monotonic() - t0
                print(f"  {label} {done}/{n} ({el:.0f} s, ~{el / done * (n - done):.0f} s left)",
                      file=sys.stderr, flush=True)
    return out


def elbow_bucket(q2d: float) -> str:
    s = abs(math.sin(q2d))
    return "sin~0" if s < 0.25 else ("sin~±1" if s > 0.9 else "mid")


def _nominal(args):
    start, goal, strategies = args
    res = {}
    for name, settings in strategies.items():
        o = predict(start, goal, ARM, settings, rate_hz=250.0).outcome
        res[name] = (o.outcome, o.stage2_case, o.reason)
    return start, goal, res


_GOAL_SETS: dict = {}


def goal_set(n: int, strategies: dict[str, ControllerSettings], seed: int = SEED) -> tuple[list, dict]:
    """goal set, computed once per process for the same arguments (the screen costs minutes)."""
    key = (n, seed, tuple(strategies.items()))
    if key not in _GOAL_SETS:
        _GOAL_SETS[key] = _goal_set(n, strategies, seed)
    return _GOAL_SETS[key]


def _goal_set(n: int, strategies: dict[str, ControllerSettings], seed: int = SEED) -> tuple[list, dict]:
    """n seeded start/goal pairs that every named strategy accepts (its nominal prediction succeeds),
    balanced over the four Stage-2 cases (of the first strategy) and the elbow's sin q2d.

    Returns (pairs, stats) where stats counts candidates and refusals per strategy.
    """
    names = list(strategies)
    rng = np.random.default_rng(seed)
    cand = [random_pair(rng) for _ in range(max(8 * n, 32))]
    results = pool_map(_nominal, [(s, g, strategies) for s, g in cand], label="nominal goal screen")
    refused = {k: 0 for k in names}
    by_case: dict[int, list] = {1: [], 2: [], 3: [], 4: []}
    accepted_by_all = 0
    for start, goal, res in results:
        ok = True
        for k in names:
            if res[k][0] != "success":
                refused[k] += 1
                ok = False
        accepted_by_all += ok
        case = res[names[0]][1]
        if ok and case in by_case:
            by_case[case].append((start, goal))
    picked: list = []
    per = math.ceil(n / 4)
    for c in by_case:
        # within a case, interleave elbow buckets so sin q2d ~ 0 and ~ ±1 are both represented
        buckets: dict[str, list] = {}
        for pr in by_case[c]:
            buckets.setdefault(elbow_bucket(pr[1][1]), []).append(pr)
        order = []
        while any(buckets.values()):
            for b in list(buckets):
                if buckets[b]:
                    order.append(buckets[b].pop(0))
        picked += order[:per]
    picked = picked[:n] if len(picked) >= n else picked
    stats = {"candidates": len(cand), "refused": refused, "accepted_by_all": accepted_by_all,
             "cases": {c: sum(1 for p in picked if p in by_case[c]) for c in by_case},
             "buckets": {b: sum(1 for p in picked if elbow_bucket(p[1][1]) == b) for b in ("sin~0", "mid", "sin~±1")}}
    return picked, stats


def with_changes(settings: ControllerSettings, **kw) -> ControllerSettings:
    return replace(settings, **kw)
