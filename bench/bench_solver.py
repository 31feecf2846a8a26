"""Benchmark of solver/: a single tune against a scipy SLSQP baseline, and a 10,000-case sweep.

The SLSQP baseline solves the same problem (same objective, the same numpy Llewellyn
constraints on the band's 400 points, the same bounds) from the same start, in this process,
and its answer is checked against ours so the comparison is between equals.
"""

from __future__ import annotations

import math
import resource
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy.optimize import minimize

from bench._timing import verdict
from bilatune import solver
from bilatune.models import PAPER_PLANT
from bilatune.solver.fp import Context
from bilatune.solver.grids import band_grid, margins
from bilatune.solver.options import Band, Requirements, Weights


def slsqp_tune(s: float, x0: np.ndarray) -> tuple[np.ndarray, float]:
    """Minimize the FP objective with SLSQP over the band's 400 Llewellyn constraints."""
    p = PAPER_PLANT
    ctx = Context(p, Band(), 0.9, Weights(), Requirements())
    grid = band_grid(p, ctx.band, 1)

    def unpack(y: np.ndarray) -> tuple[float, float, float]:
        k, b, g = np.exp(y)
        return float(k), float(b), float(g)

    def f(y: np.ndarray) -> float:
        k, _, g = unpack(y)
        return s / k + 1.0 / (g * p.bv)

    def cons(y: np.ndarray) -> np.ndarray:
        k, b, g = unpack(y)
        a, bb, c3n, q2 = margins(grid, k, b, g, p.te)
        alg = [
            math.log(0.9) - y[2] - math.log(k * p.te / 2 + b),
            math.log(b + p.bv) - math.log(k * p.te / 2),
        ]
        return np.concatenate([alg, a / q2, bb / q2, c3n / (q2 * q2 * grid.wt2)])

    bounds = [
        (math.log(1e-6), math.log(ctx.kfp_max)),
        (math.log(1e-6), math.log(ctx.bfp_max)),
        (math.log(1e-6), math.log(1e6)),
    ]
    r = minimize(
        f,
        x0,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": cons}],
        options={"maxiter": 200, "ftol": 1e-10},
    )
    return np.exp(r.x), float(r.fun)


def bench_single() -> None:
    solver.warmup()
    rng = np.random.default_rng(0)
    kcs = np.exp(rng.uniform(math.log(0.01), math.log(50.0), 400))
    ours = []
    for kc in kcs:
        t0 = time.perf_counter()
        solver.tune(float(kc), scaling={"af": 6e6})
        ours.append(time.perf_counter() - t0)
    t_ours = statistics.median(ours)
    base = []
    worst = 0.0
    x0 = np.log([100.0, 2.0, 0.3])
    for kc in kcs[:40]:
        s = 6e6 * kc / 5e4
        t0 = time.perf_counter()
        _, f_slsqp = slsqp_tune(s, x0)
        base.append(time.perf_counter() - t0)
        f_ours = solver.tune(float(kc), scaling={"af": 6e6}).transparency["objective"]  # type: ignore[index]
        worst = max(worst, (f_ours - f_slsqp) / f_slsqp)
    t_base = statistics.median(base)
    print("solver.tune, single, varied kc (median of 400):", verdict(t_ours * 1e3, 2, "ms"))
    print(
        f"  scipy SLSQP baseline, same constraints (median of 40): {t_base * 1e3:.3g} ms;"
        f" speed-up {verdict(t_base / t_ours, 3, 'x', higher_is_better=True)}"
    )
    print(f"  objective ours vs SLSQP: worst relative excess {worst:+.2e} (negative: ours lower)")


def bench_sweep() -> None:
    kcs = np.geomspace(0.01, 50.0, 10_000)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as ex:
        res = solver.sweep(kcs, executor=ex, scaling={"af": 6e6})
    dt = time.perf_counter() - t0
    bad = sum(r.status != "optimal" for r in res)
    peak_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    peak_kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(
        "solver.sweep, 10,000 kc in 0.01-50 N/m, af = 6e6, 2 processes (incl. start-up):",
        verdict(dt, 5, "s"),
    )
    print(
        f"  not optimal: {bad}; peak RSS: parent {peak_self:.0f} MB, largest worker "
        f"{peak_kids:.0f} MB -> {verdict(peak_self + 2 * peak_kids, 500, 'MB total')}"
    )


def main() -> None:
    """Run both benchmarks (``--single`` or ``--sweep`` for one)."""
    args = set(sys.argv[1:])
    if not args or "--single" in args:
        bench_single()
    if not args or "--sweep" in args:
        bench_sweep()


if __name__ == "__main__":
    main()
