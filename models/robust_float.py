"""The robust certificate's boxes in batches: float64 interval arithmetic, outward rounded.

``models.robust.robust_certificate`` proves Llewellyn's sign polynomials positive on every
parameter box of its branch and bound. Without delay and operator damping, this module does
that for many boxes at once, in numpy: each quantity is an interval [lo, hi] of float64 arrays
(one element per box), and after every +, − and × the bounds are moved one ulp outward
(``np.nextafter``): IEEE operations are correctly rounded, so the exact result of the operation
on the floats lies between the two neighbours of the rounded one, subnormals included. NaN
(0·∞) fails every comparison, so it can only leave a box undecided.

What is enclosed is what ``models.robust`` encloses in Arb balls: the coefficients of q1, q2
and r3 (``models.llewellyn_poly.llewellyn_coefficients``, + − × only) in x = (1 − δ, 1/Bv,
Kfp·Te/2) over the box, naively and by the mean value form (value at the box's centre plus
gradient over the box times the box's deviation from it), carried through each u-piece's
Bernstein map and intersected. The only library functions are ``math.expm1`` (δ) and
``math.tan`` (the u-range), evaluated at the box's ends (both are monotone there) and widened
by ``LIBM_WIDEN`` relative, far above their documented accuracy (glibc: ≤ 1 ulp).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .llewellyn_poly import llewellyn_coefficients

__all__ = ["NEG", "POS", "UNKNOWN", "Iv", "bernstein_bounds", "box_signs", "coefficients"]

FloatArray = NDArray[np.float64]
POS, NEG, UNKNOWN = 1, -1, 0
#: Relative widening of a libm result (expm1, tan): 2⁻⁴⁰ ≈ 8,000 ulps.
LIBM_WIDEN = 2.0**-40
#: Pieces of the band's u-interval one polynomial on one box may be tested on (the Arb path's
#: budget), and the halvings of a piece (depth).
U_PIECES = 16
U_ROUNDS = 8
#: Coefficients of every sign polynomial here (q1, q2 of degree 2 are elevated to r3's 3).
_N = 4
_INF = np.inf


def _dn(x: Any) -> Any:
    return np.nextafter(x, -_INF)


def _up(x: Any) -> Any:
    return np.nextafter(x, _INF)


class Iv:
    """An interval of float64 arrays, [lo, hi] elementwise, closed under + − × outward.

    Floats are exact operands (the point interval [c, c]).
    """

    __slots__ = ("hi", "lo")

    def __init__(self, lo: Any, hi: Any) -> None:
        self.lo = lo
        self.hi = hi

    def __add__(self, o: Any) -> Iv:
        if isinstance(o, Iv):
            return Iv(_dn(self.lo + o.lo), _up(self.hi + o.hi))
        return Iv(_dn(self.lo + o), _up(self.hi + o))

    __radd__ = __add__

    def __sub__(self, o: Any) -> Iv:
        if isinstance(o, Iv):
            return Iv(_dn(self.lo - o.hi), _up(self.hi - o.lo))
        return Iv(_dn(self.lo - o), _up(self.hi - o))

    def __rsub__(self, o: Any) -> Iv:
        return Iv(_dn(o - self.hi), _up(o - self.lo))

    def __neg__(self) -> Iv:
        return Iv(-self.hi, -self.lo)

    def __mul__(self, o: Any) -> Iv:
        if not isinstance(o, Iv):
            a, b = self.lo * o, self.hi * o
            return Iv(_dn(np.minimum(a, b)), _up(np.maximum(a, b)))
        p = (self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
        hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
        return Iv(_dn(lo), _up(hi))

    __rmul__ = __mul__

    def __getitem__(self, i: Any) -> Iv:
        return Iv(self.lo[i], self.hi[i])


def _cat(parts: list[Iv]) -> Iv:
    return Iv(np.concatenate([p.lo for p in parts]), np.concatenate([p.hi for p in parts]))


#: Rows of a jet's product: values and centres multiply alike; then x0·∂y and y0·∂x, the two
#: jets' rows stacked (x: 0-4, y: 5-9).
_ROWS_A = [0, 1, 0, 0, 0, 5, 5, 5]
_ROWS_B = [5, 6, 7, 8, 9, 2, 3, 4]


def _round(a: FloatArray) -> FloatArray:
    """(2, ...) [lo, hi] bounds moved one ulp outward, in place."""
    a[0] = _dn(a[0])
    a[1] = _up(a[1])
    return a


class _Jet:
    """Rows: 0 the value over the box, 1 the value at its centre, 2-4 the gradient in x over
    the box (forward differentiation: + − × only); ``a`` (2, 5, nbox): lower, upper bounds."""

    __slots__ = ("a",)

    def __init__(self, a: FloatArray) -> None:
        self.a = a

    def __add__(self, o: Any) -> _Jet:
        if isinstance(o, _Jet):
            return _Jet(_round(self.a + o.a))
        a = self.a.copy()
        a[:, 0:2] += o
        a[:, 0:2] = _round(a[:, 0:2])
        return _Jet(a)

    __radd__ = __add__

    def __sub__(self, o: Any) -> _Jet:
        if isinstance(o, _Jet):
            return _Jet(_round(self.a - o.a[::-1]))
        return self.__add__(-o)  # a float's negation is exact

    def __rsub__(self, o: Any) -> _Jet:
        return _Jet(-self.a[::-1]).__add__(o)

    def __mul__(self, o: Any) -> _Jet:
        if not isinstance(o, _Jet):
            a = self.a * o
            return _Jet(_round(a[::-1].copy() if o < 0 else a))
        st = np.concatenate([self.a, o.a], axis=1)  # (2, 10, nbox)
        x, y = st[:, _ROWS_A], st[:, _ROWS_B]
        p = x[:, None] * y[None, :]  # (2, 2, 8, nbox): the four products of the bounds
        lo = _dn(p.min(axis=(0, 1)))
        hi = _up(p.max(axis=(0, 1)))
        out = np.empty_like(self.a)
        out[0, 0:2], out[1, 0:2] = lo[0:2], hi[0:2]
        out[0, 2:] = _dn(lo[2:5] + lo[5:8])
        out[1, 2:] = _up(hi[2:5] + hi[5:8])
        return _Jet(out)

    __rmul__ = __mul__


def _widen(v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """[lo, hi] around libm results ``v`` (of either sign) by ``LIBM_WIDEN`` relative."""
    d = np.abs(v) * LIBM_WIDEN
    return _dn(v - d), _up(v + d)


def _x_box(
    kfp: float | FloatArray, lo: FloatArray, hi: FloatArray
) -> tuple[list[Iv], list[FloatArray], list[Iv]]:
    """x = (1 − δ, 1/Bv, Kfp·Te/2) over each box: the intervals, a centre in each, and the
    deviations x − centre. ``lo``, ``hi``: (3, nbox) bounds of (mv, bv, te)."""
    mv, bv, te = Iv(lo[0], hi[0]), Iv(lo[1], hi[1]), Iv(lo[2], hi[2])
    y_lo = _dn(_dn(bv.lo * te.lo) / mv.hi)
    y_hi = _up(_up(bv.hi * te.hi) / mv.lo)
    # 1 − δ = −expm1(−y) increases with y = Bv·Te/Mv.
    a_lo = _widen(np.array([-math.expm1(-v) for v in y_lo]))[0]
    a_hi = _widen(np.array([-math.expm1(-v) for v in y_hi]))[1]
    xs = [
        Iv(np.maximum(a_lo, 0.0), a_hi),
        Iv(_dn(1.0 / bv.hi), _up(1.0 / bv.lo)),
        te * (0.5 * kfp),  # 0.5·kfp is exact
    ]
    centres = [0.5 * (x.lo + x.hi) for x in xs]
    devs = [x - c for x, c in zip(xs, centres, strict=True)]
    return xs, centres, devs


def _jets(xs: list[Iv], centres: list[FloatArray]) -> list[_Jet]:
    n = xs[0].lo.shape[0]
    out = []
    for i, (x, c) in enumerate(zip(xs, centres, strict=True)):
        a = np.zeros((2, 5, n))
        a[:, 0] = x.lo, x.hi
        a[:, 1] = c
        a[:, 2 + i] = 1.0
        out.append(_Jet(a))
    return out


def _constant(v: Any, n: int) -> _Jet:
    """A jet of a float (or one per box): value and centre rows, no gradient."""
    a = np.zeros((2, 5, n))
    a[:, 0:2] = v
    return _Jet(a)


def coefficients(
    kfp: float | FloatArray,
    bfp: float | FloatArray,
    g: float | FloatArray,
    lo: FloatArray,
    hi: FloatArray,
) -> Any:
    """Enclosures of q1, q2, r3's coefficients over boxes, and the boxes' deviations in x.

    Parameters
    ----------
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).
    lo, hi : numpy.ndarray
        (3, nbox): each box's (mv, bv, te) bounds (kg, N·s/m, s).

    Returns
    -------
    polys : Iv
        (5, nbox, 3, 4): rows value over the box, value at its centre, gradient in x over the
        box; q1, q2, r3; ascending coefficients in u (q1, q2's last is 0).
    devs : list of Iv
        x − centre over each box, for the three components of x.
    """
    xs, centres, devs = _x_box(kfp, lo, hi)
    a0, r, h = _jets(xs, centres)
    # Bfp and g as constant jets: products of the two (1 + Bfp·g) are then rounded outward
    # too, not in plain floats.
    b_, g_ = _constant(bfp, lo.shape[1]), _constant(g, lo.shape[1])
    co = llewellyn_coefficients(a0, r, b_, h, g_)
    out = np.zeros((2, 5, lo.shape[1], 3, _N))
    for i, name in enumerate(("q1", "q2", "r3")):
        for j, c in enumerate(co[name]):
            if not isinstance(c, _Jet):  # pragma: no cover - each coefficient depends on x
                raise ArithmeticError("a sign coefficient did not depend on the plant")
            out[:, :, :, i, j] = c.a
    # (5 rows, nbox, 3 conditions, 4 coefficients)
    both = Iv(out[0], out[1])
    return both, devs


#: (i, j, k) weights C(i,k)/C(n,k)·C(j,k) of the Bernstein coefficients on [a, a + w]:
#: b_i = Σ_j (Σ_k W_ijk·a^(j−k)·w^k)·c_j (n = 3; zero where k > min(i, j)). Nested lists,
#: not an array: module constants stay comparable (``obj in (...)``).
_W = [
    [
        [
            math.comb(i, k) / math.comb(_N - 1, k) * math.comb(j, k) if k <= min(i, j) else 0.0
            for k in range(_N)
        ]
        for j in range(_N)
    ]
    for i in range(_N)
]
#: Roundings of one entry of the Bernstein map: W (2), a^(j−k) and w^k (≤ 3 each), their
#: product (2) and the sum over k (3); γ of twice that covers it.
_GAMMA = 24 * 2.0**-53


def _bernstein_map(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Bounds (npiece, i, j) of the nonnegative Bernstein map on each [a, b] (0 ≤ a < b)."""
    w_lo, w_hi = _dn(b - a), _up(b - a)
    ap = np.stack([a**0, a, a * a, a * a * a], -1)  # (npiece, m): exact a^m up to rounding
    wl = np.stack([w_lo**0, w_lo, w_lo * w_lo, w_lo * w_lo * w_lo], -1)
    wh = np.stack([w_hi**0, w_hi, w_hi * w_hi, w_hi * w_hi * w_hi], -1)
    jk = np.arange(_N)[:, None] - np.arange(_N)[None, :]  # j − k
    apow = ap[:, np.clip(jk, 0, _N - 1)] * (jk >= 0)  # (npiece, j, k)
    weights = np.asarray(_W)[None]
    lo = np.sum(weights * apow[:, None] * wl[:, None, None, :], axis=-1)
    hi = np.sum(weights * apow[:, None] * wh[:, None, None, :], axis=-1)
    # Every term is ≥ 0: relative bounds of the float evaluation, then one ulp each way (a
    # term that underflows is off by less than the smallest subnormal: the ulp covers it).
    return _dn(_dn(lo * (1.0 - _GAMMA)) - 5e-324), _up(_up(hi * (1.0 + _GAMMA)) + 5e-324)


def _sum_last(x: Iv) -> Iv:
    """Σ over the last axis, outward: the float sum's error is ≤ (n − 1)·2⁻⁵³·Σ|terms|."""
    n = x.lo.shape[-1]
    gam = n * 2.0**-52
    lo = np.sum(x.lo, -1) - gam * np.sum(np.abs(x.lo), -1)
    hi = np.sum(x.hi, -1) + gam * np.sum(np.abs(x.hi), -1)
    return Iv(_dn(_dn(lo)), _up(_up(hi)))


def bernstein_bounds(
    polys: Iv, devs: list[Iv], which: Any, cond: Any, a: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Bounds (npiece, 4) of the Bernstein coefficients of condition ``cond``'s polynomial on
    each piece [a, b] of u, for every plant of box ``which``: the naive and the mean value
    enclosures intersected. Their least and largest bound the polynomial on the piece.

    ``polys``: (5, nbox, 3, 4) jets of the coefficients (rows, boxes, conditions, ascending).
    """
    m_lo, m_hi = _bernstein_map(a, b)
    m_lo, m_hi = m_lo[None], m_hi[None]  # (1, npiece, i, j), every entry ≥ 0
    c_lo = polys.lo[:, which, cond][:, :, None, :]
    c_hi = polys.hi[:, which, cond][:, :, None, :]
    # M ≥ 0: each bound of M·c takes the M bound that moves it outward.
    bs = _sum_last(
        Iv(
            _dn(np.where(c_lo >= 0.0, m_lo, m_hi) * c_lo),
            _up(np.where(c_hi >= 0.0, m_hi, m_lo) * c_hi),
        )
    )  # (5, npiece, i)
    naive = bs[0]
    mvf = bs[1]
    for ll, dv in enumerate(devs):
        mvf = mvf + bs[2 + ll] * Iv(dv.lo[which][:, None], dv.hi[which][:, None])
    return np.maximum(naive.lo, mvf.lo), np.minimum(naive.hi, mvf.hi)


def _piece_signs(
    polys: Iv, devs: list[Iv], which: Any, cond: Any, a: FloatArray, b: FloatArray
) -> Any:
    """POS, NEG (at an end, for every plant) or UNKNOWN of each piece (``bernstein_bounds``)."""
    lo, hi = bernstein_bounds(polys, devs, which, cond, a, b)
    out = np.full(a.shape[0], UNKNOWN)
    out[(lo > 0.0).all(axis=1)] = POS
    # The first and last Bernstein coefficients are p(a) and p(b).
    out[(hi[:, 0] < 0.0) | (hi[:, -1] < 0.0)] = NEG
    return out


def _u_ranges(
    w_min: float | FloatArray, w_max: float | FloatArray, te_lo: FloatArray, te_hi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """[u_lo, u_hi] ⊇ tan²(ωTe/2) over the band and each box's Te (tan increases there)."""
    x_lo = _dn(_dn(w_min * te_lo) * 0.5)
    x_hi = _up(_up(w_max * te_hi) * 0.5)
    t_lo = _widen(np.array([math.tan(v) for v in x_lo]))[0]
    t_hi = _widen(np.array([math.tan(v) for v in x_hi]))[1]
    t_lo = np.maximum(t_lo, 0.0)
    # ωTe/2 rounded up past the float π/2 (below the true one): no finite bound of tan there.
    t_hi = np.where(x_hi < 0.5 * math.pi, t_hi, np.inf)
    return np.maximum(_dn(t_lo * t_lo), 0.0), _up(t_hi * t_hi)


#: Pieces tested in one array operation: the temporaries stay in cache.
BLOCK = 1024


def _blocks(n: int) -> list[slice]:
    return [slice(i, min(n, i + BLOCK)) for i in range(0, n, BLOCK)]


def box_signs(
    kfp: float | FloatArray,
    bfp: float | FloatArray,
    g: float | FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    todo: NDArray[np.bool_],
    w_min: float | FloatArray,
    w_max: float | FloatArray,
) -> NDArray[np.int_]:
    """The sign of C1, C2, C3 on each box, over the band: POS proven, NEG (negative at some
    u for every plant of the box), UNKNOWN.

    Parameters
    ----------
    kfp, bfp, g : float or numpy.ndarray
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)), shared or one per box.
    lo, hi : numpy.ndarray
        (3, nbox): each box's (mv, bv, te) bounds (kg, N·s/m, s), 0 < lo ≤ hi.
    todo : numpy.ndarray
        (nbox, 3) booleans: the conditions to decide (the others are reported POS).
    w_min, w_max : float or numpy.ndarray
        The band (rad/s), w_max·te < π, shared or one per box.

    Returns
    -------
    numpy.ndarray
        (nbox, 3) of POS, NEG, UNKNOWN.
    """
    out = np.where(todo, UNKNOWN, POS)
    if not todo.any():
        return out
    with np.errstate(all="ignore"):
        polys, devs = coefficients(kfp, bfp, g, lo, hi)
        u_lo, u_hi = _u_ranges(w_min, w_max, lo[2], hi[2])
        # Every (box, condition) to decide is an item, the three conditions side by side.
        boxes_, conds = np.nonzero(todo)
        a, b = u_lo[boxes_], u_hi[boxes_]
        item = np.arange(boxes_.size)
        used = np.ones(boxes_.size, dtype=np.int64)  # pieces tested per item
        neg = np.zeros(boxes_.size, dtype=bool)
        unknown = np.zeros(boxes_.size, dtype=bool)
        for _ in range(U_ROUNDS):
            s = np.concatenate(
                [
                    _piece_signs(polys, devs, boxes_[it], conds[it], a[sl], b[sl])
                    for sl in _blocks(item.size)
                    for it in (item[sl],)
                ]
            )
            neg[item[s == NEG]] = True
            pend = (s == UNKNOWN) & ~neg[item]
            # An item whose next halving would pass its budget of pieces stays undecided.
            used += 2 * np.bincount(item[pend], minlength=boxes_.size)
            over = used > U_PIECES
            unknown |= over & np.isin(np.arange(boxes_.size), item[pend])
            pend &= ~over[item]
            if not pend.any():
                break
            # Halve the undecided pieces: geometrically across decades, else linearly.
            a_u, b_u, it = a[pend], b[pend], item[pend]
            geo = (a_u > 0.0) & (b_u > 4.0 * a_u)
            m = np.where(geo, np.sqrt(a_u * b_u), 0.5 * (a_u + b_u))
            a = np.concatenate([a_u, m])
            b = np.concatenate([m, b_u])
            item = np.concatenate([it, it])
        else:
            unknown[item] = True
        out[boxes_, conds] = np.where(neg, NEG, np.where(unknown, UNKNOWN, POS))
    return out
