"""Felt impedance of DFF and FP (Eq. 8-9, 24-31) against closed forms and Table 1's asymptotes.

Ranges of the asymptotes, for the paper's plant (Mv = 0.4 kg, Bv = 0.1 N·s/m, τ1 = 1.35 ms):

* low frequency, contact: 0.01-0.1 rad/s. The neglected terms are O(ω) relative to the leading
  1/ω spring term (Mv·ω², Bv·ω, the PI's proportional part Bfp·ω/Kfp), so the relative error
  is below ~2e-3 at 0.1 rad/s and falls tenfold per decade. DFF's (Af/Ad)·Ze + Bv drops
  Mv·jω and the slave lag R·keq·(τ1 + τ2): relative error ≈ Mv·ω²/(R·keq) < 7e-4 there for
  the softest loop (R·keq = 5.76 N/m).
* low frequency, free motion: FP's Eq. 30 drops Mv·ω and Af·ω/(Ad·Gn·Kfp), < 2.5e-3 up to
  0.01 rad/s; DFF's Bv drops Mv·ω, which needs ω ≪ Bv/Mv = 0.25 rad/s (1e-5..1e-4 rad/s).
* high frequency: 1e3-1e4 rad/s, above the slave's bandwidth 1/τ1 ≈ 740 rad/s, where
  N(jω) → 0 and C → Bfp. What is left besides Mv·jω is a damping of O(1) N·s/m, so the relative
  error is ≈ (Bv + Af·Bfp/(Af + Ad·Gn·Bfp)) / (Mv·ω) < 3.1e-3 (FP) and Bv/(Mv·ω) (DFF).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models

MV, BV, TAU1, TAU2 = 0.4, 0.1, 1.35e-3, 0.57e-3  # kg, N·s/m, s, s

#: (Af, Ad, Kfp N/m, Bfp N·s/m, Gn m/(N·s), keq N/m): the paper's three FP settings.
FP_CASES = [
    pytest.param(6e6, 0.05e6, 100.0, 2.0, 48.0, 2.4, id="kc2.4"),
    pytest.param(200e6, 0.05e6, 100.0, 1.2, 2329.0, 0.05, id="kc0.05"),
    pytest.param(0.2e6, 0.05e6, 100.0, 1.5, 1.98, 48.0, id="kc48"),
]
#: (Af, Ad, keq N/m): the paper's three DFF settings.
DFF_CASES = [
    pytest.param(0.12e6, 0.05e6, 2.4, id="kc2.4-stable"),
    pytest.param(6e6, 0.05e6, 2.4, id="kc2.4-unstable"),
    pytest.param(6700e6, 50e6, 0.05, id="kc0.05"),
]

W_CONTACT_LOW = (0.01, 0.1)  # rad/s
W_FP_FREE_LOW = (1e-3, 1e-2)  # rad/s
W_DFF_FREE_LOW = (1e-5, 1e-4)  # rad/s
W_HIGH = (1e3, 1e4)  # rad/s
# Not factored: this test's own tolerances, alike in shape to solver/fp.py's constants.
RTOL_CONTACT_LOW = 2.5e-3
RTOL_FP_FREE_LOW = 2.5e-3
RTOL_DFF_FREE_LOW = 5e-4
RTOL_DFF_CONTACT_LOW = 1e-3
#: The FP high-frequency error stays within this factor of the damping estimate above.
HIGH_BOUND_FACTOR = 1.1
RTOL_HIGH = 5e-3
#: Same expression evaluated two ways in double precision.
RTOL_EXACT = 1e-12

W_WIDE = np.geomspace(1e-3, 1e5, 200)


def _band(lo_hi: tuple[float, float], n: int = 50) -> np.ndarray:
    return np.geomspace(*lo_hi, n)


def _rel(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(got - ref) / np.abs(ref)


def _n_s(s: np.ndarray) -> np.ndarray:
    return 1.0 / ((1.0 + TAU1 * s) * (1.0 + TAU2 * s))


# -- ideal and environment --------------------------------------------------------------------
@pytest.mark.parametrize(("af", "ad", "keq"), DFF_CASES)
def test_z_ideal_and_z_env(af: float, ad: float, keq: float) -> None:
    assert_allclose(models.z_env(keq, W_WIDE), keq / (1j * W_WIDE), rtol=RTOL_EXACT)
    assert_allclose(
        models.z_ideal(af, ad, keq, W_WIDE), (af / ad) * keq / (1j * W_WIDE), rtol=1e-12
    )


def test_z_ideal_is_a_spring() -> None:
    z = models.z_ideal(6e6, 0.05e6, 2.4, W_WIDE)
    assert_allclose(z.real, 0.0, atol=0)
    assert np.all(z.imag < 0)


# -- DFF --------------------------------------------------------------------------------------
@pytest.mark.parametrize(("af", "ad", "keq"), DFF_CASES)
def test_zop_dff_is_eq_9(af: float, ad: float, keq: float) -> None:
    s = 1j * W_WIDE
    expected = (af / ad) * (keq / s) * _n_s(s) + BV + MV * s
    assert_allclose(models.zop_dff(af, ad, keq, W_WIDE), expected, rtol=RTOL_EXACT)


@pytest.mark.parametrize(("af", "ad", "keq"), DFF_CASES)
def test_zop_dff_free_motion(af: float, ad: float, keq: float) -> None:
    got = models.zop_dff(af, ad, keq, W_WIDE, contact=False)
    assert_allclose(got, MV * 1j * W_WIDE + BV, rtol=RTOL_EXACT)


@pytest.mark.parametrize(("af", "ad", "keq"), DFF_CASES)
def test_zop_dff_low_frequency_contact(af: float, ad: float, keq: float) -> None:
    w = _band(W_CONTACT_LOW)
    got = models.zop_dff(af, ad, keq, w)
    table1 = (af / ad) * keq / (1j * w) + BV
    assert np.all(_rel(got, table1) < RTOL_DFF_CONTACT_LOW)
    assert_allclose(models.approx_dff(af, ad, keq, w).contact_low, table1, rtol=RTOL_EXACT)


@pytest.mark.parametrize(("af", "ad", "keq"), DFF_CASES)
def test_zop_dff_low_frequency_free(af: float, ad: float, keq: float) -> None:
    w = _band(W_DFF_FREE_LOW)
    got = models.zop_dff(af, ad, keq, w, contact=False)
    assert np.all(_rel(got, np.full(w.shape, BV + 0j)) < RTOL_DFF_FREE_LOW)
    assert_allclose(models.approx_dff(af, ad, keq, w).free_low, BV, rtol=RTOL_EXACT)


@pytest.mark.parametrize(("af", "ad", "keq"), DFF_CASES)
def test_zop_dff_high_frequency(af: float, ad: float, keq: float) -> None:
    w = _band(W_HIGH)
    inertia = MV * 1j * w
    err = _rel(models.zop_dff(af, ad, keq, w), inertia)
    assert np.all(err < HIGH_BOUND_FACTOR * BV / (MV * w) + 1e-6)
    assert_allclose(models.approx_dff(af, ad, keq, w).high, inertia, rtol=RTOL_EXACT)


# -- FP ---------------------------------------------------------------------------------------
def _eq29(af: float, ad: float, kfp: float, bfp: float, gn: float, w: np.ndarray) -> np.ndarray:
    jw = 1j * w
    return af * (kfp + bfp * jw) / (af * jw + ad * gn * (kfp + bfp * jw)) + MV * jw + BV


def _fp_loop(
    af: float, ad: float, kfp: float, bfp: float, gn: float, keq: float, w: np.ndarray
) -> np.ndarray:
    """Zop = Fop/Vm from the continuous loop, solved numerically at each frequency.

    Vm = V·(Fop + Fm), Fm = C·(Ad·Vs − Vm), Vs = Gn·(Fe − Fm/Af), Fe = −Ze·N·Vs.
    """
    out = np.empty(w.shape, dtype=complex)
    for k, wk in enumerate(w):
        s = 1j * wk
        v, c, n, ze = 1.0 / (BV + MV * s), bfp + kfp / s, _n_s(np.array(s)), keq / s
        a = np.array(
            [
                [1.0, -v, 0.0],
                [c, 1.0, -c * ad],
                [0.0, gn / af, 1.0 + gn * ze * n],
            ],
            dtype=complex,
        )
        vm = np.linalg.solve(a, np.array([v, 0.0, 0.0]))[0]
        out[k] = 1.0 / vm
    return out


@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn", "keq"), FP_CASES)
def test_zop_fp_free_motion_is_eq_29(
    af: float, ad: float, kfp: float, bfp: float, gn: float, keq: float
) -> None:
    got = models.zop_fp(af, ad, kfp, bfp, gn, keq, W_WIDE, contact=False)
    assert_allclose(got, _eq29(af, ad, kfp, bfp, gn, W_WIDE), rtol=1e-10)


@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn", "keq"), FP_CASES)
def test_zop_fp_solves_the_loop(
    af: float, ad: float, kfp: float, bfp: float, gn: float, keq: float
) -> None:
    w = np.geomspace(1e-3, 1e5, 40)
    assert_allclose(
        models.zop_fp(af, ad, kfp, bfp, gn, keq, w),
        _fp_loop(af, ad, kfp, bfp, gn, keq, w),
        rtol=1e-8,
    )


@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn", "keq"), FP_CASES)
def test_zop_fp_free_motion_does_not_depend_on_keq(
    af: float, ad: float, kfp: float, bfp: float, gn: float, keq: float
) -> None:
    a = models.zop_fp(af, ad, kfp, bfp, gn, keq, W_WIDE, contact=False)
    b = models.zop_fp(af, ad, kfp, bfp, gn, 10 * keq, W_WIDE, contact=False)
    assert_allclose(a, b, rtol=0)
    # ... while in contact it does.
    c = models.zop_fp(af, ad, kfp, bfp, gn, keq, W_WIDE)
    assert np.max(_rel(c, a)) > 1.0


@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn", "keq"), FP_CASES)
def test_zop_fp_low_frequency_contact_eq_27(
    af: float, ad: float, kfp: float, bfp: float, gn: float, keq: float
) -> None:
    w = _band(W_CONTACT_LOW)
    eq27 = af * kfp / (ad * kfp + af * keq) * keq / (1j * w)
    err = _rel(models.zop_fp(af, ad, kfp, bfp, gn, keq, w), eq27)
    assert np.all(err < RTOL_CONTACT_LOW)
    # An asymptote: the error falls with ω (tenfold per decade, the first neglected order).
    assert_allclose(err[0] / err[-1], w[0] / w[-1], rtol=0.1)
    assert_allclose(models.approx_fp(af, ad, kfp, gn, keq, w).contact_low, eq27, rtol=RTOL_EXACT)


@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn", "keq"), FP_CASES)
def test_zop_fp_low_frequency_free_eq_30(
    af: float, ad: float, kfp: float, bfp: float, gn: float, keq: float
) -> None:
    w = _band(W_FP_FREE_LOW)
    eq30 = np.full(w.shape, af / (ad * gn) + BV + 0j)
    got = models.zop_fp(af, ad, kfp, bfp, gn, keq, w, contact=False)
    assert np.all(_rel(got, eq30) < RTOL_FP_FREE_LOW)
    assert_allclose(models.approx_fp(af, ad, kfp, gn, keq, w).free_low, eq30, rtol=RTOL_EXACT)


@pytest.mark.parametrize("contact", [True, False])
@pytest.mark.parametrize(("af", "ad", "kfp", "bfp", "gn", "keq"), FP_CASES)
def test_zop_fp_high_frequency(
    af: float, ad: float, kfp: float, bfp: float, gn: float, keq: float, contact: bool
) -> None:
    w = _band(W_HIGH)
    inertia = MV * 1j * w
    err = _rel(models.zop_fp(af, ad, kfp, bfp, gn, keq, w, contact=contact), inertia)
    damping = BV + af * bfp / (af + ad * gn * bfp)  # N·s/m left at high frequency
    bound = damping / (MV * w)
    assert np.all(bound < RTOL_HIGH)
    assert np.all(err < HIGH_BOUND_FACTOR * bound)
    assert_allclose(models.approx_fp(af, ad, kfp, gn, keq, w).high, inertia, rtol=RTOL_EXACT)


def test_eq_27_tends_to_ideal_as_kfp_grows() -> None:
    af, ad, gn, keq = 6e6, 0.05e6, 48.0, 2.4
    w = _band(W_CONTACT_LOW)
    ideal = models.z_ideal(af, ad, keq, w)
    ratios = [
        np.abs(models.approx_fp(af, ad, kfp, gn, keq, w).contact_low / ideal)
        for kfp in (1e2, 1e4, 1e8)
    ]
    # Felt/ideal stiffness = 1/(1 + Af·keq/(Ad·Kfp)), the design's contact_stiffness_ratio.
    assert_allclose(ratios[0], 1.0 / (1.0 + af * keq / (ad * 1e2)), rtol=RTOL_EXACT)
    assert ratios[0][0] < ratios[1][0] < ratios[2][0] < 1.0
    assert_allclose(ratios[2], 1.0, rtol=1e-5)


def test_fp_felt_free_motion_lighter_as_gn_grows() -> None:
    af, ad, kfp, bfp, keq = 6e6, 0.05e6, 100.0, 2.0, 2.4
    w = _band(W_FP_FREE_LOW)
    felt = [
        np.abs(models.zop_fp(af, ad, kfp, bfp, gn, keq, w, contact=False)).mean()
        for gn in (1.0, 10.0, 48.0)
    ]
    assert felt[0] > felt[1] > felt[2] > BV


def test_transparency_output_shapes() -> None:
    w = np.geomspace(0.1, 100.0, 6).reshape(2, 3)
    for z in (
        models.zop_dff(6e6, 0.05e6, 2.4, w),
        models.zop_fp(6e6, 0.05e6, 100.0, 2.0, 48.0, 2.4, w),
        models.z_ideal(6e6, 0.05e6, 2.4, w),
    ):
        assert z.shape == (2, 3)
        assert np.iscomplexobj(z)
    approx = models.approx_fp(6e6, 0.05e6, 100.0, 48.0, 2.4, w)
    for field in (approx.contact_low, approx.free_low, approx.high):
        assert field.shape == (2, 3)
