"""Where a Dask worker's time goes (issue 19's overhead row): the same runs of benchmarks/study.study.yaml called
directly in this process, one after another, and in a LocalCluster of one worker (with the study tool's worker
environment and quiet workers), in tasks sized as the study tool sizes them (about TASK_S s of runs each). For the
tasks it prints both the runs' own time, measured inside the worker, and the wall time from the first submit to the
last result; and both sides' CPU time (the running thread's own), which what other jobs take from this machine does
not move. The pairs run back to back, because this machine's speed drifts by more than the effect, all on one worker
(as a study's worker runs thousands of tasks).

    python benchmarks/bench_dask_worker.py [--pairs 4] [--runs 120]
"""

from __future__ import annotations

import argparse
import statistics
import time

from common import HERE, table

from underact2r_ros.study.cli import BATCH, QUIET_WORKERS, WORKER_ENV_UNSET, task_size
from underact2r_ros.study.spec import Run, execute, execute_batch, load_study


def _timed(runs: list[Run]) -> tuple[float, float]:
    """(wall s, CPU s of this thread) of the runs."""
    t0, c0 = time.perf_counter(), time.thread_time()
    execute_batch(runs)
    return time.perf_counter() - t0, time.thread_time() - c0


def _direct(runs: list[Run]) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.thread_time()
    for r in runs:
        execute(r)
    return time.perf_counter() - t0, time.thread_time() - c0


def _in_worker(client, runs: list[Run], size: int) -> tuple[float, float, float]:
    """(the runs' own wall time in the worker, their CPU time there, wall time) for one task per `size` runs (as the
    study tool), one worker. The CPU time is the task thread's own: what another job on the machine takes from the
    worker does not count in it, so it tells a slower worker from a busier machine."""
    t0 = time.perf_counter()
    futures = [client.submit(_timed, runs[i:i + size], pure=False) for i in range(0, len(runs), size)]
    got = [f.result() for f in futures]
    return sum(g[0] for g in got), sum(g[1] for g in got), time.perf_counter() - t0


def run(pairs: int = 4, n_runs: int = 120) -> str:
    import dask
    from distributed import Client, LocalCluster

    runs = load_study(str(HERE / "study.study.yaml")).runs[:n_runs]
    execute(runs[0])  # this process's imports, before the clock
    rows = []
    # One worker for every pair, as a study's worker runs thousands of tasks: a fresh process per pair measured its
    # cold start (its caches and first code paths), which a study pays once per worker.
    unset = {f"distributed.nanny.pre-spawn-environ.{k}": None for k in WORKER_ENV_UNSET}
    with dask.config.set({**unset, **QUIET_WORKERS}):
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
    walls, cpus = [], []
    with cluster, Client(cluster) as client:
        client.submit(_timed, runs[:1], pure=False).result()  # the worker's imports, before the clock
        for k in range(pairs):
            direct, direct_cpu = _direct(runs)
            size = task_size(len(runs), direct, BATCH)  # as the study tool sizes its tasks once runs have returned
            inside, inside_cpu, wall = _in_worker(client, runs, size)
            walls.append(100 * (wall / direct - 1))
            cpus.append(100 * (inside_cpu / direct_cpu - 1))
            rows.append((k + 1, f"{direct:.2f}", f"{inside:.2f} ({100 * (inside / direct - 1):+.1f}%)",
                         f"{wall:.2f} ({walls[-1]:+.1f}%)", f"{direct_cpu:.2f}",
                         f"{inside_cpu:.2f} ({cpus[-1]:+.1f}%)"))
    rows.append(("median", "", "", f"{statistics.median(walls):+.1f}%", "", f"{statistics.median(cpus):+.1f}%"))
    n = -(-len(runs) // size)
    return table(("pair", "directly (s)", f"{n} tasks of {size}: the runs' own time in the worker (s)",
                  f"{n} tasks of {size}: wall (s)", "directly: CPU (s)", "in the worker: the runs' CPU (s)"),
                 rows)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=4)
    ap.add_argument("--runs", type=int, default=120)
    a = ap.parse_args()
    print(run(a.pairs, a.runs))
