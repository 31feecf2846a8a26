"""The solver pool: a bounded set of worker processes, each with its own warm solvers.

CasADi and cvxpy objects are not thread-safe and solves are CPU-bound, so they never run on
the event loop nor in shared threads: each worker process builds its solvers once at start-up
(``solver.warmup``) and then serves one job at a time over a socket pair.

- Two kinds of work. *Short* jobs (tune, analyze, pareto, plots) come first: a free worker
  always takes a waiting short job before a sweep chunk. *Bulk* jobs (sweep chunks) never
  hold more than ``sweep_share`` of the workers (at least one), so the others stay free for
  short requests; waiting chunks are served round-robin by client (``FairQueue``).
- Batches: short jobs given one batch key (the tunes of the exact engine) that wait at once
  go to the worker that comes free together, at most ``MAX_BATCH`` in one message, each only
  if its turn comes well within its time limit; the worker answers each as it is done. A job
  alone is sent at once: nothing waits to fill a batch.
- Admission: at most ``queue_size`` short requests in the pool at once (running or waiting);
  beyond, 503 with a Retry-After that is the queue's expected wait. A request that waits past
  its time limit for a free worker is a 503 too (busy), never a 504.
- Time limit: a job past its limit is a 504, and its worker, hung or merely slow, is killed
  and replaced; the other workers and their requests are not touched.
- Cancellation: a chunk whose caller gives up (a cancelled job, a client that disconnected)
  is told to stop; the worker checks between small steps and is free again within one step.
- Faults: a worker that dies fails only its own job, which is resubmitted once to another
  worker (every job is a pure function of its input); a second loss is a 503 problem. A dead
  worker is replaced at once; the service keeps serving.
- Heartbeats: each worker beats from a thread of its own every ``heartbeat_interval``. A
  warm worker silent for ``heartbeat_timeout`` is hung (stopped, or stuck in C code holding
  the GIL): it gets no more work, is killed and replaced at once, and the job it held is
  resubmitted to another worker (as for a worker that died). ``ready`` is true while every
  worker is warm and its heartbeat is fresh.
- Shutdown: ``close`` lets the workers finish their jobs, then stops them.

Jobs return JSON bytes encoded in the worker: the server process only moves bytes (no
pickling of large dicts, no JSON encoding on the event loop).

``workers=0`` runs the jobs in one thread of the server process instead (tests only: there a
job past its limit still gets its 504, but the thread cannot be killed nor a chunk stopped).
"""

from __future__ import annotations

import asyncio
import atexit
import collections
import contextlib
import gc
import io
import logging
import math
import multiprocessing as mp
import os
import pickle
import select
import signal
import socket
import struct
import threading
import time
import traceback
from collections.abc import Callable, Hashable
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

from ..models._json import JSON, json_ready
from .errors import ApiError, engine_errors

if TYPE_CHECKING:  # the engine is imported by the workers, not by the server
    from ..solver.batching import Tuner

__all__ = ["ClientGoneError", "FairQueue", "SolverPool", "Tunes", "run_job"]

logger = logging.getLogger("bilatune.workers")

#: Threads of the numerical libraries in each worker (the pool gives the parallelism).
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: Frame header: the length of the pickled message that follows (bytes).
_HEADER = struct.Struct("!Q")
#: A worker that dies before it is warm is replaced after this pause (s), not in a tight loop.
_RESPAWN_BACKOFF = 1.0
#: Stiffnesses a worker solves between two looks for a cancel (count): the latency of a stop.
#: The engine solves them as one batch (a path with an anchor every 48 cases): a step of a few
#: anchors keeps a stop prompt, where small steps would pay for the anchors again and again.
CANCEL_STEP = 192
#: Starting guess of a short job's service time, before any was measured (s).
_SHORT_GUESS = 0.005
#: Most short jobs of one batch key sent to a worker in one message (count): with the
#: exact engine's slowest tune (an infeasible case and its diagnosis) a batch stays well
#: within the time limit.
MAX_BATCH = 16
#: Tunes a worker answers with one ``Tuner`` (count, ``Tunes``) before it starts a new one:
#: the option sets it keeps built are at most this many (bounded memory).
TUNER_SPAN = 256


# -- the jobs (run in a worker) -----------------------------------------------------------------
def _encode(value: Any) -> bytes:
    try:
        text = JSON.encode(value)
    except ValueError:
        text = JSON.encode(json_ready(value))
    return text.encode()


def _result(r: Any) -> bytes:
    """An engine's result as the response's JSON (``Section.to_json``: the same text as
    ``_encode(r.to_dict())``, written without the dicts in between)."""
    text: str = r.to_json()
    return text.encode()


def _tune(kc: float, **options: Any) -> bytes:
    from .. import solver

    return _result(solver.tune(kc, **options))


def _analyze(kc: float, **options: Any) -> bytes:
    from .. import solver

    return _result(solver.analyze(kc, **options))


def _pareto(**options: Any) -> bytes:
    from .. import solver

    return _result(solver.pareto(**options))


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


class CancelledChunkError(Exception):
    """The server asked the worker to stop the chunk it is solving."""


def _never() -> bool:
    return False


def _chunk(
    kcs: list[float],
    options: dict[str, Any],
    columns: list[str] | None = None,
    cancelled: Callable[[], bool] = _never,
    joined: bool = False,
    batch: int | None = None,
) -> tuple[dict[str, int], list[bytes], list[str] | None]:
    """A chunk of a sweep: its status counts, each result's JSON (with ``joined``, one text
    ``item,item,...`` for the whole chunk) and, with ``columns``, its CSV line (those
    columns, solver.io's flattening). The engine solves it ``batch`` kc at a time (default
    ``CANCEL_STEP``), and looks for a cancel between batches."""
    from ..solver.io import SweepWriter
    from ..solver.options import TuneOptions
    from ..solver.sweep import run_chunk

    opts = TuneOptions.build(**options)  # a bad option fails the chunk (a 422), not each item
    counts = {"optimal": 0, "infeasible": 0, "error": 0}
    items: list[bytes] = []
    lines: list[str] | None = None
    buf = writer = None
    if columns is not None:
        lines = []
        buf = io.StringIO()
        writer = SweepWriter(buf, ".csv", columns)
    step = batch or CANCEL_STEP
    for lo in range(0, len(kcs), step):
        if cancelled():
            raise CancelledChunkError
        for r in run_chunk(kcs[lo : lo + step], opts, defer=False):  # each item read at once
            if writer is None:
                counts[r.status] = counts.get(r.status, 0) + 1
                items.append(_result(r))
                continue
            d = r.to_dict()
            status = d.get("status", "error")
            counts[status] = counts.get(status, 0) + 1
            items.append(_encode(d))
            if buf is not None and lines is not None:
                buf.seek(0)
                buf.truncate()
                writer.write(json_ready(d))
                lines.append(buf.getvalue())
    if joined:
        items = [b",".join(items)]
    return counts, items, lines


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


def _identify(
    kind: str, columns: dict[str, Any], options: dict[str, Any], fmt: str = "json"
) -> bytes:
    """A record identified (``bilatune.identify``): the result's JSON, or its plot."""
    from .. import identify

    if fmt == "json":
        return _encode(identify.identify(kind, columns, **options).to_dict())
    data = identify.plot_data(kind, columns, **options)
    if fmt == "plot-json":
        return _encode(data)
    from .plots import render

    return render("identify", data, fmt)


def _defaults() -> bytes:
    from .. import solver

    return _encode(solver.defaults())


def _ping() -> bytes:
    return b"{}"


_JOBS: dict[str, Callable[..., Any]] = {
    "tune": _tune,
    "analyze": _analyze,
    "pareto": _pareto,
    "chunk": _chunk,
    "simulate": _simulate,
    "export": _export,
    "plot": _plot,
    "identify": _identify,
    "defaults": _defaults,
    "ping": _ping,
}


def run_job(
    job: str,
    payload: dict[str, Any],
    cancelled: Callable[[], bool] | None = None,
    tuner: Tuner | None = None,
) -> tuple[str, Any]:
    """Run ``job`` in this process: ``("ok", output)``, ``("invalid", (field, reason,
    result))``, ``("unavailable", (reason, None))`` or ``("cancelled", None)``.

    A ``ValueError`` is the engine's verdict on the input (a ``ValidationError`` carries the
    field's path); anything else is a fault and propagates. ``tuner``: a tune of a batch,
    with the options the batch's tunes share built once (the same answer).
    """
    try:
        if job == "tune" and tuner is not None:
            return "ok", _result(tuner.tune(payload))
        if job == "chunk" and cancelled is not None:
            return "ok", _chunk(**payload, cancelled=cancelled)
        return "ok", _JOBS[job](**payload)
    except CancelledChunkError:
        return "cancelled", None
    except UnavailableError as e:
        return "unavailable", (str(e), None)
    except ValueError as e:
        result = getattr(e, "result", None)  # solver.plotdata.InfeasiblePlotError
        field = getattr(e, "field", None)
        reason = getattr(e, "reason", None) or str(e)
        return "invalid", (field, reason, result if isinstance(result, dict) else None)


# -- a worker process ---------------------------------------------------------------------------
def _recv(sock: socket.socket) -> Any:
    """One message from ``sock``; None at end of stream."""
    head = _recv_exact(sock, _HEADER.size)
    if head is None:
        return None
    data = _recv_exact(sock, _HEADER.unpack(head)[0])
    return None if data is None else pickle.loads(data)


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


def _frame(message: Any) -> bytes:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return _HEADER.pack(len(data)) + data


class _Link:
    """The worker's end of its socket: sends under a lock (the heartbeat thread sends too),
    and, while a chunk runs, looks for a cancel of it without blocking."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.lock = threading.Lock()
        self.seq = -1
        self.stop = False

    def send(self, message: Any) -> None:
        frame = _frame(message)
        with self.lock:
            self.sock.sendall(frame)

    def cancelled(self) -> bool:
        """Whether the server asked to stop the current job (reads pending cancels)."""
        while not self.stop and select.select([self.sock], [], [], 0)[0]:
            msg = _recv(self.sock)
            if msg is None:
                self.stop = True  # the server is gone: stop, the reply will fail
            elif msg[0] == "cancel" and msg[1] == self.seq:
                self.stop = True
        return self.stop

    def beat(self, interval: float) -> None:
        while True:
            time.sleep(interval)
            try:
                self.send(("beat",))
            except OSError:
                return


def _worker_main(sock: socket.socket, heartbeat: float = 1.0, cpu: int | None = None) -> None:
    """A worker: build the solvers, say ready, then serve jobs until the socket closes;
    pinned to ``cpu`` first (threads started after inherit it), if given."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's; it stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError:  # a CPU taken away since: the kernel's choice
            cpu = None
    from .. import solver
    from ..solver.batching import Tuner, exact_engine

    link = _Link(sock)
    threading.Thread(target=link.beat, args=(heartbeat,), daemon=True).start()
    solver.warmup()
    # What start-up built lives as long as the worker: keep the collector from rescanning it
    # (the worker's own choice; the library never freezes a user's process).
    gc.freeze()
    link.send(("ready", os.getpid(), cpu))
    tunes = Tunes(Tuner)
    while True:
        msg = _recv(sock)
        if msg is None:
            return
        if msg[0] == "batch":  # short jobs sent together: each answered as it is done
            _, seq, items = msg
            link.seq, link.stop = seq, False
            tuner = tunes.take(len(items))
            try:
                for i, (job, payload) in enumerate(items):
                    link.send(("item", seq, i, _guarded_job(job, payload, None, tuner)))
            except OSError:
                return
            continue
        if msg[0] != "job":  # a cancel that came after its job was done
            continue
        _, seq, job, payload = msg
        link.seq, link.stop = seq, False
        alone = tunes.take() if job == "tune" and exact_engine(payload) else None
        reply = _guarded_job(job, payload, link.cancelled, alone)
        try:
            link.send(("reply", seq, reply))
        except OSError:  # the server is gone: so are we
            return


def _getcpu() -> Callable[[], int]:
    """libc's ``sched_getcpu`` (the CPU this thread runs on), or a function answering -1."""
    try:
        import ctypes

        fn = ctypes.CDLL(None, use_errno=True).sched_getcpu
    except (OSError, AttributeError):  # not glibc, or not Linux
        return lambda: -1
    fn.restype = ctypes.c_int
    fn.argtypes = []
    return fn


#: The CPU the calling thread runs on (-1 where the kernel does not tell).
_here = _getcpu()


class Tunes:
    """A worker's ``Tuner`` for the exact engine's tunes (those that may share a turn): the
    options that requests share apart from kc are built once, not for every request. A new
    one is started every ``span`` tunes, so the option sets kept are bounded."""

    def __init__(self, factory: Callable[[], Tuner], span: int = TUNER_SPAN) -> None:
        self.factory = factory
        self.span = span
        self.tuner = factory()
        self.count = 0

    def take(self, n: int = 1) -> Tuner:
        """The tuner for the next ``n`` tunes."""
        if self.count >= self.span:
            self.tuner, self.count = self.factory(), 0
        self.count += n
        return self.tuner


def _guarded_job(
    job: str,
    payload: dict[str, Any],
    cancelled: Callable[[], bool] | None,
    tuner: Tuner | None = None,
) -> tuple[str, Any]:
    """``run_job`` in a worker: a fault of the solver is logged here, a 500 problem there."""
    try:
        return run_job(job, payload, cancelled, tuner)
    except Exception as e:
        traceback.print_exc()
        return "fault", (f"{type(e).__name__} in {job}", None)


# -- in the server ------------------------------------------------------------------------------
class ClientGoneError(Exception):
    """The client that was waiting for this work disconnected; the work was dropped."""


def _busy(retry_after: int, detail: str, slug: str = "busy") -> ApiError:
    return ApiError(503, slug, detail, headers={"Retry-After": str(retry_after)})


class FairQueue:
    """Waiters grouped by client, served round-robin across clients (FIFO within one)."""

    def __init__(self) -> None:
        self._by: collections.OrderedDict[Hashable, collections.deque[Any]] = (
            collections.OrderedDict()
        )
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def push(self, client: Hashable, item: Any) -> None:
        q = self._by.get(client)
        if q is None:
            q = self._by[client] = collections.deque()
        q.append(item)
        self._n += 1

    def pop(self) -> Any:
        """The next client's oldest item; that client moves to the back of the line."""
        client, q = next(iter(self._by.items()))
        item = q.popleft()
        self._n -= 1
        del self._by[client]
        if q:
            self._by[client] = q
        return item

    def remove(self, client: Hashable, item: Any) -> None:
        q = self._by.get(client)
        if q is not None and item in q:
            q.remove(item)
            self._n -= 1
            if not q:
                del self._by[client]


class _Conn(asyncio.Protocol):
    """The server's end of a worker's socket: frames in, decoded as they complete."""

    def __init__(self, on_message: Callable[[Any], None], on_lost: Callable[[], None]) -> None:
        self.on_message = on_message
        self.on_lost = on_lost
        self.buf = bytearray()
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]  # uvloop's is no subclass

    def data_received(self, data: bytes) -> None:
        buf = self.buf
        buf += data
        while len(buf) >= _HEADER.size:
            (n,) = _HEADER.unpack_from(buf)
            end = _HEADER.size + n
            if len(buf) < end:
                break
            try:
                msg = pickle.loads(memoryview(buf)[_HEADER.size : end])
            except Exception:
                logger.exception("unreadable frame from a worker")
                if self.transport is not None:
                    self.transport.close()
                return
            del buf[:end]
            self.on_message(msg)

    def connection_lost(self, exc: Exception | None) -> None:
        self.on_lost()


class _Waiter:
    """A job waiting for a worker: ``fut`` gets ``(worker, reply future)`` once it is sent;
    jobs of one ``batch`` key may be sent to a worker together (``MAX_BATCH`` at most)."""

    __slots__ = ("batch", "deadline", "fut", "job", "payload")

    def __init__(
        self,
        fut: asyncio.Future[tuple[_Worker, asyncio.Future[Any]]],
        job: str,
        payload: dict[str, Any],
        batch: Hashable,
        deadline: float = math.inf,
    ) -> None:
        self.fut = fut
        self.job = job
        self.payload = payload
        self.batch = batch
        self.deadline = deadline  # the job's time limit ends then (event loop time, s)


class _Worker:
    """One worker process and its end of the socket pair."""

    def __init__(self, slot: int, proc: Any, cpu: int | None = None) -> None:
        self.slot = slot
        self.proc = proc
        self.cpu = cpu  # the CPU it is pinned to (None: the kernel's choice)
        self.transport: asyncio.Transport | None = None
        self.warm = False
        self.alive = True
        self.last_beat = time.monotonic()
        self.seq = 0
        self.job: asyncio.Future[Any] | None = None  # the reply being awaited
        self.batch: list[asyncio.Future[Any]] | None = None  # or those of a batch
        self.left = 0  # replies of the batch still to come
        self.count = 1  # jobs in what it holds
        self.kind: str | None = None  # "short" or "bulk" while it holds a job
        self.started = 0.0
        self.jobs = 0

    def kill(self) -> None:
        with contextlib.suppress(Exception):  # already gone
            self.proc.kill()

    def send(self, message: Any) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.write(_frame(message))


class SolverPool:
    """A bounded pool of solver workers; ``await run(job, payload)`` from the event loop.

    Parameters
    ----------
    workers : int
        Worker processes; 0 runs the jobs in one thread of this process (tests only).
    queue_size : int
        Short requests admitted at once (running or waiting); beyond, 503 with Retry-After.
    retry_after : int
        Least Retry-After suggested when busy (s).
    startup_timeout : float
        Time a worker may take to build and warm its solvers before it is replaced (s).
    sweep_share : float
        Largest share of the workers that bulk jobs (sweep chunks) may hold (at least one).
    heartbeat_interval, heartbeat_timeout : float
        Period of the workers' heartbeats, and the silence after which a worker is not
        ready (s).
    affinity : bool
        Pin worker i to the i-th CPU this process may use, and give a job that finds several
        workers idle to the one on the server's current CPU (its wake-up and its reply's then
        stay on one CPU). Only with two workers or more and at least as many CPUs as workers,
        where the kernel tells the current CPU (``sched_getcpu``); a worker that cannot be
        pinned (a CPU taken away) says so when it is ready and is not preferred.
    """

    def __init__(
        self,
        workers: int = 2,
        queue_size: int = 64,
        *,
        retry_after: int = 1,
        startup_timeout: float = 300.0,
        sweep_share: float = 0.5,
        heartbeat_interval: float = 1.0,
        heartbeat_timeout: float = 5.0,
        affinity: bool = False,
    ) -> None:
        self.workers = workers
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        #: The CPUs of the worker slots (slot i: cpus[i]); empty: not pinned.
        # Not with more workers than CPUs: two pinned to one CPU could not be balanced.
        pin = affinity and 2 <= workers <= len(cpus) and _here() >= 0
        self._cpus = cpus if pin else []
        self.queue_size = queue_size
        self.retry_after = retry_after
        self.startup_timeout = startup_timeout
        self.heartbeat_interval = heartbeat_interval
        self.heartbeat_timeout = heartbeat_timeout
        self.bulk_slots = max(1, math.floor(max(workers, 1) * sweep_share))
        self.restarts = 0
        self.bulk_busy = 0
        self._pending = 0
        self._closed = False
        self._slots: dict[int, _Worker] = {}
        self._idle: collections.deque[_Worker] = collections.deque()
        self._short: collections.deque[_Waiter] = collections.deque()
        self._bulk = FairQueue()
        self._short_time = _SHORT_GUESS  # running mean of a short job's service time (s)
        self._tasks: set[asyncio.Task[Any]] = set()
        self._thread: ThreadPoolExecutor | None = None
        self._thread_warm: asyncio.Future[Any] | None = None

    # -- life cycle ---------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """Whether every worker is warm and its heartbeat is recent (and the pool is open)."""
        if self._closed:
            return False
        if self.workers == 0:
            f = self._thread_warm
            return f is not None and f.done() and not f.cancelled() and f.exception() is None
        now = time.monotonic()
        fresh = [
            w
            for w in self._slots.values()
            if w.alive and w.warm and now - w.last_beat < self.heartbeat_timeout
        ]
        return len(fresh) == self.workers

    @property
    def pending(self) -> int:
        """Short requests in the pool now (running or waiting for a worker)."""
        return self._pending

    @property
    def queued(self) -> dict[str, int]:
        """Jobs waiting for a worker, by kind."""
        return {"short": len(self._short), "bulk": len(self._bulk)}

    @property
    def busy(self) -> dict[str, int]:
        """Workers holding a job, by kind."""
        out = {"short": 0, "bulk": 0}
        for w in self._slots.values():
            if w.alive and w.kind is not None:
                out[w.kind] += 1
        return out

    def in_flight(self) -> dict[int, str]:
        """Live workers holding a job: pid -> "short" or "bulk"."""
        return {
            int(w.proc.pid): w.kind
            for w in self._slots.values()
            if w.alive and w.kind is not None and (w.job is not None or w.batch is not None)
        }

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
        watch = asyncio.get_running_loop().create_task(self._watch_heartbeats())
        self._tasks.add(watch)
        watch.add_done_callback(self._tasks.discard)

    def _silent(self, w: _Worker, now: float) -> bool:
        """Whether a warm worker has missed its heartbeat."""
        return w.warm and now - w.last_beat >= self.heartbeat_timeout

    async def _watch_heartbeats(self) -> None:
        """Replace each worker that misses its heartbeat, within a fraction of the timeout."""
        period = min(self.heartbeat_interval, self.heartbeat_timeout / 4)
        while not self._closed:
            await asyncio.sleep(period)
            now = time.monotonic()
            for w in list(self._slots.values()):
                if w.alive and self._silent(w, now):
                    self._hung(w, now)

    def _hung(self, w: _Worker, now: float) -> None:
        logger.warning(
            "solver worker %d (pid %s) missed its heartbeat (silent %.1f s); replacing it",
            w.slot,
            w.proc.pid,
            now - w.last_beat,
        )
        self._lost(w, respawn=True)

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
        cpu = self._cpus[slot % len(self._cpus)] if self._cpus else None  # slot < workers <= CPUs
        proc = ctx.Process(
            target=_worker_main,
            args=(child, self.heartbeat_interval, cpu),
            name=f"bilatune-solver-{slot}",
            daemon=True,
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
        w = _Worker(slot, proc, cpu)
        self._slots[slot] = w
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_unix_connection(
            lambda: _Conn(lambda m: self._on_message(w, m), lambda: self._lost(w, respawn=True)),
            sock=parent,
        )
        w.transport = transport
        if self._closed:
            w.kill()
            return
        watchdog = loop.create_task(self._watch_startup(w))
        self._tasks.add(watchdog)
        watchdog.add_done_callback(self._tasks.discard)

    async def _watch_startup(self, w: _Worker) -> None:
        await asyncio.sleep(self.startup_timeout)
        if w.alive and not w.warm:
            logger.error("solver worker %d did not warm up in %g s", w.slot, self.startup_timeout)
            self._lost(w, respawn=True)

    def _on_message(self, w: _Worker, msg: Any) -> None:
        w.last_beat = time.monotonic()
        kind = msg[0]
        if kind == "item":
            _, seq, i, reply = msg
            if seq != w.seq or w.batch is None:
                return
            fut = w.batch[i]
            if not fut.done():
                fut.set_result(reply)
            w.left -= 1
            if w.left == 0:
                w.batch = None
                self._release(w)
        elif kind == "reply":
            if msg[1] != w.seq:
                return
            fut, w.job = w.job, None
            if fut is not None and not fut.done():
                fut.set_result(msg[2])
            self._release(w)
        elif kind == "ready":
            w.warm = True
            w.cpu = msg[2]  # the CPU it is pinned to (None: not pinned after all)
            logger.info("solver worker %d ready (pid %s)", w.slot, w.proc.pid)
            self._idle.append(w)
            self._dispatch()

    def _release(self, w: _Worker) -> None:
        if w.kind == "bulk":
            self.bulk_busy -= 1
        elif w.kind == "short" and w.started:
            # a running mean of service times: the busy 503's Retry-After
            took = (time.monotonic() - w.started) / w.count
            self._short_time += 0.1 * (took - self._short_time)
        w.kind = None
        if w.alive:
            self._idle.append(w)
            self._dispatch()

    def _dispatch(self) -> None:
        """Give idle workers to waiters: short jobs first, then bulk within its share; a
        worker that went silent while idle is replaced, never given work."""
        now = time.monotonic()
        while self._idle:
            if self._cpus and len(self._idle) > 1:
                self._near_first()
            if self._silent(self._idle[0], now):
                self._hung(self._idle[0], now)  # out of the idle ones, and replaced
                continue
            if self._short:
                lead: _Waiter = self._short.popleft()
                if lead.fut.done():
                    continue
                kind = "short"
                group = [lead, *self._riders(lead)] if lead.batch is not None else [lead]
            elif self._bulk and self.bulk_busy < self.bulk_slots:
                lead = self._bulk.pop()
                if lead.fut.done():
                    continue
                kind = "bulk"
                self.bulk_busy += 1
                group = [lead]
            else:
                return
            w = self._idle.popleft()
            w.kind = kind
            self._send(w, group)

    def _near_first(self) -> None:
        """The idle worker pinned to this process's current CPU first in line, if one is:
        the job's wake-up and its reply's then stay on one CPU (no inter-CPU wake-up)."""
        here = _here()
        for i, w in enumerate(self._idle):
            if w.cpu == here:
                if i:
                    del self._idle[i]
                    self._idle.appendleft(w)
                return

    def _riders(self, lead: _Waiter) -> list[_Waiter]:
        """The waiting short jobs that go with ``lead`` (its batch key), in their order: at
        most a worker's share of those waiting (the other workers, free soon, take the rest:
        a batch must not leave them idle), and each one only if, at the mean service time,
        its turn comes well within its time limit (a batch past one member's limit would
        cost every member its worker)."""
        riders: list[_Waiter] = []
        if not any(x.batch == lead.batch for x in self._short):
            return riders
        share = min(MAX_BATCH, math.ceil((len(self._short) + 1) / max(1, self.workers)))
        now = asyncio.get_running_loop().time()
        rest: collections.deque[_Waiter] = collections.deque()
        for x in self._short:
            if x.fut.done():
                continue
            turn = (len(riders) + 2) * self._short_time
            if x.batch == lead.batch and len(riders) < share - 1 and 2 * turn < x.deadline - now:
                riders.append(x)
            else:
                rest.append(x)
        self._short = rest
        return riders

    def _send(self, w: _Worker, group: list[_Waiter]) -> None:
        """Send a job, or a batch of short jobs (one frame, one wake-up), to worker ``w``;
        each waiter gets the worker and the future of its own reply."""
        loop = asyncio.get_running_loop()
        w.seq += 1
        w.started = time.monotonic()
        w.jobs += len(group)
        w.count = len(group)
        replies: list[asyncio.Future[Any]] = [loop.create_future() for _ in group]
        if len(group) == 1:
            w.job, w.batch = replies[0], None
            w.send(("job", w.seq, group[0].job, group[0].payload))
        else:
            w.job, w.batch, w.left = None, replies, len(group)
            w.send(("batch", w.seq, [(x.job, x.payload) for x in group]))
        for x, reply in zip(group, replies, strict=True):
            x.fut.set_result((w, reply))

    def _lost(self, w: _Worker, *, respawn: bool) -> None:
        if not w.alive:
            return
        was_warm = w.warm
        w.alive = False
        w.kill()
        if w.transport is not None:
            w.transport.close()
        with contextlib.suppress(ValueError):
            self._idle.remove(w)
        if w.kind == "bulk":
            self.bulk_busy -= 1
        w.kind = None
        held = [w.job] if w.job is not None else list(w.batch or ())
        w.job, w.batch = None, None
        for job in held:
            if not job.done():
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
        for waiter in [*self._short]:
            if not waiter.fut.done():
                waiter.fut.cancel()
        workers = list(self._slots.values())
        for w in workers:
            if w.transport is not None:
                w.transport.close()  # end of stream: the worker exits after its current job
        deadline = time.monotonic() + timeout
        for w in workers:
            left = max(deadline - time.monotonic(), 0.0)
            await asyncio.to_thread(w.proc.join, left)
            if w.proc.is_alive():
                w.kill()
            w.alive = False

    # -- jobs ---------------------------------------------------------------------------------
    def retry_in(self) -> int:
        """Expected wait of a short request joining the queue now (s, at least retry_after)."""
        free = max(1, self.workers - min(self.bulk_busy, self.bulk_slots))
        ahead = len(self._short) + self.busy["short"] + 1
        return max(self.retry_after, math.ceil(ahead * self._short_time / free))

    async def run(
        self,
        job: str,
        payload: dict[str, Any],
        *,
        timeout: float,
        bulk: bool = False,
        client: Hashable = None,
        gone: list[Callable[[], None]] | None = None,
        batch: Hashable = None,
    ) -> Any:
        """Run one job; its output, or an ``ApiError`` (422, 501, 503, 504).

        Parameters
        ----------
        job, payload
            The job's name (``_JOBS``) and its keyword arguments.
        timeout : float
            Time limit (s): waiting for a short job's worker counts (past it, 503), a bulk
            job's wait does not; running past it is a 504 and the worker is replaced.
        bulk : bool
            A sweep chunk: served after short jobs, within the bulk share, round-robin by
            ``client``.
        gone : list, optional
            Where to register a callback for the client's disconnect (the server's protocol
            calls it): the job is then dropped (``ClientGoneError``).
        batch : hashable, optional
            A short job's batch key: a free worker takes the waiting jobs of the same key
            together (at most ``MAX_BATCH``, in one message; each answered as it is done).
            None: sent alone. Only jobs of a small, bounded cost should share a key (each
            one's time limit runs while the jobs before it in its batch are solved).
        """
        if self._closed:
            raise _busy(self.retry_after, "The service is shutting down.", "not-ready")
        if bulk:
            return await self._run(job, payload, timeout, bulk, client, gone, None)
        if self._pending >= self.queue_size:
            raise _busy(
                self.retry_in(),
                f"All {self.queue_size} places of the solver queue are taken; retry after the "
                "suggested wait.",
            )
        self._pending += 1
        try:
            return await self._run(job, payload, timeout, bulk, client, gone, batch)
        finally:
            self._pending -= 1

    async def _run(
        self,
        job: str,
        payload: dict[str, Any],
        limit: float,
        bulk: bool,
        client: Hashable,
        gone: list[Callable[[], None]] | None,
        batch: Hashable,
    ) -> Any:
        if self.workers == 0:
            return _reply(job, await self._run_here(job, payload, limit))
        loop = asyncio.get_running_loop()
        deadline = loop.time() + limit
        lost = 0
        while lost < 2:
            waiter = _Waiter(loop.create_future(), job, payload, batch, deadline)
            w: _Worker | None = None
            try:
                # One timer for the wait and the run: a short job's wait counts in its
                # limit; a chunk's wait (its turn) does not.
                async with asyncio.timeout_at(None if bulk else deadline) as timer:
                    w, fut = await self._take(waiter, bulk, client, gone)
                    if bulk:
                        timer.reschedule(loop.time() + limit)
                    reply = await self._await_reply(w, fut, gone)
            except TimeoutError:
                if w is None:  # still waiting for a worker: busy
                    raise self._busy_error() from None
                logger.warning(
                    "%s passed its %g s limit on worker %d; killing it", job, limit, w.slot
                )
                w.kill()  # hung or slow: its socket closes and it is replaced
                detail = f"The {job} did not finish within {limit:g} s."
                raise ApiError(504, "time-limit", detail) from None
            if reply is None:
                lost += 1
                continue
            return _reply(job, reply)
        raise _busy(
            self.retry_after,
            "A solver worker was lost while serving this request; retry.",
            "worker-lost",
        )

    async def _take(
        self,
        waiter: _Waiter,
        bulk: bool,
        client: Hashable,
        gone: list[Callable[[], None]] | None,
    ) -> tuple[_Worker, asyncio.Future[Any]]:
        """Queue ``waiter`` until a worker is sent its job: the worker and the reply's future
        (given up, by a time limit too: out of the queue)."""
        fut = waiter.fut
        if bulk:
            self._bulk.push(client, waiter)
        else:
            self._short.append(waiter)
        self._dispatch()
        if fut.done():
            return fut.result()
        with _CancelledIfGone(fut, gone):
            try:
                return await fut
            except asyncio.CancelledError:
                self._drop(waiter, bulk, client)
                self._raise_gone()
                raise

    def _drop(self, waiter: _Waiter, bulk: bool, client: Hashable) -> None:
        """A waiter given up: out of its queue; if its job was sent as it gave up, a chunk
        is told to stop (a short job's reply is read and dropped, the worker then freed)."""
        fut = waiter.fut
        if fut.done() and not fut.cancelled():
            w, reply = fut.result()
            if w.alive and w.job is reply:
                w.send(("cancel", w.seq))
            reply.cancel()
        elif bulk:
            self._bulk.remove(client, waiter)
        else:
            with contextlib.suppress(ValueError):
                self._short.remove(waiter)

    def _busy_error(self) -> ApiError:
        if not any(w.warm and w.alive for w in self._slots.values()):
            return _busy(self.retry_after, "The solver workers are starting; retry.", "not-ready")
        return _busy(
            self.retry_in(),
            f"The service is busy: {len(self._short)} request(s) waiting for "
            f"{self.workers} worker(s); retry after the suggested wait.",
        )

    @staticmethod
    def _raise_gone() -> None:
        """A future cancelled by the disconnect callback, not the task: ``ClientGoneError``."""
        task = asyncio.current_task()
        if task is not None and not task.cancelling():
            raise ClientGoneError

    async def _await_reply(
        self, w: _Worker, fut: asyncio.Future[Any], gone: list[Callable[[], None]] | None
    ) -> Any:
        with _CancelledIfGone(fut, gone):
            try:
                return await fut
            except asyncio.CancelledError:
                # Given up (a cancelled job, a client gone, the time limit): the worker stops
                # the chunk at its next step and is free when it replies.
                if w.alive and w.job is fut:
                    w.send(("cancel", w.seq))
                self._raise_gone()
                raise

    async def _run_here(self, job: str, payload: dict[str, Any], limit: float) -> Any:
        assert self._thread is not None and self._thread_warm is not None
        loop = asyncio.get_running_loop()
        try:
            async with asyncio.timeout(limit):
                await asyncio.shield(self._thread_warm)
        except TimeoutError:
            raise _busy(self.retry_after, "The solver is starting; retry.", "not-ready") from None
        fut = loop.run_in_executor(self._thread, run_job, job, payload)
        try:
            async with asyncio.timeout(limit):
                return await asyncio.shield(fut)
        except TimeoutError:
            detail = f"The {job} did not finish within {limit:g} s."
            raise ApiError(504, "time-limit", detail) from None


class _CancelledIfGone:
    """Within the block, this hook in ``gone`` (the client's disconnect hooks) cancels
    ``fut``; it is taken out again when the block is left."""

    __slots__ = ("fut", "gone")

    def __init__(self, fut: asyncio.Future[Any], gone: list[Callable[[], None]] | None) -> None:
        self.fut = fut
        self.gone = gone

    def __call__(self) -> None:
        self.fut.cancel()

    def __enter__(self) -> None:
        if self.gone is not None:
            self.gone.append(self)

    def __exit__(self, *exc: object) -> None:
        if self.gone is not None:
            with contextlib.suppress(ValueError):
                self.gone.remove(self)


def _warm_here() -> None:
    from .. import solver

    solver.warmup()


def _reply(job: str, reply: tuple[str, Any]) -> Any:
    """A worker's reply: the output, or the ``ApiError`` it stands for."""
    status, out = reply
    if status == "ok":
        return out
    if status == "cancelled":
        raise ClientGoneError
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
