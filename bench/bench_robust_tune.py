"""Benchmark of the robust tuning (issue 16): one robust tune, a 1,000-kc robust sweep.

Printed (medians; 2 shared cores: absolute times drift, the same-run baselines are the figures
to compare with):

- the robust tune of the paper's case (kc 2.4 N/m, Af 6e6, Ad 5e4) with ±20 % on mv, bv,
  tau1, tau2 and ±2 % on te, each repeat a fresh solve (caches cleared); the baselines: the
  nominal tune of the same case, and a Monte-Carlo check of the same box (1,000 random plants,
  each through the exact nominal certificate) on the robust gains; its robustness cost;
- 1,000 distinct kc (0.01-50 N/m, Af 6e6 fixed: every kc a new case) robust-tuned through
  ``solver.sweep`` over 2 worker processes: wall time, items certified, and a sample equal bit
  for bit to single tunes in this process.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from bench._timing import once_s, verdict
from bilatune import models, solver
from bilatune.solver import fp, robust_tune

SCALING = {"af": 6e6, "ad": 5e4}
P = models.Plant()
BOX = {
    "mv": [0.8 * P.mv, 1.2 * P.mv],
    "bv": [0.8 * P.bv, 1.2 * P.bv],
    "tau1": [0.8 * P.tau1, 1.2 * P.tau1],
    "tau2": [0.8 * P.tau2, 1.2 * P.tau2],
    "te": [0.98 * P.te, 1.02 * P.te],
}
REPEAT = 7
N_MC = 1000
N_SWEEP = 1000


def _fresh() -> None:
    fp.clear_cache()
    robust_tune.clear_cache()


def _timed(fn: Any, repeat: int = REPEAT) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeat):
        _fresh()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def monte_carlo(kfp: float, bfp: float, g: float, n: int = N_MC, seed: int = 0) -> int:
    """How many of ``n`` random plants of the box the exact nominal certificate proves."""
    rng = np.random.default_rng(seed)
    ok = 0
    for _ in range(n):
        p = models.Plant(
            mv=float(rng.uniform(*BOX["mv"])),
            bv=float(rng.uniform(*BOX["bv"])),
            te=float(rng.uniform(*BOX["te"])),
        )
        ok += models.llewellyn_certificate(kfp, bfp, g, p, w_min=0.01, w_max=35.0).certified
    return ok


def main() -> int:
    """Print the figures (``--sweep N``: the sweep's size, 1,000 by default)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--sweep", type=int, default=N_SWEEP, help="kc values of the sweep")
    n_sweep = ap.parse_args().sweep
    t_nom, r_nom = _timed(lambda: solver.tune(2.4, scaling=SCALING), repeat=50)
    t_rob, r = _timed(lambda: solver.tune(2.4, scaling=SCALING, uncertainty=BOX))
    if r.status != "optimal" or r.gains is None:
        print(f"robust tune of the paper's case: {r.status}, {r.diagnosis}")
        return 1
    g = r.gains.gn * SCALING["ad"] / SCALING["af"]
    t_mc = statistics.median(
        [once_s(lambda: monte_carlo(r.gains.kfp, r.gains.bfp, g)) for _ in range(3)]
    )
    ok_mc = monte_carlo(r.gains.kfp, r.gains.bfp, g)
    tr = r.transparency
    assert tr is not None and r.stability is not None
    robust = getattr(r.stability, "robust", None)
    print(
        f"robust tune, paper's case ±20 % (te ±2 %): {verdict(t_rob * 1e3, 200.0, 'ms')}; "
        f"nominal tune {t_nom * 1e3:.3g} ms (ratio {t_rob / t_nom:.3g}); Monte-Carlo check of "
        f"the box ({N_MC} plants, exact nominal certificate) {t_mc * 1e3:.4g} ms, "
        f"{ok_mc}/{N_MC} certified"
    )
    print(
        f"  gains kfp {r.gains.kfp:.6g} bfp {r.gains.bfp:.6g} gn {r.gains.gn:.6g}; "
        f"robust certified {getattr(robust, 'certified', None)}; J {tr.objective:.6g} against "
        f"nominal {r_nom.transparency.objective:.6g}: robustness_cost "
        f"{tr.robustness_cost:.5g}, driven by {tr.robustness_driver} "
        f"({tr.robustness_intervals}); rounds {r.solver.rounds}"
    )
    kcs = np.geomspace(0.01, 50.0, n_sweep)
    with ProcessPoolExecutor(2) as ex:
        ex.submit(int, 0).result()  # the workers started: their start-up is not the sweep's
        t0 = time.perf_counter()
        res = solver.sweep(kcs, executor=ex, scaling=SCALING, uncertainty=BOX)
        t_sweep = time.perf_counter() - t0
    certified = sum(
        1
        for x in res
        if x.status == "optimal" and getattr(getattr(x.stability, "robust", None), "certified", 0)
    )
    infeasible = sum(1 for x in res if x.status != "optimal")
    same = 0
    idx = list(range(0, n_sweep, max(1, n_sweep // 10)))
    t_one = []
    for i in idx:
        _fresh()
        t0 = time.perf_counter()
        one = solver.tune(float(kcs[i]), scaling=SCALING, uncertainty=BOX)
        t_one.append(time.perf_counter() - t0)
        same += one.gains == res[i].gains and one.status == res[i].status
    target = 20.0 * n_sweep / N_SWEEP
    t_single = statistics.median(t_one)
    print(
        f"{n_sweep}-kc robust sweep on 2 processes: {verdict(t_sweep, target, 's')} "
        f"({t_sweep / n_sweep * 1e3:.4g} ms a kc; the target is 20 s for {N_SWEEP}); "
        f"{certified} robust-certified, {infeasible} infeasible; {same}/{len(idx)} sampled "
        "items equal to their single tunes bit for bit"
    )
    print(
        f"  single robust tunes of those kc in this process: median {t_single * 1e3:.4g} ms; "
        f"the sweep's 2 processes x its time a kc over it: {2 * t_sweep / n_sweep / t_single:.3g}"
        " (below 1: the batch saves work)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
