"""Every number of the paper's table (paper-notes.md, "The paper's own numbers").

Bolopion et al., J. Micro-Nano Mech. 4:145-158 (2009). The paper prints rounded values; each
tolerance below is the rounding of the printed figure, not a fudge factor.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models

# -- devices (Eq. 2-3) and the sampling period the paper's numbers imply ----------------------
MV = 0.4  # kg
BV = 0.1  # N·s/m
TAU1 = 1.35e-3  # s
TAU2 = 0.57e-3  # s
TE = 0.005  # s

# -- DFF, Routh-Hurwitz bound (Eq. 6) ---------------------------------------------------------
KC_STIFF = 2.4  # N/m
KC_SOFT = 0.05  # N/m
KC_VERY_STIFF = 48.0  # N/m
RMAX_KC_2_4 = 21.7
RMAX_KC_2_4_RTOL = 2e-3  # printed with 3 significant figures
RMAX_KC_0_05 = 1040.0
RMAX_KC_0_05_RTOL = 3e-3  # the paper rounds 1041.96 to 1040

#: (kc N/m, Ad, Af, R printed, stable) for the three DFF experiments of the table.
DFF_CASES = [
    pytest.param(KC_STIFF, 0.05e6, 0.12e6, 2.4, True, id="kc2.4-Af0.12e6-stable"),
    pytest.param(KC_STIFF, 0.05e6, 6e6, 120.0, False, id="kc2.4-Af6e6-unstable"),
    pytest.param(KC_SOFT, 50e6, 6700e6, 134.0, True, id="kc0.05-Af6700e6-stable"),
]

# -- FP, kc = 2.4 (Eq. 36, 42-44, Table 2) ----------------------------------------------------
FP_AF = 6e6
FP_AD = 0.05e6
FP_KFP = 100.0  # N/m
FP_BFP = 2.0  # N·s/m
GN_LIMIT = 53.3  # m/(N·s)
GN_LIMIT_RTOL = 1e-3  # 53.33 printed as 53.3
GN_MARGIN = 0.9
GN_PAPER = 48.0  # m/(N·s), 0.9·Gn_lim
GN_PAPER_RTOL = 1e-3
BFP_MIN = 0.15  # N·s/m, Kfp·Te/2 − Bv
KFP_MAX = 64_000.0  # N/m, 4·Mv/Te²

# -- Llewellyn, same gains (Fig. 14) ----------------------------------------------------------
WC_PAPER = 35.0  # rad/s, "ωc ≈ 35"
WC_LOW = 34.5  # rad/s: the computed ωc is 34.83, just below the paper's 35
WC_HIGH = 35.0
W_STABLE_BAND = (1e-3, 34.0)  # rad/s, where C1, C2, C3 must all be > 0

#: (kc N/m, Af, Kfp, Bfp, Gn) of the two FP experiments reported stable.
FP_EXPERIMENTS = [
    pytest.param(KC_SOFT, 200e6, 100.0, 1.2, 2329.0, id="kc0.05"),
    pytest.param(KC_VERY_STIFF, 0.2e6, 100.0, 1.5, 1.98, id="kc48"),
]

# -- scaling (Sections 3.5, 4.4.1, 4.5) -------------------------------------------------------
AF_KC_0_05 = 200e6
AD_PAPER = 0.05e6
AF_KC_48_PAPER = 0.2e6  # printed "≈ 0.2e6": one significant figure
AF_KC_48_PAPER_RTOL = 0.05
FELT_FORCE = 5.0  # N
DEFLECTION = 0.5e-6  # m
MASTER_RANGE = 0.25  # m
SLAVE_RANGE = 5e-6  # m
HANDLE_SPEED = 0.01  # m/s (1 cm/s at the handle ...)
SLAVE_SPEED = 0.2e-6  # m/s (... is 0.2 µm/s at the slave)

# -- Hertz contact, silicon tip on glass (Eq. 4-5) --------------------------------------------
E_TIP = 150e9  # Pa
NU_TIP = 0.17
E_SAMPLE = 69e9  # Pa
NU_SAMPLE = 0.25
TIP_RADIUS = 10e-9  # m
HERTZ_FORCES = [1e-9, 10e-9, 100e-9]  # N


def _max_real_pole(af: float, ad: float, keq: float) -> float:
    return float(np.max(models.dff_poles(af, ad, keq).real))


# -- plant ------------------------------------------------------------------------------------
def test_default_plant_is_the_papers() -> None:
    p = models.PAPER_PLANT
    assert_allclose([p.mv, p.bv, p.tau1, p.tau2, p.te], [MV, BV, TAU1, TAU2, TE], rtol=0)
    assert models.Plant() == p


# -- DFF --------------------------------------------------------------------------------------
def test_rmax_kc_2_4() -> None:
    assert_allclose(models.dff_r_max(KC_STIFF), RMAX_KC_2_4, rtol=RMAX_KC_2_4_RTOL)


def test_rmax_kc_0_05() -> None:
    assert_allclose(models.dff_r_max(KC_SOFT), RMAX_KC_0_05, rtol=RMAX_KC_0_05_RTOL)


def test_rmax_is_gamma_over_keq() -> None:
    # One γ for both cantilevers: Rmax·keq is the same number.
    assert_allclose(
        models.dff_r_max(KC_STIFF) * KC_STIFF, models.dff_r_max(KC_SOFT) * KC_SOFT, rtol=1e-12
    )
    assert_allclose(models.dff_gamma(), RMAX_KC_2_4 * KC_STIFF, rtol=RMAX_KC_2_4_RTOL)


@pytest.mark.parametrize(("kc", "ad", "af", "r_paper", "stable"), DFF_CASES)
def test_dff_cases_routh_hurwitz(
    kc: float, ad: float, af: float, r_paper: float, stable: bool
) -> None:
    assert_allclose(af / ad, r_paper, rtol=1e-12)
    assert (af / ad < models.dff_r_max(kc)) is stable


@pytest.mark.parametrize(("kc", "ad", "af", "r_paper", "stable"), DFF_CASES)
def test_dff_cases_poles(kc: float, ad: float, af: float, r_paper: float, stable: bool) -> None:
    poles = models.dff_poles(af, ad, kc)
    assert poles.shape == (4,)
    assert bool(np.all(poles.real < 0)) is stable


def test_dff_unstable_case_oscillates() -> None:
    # "oscillates on contact": the unstable poles are a complex pair, not a real divergence.
    poles = models.dff_poles(6e6, 0.05e6, KC_STIFF)
    unstable = poles[poles.real > 0]
    assert unstable.size == 2
    assert np.all(np.abs(unstable.imag) > 10 * unstable.real)


def test_dff_stability_switches_at_rmax() -> None:
    ad = AD_PAPER
    r_max = models.dff_r_max(KC_STIFF)
    assert _max_real_pole(0.99 * r_max * ad, ad, KC_STIFF) < 0
    assert _max_real_pole(1.01 * r_max * ad, ad, KC_STIFF) > 0


# -- FP necessary conditions ------------------------------------------------------------------
def test_gn_limit() -> None:
    gl = models.gn_limit(FP_AF, FP_AD, FP_KFP, FP_BFP)
    assert_allclose(gl, GN_LIMIT, rtol=GN_LIMIT_RTOL)
    assert_allclose(GN_MARGIN * gl, GN_PAPER, rtol=GN_PAPER_RTOL)


def test_fp_bounds() -> None:
    b = models.fp_bounds(FP_KFP)
    assert_allclose(b.bfp_min, BFP_MIN, rtol=1e-12)
    assert_allclose(b.kfp_max, KFP_MAX, rtol=1e-12)
    delta = math.exp(-BV * TE / MV)
    assert_allclose(b.bfp_max, BV * (1 + delta) / (1 - delta), rtol=1e-12)
    # Eq. 43 ≈ Eq. 44: Bv + Bfp < 2·Mv/Te.
    assert_allclose(b.bfp_max, 2 * MV / TE - BV, rtol=1e-3)
    assert b.bfp_min < FP_BFP < b.bfp_max
    assert b.kfp_max > FP_KFP


@pytest.mark.parametrize(("kc", "af", "kfp", "bfp", "gn"), FP_EXPERIMENTS)
def test_fp_experiments_meet_the_necessary_conditions(
    kc: float, af: float, kfp: float, bfp: float, gn: float
) -> None:
    ad = AD_PAPER
    assert_allclose(models.scale_factors(kc)[0], af, rtol=AF_KC_48_PAPER_RTOL)
    assert gn < models.gn_limit(af, ad, kfp, bfp)
    b = models.fp_bounds(kfp)
    assert b.bfp_min < bfp < b.bfp_max
    assert kfp < b.kfp_max


# -- Llewellyn, paper gains -------------------------------------------------------------------
def test_llewellyn_holds_below_34_rad_s() -> None:
    w = np.geomspace(*W_STABLE_BAND, 4000)
    c1, c2, c3 = models.llewellyn(FP_AF, FP_AD, FP_KFP, FP_BFP, GN_PAPER, w)
    assert np.all(c1 > 0)
    assert np.all(c2 > 0)
    assert np.all(c3 > 0)


def test_llewellyn_first_failure_near_35_rad_s() -> None:
    wc = models.first_failure(FP_AF, FP_AD, FP_KFP, FP_BFP, GN_PAPER)
    assert wc is not None
    assert WC_LOW < wc < WC_HIGH
    assert_allclose(wc, WC_PAPER, rtol=0.01)


def test_llewellyn_fails_just_above_wc() -> None:
    wc = models.first_failure(FP_AF, FP_AD, FP_KFP, FP_BFP, GN_PAPER)
    assert wc is not None
    c1, c2, c3 = models.llewellyn(FP_AF, FP_AD, FP_KFP, FP_BFP, GN_PAPER, [1.01 * wc, 1.1 * wc])
    assert np.all(np.minimum(np.minimum(c1, c2), c3) < 0)


# -- scaling ----------------------------------------------------------------------------------
def test_scale_factors_kc_0_05() -> None:
    af, ad = models.scale_factors(KC_SOFT)
    assert_allclose(af, AF_KC_0_05, rtol=1e-12)
    assert_allclose(ad, AD_PAPER, rtol=1e-12)


def test_scale_factors_kc_48() -> None:
    af, ad = models.scale_factors(KC_VERY_STIFF)
    assert_allclose(af, FELT_FORCE / (KC_VERY_STIFF * DEFLECTION), rtol=1e-12)
    assert_allclose(af, AF_KC_48_PAPER, rtol=AF_KC_48_PAPER_RTOL)
    assert_allclose(ad, AD_PAPER, rtol=1e-12)


def test_scale_factors_defaults_are_the_papers() -> None:
    explicit = models.scale_factors(
        KC_STIFF,
        felt_force=FELT_FORCE,
        deflection=DEFLECTION,
        master_range=MASTER_RANGE,
        slave_range=SLAVE_RANGE,
    )
    assert_allclose(models.scale_factors(KC_STIFF), explicit, rtol=0)


def test_ad_maps_handle_speed_onto_slave_speed() -> None:
    _, ad = models.scale_factors(KC_STIFF)
    assert_allclose(HANDLE_SPEED / ad, SLAVE_SPEED, rtol=1e-12)
    assert_allclose(MASTER_RANGE / ad, SLAVE_RANGE, rtol=1e-12)


def test_scaling_indicators() -> None:
    ind = models.scaling_indicators(AF_KC_0_05, AD_PAPER)
    assert_allclose(ind.ratio, AF_KC_0_05 / AD_PAPER, rtol=1e-12)
    assert_allclose(ind.surface, math.log10(4000.0), rtol=1e-12)
    assert_allclose(ind.structural, math.log10(AF_KC_0_05 / AD_PAPER**2), rtol=1e-12)
    # Af = Ad and Af = Ad² are the zeros of the two indicators.
    assert_allclose(models.scaling_indicators(1e5, 1e5).surface, 0.0, atol=1e-15)
    assert_allclose(models.scaling_indicators(1e8, 1e4).structural, 0.0, atol=1e-15)


# -- Hertz contact ----------------------------------------------------------------------------
def _hertz_by_hand(force: float) -> float:
    k = (4.0 / 3.0) / ((1 - NU_TIP**2) / E_TIP + (1 - NU_SAMPLE**2) / E_SAMPLE)
    a = (TIP_RADIUS * force / k) ** (1.0 / 3.0)
    return 1.5 * k * a


def test_paper_contact_constants() -> None:
    c = models.PAPER_CONTACT
    assert_allclose(
        [c.tip_radius, c.tip_young, c.tip_poisson, c.sample_young, c.sample_poisson],
        [TIP_RADIUS, E_TIP, NU_TIP, E_SAMPLE, NU_SAMPLE],
        rtol=0,
    )


@pytest.mark.parametrize("force", HERTZ_FORCES)
def test_hertz_stiffness_by_hand(force: float) -> None:
    assert_allclose(models.hertz_stiffness(force), _hertz_by_hand(force), rtol=1e-12)


def test_hertz_stiffness_grows_as_cube_root_of_force() -> None:
    ks1, ks2 = models.hertz_stiffness(1e-9), models.hertz_stiffness(8e-9)
    assert_allclose(ks2 / ks1, 2.0, rtol=1e-12)


def test_hertz_stiffness_at_10_nn_is_about_114_n_per_m() -> None:
    # Order of magnitude check: a 10 nm silicon tip on glass under 10 nN is ~100 N/m, much
    # stiffer than the cantilevers, which is why keq = kc is the worst case.
    assert 100.0 < models.hertz_stiffness(10e-9) < 130.0


def test_hertz_custom_contact() -> None:
    c = models.Contact(tip_radius=20e-9, tip_young=E_TIP, sample_young=E_TIP)
    k = (4.0 / 3.0) / ((1 - NU_TIP**2) / E_TIP + (1 - NU_SAMPLE**2) / E_TIP)
    assert_allclose(c.reduced_modulus, k, rtol=1e-12)
    a = (20e-9 * 10e-9 / k) ** (1.0 / 3.0)
    assert_allclose(models.hertz_stiffness(10e-9, c), 1.5 * k * a, rtol=1e-12)


@pytest.mark.parametrize("kc", [KC_SOFT, KC_STIFF, KC_VERY_STIFF])
def test_equivalent_stiffness_series(kc: float) -> None:
    ks = models.hertz_stiffness(10e-9)
    assert_allclose(models.equivalent_stiffness(kc, ks), 1.0 / (1.0 / kc + 1.0 / ks), rtol=1e-12)
    assert models.equivalent_stiffness(kc, ks) < min(kc, ks)
    assert models.equivalent_stiffness(kc) == kc


@pytest.mark.parametrize(
    ("kc", "ks"),
    [pytest.param(1e200, 1e200, id="overflow"), pytest.param(1e-200, 1e-200, id="underflow")],
)
def test_equivalent_stiffness_extreme_magnitudes(kc: float, ks: float) -> None:
    # 1/keq = 1/kc + 1/ks has a finite, representable answer for any finite positive inputs.
    assert_allclose(models.equivalent_stiffness(kc, ks), 1.0 / (1.0 / kc + 1.0 / ks), rtol=1e-12)
