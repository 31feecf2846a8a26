"""Llewellyn's absolute-stability conditions of the FP coupling (Eq. 20-23) and first_failure."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from numpy.testing import assert_allclose

from bilatune import models
from tests.strategies import log_uniform as _log_uniform
from tests.strategies import plants as _plants

MAX_EXAMPLES = 100
#: Agreement of two evaluations of the same quantity, relative to the size of the terms it is
#: made of (C3 is a difference of O(1) terms and can be ~1e-16 of them at low ω).
TERM_RTOL = 1e-9
#: first_failure is a polynomial root (exact to ~1e-15); a relative 2e-6 below it the
#: conditions hold, and the normalized and scaled forms agree far better than this.
REFINE_RTOL = 1e-6
BELOW_WC = 1.0 - 2.0 * REFINE_RTOL
#: Points per decade of the dense check below ω_c (independent of the polynomials).
DENSE_PER_DECADE = 2000

# The paper's FP gains, kc = 2.4 N/m.
AF, AD, KFP, BFP, GN = 6e6, 0.05e6, 100.0, 2.0, 48.0
WC_PAPER_LOW, WC_PAPER_HIGH = 34.5, 35.0  # rad/s

#: (Af, Ad, Kfp, Bfp, Gn): the paper's gains, its two experiments, a Bfp below Bfp_min
#: (Eq. 42) and a Gn far beyond Gn_lim (Eq. 36); every one fails somewhere below Nyquist.
FAILING_GAINS = [
    pytest.param(AF, AD, KFP, BFP, GN, id="paper-kc2.4"),
    pytest.param(200e6, AD, 100.0, 1.2, 2329.0, id="paper-kc0.05"),
    pytest.param(0.2e6, AD, 100.0, 1.5, 1.98, id="paper-kc48"),
    pytest.param(AF, AD, KFP, 0.1, GN, id="bfp-below-bfp_min"),
    pytest.param(AF, AD, KFP, BFP, 1e4, id="gn-huge"),
    pytest.param(1e5, 1e7, 5e3, 30.0, 0.3, id="other-scaling"),
]


plants = _plants(mv=(-1.5, 0.5), bv=(-2, 0.5), tau=(-4, -2), te=(-3, -1.5))


def _band(plant: models.Plant, n: int = 200) -> np.ndarray:
    return np.geomspace(1e-2, 0.95 * math.pi / plant.te, n)


def _margin(af: float, ad: float, kfp: float, bfp: float, gn: float, w: object) -> np.ndarray:
    c1, c2, c3 = models.llewellyn(af, ad, kfp, bfp, gn, w)
    return np.minimum(np.minimum(c1, c2), c3)


def _independent(
    af: float, ad: float, kfp: float, bfp: float, gn: float, w: np.ndarray, plant: models.Plant
) -> tuple[np.ndarray, ...]:
    """C1, C2, C3 from admittance(), and the size of the terms each is made of."""
    p11, p12, p21, p22 = models.admittance(af, ad, kfp, bfp, gn, w, plant)
    prod = p12 * p21
    c1, c2 = p11.real, p22.real
    c3 = 2.0 * c1 * c2 - np.abs(prod) - prod.real
    size3 = 2.0 * np.abs(c1 * c2) + 2.0 * np.abs(prod)
    return c1, c2, c3, np.abs(p11), np.abs(p22), size3


def _assert_close_to_size(
    got: np.ndarray, expected: np.ndarray, size: np.ndarray, msg: str
) -> None:
    assert got.shape == expected.shape, msg
    assert np.all(np.isfinite(got)), msg
    rel = np.abs(got - expected) / size
    assert_allclose(rel, 0.0, atol=TERM_RTOL, err_msg=msg)


#: A random plant and gains (g = Gn·Ad/Af), the draws of every property test here.
CASES = {
    "plant": plants,
    "af": _log_uniform(4, 10),
    "ad": _log_uniform(4, 8),
    "kfp": _log_uniform(0, 4),
    "bfp": _log_uniform(-2, 2),
    "g": _log_uniform(-4, 2),
}


def on_cases(test: Callable[..., None]) -> Callable[..., None]:
    """A property test over ``CASES``: its Hypothesis settings and draws, stated once."""
    return settings(max_examples=MAX_EXAMPLES, deadline=None)(given(**CASES)(test))


def _both(
    plant: models.Plant, af: float, ad: float, kfp: float, bfp: float, g: float
) -> tuple[float, np.ndarray, tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """gn, the band, ``models.llewellyn`` there and the independent evaluation with sizes."""
    gn = g * af / ad
    w = _band(plant)
    conditions = models.llewellyn(af, ad, kfp, bfp, gn, w, plant)
    return gn, w, conditions, _independent(af, ad, kfp, bfp, gn, w, plant)


# -- llewellyn vs admittance ------------------------------------------------------------------
@on_cases
def test_llewellyn_matches_admittance(
    plant: models.Plant, af: float, ad: float, kfp: float, bfp: float, g: float
) -> None:
    _, _, (c1, c2, c3), (e1, e2, e3, s1, s2, s3) = _both(plant, af, ad, kfp, bfp, g)
    _assert_close_to_size(c1, e1, s1, "C1")
    _assert_close_to_size(c2, e2, s2, "C2")
    _assert_close_to_size(c3, e3, s3, "C3")


@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn"), FAILING_GAINS)
def test_llewellyn_matches_admittance_paper_gains(
    af: float, ad: float, kfp: float, bfp: float, gn: float
) -> None:
    plant = models.PAPER_PLANT
    w = _band(plant, 1000)
    got = models.llewellyn(af, ad, kfp, bfp, gn, w)
    e1, e2, e3, s1, s2, s3 = _independent(af, ad, kfp, bfp, gn, w, plant)
    for name, g, e, s in zip(("C1", "C2", "C3"), got, (e1, e2, e3), (s1, s2, s3), strict=True):
        _assert_close_to_size(g, e, s, name)


# -- invariance in g = gn·ad/af ---------------------------------------------------------------
@settings(max_examples=MAX_EXAMPLES, deadline=None)
@given(
    **CASES,
    lam=_log_uniform(-3, 3),
    mu=_log_uniform(-3, 3),
)
def test_conditions_depend_on_gn_only_through_g(
    plant: models.Plant,
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    g: float,
    lam: float,
    mu: float,
) -> None:
    gn = g * af / ad
    af2, ad2, gn2 = lam * af, mu * ad, gn * lam / mu
    w = _band(plant)
    c1, c2, c3 = models.llewellyn(af, ad, kfp, bfp, gn, w, plant)
    d1, d2, d3 = models.llewellyn(af2, ad2, kfp, bfp, gn2, w, plant)
    _, _, _, s1, s2, s3 = _independent(af, ad, kfp, bfp, gn, w, plant)
    _assert_close_to_size(d1, c1, s1, "C1 identical")
    _assert_close_to_size(d2 / gn2, c2 / gn, s2 / gn, "C2/gn identical")
    _assert_close_to_size(d3 / gn2, c3 / gn, s3 / gn, "C3/gn identical")
    # The verdicts agree wherever the value is not lost in rounding.
    for a, b, s in ((c1, d1, s1), (c2, d2, s2), (c3, d3, s3)):
        clear = np.abs(a) > 1e-6 * s
        assert np.array_equal(np.sign(a[clear]), np.sign(b[clear]))
    # Gn_lim scales the same way: gn / Gn_lim is a function of g.
    assert_allclose(
        gn / models.gn_limit(af, ad, kfp, bfp, plant),
        gn2 / models.gn_limit(af2, ad2, kfp, bfp, plant),
        rtol=1e-12,
    )


def test_scaling_gn_alone_changes_the_conditions() -> None:
    # Guard against a vacuous invariance test: changing g does change C1.
    w = _band(models.PAPER_PLANT)
    c1, _, _ = models.llewellyn(AF, AD, KFP, BFP, GN, w)
    d1, _, _ = models.llewellyn(AF, AD, KFP, BFP, 2 * GN, w)
    assert np.max(np.abs(c1 - d1) / np.abs(c1)) > 1e-3


@on_cases
def test_llewellyn_normalized_consistency(
    plant: models.Plant, af: float, ad: float, kfp: float, bfp: float, g: float
) -> None:
    gn, w, (c1, c2, c3), (_, _, _, s1, s2, s3) = _both(plant, af, ad, kfp, bfp, g)
    n1, n2, n3 = models.llewellyn_normalized(kfp, bfp, gn * ad / af, w, plant)
    _assert_close_to_size(n1, c1, s1, "C1")
    _assert_close_to_size(gn * n2, c2, s2, "C2 = gn·C2n")
    _assert_close_to_size(gn * n3, c3, s3, "C3 = gn·C3n")


def test_llewellyn_shapes() -> None:
    w = np.geomspace(0.1, 100.0, 12).reshape(3, 4)
    for out in models.llewellyn(AF, AD, KFP, BFP, GN, w):
        assert out.shape == (3, 4)
        assert out.dtype == np.float64
    for out in models.admittance(AF, AD, KFP, BFP, GN, w):
        assert out.shape == (3, 4)
        assert np.iscomplexobj(out)


# -- first_failure ----------------------------------------------------------------------------
@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn"), FAILING_GAINS)
def test_first_failure_is_the_first_failure(
    af: float, ad: float, kfp: float, bfp: float, gn: float
) -> None:
    w_min = 1e-2
    wc = models.first_failure(af, ad, kfp, bfp, gn, w_min=w_min)
    assert wc is not None
    assert w_min < wc < math.pi / models.PAPER_PLANT.te
    assert _margin(af, ad, kfp, bfp, gn, [wc])[0] < 0
    assert _margin(af, ad, kfp, bfp, gn, [BELOW_WC * wc])[0] >= 0
    n = math.ceil(DENSE_PER_DECADE * math.log10(BELOW_WC * wc / w_min))
    dense = np.geomspace(w_min, BELOW_WC * wc, n)
    assert np.all(_margin(af, ad, kfp, bfp, gn, dense) >= 0)


def test_first_failure_paper_value() -> None:
    wc = models.first_failure(AF, AD, KFP, BFP, GN)
    assert wc is not None
    assert WC_PAPER_LOW < wc < WC_PAPER_HIGH


@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn"), FAILING_GAINS)
def test_first_failure_normalized_agrees(
    af: float, ad: float, kfp: float, bfp: float, gn: float
) -> None:
    wc = models.first_failure(af, ad, kfp, bfp, gn)
    wn = models.first_failure_normalized(kfp, bfp, gn * ad / af)
    assert wc is not None
    assert wn is not None
    assert_allclose(wn, wc, rtol=REFINE_RTOL)
    # Same g, other scaling: same ω_c.
    w2 = models.first_failure(10 * af, 0.1 * ad, kfp, bfp, 100 * gn)
    assert w2 is not None
    assert_allclose(w2, wc, rtol=REFINE_RTOL)


def test_first_failure_none_below_the_failure() -> None:
    wc = models.first_failure(AF, AD, KFP, BFP, GN)
    assert wc is not None
    assert models.first_failure(AF, AD, KFP, BFP, GN, w_max=30.0) is None
    assert models.first_failure(AF, AD, KFP, BFP, GN, w_max=0.999 * wc) is None
    assert models.first_failure(AF, AD, KFP, BFP, GN, w_max=1.001 * wc) is not None


@pytest.mark.parametrize(
    ("af", "ad", "kfp", "bfp", "gn", "w_min"),
    [
        pytest.param(AF, AD, KFP, BFP, GN, 40.0, id="paper-above-wc"),
        pytest.param(AF, AD, KFP, 0.1, GN, 20.0, id="bfp-below-bfp_min"),
        pytest.param(AF, AD, KFP, BFP, 1e4, 15.0, id="gn-huge"),
    ],
)
def test_first_failure_returns_w_min_when_failing_there(
    af: float, ad: float, kfp: float, bfp: float, gn: float, w_min: float
) -> None:
    # Premise: the conditions clearly fail at w_min.
    c1, c2, c3 = models.llewellyn(af, ad, kfp, bfp, gn, [w_min])
    _, _, _, s1, s2, s3 = _independent(af, ad, kfp, bfp, gn, np.array([w_min]), models.PAPER_PLANT)
    assert min(c1[0] / s1[0], c2[0] / s2[0], c3[0] / s3[0]) < -1e-6
    assert models.first_failure(af, ad, kfp, bfp, gn, w_min=w_min) == w_min


def test_first_failure_default_band_is_up_to_nyquist() -> None:
    nyquist = math.pi / models.PAPER_PLANT.te
    wc = models.first_failure(AF, AD, KFP, BFP, GN)
    assert wc == models.first_failure(AF, AD, KFP, BFP, GN, w_max=nyquist)
    assert models.first_failure(AF, AD, KFP, BFP, GN, w_min=40.0, w_max=nyquist) == 40.0


@pytest.mark.parametrize(("w_min", "w_max"), [(35.0, 35.0), (40.0, 35.0), (1.0, 0.5)])
def test_first_failure_rejects_empty_band(w_min: float, w_max: float) -> None:
    with pytest.raises(ValueError, match=r"^w_min:"):
        models.first_failure(AF, AD, KFP, BFP, GN, w_min=w_min, w_max=w_max)
    with pytest.raises(ValueError, match=r"^w_min:"):
        models.first_failure_normalized(KFP, BFP, GN * AD / AF, w_min=w_min, w_max=w_max)


def test_first_failure_rejects_w_min_above_default_nyquist() -> None:
    with pytest.raises(ValueError, match=r"^w_min:"):
        models.first_failure(AF, AD, KFP, BFP, GN, w_min=1e3)
