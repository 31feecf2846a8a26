"""Bands near Nyquist and half-Nyquist (issue 19): single tunes, sweeps, equality to the single.

At Te = 5 ms (Nyquist 628 rad/s), printed with a baseline from the same run (the default band
0.01-35 rad/s), medians:

- 0.01-600 rad/s was "out of reach" (every kc infeasible after the SQP/IPOPT fallback);
  certified gains exist there (Bfp at Bfp_max, g small, ψ_3 active at the top) and Newton
  finds them;
- 0.01-450 rad/s has the same active set with J flat in Kfp: Newton stalls at ~1e-9 and
  every attempt failed ("infeasible"); tuned by Newton since that stall is accepted;
- 0.01-620 rad/s is beyond reach for the engine: Newton reaches a KKT point whose gains fail
  the exact certificate, every kc infeasible (with its diagnosis);
- a requirement out of reach (free_motion_damping 0.5 N·s/m, default band): infeasible after
  the SQP/IPOPT fallback, with the diagnosis's best values;
- the mixed band 0.001-300 rad/s (``--mixed``).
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
B450 = {"w_min": 0.01, "w_max": 450.0}
BEYOND = {"w_min": 0.01, "w_max": 620.0}
MIXED = {"w_min": 0.001, "w_max": 300.0}
DEFAULT = {"w_min": 0.01, "w_max": 35.0}
SCALING = {"af": 6e6}
DAMPING_OUT_OF_REACH = {"free_motion_damping": 0.5}


def _strip(r: Any) -> dict[str, Any]:
    d = r.to_dict()
    d.pop("solver")
    return dict(d)


def _name(band: dict[str, float]) -> str:
    return f"{band['w_min']:g}-{band['w_max']:g} rad/s"


def singles(
    band: dict[str, float], n: int, requirements: Any = None
) -> tuple[float, float, Counter[tuple[str, str]]]:
    """Median and max time (s) of n single tunes of distinct kc, cold (memo cleared); an
    infeasible one includes its diagnosis."""
    times, paths = [], Counter()
    for kc in np.geomspace(0.0123, 47.0, n):
        fp.clear_cache()
        t0 = time.perf_counter()
        r = solver.tune(float(kc), scaling=SCALING, band=band, requirements=requirements)
        times.append(time.perf_counter() - t0)
        assert r.status == "optimal" or r.diagnosis is not None
        paths[(r.status, str(r.solver.nlp))] += 1
    return statistics.median(times), max(times), paths


def sweep(band: dict[str, float], n: int) -> tuple[float, list[Any]]:
    kcs = np.geomspace(0.01, 50.0, n)
    fp.clear_cache()
    t0 = time.perf_counter()
    res = solver.sweep(kcs, scaling=SCALING, band=band, chunksize=n)
    return time.perf_counter() - t0, res


def same_as_single(band: dict[str, float], res: list[Any], samples: int = 50) -> str:
    """Sampled items compared bit for bit with their single tunes (fresh memo each)."""
    n = len(res)
    kcs = np.geomspace(0.01, 50.0, n)
    idx = range(0, n, max(1, n // samples))
    same = 0
    for i in idx:
        fp.clear_cache()
        same += _strip(res[i]) == _strip(solver.tune(float(kcs[i]), scaling=SCALING, band=band))
    return f"equal to the single tune (bit for bit, sampled): {same}/{len(idx)}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000, help="cases of each sweep")
    ap.add_argument("--singles", type=int, default=60, help="single tunes per band")
    ap.add_argument("--mixed", action="store_true", help="also the mixed band")
    a = ap.parse_args()
    solver.warmup()
    base, _, _ = singles(DEFAULT, a.singles)
    print(f"solver.tune, default band {_name(DEFAULT)} (baseline, median): {base * 1e3:.3g} ms")
    for band, target in ((NEAR, 2.0), (B450, 2.0), (BEYOND, 2.0)):
        med, worst, paths = singles(band, a.singles)
        print(
            f"solver.tune on {_name(band)}, {a.singles} distinct kc, cold (median, with the "
            f"diagnosis when infeasible): {verdict(med * 1e3, target, 'ms')}, max "
            f"{worst * 1e3:.3g} ms (ratio {med / base:.2f}x the default band); {dict(paths)}"
        )
    med, worst, paths = singles(DEFAULT, a.singles, DAMPING_OUT_OF_REACH)
    print(
        f"solver.tune, requirement out of reach {DAMPING_OUT_OF_REACH} (median, with the "
        f"diagnosis): {verdict(med * 1e3, 2.0, 'ms')}, max {worst * 1e3:.3g} ms (ratio "
        f"{med / base:.2f}x); {dict(paths)}"
    )
    t_def, _ = sweep(DEFAULT, a.n)
    print(f"solver.sweep, {a.n} distinct kc (af = 6e6), default band: {verdict(t_def, 0.3, 's')}")
    bands = [(NEAR, 5.0), (B450, 5.0), (BEYOND, 5.0)] + ([(MIXED, 2.0)] if a.mixed else [])
    for band, target in bands:
        t, res = sweep(band, a.n)
        st = Counter((r.status, str(r.solver.nlp)) for r in res)
        print(
            f"solver.sweep, {a.n} kc on {_name(band)}: {verdict(t, target, 's')} "
            f"({t / t_def:.2f}x the default band); {dict(st)}"
        )
        print("  " + same_as_single(band, res))


if __name__ == "__main__":
    main()
