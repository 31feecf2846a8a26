"""Where a sweep of the command line runs: here, a local process pool, or a Dask cluster.

Also the two pieces of terminal manners a long sweep needs: Ctrl-C checked between results
(never raised inside a solve), and a progress bar on stderr when it is a terminal.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Executor
from typing import Any

from .options import UsageError

__all__ = ["deferred_interrupt", "executor", "progress"]


@contextlib.contextmanager
def executor(workers: int | None, dask: str | None) -> Iterator[Executor | None]:
    """None (serial), a local process pool (``workers`` > 1) or a Dask executor (``dask``).

    Raises
    ------
    UsageError
        Naming ``--dask`` when the extra is missing or the cluster cannot be reached.
    """
    from ... import solver

    if dask:
        try:
            dist: Any = importlib.import_module("distributed")  # untyped; optional extra
        except ImportError:
            raise UsageError("--dask: needs the dask extra: pip install 'bilatune[dask]'") from None
        cluster: Any = None
        try:
            if dask == "local":
                cluster = dist.LocalCluster(
                    n_workers=workers or os.cpu_count() or 1,
                    threads_per_worker=1,  # the solvers are not thread-safe
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                client = dist.Client(cluster)
            else:
                client = dist.Client(dask, timeout="10s")
        except (OSError, TimeoutError, ValueError) as e:
            if cluster is not None:
                cluster.close()
            raise UsageError(f"--dask: cannot connect to {dask!r}: {e}") from None
        try:
            client.run(solver.warmup)
            yield client.get_executor()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif workers and workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
        try:
            yield pool
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    else:
        yield None


def _worker_init() -> None:
    """Initializer of local sweep workers: Ctrl-C is the parent's to handle; warm the solvers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from ... import solver

    solver.warmup()


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[Callable[[], bool]]:
    """Make Ctrl-C set a flag, checked between results, instead of raising inside a solve.

    CasADi turns a KeyboardInterrupt raised during a solve into a RuntimeError, or drops it,
    so the sweep stops cleanly between two results instead. A second Ctrl-C raises at once.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    hit = threading.Event()

    def handler(signum: int, frame: Any) -> None:
        if hit.is_set():
            raise KeyboardInterrupt
        hit.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield hit.is_set
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def progress(total: int, unit: str = "kc") -> Iterator[Callable[[], None]]:
    """A tqdm bar on stderr when stderr is a terminal; yields its step function."""
    from tqdm import tqdm

    bar = tqdm(total=total, unit=unit, file=sys.stderr, disable=not sys.stderr.isatty())
    try:
        yield lambda: bar.update(1)
    finally:
        bar.close()
