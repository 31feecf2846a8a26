"""Benchmark of solver/: single tunes against an SLSQP baseline, determinism, 10,000-case sweeps.

Printed (medians; the machine has 2 cores shared with other work, so absolute times drift and
the same-process ratio is the figure to trust):

- a single tune on held-out-like random plants and scalings (every request a new context:
  nothing to reuse), and scipy's SLSQP on the same problem (same objective, the same numpy
  Llewellyn constraints on the band's 400 points, the same bounds, the same start) on the same
  cases; our objective is checked against SLSQP's so the comparison is between equals; the
  share of cases that needed the SQP or IPOPT fallback;
- one request answered after 100 different histories (single tunes, sweeps, other contexts):
  the number of distinct answers (1 is right);
- 10,000 distinct cases (af = 6e6 fixed, kc log-spaced 0.01-50 N/m) through ``solver.sweep``,
  batched in this process and over 2 worker processes: wall time (one process: its CPU time
  too, and the part of it the cyclic garbage collector takes), peak memory, every item
  certified, and a sample compared bit for bit with single tunes in a fresh memo.
"""

from __future__ import annotations

import contextlib
import gc
import math
import resource
import statistics
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from bench._timing import verdict
from bilatune import models, solver
from bilatune.solver import fp
from bilatune.solver.grids import band_grid, slsqp, slsqp_constraints
from bilatune.solver.options import MARGIN, Band

N_SINGLE = 300
N_SLSQP = 40
#: Runs of each sweep (the median is printed: one run on a shared machine drifts a lot).
REPEAT = 3


def random_cases(n: int, seed: int = 0) -> list[tuple[float, dict[str, float], dict[str, float]]]:
    """(kc, plant, scaling) drawn around the paper's devices: every case its own context."""
    rng = np.random.default_rng(seed)

    def lu(lo: float, hi: float) -> float:
        return float(np.exp(rng.uniform(math.log(lo), math.log(hi))))

    out = []
    for _ in range(n):
        plant = {
            "mv": lu(0.1, 2.0),
            "bv": lu(0.02, 1.0),
            "tau1": lu(3e-4, 3e-3),
            "tau2": lu(1e-4, 1e-3),
            "te": lu(1e-3, 1e-2),
        }
        out.append((lu(0.01, 50.0), plant, {"af": lu(1e5, 1e9), "ad": lu(1e4, 1e6)}))
    return out


def slsqp_tune(s: float, plant: models.Plant, x0: np.ndarray) -> tuple[np.ndarray, float]:
    """Minimize the FP objective with SLSQP over the band's 400 Llewellyn constraints."""
    band = Band()
    cons = slsqp_constraints(band_grid(plant, band, 1), plant, MARGIN)
    bv = plant.bv

    def f(y: np.ndarray) -> float:
        k, _, g = np.exp(y)
        return float(s / k + 1.0 / (g * bv))

    bounds = [
        (math.log(1e-6), math.log(models.kfp_max(plant))),
        (math.log(1e-6), math.log(models.bfp_max(plant))),
        (math.log(1e-12), math.log(1e6)),
    ]
    return slsqp(f, x0, cons, bounds, maxiter=200, ftol=1e-10)


def bench_single() -> None:
    solver.warmup()
    cases = random_cases(N_SINGLE)
    ours = []
    engines: dict[str, int] = {}
    results = []
    for kc, plant, scaling in cases:
        t0 = time.perf_counter()
        r = solver.tune(kc, plant=plant, scaling=scaling)
        ours.append(time.perf_counter() - t0)
        engines[str(r.solver.nlp)] = engines.get(str(r.solver.nlp), 0) + 1
        results.append(r)
    t_ours = statistics.median(ours)
    base = []
    worst = -math.inf
    for (kc, plant, scaling), r in list(zip(cases, results, strict=True))[:N_SLSQP]:
        p = models.Plant(**plant)
        s = scaling["af"] * kc / scaling["ad"]
        # SLSQP from the engine's own generic start (the relaxation's Kfp, Bfp ~ Bv, Gn_lim/2).
        rr = fp.relax_case(fp.Context(p, Band(), 0.9, solver.Weights(), solver.Requirements()), s)
        k0 = float(rr.kfp)
        b0 = max(p.bv, k0 * p.te / 2 - p.bv + p.bv)
        x0 = np.log([k0, b0, 0.45 / (k0 * p.te / 2 + b0)])
        t0 = time.perf_counter()
        _, f_slsqp = slsqp_tune(s, p, x0)
        base.append(time.perf_counter() - t0)
        if r.ok:
            worst = max(worst, (r.transparency.objective - f_slsqp) / f_slsqp)
    t_base = statistics.median(base)
    fallback = sum(n for e, n in engines.items() if e in ("sqpmethod", "ipopt"))
    print(
        f"solver.tune, single, {N_SINGLE} random plants and scalings (median):",
        verdict(t_ours * 1e3, 0.5, "ms"),
    )
    print(
        f"  scipy SLSQP, same problem on the band's 400 points (median of {N_SLSQP}): "
        f"{t_base * 1e3:.3g} ms; speed-up "
        f"{verdict(t_base / t_ours, 15, 'x', higher_is_better=True)}"
    )
    print(f"  objective ours vs SLSQP: worst relative excess {worst:+.2e} (negative: ours lower)")
    print(
        "  path taken: "
        + ", ".join(f"{e} {n}" for e, n in sorted(engines.items()))
        + f"; SQP/IPOPT fallback {fallback}/{N_SINGLE} = {fallback / N_SINGLE:.1%} "
        f"(IPOPT {engines.get('ipopt', 0)})"
    )


def _answer(r: Any) -> str:
    d = r.to_dict()
    d.pop("solver")
    return repr(d)


def bench_determinism() -> None:
    kc, scaling = 1.7, {"af": 6e6}
    rng = np.random.default_rng(1)
    answers = set()
    for h in range(100):
        fp.clear_cache()
        others = [float(x) for x in np.exp(rng.uniform(math.log(0.01), math.log(50.0), 20))]
        if h % 3 == 0:
            for x in others[:4]:
                solver.tune(x, scaling=scaling)
            answers.add(_answer(solver.tune(kc, scaling=scaling)))
        elif h % 3 == 1:
            res = solver.sweep([*others, kc], scaling=scaling, chunksize=21)
            answers.add(_answer(res[-1]))
        else:
            solver.tune(kc, scaling=scaling, plant={"mv": 0.3})
            answers.add(_answer(solver.tune(kc, scaling=scaling)))
    print(
        "one request after 100 histories (single tunes, sweeps, other contexts):",
        verdict(len(answers), 1, "distinct answer(s)"),
    )


def bench_sweep() -> None:
    kcs = np.geomspace(0.01, 50.0, 10_000)
    # Two workers first, from a parent that holds nothing yet (forked workers inherit it).
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    two = []
    res2: list[Any] = []
    peak_parent = peak_kids = 0.0
    for rep in range(REPEAT):
        fp.clear_cache()
        res2 = []  # the next workers fork from a parent that does not hold these
        t0 = time.perf_counter()
        with ProcessPoolExecutor(max_workers=2) as ex:
            res2 = solver.sweep(kcs, executor=ex, scaling={"af": 6e6})
        two.append(time.perf_counter() - t0)
        if rep == 0:  # memory of the first run (later workers inherit a bigger parent)
            peak_parent = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            peak_kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    certified2 = sum(bool(r.ok and r.stability.certified) for r in res2)
    # The workers' answers as text (not tracked by the collector): the timed sweeps below run
    # in a process that holds no earlier sweep's objects, as a lab's process that sweeps once.
    answers2 = [_answer(r) for r in res2]
    del res2
    one, one_cpu, one_gc = [], [], []
    # Warm this process (its first in-process sweep pays the first calls of every piece).
    solver.sweep(kcs[:200], scaling={"af": 6e6})
    res: list[Any] = []
    for _ in range(REPEAT):
        fp.clear_cache()
        res = []
        with _collector_time() as collected:
            c0, t0 = time.process_time(), time.perf_counter()
            res = solver.sweep(kcs, scaling={"af": 6e6}, chunksize=kcs.size)
            one.append(time.perf_counter() - t0)
            one_cpu.append(time.process_time() - c0)
        one_gc.append(collected[0])
    # The same sweep while the process holds the earlier sweep's 10,000 results.
    held, held_gc = [], []
    for _ in range(REPEAT):
        fp.clear_cache()
        with _collector_time() as collected:
            t0 = time.perf_counter()
            again = solver.sweep(kcs, scaling={"af": 6e6}, chunksize=kcs.size)
            held.append(time.perf_counter() - t0)
        held_gc.append(collected[0])
        del again
    peak_one = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    certified = sum(bool(r.ok and r.stability.certified) for r in res)
    fp.clear_cache()
    sample = range(0, kcs.size, 10)
    t0 = time.perf_counter()
    same = sum(
        _answer(res[i]) == _answer(solver.tune(float(kcs[i]), scaling={"af": 6e6})) for i in sample
    )
    per_single = (time.perf_counter() - t0) / len(sample)
    same2 = sum(_answer(a) == b for a, b in zip(res, answers2, strict=True))
    t_one, t_two = statistics.median(one), statistics.median(two)
    print(
        f"solver.sweep, 10,000 distinct kc in 0.01-50 N/m (af = 6e6), batched, one process "
        f"(median of {REPEAT}):",
        verdict(t_one, 0.3, "s"),
        f"(peak RSS {peak_one:.0f} MB); {per_single * kcs.size / t_one:.1f}x the same cases "
        "tuned one by one here",
    )
    print(
        f"  CPU {statistics.median(one_cpu):.3f} s, of which Python's cyclic garbage collector "
        f"{statistics.median(one_gc):.3f} s (the library leaves the collector as it finds it)"
    )
    print(
        f"  the same while the process holds an earlier sweep's 10,000 results: "
        f"{statistics.median(held):.3f} s, the collector {statistics.median(held_gc):.3f} s"
    )
    print(
        f"  over 2 worker processes, chunks of 500, start-up included (median of {REPEAT}):",
        verdict(t_two, 1, "s"),
    )
    print(
        f"  peak RSS with workers: parent {peak_parent:.0f} MB (at start {rss0:.0f}) + 2 x "
        f"largest worker {peak_kids:.0f} MB -> "
        f"{verdict(peak_parent + 2 * peak_kids, 300, 'MB total')}"
    )
    print(
        f"  certified: {certified} and {certified2} of {kcs.size}; equal to the single tune "
        f"(bit for bit, every 10th): {same}/{len(sample)}; one process = two workers: "
        f"{same2}/{kcs.size}"
    )


@contextlib.contextmanager
def _collector_time() -> Iterator[list[float]]:
    """The CPU time (s) the cyclic garbage collector spends inside the block, observed through
    ``gc.callbacks`` (the collector itself left as it is)."""
    total = [0.0]
    start: list[float] = []

    def watch(phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            start.append(time.process_time())
        elif start:
            total[0] += time.process_time() - start.pop()

    gc.callbacks.append(watch)
    try:
        yield total
    finally:
        gc.callbacks.remove(watch)


def main() -> None:
    """Run the benchmarks (``--single``, ``--determinism`` or ``--sweep`` for one)."""
    args = set(sys.argv[1:])
    if not args or "--sweep" in args:
        bench_sweep()  # first: its workers fork from a parent that holds little
    if not args or "--single" in args:
        bench_single()
    if not args or "--determinism" in args:
        bench_determinism()


if __name__ == "__main__":
    main()
