"""Benchmark of the robust certificate (models.robust) against a Monte-Carlo check of its box.

Printed, for the paper's case (kc 2.4 with the default tuning's gains; ±20 % on mv, bv, τ1,
τ2 and ±2 % on te; band 0.01-35 rad/s) and for a case the box certifies (the paper's gains
Kfp 100, Bfp 2, Gn 48 at Af 6e6, Ad 5e4 on 0.01-25 rad/s, same box):

- the verdict, the boxes processed, and the median time of ``robust_certificate``
  (target ≤ 20 ms for the paper's case);
- in the same run, the baseline: 1,000 random plants of the same box (corners included),
  each through the exact nominal certificate ``models.llewellyn_certificate``, its median
  time, how many plants fail, and the ratio of the two times;
- DFF: ``dff_gamma_sampled_robust`` on the same box, its gap, and its time.
"""

from __future__ import annotations

import time

import numpy as np

from bench._timing import median_s, verdict
from bilatune import models, solver
from bilatune.models.dff_robust import dff_gamma_sampled_robust
from bilatune.models.robust import robust_certificate
from tests.helpers import PAPER_BOX

PLANT = models.PAPER_PLANT
NAMES = ("mv", "bv", "tau1", "tau2", "te")


def _plants(n: int, rng: np.random.Generator) -> list[models.Plant]:
    lo = np.array([PAPER_BOX[x][0] for x in NAMES])
    hi = np.array([PAPER_BOX[x][1] for x in NAMES])
    corners = [[(lo, hi)[(i >> j) & 1][j] for j in range(5)] for i in range(32)]
    pts = np.vstack([corners, lo + (hi - lo) * rng.random((n - 32, 5))])
    return [models.Plant(**dict(zip(NAMES, map(float, p), strict=True))) for p in pts]


def _monte_carlo(k: float, b: float, g: float, w_max: float, plants: list[models.Plant]) -> int:
    return sum(
        not models.llewellyn_certificate(k, b, g, p, w_min=0.01, w_max=w_max).certified
        for p in plants
    )


def case(
    label: str,
    k: float,
    b: float,
    g: float,
    gn: float,
    w_max: float,
    repeat: int,
    target: bool = False,
) -> None:
    rc = robust_certificate(k, b, g, PLANT, PAPER_BOX, 0.01, w_max, gn=gn)
    t_r = median_s(
        lambda: robust_certificate(k, b, g, PLANT, PAPER_BOX, 0.01, w_max, gn=gn), repeat=repeat
    )
    plants = _plants(1000, np.random.default_rng(16))
    fails = _monte_carlo(k, b, g, w_max, plants)
    t_mc = median_s(lambda: _monte_carlo(k, b, g, w_max, plants), repeat=3, warmup=1)
    print(f"{label}: certified {rc.certified}, boxes {rc.boxes}")
    if rc.counterexample is not None:
        ce = rc.counterexample
        print(
            f"  counterexample mv {ce['mv']:.4g} bv {ce['bv']:.4g} te {ce['te']:.4g} at "
            f"w {ce['w']:.4g} rad/s: C{ce['condition']} = {ce['value']:.3g}"
        )
    print(f"  robust_certificate median: {t_r * 1e3:.3g} ms")
    print(
        f"  baseline, 1,000 plants through the exact nominal certificate: {t_mc * 1e3:.3g} ms "
        f"({fails} fail); ratio baseline/robust {t_mc / t_r:.3g}"
    )
    if target:
        print("  paper's case:", verdict(t_r * 1e3, 20, "ms"))


def main() -> None:
    """The paper's case (default tuning gains), a certified case, then DFF."""
    r = solver.tune(2.4).to_dict()
    gains, sc = r["gains"], r["scaling"]
    g = gains["gn"] * sc["ad"] / sc["af"]
    case(
        "paper's case, default tuning's gains",
        gains["kfp"],
        gains["bfp"],
        g,
        gains["gn"],
        35.0,
        50,
        True,
    )
    case("paper's gains on 0.01-25 rad/s", 100.0, 2.0, 48.0 * 5e4 / 6e6, 48.0, 25.0, 5)
    for kw in ({"delay": 1}, {"operator_damping": 0.5}):
        t0 = time.perf_counter()
        rc = robust_certificate(100.0, 2.0, 48.0 * 5e4 / 6e6, PLANT, PAPER_BOX, 0.01, 25.0, **kw)
        print(
            f"paper's gains on 0.01-25 rad/s with {kw}: certified {rc.certified}, "
            f"boxes {rc.boxes}, {(time.perf_counter() - t0) * 1e3:.3g} ms (one run)"
        )
    t0 = time.perf_counter()
    d = dff_gamma_sampled_robust(PLANT, PAPER_BOX, 0)
    t_d = time.perf_counter() - t0
    gap = (d.gamma_attained - d.gamma_lower) / d.gamma_attained
    print(
        f"DFF gamma_s over the box: proven >= {d.gamma_lower:.4g} N/m, attained "
        f"{d.gamma_attained:.4g} N/m (gap {gap:.1%}, {d.boxes} boxes) in {t_d * 1e3:.3g} ms; "
        f"nominal {models.dff_gamma_sampled(PLANT):.4g} N/m"
    )


if __name__ == "__main__":
    main()
