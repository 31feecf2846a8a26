"""The exact certificate checks the band the request names, not its rounded image in u.

u = tan²(ωTe/2) of the band's top is computed in floats, and tan's condition number grows
like 1/cos(ωTe/2) near Nyquist: at 627.4978 rad/s (Te = 5 ms) the float u is 1.0e-13 below
the real one, ~7 times a decided sign's bound (``DECIDE_KAPPA``·2⁻⁵²). A condition whose root
lies in that sliver fails inside the band, yet its sign at the float top is decided positive:
the certificate said "certified". It now checks [u_dn(w_min), u_up(w_max)]
(``u_enclosure``, outward-rounded) and leaves a root in the sliver undecided.
"""

from __future__ import annotations

import math
import random
from typing import Any

import mpmath as mp
import numpy as np
import pytest

from bilatune import models
from bilatune.models import llewellyn_poly as lp
from tests.mp_reference import mp_conditions

PLANT = models.Plant()
#: A band top where the float u is far below the real one (found by a scan, checked below).
W_TOP = 627.497831301249


def _true_u(w: float, te: float) -> mp.mpf:
    with mp.workdps(60):
        return mp.tan(mp.mpf(w) * mp.mpf(te) / 2) ** 2


def _arb_u(w: float, te: float) -> Any:
    """tan²(w·Te/2) as a 400-bit arb ball: a reference independent of mpmath's libmp."""
    from flint import arb

    from bilatune.models._precision import ball_precision

    with ball_precision(400):
        return (arb(w) * arb(te) / 2).tan() ** 2


def test_the_float_u_at_that_top_is_below_the_real_one_by_more_than_a_decided_bound() -> None:
    uf = lp._u_of_w(W_TOP, PLANT.te)
    gap = float((_true_u(W_TOP, PLANT.te) - uf) / uf)
    assert gap > 5 * lp.DECIDE_KAPPA * 2.0**-52


@pytest.mark.parametrize("seed", [1, 2])
def test_the_enclosure_holds_the_real_u(seed: int) -> None:
    rng = random.Random(seed)
    for _ in range(300):
        te = 10 ** rng.uniform(-5, -1)
        ny = math.pi / te
        w = ny * (1 - 10 ** rng.uniform(-9, 0)) if rng.random() < 0.7 else ny * rng.random()
        dn, up = lp.u_enclosure(w, te)
        if math.isinf(lp._u_of_w(w, te)):
            assert up == math.inf
            continue
        ball = _arb_u(w, te)
        assert dn <= ball.lower() and ball.upper() <= up, (w, te)
        mid = float(ball.mid())
        if 0.5 * w * te <= lp.U_FAST_X:
            assert (up - dn) <= 2.5 * lp.U_FAST_SLACK * mid  # libm's float, widened
        else:
            assert (up - dn) <= 4e-16 * mid  # outward by an ulp or two, no more


@pytest.mark.parametrize(
    ("w", "te"), [(1e-155, 1e-3), (3e-160, 1e-2), (2e-162, 1e-3), (1e-150, 1e-5)]
)
def test_the_enclosure_is_outward_through_gradual_underflow(w: float, te: float) -> None:
    # mpmath's to_float does not round in the direction asked for below 2^-1022.
    dn, up = lp.u_enclosure(w, te)
    ball = _arb_u(w, te)
    assert dn <= ball.lower() and ball.upper() <= up
    assert up > 0.0


def test_at_nyquist_the_top_is_the_pole_and_just_below_it_the_bottom_is_finite() -> None:
    te = PLANT.te
    w = PLANT.nyquist * (1 - 1e-15)  # float u is ∞ there (within the rounding of π/2)
    assert math.isinf(lp._u_of_w(w, te))
    dn, up = lp.u_enclosure(w, te)
    if 0.5 * w * te < math.pi / 2:
        assert math.isfinite(dn) and dn <= _arb_u(w, te).lower()
    assert up == math.inf
    assert lp.u_enclosure(PLANT.nyquist * (1 + 1e-12), te) == (math.inf, math.inf)


@pytest.mark.parametrize(("w", "te"), [(math.nan, 5e-3), (-1.0, 5e-3), (35.0, 0.0)])
def test_the_enclosure_refuses_what_is_no_frequency_or_period(w: float, te: float) -> None:
    with pytest.raises(ValueError, match="must be"):
        lp.u_enclosure(w, te)


def test_an_undecided_sign_at_the_top_is_no_exact_refutation() -> None:
    # A reviewer's: a root within rounding just above w_max, where every condition holds at
    # 50 digits; its float root lay just below the float top, and the certificate reported
    # an exact failure inside the band. Undecided: the grid samples, and nothing is claimed.
    p = models.Plant(mv=0.27223536525103187, bv=0.0246569084676646, te=0.00021858093476138465)
    k, b, g = 0.1662604637809494, 2490.920406717752, 4.483935519095196e-08
    lo, hi = 7186.337310295004, 14273.606817428372
    with mp.workdps(50):
        assert min(mp_conditions(mp.mpf(hi), 1.0, 1.0, k, b, g, p)) > 0
    cert = lp.llewellyn_certificate(k, b, g, p, w_min=lo, w_max=hi)
    assert not cert.certified and cert.method == "grid"
    many = lp.llewellyn_certificates([k], [b], [g], p, lo, hi)
    assert not many.certified[0] and not many.exact[0]


def _sliver_root() -> dict[str, list[float]]:
    """C1 = (r − u)(1 + u²), r halfway between the float u of W_TOP and the real one;
    C2 = C3 = 1 + u³."""
    uf = lp._u_of_w(W_TOP, PLANT.te)
    r = float(uf + (_true_u(W_TOP, PLANT.te) - uf) / 2)
    assert uf < r < lp.u_enclosure(W_TOP, PLANT.te)[1]
    one = [1.0, 0.0, 0.0, 1.0]  # 1 + u³ > 0 (a positive leading coefficient: decided at ∞)
    return {
        "q1": [r, -1.0, r, -1.0],  # (r − u)(1 + u²)
        "q1_abs": [r, 1.0, r, 1.0],
        "q2": one,
        "q2_abs": one,
        "r3": one,
        "r3_abs": one,
    }


def test_a_root_inside_the_real_band_is_not_certified(monkeypatch: pytest.MonkeyPatch) -> None:
    co = _sliver_root()
    # The float top's sign is decided positive: the float band alone would be certified.
    uf = lp._u_of_w(W_TOP, PLANT.te)
    assert lp._cls_at(co["q1"], co["q1_abs"], uf, lp.DECIDE_KAPPA * 2.0**-52) == 1
    monkeypatch.setattr(lp, "_coefficients", lambda *a: co)
    cert = lp.llewellyn_certificate(100.0, 2.0, 1.0, PLANT, w_min=0.01, w_max=W_TOP)
    assert not cert.certified
    assert cert.method == "grid"  # undecided by the roots: the grid samples, never certifies


def test_the_batch_certificate_agrees(monkeypatch: pytest.MonkeyPatch) -> None:
    co = _sliver_root()

    def batch(*args: Any) -> dict[str, list[Any]]:
        n = np.size(args[2])
        return {k: [np.full(n, x) for x in v] for k, v in co.items()}

    monkeypatch.setattr(lp, "llewellyn_coefficients", batch)
    monkeypatch.setattr(lp, "_coefficients", lambda *a: co)
    out = lp.llewellyn_certificates([100.0, 50.0], [2.0, 2.0], [1.0, 1.0], PLANT, 0.01, W_TOP)
    assert not out.certified.any()
    assert not out.exact.any()


def test_far_from_nyquist_the_answers_are_the_float_band_s() -> None:
    # The paper's gains: C3 < 0 from 34.83 rad/s; exact on the default band.
    cert = lp.llewellyn_certificate(100.0, 2.0, 48 * 5e4 / 6e6, PLANT, w_min=0.01, w_max=35.0)
    assert cert.method == "exact" and not cert.certified
    assert cert.w_c == pytest.approx(34.83, abs=0.01)
