"""The job store: sweep jobs and their results in SQLite, in the service's data directory.

One file, ``jobs.sqlite3``, in write-ahead-log mode: a job's row (its request, status, counts,
times) and one row per finished item (its JSON and its CSV line). A chunk's items and the
job's counts are written in one transaction, so a job stopped at any moment holds whole
chunks only: what is stored is exactly what was finished. Used from the event loop's thread
only (each statement is short; results are read in pages).
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["ACTIVE", "FINISHED", "STATES", "JobRow", "JobStore"]

#: Every status a job can have; ACTIVE ones have work left, FINISHED ones do not.
STATES = ("queued", "running", "done", "cancelled", "failed", "interrupted")
ACTIVE = ("queued", "running")
FINISHED = ("done", "cancelled", "failed", "interrupted")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    client TEXT NOT NULL,
    status TEXT NOT NULL,
    request TEXT NOT NULL,
    total INTEGER NOT NULL,
    done INTEGER NOT NULL DEFAULT 0,
    optimal INTEGER NOT NULL DEFAULT 0,
    infeasible INTEGER NOT NULL DEFAULT 0,
    error INTEGER NOT NULL DEFAULT 0,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    elapsed REAL NOT NULL DEFAULT 0,
    message TEXT,
    columns TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs (status, finished);
CREATE TABLE IF NOT EXISTS items (
    job TEXT NOT NULL,
    idx INTEGER NOT NULL,
    json BLOB NOT NULL,
    csv TEXT NOT NULL,
    PRIMARY KEY (job, idx)
) WITHOUT ROWID;
"""

_COLUMNS = (
    "id, client, status, request, total, done, optimal, infeasible, error, created, started, "
    "finished, elapsed, message, columns"
)


@dataclass(frozen=True)
class JobRow:
    """A job as stored (times in seconds since the epoch, elapsed in s)."""

    id: str
    client: str
    status: str
    request: str
    total: int
    done: int
    optimal: int
    infeasible: int
    error: int
    created: float
    started: float | None
    finished: float | None
    elapsed: float
    message: str | None
    columns: str


class JobStore:
    """Jobs and their items in ``<data_dir>/jobs.sqlite3``.

    Parameters
    ----------
    data_dir : Path
        Created if missing.
    """

    def __init__(self, data_dir: Path) -> None:
        data_dir.mkdir(parents=True, exist_ok=True)
        self.path = data_dir / "jobs.sqlite3"
        self.db = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(_SCHEMA)

    def close(self) -> None:
        self.db.close()

    # -- jobs ---------------------------------------------------------------------------------
    def create(self, job_id: str, client: str, request: str, total: int, columns: str) -> None:
        self.db.execute(
            "INSERT INTO jobs (id, client, status, request, total, created, columns) "
            "VALUES (?, ?, 'queued', ?, ?, ?, ?)",
            (job_id, client, request, total, time.time(), columns),
        )

    def get(self, job_id: str) -> JobRow | None:
        row = self.db.execute(f"SELECT {_COLUMNS} FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else JobRow(*row)

    def with_status(self, *states: str) -> list[JobRow]:
        marks = ",".join("?" * len(states))
        rows = self.db.execute(
            f"SELECT {_COLUMNS} FROM jobs WHERE status IN ({marks}) ORDER BY created", states
        ).fetchall()
        return [JobRow(*r) for r in rows]

    def counts(self) -> dict[str, int]:
        """Jobs by status (every status, 0 when none)."""
        out = dict.fromkeys(STATES, 0)
        for status, n in self.db.execute("SELECT status, COUNT(*) FROM jobs GROUP BY status"):
            out[status] = n
        return out

    def set_status(
        self,
        job_id: str,
        status: str,
        *,
        message: str | None = None,
        started: bool = False,
        elapsed: float | None = None,
    ) -> None:
        now = time.time()
        sets = ["status = ?"]
        args: list[Any] = [status]
        if status in FINISHED:
            sets.append("finished = ?")
            args.append(now)
        else:
            sets.append("finished = NULL")
        if started:
            sets.append("started = COALESCE(started, ?)")
            args.append(now)
        if message is not None:
            sets.append("message = ?")
            args.append(message)
        if elapsed is not None:
            sets.append("elapsed = ?")
            args.append(elapsed)
        args.append(job_id)
        self.db.execute(f"UPDATE jobs SET {', '.join(sets)} WHERE id = ?", args)

    def delete(self, job_id: str) -> None:
        with self._tx():
            self.db.execute("DELETE FROM items WHERE job = ?", (job_id,))
            self.db.execute("DELETE FROM jobs WHERE id = ?", (job_id,))

    def expire(self, before: float) -> int:
        """Remove finished jobs (and their items) finished before ``before``; how many."""
        marks = ",".join("?" * len(FINISHED))
        ids = [
            r[0]
            for r in self.db.execute(
                f"SELECT id FROM jobs WHERE status IN ({marks}) AND finished < ?",
                (*FINISHED, before),
            )
        ]
        for job_id in ids:
            self.delete(job_id)
        return len(ids)

    # -- items --------------------------------------------------------------------------------
    def add_items(
        self,
        job_id: str,
        indexes: Sequence[int],
        items: Sequence[bytes],
        lines: Sequence[str],
        counts: dict[str, int],
        elapsed: float,
    ) -> None:
        """Store a finished chunk and add its counts to the job's, in one transaction."""
        with self._tx():
            self.db.executemany(
                "INSERT OR REPLACE INTO items (job, idx, json, csv) VALUES (?, ?, ?, ?)",
                [(job_id, i, j, c) for i, j, c in zip(indexes, items, lines, strict=True)],
            )
            self.db.execute(
                "UPDATE jobs SET done = done + ?, optimal = optimal + ?, "
                "infeasible = infeasible + ?, error = error + ?, elapsed = ? WHERE id = ?",
                (
                    len(indexes),
                    counts.get("optimal", 0),
                    counts.get("infeasible", 0),
                    counts.get("error", 0),
                    elapsed,
                    job_id,
                ),
            )

    def done_indexes(self, job_id: str) -> set[int]:
        return {r[0] for r in self.db.execute("SELECT idx FROM items WHERE job = ?", (job_id,))}

    def pages(self, job_id: str, column: str, page: int = 500) -> Iterator[list[Any]]:
        """The job's finished items (``json`` or ``csv``) in input order, a page at a time."""
        assert column in ("json", "csv")
        last = -1
        while True:
            rows = self.db.execute(
                f"SELECT idx, {column} FROM items WHERE job = ? AND idx > ? ORDER BY idx LIMIT ?",
                (job_id, last, page),
            ).fetchall()
            if not rows:
                return
            last = rows[-1][0]
            yield [r[1] for r in rows]

    class _Tx:
        def __init__(self, db: sqlite3.Connection) -> None:
            self.db = db

        def __enter__(self) -> None:
            self.db.execute("BEGIN")

        def __exit__(self, exc_type: object, *rest: object) -> None:
            self.db.execute("ROLLBACK" if exc_type is not None else "COMMIT")

    def _tx(self) -> JobStore._Tx:
        return JobStore._Tx(self.db)
