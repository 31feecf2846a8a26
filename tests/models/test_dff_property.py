"""DFF: the Routh-Hurwitz bound of Eq. 6 agrees with the roots of the characteristic polynomial."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from numpy.testing import assert_allclose

from bilatune import models
from tests.strategies import log_uniform as _log_uniform
from tests.strategies import plants as _plants

MAX_EXAMPLES = 200
#: Examples with R within this relative distance of Rmax are skipped: the verdict there is
#: decided by rounding, not by the model.
BOUNDARY_RTOL = 1e-6
#: At R = Rmax exactly the critical pair sits on the imaginary axis (|Re| ≪ |Im|).
ON_AXIS_RTOL = 1e-6


plants = _plants(mv=(-2, 1), bv=(-2, 1), tau=(-5, -1))  # kg, N·s/m, s
#: R·keq/γ: from deep in the stable region to deep in the unstable one.
ratios = _log_uniform(-3, 3)
stiffnesses = _log_uniform(-2, 2)  # keq, 0.01 .. 100 N/m
motion_scales = _log_uniform(4, 8)  # Ad


def _hurwitz_bound(coeffs: np.ndarray) -> float:
    """Largest a0 keeping a4 s⁴ + a3 s³ + a2 s² + a1 s + a0 Hurwitz (others fixed, all > 0).

    Routh's array for a quartic: a3·a2 > a4·a1 and a3·a2·a1 > a4·a1² + a3²·a0.
    """
    a4, a3, a2, a1, _ = coeffs
    assert a3 * a2 > a4 * a1
    return a1 * (a3 * a2 - a4 * a1) / a3**2


def _expanded(plant: models.Plant, r_keq: float) -> np.ndarray:
    """s·(Bv + Mv·s)·(1 + τ1·s)·(1 + τ2·s) + R·keq, expanded factor by factor."""
    poly = np.polymul([plant.mv, plant.bv], [plant.tau1, 1.0])
    poly = np.polymul(poly, [plant.tau2, 1.0])
    poly = np.polymul(poly, [1.0, 0.0])
    return np.polyadd(poly, [r_keq])


@settings(max_examples=MAX_EXAMPLES, deadline=None)
@given(plant=plants, ratio=ratios, keq=stiffnesses, ad=motion_scales)
def test_routh_hurwitz_verdict_matches_poles(
    plant: models.Plant, ratio: float, keq: float, ad: float
) -> None:
    r_max = models.dff_r_max(keq, plant)
    r = ratio * r_max
    af = r * ad
    assume(abs(af / ad / r_max - 1.0) > BOUNDARY_RTOL)
    verdict = af / ad < r_max
    poles = models.dff_poles(af, ad, keq, plant)
    assert poles.shape == (4,)
    assert bool(np.all(poles.real < 0)) is verdict, (poles, r / r_max)


@settings(max_examples=MAX_EXAMPLES, deadline=None)
@given(plant=plants, ratio=ratios, keq=stiffnesses, ad=motion_scales)
def test_characteristic_polynomial_expansion(
    plant: models.Plant, ratio: float, keq: float, ad: float
) -> None:
    af = ratio * models.dff_r_max(keq, plant) * ad
    got = models.dff_characteristic(af, ad, keq, plant)
    expected = _expanded(plant, af / ad * keq)
    assert got.shape == (5,)
    # Each coefficient is a product of a few positive numbers: relative accuracy per entry.
    assert_allclose(got, expected, rtol=1e-12)
    m, b, t1, t2 = plant.mv, plant.bv, plant.tau1, plant.tau2
    assert_allclose(
        got,
        [m * t1 * t2, b * t1 * t2 + m * (t1 + t2), b * (t1 + t2) + m, b, af / ad * keq],
        rtol=1e-12,
    )


@settings(max_examples=MAX_EXAMPLES, deadline=None)
@given(plant=plants)
def test_gamma_is_the_hurwitz_bound(plant: models.Plant) -> None:
    # Rmax·keq is the largest constant term of the expanded polynomial that Routh allows.
    assert_allclose(models.dff_gamma(plant), _hurwitz_bound(_expanded(plant, 0.0)), rtol=1e-9)


@settings(max_examples=MAX_EXAMPLES, deadline=None)
@given(plant=plants, keq=stiffnesses)
def test_roots_of_characteristic_are_the_poles(plant: models.Plant, keq: float) -> None:
    ad = 1e5
    af = 0.5 * models.dff_r_max(keq, plant) * ad
    poles = models.dff_poles(af, ad, keq, plant)
    coeffs = _expanded(plant, af / ad * keq)
    # Each pole zeroes the polynomial relative to the size of its terms.
    for p in poles:
        terms = np.abs(coeffs * p ** np.arange(4, -1, -1))
        assert abs(np.polyval(coeffs, p)) <= 1e-8 * terms.sum()
    # Vieta: the product of the roots is a0/a4.
    assert_allclose(np.prod(poles).real, coeffs[-1] / coeffs[0], rtol=1e-6)


@pytest.mark.parametrize(
    "plant",
    [models.PAPER_PLANT, models.Plant(tau1=1e-3, tau2=1e-3), models.Plant(mv=2.0, bv=3.0)],
)
def test_critical_pair_on_the_axis_at_rmax(plant: models.Plant) -> None:
    keq, ad = 2.4, 0.05e6
    af = models.dff_r_max(keq, plant) * ad
    poles = models.dff_poles(af, ad, keq, plant)
    crit = poles[np.argmax(poles.real)]
    assert abs(crit.real) < ON_AXIS_RTOL * abs(crit.imag)
    # The oscillation frequency at the bound: ω² = a1/a3 (from the Routh row).
    _, a3, _, a1, _ = _expanded(plant, af / ad * keq)
    assert_allclose(abs(crit.imag), np.sqrt(a1 / a3), rtol=1e-6)


def test_r_max_scales_inversely_with_keq() -> None:
    assert_allclose(models.dff_r_max(1.0) / models.dff_r_max(10.0), 10.0, rtol=1e-12)
