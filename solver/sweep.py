"""Sweeps over many cantilever stiffnesses, serial or on any ``concurrent.futures`` executor."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from .batch import solve_batch
from .case import Case, Resolver
from .fp import Context
from .options import TuneOptions
from .result import TuneResult
from .robust_tune import GeneralCase, solve_general_batch
from .tune import context, fp_results, general_case, general_result, tune_with

__all__ = ["iter_sweep", "run_chunk", "sweep"]

#: Largest chunk sent to a worker: big enough to amortize the transfer, small enough that
#: results stream and both cores stay busy to the end.
MAX_CHUNK = 500
#: Chunk of a serial sweep: cases solved as one batch, results streamed after each chunk.
SERIAL_CHUNK = 250


def run_chunk(kcs: Sequence[Any], opts: TuneOptions, *, defer: bool = True) -> list[TuneResult]:
    """Tune every kc of a chunk in one process; a bad item becomes a status "error" result.

    FP cases are solved together (``solver.batch``: the solution path in s, vectorized); each
    result equals the single tuning of its kc. Other schemes go case by case. Results come
    back in the chunk's order.

    Parameters
    ----------
    kcs : sequence
        Cantilever stiffnesses (N/m); anything else yields an error item.
    opts : TuneOptions
        The options every case shares.
    defer : bool
        The optimal items' sections built when first read (``TuneResult.deferred``: the
        same values); False builds them at once, for results that are serialized or sent
        to another process anyway.

    Returns
    -------
    list of TuneResult
    """
    ctx = context(opts)
    out: list[TuneResult | None] = [None] * len(kcs)
    cases: dict[int, Case] = {}
    case_of = Resolver(opts)
    every = case_of.many(kcs)
    if every is not None:
        cases = dict(enumerate(every))
    else:
        for i, kc in enumerate(kcs):
            try:
                cases[i] = case_of(kc)
            except ValueError as e:
                out[i] = TuneResult.error(kc, opts.scheme, str(e), getattr(e, "field", None))
    gc = general_case(opts, ctx)
    if opts.scheme == "fp" and cases and gc is None:
        _fp_batch(cases, ctx, out, defer)
    elif opts.scheme == "fp" and cases and gc is not None and gc.box:
        # A box: the cases' robust certificates go together, round by round.
        _general_batch(cases, gc, out)
    # Delay or operator damping alone: each case by the finite-plant engine (below).
    for i, kc in enumerate(kcs):
        if out[i] is not None:
            continue
        try:
            out[i] = tune_with(kc, opts, ctx)
        except ValueError as e:
            out[i] = TuneResult.error(kc, opts.scheme, str(e), getattr(e, "field", None))
        except (KeyboardInterrupt, MemoryError):
            raise
        except Exception as e:  # a solver crash on one case must not end the sweep
            out[i] = TuneResult.error(kc, opts.scheme, f"internal error: {type(e).__name__}")
    return [r for r in out if r is not None]


def _fp_batch(
    cases: dict[int, Case], ctx: Context, out: list[TuneResult | None], defer: bool
) -> None:
    """Solve the FP cases of a chunk as one batch (``solver.batch``)."""
    _batched(
        cases,
        out,
        lambda ss: solve_batch(ctx, ss),
        lambda cs, sols, share: fp_results(cs, ctx, sols, share, defer=defer),
    )


def _general_batch(cases: dict[int, Case], gc: GeneralCase, out: list[TuneResult | None]) -> None:
    """The robust cases of a chunk (``robust_tune.solve_general_batch``: their certificates
    of each round of cutting planes computed together)."""
    _batched(
        cases,
        out,
        lambda ss: solve_general_batch(gc, ss),
        lambda cs, gss, share: [
            general_result(c, gc, x, time.perf_counter() - share)
            for c, x in zip(cs, gss, strict=True)
        ],
    )


def _batched(
    cases: dict[int, Case],
    out: list[TuneResult | None],
    solve: Callable[[list[float]], Sequence[Any]],
    results: Callable[[list[Case], Sequence[Any], float], list[TuneResult]],
) -> None:
    """Solve a chunk's cases together (``solve`` of their s) and assemble their results
    (``results`` of the cases, their solutions and each one's share of the time, s); on an
    unexpected error, leave them be (the caller then tunes them one by one)."""
    t0 = time.perf_counter()
    idx = list(cases)
    chunk = [cases[i] for i in idx]
    try:
        sols = solve([c.s for c in chunk])
        # Each result's time is its share of the batch.
        share = (time.perf_counter() - t0) / max(len(idx), 1)
        res = results(chunk, sols, share)
    except (KeyboardInterrupt, MemoryError):
        raise
    except Exception:  # the per-case path reports the crash on the case that has it
        return
    for i, r in zip(idx, res, strict=True):
        out[i] = r


def _chunks(n: int, chunksize: int | None, workers: int) -> list[tuple[int, int]]:
    if chunksize is None:
        chunksize = max(1, min(MAX_CHUNK, math.ceil(n / (4 * workers))))
    if chunksize < 1:
        raise ValueError(f"chunksize: must be >= 1, got {chunksize}")
    return [(i, min(n, i + chunksize)) for i in range(0, n, chunksize)]


def iter_sweep(
    kcs: Iterable[Any],
    *,
    executor: Executor | None = None,
    chunksize: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> Iterator[TuneResult]:
    """The results of a sweep in input order, each as soon as it and those before it are done.

    Parameters
    ----------
    kcs : iterable
        Cantilever stiffnesses (N/m).
    executor : concurrent.futures.Executor, optional
        Where chunks run (a process pool, a Dask ``client.get_executor()``); None: here.
    chunksize : int, optional
        Cases per chunk (a chunk is solved as one batch); default spreads the work over ~4
        chunks per worker, at most 500, and 250 serially.
    progress : callable, optional
        ``progress(done, total)`` after each chunk.
    **options
        The options of ``solver.tune`` (shared by every case).

    Returns
    -------
    Iterator[TuneResult]
        In input order. Options are validated before the first result (``ValueError``).
    """
    # Validate now, not at the first next(): a bad option fails before any file is opened.
    opts = TuneOptions.build(**options)
    items = _items(kcs)
    n = len(items)
    if executor is None:
        # Serially, chunks of SERIAL_CHUNK: solved together (batched), streamed chunk by chunk.
        bounds = _chunks(n, SERIAL_CHUNK if chunksize is None else chunksize, 1)
    else:
        workers = getattr(executor, "_max_workers", None) or os.cpu_count() or 2
        bounds = _chunks(n, chunksize, int(workers))
    return _stream(items, opts, bounds, executor, progress)


def _items(kcs: Iterable[Any]) -> list[Any]:
    """The kc of a sweep as a list: a float array's as Python floats (the same values; each
    then takes the float fast path of the checks), anything else as given."""
    if isinstance(kcs, np.ndarray) and kcs.ndim == 1 and kcs.dtype.kind == "f":
        return list(kcs.astype(np.float64).tolist())
    return list(kcs)


def _stream(
    items: list[Any],
    opts: TuneOptions,
    bounds: list[tuple[int, int]],
    executor: Executor | None,
    progress: Callable[[int, int], None] | None,
) -> Iterator[TuneResult]:
    n = len(items)
    done = 0
    if executor is None:
        for lo, hi in bounds:
            chunk = run_chunk(items[lo:hi], opts)
            done += len(chunk)
            if progress is not None:
                progress(done, n)
            yield from chunk
        return
    # Sent back pickled: built at once (a pickle builds a deferred item anyway).
    futures = [executor.submit(run_chunk, items[lo:hi], opts, defer=False) for lo, hi in bounds]
    try:
        for fut in futures:
            chunk = fut.result()
            done += len(chunk)
            if progress is not None:
                progress(done, n)
            yield from chunk
    finally:
        for fut in futures:
            fut.cancel()


def sweep(
    kcs: Iterable[Any],
    *,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
    chunksize: int | None = None,
    **options: Any,
) -> list[TuneResult]:
    """Tune many cantilevers with shared options; results in input order.

    Parameters
    ----------
    kcs : iterable
        Cantilever stiffnesses (N/m). A bad item gives that item status "error" and a
        ``message``; it never aborts the sweep.
    executor : concurrent.futures.Executor, optional
        A process pool or a Dask ``client.get_executor()``; work is sent in chunks and each
        worker builds its solvers once. None: in this process.
    progress : callable, optional
        ``progress(done, total)``.
    chunksize : int, optional
        Cases per chunk.
    **options
        The options of ``solver.tune``.

    Returns
    -------
    list of TuneResult
    """
    return list(
        iter_sweep(kcs, executor=executor, chunksize=chunksize, progress=progress, **options)
    )
