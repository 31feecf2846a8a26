"""The sampled DFF bound: the paper's loop at Te with zero-order holds (models.dff_*_sampled).

Cross-checked against python-control (the loop built from c2d and its gain margin), against
the roots of the characteristic polynomial (bisection), and against the continuous bound of
Eq. 6 as Te → 0.
"""

from __future__ import annotations

import warnings
from typing import Any

import control
import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from bilatune import models
from tests.strategies import log_uniform as _log_uniform
from tests.strategies import plants as _plants

#: The sampled loop's bound for the paper's plant at Te = 5 ms (N/m), with no extra delay and
#: with one more sample of delay, and the paper's continuous γ (Eq. 6).
GAMMA_SAMPLED_PAPER = 12.96
GAMMA_SAMPLED_PAPER_DELAY1 = 7.87
GAMMA_CONTINUOUS_PAPER = 52.1


plants = _plants(mv=(-1.5, 1), bv=(-2, 1), tau=(-4, -2), te=(-4, -1.7))


def _loop_control(plant: models.Plant, delay: int = 0) -> control.TransferFunction:
    """L(z) of models.SAMPLED_LOOP built with python-control: V_zoh · Tustin · N_zoh · z^-d."""
    te = plant.te
    v = control.c2d(plant.master_tf(), te, "zoh")
    n = control.c2d(plant.slave_tf(), te, "zoh")
    tustin = control.tf([te / 2, te / 2], [1.0, -1.0], te)
    loop = v * tustin * n
    if delay:
        loop = loop * control.tf([1.0], [1.0] + [0.0] * delay, te)
    return loop


def _max_modulus(plant: models.Plant, g: float, delay: int = 0) -> float:
    return float(np.max(np.abs(models.dff_poles_sampled(g, 1.0, 1.0, plant, delay))))


def test_paper_plant() -> None:
    assert_allclose(models.dff_gamma_sampled(), GAMMA_SAMPLED_PAPER, atol=0.005)
    assert_allclose(models.dff_gamma_sampled(delay=1), GAMMA_SAMPLED_PAPER_DELAY1, atol=0.005)
    assert_allclose(models.dff_gamma(), GAMMA_CONTINUOUS_PAPER, atol=0.05)
    # The sampled stable region is 4x smaller than the continuous one.
    assert 4.0 < models.dff_gamma() / models.dff_gamma_sampled() < 4.1


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_gain_margin_of_python_control(delay: int) -> None:
    plant = models.PAPER_PLANT
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # margin() warns that it falls back to the frd method
        gm, *_ = control.margin(_loop_control(plant, delay))
    assert_allclose(models.dff_gamma_sampled(plant, delay), gm, rtol=1e-6)


@settings(max_examples=60, deadline=None)
@given(plant=plants, delay=st.integers(0, 2))
def test_bound_is_where_the_closed_loop_leaves_the_unit_circle(
    plant: models.Plant, delay: int
) -> None:
    g = models.dff_gamma_sampled(plant, delay)
    assert np.isfinite(g) and g > 0
    assert _max_modulus(plant, 0.999 * g, delay) < 1.0
    assert _max_modulus(plant, 1.001 * g, delay) > 1.0
    # Stable from 0 up to the bound (the stable set is an interval).
    for f in (1e-3, 0.1, 0.5, 0.9):
        assert _max_modulus(plant, f * g, delay) < 1.0


@settings(max_examples=30, deadline=None)
@given(plant=plants, ratio=_log_uniform(-1, 1))
def test_characteristic_polynomial_is_python_controls_closed_loop(
    plant: models.Plant, ratio: float
) -> None:
    g = ratio * models.dff_gamma_sampled(plant)
    expected = np.asarray(control.feedback(g * _loop_control(plant), 1).poles(), dtype=complex)
    got = models.dff_poles_sampled(g, 1.0, 1.0, plant)
    assert got.shape == expected.shape == (4,)
    for pole in expected:  # every python-control pole is one of ours
        assert np.min(np.abs(got - pole)) <= 1e-6 * max(1.0, abs(pole)), (pole, got)


def test_continuous_limit() -> None:
    # As Te → 0 the sampled loop becomes the continuous one of Eq. 6.
    fine = models.Plant(te=1e-6)
    assert_allclose(models.dff_gamma_sampled(fine), models.dff_gamma(fine), rtol=1e-3)


def test_double_pole_and_scaling() -> None:
    p = models.Plant(tau1=1e-3, tau2=1e-3)
    g = models.dff_gamma_sampled(p)
    assert _max_modulus(p, 0.999 * g) < 1.0 < _max_modulus(p, 1.001 * g)
    near = models.Plant(tau1=1e-3, tau2=1e-3 * (1 + 2e-5))  # just outside the double-pole switch
    assert_allclose(models.dff_gamma_sampled(near), g, rtol=1e-4)
    assert_allclose(models.dff_r_max_sampled(2.4), models.dff_gamma_sampled() / 2.4, rtol=1e-15)


def test_validation() -> None:
    with pytest.raises(models.ValidationError) as e:
        models.dff_gamma_sampled(delay=-1)
    assert e.value.field == "delay"
    with pytest.raises(models.ValidationError) as e:
        models.dff_r_max_sampled(-1.0)
    assert e.value.field == "keq"
    with pytest.raises(models.ValidationError) as e:
        models.dff_poles_sampled(1.0, 0.0, 1.0)
    assert e.value.field == "ad"


@pytest.mark.parametrize("delay", [40, 66, 100])
def test_a_long_delay_has_a_finite_bound_where_the_loop_leaves_the_circle(delay: int) -> None:
    """plant.delay up to 50 samples each way is 100 in DFF's loop: the products of the
    w-plane factors overflowed there and the bound was NaN (a simulate answer outside its
    schema, found by schemathesis); the factor-by-factor ratio keeps it finite."""
    plant = models.PAPER_PLANT
    g = models.dff_gamma_sampled(plant, delay)
    assert np.isfinite(g) and g > 0
    assert _max_modulus(plant, 0.999 * g, delay) < 1.0
    assert _max_modulus(plant, 1.001 * g, delay) > 1.0


def _max_modulus_mp(g: float, plant: models.Plant, delay: int) -> float:
    """max |z| of the closed loop's poles, the polynomial built and solved at 60 digits."""
    mp = mpmath.mp.clone()
    mp.dps = 60
    te, mv, bv, t1, t2 = (mp.mpf(v) for v in (plant.te, plant.mv, plant.bv, plant.tau1, plant.tau2))
    delta = mp.exp(-bv * te / mv)
    if plant.tau_equal:
        x = 2 * te / (t1 + t2)
        e1 = e2 = mp.exp(-x)
        n1 = 1 - (1 + x) * mp.exp(-x)
    else:
        e1, e2 = mp.exp(-te / t1), mp.exp(-te / t2)
        n1 = 1 - (t1 * e1 - t2 * e2) / (t1 - t2)
    n0 = (1 - e1) * (1 - e2) - n1

    def mul(a: list[Any], c: list[Any]) -> list[Any]:
        out = [mp.mpf(0)] * (len(a) + len(c) - 1)
        for i, u in enumerate(a):
            for j, v in enumerate(c):
                out[i + j] += u * v
        return out

    den: list[Any] = [mp.mpf(1)]
    for r in (delta, mp.mpf(1), e1, e2):
        den = mul(den, [-r, mp.mpf(1)])  # ascending powers of z
    den = [mp.mpf(0)] * delay + den
    num = [c * (1 - delta) / bv * te / 2 for c in mul([mp.mpf(1), mp.mpf(1)], [n0, n1])]
    num += [mp.mpf(0)] * (len(den) - len(num))
    poly = [d + mp.mpf(g) * m for d, m in zip(den, num, strict=True)]
    roots = mp.polyroots(poly, maxsteps=400, extraprec=400, asc=True)
    return float(max(abs(z) for z in roots))


@pytest.mark.parametrize("delay", [0, 2])
@pytest.mark.parametrize(
    ("mv", "bv", "tau1", "tau2", "te"),
    [
        (10.0, 0.01, 1e-2, 1e-2, 1e-4),  # δ, 1, e1 = e2 all within 1e-2 of z = 1
        (10.0, 0.01, 1e-2, 1e-4, 1e-4),
        (0.4, 0.1, 1.35e-3, 0.57e-3, 5e-3),  # the paper's
        (0.03, 10.0, 1e-4, 1e-4, 0.02),
    ],
)
def test_poles_moduli_equal_a_60_digit_reference(
    mv: float, bv: float, tau1: float, tau2: float, te: float, delay: int
) -> None:
    # Where δ, e1 and e2 crowd near z = 1 the roots of the polynomial in z were off by 2.5e-6.
    plant = models.Plant(mv=mv, bv=bv, tau1=tau1, tau2=tau2, te=te)
    gamma = models.dff_gamma_sampled(plant, delay)
    for f in (1e-3, 0.5, 0.999, 1.001):
        got = _max_modulus(plant, f * gamma, delay)
        assert abs(got - _max_modulus_mp(f * gamma, plant, delay)) <= 1e-14
