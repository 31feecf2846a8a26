"""C3 vanishes as ω² near 0: it must keep its digits there (against a 60-digit reference)."""

from __future__ import annotations

from decimal import Decimal, getcontext

import numpy as np
import pytest

from bilatune import models

KFP, BFP, G = 110.49554289429618, 2.010989650089714, 0.39348930476652005


def _series(x: Decimal, start: Decimal, power: int) -> Decimal:
    """cos (power 0) or sin (power 1) by Taylor series, to ~1e-70."""
    total, term, n = start, start, power
    while True:
        n += 2
        term = -term * x * x / (n * (n - 1))
        if abs(term) < Decimal(10) ** -70:
            return total
        total += term


def _exp(x: Decimal) -> Decimal:
    total, term, n = Decimal(1), Decimal(1), 0
    while True:
        n += 1
        term = term * x / n
        if abs(term) < Decimal(10) ** -70:
            return total
        total += term


def _c3_over_gn_exact(w: float) -> float:
    """C3/gn from the definition, 2·Re p11·Re(p22/gn) − |w| − Re w, in 60-digit arithmetic."""
    getcontext().prec = 60
    d = Decimal
    p = models.PAPER_PLANT
    te, bv, mv = d(p.te), d(p.bv), d(p.mv)
    wt = d(w) * te
    z = (_series(wt, d(1), 0), _series(wt, wt, 1))

    def mul(a: tuple[Decimal, Decimal], b: tuple[Decimal, Decimal]) -> tuple[Decimal, Decimal]:
        return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])

    def inv(a: tuple[Decimal, Decimal]) -> tuple[Decimal, Decimal]:
        n = a[0] ** 2 + a[1] ** 2
        return (a[0] / n, -a[1] / n)

    delta = _exp(-bv * te / mv)
    v = mul(((1 - delta) / bv, d(0)), inv((z[0] - delta, z[1])))
    zr = mul((z[0] + 1, z[1]), inv((z[0] - 1, z[1])))
    c = (d(BFP) + d(KFP) * te / 2 * zr[0], d(KFP) * te / 2 * zr[1])
    g = d(G)
    x = mul(c, v)
    q = (1 + g * c[0] + x[0], g * c[1] + x[1])
    iq = inv(q)
    p11 = mul((v[0] + g * x[0], v[1] + g * x[1]), iq)
    p22 = mul((1 + x[0], x[1]), iq)
    xq = mul(x, iq)
    ww = mul((g, d(0)), mul(xq, xq))
    return float(2 * p11[0] * p22[0] - (ww[0] ** 2 + ww[1] ** 2).sqrt() - ww[0])


@pytest.mark.parametrize("w", [1e-8, 1e-6, 1e-4, 1e-2, 1.0, 30.0])
def test_c3_keeps_its_digits_at_low_frequency(w: float) -> None:
    _, _, c3n = models.llewellyn_normalized(KFP, BFP, G, np.array([w]))
    exact = _c3_over_gn_exact(w)
    assert exact > 0
    np.testing.assert_allclose(c3n[0], exact, rtol=1e-10)


def test_first_failure_sees_no_spurious_low_frequency_failure() -> None:
    af, ad = 4166666.666666667, 50000.0
    gn = G * af / ad
    wc = models.first_failure(af, ad, KFP, BFP, gn, w_min=1e-8)
    assert wc is not None and wc > 34.9
