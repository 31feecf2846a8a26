"""An independent 60-digit reference of Llewellyn's conditions (mpmath), for tests and bench.

C1, C2, C3 straight from Eq. 20-23 in complex arithmetic, sharing nothing with the engine's
polynomials; roots by plain bisection, independent of any derivative.
"""

from __future__ import annotations

import mpmath as mp

from bilatune import models


def mp_conditions(
    w: mp.mpf, af: float, ad: float, kfp: float, bfp: float, gn: float, p: models.Plant
) -> tuple[mp.mpf, ...]:
    """C1, C2, C3 at ``w`` (rad/s) from Eq. 20-23 in the working precision."""
    te, bv, mv = mp.mpf(p.te), mp.mpf(p.bv), mp.mpf(p.mv)
    af_, ad_, k, b, g = (mp.mpf(x) for x in (af, ad, kfp, bfp, gn))
    z = mp.expj(w * te)
    d = mp.e ** (-bv * te / mv)
    v = (1 - d) / bv / (z - d)
    c = b + k * te / 2 * (z + 1) / (z - 1)
    den = af_ + ad_ * g * c + af_ * v * c
    p11 = v * (af_ + ad_ * g * c) / den
    p12 = af_ * ad_ * g * c * v / den
    p21 = g * v * c / den
    p22 = af_ * g * (1 + c * v) / den
    prod = p12 * p21
    return mp.re(p11), mp.re(p22), 2 * mp.re(p11) * mp.re(p22) - abs(prod) - mp.re(prod)


def mp_root(
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    gn: float,
    p: models.Plant,
    near: float,
    which: int,
    steps: int = 80,
) -> mp.mpf:
    """The root of condition ``which`` (1..3) bracketed within 1e-6 of ``near``, 60 digits."""
    with mp.workdps(60):
        lo, hi = mp.mpf(near) * (1 - mp.mpf("1e-6")), mp.mpf(near) * (1 + mp.mpf("1e-6"))

        def f(x: mp.mpf) -> mp.mpf:
            return mp_conditions(x, af, ad, kfp, bfp, gn, p)[which - 1]

        assert f(lo) > 0 > f(hi)
        for _ in range(steps):
            mid = (lo + hi) / 2
            if f(mid) > 0:
                lo = mid
            else:
                hi = mid
        return (lo + hi) / 2
