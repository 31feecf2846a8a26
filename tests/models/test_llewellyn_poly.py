"""The exact Llewellyn certificate: polynomials in tan(ωTe/2), their roots, their limits.

Cross-checks: the polynomials are rebuilt independently from complex polynomial products
(numpy) and checked for the degrees of the derivation; first failures are compared with an
independent 60-digit root of the complex admittance formulas (mpmath) and with a dense grid
of ``models.llewellyn``; touching roots, ill-conditioned plants and the grid fallback are
exercised; the batched functions give the scalar ones' bits.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from numpy.polynomial import polynomial as npp
from numpy.testing import assert_allclose

from bilatune import models
from bilatune.models import llewellyn_poly as lp
from tests.mp_reference import mp_root

AD = 5e4
#: The paper's FP gains (kc = 2.4) and Fig. 16's two other cantilevers: (Af, Kfp, Bfp, Gn).
PAPER_CASES = [
    pytest.param(6e6, 100.0, 2.0, 48.0, id="kc2.4"),
    pytest.param(200e6, 100.0, 1.2, 2329.0, id="kc0.05"),
    pytest.param(0.2e6, 100.0, 1.5, 1.98, id="kc48"),
]
#: w_c of the paper's gains, as the README prints it (34.8341621... rad/s).
WC_PAPER = 34.8341621
#: Agreement required with the 60-digit reference.
WC_RTOL = 1e-10


# -- the derivation, rebuilt independently ------------------------------------------------------
def _t_polynomials(kfp: float, bfp: float, g: float, p: models.Plant) -> tuple[np.ndarray, ...]:
    """P1, P2, P3 in t from complex polynomial products (no use of the closed forms)."""
    a0 = 1.0 - p.delta
    beta = a0 / p.bv
    h = kfp * p.te / 2
    nc = np.array([-1j * h, bfp])  # C = nc/t
    nv = np.array([1.0, -1j])  # V = β·nv/dv
    dv = np.array([a0, 1j * (1.0 + p.delta)])
    t = np.array([0.0, 1.0])
    nq = npp.polyadd(
        npp.polyadd(npp.polymul(t, dv), g * npp.polymul(nc, dv)), beta * npp.polymul(nc, nv)
    )
    na = beta * npp.polymul(nv, npp.polyadd(t, g * nc))
    nb = npp.polyadd(npp.polymul(t, dv), beta * npp.polymul(nc, nv))
    nx = beta * npp.polymul(nc, nv)

    def re_prod(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # Re(a(t)·conj(b(t))) for real t: conj(b(t)) has the conjugated coefficients.
        return np.real(npp.polymul(a, np.conj(b)))

    p1, p2, px = re_prod(na, nq), re_prod(nb, nq), re_prod(nx, nq)
    p3 = npp.polysub(npp.polymul(p1, p2), g * npp.polymul(px, px))
    return p1, p2, p3


@pytest.mark.parametrize(("af", "kfp", "bfp", "gn"), PAPER_CASES)
def test_degrees_4_4_8_even_and_c3_divisible_by_t2(
    af: float, kfp: float, bfp: float, gn: float
) -> None:
    p = models.PAPER_PLANT
    g = gn * AD / af
    p1, p2, p3 = _t_polynomials(kfp, bfp, g, p)
    assert (len(np.trim_zeros(p1, "b")), len(np.trim_zeros(p2, "b"))) == (5, 5)  # degree 4
    assert len(np.trim_zeros(p3, "b")) == 9  # degree 8
    # Even in t (real coefficients of the loop) and P3(0) = P3''(0) = 0: C3 ~ ω² at 0.
    for q in (p1, p2, p3):
        assert_allclose(q[1::2], 0.0, atol=1e-12 * np.max(np.abs(q)))
    assert abs(p3[0]) <= 1e-12 * np.max(np.abs(p3))
    # The closed forms: c1(u) = P1, c2(u) = P2, u·c3(u) = P3 with u = t².
    poly = lp.llewellyn_polynomials(af, AD, kfp, bfp, gn)
    assert_allclose(poly.c1, p1[::2], rtol=1e-9)
    assert_allclose(poly.c2, p2[::2], rtol=1e-9)
    assert_allclose(poly.c3, p3[2::2], rtol=1e-9, atol=1e-9 * np.max(np.abs(p3)))


def test_polynomials_evaluate_to_the_conditions() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        p = models.Plant(
            mv=10 ** rng.uniform(-1, 0.3),
            bv=10 ** rng.uniform(-1.5, 0),
            te=10 ** rng.uniform(-3.5, -2),
        )
        af, ad = 10 ** rng.uniform(5, 9), 10 ** rng.uniform(4, 6)
        kfp, bfp, gn = 10 ** rng.uniform(0, 4), 10 ** rng.uniform(-1, 1.5), 10 ** rng.uniform(-1, 3)
        w = np.geomspace(1e-2, 0.95 * p.nyquist, 300)
        got = lp.llewellyn_polynomials(af, ad, kfp, bfp, gn, p).values(w)
        p11, p12, p21, p22 = models.admittance(af, ad, kfp, bfp, gn, w, p)
        prod = p12 * p21
        c3 = 2 * p11.real * p22.real - np.abs(prod) - prod.real
        size = 2 * np.abs(p11.real * p22.real) + 2 * np.abs(prod)
        assert_allclose(got[0], p11.real, rtol=1e-9, atol=1e-12 * np.max(np.abs(p11)))
        assert_allclose(got[1], p22.real, rtol=1e-9, atol=1e-12 * np.max(np.abs(p22)))
        assert np.all(np.abs(got[2] - c3) <= 1e-9 * size)


# -- an independent 60-digit reference -----------------------------------------------------------
@pytest.mark.parametrize(("af", "kfp", "bfp", "gn"), PAPER_CASES)
def test_first_failure_of_the_papers_gains_to_1e_10(
    af: float, kfp: float, bfp: float, gn: float
) -> None:
    p = models.PAPER_PLANT
    cert = lp.llewellyn_certificate(kfp, bfp, gn * AD / af, p, w_min=0.01, w_max=35.0)
    assert cert.method == "exact" and cert.w_c is not None and cert.condition == 3
    ref = float(mp_root(af, AD, kfp, bfp, gn, p, cert.w_c, cert.condition))
    assert_allclose(cert.w_c, ref, rtol=WC_RTOL)
    # Below w_c every condition holds (the root is the first one): a dense check.
    w = np.geomspace(0.01, cert.w_c * (1 - 1e-9), 20_000)
    assert all(np.all(c >= 0) for c in models.llewellyn(af, AD, kfp, bfp, gn, w))
    assert models.first_failure(af, AD, kfp, bfp, gn, w_min=0.01) == cert.w_c


def test_the_paper_gains_fail_at_w_c() -> None:
    wc = models.first_failure(6e6, AD, 100.0, 2.0, 48.0)
    assert wc is not None
    assert abs(wc - WC_PAPER) < 1e-7  # 34.8341621... rad/s


def _random_case(
    rng: np.random.Generator, wide: bool
) -> tuple[models.Plant, float, float, float, float]:
    te = 10 ** rng.uniform(-4, -2)
    p = models.Plant(mv=10 ** rng.uniform(-1.5, 0.5), bv=10 ** rng.uniform(-2, 0.5), te=te)
    if wide:  # extreme gains and scalings: g = Gn·Ad/Af over 12 decades
        return (
            p,
            10 ** rng.uniform(-1, 5),
            10 ** rng.uniform(-3, 3),
            10 ** rng.uniform(-7, 5),
            10 ** rng.uniform(-5, 0),
        )
    return p, 10 ** rng.uniform(0, 4), 10 ** rng.uniform(-2, 2), 10 ** rng.uniform(-4, 2), 1e-2


def test_ill_conditioned_plants_against_60_digits() -> None:
    # Te from 1e-4 to 1e-2 s, g over 12 decades (extreme Af/Ad), bands from 1e-5 rad/s to
    # Nyquist: the polynomial path decides and its root meets the 60-digit one.
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        p, kfp, bfp, g, w_min = _random_case(rng, wide=True)
        cert = lp.llewellyn_certificate(kfp, bfp, g, p, w_min=w_min)
        assert cert.method == "exact"
        if cert.w_c is None or cert.w_c == w_min:
            continue
        ref = float(mp_root(1.0, 1.0, kfp, bfp, g, p, cert.w_c, cert.condition or 3))
        assert_allclose(cert.w_c, ref, rtol=WC_RTOL)
        checked += 1
    assert checked >= 30


def test_agrees_with_a_dense_grid_on_1000_random_plants() -> None:
    rng = np.random.default_rng(8)
    differ = 0
    for _ in range(1000):
        p, kfp, bfp, g, _ = _random_case(rng, wide=False)
        w_max = p.nyquist * rng.uniform(0.05, 0.95)
        cert = lp.llewellyn_certificate(kfp, bfp, g, p, w_min=0.01, w_max=w_max, w_limit=w_max)
        w = np.geomspace(0.01, w_max, 4000)
        c = np.minimum.reduce(models.llewellyn_normalized(kfp, bfp, g, w, p))
        bad = np.flatnonzero(c < 0)
        assert cert.method == "exact"
        if bad.size == 0:
            # The grid sees no failure: neither does the certificate, or its failure interval
            # falls between two grid points.
            if not cert.certified:
                differ += 1
            continue
        assert not cert.certified and cert.w_c is not None
        i = int(bad[0])
        lo = w[i - 1] if i > 0 else 0.01
        assert lo <= cert.w_c <= w[i] * (1 + 1e-12)
    assert differ <= 5  # failures thinner than the grid's spacing (0.2 % of ω)


# -- touching roots ------------------------------------------------------------------------------
def test_c3_touches_zero_at_zero_frequency_without_failing() -> None:
    # C3 ~ ω² as ω → 0: factored out exactly, so a band from 1e-8 rad/s is fine.
    g = 0.4
    cert = lp.llewellyn_certificate(100.0, 2.0, g, w_min=1e-8, w_max=30.0)
    assert cert.certified and cert.method == "exact"
    _, _, m3 = lp.llewellyn_minima(100.0, 2.0, g, w_min=1e-8, w_max=30.0)
    assert m3 > 0 and m3 < 1e-15  # C3/gn at 1e-8 rad/s: tiny, positive, decided


def _exact_value(c: list[float], x: float) -> Fraction:
    """p(x) in exact rationals (the float coefficients and x taken as they are)."""
    return sum((Fraction(ck) * Fraction(x) ** k for k, ck in enumerate(c)), Fraction(0))


def test_a_double_root_within_rounding_is_undecided_not_a_touch() -> None:
    r = 3e-3
    c = npp.polymul(npp.polymul([-r, 1.0], [-r, 1.0]), [2.0, 1.0]).tolist()  # (u − r)²(u + 2)
    ca = [abs(x) for x in c]
    # Pushed down by less than the rounding bound: exactly negative at r (two close roots,
    # the condition fails between them), yet within rounding of 0 there. It was taken for a
    # touching root (status 0: the condition holds): a false certificate. Undecided now,
    # the double root itself too (its float coefficients may dip either way).
    tiny = 10 * 2.0**-52 * lp._horner(ca, r)
    down = [c[0] - tiny, *c[1:]]
    assert _exact_value(down, r) < 0
    assert lp._cls_at(down, ca, r, lp.DECIDE_KAPPA * 2.0**-52) == 0
    for poly in (c, down):
        status_one, u_one = lp.polynomial_first_crossing(poly, ca, 1e-6, 1.0)
        assert status_one == 2 and math.isnan(u_one)
        status, _ = lp._first_crossing_b(np.array([poly]), np.array([ca]), 1e-6, 1.0, None)
        assert status.tolist() == [2]
    # By more than the bound: decided either way.
    big = 1e-10
    assert lp.polynomial_first_crossing([c[0] + big, *c[1:]], ca, 1e-6, 1.0)[0] == 0
    status, u = lp.polynomial_first_crossing([c[0] - big, *c[1:]], ca, 1e-6, 1.0)
    assert status == 1
    assert_allclose(u, r - math.sqrt(big / (r + 2.0)), rtol=1e-6)


def test_a_tangency_of_c2_inside_the_band_is_undecided_between_holding_and_crossing() -> None:
    # C2's quadratic opens upward for these gains; at the g where its discriminant vanishes
    # its minimum touches 0 inside the band, within the rounding of its float value.
    # A little more g and it dips below: a crossing, at the tangency.
    p = models.PAPER_PLANT
    kfp, bfp = 1000.0, 8.0

    def q2(g: float) -> tuple[list[float], list[float]]:
        co = lp._coefficients(kfp, bfp, g, p)
        return co["q2"], co["q2_abs"]

    def disc(g: float) -> float:
        q, _ = q2(g)
        return q[1] * q[1] - 4 * q[0] * q[2]

    lo, hi = 5.5, 7.5
    assert disc(lo) < 0 < disc(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if disc(mid) < 0:
            lo = mid
        else:
            hi = mid
    q, qa = q2(lo)
    u_star = -q[1] / (2 * q[2])
    band = (u_star / 100, u_star * 100)
    assert q[2] > 0 and band[0] < u_star < band[1]
    # At the tangency: the minimum is 0 within rounding: undecided (touch or dip).
    assert abs(lp._horner(q, u_star)) <= lp.DECIDE_KAPPA * 2.0**-52 * lp._horner(qa, u_star)
    assert lp.polynomial_first_crossing(q, qa, *band)[0] == 2
    # Just below: decidedly positive; just above: two roots around u*, the first reported.
    # The band's certificate: C2 undecided at the tangency, but C3 fails below it, inside the
    # band; C2 decided up to there, that failure is exact (it was the grid's, sampled) and the
    # same as on the band that stops short of the tangency.
    w_star = 2.0 / p.te * math.atan(math.sqrt(u_star))
    cert = lp.llewellyn_certificate(kfp, bfp, lo, w_min=w_star / 10, w_max=w_star * 10)
    short = lp.llewellyn_certificate(kfp, bfp, lo, w_min=w_star / 10, w_max=w_star * 0.9)
    assert (cert.certified, cert.method, cert.condition) == (False, "exact", 3)
    assert short.method == "exact" and cert.w_c == short.w_c and cert.w_c < w_star
    qb, qba = q2(lo * (1 - 1e-6))
    assert lp.polynomial_first_crossing(qb, qba, *band)[0] == 0
    qc, qca = q2(lo * (1 + 1e-6))
    status, u = lp.polynomial_first_crossing(qc, qca, *band)
    assert status == 1
    roots = np.sort(np.roots(qc[::-1]).real)
    assert_allclose(u, roots[0], rtol=1e-9)
    assert roots[0] < u_star < roots[1] and (roots[1] - roots[0]) < 1e-2 * u_star


# -- the fallback --------------------------------------------------------------------------------
def test_a_band_starting_on_a_root_is_refuted_from_below_its_float_start() -> None:
    # w_min exactly at C3's root: its sign at the float u of w_min is within rounding, but the
    # check starts at the enclosure's lower end (``u_enclosure``), where C3 is decidedly
    # positive, and C3 < 0 just above the root, inside the band: an exact refutation, at
    # w_min (it was undecided: the grid).
    g = 48.0 * AD / 6e6
    wc = lp.llewellyn_certificate(100.0, 2.0, g, w_min=0.01).w_c
    assert wc is not None
    cert = lp.llewellyn_certificate(100.0, 2.0, g, w_min=wc, w_max=40.0)
    assert (cert.certified, cert.method, cert.condition, cert.w_c) == (False, "exact", 3, wc)


def test_coefficients_that_overflow_fall_back_to_the_grid() -> None:
    # g ≳ 1e100: non-finite coefficients, the polynomials cannot decide, the grid samples the
    # first failure and certifies nothing.
    cert = lp.llewellyn_certificate(100.0, 2.0, 1e200, w_min=0.01, w_max=40.0)
    assert cert.method == "grid" and not cert.certified and cert.w_c is not None


# -- batches ---------------------------------------------------------------------------------------
def test_batched_certificates_and_minima_have_the_scalar_bits() -> None:
    rng = np.random.default_rng(3)
    for _ in range(3):
        p, *_ = _random_case(rng, wide=False)
        n = 300
        k, b, g = (
            10 ** rng.uniform(-1, 4, n),
            10 ** rng.uniform(-2, 2, n),
            10 ** rng.uniform(-4, 2, n),
        )
        w_max = 0.5 * p.nyquist * rng.uniform(0.05, 1)
        batch = lp.llewellyn_certificates(k, b, g, p, 0.01, w_max)
        mins = lp.llewellyn_minima_batch(k, b, g, p, 0.01, w_max)
        for i in range(n):
            one = lp.llewellyn_certificate(k[i], b[i], g[i], p, 0.01, w_max)
            assert batch.certified[i] == one.certified
            assert batch.method(i) == one.method
            assert (math.isnan(batch.w_c[i]) and one.w_c is None) or batch.w_c[i] == one.w_c
            assert tuple(mins[:, i]) == lp.llewellyn_minima(k[i], b[i], g[i], p, 0.01, w_max)


# -- the fast paths of one case ------------------------------------------------------------------
def _horner_loop(c: list, u: object) -> object:
    acc = c[-1]
    for ck in c[-2::-1]:
        acc = acc * u + ck
    return acc


def _horner2_loop(c: list, x: object) -> tuple:
    p, dp = c[-1], 0.0
    for ck in c[-2::-1]:
        dp = dp * x + p
        p = p * x + ck
    return p, dp


def test_the_written_out_horner_rules_are_the_loops_bits() -> None:
    rng = np.random.default_rng(8)
    special = [0.0, -0.0, math.inf, -math.inf, math.nan, 1e308, -5e-324]
    for n in range(1, 7):
        for trial in range(400):
            c = (rng.standard_normal(n) * 10.0 ** rng.uniform(-20, 20, n)).tolist()
            x = float(rng.standard_normal() * 10.0 ** rng.uniform(-10, 10))
            if trial % 4 == 0:
                c[int(rng.integers(n))] = special[int(rng.integers(len(special)))]
            if trial % 5 == 0:
                x = special[int(rng.integers(len(special)))]
            # repr: the same bits, NaN and the sign of zero included.
            assert repr(lp._horner(c, x)) == repr(_horner_loop(c, x))
            assert repr(lp._horner2(c, x)) == repr(_horner2_loop(c, x))
        cols = [rng.standard_normal(50) for _ in range(n)]
        xs = rng.standard_normal(50)
        np.testing.assert_array_equal(lp._horner(cols, xs), _horner_loop(cols, xs))
        for got, want in zip(lp._horner2(cols, xs), _horner2_loop(cols, xs), strict=True):
            np.testing.assert_array_equal(got, want)


def test_certificate_and_minima_at_once_equal_the_two_calls() -> None:
    rng = np.random.default_rng(9)
    certified = 0
    for trial in range(400):
        p, *_ = _random_case(rng, wide=False)
        k, b, g = 10 ** rng.uniform(-1, 4), 10 ** rng.uniform(-2, 2), 10 ** rng.uniform(-4, 2)
        w_max = None if trial % 10 == 0 else 0.5 * p.nyquist * rng.uniform(0.01, 1)
        cert, minima = lp.llewellyn_certificate_minima(k, b, g, p, 0.01, w_max)
        assert repr(cert) == repr(lp.llewellyn_certificate(k, b, g, p, 0.01, w_max))
        if cert.certified:
            certified += 1
            assert repr(minima) == repr(lp.llewellyn_minima(k, b, g, p, 0.01, w_max))
        else:
            assert minima is None
    assert 20 < certified < 380  # both branches


@pytest.mark.parametrize(("deg", "m"), [(2, 1), (4, 2)])
def test_the_written_out_critical_polynomials_are_the_generic_ones(deg: int, m: int) -> None:
    rng = np.random.default_rng(10 + deg)
    special = [0.0, -0.0, math.inf, math.nan, 1e300]
    for trial in range(600):
        num = (rng.standard_normal(deg + 1) * 10.0 ** rng.uniform(-30, 30, deg + 1)).tolist()
        den = (rng.standard_normal(3) * 10.0 ** rng.uniform(-30, 30, 3)).tolist()
        if deg == 4:
            num[0] = 0.0  # C3's numerator u·r3
        if trial % 5 == 0:
            (num if trial % 2 else den)[int(rng.integers(3))] = special[trial % len(special)]
        generic = lp._psub(
            lp._pmul(lp._deriv(num), den), [m * x for x in lp._pmul(num, lp._deriv(den))]
        )[: deg + 1]
        assert repr(lp._crit_poly(num, den, m, deg)) == repr(generic)


def test_the_written_out_refinement_takes_the_loops_steps() -> None:
    # A quadratic takes _refine's written-out evaluation; the same one with a zero cubic term
    # the loop through _horner2 (whose terms in 0·x add exact zeros): the same steps.
    rng = np.random.default_rng(12)
    checked = 0
    while checked < 6000:
        c = (rng.uniform(-1, 1, 3) * 10.0 ** rng.uniform(-8, 8, 3)).tolist()
        a, b = sorted(10.0 ** rng.uniform(-8, 4, 2))
        if not lp._horner(c, a) > 0.0 > lp._horner(c, b):
            continue
        tol = (4.0 * 2.0**-52, 1e-13, 1e-6)[checked % 3]
        assert repr(lp._refine(c, a, b, tol)) == repr(lp._refine([*c, 0.0], a, b, tol))
        checked += 1


@pytest.mark.parametrize("delay", [0, 2])
def test_the_grid_bisections_sign_is_grid_signs_at_one_point(delay: int) -> None:
    # ``_fails_at`` skips ``llewellyn_normalized``'s validation (the gains and plant passed it
    # already): it must decide as ``_grid_signs`` on a one-element array, the delayed
    # two-port's formulas included, near the roots where the sign changes too.
    rng = np.random.default_rng(19)
    crossed = 0
    for _ in range(60):
        p = models.Plant(
            mv=float(rng.uniform(0.1, 1.0)),
            bv=float(rng.uniform(0.02, 0.5)),
            te=float(rng.choice([0.001, 0.005])),
            delay=delay,
        )
        k, b, g = (float(10 ** rng.uniform(*r)) for r in ((0, 3), (-0.3, 2.2), (-7, -1)))
        fails = lp._fails_at(k, b, g, p)
        ws = np.geomspace(0.01, p.nyquist * (1 - 1e-12), 200)
        bad = lp._grid_signs(k, b, g, p, ws).any(axis=0)
        for w, want in zip(ws.tolist(), bad.tolist(), strict=True):
            assert fails(w) is want
            assert fails(w) is bool(lp._grid_signs(k, b, g, p, np.array([w])).any())
        edges = np.flatnonzero(np.diff(bad.astype(int)))  # bisect onto each sign change
        crossed += edges.size > 0
        for i in edges[:2].tolist():
            a_, b_ = float(ws[i]), float(ws[i + 1])
            for _ in range(45):
                m = math.sqrt(a_ * b_)
                want = bool(lp._grid_signs(k, b, g, p, np.array([m])).any())
                assert fails(m) is want
                a_, b_ = (a_, m) if want == bool(bad[i + 1]) else (m, b_)
    assert crossed >= 50  # most gains cross on the band: the bisection's points are tested


def _touching_c1(r: float) -> dict[str, list[float]]:
    """C1 = (u − r)²(u + 2), its minimum within rounding of 0 at r; C2 = C3 = 1 + u³."""
    c = npp.polymul(npp.polymul([-r, 1.0], [-r, 1.0]), [2.0, 1.0]).tolist()
    one = [1.0, 0.0, 0.0, 1.0]
    return {
        "q1": c,
        "q1_abs": [abs(x) for x in c],
        "q2": one,
        "q2_abs": one,
        "r3": one,
        "r3_abs": one,
    }


def test_a_touch_within_rounding_is_undecided_in_the_band_and_above_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    p = models.PAPER_PLANT
    r = 0.01  # u = tan²(ωTe/2) = 0.01 at ω ≈ 39.9 rad/s
    co = _touching_c1(r)
    monkeypatch.setattr(lp, "_coefficients", lambda *a: co)

    def batch(*args: object) -> dict[str, list[object]]:
        n = np.size(args[2])
        return {k: [np.full(n, x) for x in v] for k, v in co.items()}

    monkeypatch.setattr(lp, "llewellyn_coefficients", batch)
    # Inside the band: undecided (the old code took it for a touch and certified the band).
    # Above it: the first failure (w_c) cannot be located, and a dip below a touch reaches
    # below it by ~sqrt(rounding): undecided too. The grid samples and never certifies.
    for w_max in (20.0, 60.0):
        cert = lp.llewellyn_certificate(100.0, 2.0, 1.0, p, w_min=0.01, w_max=w_max)
        assert (cert.certified, cert.method) == (False, "grid")
        many = lp.llewellyn_certificates([100.0], [2.0], [1.0], p, 0.01, w_max)
        assert many.certified.tolist() == [False] and many.exact.tolist() == [False]
    # Lifted clear of 0, it is decided: certified exactly, no failure.
    lifted = {**co, "q1": [co["q1"][0] + 1e-3, *co["q1"][1:]]}
    monkeypatch.setattr(lp, "_coefficients", lambda *a: lifted)
    cert = lp.llewellyn_certificate(100.0, 2.0, 1.0, p, w_min=0.01, w_max=60.0)
    assert (cert.certified, cert.method, cert.w_c) == (True, "exact", None)


def test_a_failure_at_the_band_s_start_stays_exact_beside_an_undecided_tangency() -> None:
    # A reviewer's: C2 touches 0 within rounding at ~98.2 rad/s (undecided), and another
    # condition already fails at w_min, decided: the first failure is w_min, exactly (it went
    # to the grid when only failures above the start re-decided the others).
    p = models.PAPER_PLANT
    k, b, g = 4014.2273632029314, 0.24901234393131086, 0.006032525150700126
    w_star = 98.21088033479504
    for w_max in (w_star * 3, w_star * 0.99, w_star / 2):
        cert = lp.llewellyn_certificate(k, b, g, p, w_min=w_star / 3, w_max=w_max)
        assert (cert.certified, cert.method, cert.w_c) == (False, "exact", w_star / 3)
        many = lp.llewellyn_certificates([k], [b], [g], p, w_star / 3, w_max)
        assert many.exact.tolist() == [True] and many.w_c[0] == cert.w_c
