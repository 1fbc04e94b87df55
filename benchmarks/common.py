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
    """A candidate's nominal prediction per strategy, the last-named first, until one refuses it: a refused
    prediction is the costly one (a Stage 1a that saturates runs to its timeout), and the paper's method, named
    first, refuses most."""
    start, goal, strategies = args
    res = {}
    for name, settings in reversed(strategies.items()):
        o = predict(start, goal, ARM, settings, rate_hz=250.0).outcome
        res[name] = (o.outcome, o.stage2_case, o.reason)
        if o.outcome != "success":
            break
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

    The candidates (at most 8 n, seeded) are screened in chunks, in order, until the pick is settled: every case
    has its share from a round robin over all three elbow buckets in which no bucket ran dry, so that any further
    candidate could only join the end of a bucket and change nothing. The pairs are those a screen of all 8 n
    would pick; only the screen's cost, and the candidates counted in stats, depend on when it stopped.

    Returns (pairs, stats) where stats counts candidates and refusals per strategy (a strategy sees only the
    candidates every strategy named after it accepted: _nominal).
    """
    names = list(strategies)
    rng = np.random.default_rng(seed)
    cand = [random_pair(rng) for _ in range(max(8 * n, 32))]
    per = math.ceil(n / 4)
    results: list = []
    chunk = max(2 * n, 32)
    while True:
        todo = cand[len(results):len(results) + (chunk if results else 2 * chunk)]
        results += pool_map(_nominal, [(s, g, strategies) for s, g in todo], label="nominal goal screen")
        by_case = _accepted_by_case(results, names)
        if len(results) == len(cand) or all(_settled(by_case[c], per) for c in by_case):
            break
    refused = {k: sum(1 for *_, res in results if k in res and res[k][0] != "success") for k in names}
    accepted_by_all = sum(1 for *_, res in results if _accepted(res, names))
    picked: list = []
    for c in by_case:
        picked += _round_robin(by_case[c])[:per]
    picked = picked[:n] if len(picked) >= n else picked
    stats = {"candidates": len(results), "refused": refused, "accepted_by_all": accepted_by_all,
             "cases": {c: sum(1 for p in picked if p in by_case[c]) for c in by_case},
             "buckets": {b: sum(1 for p in picked if elbow_bucket(p[1][1]) == b) for b in ("sin~0", "mid", "sin~±1")}}
    return picked, stats


def _accepted_by_case(results: list, names: list[str]) -> dict[int, list]:
    """The pairs every strategy accepts, per Stage-2 case of the first strategy, in candidate order."""
    by_case: dict[int, list] = {1: [], 2: [], 3: [], 4: []}
    for start, goal, res in results:
        if _accepted(res, names) and res[names[0]][1] in by_case:
            by_case[res[names[0]][1]].append((start, goal))
    return by_case


def _accepted(res: dict, names: list[str]) -> bool:
    return all(k in res and res[k][0] == "success" for k in names)


def _buckets(pairs: list) -> dict[str, list]:
    buckets: dict[str, list] = {}
    for pr in pairs:
        buckets.setdefault(elbow_bucket(pr[1][1]), []).append(pr)
    return buckets


def _round_robin(pairs: list) -> list:
    """Within a case, interleave elbow buckets so sin q2d ~ 0 and ~ ±1 are both represented."""
    buckets = _buckets(pairs)
    order = []
    while any(buckets.values()):
        for b in list(buckets):
            if buckets[b]:
                order.append(buckets[b].pop(0))
    return order


def _settled(pairs: list, per: int) -> bool:
    """The first per of this case's round robin cannot change with more candidates: all three buckets are there
    (their order is that of first appearance) and none was empty at its turn before per were taken."""
    sizes = [len(v) for v in _buckets(pairs).values()]
    if len(sizes) < 3:
        return False
    return all(sizes[turn % 3] > turn // 3 for turn in range(per))


def with_changes(settings: ControllerSettings, **kw) -> ControllerSettings:
    return replace(settings, **kw)
