"""Sweeps in chunks: the synchronous stream of POST /v1/sweep and the jobs of /v1/sweeps.

A sweep is solved in *batches* of ``sync_chunk_size`` stiffnesses counted from its first kc
(the engine solves a batch together, and how it got each item, ``solver``, depends on the
batch): the synchronous sweep sends a batch a chunk, a job sends chunks of ``chunk_size``
made of whole batches, so a job's items are the synchronous sweep's, bit for bit (the time
aside). Chunks run where the ``Chunks``
executor sends them: the local pool (``LocalChunks``: bulk jobs, within the sweep share of
the workers, round-robin by client) or a Dask cluster (``DaskChunks``, when
``BILATUNE_DASK_SCHEDULER`` is set; the local workers then serve short requests only).

``JobManager`` runs the jobs: each is a task that solves the job's missing items chunk by
chunk and stores each finished chunk (``store.JobStore``, off the event loop; a store locked
by another process is waited out, a chunk at a time). Cancelling a job stops its chunks at
once (the workers are told, and are free within one batch) and keeps its record; removing it
cancels it, then deletes it with its results. Shutting the service down stops every job,
marks it interrupted, and the next start resumes it where it stopped (``resume_jobs``), or
leaves it interrupted.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import itertools
import json
import logging
import math
import secrets
import time
from collections import deque
from collections.abc import (
    AsyncIterator,
    Awaitable,
    Callable,
    Hashable,
    Iterable,
    Iterator,
    Sequence,
)
from typing import Any

from ..solver.io import CSV_COLUMNS, CSV_DFF_COLUMNS
from ..solver.options import TuneOptions, kc_values
from .errors import ApiError
from .store import (
    ACTIVE,
    FINISHED,
    STATES,
    JobRow,
    JobStore,
    StoreBusyError,
    StoreError,
    StoreFullError,
)
from .workers import FairQueue, SolverPool, _reply, run_job

__all__ = [
    "Chunk",
    "Chunks",
    "DaskChunks",
    "JobManager",
    "LocalChunks",
    "columns_for",
    "ordered_chunks",
    "plan",
    "store_problem",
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


class Chunks:
    """Where sweep chunks run: ``run`` states a chunk once, each back end sends it."""

    name: str

    @property
    def slots(self) -> int:
        """Chunks that can run at once."""
        raise NotImplementedError

    async def run(
        self,
        kcs: list[float],
        options: dict[str, Any],
        columns: list[str] | None,
        client: Hashable,
        gone: list[Any] | None = None,
        *,
        joined: bool = False,
        batch: int | None = None,
    ) -> Chunk:
        """Solve the sweep chunk ``kcs`` with ``options`` for ``client``: its status counts,
        items' JSON and, with ``columns``, CSV lines (``joined``: one JSON array)."""
        payload = {
            "kcs": kcs,
            "options": options,
            "columns": columns,
            "joined": joined,
            "batch": batch,
        }
        return await self._send(payload, client, gone)

    async def _send(
        self, payload: dict[str, Any], client: Hashable, gone: list[Any] | None
    ) -> Chunk:
        """Run the chunk job ``payload`` where this back end runs them."""
        raise NotImplementedError


class LocalChunks(Chunks):
    """Chunks on the local pool, as bulk jobs (see ``SolverPool``)."""

    name = "local"

    def __init__(self, pool: SolverPool, time_limit: float) -> None:
        self.pool = pool
        self.time_limit = time_limit

    @property
    def slots(self) -> int:
        return self.pool.bulk_slots

    async def _send(
        self, payload: dict[str, Any], client: Hashable, gone: list[Any] | None
    ) -> Chunk:
        out: Chunk = await self.pool.run(
            "chunk", payload, timeout=self.time_limit, bulk=True, client=client, gone=gone
        )
        return out


class DaskChunks(Chunks):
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

    async def _send(
        self, payload: dict[str, Any], client: Hashable, gone: list[Any] | None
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


def plan(indexes: Sequence[int], batch: int, per_chunk: int) -> list[list[int]]:
    """The chunks that solve ``indexes`` (ascending): whole batches of the sweep's batch grid
    (``batch`` kc counted from the first kc, as the synchronous sweep solves them), at most
    ``per_chunk`` batches a chunk. A chunk is solved batch by batch, so each item is what
    the synchronous sweep of the same request gives, bit for bit."""
    batches: list[list[int]] = []
    for i in indexes:
        if batches and batches[-1][0] // batch == i // batch:
            batches[-1].append(i)
        else:
            batches.append([i])
    return [
        [i for b in batches[k : k + per_chunk] for i in b]
        for k in range(0, len(batches), max(1, per_chunk))
    ]


def store_problem(e: StoreError, retry_after: int) -> ApiError:
    """The problem a job route answers when the store cannot: 507 when it is full, else 503
    with Retry-After (locked by another process, or unavailable)."""
    if isinstance(e, StoreFullError):
        return ApiError(507, "store-full", f"The job store is full: {e.reason}.")
    if isinstance(e, StoreBusyError):
        return ApiError(
            503,
            "store-busy",
            "The job store is locked by another process; retry shortly.",
            headers={"Retry-After": str(retry_after)},
        )
    return ApiError(
        503,
        "store-unavailable",
        f"Jobs are unavailable: {e.reason}. The other routes are not affected.",
        headers={"Retry-After": str(max(retry_after, REOPEN_PERIOD))},
    )


#: Seconds between two attempts to open a store that could not be opened (s).
REOPEN_PERIOD = 10
#: Bytes a stored item takes, JSON, CSV and index (an upper estimate, for the size cap).
ITEM_BYTES = 5000
#: Attempts to store a stopped or cancelled job's status while the store is locked (count).
FINAL_TRIES = 3
#: Waits between two attempts to store a chunk while the store is locked (s).
_BACKOFF = (0.1, 0.25, 0.5, 1.0, 2.0)


class _Run:
    """A job's task and what its progress estimate needs."""

    def __init__(self, task: asyncio.Task[None], row: JobRow) -> None:
        self.task = task
        self.t0 = time.monotonic()
        self.done0 = row.done
        self.total = row.total
        self.elapsed0 = row.elapsed
        self.stopping = False
        self.stored = row.done


class JobManager:
    """Sweep jobs: submitted, run chunk by chunk, stored, cancelled, removed, resumed, expired.

    Every store access is awaited off the event loop (``store.JobStore``); the routes turn
    the store's errors into problems (``store_problem``).

    Parameters
    ----------
    store : JobStore
        Where jobs and results live (opened by ``start``).
    chunks : Chunks
        Where chunks run.
    chunk_size : int
        Stiffnesses per chunk (count), rounded to whole batches.
    batch : int
        Stiffnesses the engine solves together (count), counted from a sweep's first kc: the
        synchronous sweep's chunk, so that a job's items are the synchronous sweep's.
    max_jobs : int
        Jobs queued or running at once; beyond, 503.
    retention : float
        Time finished jobs are kept (s).
    resume : bool
        Resume interrupted jobs at start-up.
    max_store_bytes : int, optional
        Size cap of the store (bytes): a job that would take it beyond is refused (507).
    """

    def __init__(
        self,
        store: JobStore,
        chunks: Chunks,
        *,
        chunk_size: int,
        batch: int,
        max_jobs: int,
        retention: float,
        resume: bool,
        max_store_bytes: int | None = None,
    ) -> None:
        self.store = store
        self.chunks = chunks
        self.batch = batch
        self.per_chunk = max(1, round(chunk_size / batch))
        self.max_jobs = max_jobs
        self.retention = retention
        self.resume = resume
        self.max_store_bytes = max_store_bytes
        self.chunks_run = 0
        #: Writes of a running job that found the store locked and were retried (count).
        self.store_waits = 0
        #: Jobs by status at the last ``refresh_counts`` (every status, 0 when none).
        self.counts: dict[str, int] = dict.fromkeys(STATES, 0)
        self._runs: dict[str, _Run] = {}
        self._tasks: list[asyncio.Task[None]] = []

    @property
    def retry_after(self) -> int:
        """Retry-After of a locked store (s): about two busy timeouts."""
        return max(1, math.ceil(2 * self.store.busy_timeout))

    @property
    def unavailable(self) -> str | None:
        """Why jobs are unavailable (the store could not be opened); None when they are."""
        return self.store.unavailable

    # -- life cycle ---------------------------------------------------------------------------
    async def start(self) -> None:
        """Open the store (moving a corrupt one aside), recover the jobs a shutdown or a crash
        left, and start the retention sweeper. A store that cannot be opened is tried again
        every ``REOPEN_PERIOD`` s; meanwhile only the jobs routes answer 503."""
        loop = asyncio.get_running_loop()
        if await self.store.open():
            await self._recover()
        else:
            self._tasks.append(loop.create_task(self._reopen_loop()))
        self._tasks.append(loop.create_task(self._expire_loop()))

    async def _reopen_loop(self) -> None:
        while True:
            await asyncio.sleep(REOPEN_PERIOD)
            if await self.store.open():
                logger.info("the job store %s is open", self.store.path)
                await self._recover()
                return

    async def _recover(self) -> None:
        for row in await self.store.with_status(*ACTIVE, "interrupted"):
            crashed = row.status in ACTIVE
            if self.resume:
                logger.info("resuming job %s (%d/%d done)", row.id, row.done, row.total)
                await self.store.set_status(row.id, "queued")
                self._launch(row)
            elif crashed:
                await self.store.set_status(
                    row.id, "interrupted", message="The service stopped while it ran."
                )
        await self._expire()

    async def _expire_loop(self) -> None:
        period = min(max(self.retention / 4, 0.05), 300.0)
        while True:
            await asyncio.sleep(period)
            if self.store.unavailable is None:
                await self._expire()

    async def _expire(self) -> None:
        try:
            n = await self.store.expire(time.time() - self.retention)
        except StoreError as e:  # locked or failing: the next round tries again
            logger.warning("retention: %s", e.reason)
            return
        if n:
            logger.info("removed %d job(s) past their retention", n)

    async def stop(self) -> None:
        """Stop every job: each is marked interrupted, with its finished chunks stored."""
        for t in self._tasks:
            t.cancel()
        runs = list(self._runs.values())
        for r in runs:
            r.stopping = True
            r.task.cancel()
        if runs:
            await asyncio.gather(*(r.task for r in runs), return_exceptions=True)

    @property
    def active(self) -> int:
        return len(self._runs)

    async def refresh_counts(self) -> dict[str, int]:
        """Read the jobs by status (for the metrics); the last counts if the store cannot."""
        with contextlib.suppress(StoreError):
            self.counts = await self.store.counts()
        return self.counts

    # -- jobs ---------------------------------------------------------------------------------
    async def submit(
        self, request: dict[str, Any], client: Hashable, *, owner: str | None = None
    ) -> JobRow:
        """Store a new job and start it; ``request`` is the sweep request's fields.

        Raises
        ------
        ApiError
            503 when ``max_jobs`` are active or the store is locked or unavailable; 507 when
            the job would take the store beyond its size cap.
        """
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
        try:
            await self._check_room(total)
            row = await self.store.create(
                secrets.token_urlsafe(12),
                str(client),
                json.dumps(request, separators=(",", ":")),
                total,
                json.dumps(columns_for(options)),
                owner=owner,
            )
        except StoreError as e:
            raise store_problem(e, self.retry_after) from None
        self._launch(row)
        return row

    async def _check_room(self, total: int) -> None:
        """StoreFullError when the store, with what the active jobs and this one will add, would
        pass its cap."""
        if self.max_store_bytes is None:
            return
        used = await self.store.size()
        pending = sum(r.total - r.stored for r in self._runs.values())
        need = used + (pending + total) * ITEM_BYTES
        if need > self.max_store_bytes:
            mb = 1024 * 1024
            raise StoreFullError(
                f"{used / mb:.1f} MB used, {pending * ITEM_BYTES / mb:.1f} MB due to running "
                f"jobs, this job needs ~{total * ITEM_BYTES / mb:.1f} MB, the cap "
                f"(BILATUNE_MAX_STORE_MB) is {self.max_store_bytes / mb:g} MB; delete finished "
                "jobs or retry when the retention has removed some"
            )

    async def get(self, job_id: str) -> JobRow | None:
        """The job's row, None if there is none (ApiError 503 when the store cannot say)."""
        try:
            return await self.store.get(job_id)
        except StoreError as e:
            raise store_problem(e, self.retry_after) from None

    def _launch(self, row: JobRow) -> None:
        task = asyncio.get_running_loop().create_task(self._run(row))
        self._runs[row.id] = _Run(task, row)
        task.add_done_callback(lambda _: self._runs.pop(row.id, None))

    async def _halt(self, job_id: str) -> bool:
        """Stop an active job's task (its chunks stop at once); False if it was not active."""
        run = self._runs.get(job_id)
        if run is None:
            return False
        run.task.cancel()
        with contextlib.suppress(BaseException):
            await run.task
        return True

    async def cancel(self, job_id: str) -> JobRow | None:
        """Cancel a job that is queued or running (status cancelled, its finished results
        kept); a finished job is left as it is. Its row after, None if there is none."""
        await self._halt(job_id)
        row = await self.get(job_id)
        if row is not None and row.status in ACTIVE and job_id not in self._runs:
            # its task is gone but its status could not be stored (a locked store): now
            try:
                await self.store.set_status(
                    job_id, "cancelled", message="Cancelled; the results finished before are kept."
                )
            except StoreError as e:
                raise store_problem(e, self.retry_after) from None
            row = await self.get(job_id)
        return row

    async def remove(self, job_id: str) -> bool:
        """Remove a job and its results, cancelling it first if it runs; False if none."""
        await self._halt(job_id)
        try:
            return await self.store.delete(job_id)
        except StoreError as e:
            raise store_problem(e, self.retry_after) from None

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
            "links": {
                "self": f"/v1/sweeps/{row.id}",
                "results": f"/v1/sweeps/{row.id}/results",
                "cancel": f"/v1/sweeps/{row.id}/cancel",
            },
        }

    async def _stored(
        self,
        what: str,
        write: Callable[..., Awaitable[None]],
        *args: Any,
        tries: int | None = None,
        **kwargs: Any,
    ) -> None:
        """``await write(*args, **kwargs)``, waiting out a lock another process holds on the
        store (the solved work is not thrown away), at most ``tries`` times (None: until it
        goes); a full or failing store raises, and so does a lock past the last try."""
        for attempt in itertools.count():
            try:
                await write(*args, **kwargs)
                return
            except StoreBusyError as e:
                self.store_waits += 1
                if tries is not None and attempt + 1 >= tries:
                    raise
                if attempt == 0:
                    logger.warning("%s: %s waits", e.reason, what)
                await asyncio.sleep(_BACKOFF[min(attempt, len(_BACKOFF) - 1)])

    async def _run(self, row: JobRow) -> None:
        request = json.loads(row.request)
        kcs = kc_values(request["kc"])
        options = {k: v for k, v in request.items() if k != "kc"}
        columns = json.loads(row.columns)
        run = self._runs[row.id]

        def elapsed() -> float:
            return run.elapsed0 + (time.monotonic() - run.t0)

        async def finish(status: str, message: str | None = None) -> None:
            try:
                # a stop or a cancel waits a few busy timeouts at most, not for the lock to go
                await self._stored(
                    f"job {row.id} ({status})",
                    self.store.set_status,
                    row.id,
                    status,
                    tries=None if status == "done" else FINAL_TRIES,
                    message=message,
                    elapsed=elapsed(),
                )
            except StoreError as e:
                # still active in the store: a cancel sets it again, the next start resumes it
                logger.error("job %s: could not store its status %s: %s", row.id, status, e)

        async def runner(batches: Iterator[list[int]]) -> None:
            for idx in batches:
                for attempt in range(CHUNK_TRIES):
                    try:
                        counts, items, lines = await self.chunks.run(
                            [kcs[i] for i in idx], options, columns, row.client, batch=self.batch
                        )
                        break
                    except ApiError as e:
                        if e.slug != "worker-lost" or attempt == CHUNK_TRIES - 1:
                            raise
                assert lines is not None
                await self._stored(
                    f"job {row.id}'s chunk",
                    self.store.add_items,
                    row.id,
                    idx,
                    items,
                    lines,
                    counts,
                    elapsed(),
                )
                run.stored += len(idx)
                self.chunks_run += 1

        try:
            try:
                done = await self.store.done_indexes(row.id)
                await self._stored(
                    f"job {row.id} (running)",
                    self.store.set_status,
                    row.id,
                    "running",
                    started=True,
                )
            except StoreError as e:
                raise ExceptionGroup("store", [e]) from None
            todo = [i for i in range(len(kcs)) if i not in done]
            batches = iter(plan(todo, self.batch, self.per_chunk))
            async with asyncio.TaskGroup() as tg:
                for _ in range(max(1, self.chunks.slots)):
                    tg.create_task(runner(batches))
        except asyncio.CancelledError:
            if run.stopping:
                again = "; it resumes at the next start." if self.resume else "."
                await finish("interrupted", "The service stopped while it ran" + again)
            else:
                await finish("cancelled", "Cancelled; the results finished before are kept.")
            raise
        except BaseExceptionGroup as eg:
            err = eg.exceptions[0]
            if isinstance(err, ApiError):
                detail = err.detail
            elif isinstance(err, StoreError):
                detail = f"The job store failed: {err.reason}"
            else:
                detail = f"{type(err).__name__}: {err}"
                logger.error("job %s failed", row.id, exc_info=err)
            await finish("failed", detail)
            return
        await finish("done")

    def finished(self, status: str) -> bool:
        return status in FINISHED
