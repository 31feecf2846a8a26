"""Bands near Nyquist and half-Nyquist (issue 19): single tunes, sweeps, equality to the single.

At Te = 5 ms (Nyquist 628 rad/s), printed with a baseline from the same run (the default band
0.01-35 rad/s), medians:

- 0.01-600 rad/s was "out of reach" (every kc infeasible after the SQP/IPOPT fallback);
  certified gains exist there (Bfp at Bfp_max, g small, ψ_3 active at the top) and Newton
  finds them;
- 0.01-450 rad/s has the same active set with J flat in Kfp: Newton stalls at ~1e-9 and
  every attempt failed ("infeasible"); tuned by Newton since that stall is accepted;
- 0.01-620 rad/s (0.987 Nyquist) is at the edge of reach: Newton's KKT point (Bfp at Bfp_max,
  C3 binding at the top) is certified, its loop proven pole-free point by point
  (``fp.den_clear``); it was answered infeasible while a cruder bound refused that point;
- 0.01-625 rad/s was beyond the engine's reach (every attempt failed, then the SQP/IPOPT
  fallback): from 624.53 rad/s on, C3's margin at the band's top stays below the engine's
  ε = 1e-9 for every gain sampled, while certified gains exist; the margin is lowered there
  (``solver.infeasible.band_margin``) and Newton finds them: single tunes and a sweep;
- 0.01-627.5 rad/s (within 0.13 % of Nyquist) is beyond reach: the loop's pole test makes no
  claim there, so nothing is certified ("found none"); ``--beyond`` kc only;
- a requirement out of reach (free_motion_damping 0.5 N·s/m, default band): proved infeasible
  (``solver.infeasible``), with the diagnosis's best values: single tunes and a sweep;
- a requirement beyond the lightest free motion the engine reaches (2.0 N·s/m): infeasible by
  that optimum, before the search;
- the mixed band 0.001-300 rad/s (``--mixed``);
- the hard bands' tail, 0.01-623 and 0.01-624 rad/s (``--tail``): feasible, the same attempts as
  on 0.01-620 rad/s, but {Bfp_max, C3 at the top} stalls (as on 0.01-450 rad/s) for most kc
  before its retry answers, and at 624 rad/s the certificate needs the grid (its roots are
  within rounding of the band's top).

``--against DIR`` times the single tunes of another tree too (DIR holds a ``bilatune``
package, e.g. ``git archive main`` unpacked), interleaved with this one's in the same process,
and prints both medians and their ratio; ``--singles-only`` skips the sweeps.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from bench._timing import verdict
from bilatune import solver
from bilatune.solver import fp

NEAR = {"w_min": 0.01, "w_max": 600.0}
B450 = {"w_min": 0.01, "w_max": 450.0}
EDGE = {"w_min": 0.01, "w_max": 620.0}
BEYOND = {"w_min": 0.01, "w_max": 625.0}
FAR = {"w_min": 0.01, "w_max": 627.5}
MIXED = {"w_min": 0.001, "w_max": 300.0}
TAIL = ({"w_min": 0.01, "w_max": 623.0}, {"w_min": 0.01, "w_max": 624.0})
DEFAULT = {"w_min": 0.01, "w_max": 35.0}
SCALING = {"af": 6e6}
DAMPING_OUT_OF_REACH = {"free_motion_damping": 0.5}
#: Above the C1 bound (1.22 N·s/m), below the lightest free motion (2.47 N·s/m): not proved.
DAMPING_BEYOND_LIGHTEST = {"free_motion_damping": 2.0}


def _strip(r: Any) -> dict[str, Any]:
    d = r.to_dict()
    d.pop("solver")
    return dict(d)


def _name(band: dict[str, float]) -> str:
    return f"{band['w_min']:g}-{band['w_max']:g} rad/s"


def _times(
    tree: Any, band: dict[str, float], n: int, requirements: Any = None
) -> tuple[list[float], Counter[tuple[str, str]]]:
    """Times (s) of n single tunes of distinct kc by ``tree`` (a package with ``solver`` and
    ``solver.fp``), cold (memo cleared); an infeasible one includes its diagnosis."""
    times: list[float] = []
    paths: Counter[tuple[str, str]] = Counter()
    for kc in np.geomspace(0.0123, 47.0, n):
        tree.fp.clear_cache()
        t0 = time.perf_counter()
        r = tree.tune(float(kc), scaling=SCALING, band=band, requirements=requirements)
        times.append(time.perf_counter() - t0)
        assert r.status == "optimal" or r.diagnosis is not None
        paths[(r.status, str(r.solver.nlp))] += 1
    return times, paths


class _Tree:
    """``solver.tune`` and ``solver.fp`` of one source tree."""

    def __init__(self, solver_mod: Any, fp_mod: Any) -> None:
        self.tune, self.fp = solver_mod.tune, fp_mod


HERE = _Tree(solver, fp)


def singles(
    band: dict[str, float], n: int, requirements: Any = None
) -> tuple[float, float, Counter[tuple[str, str]]]:
    """Median and max time (s) of n single tunes of distinct kc, cold (memo cleared); an
    infeasible one includes its diagnosis."""
    times, paths = _times(HERE, band, n, requirements)
    return statistics.median(times), max(times), paths


def against(path: str) -> _Tree:
    """The ``bilatune`` package under ``path``, imported as ``bilatune_against`` (its imports
    are relative, so it runs beside this one in the same process)."""
    tmp = Path(tempfile.mkdtemp())
    (tmp / "bilatune_against").symlink_to(Path(path).resolve() / "bilatune")
    sys.path.insert(0, str(tmp))
    other = importlib.import_module("bilatune_against.solver")
    other.warmup()
    return _Tree(other, importlib.import_module("bilatune_against.solver.fp"))


def ab(other: _Tree, n: int, rounds: int, tail: bool = False) -> None:
    """Single tunes of this tree and ``other`` interleaved (alternating which goes first),
    ``rounds`` times n distinct kc per case: medians, and the ratio this/other."""
    cases = [("default", DEFAULT, None), ("0.01-600", NEAR, None), ("0.01-450", B450, None)]
    cases += [("0.01-625", BEYOND, None)]
    cases += [("0.01-620", EDGE, None), ("damping 0.5", DEFAULT, DAMPING_OUT_OF_REACH)]
    cases += [(f"0.01-{b['w_max']:g}", b, None) for b in TAIL] if tail else []
    print(f"A/B in one process: {rounds} rounds x {n} distinct kc, interleaved; medians")
    for name, band, req in cases:
        t: dict[str, list[float]] = {"this": [], "other": []}
        for i in range(rounds):
            order = (("this", HERE), ("other", other))
            for key, tree in order if i % 2 == 0 else order[::-1]:
                t[key] += _times(tree, band, n, req)[0]
        a, b = statistics.median(t["other"]), statistics.median(t["this"])
        print(f"  {name:12s} other {a * 1e3:7.3f} ms  this {b * 1e3:7.3f} ms  ratio {b / a:.3f}")


def sweep(
    band: dict[str, float], n: int, req: dict[str, float] | None = None
) -> tuple[float, list[Any]]:
    kcs = np.geomspace(0.01, 50.0, n)
    fp.clear_cache()
    t0 = time.perf_counter()
    res = solver.sweep(kcs, scaling=SCALING, band=band, chunksize=n, requirements=req)
    return time.perf_counter() - t0, res


def same_as_single(
    band: dict[str, float], res: list[Any], samples: int = 50, req: dict[str, float] | None = None
) -> str:
    """Sampled items compared bit for bit with their single tunes (fresh memo each)."""
    n = len(res)
    kcs = np.geomspace(0.01, 50.0, n)
    idx = range(0, n, max(1, n // samples))
    same = 0
    for i in idx:
        fp.clear_cache()
        alone = solver.tune(float(kcs[i]), scaling=SCALING, band=band, requirements=req)
        same += _strip(res[i]) == _strip(alone)
    return f"equal to the single tune (bit for bit, sampled): {same}/{len(idx)}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10_000, help="cases of each sweep")
    ap.add_argument("--singles", type=int, default=60, help="single tunes per band")
    ap.add_argument(
        "--beyond", type=int, default=12, help="single tunes and sweep items beyond reach"
    )
    ap.add_argument("--mixed", action="store_true", help="also the mixed band")
    ap.add_argument("--tail", action="store_true", help="also 0.01-623 and 0.01-624 rad/s")
    ap.add_argument("--singles-only", action="store_true", help="no sweeps")
    ap.add_argument("--against", metavar="DIR", help="A/B the single tunes with DIR/bilatune")
    ap.add_argument("--rounds", type=int, default=4, help="rounds of the A/B")
    a = ap.parse_args()
    solver.warmup()
    if a.against:
        ab(against(a.against), a.singles, a.rounds, a.tail)
    base, _, _ = singles(DEFAULT, a.singles)
    print(f"solver.tune, default band {_name(DEFAULT)} (baseline, median): {base * 1e3:.3g} ms")
    hard = [NEAR, B450, EDGE] + (list(TAIL) if a.tail else [])
    for band, target, n in ((b, 2.0, a.singles) for b in hard):
        med, worst, paths = singles(band, n)
        print(
            f"solver.tune on {_name(band)}, {n} distinct kc, cold (median, with the "
            f"diagnosis when infeasible): {verdict(med * 1e3, target, 'ms')}, max "
            f"{worst * 1e3:.3g} ms (ratio {med / base:.2f}x the default band); {dict(paths)}"
        )
    med, worst, paths = singles(BEYOND, a.singles)
    print(
        f"solver.tune beyond the old edge, {_name(BEYOND)}, {a.singles} distinct kc, cold "
        f"(median): {verdict(med * 1e3, 2.0, 'ms')}, max {worst * 1e3:.3g} ms (ratio "
        f"{med / base:.2f}x the default band); {dict(paths)}"
    )
    med, worst, paths = singles(FAR, a.beyond)
    print(
        f"solver.tune beyond reach, {_name(FAR)}, {a.beyond} distinct kc, cold (median, with "
        f"the diagnosis): {verdict(med * 1e3, 2.0, 'ms')}, max {worst * 1e3:.3g} ms (ratio "
        f"{med / base:.0f}x the default band); {dict(paths)}"
    )
    med, worst, paths = singles(DEFAULT, a.singles, DAMPING_OUT_OF_REACH)
    print(
        f"solver.tune, requirement out of reach {DAMPING_OUT_OF_REACH} (median, with the "
        f"diagnosis): {verdict(med * 1e3, 2.0, 'ms')}, max {worst * 1e3:.3g} ms (ratio "
        f"{med / base:.2f}x); {dict(paths)}"
    )
    med, worst, paths = singles(DEFAULT, a.singles, DAMPING_BEYOND_LIGHTEST)
    print(
        f"solver.tune, requirement beyond the lightest free motion {DAMPING_BEYOND_LIGHTEST} "
        f"(median, with the diagnosis): {verdict(med * 1e3, 2.0, 'ms')}, max "
        f"{worst * 1e3:.3g} ms (ratio {med / base:.2f}x); {dict(paths)}"
    )
    if a.singles_only:
        return
    t_def, _ = sweep(DEFAULT, a.n)
    print(f"solver.sweep, {a.n} distinct kc (af = 6e6), default band: {verdict(t_def, 0.3, 's')}")
    bands = [(NEAR, 5.0), (B450, 5.0), (EDGE, 5.0), (BEYOND, 5.0)]
    bands += [(MIXED, 2.0)] if a.mixed else []
    t, res = sweep(FAR, a.beyond)
    st = Counter((r.status, str(r.solver.nlp)) for r in res)
    print(
        f"solver.sweep, {a.beyond} kc beyond reach on {_name(FAR)}: {t:.3g} s, "
        f"{t / a.beyond * 1e3:.3g} ms a case (10,000 kc in 5 s needs 0.5 ms); {dict(st)}"
    )
    print("  " + same_as_single(FAR, res, a.beyond))
    t, res = sweep(DEFAULT, a.n, DAMPING_OUT_OF_REACH)
    st = Counter((r.status, str(r.solver.nlp)) for r in res)
    print(
        f"solver.sweep, {a.n} kc with {DAMPING_OUT_OF_REACH} (proved infeasible, with the "
        f"diagnoses): {verdict(t, 5.0, 's')} ({t / t_def:.2f}x the default band); {dict(st)}"
    )
    print("  " + same_as_single(DEFAULT, res, req=DAMPING_OUT_OF_REACH))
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
