"""Study results in SQLite (Python's sqlite3): one row per run, written once, in a transaction.

The run's identity (a hash of its inputs) is the primary key, so a resumed study can neither lose a row (a run is
written when it finishes, or not at all: a killed writer's transaction rolls back) nor duplicate one (a second
write of the same run is ignored). ``wall_time`` and ``finished_at`` say where and when it ran; every other column
is the run's deterministic result.

Execution is content-addressed: two conditions (or studies) with the same inputs share one result. What a study
*is* lives beside it, in ``members``: one row per (study, strategy, condition, goal) naming its run, so that the
report shows every condition of the study under its own name, and a renamed study reports what it reused.

Opening is checked: a path that is a folder, not a regular file, not a database, damaged, or not writable is a
``ConfigError`` naming ``--db`` and why, never a traceback. Reports open the file read-only (and immutable when
its folder cannot be written, as on a read-only mount).
"""

from __future__ import annotations

import os
import sqlite3
import time
from collections.abc import Iterable
from typing import Any

from underact2r_ros.errors import ConfigError

COLUMNS = (
    ("run_id", "TEXT PRIMARY KEY"), ("study", "TEXT"), ("strategy", "TEXT"), ("condition", "TEXT"),
    ("goal_index", "INTEGER"), ("start_q1", "REAL"), ("start_q2", "REAL"), ("goal_q1", "REAL"),
    ("goal_q2", "REAL"), ("seed", "TEXT"), ("outcome", "TEXT"), ("fault_kind", "TEXT"), ("reason", "TEXT"),
    ("error_q1", "REAL"), ("error_q2", "REAL"), ("success", "INTEGER"), ("strict_success", "INTEGER"),
    ("move_time", "REAL"), ("link2_slipped", "INTEGER"), ("plant_link2_slipped", "INTEGER"),
    ("recoveries", "INTEGER"), ("legs", "INTEGER"), ("stage_times", "TEXT"), ("wall_time", "REAL"),
    ("finished_at", "REAL"),
)
NAMES = tuple(c for c, _ in COLUMNS)
# Columns that depend on where and when a run executed, not on its inputs.
NONDETERMINISTIC = ("wall_time", "finished_at")


MEMBERS = "members (study TEXT, strategy TEXT, condition TEXT, goal_index INTEGER, run_id TEXT, " \
          "PRIMARY KEY (study, strategy, condition, goal_index))"


def _check_path(path: str, must_exist: bool) -> None:
    if os.path.isdir(path):
        raise ConfigError("--db", f"{path!r} is a folder, not a database file")
    if os.path.exists(path):
        if not os.path.isfile(path):
            raise ConfigError("--db", f"{path!r} is not a regular file")
    elif must_exist:
        raise ConfigError("--db", f"{path!r} does not exist")
    else:
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise ConfigError("--db", f"folder {folder!r} does not exist")


def _checked(conn: sqlite3.Connection, path: str) -> sqlite3.Connection:
    """The database is sound: sqlite's own quick check (a damaged page is found here, not mid-study)."""
    try:
        verdict = conn.execute("PRAGMA quick_check").fetchone()[0]
    except sqlite3.DatabaseError as exc:
        conn.close()
        raise ConfigError("--db", f"{path!r} is not a usable SQLite database: {exc}") from None
    if verdict != "ok":
        conn.close()
        raise ConfigError("--db", f"{path!r} is damaged (sqlite quick_check: {str(verdict)[:200]})")
    return conn


def connect(path: str) -> sqlite3.Connection:
    """Open (or create) the results database for writing."""
    _check_path(path, must_exist=False)
    try:
        conn = sqlite3.connect(path, timeout=30.0)
        _checked(conn, path)
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=FULL")
        conn.execute(f"CREATE TABLE IF NOT EXISTS runs ({', '.join(f'{c} {t}' for c, t in COLUMNS)})")
        conn.execute("CREATE TABLE IF NOT EXISTS studies (name TEXT PRIMARY KEY, text TEXT)")
        conn.execute(f"CREATE TABLE IF NOT EXISTS {MEMBERS}")
        conn.commit()
    except sqlite3.Error as exc:
        raise ConfigError("--db", f"cannot write {path!r}: {exc}") from None
    return conn


def connect_read_only(path: str) -> sqlite3.Connection:
    """Open an existing results database for reading only (a report): nothing is created or changed."""
    _check_path(path, must_exist=True)
    uri = "file:" + os.path.abspath(path).replace("?", "%3f").replace("#", "%23")
    # A WAL database needs its -shm file; where the folder cannot be written, read it as immutable.
    mode = "?mode=ro" if os.access(os.path.dirname(os.path.abspath(path)), os.W_OK) else "?immutable=1"
    try:
        conn = _checked(sqlite3.connect(uri + mode, uri=True, timeout=30.0), path)
        conn.execute("SELECT 1 FROM runs LIMIT 1")
    except sqlite3.Error as exc:
        raise ConfigError("--db", f"{path!r} is not a results database: {exc}") from None
    return conn


def claim(path: str) -> Any:
    """One writer per database: an exclusive lock on ``<db>.lock``, held while the returned file stays open (the
    kernel drops it when the process ends, however it ends). A second ``run`` on the same database is refused:
    two clients would both execute every run."""
    import fcntl

    try:
        f = open(path + ".lock", "a+", encoding="utf-8")  # noqa: SIM115 - held for the process's run
    except OSError as exc:
        raise ConfigError("--db", f"cannot create the lock {path + '.lock'!r}: {exc.strerror}") from None
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        who = f.read().strip() or "another process"
        f.close()
        raise ConfigError("--db", f"another underact2r_study run ({who}) is writing {path!r}: wait for it to "
                                  "finish, or give this one another --db") from None
    f.truncate(0)
    f.write(f"pid {os.getpid()}")
    f.flush()
    return f


def done_ids(conn: sqlite3.Connection) -> set[str]:
    return {r[0] for r in conn.execute("SELECT run_id FROM runs")}


def write(conn: sqlite3.Connection, row: dict[str, Any]) -> bool:
    """Write one finished run in its own transaction; False if it was already there."""
    return write_many(conn, [row]) == 1


def write_many(conn: sqlite3.Connection, rows: list[dict[str, Any]]) -> int:
    """Write finished runs in one transaction (one sync to disk for all); how many were new."""
    now = time.time()
    new = 0
    with conn:
        for row in rows:
            row = {**row, "finished_at": now}
            cur = conn.execute(f"INSERT INTO runs ({', '.join(NAMES)}) VALUES ({', '.join('?' * len(NAMES))}) "
                               "ON CONFLICT(run_id) DO NOTHING", [row.get(c) for c in NAMES])
            new += cur.rowcount == 1
    return new


def stored_text(conn: sqlite3.Connection, name: str) -> str | None:
    row = conn.execute("SELECT text FROM studies WHERE name = ?", (name,)).fetchone()
    return None if row is None else str(row[0])


def record_study(conn: sqlite3.Connection, name: str, text: str,
                 members: Iterable[tuple[str, str, int, str]] = ()) -> None:
    """Store the study's text and what it is: (strategy, condition, goal_index, run_id) for each of its runs,
    replacing what was stored under that name, in one transaction."""
    with conn:
        conn.execute("INSERT INTO studies (name, text) VALUES (?, ?) ON CONFLICT(name) DO UPDATE SET text = ?",
                     (name, text, text))
        conn.execute("DELETE FROM members WHERE study = ?", (name,))
        conn.executemany("INSERT INTO members VALUES (?, ?, ?, ?, ?)", ((name, *m) for m in members))


def study_rows(conn: sqlite3.Connection, name: str) -> list[dict[str, Any]]:
    """Every finished run of study `name`, one per (strategy, condition, goal) under the study's own names (a
    result shared with another condition or study appears under each). A database written before ``members``
    existed gives its runs as written."""
    have = conn.execute("SELECT 1 FROM sqlite_master WHERE name = 'members'").fetchone()
    if not have or not conn.execute("SELECT 1 FROM members WHERE study = ? LIMIT 1", (name,)).fetchone():
        return [r for r in rows(conn) if r["study"] == name]
    own = ("study", "strategy", "condition", "goal_index")
    cols = [f"m.{c}" if c in own else f"r.{c}" for c in NAMES]
    cur = conn.execute(f"SELECT {', '.join(cols)} FROM members m JOIN runs r ON r.run_id = m.run_id "
                       "WHERE m.study = ? ORDER BY m.goal_index, m.strategy, m.condition", (name,))
    return [dict(zip(NAMES, r, strict=True)) for r in cur]


def studies(conn: sqlite3.Connection) -> list[str]:
    """The names of every study in the database (stored, or only in old rows)."""
    names = {r[0] for r in conn.execute("SELECT name FROM studies")}
    return sorted(names | {r[0] for r in conn.execute("SELECT DISTINCT study FROM runs")})


def rows(conn: sqlite3.Connection, deterministic: bool = False) -> list[dict[str, Any]]:
    """Every run, ordered by identity; deterministic=True leaves out wall_time and finished_at."""
    cols = [c for c in NAMES if not (deterministic and c in NONDETERMINISTIC)]
    cur = conn.execute(f"SELECT {', '.join(cols)} FROM runs ORDER BY run_id")
    return [dict(zip(cols, r, strict=True)) for r in cur]
