"""Study results in SQLite (Python's sqlite3): one row per run, written once, in a transaction.

The run's identity is the primary key, so a resumed study can neither lose a row (a run is written when it
finishes, or not at all: a killed writer's transaction rolls back) nor duplicate one (a second write of the
same run is ignored). ``wall_time`` and ``finished_at`` say where and when it ran; every other column is the
run's deterministic result.
"""

from __future__ import annotations

import sqlite3
import time
from typing import Any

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


def connect(path: str) -> sqlite3.Connection:
    conn = sqlite3.connect(path, timeout=30.0)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=FULL")
    conn.execute(f"CREATE TABLE IF NOT EXISTS runs ({', '.join(f'{c} {t}' for c, t in COLUMNS)})")
    conn.execute("CREATE TABLE IF NOT EXISTS studies (name TEXT PRIMARY KEY, text TEXT)")
    conn.commit()
    return conn


def done_ids(conn: sqlite3.Connection) -> set[str]:
    return {r[0] for r in conn.execute("SELECT run_id FROM runs")}


def write(conn: sqlite3.Connection, row: dict[str, Any]) -> bool:
    """Write one finished run in its own transaction; False if it was already there."""
    row = {**row, "finished_at": time.time()}
    with conn:
        cur = conn.execute(f"INSERT INTO runs ({', '.join(NAMES)}) VALUES ({', '.join('?' * len(NAMES))}) "
                           "ON CONFLICT(run_id) DO NOTHING", [row.get(c) for c in NAMES])
    return cur.rowcount == 1


def record_study(conn: sqlite3.Connection, name: str, text: str) -> None:
    with conn:
        conn.execute("INSERT INTO studies (name, text) VALUES (?, ?) ON CONFLICT(name) DO UPDATE SET text = ?",
                     (name, text, text))


def rows(conn: sqlite3.Connection, deterministic: bool = False) -> list[dict[str, Any]]:
    """Every run, ordered by identity; deterministic=True leaves out wall_time and finished_at."""
    cols = [c for c in NAMES if not (deterministic and c in NONDETERMINISTIC)]
    cur = conn.execute(f"SELECT {', '.join(cols)} FROM runs ORDER BY run_id")
    return [dict(zip(cols, r, strict=True)) for r in cur]
