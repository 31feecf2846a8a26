"""Bands near Nyquist and half-Nyquist (issue 19): single tunes, sweeps, equality to the single.

The band 0.01-600 rad/s at Te = 5 ms (Nyquist 628 rad/s) was "out of reach": every kc came
back infeasible after the SQP/IPOPT fallback. Certified gains exist there (Bfp at Bfp_max,
g small, ψ_3 active at the top); the engine now finds them by Newton. The mixed band
0.001-300 rad/s needs the fallback on many cases. Baseline in the same run: the single tune
and the sweep on the default band (0.01-35 rad/s).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter
from typing import Any

import numpy as np

from bench._timing import verdict
from bilatune import solver
from bilatune.solver import fp

NEAR = {"w_min": 0.01, "w_max": 600.0}
MIXED = {"w_min": 0.001, "w_max": 300.0}
DEFAULT = {"w_min": 0.01, "w_max": 35.0}
SCALING = {"af": 6e6}


def _strip(r: Any) -> dict[str, Any]:
    d = r.to_dict()
    d.pop("solver")
    return dict(d)


def singles(band: dict[str, float], n: int) -> tuple[float, float, Counter[tuple[str, str]]]:
    """Median and max time (s) of n single tunes of distinct kc, cold (memo cleared)."""
    times, paths = [], Counter()
    for kc in np.geomspace(0.0123, 47.0, n):
        fp.clear_cache()
        t0 = time.perf_counter()
        r = solver.tune(float(kc), scaling=SCALING, band=band)
        times.append(time.perf_counter() - t0)
        paths[(r.status, str(r.solver.nlp))] += 1
    return statistics.median(times), max(times), paths


def sweep(band: dict[str, float], n: int) -> tuple[float, list[Any]]:
    kcs = np.geomspace(0.01, 50.0, n)
    fp.clear_cache()
    t0 = time.perf_counter()
    res = solver.sweep(kcs, scaling=SCALING, band=band, chunksize=n)
    return time.perf_counter() - t0, res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000, help="cases of each sweep")
    ap.add_argument("--singles", type=int, default=60, help="single tunes per band")
    ap.add_argument("--mixed", action="store_true", help="also the mixed band")
    a = ap.parse_args()
    solver.warmup()
    base, _, _ = singles(DEFAULT, a.singles)
    med, worst, paths = singles(NEAR, a.singles)
    print(
        f"solver.tune on {NEAR['w_min']}-{NEAR['w_max']} rad/s, {a.singles} distinct kc, cold "
        f"(median): {verdict(med * 1e3, 2.0, 'ms')}, max {worst * 1e3:.3g} ms; default band "
        f"{base * 1e3:.3g} ms (ratio {med / base:.2f}x); {dict(paths)}"
    )
    t_def, _ = sweep(DEFAULT, a.n)
    print(f"solver.sweep, {a.n} distinct kc (af = 6e6), default band: {verdict(t_def, 0.3, 's')}")
    t_near, res = sweep(NEAR, a.n)
    st = Counter((r.status, str(r.solver.nlp)) for r in res)
    print(
        f"solver.sweep, {a.n} kc on {NEAR['w_min']}-{NEAR['w_max']} rad/s: "
        f"{verdict(t_near, 5.0, 's')} ({t_near / t_def:.2f}x the default band); {dict(st)}"
    )
    idx = range(0, a.n, max(1, a.n // 50))
    fp.clear_cache()
    kcs = np.geomspace(0.01, 50.0, a.n)
    same = sum(
        _strip(res[i]) == _strip(solver.tune(float(kcs[i]), scaling=SCALING, band=NEAR))
        for i in idx
    )
    print(f"  equal to the single tune (bit for bit, sampled): {same}/{len(idx)}")
    if a.mixed:
        t_mix, res = sweep(MIXED, a.n)
        st = Counter((r.status, str(r.solver.nlp)) for r in res)
        print(
            f"solver.sweep, {a.n} kc on {MIXED['w_min']}-{MIXED['w_max']} rad/s: "
            f"{verdict(t_mix, 2.0, 's')}; {dict(st)}"
        )


if __name__ == "__main__":
    main()
