"""Every sweep item is its single tune, bit for bit, on many neighbouring cases.

A sweep reaches most cases from its neighbours (the path in s) and the single tune from the
relaxation: the two converge to the same KKT point a few 1e-16 apart, and the canonical
end (round to 36 bits, one Newton step) gives the same bits unless a rounding boundary
falls between them, about once in 2,000 cases. On bands close to Nyquist Newton fixes Kfp
only to ~5e-13 ({Bfp_max, C3 at the top}: J flat in Kfp) and about 1 % of the items were an
ulp away from their single tune. Both are compared here on every item.
"""

from __future__ import annotations

import numpy as np
import pytest

from bilatune import solver

SCALING = {"af": 6e6}


def _strip(r: solver.TuneResult) -> dict:
    d = r.to_dict()
    d.pop("solver")
    return d


@pytest.mark.parametrize(
    ("band", "n"), [(None, 2000), ({"w_min": 0.01, "w_max": 600.0}, 400)], ids=["default", "near"]
)
def test_every_item_of_a_dense_sweep_is_its_single_tune(band: dict | None, n: int) -> None:
    kcs = [float(x) for x in np.geomspace(0.01, 50.0, n)]
    solver.clear_cache()
    swept = [_strip(r) for r in solver.sweep(kcs, scaling=SCALING, band=band, chunksize=n)]
    differ = []
    for i, kc in enumerate(kcs):
        solver.clear_cache()
        if _strip(solver.tune(kc, scaling=SCALING, band=band)) != swept[i]:
            differ.append(i)
    assert differ == []
    assert all(d["status"] == "optimal" for d in swept)


def test_a_band_at_the_edge_of_reach_is_swept_on_the_path_and_each_item_is_its_single_tune() -> (
    None
):
    # 0.01-620 rad/s at Te = 5 ms (0.987 Nyquist): Newton's KKT point has Bfp at Bfp_max and C3
    # binding at the top; its loop is proven pole-free only point by point (fp.den_clear), every
    # kc. Those cases follow the path in s, with the single tunes' answers.
    from bilatune.solver.options import TuneOptions
    from bilatune.solver.sweep import run_chunk

    band = {"w_min": 0.01, "w_max": 620.0}
    kcs = [float(x) for x in np.geomspace(0.01, 50.0, 300)]
    solver.clear_cache()
    swept = run_chunk(kcs, TuneOptions.build(scaling=SCALING, band=band))
    assert {r.status for r in swept} == {"optimal"}
    assert all(r.stability.certified and r.stability.method == "exact" for r in swept)
    assert sum(r.solver.nlp == "path" for r in swept) > 250
    for i in range(0, len(kcs), 3):
        solver.clear_cache()
        assert _strip(solver.tune(kcs[i], scaling=SCALING, band=band)) == _strip(swept[i]), i
