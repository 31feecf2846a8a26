"""The solver pool: a bounded set of worker processes, each with its own warm solvers.

CasADi and cvxpy objects are not thread-safe and solves are CPU-bound, so they never run on
the event loop nor in shared threads: each worker process builds its solvers once at start-up
(``solver.warmup``) and then serves one job at a time over a socket pair.

- Dispatch: a request takes an idle worker (FIFO), sends ``(job, payload)`` and awaits the
  reply on the event loop; no helper threads, so no GIL hand-offs on the hot path.
- Admission: at most ``queue_size`` requests in the pool at once (running or waiting for a
  worker); beyond, 503 with Retry-After. A request that waits past its time limit for a free
  worker is a 503 too (busy), never a 504.
- Time limit: a job past its limit is a 504, and its worker, hung or merely slow, is killed
  and replaced; the other workers and their requests are not touched.
- Faults: a worker that dies fails only its own job, which is resubmitted once to another
  worker (every job is a pure function of its input); a second loss is a 503 problem. A dead
  worker is replaced at once; the service keeps serving.
- Readiness: ``ready`` is true while every worker has built and warmed its solvers.
- Shutdown: ``close`` lets the workers finish their jobs, then stops them.

Jobs return JSON bytes encoded in the worker: the server process only moves bytes (no
pickling of large dicts, no JSON encoding on the event loop).

``workers=0`` runs the jobs in one thread of the server process instead (tests only: there a
job past its limit still gets its 504, but the thread cannot be killed).
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import gc
import json
import logging
import math
import multiprocessing as mp
import os
import pickle
import signal
import socket
import struct
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from .errors import ApiError, engine_errors

__all__ = ["SolverPool", "run_job"]

logger = logging.getLogger("bilatune.workers")

#: Threads of the numerical libraries in each worker (the pool gives the parallelism).
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: Frame header: the length of the pickled message that follows (bytes).
_HEADER = struct.Struct("!Q")
#: A worker that dies before it is warm is replaced after this pause (s), not in a tight loop.
_RESPAWN_BACKOFF = 1.0


# -- the jobs (run in a worker) -----------------------------------------------------------------
def _clean(value: Any) -> Any:
    """Non-finite floats to None (JSON has no NaN); everything else unchanged."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _encode(value: Any) -> bytes:
    try:
        text = json.dumps(value, separators=(",", ":"), allow_nan=False)
    except ValueError:
        text = json.dumps(_clean(value), separators=(",", ":"), allow_nan=False)
    return text.encode()


def _tune(kc: float, **options: Any) -> bytes:
    from .. import solver

    return _encode(solver.tune(kc, **options).to_dict())


def _analyze(kc: float, **options: Any) -> bytes:
    from .. import solver

    return _encode(solver.analyze(kc, **options).to_dict())


def _pareto(**options: Any) -> bytes:
    from .. import solver

    return _encode(solver.pareto(**options).to_dict())


def _simulate(fmt: str, options: dict[str, Any]) -> bytes:
    """A simulated approach-retract: the result's JSON, or its series as CSV (``fmt``)."""
    from .. import solver

    r = solver.simulate(**options)
    return r.to_csv().encode() if fmt == "csv" else _encode(r.to_dict())


def _export(fmt: str, options: dict[str, Any]) -> bytes:
    """The controller of a request: JSON coefficients or a C header (``fmt``: json, c)."""
    from .. import solver

    out = solver.export_controller(fmt=fmt, **options)
    return out.encode() if isinstance(out, str) else _encode(out)


def _sweep(kcs: list[float], **options: Any) -> tuple[dict[str, int], bytes]:
    """A chunk of a sweep: its status counts and its results as a JSON array's inside."""
    from .. import solver

    rows = [r.to_dict() for r in solver.sweep(kcs, **options)]
    counts = {"optimal": 0, "infeasible": 0, "error": 0}
    for r in rows:
        counts[r.get("status", "error")] = counts.get(r.get("status", "error"), 0) + 1
    return counts, _encode(rows)[1:-1]


class UnavailableError(Exception):
    """A part of the service is not installed (plots without solver.plot_data or app.plots)."""


def _plot_data() -> Callable[..., dict[str, Any]]:
    try:
        from ..solver import plot_data
    except ImportError:
        try:
            from ..solver.plotdata import plot_data
        except ImportError:
            raise UnavailableError("solver.plot_data is not available in this build") from None
    return plot_data


def _plot(kind: str, fmt: str, options: dict[str, Any]) -> bytes:
    from .. import solver

    plot_data = _plot_data()
    if kind == "sweep":
        kcs = options.pop("kc")
        data = plot_data("sweep", results=[r.to_dict() for r in solver.sweep(kcs, **options)])
    else:
        data = plot_data(kind, **options)
    if fmt == "json":
        return _encode(data)
    try:
        from .plots import render
    except ImportError:
        raise UnavailableError("app.plots.render is not available in this build") from None
    return render(kind, data, fmt)


def _defaults() -> bytes:
    from .. import solver

    return _encode(solver.defaults())


_JOBS: dict[str, Callable[..., Any]] = {
    "tune": _tune,
    "analyze": _analyze,
    "pareto": _pareto,
    "sweep": _sweep,
    "simulate": _simulate,
    "export": _export,
    "plot": _plot,
    "defaults": _defaults,
}


def run_job(job: str, payload: dict[str, Any]) -> tuple[str, Any]:
    """Run ``job`` in this process: ``("ok", output)``, or ``("invalid", (field, reason,
    result))``.

    A ``ValueError`` is the engine's verdict on the input (a ``ValidationError`` carries the
    field's path); anything else is a fault and propagates.
    """
    try:
        return "ok", _JOBS[job](**payload)
    except UnavailableError as e:
        return "unavailable", (str(e), None)
    except ValueError as e:
        result = getattr(e, "result", None)  # solver.plotdata.InfeasiblePlotError
        field = getattr(e, "field", None)
        reason = getattr(e, "reason", None) or str(e)
        return "invalid", (field, reason, result if isinstance(result, dict) else None)


# -- a worker process ---------------------------------------------------------------------------
def _recv(sock: socket.socket) -> bytes | None:
    """One frame from ``sock``; None at end of stream."""
    head = _recv_exact(sock, _HEADER.size)
    if head is None:
        return None
    return _recv_exact(sock, _HEADER.unpack(head)[0])


def _recv_exact(sock: socket.socket, n: int) -> bytes | None:
    buf = bytearray(n)
    view = memoryview(buf)
    got = 0
    while got < n:
        k = sock.recv_into(view[got:])
        if k == 0:
            return None
        got += k
    return bytes(buf)


def _send(sock: socket.socket, message: Any) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    sock.sendall(_HEADER.pack(len(data)) + data)


def _worker_main(sock: socket.socket) -> None:
    """A worker: build the solvers, say ready, then serve jobs until the socket closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's; it stops us
    from .. import solver

    solver.warmup()
    # What start-up built lives as long as the worker: keep the collector from rescanning it
    # (the worker's own choice; the library never freezes a user's process).
    gc.freeze()
    _send(sock, ("ready", os.getpid()))
    while True:
        data = _recv(sock)
        if data is None:
            return
        job, payload = pickle.loads(data)
        try:
            reply = run_job(job, payload)
        except Exception as e:  # a fault of the solver: logged here, a 500 problem there
            traceback.print_exc()
            reply = ("fault", (f"{type(e).__name__} in {job}", None))
        try:
            _send(sock, reply)
        except OSError:  # the server is gone: so are we
            return


# -- in the server ------------------------------------------------------------------------------
def _busy(retry_after: int, detail: str, slug: str = "busy") -> ApiError:
    return ApiError(503, slug, detail, headers={"Retry-After": str(retry_after)})


class _Worker:
    """One worker process and its end of the socket pair."""

    def __init__(self, slot: int, proc: Any, reader: asyncio.StreamReader, writer: Any) -> None:
        self.slot = slot
        self.proc = proc
        self.reader = reader
        self.writer: asyncio.StreamWriter = writer
        self.warm = False
        self.alive = True
        self.job: asyncio.Future[Any] | None = None  # the reply being awaited
        self.task: asyncio.Task[None] | None = None

    def kill(self) -> None:
        with contextlib.suppress(Exception):  # already gone
            self.proc.kill()


class SolverPool:
    """A bounded pool of solver workers; ``await run(job, payload)`` from the event loop.

    Parameters
    ----------
    workers : int
        Worker processes; 0 runs the jobs in one thread of this process (tests only).
    queue_size : int
        Requests admitted at once (running or waiting); beyond, 503 with Retry-After.
    retry_after : int
        Seconds suggested in Retry-After (s).
    startup_timeout : float
        Time a worker may take to build and warm its solvers before it is replaced (s).
    """

    def __init__(
        self,
        workers: int = 2,
        queue_size: int = 64,
        *,
        retry_after: int = 1,
        startup_timeout: float = 300.0,
    ) -> None:
        self.workers = workers
        self.queue_size = queue_size
        self.retry_after = retry_after
        self.startup_timeout = startup_timeout
        self.restarts = 0
        self._pending = 0
        self._closed = False
        self._slots: dict[int, _Worker] = {}
        self._idle: asyncio.Queue[_Worker] = asyncio.Queue()
        self._tasks: set[asyncio.Task[Any]] = set()
        self._thread: ThreadPoolExecutor | None = None
        self._thread_warm: asyncio.Future[Any] | None = None

    # -- life cycle ---------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """Whether every worker has built and warmed its solvers (and the pool is open)."""
        if self._closed:
            return False
        if self.workers == 0:
            f = self._thread_warm
            return f is not None and f.done() and not f.cancelled() and f.exception() is None
        return sum(w.alive and w.warm for w in self._slots.values()) == self.workers

    @property
    def pending(self) -> int:
        """Requests in the pool now (running or waiting for a worker)."""
        return self._pending

    def pids(self) -> list[int]:
        """Process ids of the live workers (empty in thread mode)."""
        return [w.proc.pid for w in self._slots.values() if w.alive and w.proc.pid]

    def start(self) -> None:
        """Start the workers; they warm up in the background (see ``ready``)."""
        if self.workers == 0:
            self._thread = ThreadPoolExecutor(1, thread_name_prefix="bilatune-solver")
            loop = asyncio.get_running_loop()
            self._thread_warm = loop.run_in_executor(self._thread, _warm_here)
            return
        for name in _THREAD_ENV:  # inherited by the fork server, so by every worker
            os.environ.setdefault(name, "1")
        atexit.register(self._at_exit)  # before multiprocessing ends the workers: no respawn
        for slot in range(self.workers):
            self._spawn(slot, delay=0.0)

    def _spawn(self, slot: int, delay: float) -> None:
        task = asyncio.get_running_loop().create_task(self._start_worker(slot, delay))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _start_worker(self, slot: int, delay: float) -> None:
        if delay:
            await asyncio.sleep(delay)
        if self._closed:
            return
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["bilatune.solver", "bilatune.app.workers"])
        parent, child = socket.socketpair()
        proc = ctx.Process(
            target=_worker_main, args=(child,), name=f"bilatune-solver-{slot}", daemon=True
        )
        try:
            await asyncio.to_thread(proc.start)  # the fork server starts once, then forks fast
        except Exception as e:
            if not self._closed:
                logger.error("could not start solver worker %d (%s: %s)", slot, type(e).__name__, e)
                self._spawn(slot, _RESPAWN_BACKOFF)
            parent.close()
            return
        finally:
            child.close()  # the worker has its own copy
        reader, writer = await asyncio.open_unix_connection(sock=parent)
        worker = _Worker(slot, proc, reader, writer)
        self._slots[slot] = worker
        if self._closed:
            worker.kill()
        worker.task = asyncio.get_running_loop().create_task(self._serve(worker))

    async def _serve(self, w: _Worker) -> None:
        """Read the worker's replies until it dies; then replace it."""
        try:
            hello = await asyncio.wait_for(_read_frame(w.reader), self.startup_timeout)
            if hello[0] != "ready":
                raise ConnectionError(f"unexpected hello {hello[0]!r}")
            w.warm = True
            logger.info("solver worker %d ready (pid %s)", w.slot, w.proc.pid)
            self._idle.put_nowait(w)
            while True:
                reply = await _read_frame(w.reader)
                job, w.job = w.job, None
                if job is not None and not job.done():
                    job.set_result(reply)
                self._idle.put_nowait(w)
        except TimeoutError:
            logger.error("solver worker %d did not warm up in %g s", w.slot, self.startup_timeout)
        except (asyncio.IncompleteReadError, ConnectionError, OSError, pickle.PickleError):
            pass
        except asyncio.CancelledError:
            self._lost(w, respawn=False)
            raise
        self._lost(w, respawn=True)

    def _lost(self, w: _Worker, *, respawn: bool) -> None:
        if not w.alive:
            return
        was_warm = w.warm
        w.alive = False
        w.kill()
        w.writer.close()
        job, w.job = w.job, None
        if job is not None and not job.done():
            job.set_result(None)  # None: the worker was lost
        if self._slots.get(w.slot) is w and respawn and not self._closed:
            self.restarts += 1
            logger.warning("solver worker %d (pid %s) lost; replacing it", w.slot, w.proc.pid)
            self._spawn(w.slot, 0.0 if was_warm else _RESPAWN_BACKOFF)

    def _at_exit(self) -> None:
        self._closed = True

    async def close(self, timeout: float = 10.0) -> None:
        """Stop taking jobs, let the workers finish theirs, stop them (killed after ``timeout``)."""
        self._closed = True
        atexit.unregister(self._at_exit)
        for task in list(self._tasks):
            task.cancel()
        if self._thread is not None:
            self._thread.shutdown(wait=False, cancel_futures=True)
        workers = list(self._slots.values())
        for w in workers:
            w.writer.close()  # end of stream: the worker exits after its current job
        deadline = time.monotonic() + timeout
        for w in workers:
            left = max(deadline - time.monotonic(), 0.0)
            await asyncio.to_thread(w.proc.join, left)
            if w.proc.is_alive():
                w.kill()
            if w.task is not None:
                w.task.cancel()

    # -- jobs ---------------------------------------------------------------------------------
    async def run(self, job: str, payload: dict[str, Any], *, timeout: float) -> Any:
        """Run one job; its output, or an ``ApiError`` (422, 501, 503, 504)."""
        with self._admit():
            return await self._run(job, payload, time.monotonic() + timeout, timeout)

    async def map(
        self, job: str, payloads: Sequence[dict[str, Any]], *, timeout: float
    ) -> list[Any]:
        """Run jobs in parallel as one request (admitted once); outputs in order."""
        with self._admit():
            deadline = time.monotonic() + timeout
            try:
                async with asyncio.TaskGroup() as tg:
                    tasks = [tg.create_task(self._run(job, p, deadline, timeout)) for p in payloads]
            except BaseExceptionGroup as eg:
                raise _first_api_error(eg) from None
            return [t.result() for t in tasks]

    def _admit(self) -> _Admission:
        if self._closed:
            raise _busy(self.retry_after, "The service is shutting down.", "not-ready")
        if self._pending >= self.queue_size:
            raise _busy(
                self.retry_after,
                f"All {self.queue_size} places of the solver queue are taken; retry shortly.",
            )
        return _Admission(self)

    async def _run(self, job: str, payload: dict[str, Any], deadline: float, limit: float) -> Any:
        if self.workers == 0:
            return _reply(job, await self._run_here(job, payload, deadline, limit))
        data = pickle.dumps((job, payload), protocol=pickle.HIGHEST_PROTOCOL)
        frame = _HEADER.pack(len(data)) + data
        lost = 0
        while lost < 2:
            w = await self._take(deadline)
            if not w.alive:
                continue  # died while idle
            reply_fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
            w.job = reply_fut
            w.writer.write(frame)
            done, _ = await asyncio.wait({reply_fut}, timeout=max(deadline - time.monotonic(), 0))
            if not done:
                logger.warning(
                    "%s passed its %g s limit on worker %d; killing it", job, limit, w.slot
                )
                w.kill()  # hung or slow: its reader sees the end and replaces it
                raise ApiError(504, "time-limit", f"The {job} did not finish within {limit:g} s.")
            reply = reply_fut.result()
            if reply is None:
                lost += 1
                continue
            return _reply(job, reply)
        raise _busy(
            self.retry_after,
            "A solver worker was lost while serving this request; retry.",
            "worker-lost",
        )

    async def _take(self, deadline: float) -> _Worker:
        try:
            return await asyncio.wait_for(self._idle.get(), max(deadline - time.monotonic(), 0))
        except TimeoutError:
            if not any(w.warm and w.alive for w in self._slots.values()):
                raise _busy(
                    self.retry_after, "The solver workers are starting; retry shortly.", "not-ready"
                ) from None
            raise _busy(self.retry_after, "No solver worker became free in time; retry.") from None

    async def _run_here(
        self, job: str, payload: dict[str, Any], deadline: float, limit: float
    ) -> Any:
        assert self._thread is not None and self._thread_warm is not None
        loop = asyncio.get_running_loop()
        try:
            await asyncio.wait_for(
                asyncio.shield(self._thread_warm), max(deadline - time.monotonic(), 0)
            )
        except TimeoutError:
            raise _busy(self.retry_after, "The solver is starting; retry.", "not-ready") from None
        fut = loop.run_in_executor(self._thread, run_job, job, payload)
        done, _ = await asyncio.wait({fut}, timeout=max(deadline - time.monotonic(), 0))
        if not done:
            raise ApiError(504, "time-limit", f"The {job} did not finish within {limit:g} s.")
        return fut.result()


def _warm_here() -> None:
    from .. import solver

    solver.warmup()


async def _read_frame(reader: asyncio.StreamReader) -> Any:
    head = await reader.readexactly(_HEADER.size)
    return pickle.loads(await reader.readexactly(_HEADER.unpack(head)[0]))


def _reply(job: str, reply: tuple[str, Any]) -> Any:
    """A worker's reply: the output, or the ``ApiError`` it stands for."""
    status, out = reply
    if status == "ok":
        return out
    if status == "unavailable":
        raise ApiError(501, "not-implemented", out[0])
    if status == "fault":
        logger.error("solver fault: %s", out[0])
        raise ApiError(500, "internal", "The solver failed on this request; it keeps serving.")
    field, reason, result = out
    slug = "invalid-input"
    if result is not None:  # the tuning behind a plot, a simulation or an export is infeasible
        slug = "infeasible-plot" if job == "plot" else "infeasible-tuning"
    extra = {"result": result} if result is not None else None
    detail = f"{field}: {reason}" if field else reason
    raise ApiError(422, slug, detail, errors=engine_errors(field, reason), extra=extra)


class _Admission:
    def __init__(self, pool: SolverPool) -> None:
        self.pool = pool

    def __enter__(self) -> None:
        self.pool._pending += 1

    def __exit__(self, *exc: object) -> None:
        self.pool._pending -= 1


def _first_api_error(eg: BaseExceptionGroup) -> BaseException:
    for e in eg.exceptions:
        if isinstance(e, BaseExceptionGroup):
            return _first_api_error(e)
        if isinstance(e, ApiError):
            return e
    return eg.exceptions[0]
