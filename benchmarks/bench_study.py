"""The study tool (issue 13), measured side by side in one run on benchmarks/study.study.yaml (120 runs):

- 2 LocalCluster workers against 1 (time from a ready cluster to the last row);
- a `dask scheduler` and two `dask worker` processes started separately on loopback, against the LocalCluster rows;
- kill -9 of the client (and the cluster it started) halfway, then the same command: against the uninterrupted rows;
- overhead per run: 1 worker's time against calling the same runs directly in one process, one after another.

    python benchmarks/bench_study.py
"""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import time

from common import HERE, table

from underact2r_ros.study import db as study_db
from underact2r_ros.study.cli import run_study
from underact2r_ros.study.spec import execute, load_study

STUDY = HERE / "study.study.yaml"


def _rows(db: str) -> dict:
    conn = study_db.connect(db)
    out = {r["run_id"]: r for r in study_db.rows(conn, deterministic=True)}
    conn.close()
    return out


def _count(db: str) -> int:
    try:
        return sqlite3.connect(db, timeout=5).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def run(quick: bool = False) -> str:
    tmp = tempfile.mkdtemp(prefix="study_bench_")
    study = STUDY
    if quick:  # the same study with 5 goals a condition instead of 30 (paths in it are relative to benchmarks/)
        study = HERE / ".study_quick.study.yaml"
        study.write_text(STUDY.read_text().replace("count: 30,", "count: 5,").replace("name: study_bench",
                                                                                     "name: study_bench_quick"))
    runs = load_study(str(study)).runs
    # Direct calls and 1 worker, twice each, interleaved (this machine's speed drifts by more than 5%).
    direct, one = [], []
    for rep in range(2):
        t0 = time.perf_counter()
        for r in runs:
            execute(r)
        direct.append(time.perf_counter() - t0)
        st: dict = {}
        assert run_study(str(study), f"{tmp}/w1_{rep}.sqlite", workers=1, quiet=True, stats=st) == 0
        one.append(st)
    stats = {1: min(one, key=lambda s: s["runs_s"]), 2: {}}
    assert run_study(str(study), f"{tmp}/w2.sqlite", workers=2, quiet=True, stats=stats[2]) == 0
    conn = sqlite3.connect(f"{tmp}/w1_{one.index(stats[1])}.sqlite")
    inside = conn.execute("SELECT SUM(wall_time) FROM runs").fetchone()[0]
    conn.close()
    local = _rows(f"{tmp}/w2.sqlite")
    # A separately started scheduler and two workers, loopback only.
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1",
                                           "--host", "127.0.0.1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL, start_new_session=True))
        from distributed import Client

        with Client(f"tcp://127.0.0.1:{port}", timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        sep: dict = {}
        assert run_study(str(study), f"{tmp}/sep.sqlite", scheduler=f"tcp://127.0.0.1:{port}", quiet=True,
                         stats=sep) == 0
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    separate = _rows(f"{tmp}/sep.sqlite")
    # kill -9 halfway, then resume.
    db = f"{tmp}/killed.sqlite"
    cmd = [sys.executable, "-m", "underact2r_ros.study.cli", "run", str(study), "--db", db, "--workers", "2",
           "--quiet"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    while p.poll() is None and _count(db) < len(runs) // 2:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    at_kill = _count(db)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    resumed = _rows(db)
    speed = stats[1]["runs_s"] / stats[2]["runs_s"]
    best_direct = min(direct)
    overhead = stats[1]["runs_s"] / best_direct - 1.0
    between = (stats[1]["runs_s"] - inside) / len(runs)
    one_text = " / ".join(f"{o['runs_s']:.1f}" for o in one)
    rows = [
        ("2 workers against 1", f"{speed:.2f}× ({stats[1]['runs_s']:.1f} s → {stats[2]['runs_s']:.1f} s; clusters "
                                f"ready after {stats[1]['cluster_s']:.1f} / {stats[2]['cluster_s']:.1f} s)", "≥ 1.8×"),
        ("separate `dask scheduler` + 2 `dask worker` against LocalCluster",
         f"{'identical' if separate == local else 'DIFFERENT'} rows ({len(separate)} of {len(local)}; every column "
         f"but wall_time, finished_at)", "identical rows"),
        ("kill -9 of the client halfway, then resume",
         f"{'equal' if resumed == local else 'DIFFERENT'} ({at_kill} rows at the kill, {len(resumed)} after; same "
         f"run ids and results)", "equals an uninterrupted run"),
        ("overhead per run against calling the runs directly",
         f"{100 * overhead:+.1f}% (directly {' / '.join(f'{d:.1f}' for d in direct)} s, on 1 worker "
         f"{one_text} s; best of each)", "≤ 5%"),
        ("of which the tool itself (scheduling, transfer, SQLite) per run",
         f"{1000 * between:.1f} ms, {100 * between * len(runs) / inside:.1f}% of a run "
         f"(the rest: the same runs executing in a worker process)", ""),
    ]
    which = f"`benchmarks/{STUDY.name}`" + (" (5 goals a condition)" if quick else "")
    return (f"{which}, {len(runs)} runs, this machine ({os.cpu_count()} cores).\n\n"
            + table(["measure", "result", "target"], rows))


if __name__ == "__main__":
    print(run())
