"""Studies: identities, determinism, the database, resume after kill -9, and the same rows on a LocalCluster
and on a separately started scheduler and workers (real processes, loopback only)."""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from underact2r_ros.errors import ConfigError
from underact2r_ros.study import db as study_db
from underact2r_ros.study.cli import FIRST, TASK_S, run_study, task_size
from underact2r_ros.study.cli import main as study_main
from underact2r_ros.study.spec import execute, load_study

ROOT = Path(__file__).resolve().parent.parent

STUDY = f"""
study:
  name: tiny
  rate: 250.0
  strategies:
    recommended: {{params: [{ROOT / "config" / "recommended.yaml"}]}}
    open loop: {{params: [{ROOT / "config" / "recommended.yaml"}], overlay: {{stage2_tracking: open_loop}}}}
  conditions:
    nominal: {{}}
    b1 +10%: {{param: {{b1: 1.1}}}}
    torque noise: {{torque_noise: 0.01}}
  goals:
    list:
      - [0.6283, 0.7854, 3.1416, 0.5236]
      - [0.0, 0.5, 1.0, 0.9]
      - [1.0, -0.4, 0.2, -0.8]
      - [-1.0, 0.3, 0.5, 0.6]
"""


@pytest.fixture()
def study_file(tmp_path):
    p = tmp_path / "tiny.yaml"
    p.write_text(STUDY)
    return p


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The study's rows computed in this process, one run after another: what any execution must give."""
    p = tmp_path_factory.mktemp("ref") / "tiny.yaml"
    p.write_text(STUDY)
    rows = [execute(r) for r in load_study(str(p)).runs]
    return {r["run_id"]: {k: v for k, v in r.items() if k not in study_db.NONDETERMINISTIC} for r in rows}


def _db_rows(path) -> dict:
    conn = study_db.connect(str(path))
    rows = study_db.rows(conn, deterministic=True)
    conn.close()
    return {r["run_id"]: r for r in rows}


def _env():
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["DASK_DISTRIBUTED__WORKER__DAEMON"] = "False"
    return env


def test_identities_are_deterministic_and_change_with_any_input(study_file, tmp_path):
    a = load_study(str(study_file)).runs
    b = load_study(str(study_file)).runs
    assert [r.run_id for r in a] == [r.run_id for r in b]
    assert len({r.run_id for r in a}) == len(a) == 2 * 3 * 4
    other = tmp_path / "other.yaml"
    other.write_text(STUDY.replace("b1: 1.1", "b1: 1.1000001"))
    changed = {r.run_id for r in load_study(str(other)).runs} - {r.run_id for r in a}
    assert len(changed) == 2 * 4  # only the runs of the changed condition
    assert a[0].seed == int(a[0].run_id[:16], 16)
    r1, r2 = execute(a[5]), execute(a[5])
    assert {k: v for k, v in r1.items() if k != "wall_time"} == {k: v for k, v in r2.items() if k != "wall_time"}


@pytest.mark.parametrize("text, field", [
    ("study: {strategies: {a: {}}, conditions: {n: {}}, goals: {random: {count: 0, seed: 1}}}", "count"),
    ("study: {strategies: {a: {}}, conditions: {n: {param: {F9: 1.0}}}, goals: {random: {count: 1, seed: 1}}}",
     "conditions.n.param"),
    ("study: {strategies: {a: {overlay: {gain: -1.0}}}, conditions: {n: {}}, goals: {random: {count: 1, seed: 1}}}",
     "gain"),
    ("study: {strategies: {a: {}}, conditions: {n: {delay: 5.0}}, goals: {random: {count: 1, seed: 1}}}",
     "conditions.n.delay"),
    ("study: {strategies: {a: {}}, conditions: {n: {}}, goals: {list: [[1.0, 2.0]]}}", "goals.list[0]"),
    ("study: {strategies: {a: {}}, conditions: {n: {}}, goals: {random: {count: 1, seed: 1}}, rate: 0.0}", "rate"),
    ("study: {stratgies: {}}", "unknown keys"),
])
def test_bad_study_files_name_the_field(tmp_path, text, field):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=field.replace("[", r"\[")):
        load_study(str(p))
    assert study_main(["run", str(p), "--db", str(tmp_path / "x.sqlite")]) == 2


def test_a_run_is_written_once(tmp_path, study_file):
    conn = study_db.connect(str(tmp_path / "r.sqlite"))
    row = execute(load_study(str(study_file)).runs[0])
    assert study_db.write(conn, row) is True
    assert study_db.write(conn, {**row, "wall_time": 99.0}) is False
    assert conn.execute("SELECT COUNT(*), MAX(wall_time) FROM runs").fetchone() == (1, row["wall_time"])


@pytest.mark.slow
def test_local_cluster_then_resume_after_kill_9_gives_the_uninterrupted_rows(tmp_path, study_file, reference):
    # One run per task: with the default batches the tiny study is three tasks, and on a loaded machine all three
    # could land between two polls, leaving nothing to kill.
    db = tmp_path / "results.sqlite"
    cmd = [sys.executable, "-m", "underact2r_ros.study.cli", "run", str(study_file), "--db", str(db),
           "--workers", "2", "--batch", "1", "--quiet"]
    proc = subprocess.Popen(cmd, env=_env(), start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    n = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if db.exists():
            try:
                n = sqlite3.connect(str(db), timeout=5).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0
            if n >= 6:
                break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.killpg(proc.pid, signal.SIGKILL)  # the client and the cluster it started: nothing gets to clean up
    proc.wait()
    partial = _db_rows(db)
    assert 6 <= len(partial) < len(reference)
    assert all(partial[k] == reference[k] for k in partial)  # what was written is whole and right
    # The same command runs only the missing runs.
    out = subprocess.run(cmd[:-1], env=_env(), capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"{len(partial)} already in" in out.stderr
    final = _db_rows(db)
    assert final == reference  # same run ids, same results, none lost, none twice
    # And the report is rendered from the database alone.
    assert study_main(["report", "--db", str(db), "--out", str(tmp_path / "rep")]) == 0
    text = (tmp_path / "rep" / "report.md").read_text()
    for word in ("b1 +10%", "torque noise", "open loop", "recommended"):
        assert word in text


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_separately_started_scheduler_and_workers_give_the_same_rows_even_losing_a_worker(tmp_path, study_file,
                                                                                            reference):
    bindir = Path(sys.executable).parent
    dask = str(bindir / "dask") if (bindir / "dask").exists() else None
    if dask is None:
        pytest.skip("the dask command line is not installed")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", addr, "--nthreads", "1", "--nworkers", "1",
                                           "--host", "127.0.0.1", "--no-dashboard", "--no-nanny"],
                                          env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          start_new_session=True))
        from distributed import Client

        with Client(addr, timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        db = tmp_path / "remote.sqlite"
        cmd = [sys.executable, "-m", "underact2r_ros.study.cli", "run", str(study_file), "--db", str(db),
               "--scheduler", addr, "--quiet"]
        run = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and run.poll() is None:
            if db.exists():
                try:
                    if sqlite3.connect(str(db), timeout=5).execute("SELECT COUNT(*) FROM runs").fetchone()[0] >= 4:
                        break
                except sqlite3.OperationalError:
                    pass
            time.sleep(0.05)
        os.killpg(procs[1].pid, signal.SIGKILL)  # a worker dies mid-study: its run goes to the other one
        assert run.wait(timeout=300) == 0, run.stderr.read().decode()[-2000:]
        assert _db_rows(db) == reference
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()


def test_the_shipped_example_study_loads():
    study = load_study(str(ROOT / "benchmarks" / "study.study.yaml"))
    assert len(study.runs) == 4 * 30 and {r.condition for r in study.runs} == {"nominal", "F2 -10%", "b1 +10%",
                                                                              "torque noise"}


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "benchmarks").glob("*.study.yaml")))
def test_every_shipped_study_file_loads_and_its_known_effects_reach_the_belief(name):
    """RESULTS.md quotes these files: each must still validate, and a condition the controller is told it
    knows must put its effects into the belief of every run, not only into the plant."""
    study = load_study(str(ROOT / "benchmarks" / name))
    assert study.runs, name
    for r in study.runs:
        if r.plant.Fs1 > 0.0 and "known" in r.condition:
            assert r.model.static1 == r.plant.static1, (name, r.condition)


def test_conditions_set_real_arm_effects_and_a_textbook_arm_keeps_its_identity(tmp_path):
    from underact2r_ros.core.model import ArmParams
    from underact2r_ros.study.spec import arm_inputs

    # Runs on the textbook arm are identified exactly as before the effects existed (old databases resume).
    assert set(arm_inputs(ArmParams())) == {"c1", "c2", "c3", "F1", "F2", "b1", "b2", "l1", "l2"}
    text = STUDY.replace("    torque noise: {torque_noise: 0.01}\n",
                         "    stiction: {effects: {Fs1: 0.39, Fs2: 0.174}}\n"
                         "    tilt known: {effects: {tilt: 0.0044, mass_moments: [0.5, 0.3], gravity_phase: 1.0}, "
                         "controller_knows_effects: true}\n")
    p = tmp_path / "fx.yaml"
    p.write_text(text)
    runs = {(r.strategy, r.condition): r for r in load_study(str(p)).runs if r.goal_index == 0}
    st, tilt = runs[("recommended", "stiction")], runs[("recommended", "tilt known")]
    assert st.plant.static1 == 0.39 and st.model.textbook  # the controller does not know it
    assert tilt.plant.g1 > 0.0 and tilt.model == tilt.plant  # the controller knows it
    assert len({r.run_id for r in runs.values()}) == len(runs)
    row = execute(st)
    assert row["condition"] == "stiction" and row["outcome"] in ("success", "fault", "refused")
    bad = tmp_path / "bad.yaml"
    bad.write_text(STUDY.replace("    torque noise: {torque_noise: 0.01}\n", "    x: {effects: {Fs1: 0.1}}\n"))
    with pytest.raises(ConfigError, match=r"conditions.x.effects: not a physical arm: Fs1: must be >= F1"):
        load_study(str(bad))


# ---------------------------------------------------------------- what a study is, and bad databases
TWINS = f"""
study:
  name: twins
  strategies:
    recommended: {{params: [{ROOT / "config" / "recommended.yaml"}]}}
  conditions:
    nominal: {{}}
    same as nominal: {{param: {{b1: 1.0}}}}
  goals:
    list:
      - [0.6283, 0.7854, 3.1416, 0.5236]
      - [0.0, 0.5, 1.0, 0.9]
"""


def _report(db, out):
    assert study_main(["report", "--db", str(db), "--out", str(out)]) == 0
    return (out / "report.md").read_text()


def test_conditions_with_the_same_inputs_each_get_their_rows_and_the_counts_are_true(tmp_path, capsys):
    f = tmp_path / "twins.yaml"
    f.write_text(TWINS)
    db = tmp_path / "r.sqlite"
    assert study_main(["run", str(f), "--db", str(db), "--workers", "1", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "4 runs (2 distinct), 0 already" in err and "2 to run" in err and "ran 2 distinct runs" in err
    text = _report(db, tmp_path / "rep")
    # Both conditions are in the report, each with its own two runs, and the same results.
    lines = {ln.split("|")[1].strip(): ln for ln in text.splitlines() if ln.startswith("| ") and "recommended" in ln}
    assert {"nominal", "same as nominal"} <= set(lines)
    assert lines["nominal"].split("|")[3:] == lines["same as nominal"].split("|")[3:]
    assert "study twins: 4 runs" in text
    # Renamed, the study reuses every result and reports them under its own name.
    f2 = tmp_path / "renamed.yaml"
    f2.write_text(TWINS.replace("name: twins", "name: twins_renamed"))
    assert study_main(["run", str(f2), "--db", str(db), "--quiet"]) == 0
    assert "4 runs (2 distinct), 2 already" in capsys.readouterr().err
    assert "study twins_renamed: 4 runs" in _report(db, tmp_path / "rep2")


def test_a_different_study_under_a_taken_name_is_refused_unless_replaced(tmp_path, capsys):
    f = tmp_path / "twins.yaml"
    f.write_text(TWINS)
    db = tmp_path / "r.sqlite"
    conn = study_db.connect(str(db))
    study_db.record_study(conn, "twins", "some other study text")
    conn.close()
    assert study_main(["run", str(f), "--db", str(db), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "another study named 'twins'" in err and "--replace" in err and len(err.strip().splitlines()) == 1
    conn = study_db.connect(str(db))
    assert study_db.stored_text(conn, "twins") == "some other study text"  # untouched
    conn.close()
    # The refusal let go of the database: the same process may then replace the study.
    assert study_main(["run", str(f), "--db", str(db), "--workers", "1", "--quiet", "--replace"]) == 0
    conn = study_db.connect(str(db))
    assert study_db.stored_text(conn, "twins") == f.read_text() and len(study_db.study_rows(conn, "twins")) == 4
    conn.close()


def test_a_second_client_on_the_same_database_is_refused(tmp_path, capsys):
    f = tmp_path / "twins.yaml"
    f.write_text(TWINS)
    db = tmp_path / "r.sqlite"
    held = study_db.claim(str(db))
    try:
        assert study_main(["run", str(f), "--db", str(db), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"another underact2r_study run (pid {os.getpid()})" in err and len(err.strip().splitlines()) == 1
    finally:
        held.close()
    # Released (as when that process ends, however it ends): the next run takes the lock.
    study_db.claim(str(db)).close()


def _corrupt_middle(path):
    conn = study_db.connect(str(path))
    conn.executemany("INSERT INTO studies VALUES (?, ?)", [(f"s{k}", "x" * 3000) for k in range(40)])
    conn.commit()
    conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    conn.close()
    data = bytearray(path.read_bytes())
    page = 4096
    for start in range(2 * page, len(data), page):  # every b-tree page's header and cell pointers, from page 3 on
        data[start: start + 24] = os.urandom(24)
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("case", ["random", "mid-page", "folder", "missing folder", "dev null", "not sqlite"])
def test_bad_databases_are_one_line_and_exit_2(tmp_path, capsys, case):
    f = tmp_path / "twins.yaml"
    f.write_text(TWINS)
    db = tmp_path / "r.sqlite"
    if case == "random":
        db.write_bytes(os.urandom(8192))
    elif case == "mid-page":
        _corrupt_middle(db)
    elif case == "folder":
        db.mkdir()
    elif case == "missing folder":
        db = tmp_path / "nowhere" / "r.sqlite"
    elif case == "dev null":
        db = Path("/dev/null")
    else:
        db.write_text("hello, not a database\n" * 200)
    for argv in (["run", str(f), "--db", str(db), "--quiet"], ["report", "--db", str(db), "--out", str(tmp_path)]):
        assert study_main(argv) == 2, (case, argv[0])
        err = capsys.readouterr().err
        assert err.startswith("error: --db") and len(err.strip().splitlines()) == 1, err


def test_a_report_reads_a_database_whose_folder_cannot_be_written(tmp_path, monkeypatch):
    f = tmp_path / "twins.yaml"
    f.write_text(TWINS)
    db = tmp_path / "r.sqlite"
    assert study_main(["run", str(f), "--db", str(db), "--workers", "1", "--quiet"]) == 0
    before = sorted(p.name for p in tmp_path.iterdir())
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if os.path.abspath(p) == str(tmp_path) else real(p, m))
    out = tmp_path / "rep"
    assert "study twins: 4 runs" in _report(db, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*before, "rep"])  # nothing created beside it


@pytest.mark.parametrize("goals, words", [("random: {count: 10000000, seed: 1}", "goals.random.count"),
                                          ("random: {count: 10, seed: -7}", "goals.random.seed"),
                                          ("random: {count: 60000, seed: 1}", "split it")])
def test_oversized_or_bad_goal_sets_are_refused_at_once(tmp_path, capsys, goals, words):
    f = tmp_path / "big.yaml"
    f.write_text(TWINS.split("  goals:")[0] + f"  goals:\n    {goals}\n")
    t0 = time.monotonic()
    assert study_main(["run", str(f), "--db", str(tmp_path / "r.sqlite")]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert time.monotonic() - t0 < 30.0  # refused before expanding anything, not after minutes


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    import underact2r_ros.study.cli as study_cli

    monkeypatch.setattr(study_cli, "SCHEDULER_TIMEOUT_S", 1)  # the same path as 10 s of retries, in one
    f = tmp_path / "twins.yaml"
    f.write_text(TWINS)
    assert study_main(["run", str(f), "--db", str(tmp_path / "r.sqlite"), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: --scheduler") and "Traceback" not in "\n".join(err)


@pytest.mark.parametrize("batch", [0, -3, 10001, 2.5, True])
def test_a_bad_batch_size_is_refused_before_anything_runs(tmp_path, study_file, capsys, batch):
    db = tmp_path / "results.sqlite"
    assert run_study(str(study_file), str(db), workers=1, quiet=True, batch=batch) != 0
    err = capsys.readouterr().err
    assert "batch" in err and "[1, 10000]" in err
    assert not db.exists()


def test_a_task_holds_about_task_s_of_runs_once_their_cost_is_known_and_never_more_than_the_cap():
    assert task_size(0, 0.0, 64) == FIRST and task_size(0, 0.0, 1) == 1  # nothing returned yet
    assert task_size(100, 100 * 0.01, 64) == round(TASK_S / 0.01)       # 10 ms runs: TASK_S of them
    assert task_size(100, 100 * 0.001, 64) == 64                        # the cap
    assert task_size(3, 3 * 5.0, 64) == 1                               # a run longer than TASK_S goes alone
    assert task_size(5, 0.0, 10) == 10                                  # runs that took no time: the cap
