"""underact2r_study: robustness studies on Dask, results in SQLite, reports from the database.

    underact2r_study run STUDY.yaml --db results.sqlite [--scheduler tcp://host:8786] [--workers N]
    underact2r_study report --db results.sqlite --out DIR

``run`` expands the study file (study.py) into runs, skips those the database already holds, and runs the rest
on a Dask LocalCluster (N worker processes, one thread each, on 127.0.0.1) or on an existing cluster
(--scheduler). Each finished run is written at once, in its own transaction: after Ctrl-C, kill -9 or a lost
worker the same command runs only what is missing. A worker that dies mid-run costs that run only: Dask runs it
again elsewhere (up to 3 times). ``report`` renders the tables and the heat map from the database alone.

Exit codes: 0 done, 1 some runs raised (they stay missing; the errors are printed), 2 a bad argument or study
file, 130 interrupted (what finished is kept).
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
import time
from collections import Counter, defaultdict
from typing import Any

import numpy as np

from underact2r_ros.config import yaml_text
from underact2r_ros.errors import ConfigError
from underact2r_ros.study import db as study_db
from underact2r_ros.study.spec import execute_batch, load_study
from underact2r_ros.version import package_version

EXIT_FAILED, EXIT_BAD_ARGUMENT, EXIT_INTERRUPTED = 1, 2, 130
SCHEDULER_TIMEOUT_S = 10
# The nanny sets these in its workers' environment before they start (distributed.nanny.pre-spawn-environ).
# MALLOC_TRIM_THRESHOLD_ fixes glibc's trim threshold and so turns off its dynamic mmap threshold: with it set, the
# runs' many small short-lived arrays cost 17% more even in a plain process (RESULTS §4e).
# The thread counts stay (one BLAS thread per worker is what a plain single-threaded run uses anyway).
WORKER_ENV_UNSET = ("MALLOC_TRIM_THRESHOLD_",)
# The most runs per task (see task_size). A run lost with its worker costs its batch's rerun, no more.
BATCH = 64
# A task is about TASK_S s of runs once the first results tell what a run costs (the first tasks: FIRST runs each).
# Dask's scheduling and the database's transaction cost a few ms a task, which short runs (10-50 ms on the compiled
# loop) share out; long runs go few to a task, so that a study's last tasks end together.
TASK_S = 0.5
FIRST = 8
# The LocalCluster has no dashboard, so nobody reads its workers' profiler (a sample every 10 ms) or system monitor
# (every 0.5 s); the event loop's tick (every 20 ms) only watches for a blocked loop. Each wakes a worker's event loop,
# which takes the GIL from the runs (RESULTS §4y).
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "5s",
                 "distributed.admin.tick.interval": "1s"}


def task_size(runs: int, seconds: float, most: int) -> int:
    """Runs in the next task, given `runs` runs returned so far that took `seconds` s of their own in all: about
    TASK_S s of them, FIRST before any has returned, between 1 and `most`."""
    if runs <= 0:
        return max(1, min(FIRST, most))
    return max(1, min(most, round(TASK_S * runs / max(seconds, 1e-6))))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="underact2r_study", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a study's missing runs")
    r.add_argument("study", help="the study file (YAML)")
    r.add_argument("--db", required=True, help="SQLite database of results (created if missing)")
    r.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    r.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="LocalCluster worker processes (default: the CPU count)")
    r.add_argument("--quiet", action="store_true", help="no progress line")
    r.add_argument("--batch", type=int, default=BATCH,
                   help=f"the most runs per Dask task, written in one transaction (default {BATCH}; 1 to 10000); "
                        f"tasks are sized to about {TASK_S:g} s of runs")
    r.add_argument("--replace", action="store_true",
                   help="this file replaces a different study stored under the same name (its results are kept)")
    g = sub.add_parser("report", help="render tables and a heat map from a results database")
    g.add_argument("--db", required=True)
    g.add_argument("--out", required=True, help="folder for report.md and heatmap_<study>.png (with matplotlib)")
    g.add_argument("--study", help="only this study (default: every study in the database)")
    return p


class Progress:
    """runs done, runs per second and the ETA, on one stderr line (at most twice a second)."""

    def __init__(self, total: int, done: int, quiet: bool) -> None:
        self.total, self.done, self.quiet = total, done, quiet
        self.t0, self.start_done, self.shown = time.monotonic(), done, 0.0

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.quiet or (not force and now - self.shown < 0.5):
            return
        self.shown = now
        rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        print(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, {rate:.2f} runs/s, "
              f"ETA {eta}   ", end="", file=sys.stderr, flush=True)


def run_study(path: str, db: str, scheduler: str | None = None, workers: int = 1, quiet: bool = False,
              stats: dict | None = None, *, replace: bool = False, batch: int = BATCH) -> int:
    """The ``run`` command as a function: returns the exit code. stats (if given) gets ``runs`` (run now),
    ``cluster_s`` (time to a ready cluster) and ``runs_s`` (from then until the last run was written).
    replace: the study file replaces a different study stored under the same name. batch: the most runs per task
    (see task_size)."""
    t_begin = time.monotonic()
    held: list[Any] = []  # the database and its lock: closed on every way out of this function
    try:
        if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= 10000:
            raise ConfigError("batch", f"must be an integer in [1, 10000], got {batch!r}")
        return _run(path, db, scheduler, workers, quiet, stats, replace, t_begin, held, batch)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_ARGUMENT
    finally:
        for h in reversed(held):
            h.close()


def _run(path: str, db: str, scheduler: str | None, workers: int, quiet: bool, stats: dict | None, replace: bool,
         t_begin: float, held: list[Any], batch: int = BATCH) -> int:
    study = load_study(path)
    if workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {workers}")
    conn = study_db.connect(db)
    held.append(conn)
    held.append(study_db.claim(db))
    stored = study_db.stored_text(conn, study.name)
    if stored is not None and stored != study.text and not replace:
        raise ConfigError("study", f"{db} holds another study named {study.name!r} (a different file): rename "
                                   "this one, give another --db, or pass --replace to make this file that study")
    study_db.record_study(conn, study.name, study.text,
                          [(r.strategy, r.condition, r.goal_index, r.run_id) for r in study.runs])
    done = study_db.done_ids(conn)
    distinct = {r.run_id: r for r in study.runs}  # same inputs, one execution (the report shows each name)
    todo = [r for rid, r in distinct.items() if rid not in done]
    total = len(study.runs)
    shared = f" ({len(distinct)} distinct)" if len(distinct) < total else ""
    print(f"study {study.name}: {total} runs{shared}, {len(distinct) - len(todo)} already in {db}, "
          f"{len(todo)} to run", file=sys.stderr)
    if not todo:
        return 0
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        print("error: running a study needs Dask's distributed scheduler: pip install 'underact2r_ros[study]' "
              "(or pip install 'dask[distributed]')", file=sys.stderr)
        return EXIT_BAD_ARGUMENT

    cluster = None
    client = None
    failed = 0
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                print(f"error: --scheduler: cannot reach {scheduler!r} within {SCHEDULER_TIMEOUT_S} s: "
                      f"{' '.join(str(exc).split())[:300]}", file=sys.stderr)
                return EXIT_BAD_ARGUMENT
        else:
            import dask

            # None unsets a variable of the nanny's (see WORKER_ENV_UNSET); a value the user exported still wins.
            unset = {f"distributed.nanny.pre-spawn-environ.{k}": None for k in WORKER_ENV_UNSET}
            with dask.config.set({**unset, **QUIET_WORKERS}):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
            client = Client(cluster)
        n_workers = max(1, len(client.scheduler_info().get("workers", {})) or workers)
        t_ready = time.monotonic()
        window = max(8, 4 * n_workers)  # batches in flight: enough to keep every worker busy, few to lose
        left = iter(todo)
        progress = Progress(len(distinct), len(distinct) - len(todo), quiet)
        run_s = 0.0  # the own wall time of the runs returned so far (s)

        def cut() -> list:
            return list(itertools.islice(left, task_size(progress.done - progress.start_done, run_s, batch)))

        def submit(chunk):
            # The batch's identity is its task key: a resubmitted batch is the same task, not a second one.
            return client.submit(execute_batch, chunk, key=f"runs-{chunk[0].run_id}-{len(chunk)}", pure=False,
                                 retries=3)

        first = [submit(b) for b in (cut() for _ in range(window)) if b]
        queue = as_completed(first, with_results=False)
        for fut in queue:
            try:
                rows = fut.result()
            except Exception as exc:  # a bug in a run: report it, keep going; the batch's runs stay missing
                failed += 1
                print(f"\nbatch {fut.key} raised: {exc!r}", file=sys.stderr)
            else:
                study_db.write_many(conn, rows)
                progress.done += len(rows)
                run_s += sum(float(r.get("wall_time") or 0.0) for r in rows)
            fut.release()
            nxt = cut()
            if nxt:
                queue.add(submit(nxt))
            progress.tick()
        progress.tick(force=True)
        if not quiet:
            print(file=sys.stderr)
        t_end = time.monotonic()
        print(f"ran {progress.done - progress.start_done} distinct runs in {t_end - t_ready:.1f} s on {n_workers} "
              f"workers (cluster ready after {t_ready - t_begin:.1f} s)", file=sys.stderr)
        if stats is not None:
            stats.update(runs=progress.done - progress.start_done, cluster_s=t_ready - t_begin,
                         runs_s=t_end - t_ready, workers=n_workers)
    except KeyboardInterrupt:
        print("\ninterrupted: the finished runs are in the database; run the same command to resume",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if client is not None:
            try:
                client.close()
            except Exception:  # noqa: BLE001 - closing on the way out
                pass
        if cluster is not None:
            cluster.close()
    return EXIT_FAILED if failed else 0


# ---------------------------------------------------------------------------------------------- report
def _pct(x: float) -> str:
    return f"{100.0 * x:.1f}%"


def percentile(xs, q: float) -> float:
    """The q-th percentile (linear), NaN for no values."""
    return float(np.percentile(np.asarray(xs, dtype=float), q)) if len(xs) else float("nan")


def table(headers, rows) -> str:
    """A markdown table; floats in compact scientific or fixed form (every table of the benchmarks too)."""
    def fmt(v):
        if isinstance(v, float):
            if v != v:
                return "–"
            if v == 0.0:
                return "0"
            return f"{v:.3g}" if 1e-3 <= abs(v) < 1e5 else f"{v:.2e}"
        return str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def summarise(rows: list[dict], order: tuple[list[str], list[str]] = ([], [])) -> tuple[list[str], list[str], dict]:
    """(conditions, strategies, cells[(condition, strategy)] = aggregates); order: the study file's
    (conditions, strategies), others after them as first seen."""
    conds, strats = list(order[0]), list(order[1])
    cells: defaultdict[tuple[str, str], dict[str, Any]] = defaultdict(
        lambda: {"n": 0, "ok": 0, "ok3": 0, "T": [], "e": [], "why": Counter(), "refused": 0, "held": 0})
    for r in sorted(rows, key=lambda r: (r["goal_index"], r["run_id"])):
        if r["condition"] not in conds:
            conds.append(r["condition"])
        if r["strategy"] not in strats:
            strats.append(r["strategy"])
        a = cells[(r["condition"], r["strategy"])]
        a["n"] += 1
        a["ok"] += r["success"]
        a["ok3"] += r["strict_success"]
        a["refused"] += r["outcome"] == "refused"
        a["held"] += bool(r.get("plant_link2_slipped"))  # the plant's own count: link 2 broke away while held
        if r["move_time"] is not None:
            a["T"].append(r["move_time"])
        if r["error_q1"] is not None:
            a["e"].append(max(r["error_q1"], r["error_q2"]))
        if not r["success"]:
            if r["fault_kind"]:
                why = r["fault_kind"]
            elif r["link2_slipped"]:
                why = f"slipped, recovered ({r['recoveries']}x)" if r["outcome"] == "success" else "slipped"
            elif r.get("plant_link2_slipped"):
                why = "held link 2 broke away (truth)"
            else:
                why = "true final error > tolerance"
            a["why"][why] += 1
    return conds, strats, cells


def render(rows: list[dict], title: str = "", order: tuple[list[str], list[str]] = ([], [])) -> str:
    """Markdown: success per strategy over every condition, then per condition and strategy."""
    conds, strats, cells = summarise(rows, order)
    total = [[s, sum(cells[(c, s)]["n"] for c in conds), _pct(sum(cells[(c, s)]["ok"] for c in conds)
                                                              / max(1, sum(cells[(c, s)]["n"] for c in conds)))]
             for s in strats]
    body = []
    for c in conds:
        for s in strats:
            a = cells[(c, s)]
            if not a["n"]:
                continue
            why = ", ".join(f"{w} ({m})" for w, m in a["why"].most_common(3)) or "–"
            body.append([c, s, a["n"], _pct(a["ok"] / a["n"]), _pct(a["ok3"] / a["n"]), a["refused"], a["held"],
                         percentile(a["T"], 50), percentile(a["T"], 95), percentile(a["e"], 50),
                         percentile(a["e"], 95), why])
    parts = [f"## {title}\n" if title else "",
             table(["strategy", "runs", "success"], total), "",
             table(["condition", "strategy", "runs", "success", "success (strict)", "refused",
                    "held link 2 broke away (truth)", "median move s", "p95 move s", "median error rad",
                    "p95 error rad", "fault kinds (count)"], body)]
    return "\n".join(parts)


def heatmap(rows: list[dict], path: str, order: tuple[list[str], list[str]] = ([], [])) -> bool:
    """Success rate per condition and strategy as a PNG; False without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    conds, strats, cells = summarise(rows, order)
    z = [[cells[(c, s)]["ok"] / cells[(c, s)]["n"] if cells[(c, s)]["n"] else math.nan for s in strats]
         for c in conds]
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(strats), 1.2 + 0.32 * len(conds)))
    im = ax.imshow(z, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_xticks(range(len(strats)), strats, rotation=20, ha="right", fontsize=8)
    ax.set_yticks(range(len(conds)), conds, fontsize=8)
    for i in range(len(conds)):
        for j in range(len(strats)):
            if not math.isnan(z[i][j]):
                ax.text(j, i, f"{100 * z[i][j]:.0f}", ha="center", va="center", fontsize=7)
    fig.colorbar(im, ax=ax, label="success")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def study_order(text: str) -> tuple[list[str], list[str]]:
    """(conditions, strategies) in the order the study file (as stored in the database) lists them."""
    try:
        s = yaml_text.parse(text, "stored study")["study"]
        return [str(c) for c in s["conditions"]], [str(k) for k in s["strategies"]]
    except (ConfigError, TypeError, KeyError):
        return [], []


def report(db: str, out: str, study: str | None = None) -> int:
    try:
        conn = study_db.connect_read_only(db)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_ARGUMENT
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        print(f"error: --out: cannot create {out!r}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_ARGUMENT
    texts = dict(conn.execute("SELECT name, text FROM studies"))
    names = study_db.studies(conn) if study is None else [study]
    found = {name: study_db.study_rows(conn, name) for name in names}
    conn.close()
    parts = []
    for name, sub in found.items():
        if not sub:
            if study is not None:
                print(f"error: --study: no runs of {name!r} in {db}", file=sys.stderr)
                return EXIT_BAD_ARGUMENT
            continue
        order = study_order(texts.get(name, ""))
        png = f"heatmap_{name}.png"
        drawn = heatmap(sub, os.path.join(out, png), order)
        if not drawn:
            print(f"warning: no {png}: the heat map needs matplotlib (pip install 'underact2r_ros[plot]')",
                  file=sys.stderr)
        parts.append(render(sub, f"study {name}: {len(sub)} runs", order)
                     + (f"\n\n![success]({png})" if drawn else ""))
    with open(os.path.join(out, "report.md"), "w", encoding="utf-8") as f:
        f.write("\n\n".join(parts) + "\n")
    print(f"wrote {os.path.join(out, 'report.md')}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "run":
        return run_study(args.study, args.db, args.scheduler, args.workers, args.quiet, replace=args.replace,
                         batch=args.batch)
    return report(args.db, args.out, args.study)


if __name__ == "__main__":
    sys.exit(main())
