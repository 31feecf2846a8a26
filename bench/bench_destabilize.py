"""Benchmark of the destabilizing pair (sim.destabilize): what a failing certificate costs.

Printed, for the paper's gains (Kfp 100, Bfp 2, Gn 48 at Af 6e6, Ad 5e4, kc 2.4; C3 < 0 from
34.83 rad/s on the band to 35 rad/s):

- the median time of ``destabilizing_pair`` (the construction and the verified pole);
- in the same run, the baseline: ``solver.analyze`` of certified gains (the tuned ones, no
  pair to build) against ``analyze`` of the paper's (with the pair), and their ratio;
- the pair's pole (growth rate, frequency) and where it was built.
"""

from __future__ import annotations

from bench._timing import median_s
from bilatune import models, sim, solver
from bilatune.sim.destabilize import destabilizing_pair

KC = 2.4
PAPER = {"gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}, "scaling": {"af": 6e6, "ad": 5e4}}


def main() -> None:
    """Print the medians and the ratio of analyze with a pair to analyze without one."""
    p = models.PAPER_PLANT
    c = sim.FPController(100.0, 2.0, 48.0, 6e6, 5e4, p.te)
    w_c = models.first_failure(6e6, 5e4, 100.0, 2.0, 48.0, p)
    assert w_c is not None
    pair = median_s(lambda: destabilizing_pair(c, KC, p, w_c, band_top=35.0), repeat=30)
    d = destabilizing_pair(c, KC, p, w_c, band_top=35.0)
    t = solver.tune(KC, scaling={"af": 6e6}).to_dict()
    certified = {"gains": t["gains"], "scaling": t["scaling"]}
    base = median_s(lambda: solver.analyze(KC, **certified), repeat=30)
    failing = median_s(lambda: solver.analyze(KC, **PAPER), repeat=30)
    print(f"destabilizing_pair, the paper's gains: {1e3 * pair:.3g} ms (median of 30)")
    if d.pole is not None:
        print(
            f"  pole |z| = {d.pole.modulus:.6g}, growth {d.pole.growth_rate:.4g} 1/s at "
            f"{d.pole.frequency:.4g} Hz, built at {d.w:.4g} rad/s (in band: {d.in_band})"
        )
    print(f"analyze, certified gains (baseline): {1e3 * base:.3g} ms")
    print(f"analyze, the paper's gains (with the pair): {1e3 * failing:.3g} ms")
    print(f"ratio: {failing / base:.3g}x")


if __name__ == "__main__":
    main()
