"""The job store: sweep jobs and their results in SQLite, in the service's data directory.

One file, ``jobs.sqlite3``, in write-ahead-log mode: a job's row (its request, status, counts,
times) and one row per finished item (its JSON and its CSV line). A chunk's items and the
job's counts are written in one transaction, so a job stopped at any moment holds whole
chunks only: what is stored is exactly what was finished.

Every statement runs off the event loop: writes on one thread with its own connection,
reads on a few reader threads, each with its own connection (WAL lets them read while a
write is under way, or while another process holds the write lock). Each connection waits
at most ``busy_timeout`` for a lock; past it the call raises ``StoreBusyError``, which the job
routes answer with 503 and Retry-After.

The file is opened with ``auto_vacuum=INCREMENTAL``: deleting jobs hands their pages back to
the file system (``incremental_vacuum``, then a WAL checkpoint that truncates the log). A
file that is not a database (a garbage header, a truncated copy) is moved aside, kept as
``jobs.sqlite3.corrupt-<UTC time>`` for forensics, and a fresh store is started; if that
fails too the store is *unavailable* (``unavailable`` says why): the jobs routes answer 503,
the rest of the service is unaffected.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args

__all__ = [
    "ACTIVE",
    "FILE_NAME",
    "FINISHED",
    "STATES",
    "JobRow",
    "JobStatus",
    "JobStore",
    "StoreBusyError",
    "StoreError",
    "StoreFullError",
    "StoreUnavailableError",
]

logger = logging.getLogger("bilatune.store")

#: Every status a job can have (the one list: the API's schema takes it from here).
JobStatus = Literal["queued", "running", "done", "cancelled", "failed", "interrupted"]
STATES: tuple[str, ...] = get_args(JobStatus)
#: Statuses with work left, and those without.
ACTIVE: tuple[str, ...] = ("queued", "running")
FINISHED: tuple[str, ...] = tuple(s for s in STATES if s not in ACTIVE)

#: The store's file in the data directory.
FILE_NAME = "jobs.sqlite3"
#: Largest WAL kept on disk after a checkpoint (bytes).
JOURNAL_LIMIT = 4 * 1024 * 1024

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
    columns TEXT NOT NULL,
    owner TEXT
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
    "finished, elapsed, message, columns, owner"
)

T = TypeVar("T")


class StoreError(Exception):
    """The store could not answer; ``reason`` says why (for people)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class StoreBusyError(StoreError):
    """Another connection (another process) held the store's lock past the busy timeout."""


class StoreFullError(StoreError):
    """The store is at its size cap, or the disk is full."""


class StoreUnavailableError(StoreError):
    """The store is not open (it could not be created) or its file failed (I/O)."""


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
    owner: str | None = None


def _classify(e: sqlite3.Error) -> StoreError:
    """The store's error for an SQLite one."""
    name = getattr(e, "sqlite_errorname", "")
    text = str(e)
    if name.startswith(("SQLITE_BUSY", "SQLITE_LOCKED")) or "locked" in text:
        return StoreBusyError(f"the job store is locked by another connection ({text})")
    if name.startswith("SQLITE_FULL") or "full" in text:
        return StoreFullError(f"the job store's disk is full ({text})")
    return StoreUnavailableError(f"the job store failed: {text}")


def _corrupt(e: sqlite3.Error) -> bool:
    """Whether the error says the file is not a (sound) database."""
    name = getattr(e, "sqlite_errorname", "")
    return name.startswith(("SQLITE_NOTADB", "SQLITE_CORRUPT")) or (
        not isinstance(e, sqlite3.OperationalError)
        and ("not a database" in str(e) or "malformed" in str(e))
    )


class JobStore:
    """Jobs and their items in ``<data_dir>/jobs.sqlite3``, every access off the event loop.

    Parameters
    ----------
    data_dir : Path
        Created if missing.
    busy_timeout : float
        Longest wait for a lock another connection holds (s); past it, ``StoreBusyError``.
    readers : int
        Reader threads (count), each with its own connection.

    Notes
    -----
    ``await store.open()`` before use; the other coroutines raise ``StoreUnavailableError`` while
    the store is not open (``unavailable`` says why).
    """

    def __init__(self, data_dir: Path, *, busy_timeout: float = 2.0, readers: int = 2) -> None:
        self.data_dir = data_dir
        self.path = data_dir / FILE_NAME
        self.busy_timeout = busy_timeout
        #: Why the store is not open (None once it is).
        self.unavailable: str | None = "the job store is not open yet"
        #: Where a corrupt file was moved at the last open (None if none was).
        self.moved_aside: Path | None = None
        #: Writes submitted and not yet answered (count): queued, running or waiting on a lock.
        self.writes_pending = 0
        self._local = threading.local()
        self._conns: list[sqlite3.Connection] = []
        self._conns_lock = threading.Lock()
        self._writer = ThreadPoolExecutor(1, thread_name_prefix="bilatune-store-write")
        self._readers = ThreadPoolExecutor(readers, thread_name_prefix="bilatune-store-read")

    # -- threads and connections --------------------------------------------------------------
    def _connect(self) -> sqlite3.Connection:
        db: sqlite3.Connection | None = getattr(self._local, "db", None)
        if db is None:
            db = sqlite3.connect(
                self.path,
                isolation_level=None,
                timeout=self.busy_timeout,
                check_same_thread=False,  # closed by close(), once the threads are idle
            )
            db.execute(f"PRAGMA busy_timeout = {int(self.busy_timeout * 1000)}")
            db.execute("PRAGMA synchronous=NORMAL")
            self._local.db = db
            with self._conns_lock:
                self._conns.append(db)
        return db

    async def _call(self, pool: ThreadPoolExecutor, fn: Callable[[sqlite3.Connection], T]) -> T:
        if self.unavailable is not None:
            raise StoreUnavailableError(self.unavailable)

        def run() -> T:
            try:
                return fn(self._connect())
            except sqlite3.Error as e:
                raise _classify(e) from e

        return await asyncio.get_running_loop().run_in_executor(pool, run)

    async def _write(self, fn: Callable[[sqlite3.Connection], T]) -> T:
        self.writes_pending += 1
        try:
            return await self._call(self._writer, fn)
        finally:
            self.writes_pending -= 1

    async def _read(self, fn: Callable[[sqlite3.Connection], T]) -> T:
        return await self._call(self._readers, fn)

    # -- life cycle ---------------------------------------------------------------------------
    async def open(self) -> bool:
        """Open (or create) the store; a corrupt file is moved aside and a fresh one made.

        Returns
        -------
        bool
            True when open; False when it is unavailable (``unavailable`` says why).
        """
        loop = asyncio.get_running_loop()
        reason = await loop.run_in_executor(self._writer, self._open)
        self.unavailable = reason
        return reason is None

    def _open(self) -> str | None:
        """In the writer thread: open, recover from a corrupt file; the reason it failed."""
        try:
            self.data_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            logger.error("job store unavailable: cannot create %s: %s", self.data_dir, e)
            return f"cannot create the data directory {str(self.data_dir)!r}: {e.strerror or e}"
        try:
            self._prepare(self._connect())
            return None
        except sqlite3.Error as e:
            self._drop_connection()
            if not _corrupt(e):
                logger.error("job store unavailable: %s: %s", self.path, e)
                return f"cannot open the job store {str(self.path)!r}: {e}"
            corrupt_error = e
        aside = self._move_aside()
        if aside is None:
            return f"the job store {str(self.path)!r} is corrupt and could not be moved aside"
        self.moved_aside = aside
        logger.error(
            "the job store %s was corrupt (%s): moved aside to %s; starting a fresh one",
            self.path,
            corrupt_error,
            aside,
        )
        try:
            self._prepare(self._connect())
            return None
        except sqlite3.Error as e:
            self._drop_connection()
            logger.error("job store unavailable: a fresh store failed too: %s", e)
            return f"a fresh job store {str(self.path)!r} could not be made: {e}"

    @staticmethod
    def _prepare(db: sqlite3.Connection) -> None:
        # auto_vacuum must be chosen before the first table; an older file is converted once
        if db.execute("PRAGMA auto_vacuum").fetchone()[0] != 2:
            db.execute("PRAGMA auto_vacuum=INCREMENTAL")
            if db.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0]:
                try:  # rewrites the file: it needs its size again in free space
                    db.execute("VACUUM")
                except sqlite3.OperationalError as e:
                    logger.warning("job store kept as it is (space not handed back): %s", e)
        db.execute("PRAGMA journal_mode=WAL")
        db.execute(f"PRAGMA journal_size_limit = {JOURNAL_LIMIT}")
        db.executescript(_SCHEMA)
        columns = {r[1] for r in db.execute("PRAGMA table_info(jobs)")}
        if "owner" not in columns:  # a store of an earlier version
            db.execute("ALTER TABLE jobs ADD COLUMN owner TEXT")

    def _drop_connection(self) -> None:
        db: sqlite3.Connection | None = getattr(self._local, "db", None)
        if db is not None:
            with self._conns_lock:
                self._conns.remove(db)
            with contextlib.suppress(sqlite3.Error):
                db.close()
            self._local.db = None

    def _move_aside(self) -> Path | None:
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        aside = self.path.with_name(f"{self.path.name}.corrupt-{stamp}")
        try:
            os.replace(self.path, aside)
            for suffix in ("-wal", "-shm"):
                side = self.path.with_name(self.path.name + suffix)
                if side.exists():
                    os.replace(side, aside.with_name(aside.name + suffix))
        except OSError as e:
            logger.error("could not move the corrupt job store %s aside: %s", self.path, e)
            return None
        return aside

    async def close(self) -> None:
        """Wait for the statements under way, then close every connection."""
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(None, self._shutdown)

    def _shutdown(self) -> None:
        self.unavailable = "the job store is closed"  # new calls fail at once
        self._writer.shutdown(wait=True)
        self._readers.shutdown(wait=True)
        with self._conns_lock:
            for db in self._conns:
                with contextlib.suppress(sqlite3.Error):
                    db.close()
            self._conns.clear()

    # -- jobs ---------------------------------------------------------------------------------
    async def create(
        self,
        job_id: str,
        client: str,
        request: str,
        total: int,
        columns: str,
        *,
        owner: str | None = None,
    ) -> JobRow:
        """Store a new queued job; returns its row."""
        now = time.time()

        def run(db: sqlite3.Connection) -> None:
            db.execute(
                "INSERT INTO jobs (id, client, status, request, total, created, columns, owner) "
                "VALUES (?, ?, 'queued', ?, ?, ?, ?, ?)",
                (job_id, client, request, total, now, columns, owner),
            )

        await self._write(run)
        return JobRow(
            job_id, client, "queued", request, total, 0, 0, 0, 0, now, None, None, 0.0, None,
            columns, owner,
        )  # fmt: skip

    async def get(self, job_id: str) -> JobRow | None:
        def run(db: sqlite3.Connection) -> JobRow | None:
            row = db.execute(f"SELECT {_COLUMNS} FROM jobs WHERE id = ?", (job_id,)).fetchone()
            return None if row is None else JobRow(*row)

        return await self._read(run)

    async def with_status(self, *states: str) -> list[JobRow]:
        marks = ",".join("?" * len(states))

        def run(db: sqlite3.Connection) -> list[JobRow]:
            rows = db.execute(
                f"SELECT {_COLUMNS} FROM jobs WHERE status IN ({marks}) ORDER BY created", states
            ).fetchall()
            return [JobRow(*r) for r in rows]

        return await self._read(run)

    async def counts(self) -> dict[str, int]:
        """Jobs by status (every status, 0 when none)."""

        def run(db: sqlite3.Connection) -> dict[str, int]:
            out = dict.fromkeys(STATES, 0)
            for status, n in db.execute("SELECT status, COUNT(*) FROM jobs GROUP BY status"):
                out[status] = n
            return out

        return await self._read(run)

    # Not factored: alike in shape only (a keyword list).
    async def set_status(
        self,
        job_id: str,
        status: str,
        *,
        message: str | None = None,
        started: bool = False,
        elapsed: float | None = None,
    ) -> None:
        """Set a job's status and its message (None clears it: a message belongs to a
        status); a finished status stamps the finish time."""
        assert status in STATES, status
        now = time.time()
        sets = ["status = ?", "message = ?"]
        args: list[Any] = [status, message]
        if status in FINISHED:
            sets.append("finished = ?")
            args.append(now)
        else:
            sets.append("finished = NULL")
        if started:
            sets.append("started = COALESCE(started, ?)")
            args.append(now)
        if elapsed is not None:
            sets.append("elapsed = ?")
            args.append(elapsed)
        args.append(job_id)
        sql = f"UPDATE jobs SET {', '.join(sets)} WHERE id = ?"
        await self._write(lambda db: db.execute(sql, args))

    async def delete(self, job_id: str) -> bool:
        """Remove a job and its items, and hand the space back; False if there was none."""

        def run(db: sqlite3.Connection) -> bool:
            with _tx(db):
                db.execute("DELETE FROM items WHERE job = ?", (job_id,))
                gone = db.execute("DELETE FROM jobs WHERE id = ?", (job_id,)).rowcount
            _reclaim(db)
            return bool(gone)

        return await self._write(run)

    async def expire(self, before: float) -> int:
        """Remove finished jobs (and their items) finished before ``before``; how many."""
        marks = ",".join("?" * len(FINISHED))

        def run(db: sqlite3.Connection) -> int:
            ids = [
                r[0]
                for r in db.execute(
                    f"SELECT id FROM jobs WHERE status IN ({marks}) AND finished < ?",
                    (*FINISHED, before),
                ).fetchall()
            ]
            for job_id in ids:
                with _tx(db):
                    db.execute("DELETE FROM items WHERE job = ?", (job_id,))
                    db.execute("DELETE FROM jobs WHERE id = ?", (job_id,))
            if ids:
                _reclaim(db)
            return len(ids)

        return await self._write(run)

    async def size(self) -> int:
        """Bytes the store's pages hold (free pages not counted)."""

        def run(db: sqlite3.Connection) -> int:
            pages = db.execute("PRAGMA page_count").fetchone()[0]
            free = db.execute("PRAGMA freelist_count").fetchone()[0]
            page: int = db.execute("PRAGMA page_size").fetchone()[0]
            return int((pages - free) * page)

        return await self._read(run)

    # -- items --------------------------------------------------------------------------------
    async def add_items(
        self,
        job_id: str,
        indexes: Sequence[int],
        items: Sequence[bytes],
        lines: Sequence[str],
        counts: dict[str, int],
        elapsed: float,
    ) -> None:
        """Store a finished chunk and add its counts to the job's, in one transaction."""
        rows = [(job_id, i, j, c) for i, j, c in zip(indexes, items, lines, strict=True)]

        def run(db: sqlite3.Connection) -> None:
            with _tx(db):
                db.executemany(
                    "INSERT OR REPLACE INTO items (job, idx, json, csv) VALUES (?, ?, ?, ?)", rows
                )
                db.execute(
                    "UPDATE jobs SET done = done + ?, optimal = optimal + ?, "
                    "infeasible = infeasible + ?, error = error + ?, elapsed = ? WHERE id = ?",
                    (
                        len(rows),
                        counts.get("optimal", 0),
                        counts.get("infeasible", 0),
                        counts.get("error", 0),
                        elapsed,
                        job_id,
                    ),
                )

        await self._write(run)

    async def done_indexes(self, job_id: str) -> set[int]:
        def run(db: sqlite3.Connection) -> set[int]:
            return {r[0] for r in db.execute("SELECT idx FROM items WHERE job = ?", (job_id,))}

        return await self._read(run)

    async def page(
        self, job_id: str, column: Literal["json", "csv"], after: int, limit: int
    ) -> tuple[int, list[Any]]:
        """Up to ``limit`` finished items (``json`` or ``csv``) after index ``after``, in
        input order, and the index of the last one (``after`` if none)."""
        assert column in ("json", "csv")
        sql = f"SELECT idx, {column} FROM items WHERE job = ? AND idx > ? ORDER BY idx LIMIT ?"

        def run(db: sqlite3.Connection) -> tuple[int, list[Any]]:
            rows = db.execute(sql, (job_id, after, limit)).fetchall()
            return (rows[-1][0] if rows else after), [r[1] for r in rows]

        return await self._read(run)


@contextlib.contextmanager
def _tx(db: sqlite3.Connection) -> Any:
    db.execute("BEGIN IMMEDIATE")
    try:
        yield
        db.execute("COMMIT")
    except BaseException:
        with contextlib.suppress(sqlite3.Error):  # no transaction left to roll back
            db.execute("ROLLBACK")
        raise


def _reclaim(db: sqlite3.Connection) -> None:
    """Hand freed pages back to the file system: the file shrinks at the checkpoint."""
    # executescript steps the pragma to its end; execute() would free a single page
    db.executescript("PRAGMA incremental_vacuum;")
    with contextlib.suppress(sqlite3.OperationalError):  # a reader holds the log: next time
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
