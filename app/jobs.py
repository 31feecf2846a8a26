"""Sweeps in chunks: the synchronous stream of POST /v1/sweep and the jobs of /v1/sweeps.

A sweep is cut into chunks of ``chunk_size`` stiffnesses. Chunks run where the ``Chunks``
executor sends them: the local pool (``LocalChunks``: bulk jobs, within the sweep share of
the workers, round-robin by client) or a Dask cluster (``DaskChunks``, when
``BILATUNE_DASK_SCHEDULER`` is set; the local workers then serve short requests only).

``JobManager`` runs the jobs: each is a task that solves the job's missing items chunk by
chunk and stores each finished chunk (``store.JobStore``). Cancelling a job stops its chunks
at once (the workers are told, and are free within one step); shutting the service down
stops every job, marks it interrupted, and the next start resumes it where it stopped
(``resume_jobs``), or leaves it interrupted.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import json
import logging
import secrets
import time
from collections import deque
from collections.abc import AsyncIterator, Hashable, Iterable, Sequence
from typing import Any, Protocol

from ..solver.io import CSV_COLUMNS, CSV_DFF_COLUMNS
from ..solver.options import TuneOptions, kc_values
from .errors import ApiError
from .store import ACTIVE, FINISHED, JobRow, JobStore
from .workers import FairQueue, SolverPool, _reply, run_job

__all__ = [
    "Chunk",
    "Chunks",
    "DaskChunks",
    "JobManager",
    "LocalChunks",
    "columns_for",
    "ordered_chunks",
    "split",
]

logger = logging.getLogger("bilatune.jobs")

#: A chunk's outcome: status counts, each item's JSON, each item's CSV line (or None).
Chunk = tuple[dict[str, int], list[bytes], list[str] | None]
#: A chunk that lost its worker is tried this many times before its job fails.
CHUNK_TRIES = 3


def columns_for(options: dict[str, Any]) -> list[str]:
    """The CSV columns of a sweep with these options (DFF columns when DFF is possible)."""
    extra = CSV_DFF_COLUMNS if options.get("scheme", "fp") in ("dff", "auto") else ()
    return [*CSV_COLUMNS, *extra]


def split(values: Sequence[Any], size: int) -> list[list[Any]]:
    """Contiguous chunks of at most ``size``."""
    return [list(values[i : i + size]) for i in range(0, len(values), size)]


class Chunks(Protocol):
    """Where sweep chunks run."""

    name: str

    @property
    def slots(self) -> int:
        """Chunks that can run at once."""
        ...

    async def run(
        self,
        kcs: list[float],
        options: dict[str, Any],
        columns: list[str] | None,
        client: Hashable,
        gone: list[Any] | None = None,
        *,
        joined: bool = False,
    ) -> Chunk: ...


class LocalChunks:
    """Chunks on the local pool, as bulk jobs (see ``SolverPool``)."""

    name = "local"

    def __init__(self, pool: SolverPool, time_limit: float) -> None:
        self.pool = pool
        self.time_limit = time_limit

    @property
    def slots(self) -> int:
        return self.pool.bulk_slots

    async def run(
        self,
        kcs: list[float],
        options: dict[str, Any],
        columns: list[str] | None,
        client: Hashable,
        gone: list[Any] | None = None,
        *,
        joined: bool = False,
    ) -> Chunk:
        out: Chunk = await self.pool.run(
            "chunk",
            {"kcs": kcs, "options": options, "columns": columns, "joined": joined},
            timeout=self.time_limit,
            bulk=True,
            client=client,
            gone=gone,
        )
        return out


class DaskChunks:
    """Chunks on a Dask cluster: as many at once as it has worker threads, round-robin by
    client among the waiting ones."""

    name = "dask"

    def __init__(self, address: str) -> None:
        self.address = address
        self.client: Any = None
        self._slots = 1
        self._busy = 0
        self._waiting = FairQueue()

    async def start(self) -> None:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - the extra is in dev
            raise RuntimeError(
                "BILATUNE_DASK_SCHEDULER needs the dask extra: pip install 'bilatune[dask]'"
            ) from None
        self.client = await Client(  # type: ignore[no-untyped-call]
            self.address, asynchronous=True, timeout="10s"
        )
        # each Dask worker builds and warms its solvers as a local worker does
        await self.client.run(_warm)
        info = self.client.scheduler_info()
        self._slots = max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))
        logger.info("job chunks on the Dask cluster %s (%d threads)", self.address, self._slots)

    async def close(self) -> None:
        if self.client is not None:
            await self.client.close()

    @property
    def slots(self) -> int:
        return self._slots

    async def run(
        self,
        kcs: list[float],
        options: dict[str, Any],
        columns: list[str] | None,
        client: Hashable,
        gone: list[Any] | None = None,
        *,
        joined: bool = False,
    ) -> Chunk:
        loop = asyncio.get_running_loop()
        turn: asyncio.Future[None] = loop.create_future()
        if self._busy < self._slots and not self._waiting:
            self._busy += 1
        else:
            self._waiting.push(client, turn)
            try:
                await turn
            except asyncio.CancelledError:
                if turn.done() and not turn.cancelled():
                    self._next()
                else:
                    self._waiting.remove(client, turn)
                raise
        try:
            payload = {"kcs": kcs, "options": options, "columns": columns, "joined": joined}
            fut = self.client.submit(run_job, "chunk", payload, pure=False)
            try:
                reply = await fut
            except asyncio.CancelledError:
                done = fut.cancel()
                if inspect.isawaitable(done):
                    with contextlib.suppress(Exception):
                        await done
                raise
            out: Chunk = _reply("chunk", reply)
            return out
        finally:
            self._next()

    def _next(self) -> None:
        while self._waiting:
            turn = self._waiting.pop()
            if not turn.done():
                turn.set_result(None)
                return
        self._busy -= 1


def _warm() -> None:
    from .. import solver

    solver.warmup()


async def ordered_chunks(
    chunks: Chunks,
    batches: Iterable[list[float]],
    options: dict[str, Any],
    client: Hashable,
    gone: list[Any] | None = None,
    *,
    window: int,
) -> AsyncIterator[Chunk]:
    """The chunks' outcomes in order, at most ``window`` chunks ahead of the reader (so a
    reader that stops reading stops the work); closing the iterator cancels what is ahead.

    Each outcome's items come joined, one JSON text a chunk (``item,item,...``): a reader that
    stalls then holds a few large buffers, which the allocator hands back when they are freed,
    not thousands of small ones interleaved with the server's other objects."""
    pending: deque[asyncio.Task[Chunk]] = deque()
    todo = iter(batches)

    def more() -> None:
        batch = next(todo, None)
        if batch is not None:
            work = chunks.run(batch, options, None, client, gone, joined=True)
            pending.append(asyncio.ensure_future(work))

    try:
        for _ in range(max(1, window)):
            more()
        while pending:
            outcome = await pending[0]
            pending.popleft()
            more()
            yield outcome
    finally:
        for t in pending:
            t.cancel()
        if pending:
            await asyncio.gather(*pending, return_exceptions=True)


def _iso(t: float | None) -> str | None:
    if t is None:
        return None
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(t)) + f".{int(t % 1 * 1000):03d}Z"


class _Run:
    """A job's task and what its progress estimate needs."""

    def __init__(self, task: asyncio.Task[None], done: int, elapsed: float) -> None:
        self.task = task
        self.t0 = time.monotonic()
        self.done0 = done
        self.elapsed0 = elapsed
        self.stopping = False


class JobManager:
    """Sweep jobs: submitted, run chunk by chunk, stored, cancelled, resumed, expired.

    Parameters
    ----------
    store : JobStore
        Where jobs and results live.
    chunks : Chunks
        Where chunks run.
    chunk_size : int
        Stiffnesses per chunk.
    max_jobs : int
        Jobs queued or running at once; beyond, 503.
    retention : float
        Time finished jobs are kept (s).
    resume : bool
        Resume interrupted jobs at start-up.
    """

    def __init__(
        self,
        store: JobStore,
        chunks: Chunks,
        *,
        chunk_size: int,
        max_jobs: int,
        retention: float,
        resume: bool,
    ) -> None:
        self.store = store
        self.chunks = chunks
        self.chunk_size = chunk_size
        self.max_jobs = max_jobs
        self.retention = retention
        self.resume = resume
        self.chunks_run = 0
        self._runs: dict[str, _Run] = {}
        self._expiry: asyncio.Task[None] | None = None

    # -- life cycle ---------------------------------------------------------------------------
    def start(self) -> None:
        """Recover the jobs a shutdown or a crash left, and start the retention sweeper."""
        for row in self.store.with_status(*ACTIVE, "interrupted"):
            crashed = row.status in ACTIVE
            if self.resume:
                logger.info("resuming job %s (%d/%d done)", row.id, row.done, row.total)
                self.store.set_status(row.id, "queued")
                self._launch(row)
            elif crashed:
                self.store.set_status(
                    row.id, "interrupted", message="The service stopped while it ran."
                )
        self.store.expire(time.time() - self.retention)
        self._expiry = asyncio.get_running_loop().create_task(self._expire_loop())

    async def _expire_loop(self) -> None:
        period = min(max(self.retention / 4, 0.05), 300.0)
        while True:
            await asyncio.sleep(period)
            n = self.store.expire(time.time() - self.retention)
            if n:
                logger.info("removed %d job(s) past their retention", n)

    async def stop(self) -> None:
        """Stop every job: each is marked interrupted, with its finished chunks stored."""
        if self._expiry is not None:
            self._expiry.cancel()
        runs = list(self._runs.values())
        for r in runs:
            r.stopping = True
            r.task.cancel()
        if runs:
            await asyncio.gather(*(r.task for r in runs), return_exceptions=True)

    @property
    def active(self) -> int:
        return len(self._runs)

    # -- jobs ---------------------------------------------------------------------------------
    def submit(self, request: dict[str, Any], client: Hashable) -> JobRow:
        """Store a new job and start it; ``request`` is the sweep request's fields."""
        if len(self._runs) >= self.max_jobs:
            raise ApiError(
                503,
                "busy",
                f"{self.max_jobs} jobs are queued or running; retry when one has finished.",
                headers={"Retry-After": "60"},
            )
        options = {k: v for k, v in request.items() if k != "kc"}
        TuneOptions.build(**options)  # a bad option is a 422 now, not a failed job later
        total = len(kc_values(request["kc"]))
        job_id = secrets.token_urlsafe(12)
        self.store.create(
            job_id,
            str(client),
            json.dumps(request, separators=(",", ":")),
            total,
            json.dumps(columns_for(options)),
        )
        row = self.store.get(job_id)
        assert row is not None
        self._launch(row)
        return row

    def _launch(self, row: JobRow) -> None:
        task = asyncio.get_running_loop().create_task(self._run(row))
        self._runs[row.id] = _Run(task, row.done, row.elapsed)
        task.add_done_callback(lambda _: self._runs.pop(row.id, None))

    async def cancel(self, job_id: str) -> bool:
        """Cancel an active job (its chunks stop at once); False if it was not active."""
        run = self._runs.get(job_id)
        if run is None:
            return False
        run.task.cancel()
        with contextlib.suppress(BaseException):
            await run.task
        return True

    def progress(self, row: JobRow) -> dict[str, Any]:
        """done, total, elapsed (s) and the estimate of the time left (s, None if unknown)."""
        run = self._runs.get(row.id)
        elapsed = row.elapsed
        estimate: float | None = 0.0 if row.status == "done" else None
        if run is not None:
            elapsed = run.elapsed0 + (time.monotonic() - run.t0)
            rate_done = row.done - run.done0
            if rate_done > 0:
                estimate = (time.monotonic() - run.t0) / rate_done * (row.total - row.done)
        return {
            "done": row.done,
            "total": row.total,
            "elapsed": round(elapsed, 3),
            "estimate": None if estimate is None else round(estimate, 3),
        }

    def describe(self, row: JobRow) -> dict[str, Any]:
        """The job's status body (``schemas.Job``)."""
        return {
            "id": row.id,
            "status": row.status,
            "created": _iso(row.created),
            "started": _iso(row.started),
            "finished": _iso(row.finished),
            "progress": self.progress(row),
            "summary": {"optimal": row.optimal, "infeasible": row.infeasible, "error": row.error},
            "message": row.message,
            "links": {"self": f"/v1/sweeps/{row.id}", "results": f"/v1/sweeps/{row.id}/results"},
        }

    async def _run(self, row: JobRow) -> None:
        request = json.loads(row.request)
        kcs = kc_values(request["kc"])
        options = {k: v for k, v in request.items() if k != "kc"}
        columns = json.loads(row.columns)
        done = self.store.done_indexes(row.id)
        todo = split([i for i in range(len(kcs)) if i not in done], self.chunk_size)
        batches = iter(todo)
        run = self._runs[row.id]
        self.store.set_status(row.id, "running", started=True)

        def elapsed() -> float:
            return run.elapsed0 + (time.monotonic() - run.t0)

        async def runner() -> None:
            for idx in batches:
                for attempt in range(CHUNK_TRIES):
                    try:
                        counts, items, lines = await self.chunks.run(
                            [kcs[i] for i in idx], options, columns, row.client
                        )
                        break
                    except ApiError as e:
                        if e.slug != "worker-lost" or attempt == CHUNK_TRIES - 1:
                            raise
                assert lines is not None
                self.store.add_items(row.id, idx, items, lines, counts, elapsed())
                self.chunks_run += 1

        try:
            async with asyncio.TaskGroup() as tg:
                for _ in range(max(1, self.chunks.slots)):
                    tg.create_task(runner())
        except asyncio.CancelledError:
            if run.stopping:
                self.store.set_status(
                    row.id,
                    "interrupted",
                    message="The service stopped while it ran"
                    + ("; it resumes at the next start." if self.resume else "."),
                    elapsed=elapsed(),
                )
            else:
                self.store.set_status(
                    row.id, "cancelled", message="Cancelled by DELETE.", elapsed=elapsed()
                )
            raise
        except BaseExceptionGroup as eg:
            err = eg.exceptions[0]
            detail = err.detail if isinstance(err, ApiError) else f"{type(err).__name__}: {err}"
            if not isinstance(err, ApiError):
                logger.error("job %s failed", row.id, exc_info=err)
            self.store.set_status(row.id, "failed", message=detail, elapsed=elapsed())
            return
        self.store.set_status(row.id, "done", elapsed=elapsed())

    def finished(self, status: str) -> bool:
        return status in FINISHED
