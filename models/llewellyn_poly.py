"""Llewellyn's conditions of the FP coupling as polynomials in u = tan²(ωTe/2): exact certificate.

Derivation
----------
On the unit circle z = (1 + jt)/(1 − jt) with t = tan(ωTe/2), so (z + 1)/(z − 1) = −j/t and,
with h = Kfp·Te/2, β = (1 − δ)/Bv and g = Gn·Ad/Af,

    C(z) = Bfp − j·h/t = nc/t,          nc = Bfp·t − j·h,
    V(z) = β·nv/dv,                     nv = 1 − j·t,   dv = (1 − δ) + j·(1 + δ)·t.

The loop's denominator is D = Af·Q with Q = 1 + g·C + C·V = NQ/(t·dv), NQ = t·dv + g·nc·dv +
β·nc·nv, and with A = V·(1 + g·C), B = 1 + C·V, X = C·V (``models.fp``):

    C1 = Re(A·Q̄)/|Q|²,   C2 = Gn·Re(B·Q̄)/|Q|²,   C3 = 2·Gn·(Re(A·Q̄)·Re(B·Q̄) − g·Re(X·Q̄)²)/|Q|⁴.

Multiplying by the positive |t·dv|² (|t·dv|⁴ for C3) leaves real polynomials in t:

    P1 = Re(β·nv·(t + g·nc)·NQ̄),  P2 = Re((t·dv + β·nc·nv)·NQ̄),  Px = Re(β·nc·nv·NQ̄),
    P3 = P1·P2 − g·Px²,

of degrees 4, 4 and 8 in t. Two facts halve that:

1. Each is even in t (the coupling has real coefficients, so p_ij(e^{−jω}) is the conjugate of
   p_ij(e^{jω}) and every real part is even in ω): polynomials in u = t² of degree 2, 2 and 4.
2. The u⁰ terms of P1·P2 and g·Px² cancel identically: P3 = u·R3(u) with R3 a cubic. This is
   the touching root of C3 at ω = 0 (C3 ~ ω²), taken out exactly instead of numerically.

So C1 = q1(u)/den(u), C2 = Gn·q2(u)/den(u), C3 = 2·Gn·u·r3(u)/den(u)² with den = |NQ|² > 0 and,
writing a0 = 1 − δ (from ``expm1``), a1 = 1 + δ = 2 − a0, r = 1/Bv, b = Bfp, G = g + r,
L = 1 + b·G, K = a0·b·r − a1·(1 + b·g):

    q1 = a0²·g·h²·r·G + a0·r·(a0·((1 + b·g)·L + g·h²·G) − 2g²h²)·u + a0·r·(1 + b·g)·K·u²
    q2 = a0²·h²·r·G + a0·(a0·((1 + b·r)·L + h²·r·G) − 2h·r·(g·h + 2))·u + (a0·b·r − a1)·K·u²
    r3 = a0⁴·h²·r·G²·L + a0²·r·N·u + a0·r·K·M·u² + a0·r·K³·u³
    N  = a0²·L·(L² + 2h²G²) − 2a0·h·(h·G·(3g·L + r) + 2r·L) + 4g²h²·L
    M  = 2a0²L² + a0²h²G² − 2a0·(1 + b·g)·L − 4a0·h·(g·h·G + r) + 4g²h²
    den = u·E² + (a0·h·G + K·u)²,  E = a0·L − a0·h·G + 2g·h

(checked symbolically when derived, and in the tests against an independent evaluation). The
constant terms are positive products: every condition holds as ω → 0, and the first failure is
the first root where a polynomial turns negative.

Numerics
--------
Every coefficient is computed from positive quantities with few subtractions; the same formulas
with every subtraction turned into an addition give ``abs`` coefficients that bound the
magnitude of the terms. A sign is *decided* where |p(u)| > κ·ε·p_abs(u) (κ = 64, ε = 2⁻⁵²):
that covers the rounding of the coefficients and of Horner's rule. On an interval the polynomial
is split at the real roots of p′ (a quadratic, solved stably) into monotone pieces; a sign change
is bracketed there and refined by Newton's method safeguarded by bisection (geometric bisection
across decades) to a few ulps. Where a sign is within the rounding bound of 0 (a local minimum
that touches 0 or dips below it between two close roots, a root within rounding of the band's
ends) or the coefficients are not finite, the polynomial path cannot decide and the caller
falls back to a dense grid (``method == "grid"``): it samples the first failure and never
certifies. (C3's touching root at ω = 0 is factored out exactly and decides nothing.)

The variable u is the natural scale: it is ~(ωTe/2)² on the band and →∞ at Nyquist; the
monotone-piece method works on Horner values and needs no balancing of the coefficients
(an eigenvalue method would).

Limits, as measured (against an independent 40-60-digit root of the complex formulas): the
first failure agrees to ≤ 1e-13 relative for Te 1e-5…3e-2 s, Kfp 1e-3…1e7 N/m, Bfp 1e-4…1e4
N·s/m, g 1e-9…1e6 m/(N·s) and bands from 1e-4 rad/s to Nyquist (450 random cases; the
paper's three to 1e-16), and to ≤ 1e-14 on 80 cases far wider still (Te 1e-7…1e-1 s,
Kfp 1e-6…1e10, g 1e-14…1e10, bands from 1e-8 rad/s), where every sign of 4,000 more was
decided. What the polynomials cannot decide is a sign within rounding of 0 at a band's end
(a root exactly at w_min or w_max) and non-finite coefficients (overflow, g ≳ 1e100): there
the dense grid samples the first failure and the gains are not certified. The band's ends are
checked in u from outward-rounded enclosures of tan²(ωTe/2) (``u_enclosure``): near Nyquist
the float u of w_max is off by more than a decided sign's bound, and a root in that sliver is
undecided, not certified.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import itertools
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._doc import fill
from ._validate import ValidationError, as_frequencies, check_positive, check_positives
from .plant import Plant, resolve_plant

__all__ = [
    "DECIDE_KAPPA",
    "W_MIN",
    "LlewellynCertificate",
    "LlewellynCertificates",
    "LlewellynPolynomials",
    "a0_enclosure",
    "llewellyn_certificate",
    "llewellyn_certificate_minima",
    "llewellyn_certificates",
    "llewellyn_coefficients",
    "llewellyn_minima",
    "llewellyn_minima_batch",
    "llewellyn_polynomials",
    "llewellyn_polynomials_normalized",
    "polynomial_first_crossing",
    "polynomial_min_ratio",
    "polynomial_min_ratio_batch",
    "u_enclosure",
]

FloatArray = NDArray[np.float64]

#: A sign is decided where |p(u)| exceeds DECIDE_KAPPA·ε·p_abs(u) (ε = 2⁻⁵²): the coefficients
#: take ≤ 30 roundings each and Horner's rule 2·degree more.
DECIDE_KAPPA = 64.0
_EPS = 2.0**-52
#: Newton/bisection iterations of a root refinement (geometric bisection halves a decade's
#: exponent each step; Newton then converges quadratically): never reached in practice.
_MAX_IT = 200
#: Lowest frequency of a band when none is given (rad/s).
W_MIN = 1e-3
#: Points per decade of the grid fallback (the first failure found is then refined by bisection).
GRID_PER_DECADE = 2000

# Crossing status of a polynomial on an interval.
_NONE, _CROSS, _UNDECIDED = 0, 1, 2


# -- the coefficients (one definition, for floats, numpy arrays and CasADi expressions) -----
def llewellyn_coefficients(a0: Any, r: Any, b: Any, h: Any, g: Any) -> dict[str, list[Any]]:
    """Coefficients of q1, q2, r3 and den in u (ascending), and their ``abs`` twins.

    Written with + − × only, so it accepts floats, numpy arrays and symbolic (CasADi)
    expressions alike: the solver differentiates the very formulas the certificate evaluates.

    Parameters
    ----------
    a0 : float or array
        1 − δ = −expm1(−Bv·Te/Mv) (dimensionless).
    r : float or array
        1/Bv (m/(N·s)).
    b : float or array
        Bfp (N·s/m).
    h : float or array
        Kfp·Te/2 (N·s/m).
    g : float or array
        Gn·Ad/Af (m/(N·s)).

    Returns
    -------
    dict
        ``q1``, ``q2`` (3 coefficients), ``r3`` (4), ``den`` (3), and ``q1_abs``, ``q2_abs``,
        ``r3_abs``: the same formulas with every subtraction an addition (magnitudes of terms).
    """
    a1 = 2.0 - a0
    G = g + r
    L = 1.0 + b * G
    bg1 = 1.0 + b * g
    hh = h * h
    gh = g * h
    a0a0 = a0 * a0
    ar = a0 * r
    abr = a0 * b * r
    a1bg = a1 * bg1
    K = abr - a1bg
    Ka = abr + a1bg
    hG = h * G
    gghh4 = 4.0 * gh * gh
    # q1
    q1_1p = a0 * (bg1 * L + g * hh * G)
    q1_1m = 2.0 * gh * gh
    q1 = [a0a0 * g * hh * r * G, ar * (q1_1p - q1_1m), ar * bg1 * K]
    q1a = [q1[0], ar * (q1_1p + q1_1m), ar * bg1 * Ka]
    # q2
    q2_1p = a0 * ((1.0 + b * r) * L + hh * r * G)
    q2_1m = 2.0 * h * r * (gh + 2.0)
    q2 = [a0a0 * hh * r * G, a0 * (q2_1p - q2_1m), (abr - a1) * K]
    q2a = [q2[0], a0 * (q2_1p + q2_1m), (abr + a1) * Ka]
    # r3
    n_p = a0a0 * L * (L * L + 2.0 * hh * G * G) + gghh4 * L
    n_m = 2.0 * a0 * h * (hG * (3.0 * g * L + r) + 2.0 * r * L)
    m_p = 2.0 * a0a0 * L * L + a0a0 * hG * hG + gghh4
    m_m = 2.0 * a0 * bg1 * L + 4.0 * a0 * h * (gh * G + r)
    r0 = a0a0 * a0a0 * hh * r * G * G * L
    r3 = [r0, a0a0 * r * (n_p - n_m), ar * K * (m_p - m_m), ar * K * K * K]
    r3a = [r0, a0a0 * r * (n_p + n_m), ar * Ka * (m_p + m_m), ar * Ka * Ka * Ka]
    # den = |NQ|² = u·E² + (a0·h·G + K·u)²
    e = a0 * L - a0 * hG + 2.0 * gh
    ahg = a0 * hG
    den = [ahg * ahg, e * e + 2.0 * ahg * K, K * K]
    return {"q1": q1, "q2": q2, "r3": r3, "den": den, "q1_abs": q1a, "q2_abs": q2a, "r3_abs": r3a}


def _a0(plant: Plant) -> float:
    """1 − δ = −expm1(−Bv·Te/Mv), without the cancellation of 1 − exp(...)."""
    return -math.expm1(-plant.bv * plant.te / plant.mv)


def _deriv(c: list[Any]) -> list[Any]:
    return [c[k] * float(k) for k in range(1, len(c))]


def _u_of_w(w: float, te: float) -> float:
    """u = tan²(ωTe/2) (dimensionless); ∞ at and above Nyquist."""
    x = 0.5 * w * te
    if x >= 0.5 * math.pi * (1.0 - 1e-13):  # Nyquist, up to the rounding of π/Te·Te/2
        return math.inf
    t = math.tan(x)
    return t * t


def _w_of_u(u: float, te: float) -> float:
    """ω = 2·atan(√u)/Te (rad/s), the inverse of ``_u_of_w``."""
    return 2.0 * math.atan(math.sqrt(u)) / te


# -- the root machinery, shared by a single case (floats) and a batch (arrays) ---------------
# A single tuning works on floats (numpy's per-call overhead would dominate it), a batch on
# arrays, one element per case; where the two run one function (Horner's rule, the canonical
# step), it performs the same operations in the same order, so a case gets the same bits either
# way. What differs is behind ``ops``: a select that is ``a if c else b`` or ``numpy.where``, a
# division that does not raise. Coefficients are sequences of columns (``_cols``): floats, or
# one array per coefficient.
class _Ops(NamedTuple):
    """The operations that differ between floats and arrays."""

    where: Callable[[Any, Any, Any], Any]
    div: Callable[[Any, Any], Any]
    rint: Callable[[Any], Any]
    isfinite: Callable[[Any], Any]
    frexp: Callable[[Any], tuple[Any, Any]]
    ldexp: Callable[[Any, Any], Any]
    quiet: Callable[[], contextlib.AbstractContextManager[Any]]


def _pick(cond: Any, a: Any, b: Any) -> Any:
    return a if cond else b


def _div(a: float, b: float) -> float:
    """a/b with IEEE results (±inf, nan) where Python would raise."""
    if b != 0.0:
        return a / b
    if a == 0.0 or a != a:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


_NO_CONTEXT = contextlib.nullcontext()
_FLOATS = _Ops(
    _pick, _div, lambda v: float(round(v)), math.isfinite, math.frexp, math.ldexp,
    lambda: _NO_CONTEXT,
)  # fmt: skip
_ARRAYS = _Ops(
    np.where, np.divide, np.rint, np.isfinite, np.frexp, np.ldexp,
    lambda: np.errstate(all="ignore"),
)  # fmt: skip


def _cols(c: FloatArray) -> list[FloatArray]:
    """The columns of (n, degree + 1) coefficients: one array per coefficient."""
    return [c[:, j] for j in range(c.shape[1])]


# Horner's rule is written out for the degrees the conditions have (2 to 4): the same
# operations in the same order as the loop (``0.0·x`` included, so ±0, ∞ and NaN propagate
# alike), without its slice and iteration; it runs ~100 times per tuning.
def _horner(c: Any, u: Any) -> Any:
    """p(u), coefficients ascending (floats or columns)."""
    n = len(c)
    if n == 3:
        return (c[2] * u + c[1]) * u + c[0]
    if n == 4:
        return ((c[3] * u + c[2]) * u + c[1]) * u + c[0]
    if n == 5:
        return (((c[4] * u + c[3]) * u + c[2]) * u + c[1]) * u + c[0]
    acc = c[-1]
    for ck in c[-2::-1]:
        acc = acc * u + ck
    return acc


def _horner2(c: Any, x: Any) -> tuple[Any, Any]:
    """p(x) and p′(x) in one pass."""
    n = len(c)
    if n == 3:
        p = c[2] * x + c[1]
        dp = (0.0 * x + c[2]) * x + p
        return p * x + c[0], dp
    if n == 4:
        p1 = c[3] * x + c[2]
        p2 = p1 * x + c[1]
        dp = ((0.0 * x + c[3]) * x + p1) * x + p2
        return p2 * x + c[0], dp
    if n == 5:
        p1 = c[4] * x + c[3]
        p2 = p1 * x + c[2]
        p3 = p2 * x + c[1]
        dp = (((0.0 * x + c[4]) * x + p1) * x + p2) * x + p3
        return p3 * x + c[0], dp
    p = c[-1]
    dp = 0.0
    for ck in c[-2::-1]:
        dp = dp * x + p
        p = p * x + ck
    return p, dp


def _critical_points(c: list[float]) -> list[float]:
    """Real roots of p′ for a polynomial of degree ≤ 3 (ascending coefficients), sorted."""
    if len(c) == 3:
        return [-c[1] / (2.0 * c[2])] if c[2] != 0.0 else []
    if len(c) != 4:
        return []
    qa, qb, qc = 3.0 * c[3], 2.0 * c[2], c[1]
    if qa == 0.0:
        return [-qc / qb] if qb != 0.0 else []
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return []
    q = -0.5 * (qb + math.copysign(math.sqrt(disc), qb))
    if q == 0.0:
        return [0.0]
    x1, x2 = q / qa, qc / q
    return [x1, x2] if x1 <= x2 else [x2, x1]


def _mid(a: float, b: float) -> float:
    """Bisection point: geometric across decades (roots span ten of them), else arithmetic."""
    if a > 0.0 and b > 4.0 * a:
        return math.sqrt(a) * math.sqrt(b)
    return 0.5 * (a + b)


def _refine(c: list[float], a: float, b: float, tol: float = 4.0 * _EPS) -> float:
    """The root of p in (a, b), p(a) > 0 > p(b), p monotone there.

    Newton's method safeguarded by bisection (``rtsafe``): a Newton step is taken when it stays
    in the bracket and at least halves the previous step, else the bracket is bisected
    (geometrically across decades). Within a decade Newton starts from the end where
    p·p″ > 0 (Fourier's condition: it then approaches the root from one side). Stops when a
    step is below ``tol`` relative (4 ulps by default).
    """
    if b <= 10.0 * a:
        d2 = 0.0
        for k in range(len(c) - 1, 1, -1):
            d2 = d2 * a + k * (k - 1) * c[k]
        x = a if d2 > 0.0 else b
    else:
        x = _mid(a, b)
    dx_old = dx = b - a
    # The loop runs ~10 times per root and ~50 times per tuning: ``_horner2`` and ``_mid``
    # are written out in it for a quadratic (the same operations).
    quad = len(c) == 3
    c0, c1, c2 = c if quad else (0.0, 0.0, 0.0)
    f, fp = _horner2(c, x)
    for _ in range(_MAX_IT):
        if f > 0.0:
            a = x
        elif f < 0.0:
            b = x
        else:
            return x
        if ((x - b) * fp - f) * ((x - a) * fp - f) > 0.0 or abs(2.0 * f) > abs(dx_old * fp):
            xn = math.sqrt(a) * math.sqrt(b) if a > 0.0 and b > 4.0 * a else 0.5 * (a + b)
            dx_old, dx = dx, xn - x
        else:
            dx_old, dx = dx, -f / fp
            xn = x + dx
        if abs(dx) <= tol * abs(xn) or not a < xn < b:
            return xn if a < xn < b else x
        x = xn
        if quad:
            p = c2 * x + c1
            fp = (0.0 * x + c2) * x + p
            f = p * x + c0
        else:
            f, fp = _horner2(c, x)
    return x  # pragma: no cover - the bracket shrinks to an ulp long before


#: Bits kept when a root is made canonical (then one Newton step restores full precision).
_ROOT_BITS = 36


def _polish(c: Any, x: Any, ops: _Ops = _FLOATS) -> Any:
    """The canonical value of a simple root near x: rounded to 36 bits, then one Newton step.

    Two computations of the same root (a single case's, a batch's) then give the same bits
    whatever their iterations; the step restores the precision the rounding took.
    """
    scale = float(2**_ROOT_BITS)
    if ops is _FLOATS:  # one case: the same operations without the ops' indirection
        mant, e = math.frexp(x)
        xc = math.ldexp(float(round(mant * scale)) / scale, e)
        f, fp = _horner2(c, xc)
        q = _div(f, fp)
        xn = xc - q
        return xn if fp != 0.0 and math.isfinite(q) and abs(xn - x) <= 1e-9 * abs(x) else x
    mant, e = ops.frexp(x)
    xc = ops.ldexp(ops.rint(mant * scale) / scale, e)
    f, fp = _horner2(c, xc)
    with ops.quiet():
        q = ops.div(f, fp)
        xn = xc - q
        ok = (fp != 0.0) & ops.isfinite(q) & (abs(xn - x) <= 1e-9 * abs(x))
    return ops.where(ok, xn, x)


# -- one polynomial on an interval ------------------------------------------------------------
def _cls_at(c: list[float], c_abs: list[float], x: float, tol: float) -> int:
    """The decided sign of p(x) (0: within the rounding bound tol·p_abs(x))."""
    v, bound = _horner(c, x), tol * _horner(c_abs, x)
    if v > bound:
        return 1
    if v < -bound:
        return -1
    return 0


def _cauchy(c: list[float]) -> float:
    """Bound above every root's modulus, 1 + max |c_k/c_n| (inf if the lead is 0)."""
    lead = abs(c[-1])
    if lead == 0.0:
        return math.inf
    return 1.0 + max(abs(ck) / lead for ck in c[:-1])


def polynomial_first_crossing(
    c: list[float], c_abs: list[float], lo: float, hi: float, at: float | None = None
) -> tuple[int, float]:
    """Where a polynomial first turns negative on [lo, hi] (``hi`` may be ∞).

    Parameters
    ----------
    c, c_abs : list of float
        Coefficients (ascending, degree ≤ 3) and the magnitudes of their terms.
    lo, hi : float
        The interval, 0 ≤ lo < hi ≤ ∞.
    at : float, optional
        An extra breakpoint (the band's top): a root just above it is then bracketed tightly.

    Returns
    -------
    status, u : int, float
        (0, nan): p > 0 on [lo, hi], decided at every point checked; (1, u): p > 0 just below
        u and < 0 just above (``lo`` if already negative there); (2, nan): a sign the rounding
        bound cannot decide (the caller falls back to a grid).
    """
    if not all(map(math.isfinite, c)) or not all(map(math.isfinite, c_abs)):
        return _UNDECIDED, math.nan
    tol = DECIDE_KAPPA * _EPS
    pts = [lo] + [x for x in _critical_points(c) if lo < x < hi]
    if at is not None and lo < at < hi:
        pts = sorted([*pts, at])
    prev_u = lo
    prev_cls = _cls_at(c, c_abs, lo, tol)
    if prev_cls < 0:
        return _CROSS, lo
    if prev_cls == 0:
        return _UNDECIDED, math.nan
    for x in pts[1:]:
        k = _cls_at(c, c_abs, x, tol)
        if k < 0:
            return _CROSS, _polish(c, _refine(c, prev_u, x))
        if k == 0:
            # Within rounding of 0 at a critical point or at the band's top: undecided. A
            # local minimum there may touch 0 (p ≥ 0 holds) or dip just below it (two close
            # roots: p < 0 between them); at the top a root may lie just below (a failure
            # inside the band) or just above.
            return _UNDECIDED, math.nan
        prev_u = x
    if math.isinf(hi):
        lead = c[-1]
        if lead > tol * c_abs[-1]:
            return _NONE, math.nan
        if lead < -tol * c_abs[-1]:
            top = max(_cauchy(c), 2.0 * prev_u)
            if _horner(c, top) >= 0.0:  # pragma: no cover - the Cauchy bound is above every root
                return _UNDECIDED, math.nan
            return _CROSS, _polish(c, _refine(c, prev_u, top))
        return _UNDECIDED, math.nan
    k = _cls_at(c, c_abs, hi, tol)
    if k > 0:
        return _NONE, math.nan
    if k < 0:
        return _CROSS, _polish(c, _refine(c, prev_u, hi))
    return _UNDECIDED, math.nan


def polynomial_min_ratio(
    c: list[float], c_abs: list[float], lo: float, hi: float
) -> tuple[float, float]:
    """The smallest p(u)/p_abs(u) over the ends of [lo, hi] and the critical points of p inside.

    p is negative somewhere on [lo, hi] iff it is at one of those points, so the sign of the
    result is the sign of min p; its size is relative to the magnitude of p's terms there.

    Returns
    -------
    ratio, u : float, float
        The smallest ratio and where (``lo``, ``hi`` or an interior critical point).
    """
    best, where = math.inf, lo
    pts = [lo]
    for x in _critical_points(c):
        if lo < x < hi:
            pts.append(x)
    pts.append(hi)
    for x in pts:
        den = _horner(c_abs, x)
        r = _horner(c, x) / den if den > 0.0 else 0.0
        if r < best:
            best, where = r, x
    return best, where


def polynomial_min_ratio_batch(
    c: FloatArray, c_abs: FloatArray, lo: float, hi: float
) -> tuple[FloatArray, FloatArray]:
    """``polynomial_min_ratio`` of each row of (n, degree + 1) coefficient arrays."""
    n = c.shape[0]
    crit = _crit_b(c)
    best = np.full(n, np.inf)
    where = np.full(n, lo)
    cands = [np.full(n, lo), crit[:, 0], crit[:, 1], np.full(n, hi)]
    with np.errstate(all="ignore"):
        for j, x in enumerate(cands):
            ok = np.isfinite(x) & (x > lo) & (x < hi) if 0 < j < 3 else np.ones(n, dtype=bool)
            xx = np.where(ok, x, lo)
            den = _horner_b(c_abs, xx)
            r = np.where(den > 0.0, _horner_b(c, xx) / den, 0.0)
            r = np.where(ok, r, np.inf)
            upd = r < best
            best = np.where(upd, r, best)
            where = np.where(upd, xx, where)
    return best, where


# -- polynomials of given gains -----------------------------------------------------------------
@dataclass(frozen=True)
class LlewellynPolynomials:
    """The signs of C1, C2, C3 as polynomials in u = tan²(ωTe/2), and their denominator.

    C1 = c1(u)/den(u), C2 = gn·c2(u)/den(u), C3 = 2·gn·u·c3(u)/den(u)², den > 0. In t, c1
    and c2 are the degree-4 polynomials P1, P2 and u·c3 the degree-8 P3 of the derivation.

    Attributes
    ----------
    c1, c2 : numpy.ndarray
        3 coefficients each, ascending in u (m/(N·s) up to the positive factor).
    c3 : numpy.ndarray
        4 coefficients, ascending in u.
    den : numpy.ndarray
        3 coefficients of |NQ|², ascending in u.
    c1_abs, c2_abs, c3_abs : numpy.ndarray
        Magnitudes of the terms of each coefficient (for the rounding bound).
    gn : float
        Gn (m/(N·s)); 1 for the normalized form (then C2 and C3 are C2/gn and C3/gn).
    te : float
        Sampling period (s): u = tan²(ω·te/2).
    """

    c1: FloatArray
    c2: FloatArray
    c3: FloatArray
    den: FloatArray
    c1_abs: FloatArray
    c2_abs: FloatArray
    c3_abs: FloatArray
    gn: float
    te: float

    def u(self, w: ArrayLike) -> FloatArray:
        """u = tan²(ωTe/2) at angular frequencies ``w`` (rad/s)."""
        t = np.tan(0.5 * self.te * as_frequencies(w))
        return np.asarray(t * t, dtype=np.float64)

    def values(self, w: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """C1, C2, C3 at ``w`` (rad/s) from the polynomials (units as ``models.llewellyn``)."""
        u = self.u(w)
        pv = np.polynomial.polynomial.polyval
        den = pv(u, self.den)
        c1 = pv(u, self.c1) / den
        c2 = self.gn * pv(u, self.c2) / den
        c3 = 2.0 * self.gn * u * pv(u, self.c3) / (den * den)
        return c1, c2, c3


def _coefficients(kfp: float, bfp: float, g: float, p: Plant) -> dict[str, list[float]]:
    return llewellyn_coefficients(_a0(p), 1.0 / p.bv, bfp, 0.5 * kfp * p.te, g)


def llewellyn_polynomials_normalized(
    kfp: float, bfp: float, g: float, plant: Plant | None = None
) -> LlewellynPolynomials:
    """``llewellyn_polynomials`` with the normalized gain g = Gn·Ad/Af (m/(N·s)); gn = 1."""
    p = resolve_plant(plant)
    k, b, gg = check_positives(kfp=kfp, bfp=bfp, g=g)
    co = _coefficients(k, b, gg, p)
    arr = {name: np.asarray(v, dtype=np.float64) for name, v in co.items()}
    return LlewellynPolynomials(
        c1=arr["q1"],
        c2=arr["q2"],
        c3=arr["r3"],
        den=arr["den"],
        c1_abs=arr["q1_abs"],
        c2_abs=arr["q2_abs"],
        c3_abs=arr["r3_abs"],
        gn=1.0,
        te=p.te,
    )


@fill()
def llewellyn_polynomials(
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    gn: float,
    plant: Plant | None = None,
) -> LlewellynPolynomials:
    """Llewellyn's conditions of FP gains as real polynomials in u = tan²(ωTe/2).

    %(Parameters: scaling, gains, plant)s

    Returns
    -------
    LlewellynPolynomials
        c1, c2 (degree 2 in u, 4 in t), c3 (degree 3 in u: C3 ∝ u·c3, degree 8 in t) and den.

    Raises
    ------
    ValueError
        On a non-positive or non-finite input; names the field.
    """
    a, d, g = check_positives(af=af, ad=ad, gn=gn)
    return dataclasses.replace(llewellyn_polynomials_normalized(kfp, bfp, g * d / a, plant), gn=g)


# -- the certificate ----------------------------------------------------------------------------
@dataclass(frozen=True)
class LlewellynCertificate:
    """Llewellyn's conditions of given gains on a band, proven (or refuted) exactly.

    Attributes
    ----------
    certified : bool
        C1, C2, C3 ≥ 0 at every frequency of [w_min, w_max] (not sampled: proven). False
        whenever the method is "grid": samples prove nothing.
    w_c : float or None
        The first frequency in [w_min, w_limit] where a condition turns negative (rad/s);
        ``w_min`` if one already fails there; None if none does.
    condition : int or None
        Which condition fails first (1, 2 or 3).
    method : str
        "exact" (polynomial roots) or "grid" (the polynomials could not decide: a dense grid,
        ``GRID_PER_DECADE`` points per decade, then bisection to a relative 1e-12, gives
        ``w_c``; never certified).
    """

    certified: bool
    w_c: float | None
    condition: int | None
    method: str


def _check_band(p: Plant, w_min: float, w_max: float, w_limit: float | None) -> tuple[float, ...]:
    lo = check_positive("w_min", w_min)
    hi = check_positive("w_max", w_max)
    if lo >= hi:
        raise ValueError(f"w_min: must be < w_max ({hi!r} rad/s), got {lo!r}")
    lim = p.nyquist if w_limit is None else check_positive("w_limit", w_limit)
    if lim < hi:
        raise ValueError(f"w_limit: must be >= w_max ({hi!r} rad/s), got {lim!r}")
    return lo, hi, lim


def _band(
    p: Plant, w_min: float, w_max: float | None, w_limit: float | None
) -> tuple[float, float, float, float, float, float]:
    """The checked band (lo, hi, lim; rad/s; None: π/Te) and the three in u."""
    lo, hi, lim = _check_band(p, w_min, p.nyquist if w_max is None else w_max, w_limit)
    return lo, hi, lim, _u_of_w(lo, p.te), _u_of_w(hi, p.te), _u_of_w(lim, p.te)


#: Bits of the enclosure's arithmetic, and the relative widening (2^-_U_SLACK) of its tan²:
#: mpmath rounds each operation to within an ulp at _U_BITS, so 2^-100 leaves 60 bits spare.
_U_BITS = 160
_U_SLACK = 100


def _rational(x: Any) -> Fraction:
    """An mpf (mpmath's libmp) as the exact rational it is."""
    from mpmath import libmp  # here: the fast paths never import mpmath

    man, exp = libmp.to_man_exp(x, signed=True)
    return Fraction(int(man)) * Fraction(2) ** int(exp)


@functools.lru_cache(maxsize=256)
def a0_enclosure(bv: float, te: float, mv: float) -> tuple[Fraction, Fraction]:
    """Rationals (lo, hi) around the real a0 = 1 − exp(−Bv·Te/Mv) of the floats given.

    Parameters
    ----------
    bv : float
        Viscous damping of the master (N·s/m), > 0.
    te : float
        Sampling period (s), > 0.
    mv : float
        Mass of the master (kg), > 0.

    Returns
    -------
    (Fraction, Fraction)
        lo ≤ a0 ≤ hi (dimensionless): mpmath's libmp at 160 bits beyond the cancellation of
        1 − exp(−x), widened by 2^-100 relative. No process-wide state (flint's precision)
        is read or set, so threads need no lock.

    Raises
    ------
    ValidationError
        (a ValueError) ``bv``, ``te`` or ``mv`` not a finite number > 0.
    """
    bv, te, mv = check_positive("bv", bv), check_positive("te", te), check_positive("mv", mv)
    from mpmath import libmp  # here: the fast paths never import mpmath

    x = libmp.mpf_div(
        libmp.mpf_mul(libmp.from_float(bv), libmp.from_float(te)),
        libmp.from_float(mv),
        _U_BITS,
        libmp.round_nearest,
    )
    # 1 − e^−x loses the bits of x's magnitude below 1: take as many more.
    wp = _U_BITS + max(0, -(x[2] + x[3]))
    a0 = libmp.mpf_sub(libmp.fone, libmp.mpf_exp(libmp.mpf_neg(x), wp), wp)
    mid = _rational(a0)
    slack = abs(mid) / 2**_U_SLACK
    return mid - slack, mid + slack


#: Where w·Te/2 ≤ this, tan's condition number 2x/sin 2x is ≤ 2.2: the float u is trusted to
#: U_FAST_SLACK relative (libm's tan is within an ulp; a few roundings more), no mpmath.
U_FAST_X = 1.0
#: The float u's relative widening on that fast path: 2^-40, thousands of ulps.
U_FAST_SLACK = 2.0**-40
#: Below this u the fast path's relative widening would be lost in gradual underflow.
_U_FAST_MIN = 2.0**-900


def _float_out(x: Any, up: bool) -> float:
    """The least float ≥ the mpf ``x`` (``up``; ∞ beyond the largest float), or the largest
    float ≤ it. ``to_float``'s rounding is not directed through gradual underflow: the float
    is checked back exactly and stepped outward."""
    from mpmath import libmp  # here: the fast paths never import mpmath

    f: float = libmp.to_float(x, rnd=libmp.round_ceiling if up else libmp.round_floor)
    away, wrong = (math.inf, -1) if up else (-math.inf, 1)
    while math.isfinite(f) and libmp.mpf_cmp(libmp.from_float(f), x) == wrong:
        f = math.nextafter(f, away)
    return sys.float_info.max if not up and f == math.inf else f


@functools.lru_cache(maxsize=1024)
def u_enclosure(w: float, te: float) -> tuple[float, float]:
    """Floats (u_dn, u_up) around the real u = tan²(w·Te/2) of the floats ``w`` and ``te``.

    ``_u_of_w`` rounds w·Te, then tan, then the square, and tan's condition number
    2x/sin 2x grows like 1/cos x near Nyquist: at 624 rad/s (Te = 5 ms) its u is off by
    ~4e-15 relative, at 627.5 rad/s by ~1e-13, more than a decided sign's bound there. A root
    in that sliver would lie inside the band the request names while the float band's check
    passes; the certificate therefore checks the band [u_dn(w_min), u_up(w_max)]. Where
    w·Te/2 ≤ ``U_FAST_X`` the float u widened by ``U_FAST_SLACK`` is the enclosure (libm's
    tan trusted to within 2^-40 there); elsewhere mpmath's libmp computes tan at 160 bits,
    widened by 2^-100 and rounded outward, checked back exactly.

    Parameters
    ----------
    w : float
        Angular frequency (rad/s), > 0.
    te : float
        Sampling period (s), > 0.

    Returns
    -------
    (float, float)
        u_dn ≤ tan²(w·Te/2) ≤ u_up (dimensionless); u_up = ∞ where ``_u_of_w`` is ∞ (at
        Nyquist, within the rounding of π/Te·Te/2), and u_dn = ∞ too at or beyond π/Te.

    Raises
    ------
    ValidationError
        (a ValueError) ``w`` or ``te`` not a finite number > 0.
    """
    w, te = check_positive("w", w), check_positive("te", te)
    uf = _u_of_w(w, te)
    if 0.5 * w * te <= U_FAST_X and uf >= _U_FAST_MIN:
        return uf * (1.0 - U_FAST_SLACK), uf * (1.0 + U_FAST_SLACK)
    from mpmath import libmp  # here: the fast path never imports mpmath

    x = libmp.mpf_shift(libmp.mpf_mul(libmp.from_float(w), libmp.from_float(te)), -1)  # exact
    if libmp.mpf_cmp(x, libmp.mpf_shift(libmp.mpf_pi(_U_BITS, libmp.round_ceiling), -1)) >= 0:
        return math.inf, math.inf  # at or past π/2: the pole
    t = libmp.mpf_tan(x, _U_BITS, libmp.round_nearest)
    if libmp.mpf_sign(t) <= 0:  # within 2^-160 of π/2, on its far side
        return math.inf, math.inf
    u = libmp.mpf_mul(t, t, _U_BITS, libmp.round_nearest)
    slack = libmp.mpf_shift(u, -_U_SLACK)
    dn = _float_out(libmp.mpf_sub(u, slack, _U_BITS, libmp.round_floor), up=False)
    up = (
        math.inf
        if math.isinf(uf)
        else _float_out(libmp.mpf_add(u, slack, _U_BITS, libmp.round_ceiling), up=True)
    )
    return dn, up


def _minima_band(p: Plant, w_min: float, w_max: float | None) -> tuple[float, float]:
    """u at the ends of the minima's band (w_max None: just below π/Te, C(z)'s pole)."""
    top = p.nyquist * (1.0 - 1e-9) if w_max is None else w_max
    lo, hi, _ = _check_band(p, w_min, top, None)
    return _u_of_w(lo, p.te), _u_of_w(hi, p.te)


def _enclosed(p: Plant, lo: float, hi: float, u_lo: float, u_hi: float) -> tuple[float, float]:
    """The u-band the certificate checks: [u_lo, u_hi] widened to ``u_enclosure``'s ends."""
    return min(u_lo, u_enclosure(lo, p.te)[0]), max(u_hi, u_enclosure(hi, p.te)[1])


def _certify_exact(
    co: dict[str, list[float]],
    te: float,
    lo: float,
    u_lo: float,
    u_hi: float,
    u_lim: float,
    wide: tuple[float, float],
) -> tuple[bool, float | None, int | None] | None:
    """(certified, w_c, condition) from the roots, or None where they cannot decide.

    ``wide`` = (start, top) holds the real band (``_enclosed``): a condition is checked from
    start, and a root between u_hi and top, inside the band or not, leaves it undecided.
    """
    tol = DECIDE_KAPPA * _EPS
    start, top = wide
    u_lim = max(u_lim, top)  # a root in the top's sliver is looked for even at w_limit = w_max
    first = math.inf
    which: int | None = None
    certified = True
    found = {
        name: polynomial_first_crossing(co[name], co[name_abs], start, u_lim, u_hi)
        for name, name_abs in _NAMES_ABS
    }
    # A sign undecided beyond the others' first failure does not matter (near Nyquist, say,
    # with a leading coefficient within rounding of 0, or a tangency above a failure in the
    # band): decide it up to that failure only.
    stop = min((u for status, u in found.values() if status == _CROSS), default=math.inf)
    for name, (status, _) in found.items():
        if status == _UNDECIDED and stop <= start:
            # another fails at the band's start, decided: nothing fails before it
            found[name] = (_NONE, math.nan)
        elif status == _UNDECIDED and stop < u_lim:
            found[name] = polynomial_first_crossing(co[name], co[name + "_abs"], start, stop, u_hi)
    for i, (name, name_abs) in enumerate(_NAMES_ABS, 1):
        c, ca = co[name], co[name_abs]
        status, u = found[name]
        if status == _UNDECIDED:
            # Above the band too: the first failure (the certificate's w_c) is not located,
            # and a dip near a touch may reach below the band's top.
            return None
        if status == _NONE:
            continue
        if u < first:
            first, which = u, i
        if u <= u_hi:
            certified = False
        elif u <= top:
            return None  # the root is within the rounding of u at the band's top
        elif not math.isinf(u_hi) and _cls_at(c, ca, top, tol) <= 0:
            # The root is within rounding of the band's top (at u_hi itself the crossing's
            # search decided the sign already: ``polynomial_first_crossing``'s ``at``).
            return None
    if which is None:
        return certified, None, None
    return certified, (lo if first <= u_lo else _w_of_u(first, te)), which


@fill()
def llewellyn_certificate(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant | None = None,
    w_min: float = W_MIN,
    w_max: float | None = None,
    w_limit: float | None = None,
) -> LlewellynCertificate:
    """Prove Llewellyn's conditions on [w_min, w_max] and find the first failure up to w_limit.

    %(Parameters: normalized, plant)s
    w_min : float
        Lowest frequency of the band, > 0 (rad/s).
    w_max : float, optional
        Highest frequency of the band (rad/s); None means the Nyquist frequency π/Te.
    w_limit : float, optional
        Where the search for the first failure stops (rad/s), ≥ w_max; None means π/Te.

    Returns
    -------
    LlewellynCertificate

    Raises
    ------
    ValueError
        On a non-positive or non-finite input, ``w_min >= w_max`` or ``w_limit < w_max``.
    """
    return _certificate(kfp, bfp, g, plant, w_min, w_max, w_limit, minima=False)[0]


# Not factored: the certificates' public signature (gains, plant, band), spelled out in each.
def llewellyn_certificate_minima(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant | None = None,
    w_min: float = W_MIN,
    w_max: float | None = None,
) -> tuple[LlewellynCertificate, tuple[float, float, float] | None]:
    """``llewellyn_certificate`` (w_limit None) and, where it certifies, ``llewellyn_minima``.

    The same two results as the two calls, from one validation and one set of coefficients
    (both functions evaluate the same polynomials of the same gains).

    Parameters
    ----------
    kfp, bfp, g, plant, w_min, w_max
        As for ``llewellyn_certificate``.

    Returns
    -------
    certificate : LlewellynCertificate
    minima : (float, float, float) or None
        C1 (m/(N·s)), C2/gn (dimensionless) and C3/gn (m/(N·s)) minima on the band; None
        where the gains are not certified.
    """
    return _certificate(kfp, bfp, g, plant, w_min, w_max, None, minima=True)


def _certificate(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant | None,
    w_min: float,
    w_max: float | None,
    w_limit: float | None,
    minima: bool,
) -> tuple[LlewellynCertificate, tuple[float, float, float] | None]:
    p = resolve_plant(plant)
    k, b, gg = check_positives(kfp=kfp, bfp=bfp, g=g)
    lo, hi, lim, u_lo, u_hi, u_lim = _band(p, w_min, w_max, w_limit)
    co = _coefficients(k, b, gg, p)
    exact = _certify_exact(co, p.te, lo, u_lo, u_hi, u_lim, _enclosed(p, lo, hi, u_lo, u_hi))
    cert = (
        LlewellynCertificate(*exact, "exact")
        if exact is not None
        else _certify_grid(k, b, gg, p, lo, hi, lim)
    )
    if not (minima and cert.certified):
        return cert, None
    # The minima's band is the certificate's unless its top is Nyquist (C(z)'s pole).
    bounds = (u_lo, u_hi) if w_max is not None else _minima_band(p, w_min, w_max)
    return cert, _minima(co, *bounds)


# -- the grid fallback --------------------------------------------------------------------------
def _grid_signs(k: float, b: float, g: float, p: Plant, w: FloatArray) -> NDArray[np.bool_]:
    """Whether each condition fails at ``w`` (3 × n), from the rational functions (models.fp)."""
    from .fp import llewellyn_normalized  # late: models.fp uses this module

    c1, c2, c3 = llewellyn_normalized(k, b, g, w, p)
    return np.stack([c1 < 0.0, c2 < 0.0, c3 < 0.0])


def _certify_grid(
    k: float, b: float, g: float, p: Plant, lo: float, hi: float, lim: float
) -> LlewellynCertificate:
    top = min(lim, p.nyquist * (1.0 - 1e-12))
    n = max(64, math.ceil(GRID_PER_DECADE * math.log10(top / lo)) + 1)
    grid = np.exp(np.linspace(math.log(lo), math.log(top), n))
    grid[0], grid[-1] = lo, top
    bad = _grid_signs(k, b, g, p, grid)
    anyb = np.flatnonzero(bad.any(axis=0))
    if anyb.size == 0:
        # Samples are no proof: near Nyquist the floats' first root is off by up to ~4e-9
        # relative, and gains whose conditions fail just below w_max passed here.
        return LlewellynCertificate(False, None, None, "grid")
    i = int(anyb[0])
    which = int(np.flatnonzero(bad[:, i])[0]) + 1
    if i == 0:
        return LlewellynCertificate(False, lo, which, "grid")
    a_, b_ = float(grid[i - 1]), float(grid[i])
    fails = _fails_at(k, b, g, p)
    while b_ - a_ > 1e-12 * a_:
        m = math.sqrt(a_ * b_)
        if fails(m):
            b_ = m
        else:
            a_ = m
    return LlewellynCertificate(False, b_, which, "grid")  # the first failure, sampled


def _fails_at(k: float, b: float, g: float, p: Plant) -> Callable[[float], bool]:
    """Whether a condition fails at one w: ``_grid_signs(k, b, g, p, np.array([w])).any()``.

    The same arithmetic (``llewellyn_normalized``'s, on a one-element array) without its
    validation, which the gains and plant passed already: the bisection takes ~35 points.
    """
    from .fp import _llewellyn_g, _llewellyn_general  # late: models.fp uses this module

    te, nd = p.te, p.delay

    def fails(w: float) -> bool:
        z = p.z(np.array([w]))
        v = p.v_z(z)
        if nd:
            c1, c2, c3 = _llewellyn_general(z, v, k, b, g, te, nd, 0.0)
        else:
            c1, c2, c3 = _llewellyn_g(z, v, k, b, g, te)
        return bool(c1[0] < 0.0) or bool(c2[0] < 0.0) or bool(c3[0] < 0.0)

    return fails


# -- many gains at once -------------------------------------------------------------------------
@dataclass(frozen=True)
class LlewellynCertificates:
    """``LlewellynCertificate`` of many gains (arrays, one entry per case).

    Attributes
    ----------
    certified : numpy.ndarray of bool
    w_c : numpy.ndarray
        rad/s; NaN where no condition fails up to w_limit.
    condition : numpy.ndarray of int
        1, 2, 3, or 0 where none fails.
    exact : numpy.ndarray of bool
        False where the grid decided (method "grid").
    """

    certified: NDArray[np.bool_]
    w_c: FloatArray
    condition: NDArray[np.int64]
    exact: NDArray[np.bool_]

    def method(self, i: int) -> str:
        """ "exact" or "grid" for case ``i``."""
        return "exact" if bool(self.exact[i]) else "grid"


# llewellyn_certificate's parameters with arrays of gains: its vectorized twin.
def llewellyn_certificates(
    kfp: ArrayLike,
    bfp: ArrayLike,
    g: ArrayLike,
    plant: Plant | None = None,
    w_min: float = W_MIN,
    w_max: float | None = None,
    w_limit: float | None = None,
) -> LlewellynCertificates:
    """``llewellyn_certificate`` of many gains at once (same plant and band), vectorized.

    The same decisions as the scalar function, and the same bits for w_c: both make a root
    canonical (36-bit rounding, then one Newton step on the same Horner evaluation). Cases the
    polynomials cannot decide take the scalar function (and its grid fallback).

    Parameters
    ----------
    kfp, bfp, g : array_like
        Gains (N/m, N·s/m, m/(N·s)), one per case, all > 0.
    plant, w_min, w_max, w_limit
        As for ``llewellyn_certificate``.

    Returns
    -------
    LlewellynCertificates
    """
    p = resolve_plant(plant)
    k, b, gg = _gains_arrays(kfp, bfp, g)
    lo, hi, lim, u_lo, u_hi, u_lim = _band(p, w_min, w_max, w_limit)
    start, top = _enclosed(p, lo, hi, u_lo, u_hi)
    u_lim = max(u_lim, top)
    co = llewellyn_coefficients(_a0(p), 1.0 / p.bv, b, 0.5 * k * p.te, gg)
    n = k.size
    tol = DECIDE_KAPPA * _EPS
    first = np.full(n, np.inf)
    which = np.zeros(n, dtype=np.int64)
    certified = np.ones(n, dtype=bool)
    undecided = np.zeros(n, dtype=bool)
    for i, name in enumerate(_NAMES, 1):
        c = np.stack(co[name], axis=1)
        ca = np.stack(co[name + "_abs"], axis=1)
        status, u = _first_crossing_b(c, ca, start, u_lim, u_hi)
        undecided |= status == _UNDECIDED
        cross = status == _CROSS
        better = cross & (u < first)
        first = np.where(better, u, first)
        which = np.where(better, i, which)
        certified &= ~(cross & (u <= u_hi))
        if math.isfinite(u_hi):
            # as ``_certify_exact``: a root up to top, or a sign at top within rounding, is
            # undecided (at u_hi the crossing's search decided it)
            vt = _horner_b(c, np.full(n, top))
            decided = vt > tol * _horner_b(ca, np.full(n, top))
            undecided |= cross & (u > u_hi) & ((u <= top) | ~decided)
    w_c = np.full(n, np.nan)
    has = which > 0
    w_c[has & (first <= u_lo)] = lo
    for j in np.flatnonzero(has & (first > u_lo)):
        w_c[j] = _w_of_u(float(first[j]), p.te)
    exact = ~undecided
    for j in np.flatnonzero(undecided):
        one = llewellyn_certificate(float(k[j]), float(b[j]), float(gg[j]), p, lo, hi, lim)
        certified[j], exact[j] = one.certified, one.method == "exact"
        w_c[j] = math.nan if one.w_c is None else one.w_c
        which[j] = one.condition or 0
    return LlewellynCertificates(certified, w_c, which, exact)


_NAMES = ("q1", "q2", "r3")
_NAMES_ABS = (("q1", "q1_abs"), ("q2", "q2_abs"), ("r3", "r3_abs"))


def _gains_arrays(kfp: ArrayLike, bfp: ArrayLike, g: ArrayLike) -> tuple[FloatArray, ...]:
    k = np.asarray(kfp, dtype=np.float64).ravel()
    b = np.asarray(bfp, dtype=np.float64).ravel()
    gg = np.asarray(g, dtype=np.float64).ravel()
    if not (k.shape == b.shape == gg.shape):
        raise ValidationError("kfp", "kfp, bfp and g must have the same length")
    for name, arr in (("kfp", k), ("bfp", b), ("g", gg)):
        if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
            raise ValidationError(name, "must be finite and > 0")
    return k, b, gg


# -- the batch's entry points into the root machinery: (n, degree + 1) coefficient rows ------
# Horner's rule and the canonical step are the single case's functions, on columns. The
# critical points, the bisection point, the Newton-bisection iteration and the first crossing
# stay written twice, for floats with branches and early returns and for arrays with masks:
# the same arithmetic in the same order. Run through the shared ops they cost a single tuning
# a sixth of its time, and numpy on one case costs it more still. The determinism and paper
# tests (tests/models/test_llewellyn_poly.py: a batch has the scalar bits) pin the two.
def _horner_b(c: FloatArray, x: FloatArray) -> FloatArray:
    out: FloatArray = _horner(_cols(c), x)
    return out


def _horner2_b(c: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    return _horner2(_cols(c), x)


def _crit_b(c: FloatArray) -> FloatArray:
    """``_critical_points`` of each row (n, 2), NaN where there is none."""
    n = c.shape[0]
    out = np.full((n, 2), np.nan)
    with np.errstate(all="ignore"):
        if c.shape[1] == 3:
            out[:, 0] = np.where(c[:, 2] != 0.0, -c[:, 1] / (2.0 * c[:, 2]), np.nan)
            return out
        qa, qb, qc = 3.0 * c[:, 3], 2.0 * c[:, 2], c[:, 1]
        disc = qb * qb - 4.0 * qa * qc
        q = -0.5 * (qb + np.copysign(np.sqrt(np.maximum(disc, 0.0)), qb))
        x1, x2 = q / qa, qc / q
        lin = qa == 0.0
        ok = ~lin & (disc >= 0.0)
        out[:, 0] = np.where(ok, np.minimum(x1, x2), np.where(lin & (qb != 0.0), -qc / qb, np.nan))
        out[:, 1] = np.where(ok, np.maximum(x1, x2), np.nan)
        zero_q = ok & (q == 0.0)
        out[zero_q, 0], out[zero_q, 1] = 0.0, np.nan
    return out


def _mid_b(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.where((a > 0.0) & (b > 4.0 * a), np.sqrt(a) * np.sqrt(b), 0.5 * (a + b))


def _refine_b(c: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """``_refine`` of each row: p(a) > 0 > p(b); every element follows the scalar iteration."""
    n = c.shape[0]
    m = c.shape[1]
    d2 = np.zeros(n)
    for j in range(m - 1, 1, -1):
        d2 = d2 * a + j * (j - 1) * c[:, j]
    near = b <= 10.0 * a
    x = np.where(near, np.where(d2 > 0.0, a, b), _mid_b(a, b))
    a, b = a.copy(), b.copy()
    dx_old = b - a
    dx = dx_old.copy()
    f, fp = _horner2_b(c, x)
    out = np.full(n, np.nan)
    live = np.ones(n, dtype=bool)
    tol = 4.0 * _EPS
    with np.errstate(all="ignore"):
        for _ in range(_MAX_IT):
            hit = live & (f == 0.0)
            out[hit] = x[hit]
            live &= ~hit
            a = np.where(live & (f > 0.0), x, a)
            b = np.where(live & (f < 0.0), x, b)
            bis = (((x - b) * fp - f) * ((x - a) * fp - f) > 0.0) | (
                np.abs(2.0 * f) > np.abs(dx_old * fp)
            )
            xm = _mid_b(a, b)
            newton = -f / fp
            xn = np.where(bis, xm, x + newton)
            dx_old, dx = dx, np.where(bis, xm - x, newton)
            inside = (a < xn) & (xn < b)
            stop = live & ((np.abs(dx) <= tol * np.abs(xn)) | ~inside)
            out[stop] = np.where(inside, xn, x)[stop]
            live &= ~stop
            if not live.any():
                break
            x = np.where(live, xn, x)
            f, fp = _horner2_b(c, x)
    out[live] = x[live]
    return out


def _polish_b(c: FloatArray, x: FloatArray) -> FloatArray:
    """``_polish`` of each row."""
    out: FloatArray = _polish(_cols(c), x, _ARRAYS)
    return out


def _first_crossing_b(
    c: FloatArray, ca: FloatArray, lo: float, hi: float, at: float | None
) -> tuple[NDArray[np.int64], FloatArray]:
    """``polynomial_first_crossing`` of each row (same decisions; canonical roots)."""
    n = c.shape[0]
    tol = DECIDE_KAPPA * _EPS
    status = np.full(n, _NONE, dtype=np.int64)
    root = np.full(n, np.nan)
    finite = np.all(np.isfinite(c), axis=1) & np.all(np.isfinite(ca), axis=1)
    crit = _crit_b(c)
    pts = np.full((n, 4), np.inf)
    pts[:, 0] = lo
    for j in range(2):
        x = crit[:, j]
        pts[:, 1 + j] = np.where((x > lo) & (x < hi), x, np.inf)
    if at is not None and lo < at < hi:
        pts[:, 3] = at
    pts = np.sort(pts, axis=1)
    with np.errstate(all="ignore"):
        v0 = _horner_b(c, pts[:, 0])
        b0 = tol * _horner_b(ca, pts[:, 0])
    todo = finite.copy()
    status[~finite] = _UNDECIDED
    neg0 = todo & (v0 < -b0)
    status[neg0], root[neg0] = _CROSS, lo
    zero0 = todo & ~(v0 < -b0) & ~(v0 > b0)
    status[zero0] = _UNDECIDED
    todo &= ~(neg0 | zero0)
    prev = pts[:, 0].copy()
    a_br = np.full(n, np.nan)
    b_br = np.full(n, np.nan)
    for j in range(1, 4):
        x = pts[:, j]
        valid = todo & np.isfinite(x)
        with np.errstate(all="ignore"):
            v = _horner_b(c, np.where(valid, x, 0.0))
            bd = tol * _horner_b(ca, np.where(valid, x, 0.0))
        neg = valid & (v < -bd)
        a_br[neg], b_br[neg] = prev[neg], x[neg]
        status[neg] = _CROSS
        todo &= ~neg
        # as the scalar: within rounding of 0 at a critical point or at ``at``, undecided
        undecided = valid & ~neg & ~(v > bd)
        status[undecided] = _UNDECIDED
        todo &= ~undecided
        prev = np.where(valid, x, prev)
    if math.isinf(hi):
        lead, leada = c[:, -1], tol * ca[:, -1]
        pos = todo & (lead > leada)
        neg = todo & (lead < -leada)
        status[todo & ~pos & ~neg] = _UNDECIDED
        if neg.any():
            lead_abs = np.abs(lead)
            with np.errstate(all="ignore"):
                cauchy = 1.0 + np.max(np.abs(c[:, :-1]) / lead_abs[:, None], axis=1)
            top = np.maximum(np.where(lead_abs == 0.0, np.inf, cauchy), 2.0 * prev)
            with np.errstate(all="ignore"):
                ok_top = _horner_b(c, np.where(neg, top, 0.0)) < 0.0
            status[neg & ~ok_top] = _UNDECIDED
            sel = neg & ok_top
            a_br[sel], b_br[sel] = prev[sel], top[sel]
            status[sel] = _CROSS
    else:
        with np.errstate(all="ignore"):
            vh = _horner_b(c, np.full(n, hi))
            bh = tol * _horner_b(ca, np.full(n, hi))
        neg = todo & (vh < -bh)
        a_br[neg], b_br[neg] = prev[neg], hi
        status[neg] = _CROSS
        status[todo & ~neg & ~(vh > bh)] = _UNDECIDED
    sel = (status == _CROSS) & np.isfinite(a_br)
    if sel.any():
        root[sel] = _polish_b(c[sel], _refine_b(c[sel], a_br[sel], b_br[sel]))
    return status, root


# -- minima of the conditions on the band -------------------------------------------------------
def _pmul(a: list[Any], b: list[Any]) -> list[Any]:
    out: list[Any] = [0.0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = out[i + j] + x * y
    return out


def _psub(a: list[Any], b: list[Any]) -> list[Any]:
    n = max(len(a), len(b))
    return [(a[i] if i < len(a) else 0.0) - (b[i] if i < len(b) else 0.0) for i in range(n)]


#: The ratios whose minima are sought: (numerator, power m of den, scale, degree of the
#: critical polynomial); C3/gn = 2·u·r3/den².
def _ratios(co: dict[str, list[Any]], zero: Any) -> tuple[tuple[list[Any], int, float, int], ...]:
    return ((co["q1"], 1, 1.0, 2), (co["q2"], 1, 1.0, 2), ([zero, *co["r3"]], 2, 2.0, 4))


def _crit_poly(num: list[Any], den: list[Any], m: int, deg: int) -> list[Any]:
    """(num/den^m)′ has the sign of num′·den − m·num·den′, whose top coefficient cancels."""
    if len(den) == 3 and len(num) == deg + 1 and deg in (2, 4):
        return _crit_poly_23(num, den, m) if deg == 2 else _crit_poly_43(num, den, m)
    return _psub(_pmul(_deriv(num), den), [m * x for x in _pmul(num, _deriv(den))])[: deg + 1]


# The two shapes of the minima (a quadratic over den, C3's quartic over den²) written out:
# ``_crit_poly``'s products, differences and truncation term by term, in the same order
# (each product sum starts from 0.0 and adds a_i·b_j by ascending i, as ``_pmul``).
def _crit_poly_23(q: list[Any], d: list[Any], m: int) -> list[Any]:
    n1, n2 = q[1] * 1.0, q[2] * 2.0  # num′
    e1, e2 = d[1] * 1.0, d[2] * 2.0  # den′
    return [
        (0.0 + n1 * d[0]) - m * (0.0 + q[0] * e1),
        ((0.0 + n1 * d[1]) + n2 * d[0]) - m * ((0.0 + q[0] * e2) + q[1] * e1),
        ((0.0 + n1 * d[2]) + n2 * d[1]) - m * ((0.0 + q[1] * e2) + q[2] * e1),
    ]


def _crit_poly_43(q: list[Any], d: list[Any], m: int) -> list[Any]:
    n1, n2, n3, n4 = q[1] * 1.0, q[2] * 2.0, q[3] * 3.0, q[4] * 4.0  # num′
    e1, e2 = d[1] * 1.0, d[2] * 2.0  # den′
    d0, d1, d2 = d
    return [
        (0.0 + n1 * d0) - m * (0.0 + q[0] * e1),
        ((0.0 + n1 * d1) + n2 * d0) - m * ((0.0 + q[0] * e2) + q[1] * e1),
        (((0.0 + n1 * d2) + n2 * d1) + n3 * d0) - m * ((0.0 + q[1] * e2) + q[2] * e1),
        (((0.0 + n2 * d2) + n3 * d1) + n4 * d0) - m * ((0.0 + q[2] * e2) + q[3] * e1),
        ((0.0 + n3 * d2) + n4 * d1) - m * ((0.0 + q[3] * e2) + q[4] * e1),
    ]


def _ratio(num: list[Any], den: list[Any], m: int, x: Any) -> Any:
    """num(x)/den(x)^m, m = 1 or 2 (floats or columns)."""
    d = _horner(den, x)
    return _horner(num, x) / (d * d if m == 2 else d)


def _real_roots(c: list[float], lo: float, hi: float, tol: float = 4.0 * _EPS) -> list[float]:
    """The sign changes of p in (lo, hi), ascending: monotone pieces between the roots of p′."""
    while len(c) > 1 and c[-1] == 0.0:
        c = c[:-1]
    if len(c) < 2:
        return []
    if len(c) == 2:
        x = -c[0] / c[1]
        return [x] if lo < x < hi else []
    crit = _critical_points(c) if len(c) <= 4 else _real_roots(_deriv(c), lo, hi, 1e-6)
    pts = [lo]
    for x in crit:
        if lo < x < hi:
            pts.append(x)
    pts.append(hi)
    out = []
    for a, b in itertools.pairwise(pts):
        fa, fb = _horner(c, a), _horner(c, b)
        if fa > 0.0 > fb:
            out.append(_refine(c, a, b, tol))
        elif fa < 0.0 < fb:
            out.append(_refine([-x for x in c], a, b, tol))
    return out


def llewellyn_minima(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant | None = None,
    w_min: float = W_MIN,
    w_max: float | None = None,
) -> tuple[float, float, float]:
    """Minima of C1, C2/gn and C3/gn over [w_min, w_max], from the rational forms.

    Candidates are the band's ends and the critical points of each ratio inside the band (the
    real roots of num′·den − num·den′, degree 2 for C1 and C2 and 4 for C3 once the leading
    terms, which cancel identically, are dropped); a minimum's value is insensitive to the
    rounding of its location.

    Parameters
    ----------
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).
    plant : Plant, optional
    w_min, w_max : float
        The band (rad/s); w_max None means just below π/Te (C(z) has a pole at z = 1).

    Returns
    -------
    c1_min, c2n_min, c3n_min : float
        m/(N·s), dimensionless, m/(N·s).
    """
    p = resolve_plant(plant)
    k, b, gg = check_positives(kfp=kfp, bfp=bfp, g=g)
    return _minima(_coefficients(k, b, gg, p), *_minima_band(p, w_min, w_max))


def _minima(co: dict[str, list[float]], u_lo: float, u_hi: float) -> tuple[float, float, float]:
    den = co["den"]
    d_lo, d_hi = _horner(den, u_lo), _horner(den, u_hi)  # ``_ratio``'s den at the ends
    out = []
    for num, m, scale, deg in _ratios(co, 0.0):
        crit = _crit_poly(num, den, m, deg)
        at_lo = _horner(num, u_lo) / (d_lo * d_lo if m == 2 else d_lo)
        best = min(at_lo, _horner(num, u_hi) / (d_hi * d_hi if m == 2 else d_hi))
        if all(map(math.isfinite, crit)):
            for x in _real_roots(crit, u_lo, u_hi, 1e-13):
                best = min(best, _ratio(num, den, m, _polish(crit, x)))
        out.append(scale * best)
    return out[0], out[1], out[2]


def _quadratic_roots_b(c: FloatArray) -> FloatArray:
    """Real roots of c0 + c1·u + c2·u² (n, 2), NaN where none (stable formula)."""
    c0, c1, c2 = c[:, 0], c[:, 1], c[:, 2]
    with np.errstate(all="ignore"):
        disc = c1 * c1 - 4.0 * c2 * c0
        q = -0.5 * (c1 + np.copysign(np.sqrt(np.maximum(disc, 0.0)), c1))
        r1, r2 = q / c2, c0 / q
        lin = c2 == 0.0
        r1 = np.where(lin, -c0 / c1, r1)
        r2 = np.where(lin, np.nan, r2)
        bad = (disc < 0.0) & ~lin
    return np.where(bad[:, None], np.nan, np.stack([r1, r2], axis=1))


def _quartic_roots_b(c: FloatArray) -> FloatArray:
    """Real roots of a quartic (n, 4), NaN where complex: stacked companion eigenvalues."""
    n = c.shape[0]
    out = np.full((n, 4), np.nan)
    lead = c[:, 4]
    ok = np.isfinite(c).all(axis=1) & (lead != 0.0)
    if not ok.any():
        return out
    comp = np.zeros((int(ok.sum()), 4, 4))
    comp[:, 1:, :3] = np.eye(3)
    comp[:, :, 3] = -c[ok, :4] / lead[ok, None]
    ev = np.linalg.eigvals(comp)
    real = np.abs(ev.imag) <= 1e-7 * np.abs(ev)
    out[ok] = np.where(real, ev.real, np.nan)
    # Clustered roots are ill-conditioned: there the caller takes the scalar path instead.
    gap = np.where(np.eye(4, dtype=bool), np.inf, np.abs(ev[:, :, None] - ev[:, None, :]))
    cluster = np.min(gap / np.maximum(np.abs(ev[:, :, None]), 1e-300), axis=(1, 2)) < 0.1
    bad = np.flatnonzero(ok)[cluster]
    out[bad] = np.inf
    return out


# Not factored: llewellyn_minima's parameters with arrays of gains (its vectorized twin).
def llewellyn_minima_batch(
    kfp: ArrayLike,
    bfp: ArrayLike,
    g: ArrayLike,
    plant: Plant | None = None,
    w_min: float = W_MIN,
    w_max: float | None = None,
) -> FloatArray:
    """``llewellyn_minima`` of many gains: a (3, n) array of C1, C2/gn, C3/gn minima.

    Critical points come from closed forms (C1, C2) and stacked companion eigenvalues (C3),
    then take the scalar path's canonical step: a case's minima do not depend on the batch.
    """
    p = resolve_plant(plant)
    k, b, gg = _gains_arrays(kfp, bfp, g)
    u_lo, u_hi = _minima_band(p, w_min, w_max)
    co = llewellyn_coefficients(_a0(p), 1.0 / p.bv, b, 0.5 * k * p.te, gg)
    n = k.size
    den = co["den"]
    out = np.empty((3, n))
    ulo, uhi = np.full(n, u_lo), np.full(n, u_hi)
    for row, (num, m, scale, deg) in enumerate(_ratios(co, np.zeros(n))):  # as _minima
        cm = np.stack(_crit_poly(num, den, m, deg), axis=1)
        numm = np.stack(num, axis=1)
        denm = np.stack(den, axis=1)
        best = np.minimum(_ratio(num, den, m, ulo), _ratio(num, den, m, uhi))
        roots = _quadratic_roots_b(cm) if deg == 2 else _quartic_roots_b(cm)
        scalar = np.flatnonzero(np.any(np.isposinf(roots), axis=1))
        roots[scalar] = np.nan
        for j in range(roots.shape[1]):
            x = roots[:, j]
            inside = np.isfinite(x) & (x > u_lo) & (x < u_hi)
            if not inside.any():
                continue
            sub = cm[inside]
            xs = x[inside]
            if deg == 4:  # clean the eigenvalue's rounding before the canonical step
                f, fp = _horner2_b(sub, xs)
                with np.errstate(all="ignore"):
                    xs = np.where(fp != 0.0, xs - f / fp, xs)
            xs = _polish_b(sub, xs)
            ok = (xs > u_lo) & (xs < u_hi)
            sel = np.flatnonzero(inside)[ok]
            if sel.size:
                v = _ratio(_cols(numm[sel]), _cols(denm[sel]), m, xs[ok])
                best[sel] = np.minimum(best[sel], v)
        out[row] = scale * best
        for i in scalar:
            one = {name: [float(x[i]) for x in v] for name, v in co.items()}
            out[row, i] = _minima(one, u_lo, u_hi)[row]
    return out
