"""The data behind the plots (solver.plotdata) checked against models/, not pixels.

Gains and scaling are the paper's (Remark 2: keq = 2.4 N/m, Af = 6e6, Ad = 0.05e6, Kfp = 100,
Bfp = 2, Gn = 48), so no tuning is involved: these tests need models/ only.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models
from bilatune.solver.plotdata import PLOT_KINDS, InfeasiblePlotError, plot_data

KC = 2.4  # N/m
AF, AD = 6e6, 0.05e6
GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}  # N/m, N·s/m, m/(N·s)
SCALING = {"af": AF, "ad": AD}
#: Paper, Fig. 14: C1, C2, C3 > 0 below ωc ≈ 35 rad/s (models computes 34.83).
WC_LOW, WC_HIGH = 34.5, 35.0
#: Paper, Eq. 14 and Fig. 7: Rmax = 21.7 at keq = 2.4 N/m; R = Af/Ad = 120 is unstable.
RMAX_KC_2_4 = 21.7
#: Exact: the plot data is models/ evaluated on the same grid.
RTOL = 1e-12


def _c(curve: dict[str, list[float]]) -> np.ndarray:
    return np.asarray(curve["mag"], dtype=float)


def test_bode_fp_is_models_zop_fp() -> None:
    d = plot_data("bode", kc=KC, gains=GAINS, scaling=SCALING)
    w = np.asarray(d["w"])
    k, b, g = GAINS["kfp"], GAINS["bfp"], GAINS["gn"]
    contact = models.zop_fp(AF, AD, k, b, g, KC, w)
    free = models.zop_fp(AF, AD, k, b, g, KC, w, contact=False)
    assert_allclose(_c(d["contact"]), np.abs(contact), rtol=RTOL)
    assert_allclose(_c(d["free"]), np.abs(free), rtol=RTOL)
    assert_allclose(d["contact"]["phase_deg"], np.degrees(np.unwrap(np.angle(contact))), atol=1e-9)
    assert_allclose(_c(d["ideal"]), np.abs(models.z_ideal(AF, AD, KC, w)), rtol=RTOL)
    approx = models.approx_fp(AF, AD, k, g, KC, w)
    assert_allclose(_c(d["asymptotes"]["contact_low"]), np.abs(approx.contact_low), rtol=RTOL)
    assert_allclose(_c(d["asymptotes"]["free_low"]), np.abs(approx.free_low), rtol=RTOL)
    assert_allclose(_c(d["asymptotes"]["high"]), np.abs(approx.high), rtol=RTOL)
    # The axis is the paper's (Figs. 12, 13), and the problem is echoed.
    assert w[0] == pytest.approx(1e-2) and w[-1] == pytest.approx(1e3)
    assert (d["scheme"], d["kc"], d["keq"], d["scaling"], d["gains"]) == (
        "fp",
        KC,
        KC,
        SCALING,
        GAINS,
    )


def test_bode_fp_low_frequency_free_motion_is_eq_30() -> None:
    """Free motion at low ω: |Zop| → Af/(Ad·Gn) + Bv = 2.6 N·s/m (Eq. 30)."""
    d = plot_data("bode", kc=KC, gains=GAINS, scaling=SCALING, w_range=[1e-3, 1e-2], points=5)
    expected = AF / (AD * GAINS["gn"]) + models.PAPER_PLANT.bv
    assert_allclose(d["free"]["mag"][0], expected, rtol=1e-4)
    assert_allclose(d["asymptotes"]["free_low"]["mag"], expected, rtol=RTOL)


def test_bode_dff_is_models_zop_dff() -> None:
    d = plot_data("bode", kc=KC, scheme="dff", scaling=SCALING)
    w = np.asarray(d["w"])
    assert d["scheme"] == "dff" and d["gains"] is None
    assert_allclose(_c(d["contact"]), np.abs(models.zop_dff(AF, AD, KC, w)), rtol=RTOL)
    assert_allclose(_c(d["free"]), np.abs(models.zop_dff(AF, AD, KC, w, contact=False)), rtol=RTOL)
    approx = models.approx_dff(AF, AD, KC, w)
    assert_allclose(_c(d["asymptotes"]["contact_low"]), np.abs(approx.contact_low), rtol=RTOL)
    # Fig. 5: a spring (-90°) at low ω; the master's inertia (+90°, i.e. -270° unwrapped, as
    # on the paper's axis) at high ω.
    assert d["contact"]["phase_deg"][0] == pytest.approx(-90.0, abs=0.1)
    assert d["contact"]["phase_deg"][-1] % 360.0 == pytest.approx(90.0, abs=0.1)


def test_bode_with_hertz_contact_uses_keq_in_series() -> None:
    d = plot_data("bode", kc=KC, gains=GAINS, scaling=SCALING, contact={"force": 1e-8})
    ks = models.hertz_stiffness(1e-8)
    keq = models.equivalent_stiffness(KC, ks)
    assert d["keq"] == pytest.approx(keq, rel=RTOL)
    w = np.asarray(d["w"])
    zop = models.zop_fp(AF, AD, 100.0, 2.0, 48.0, keq, w)
    assert_allclose(_c(d["contact"]), np.abs(zop), rtol=RTOL)


def test_llewellyn_is_models_llewellyn_with_wc() -> None:
    d = plot_data("llewellyn", kc=KC, gains=GAINS, scaling=SCALING)
    w = np.asarray(d["w"])
    c1, c2, c3 = models.llewellyn(AF, AD, 100.0, 2.0, 48.0, w)
    assert_allclose(d["c1"], c1, rtol=RTOL)
    assert_allclose(d["c2"], c2, rtol=RTOL)
    assert_allclose(d["c3"], c3, rtol=RTOL)
    assert d["band"] == [0.01, 35.0]
    assert WC_LOW < d["w_c"] < WC_HIGH
    assert d["w_c"] == pytest.approx(models.first_failure(AF, AD, 100.0, 2.0, 48.0, w_min=0.01))
    # The paper's gains fail just inside the default band (34.83 < 35): not certified on it.
    assert d["certified"] is False
    below = w < d["w_c"]
    assert np.all(np.minimum(np.minimum(c1, c2), c3)[below] >= 0)
    narrow = plot_data("llewellyn", kc=KC, gains=GAINS, scaling=SCALING, band={"w_max": 30.0})
    assert narrow["certified"] is True


def test_llewellyn_refuses_dff() -> None:
    with pytest.raises(ValueError, match=r"^scheme: "):
        plot_data("llewellyn", kc=KC, scheme="dff", scaling=SCALING)


def test_region_boundaries_are_models_dff_r_max() -> None:
    keqs = [0.05, 2.4, 48.0]
    d = plot_data("region", keqs=keqs, points=40)
    ad = np.asarray(d["ad"])
    af = np.asarray(d["af"])
    assert d["gamma"] == pytest.approx(models.dff_gamma(), rel=RTOL)
    assert [r["keq"] for r in d["regions"]] == keqs
    assert d["gamma_sampled"] == pytest.approx(models.dff_gamma_sampled(), rel=RTOL)
    for reg in d["regions"]:
        r_max = models.dff_r_max(reg["keq"])
        r_max_s = models.dff_r_max_sampled(reg["keq"])
        assert reg["r_max"] == pytest.approx(r_max, rel=RTOL)
        assert reg["r_max_sampled"] == pytest.approx(r_max_s, rel=RTOL)
        assert_allclose(reg["af_boundary"], r_max * ad, rtol=RTOL)
        assert_allclose(reg["af_boundary_sampled"], r_max_s * ad, rtol=RTOL)
        stable = np.asarray(reg["stable"])
        assert stable.shape == (af.size, ad.size)
        # The shaded region is the sampled loop's: the rig runs at Te.
        assert np.array_equal(stable, af[:, None] / ad[None, :] < r_max_s)
    assert d["regions"][1]["r_max"] == pytest.approx(RMAX_KC_2_4, rel=2e-3)
    assert d["regions"][1]["r_max_sampled"] == pytest.approx(12.96 / 2.4, rel=1e-3)
    assert d["point"] is None


def test_region_marks_the_operating_point_and_agrees_with_the_poles() -> None:
    d = plot_data("region", kc=KC, scaling=SCALING)
    p = d["point"]
    assert p["r"] == pytest.approx(AF / AD) and p["stable"] is False
    poles = models.dff_poles(AF, AD, KC)
    assert (np.max(poles.real) < 0) == p["stable"]
    # A stable setting of the paper: Af = 0.12e6 gives R = 2.4 < 5.4 (sampled) < 21.7.
    ok = plot_data("region", kc=KC, scaling={"af": 0.12e6, "ad": AD})["point"]
    assert ok["stable"] is True and np.max(models.dff_poles(0.12e6, AD, KC).real) < 0
    assert np.max(np.abs(models.dff_poles_sampled(0.12e6, AD, KC))) < 1
    # R = 10: stable for the continuous loop (Eq. 6), not for the loop sampled at 5 ms.
    mid = plot_data("region", kc=KC, scaling={"af": 10 * AD, "ad": AD})["point"]
    assert mid["stable_continuous"] is True and mid["stable"] is False
    assert np.max(np.abs(models.dff_poles_sampled(10 * AD, AD, KC))) > 1


def test_sweep_data_reads_results() -> None:
    rows = [
        {
            "kc": 2.0,
            "status": "optimal",
            "gains": {"kfp": 1.0, "bfp": 2.0, "gn": 3.0},
            "stability": {"certified": True},
            "transparency": {"contact_error": 0.5, "free_motion_error": 4.0},
        },
        {"kc": 1.0, "status": "infeasible", "gains": None, "stability": None},
        {"kc": None, "status": "error", "message": "kc: must be > 0, got -1"},
    ]
    d = plot_data("sweep", results=rows)
    assert d["kc"] == [2.0, 1.0, None]
    assert d["status"] == ["optimal", "infeasible", "error"]
    assert d["certified"] == [True, None, None]
    assert d["gains"]["kfp"] == [1.0, None, None]
    assert d["transparency"]["free_motion_error"] == [4.0, None, None]
    assert d["transparency"]["objective"] == [None, None, None]


@pytest.mark.parametrize(
    ("kind", "options", "field"),
    [
        ("nope", {}, "kind"),
        ("bode", {}, "kc"),
        ("bode", {"kc": KC, "gains": GAINS, "foo": 1}, "foo"),
        ("bode", {"kc": KC, "gains": {"kfp": 1.0, "bfp": 1.0}}, "gains.gn"),
        ("bode", {"kc": KC, "gains": {**GAINS, "kfp": -1.0}}, "gains.kfp"),
        ("bode", {"kc": KC, "gains": GAINS, "scaling": {"af": -1.0}}, "scaling.af"),
        ("bode", {"kc": KC, "gains": GAINS, "points": 1}, "points"),
        ("bode", {"kc": KC, "gains": GAINS, "w_range": [10.0, 1.0]}, "w_range"),
        ("bode", {"kc": -1.0, "gains": GAINS}, "kc"),
        ("bode", {"kc": KC, "scheme": "dff", "gains": GAINS}, "gains"),
        ("region", {"keqs": []}, "keqs"),
        ("region", {"keqs": [-1.0]}, "keqs[0]"),
        ("sweep", {}, "results"),
        ("sweep", {"results": [1.0]}, "results[0]"),
    ],
)
def test_bad_options_name_the_field(kind: str, options: dict, field: str) -> None:
    with pytest.raises(ValueError) as info:
        plot_data(kind, **options)
    assert str(info.value).startswith(f"{field}: "), str(info.value)
    assert info.value.field == field  # the path as data, not only in the message
    assert not isinstance(info.value, InfeasiblePlotError)


@pytest.mark.parametrize("kind", ["bode", "llewellyn", "region"])
def test_data_is_strict_json(kind: str) -> None:
    opts = {"kc": KC, "scaling": SCALING} | ({} if kind == "region" else {"gains": GAINS})
    d = plot_data(kind, **opts)
    assert json.loads(json.dumps(d, allow_nan=False)) == d
    assert d["kind"] == kind


def test_kinds() -> None:
    from bilatune.app import cli

    kinds = ("bode", "llewellyn", "region", "sweep", "pareto", "approach")
    assert kinds == PLOT_KINDS == cli.PLOT_KINDS
