"""solver.tune on the paper's case: certified gains, the contract's shape, the bounds held."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, solver
from tests.solver.reference import (
    AD_PAPER,
    AF_PAPER,
    BFP_PAPER,
    GN_PAPER,
    KC_PAPER,
    KFP_PAPER,
    WC_PAPER,
    certified_by_models,
)

RESULT_KEYS = {
    "status",
    "scheme",
    "kc",
    "keq",
    "scaling",
    "gains",
    "limits",
    "stability",
    "transparency",
    "active",
    "diagnosis",
    "solver",
}


def test_paper_hand_tuned_gains_fail_just_below_the_band_edge() -> None:
    wc = models.first_failure(AF_PAPER, AD_PAPER, KFP_PAPER, BFP_PAPER, GN_PAPER)
    assert wc is not None
    assert_allclose(wc, WC_PAPER, rtol=1e-4)
    assert not certified_by_models(AF_PAPER, AD_PAPER, KFP_PAPER, BFP_PAPER, GN_PAPER, 0.01, 35.0)


def test_tune_does_not_return_the_paper_gains_and_certifies_its_own(paper_tune: dict) -> None:
    d = paper_tune
    assert d["status"] == "optimal"
    g = d["gains"]
    assert not np.allclose(
        [g["kfp"], g["bfp"], g["gn"]], [KFP_PAPER, BFP_PAPER, GN_PAPER], rtol=1e-3
    )
    assert d["stability"]["certified"] is True
    # Independent check with models/ on a grid 30x denser than the band's.
    assert certified_by_models(AF_PAPER, AD_PAPER, g["kfp"], g["bfp"], g["gn"], 0.01, 35.0)
    assert d["stability"]["w_c"] >= 35.0
    wc = models.first_failure(AF_PAPER, AD_PAPER, g["kfp"], g["bfp"], g["gn"], w_min=0.01)
    assert wc is not None
    # Both are the first root of the same polynomial: agreement to rounding, not to a grid.
    assert_allclose(d["stability"]["w_c"], wc, rtol=1e-12)
    for k in ("c1_min", "c2_min", "c3_min"):
        assert d["stability"][k] >= 0.0
    # Proven, not sampled: no certificate grid.
    assert d["stability"]["method"] == "exact"
    assert d["stability"]["certified_points"] is None


def test_result_has_exactly_the_contract_keys(paper_tune: dict) -> None:
    assert set(paper_tune) == RESULT_KEYS
    assert set(paper_tune["gains"]) == {"kfp", "bfp", "gn"}
    assert set(paper_tune["scaling"]) == {"af", "ad"}
    assert set(paper_tune["limits"]) == {"gn_lim", "kfp_max", "bfp_min", "bfp_max"}
    assert {"certified", "band", "w_c", "c1_min", "c2_min", "c3_min"} <= set(
        paper_tune["stability"]
    )
    assert set(paper_tune["transparency"]) == {
        "contact_error",
        "free_motion_error",
        "damping_error",
        "objective",
        "relaxed_bound",
        "contact_stiffness_ratio",
        "free_motion_damping",
    }


def test_bounds_and_reported_figures_are_consistent(paper_tune: dict) -> None:
    d = paper_tune
    kfp, bfp, gn = (d["gains"][k] for k in ("kfp", "bfp", "gn"))
    lim = d["limits"]
    assert_allclose(lim["gn_lim"], models.gn_limit(AF_PAPER, AD_PAPER, kfp, bfp), rtol=1e-12)
    b = models.fp_bounds(kfp)
    assert_allclose(
        [lim["kfp_max"], lim["bfp_min"], lim["bfp_max"]],
        [b.kfp_max, b.bfp_min, b.bfp_max],
        rtol=1e-12,
    )
    assert gn <= 0.9 * lim["gn_lim"] * (1 + 1e-9)
    assert b.bfp_min <= bfp <= b.bfp_max
    assert kfp <= b.kfp_max
    t = d["transparency"]
    s = AF_PAPER * KC_PAPER / AD_PAPER
    assert_allclose(t["contact_error"], s / kfp, rtol=1e-12)
    assert_allclose(t["free_motion_error"], AF_PAPER / (AD_PAPER * gn * 0.1), rtol=1e-12)
    assert_allclose(t["damping_error"], bfp / 0.1, rtol=1e-12)
    assert_allclose(t["objective"], t["contact_error"] + t["free_motion_error"], rtol=1e-12)
    assert_allclose(t["contact_stiffness_ratio"], 1 / (1 + s / kfp), rtol=1e-12)
    assert_allclose(t["free_motion_damping"], AF_PAPER / (AD_PAPER * gn) + 0.1, rtol=1e-12)
    assert t["relaxed_bound"] <= t["objective"]
    # The felt contact stiffness at low frequency (Eq. 27) is the reported ratio of the ideal.
    w = np.array([1e-3])
    zop = models.zop_fp(AF_PAPER, AD_PAPER, kfp, bfp, gn, KC_PAPER, w)
    ideal = models.z_ideal(AF_PAPER, AD_PAPER, KC_PAPER, w)
    assert_allclose(abs(zop[0]) / abs(ideal[0]), t["contact_stiffness_ratio"], rtol=2e-2)


def test_default_request_reproduces_the_contract_example() -> None:
    # design.md's example result (default scaling: af = 5/(2.4*0.5e-6), ad = 0.25/5e-6).
    d = solver.tune(2.4).to_dict()
    assert_allclose(d["scaling"]["af"], 4166666.7, rtol=1e-7)
    assert_allclose(d["scaling"]["ad"], 50000.0, rtol=1e-12)
    assert_allclose(
        [d["gains"]["kfp"], d["gains"]["bfp"], d["gains"]["gn"]], [110.5, 2.01, 32.8], rtol=3e-3
    )
    assert_allclose(d["limits"]["gn_lim"], 36.4, rtol=2e-3)
    assert_allclose(d["transparency"]["objective"], 27.2, rtol=2e-3)
    assert_allclose(d["transparency"]["relaxed_bound"], 5.56, rtol=2e-3)
    assert set(d["active"]) == {"gn_limit", "llewellyn"}


def test_margin_tightens_the_gn_limit() -> None:
    for margin in (0.5, 0.9):
        d = solver.tune(2.4, margin=margin).to_dict()
        assert d["gains"]["gn"] <= margin * d["limits"]["gn_lim"] * (1 + 1e-9)


def test_scale_invariance_only_s_matters() -> None:
    # Same s = af*keq/ad with different af, ad: same Kfp, Bfp, same g = gn*ad/af.
    a = solver.tune(2.4, scaling={"af": 6e6, "ad": 5e4}).to_dict()
    b = solver.tune(2.4, scaling={"af": 1.2e7, "ad": 1e5}).to_dict()
    assert_allclose(a["gains"]["kfp"], b["gains"]["kfp"], rtol=1e-6)
    assert_allclose(a["gains"]["bfp"], b["gains"]["bfp"], rtol=1e-6)
    assert_allclose(a["gains"]["gn"] * 5e4 / 6e6, b["gains"]["gn"] * 1e5 / 1.2e7, rtol=1e-6)


@pytest.mark.parametrize("kc", [0.01, 0.05, 0.3, 2.4, 10.0, 48.0, 50.0])
def test_certified_across_the_stiffness_range(kc: float) -> None:
    d = solver.tune(kc, scaling={"af": AF_PAPER}).to_dict()
    assert d["status"] == "optimal"
    g, sc = d["gains"], d["scaling"]
    assert certified_by_models(sc["af"], sc["ad"], g["kfp"], g["bfp"], g["gn"], 0.01, 35.0)
    assert d["stability"]["w_c"] is None or d["stability"]["w_c"] >= 35.0


def test_contact_changes_keq_and_uses_it() -> None:
    d = solver.tune(2.4, contact={"force": 10e-9}).to_dict()
    ks = models.hertz_stiffness(10e-9)
    assert_allclose(d["keq"], models.equivalent_stiffness(2.4, ks), rtol=1e-12)
    assert d["keq"] < 2.4
    s = d["scaling"]["af"] * d["keq"] / d["scaling"]["ad"]
    assert_allclose(d["transparency"]["contact_error"], s / d["gains"]["kfp"], rtol=1e-12)


def test_wider_band_is_harder_and_stays_certified() -> None:
    narrow = solver.tune(2.4, band={"w_max": 35.0}).to_dict()
    wide = solver.tune(2.4, band={"w_max": 60.0}).to_dict()
    assert wide["status"] == "optimal"
    assert wide["transparency"]["objective"] >= narrow["transparency"]["objective"]
    g, sc = wide["gains"], wide["scaling"]
    assert certified_by_models(sc["af"], sc["ad"], g["kfp"], g["bfp"], g["gn"], 0.01, 60.0)


def test_other_plant_is_used() -> None:
    plant = {"mv": 0.2, "bv": 0.3, "tau1": 1e-3, "tau2": 1e-3, "te": 0.002}
    d = solver.tune(2.4, plant=plant).to_dict()
    p = models.Plant(**plant)
    assert d["status"] == "optimal"
    assert_allclose(d["limits"]["kfp_max"], 4 * 0.2 / 0.002**2, rtol=1e-12)
    g, sc = d["gains"], d["scaling"]
    assert certified_by_models(sc["af"], sc["ad"], g["kfp"], g["bfp"], g["gn"], 0.01, 35.0, plant=p)


def test_damping_weight_lowers_bfp() -> None:
    a = solver.tune(2.4).to_dict()
    b = solver.tune(2.4, weights={"damping": 1.0}).to_dict()
    assert b["gains"]["bfp"] <= a["gains"]["bfp"] * (1 + 1e-9)
    assert math.isclose(
        b["transparency"]["objective"],
        b["transparency"]["contact_error"]
        + b["transparency"]["free_motion_error"]
        + b["transparency"]["damping_error"],
        rel_tol=1e-12,
    )


def test_band_points_do_not_change_a_tuning() -> None:
    """The certificate is exact: the band's grid size (a v1 field) changes nothing."""
    a = solver.tune(KC_PAPER, scaling={"af": AF_PAPER, "ad": AD_PAPER}, band={"points": 2})
    b = solver.tune(KC_PAPER, scaling={"af": AF_PAPER, "ad": AD_PAPER}, band={"points": 5000})
    da, db = a.to_dict(), b.to_dict()
    da.pop("solver"), db.pop("solver")
    assert da == db
    assert a.stability.method == "exact"
