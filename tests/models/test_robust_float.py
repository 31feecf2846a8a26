"""The batched enclosures of the robust certificate (``models.robust_float``): float64
intervals rounded outward contain every exact value, and decide what the Arb path decides."""

from __future__ import annotations

import math
from collections.abc import Iterator
from fractions import Fraction

import numpy as np
import pytest
from flint import arb

from bilatune.models import robust
from bilatune.models import robust_float as rf
from bilatune.models._precision import ball_precision

K, B, G = 100.0, 2.0, 48.0 * 5e4 / 6e6


@pytest.fixture
def fine_arb() -> Iterator[None]:
    """Reference values in 200-bit balls: far narrower than the float enclosures tested."""
    with ball_precision(200):  # the library's entry points inside compute at 200 bits too
        yield


def _random_ivs(rng: np.random.Generator, n: int) -> tuple[rf.Iv, np.ndarray]:
    mid = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, size=n)
    rad = np.abs(mid) * rng.uniform(0, 1e-3, size=n) * (rng.uniform(size=n) < 0.7)
    lo, hi = mid - rad, mid + rad
    # Ends half the time: the roundings that matter are the ends' (points are intervals too).
    t = np.where(rng.uniform(size=n) < 0.5, rng.integers(0, 2, size=n), rng.uniform(size=n))
    return rf.Iv(lo, hi), np.where(t == 0, lo, np.where(t == 1, hi, lo + (hi - lo) * t))


def test_interval_operations_contain_the_exact_results() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        (x, px), (y, py) = _random_ivs(rng, 200), _random_ivs(rng, 200)
        c = float(rng.normal())
        fx, fy, fc = [Fraction(v) for v in px], [Fraction(v) for v in py], Fraction(c)
        cases = [
            (x + y, [a + b for a, b in zip(fx, fy, strict=True)]),
            (x - y, [a - b for a, b in zip(fx, fy, strict=True)]),
            (x * y, [a * b for a, b in zip(fx, fy, strict=True)]),
            (c - x, [fc - a for a in fx]),
            (x * c, [a * fc for a in fx]),
        ]
        for got, exact in cases:
            for i in range(200):
                assert Fraction(got.lo[i]) <= exact[i] <= Fraction(got.hi[i])


def test_bernstein_bounds_contain_every_plant_of_the_box(fine_arb: object) -> None:
    """The least and largest Bernstein bound of a piece hold the polynomial of every point
    plant of the box at every u of the piece (the values from Arb at the point)."""
    rng = np.random.default_rng(11)
    nbox = 40
    c = np.array([0.4, 0.1, 0.005])[:, None] * np.exp(
        rng.uniform(-0.2, 0.2, (3, nbox)) * np.array([1.0, 1.0, 0.1])[:, None]
    )
    w = c * rng.uniform(0.0, 0.2, (3, nbox)) * np.array([1.0, 1.0, 0.05])[:, None]
    lo, hi = c - w, c + w
    polys, devs = rf.coefficients(K, B, G, lo, hi)
    for j in range(nbox):
        a = float(rng.uniform(0.0, 0.01))
        b = a + float(rng.uniform(0.0, 0.02))
        for cond in range(3):
            blo, bhi = rf.bernstein_bounds(
                polys, devs, np.array([j]), np.array([cond]), np.array([a]), np.array([b])
            )
            for _ in range(10):
                p = lo[:, j] + (hi[:, j] - lo[:, j]) * rng.uniform(size=3)
                signs, _ = robust.ball_sign_polynomials(K, B, G, arb(p[0]), arb(p[1]), arb(p[2]))
                u = arb(float(rng.uniform(a, b)))
                val = sum((cf * u**k for k, cf in enumerate(signs[cond])), arb(0))
                assert blo[0].min() <= float(val.lower()) and float(val.upper()) <= bhi[0].max()


def test_the_batched_test_decides_what_the_arb_test_decides() -> None:
    rng = np.random.default_rng(1)
    n = 60
    c = np.array([0.4, 0.1, 0.005])[:, None] * np.exp(
        rng.uniform(-0.2, 0.2, (3, n)) * np.array([1.0, 1.0, 0.1])[:, None]
    )
    w = c * np.array([0.05, 0.05, 0.005])[:, None] * rng.uniform(0.0, 1.0, (3, n))
    lo, hi = c - w, c + w
    got = rf.box_signs(K, B, G, lo, hi, np.ones((n, 3), dtype=bool), 0.01, 25.0)
    for j in range(n):
        bx = {nm: (lo[i, j], hi[i, j]) for i, nm in enumerate(("mv", "bv", "te"))}
        balls = {nm: robust._ball(*bx[nm]) for nm in bx}
        naive = robust.ball_sign_polynomials(K, B, G, balls["mv"], balls["bv"], balls["te"])[0]
        mean = robust.fp_ball_polynomials(K, B, G, balls["mv"], balls["bv"], balls["te"])
        u_lo, u_hi = robust._u_range(0.01, 25.0, *bx["te"])
        for i in range(3):
            s, _ = robust.positive_on(naive[i], u_lo, u_hi, robust.BOX_U_PIECES)
            if s == 0:
                s, _ = robust.positive_on(mean[i], u_lo, u_hi, robust.BOX_U_PIECES)
            assert s == 0 or got[j, i] == s
            assert got[j, i] != 0 or s == 0  # never less decided than the Arb test


def test_bernstein_bounds_of_a_point_are_tight_enclosures(fine_arb: object) -> None:
    """A point plant on a point piece [u, u]: every Bernstein coefficient is p(u) and each
    bound encloses it (tight: a bound off by its rounding fails here)."""
    rng = np.random.default_rng(13)
    n = 50
    p = np.array([0.4, 0.1, 0.005])[:, None] * np.exp(rng.uniform(-0.2, 0.2, (3, n)))
    polys, devs = rf.coefficients(K, B, G, p, p)
    for j in range(n):
        u = float(rng.uniform(0.0, 0.05))
        signs, _ = robust.ball_sign_polynomials(K, B, G, arb(p[0, j]), arb(p[1, j]), arb(p[2, j]))
        for cond in range(3):
            blo, bhi = rf.bernstein_bounds(
                polys, devs, np.array([j]), np.array([cond]), np.array([u]), np.array([u])
            )
            val = sum((cf * arb(u) ** k for k, cf in enumerate(signs[cond])), arb(0))
            assert (blo[0] <= float(val.lower())).all() and (float(val.upper()) <= bhi[0]).all()
            assert (bhi[0] - blo[0] <= 1e-9 * abs(float(val.mid())) + 1e-300).all()


def test_coefficient_enclosures_contain_the_exact_coefficients(fine_arb: object) -> None:
    """At point plants, each coefficient's interval (value and centre rows) holds the 200-bit
    value: every operation's rounding is covered."""
    rng = np.random.default_rng(17)
    n = 100
    p = np.array([0.4, 0.1, 0.005])[:, None] * np.exp(rng.uniform(-0.3, 0.3, (3, n)))
    k = float(np.exp(rng.uniform(np.log(20.0), np.log(300.0))))
    b, g = float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.05, 0.8))
    polys, _ = rf.coefficients(k, b, g, p, p)
    for j in range(n):
        signs, _ = robust.ball_sign_polynomials(k, b, g, arb(p[0, j]), arb(p[1, j]), arb(p[2, j]))
        for cond in range(3):
            for i, c in enumerate(signs[cond]):
                for row in (0, 1):
                    assert polys.lo[row, j, cond, i] <= float(c.lower())
                    assert float(c.upper()) <= polys.hi[row, j, cond, i]


def test_certificates_together_equal_each_alone() -> None:
    """``robust_certificates`` runs the branch and bounds side by side: every answer is the
    one ``robust_certificate`` gives alone, bit for bit (certified, undecided, refuted)."""
    from bilatune import models

    plant = models.PAPER_PLANT
    box = {"mv": (0.32, 0.48), "bv": (0.08, 0.12), "te": (0.0049, 0.0051)}
    reqs = [
        {"kfp": k, "bfp": b, "g": g, "w_max": w, "max_boxes": m}
        for k, b, g, w, m in (
            (132.1638994146799, 2.8259594657013034, 0.28454202551, 35.0, 1000),
            (100.0, 2.0, G, 25.0, 1000),
            (100.0, 2.0, G, 30.0, 3),
            (110.49562000960867, 2.01098956916433, 0.3934893051130477, 35.0, 1000),
            (60.0, 1.5, 0.3, 20.0, 200),
        )
    ]
    common = {"plant": plant, "box": box, "w_min": 0.01}
    together = robust.robust_certificates([{**common, **r} for r in reqs])
    alone = [robust.robust_certificate(**{**common, **r}) for r in reqs]
    assert [c.to_dict() for c in together] == [c.to_dict() for c in alone]
    assert {c.certified for c in alone} >= {True, None}


def test_u_range_next_to_nyquist_has_no_finite_top() -> None:
    """A band's top a few ulps below π/Te: ωTe/2 rounded up may pass the float π/2, where tan
    is negative; the top of the u-range is then infinite (the boxes stay undecided), never
    a finite number below tan²."""
    te = np.array([0.005])
    w = math.nextafter(math.pi / 0.005, 0.0)
    _, u_hi = rf._u_ranges(0.01, w, te, te)
    exact = arb(w) * arb(0.005) / 2
    assert u_hi[0] == math.inf or u_hi[0] >= float((exact.tan() ** 2).upper())
    _, u_mid = rf._u_ranges(0.01, 35.0, te, te)
    assert math.isfinite(u_mid[0]) and u_mid[0] >= math.tan(35.0 * 0.005 / 2) ** 2
