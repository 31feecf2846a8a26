"""A band close to Nyquist (0.01-600 rad/s at Te = 5 ms) is tunable: certified gains exist.

The engine said "infeasible" there ("no FP gains are absolutely stable on the band, whatever
the objective") when its SQP fallback's active set (Bfp_max and ψ_1, ψ_2, ψ_3 at the top: four
constraints on three gains) did not converge under Newton. The witness below is certified by
the exact certificate and by the complex formulas on a dense grid, so that claim was false.
"""

from __future__ import annotations

import pytest

from bilatune import models, solver
from tests.solver.reference import certified_by_models

BAND = {"w_min": 0.01, "w_max": 600.0}
SCALING = {"af": 6e6}


def test_the_band_has_certified_gains() -> None:
    p = models.Plant()
    kfp, bfp, g = 100.0, 0.999 * models.bfp_max(p), 1e-6
    cert = models.llewellyn_certificate(kfp, bfp, g, p, w_min=0.01, w_max=600.0, w_limit=None)
    assert cert.certified and cert.method == "exact"
    assert bfp >= kfp * p.te / 2 - p.bv and g <= 0.9 / (kfp * p.te / 2 + bfp)
    # Independently: C1, C2, C3 from the complex formulas (af = ad = 1, so gn = g).
    assert certified_by_models(1.0, 1.0, kfp, bfp, g, 0.01, 600.0)


@pytest.mark.parametrize("kc", [0.5, 2.4, 20.0])
def test_a_tune_on_the_band_finds_certified_gains(kc: float) -> None:
    r = solver.tune(kc, scaling=SCALING, band=BAND)
    assert r.status == "optimal", r.diagnosis
    assert r.stability is not None and r.stability.certified
    assert r.gains is not None and r.limits is not None and r.limits.gn_lim is not None
    g, sc = r.gains, r.scaling
    assert certified_by_models(sc.af, sc.ad, g.kfp, g.bfp, g.gn, 0.01, 600.0)
    assert g.gn <= 0.9 * r.limits.gn_lim
    # At least as good as the witness gains of the test above.
    s = sc.af * r.keq / sc.ad
    witness = s / 100.0 + 1.0 / (1e-6 * models.Plant().bv)
    assert r.transparency is not None and r.transparency.objective < witness


def test_every_sweep_item_on_the_band_is_its_single_tune() -> None:
    kcs = [0.3, 0.9, 2.4, 7.0, 30.0]
    swept = solver.sweep(kcs, scaling=SCALING, band=BAND)
    solver.clear_cache()
    for kc, a in zip(kcs, swept, strict=True):
        b = solver.tune(kc, scaling=SCALING, band=BAND)
        da, db = a.to_dict(), b.to_dict()
        da.pop("solver")
        db.pop("solver")
        assert da == db
