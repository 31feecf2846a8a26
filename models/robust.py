"""Certificates with outward-rounded enclosures: delay, operator damping and a plant in a box.

The sign polynomials
--------------------
On z = (1 + jt)/(1 − jt), t = tan(ωTe/2), the delay z^-d = ((1 − jt)/(1 + jt))^d, so every
p_ij of the delayed two-port (``models.fp.admittance``) is rational in t. With h = Kfp·Te/2,
β = (1 − δ)/Bv, g = Gn·Ad/Af, b the operator damping, nv = 1 − jt, dv = (1 − δ) + j(1 + δ)t,
nc = Bfp·t − jh, P = (1 + jt)^d, M = (1 − jt)^d and S = (1 + t²)^d:

    A  = β·nv·(t·P² + g·nc·M²)                       p11     = A/N
    B  = (t·dv + β·nc·nv)·P² + b·β·t·nv·P²           p22/gn  = B/N
    Y  = β·nc·nv·S                                   p12·p21/gn = g·(Y/N)²
    N  = (t·dv + β·nc·nv)·P² + g·nc·dv·M² + b·A

(the loop of ``TRANSMISSION_DELAY``, the damper absorbed at port 1: N is t·dv·P²·Q·(1 + b·p11)).
Since A·B − g·Y² = β·t·nv·P²·N (the determinant of the two-port has a single N), C3's
numerator loses a factor |N|²: with x = A·N̄, y = B·N̄, v = Y·N̄,
Re x·Re y − g·(Re v)² = |N|²·R/2, R = Re(β·t·nv·P²·N̄) + Re(A·B̄) − g·|Y|², and

    C1 = Re(A·N̄)/|N|²,   C2/gn = Re(B·N̄)/|N|²,   C3/gn = R/|N|².

Each numerator is even in t (the coupling has real coefficients): a polynomial in u = t² of
degree 2 + 2d, and R has the factor u (R = 0 at t = 0 identically: C3 touches 0 as ω → 0).
Without delay and damping the closed forms of ``models.llewellyn_poly`` are used instead
(their constant terms are products of positive quantities).

Rigor
-----
Every coefficient is computed in Arb ball arithmetic (python-flint): an enclosure, outward
rounded, of the coefficient for every plant in a parameter box. Positivity on a u-interval
is proven from the Bernstein coefficients of the ball polynomial on it (all > 0: the
polynomial is > 0 on the interval, for every plant of the box), subdividing the interval
where they do not decide. The robust certificate subdivides the parameter box too (branch and
bound) and stops after a budget of boxes: then it is undecided (``certified`` None).

The coefficients of one box are correlated (functions of the same mv, bv, te), and enclosing
each alone loses that: where the plain enclosure does not decide a box, the mean value form
in x = (1 − δ, 1/Bv, Kfp·Te/2) is used, f(box) ⊂ f(x_c) + Σ_l ∂f/∂x_l(box)·(x_l − x_c,l),
carried through the (linear) Taylor shift and Bernstein map of each u-piece
(``BallPolynomial``); the gradients come from forward differentiation in ball arithmetic, of
``llewellyn_coefficients`` without delay and damping and of the delayed two-port's complex
polynomials with them. The two enclosures are intersected.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from flint import acb, acb_poly, arb, arb_mat, arb_poly, ctx

from ._precision import fixed_precision
from ._validate import ValidationError, check_positive
from .llewellyn_poly import (
    LlewellynCertificate,
    _cauchy,
    _horner,
    _real_roots,
    llewellyn_certificate,
    llewellyn_coefficients,
)
from .plant import MAX_DELAY, Plant, resolve_plant
from .robust_float import NEG, POS, box_signs

__all__ = [
    "FP_PARAMETERS",
    "BallPolynomial",
    "RobustCertificate",
    "ball_sign_polynomials",
    "fp_ball_polynomials",
    "general_ball_polynomials",
    "general_certificate",
    "robust_certificate",
    "robust_certificates",
]

#: The plant parameters the FP two-port depends on: τ1 and τ2 enter the nanotranslator N,
#: which the two-port of Eq. 20 does not contain (only the DFF loop and the simulator).
FP_PARAMETERS = ("mv", "bv", "te")
#: Sub-intervals of u a positivity test may split into before it gives up (per polynomial).
U_PIECES = 64
#: The same, per polynomial and parameter box of the branch and bound (a box whose balls are
#: too wide is split rather than its u-interval refined further).
BOX_U_PIECES = 16
#: Boxes the robust certificate may process before it answers "undecided".
MAX_BOXES = 4000
_J = acb(0, 1)


# -- balls ------------------------------------------------------------------------------------
def _ball(lo: float, hi: float) -> arb:
    """An arb enclosing [lo, hi] (outward: one ulp added to the radius)."""
    mid = 0.5 * (lo + hi)
    rad = 0.5 * (hi - lo) + math.ulp(max(abs(lo), abs(hi)))
    return arb(mid, rad)


def _lo(x: arb) -> float:
    """A float ≤ every point of the ball (rounded down)."""
    v = float(x.lower())
    return v if arb(v) <= x.lower() else math.nextafter(v, -math.inf)


def _hi(x: arb) -> float:
    """A float ≥ every point of the ball (rounded up)."""
    v = float(x.upper())
    return v if arb(v) >= x.upper() else math.nextafter(v, math.inf)


# -- the sign polynomials in u, as balls --------------------------------------------------------
def _conj(p: acb_poly) -> acb_poly:
    return acb_poly([c.conjugate() for c in p.coeffs()])


def _re_even(p: acb_poly, n: int) -> list[arb]:
    """Re of the even coefficients of p (t² → u), padded to n; odd ones are 0 by symmetry."""
    cs = p.coeffs()
    if len(cs) > 2 * n - 1:  # pragma: no cover - the degrees are fixed by the derivation
        raise ArithmeticError(f"degree {len(cs) - 1} above the derivation's {2 * n - 2}")
    return [cs[k].real if k < len(cs) else arb(0) for k in range(0, 2 * n, 2)]


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
@fixed_precision
def ball_sign_polynomials(
    kfp: float,
    bfp: float,
    g: float,
    mv: arb,
    bv: arb,
    te: arb,
    delay: int = 0,
    operator_damping: float = 0.0,
) -> tuple[list[list[arb]], list[arb]]:
    """Enclosures of the sign polynomials of C1, C2, C3 in u and of their positive denominator.

    Parameters
    ----------
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).
    mv, bv, te : flint.arb
        Balls of the master's mass (kg), viscous friction (N·s/m) and of Te (s).
    delay : int
        Transmission delay in each direction (samples).
    operator_damping : float
        Lower bound of the operator's Re Zh (N·s/m).

    Returns
    -------
    signs : list of three lists of arb
        Ascending coefficients in u: each has, for every plant of the balls and every u > 0,
        the sign of C1, C2 and C3.
    den : list of arb
        The common positive denominator's coefficients (|N|², or |NQ|² without delay/damping).
    """
    a0 = -((-bv * te / mv).expm1())
    r = 1 / bv
    h = kfp * te / 2
    if delay == 0 and operator_damping == 0.0:
        co = llewellyn_coefficients(a0, r, arb(bfp), h, arb(g))
        return [co["q1"], co["q2"], co["r3"]], co["den"]
    signs, den = _general_numerators(
        _const(a0), _const(r), _const(h), bfp, g, delay, operator_damping
    )
    return signs, den


def _const(x: Any) -> acb_poly:
    return acb_poly([acb(x)])


class _DPoly:
    """A complex polynomial in t with its gradient in three parameters (+ − × and conj)."""

    __slots__ = ("d", "v")

    def __init__(self, v: acb_poly, d: tuple[acb_poly, ...]) -> None:
        self.v = v
        self.d = d

    def __add__(self, o: Any) -> _DPoly:
        if isinstance(o, _DPoly):
            return _DPoly(self.v + o.v, tuple(x + y for x, y in zip(self.d, o.d, strict=True)))
        return _DPoly(self.v + o, self.d)

    __radd__ = __add__

    def __sub__(self, o: Any) -> _DPoly:
        if isinstance(o, _DPoly):
            return _DPoly(self.v - o.v, tuple(x - y for x, y in zip(self.d, o.d, strict=True)))
        return _DPoly(self.v - o, self.d)

    def __rsub__(self, o: Any) -> _DPoly:
        return _DPoly(o - self.v, tuple(-x for x in self.d))

    def __mul__(self, o: Any) -> _DPoly:
        if isinstance(o, _DPoly):
            return _DPoly(
                self.v * o.v, tuple(self.v * y + o.v * x for x, y in zip(self.d, o.d, strict=True))
            )
        return _DPoly(self.v * o, tuple(x * o for x in self.d))

    __rmul__ = __mul__

    def conj(self) -> _DPoly:
        return _DPoly(_conj(self.v), tuple(_conj(x) for x in self.d))


def _cj(p: Any) -> Any:
    return p.conj() if isinstance(p, _DPoly) else _conj(p)


def _even(p: Any, n: int) -> list[Any]:
    """``_re_even`` of a polynomial, or of a _DPoly: (value, gradient) per coefficient."""
    if not isinstance(p, _DPoly):
        return _re_even(p, n)
    vals = _re_even(p.v, n)
    grads = [_re_even(x, n) for x in p.d]
    return [(v, tuple(g[k] for g in grads)) for k, v in enumerate(vals)]


def _general_numerators(
    a0: Any, r: Any, h: Any, bfp: float, g: float, delay: int, bo: float
) -> tuple[list[list[Any]], list[Any]]:
    """The numerators of C1, C2/gn, C3/gn/u and |N|² (see the module's derivation) from the
    constant polynomials a0 = 1 − δ, r = 1/Bv, h = Kfp·Te/2 (``acb_poly`` or ``_DPoly``).

    Returns the even parts' coefficients in u, as complex balls (real parts are the values)
    or, for _DPoly inputs, (value, gradient) pairs of real balls.
    """
    beta = a0 * r
    a1 = 2 - a0
    t = acb_poly([0, 1])
    nv = acb_poly([1, -_J])
    dv = a0 + a1 * acb_poly([0, _J])
    nc = h * acb_poly([-_J]) + bfp * t
    pp = acb_poly([1, _J]) ** (2 * delay) if delay else acb_poly([1])
    mm = acb_poly([1, -_J]) ** (2 * delay) if delay else acb_poly([1])
    ss = acb_poly([1, 0, 1]) ** delay if delay else acb_poly([1])
    a_ = beta * nv * (t * pp + g * nc * mm)
    base = (t * dv + beta * nc * nv) * pp
    btp = beta * t * nv * pp
    b_ = base + bo * btp
    y_ = beta * nc * nv * ss
    n_ = base + g * nc * dv * mm + bo * a_
    nb = _cj(n_)
    n = 3 + 2 * delay  # coefficients in u of every numerator (degree 2 + 2d)
    p1 = _even(a_ * nb, n)
    p2 = _even(b_ * nb, n)
    rr = _even(btp * nb + a_ * _cj(b_) - g * (y_ * _cj(y_)), n)
    den = _even(n_ * nb, n)
    return [p1, p2, rr[1:]], den  # R = u·R′: its constant term is 0 identically


@fixed_precision
def general_ball_polynomials(
    kfp: float, bfp: float, g: float, mv: arb, bv: arb, te: arb, delay: int, bo: float
) -> list[BallPolynomial]:
    """The sign polynomials with delay or damping over a box of plants, with the mean value
    form in (a0, 1/Bv, Kfp·Te/2) (``BallPolynomial``), like ``fp_ball_polynomials``."""
    x = (-((-bv * te / mv).expm1()), 1 / bv, kfp * te / 2)
    zero, one = acb_poly([0]), acb_poly([1])
    units = ((one, zero, zero), (zero, one, zero), (zero, zero, one))
    duals = [_DPoly(_const(v), u) for v, u in zip(x, units, strict=True)]
    signs, _ = _general_numerators(duals[0], duals[1], duals[2], bfp, g, delay, bo)
    mids = [arb(v.mid()) for v in x]
    centre, _ = _general_numerators(
        _const(mids[0]), _const(mids[1]), _const(mids[2]), bfp, g, delay, bo
    )
    dev = tuple(v - m for v, m in zip(x, mids, strict=True))
    out = []
    for dual, cen in zip(signs, centre, strict=True):
        out.append(
            BallPolynomial(
                coeffs=[v for v, _ in dual],
                centre=list(cen),
                grads=[gr for _, gr in dual],
                dev=dev,
            )
        )
    return out


class _Dual:
    """An arb with its gradient in three variables (forward differentiation, + − × only)."""

    __slots__ = ("d", "v")

    def __init__(self, v: Any, d: tuple[Any, ...]) -> None:
        self.v = v
        self.d = d

    @staticmethod
    def lift(x: Any) -> _Dual:
        if isinstance(x, _Dual):
            return x
        z = arb(0)
        return _Dual(arb(x), (z, z, z))

    def __add__(self, o: Any) -> _Dual:
        if not isinstance(o, _Dual):
            return _Dual(self.v + o, self.d)
        a, b = self.d, o.d
        return _Dual(self.v + o.v, (a[0] + b[0], a[1] + b[1], a[2] + b[2]))

    __radd__ = __add__

    def __sub__(self, o: Any) -> _Dual:
        if not isinstance(o, _Dual):
            return _Dual(self.v - o, self.d)
        a, b = self.d, o.d
        return _Dual(self.v - o.v, (a[0] - b[0], a[1] - b[1], a[2] - b[2]))

    def __rsub__(self, o: Any) -> _Dual:
        a = self.d
        return _Dual(o - self.v, (-a[0], -a[1], -a[2]))

    def __mul__(self, o: Any) -> _Dual:
        a = self.d
        if not isinstance(o, _Dual):
            return _Dual(self.v * o, (a[0] * o, a[1] * o, a[2] * o))
        x, y, b = self.v, o.v, o.d
        return _Dual(x * y, (x * b[0] + y * a[0], x * b[1] + y * a[1], x * b[2] + y * a[2]))

    __rmul__ = __mul__


@fixed_precision
def fp_ball_polynomials(
    kfp: float, bfp: float, g: float, mv: arb, bv: arb, te: arb
) -> list[BallPolynomial]:
    """The sign polynomials of C1, C2, C3 (no delay, no damping) over a box of plants, with
    the mean value form in (a0, 1/Bv, Kfp·Te/2) (``BallPolynomial``).

    Parameters
    ----------
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).
    mv, bv, te : flint.arb
        Balls of Mv (kg), Bv (N·s/m), Te (s).

    Returns
    -------
    list of BallPolynomial
        q1, q2 and r3 of ``models.llewellyn_poly`` (C3 ∝ u·r3), ascending in u.
    """
    x = (-((-bv * te / mv).expm1()), 1 / bv, kfp * te / 2)
    b_, g_ = arb(bfp), arb(g)
    z, one = arb(0), arb(1)
    units = ((one, z, z), (z, one, z), (z, z, one))
    dual = llewellyn_coefficients(
        _Dual(x[0], units[0]),
        _Dual(x[1], units[1]),
        _Dual.lift(b_),
        _Dual(x[2], units[2]),
        _Dual.lift(g_),
    )
    mids = [arb(v.mid()) for v in x]
    centre = llewellyn_coefficients(mids[0], mids[1], b_, mids[2], g_)
    dev = tuple(v - m for v, m in zip(x, mids, strict=True))
    out = []
    for name in ("q1", "q2", "r3"):
        ds = [_Dual.lift(c) for c in dual[name]]
        out.append(
            BallPolynomial(
                coeffs=[d.v for d in ds],
                centre=[arb(c) for c in centre[name]],
                grads=[d.d for d in ds],
                dev=dev,
            )
        )
    return out


# -- positivity of a ball polynomial on an interval ------------------------------------------------
_POS, _NEG, _UNKNOWN = 1, -1, 0


#: By (degree, working precision): a ball's radius depends on the precision it was made at,
#: and a matrix made at 424 bits would narrow every later 53-bit certificate (history).
_RATIO_MATS: dict[tuple[int, int], arb_mat] = {}


def _ratio_mat(n: int) -> arb_mat:
    """R with b = R·q: R_ik = C(i,k)/C(n,k) for k ≤ i (exact rationals as balls)."""
    key = (n, ctx.prec)
    m = _RATIO_MATS.get(key)
    if m is None:
        m = _RATIO_MATS[key] = arb_mat(
            [
                [arb(math.comb(i, k)) / math.comb(n, k) if k <= i else 0 for k in range(n + 1)]
                for i in range(n + 1)
            ]
        )
    return m


@dataclass(frozen=True)
class BallPolynomial:
    """A polynomial in u whose coefficients depend on parameters x in a box, enclosed twice.

    ``coeffs`` enclose each coefficient over the box; ``centre`` at the box's centre; ``grads``
    enclose each coefficient's gradient over the box and ``dev`` = box − centre. A linear
    form Σ w_j·c_j (a value, a Bernstein coefficient) is then enclosed both naively and by
    the mean value form Σ w_j·centre_j + Σ_l (Σ_j w_j·∂c_j/∂x_l)·dev_l, which keeps the
    correlation between coefficients (they depend on the same parameters); the two are
    intersected.
    """

    coeffs: list[arb]
    centre: list[arb] | None = None
    grads: list[tuple[arb, ...]] | None = None
    dev: tuple[arb, ...] | None = None

    def linear(self, w: list[arb]) -> arb:
        """An enclosure of Σ w_j·c_j over the box."""
        naive = sum((wj * cj for wj, cj in zip(w, self.coeffs, strict=False)), arb(0))
        if self.centre is None or self.grads is None or self.dev is None:
            return naive
        mvf = sum((wj * cj for wj, cj in zip(w, self.centre, strict=False)), arb(0))
        for ll, dv in enumerate(self.dev):
            mvf += sum((wj * g[ll] for wj, g in zip(w, self.grads, strict=False)), arb(0)) * dv
        return _intersect(naive, mvf)


def _intersect(x: arb, y: arb) -> arb:
    """The intersection of two enclosures of one quantity (outward-rounded)."""
    lo = max(float(x.lower()), float(y.lower()))
    hi = min(float(x.upper()), float(y.upper()))
    if not lo <= hi:  # NaN, or (impossible for true enclosures) disjoint: keep the first
        return x
    return _ball(math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf))


def _as_poly(c: list[arb] | BallPolynomial) -> BallPolynomial:
    return c if isinstance(c, BallPolynomial) else BallPolynomial(list(c))


def _bernstein(poly: BallPolynomial, a: float, b: float) -> tuple[int, float]:
    """Sign of p on [a, b] from its Bernstein coefficients: (+1, nan) > 0 there, (−1, u) < 0 at
    u (an end or the middle), (0, nan) undecided.

    With u = a + (b − a)·x, q(x) = p(u) (the Taylor shift, in ball arithmetic) and the
    Bernstein coefficients are b_i = Σ_{k ≤ i} C(i,k)/C(n,k)·q_k; the first and last are p(a)
    and p(b). Both maps are linear in p's coefficients, so a ``BallPolynomial``'s mean value
    form goes through them column by column.
    """
    n = len(poly.coeffs) - 1
    shift = arb_poly([arb(a), arb(b) - arb(a)])  # u = a + (b − a)·x

    def taylor(c: list[arb]) -> list[arb]:
        q = arb_poly(c)(shift).coeffs()
        return q + [arb(0)] * (n + 1 - len(q))

    cols = [poly.coeffs]
    mvf = poly.centre is not None and poly.grads is not None and poly.dev is not None
    if mvf:
        assert poly.centre is not None and poly.grads is not None and poly.dev is not None
        cols.append(poly.centre)
        cols.extend([g[ll] for g in poly.grads] for ll in range(len(poly.dev)))
    qs = [taylor(c) for c in cols]
    prod = _ratio_mat(n) * arb_mat([list(r) for r in zip(*qs, strict=True)])
    bs = [prod[i, 0] for i in range(n + 1)]
    if mvf:
        assert poly.dev is not None
        for i in range(n + 1):
            m = prod[i, 1]
            for ll, dv in enumerate(poly.dev):
                m += prod[i, 2 + ll] * dv
            bs[i] = _intersect(bs[i], m)
    if bs[0] < 0:
        return _NEG, a
    if bs[n] < 0:
        return _NEG, b
    if all(x > 0 for x in bs):
        return _POS, math.nan
    u_mid = 0.5 * (a + b)
    mm = arb(u_mid)
    if poly.linear([mm**j for j in range(n + 1)]) < 0:
        return _NEG, u_mid
    return _UNKNOWN, math.nan


@fixed_precision
def positive_on(
    c: list[arb] | BallPolynomial, a: float, b: float, pieces: int = U_PIECES
) -> tuple[int, float]:
    """Whether the ball polynomial ``c`` (ascending in u) is > 0 on [a, b] for every point of
    its coefficients: (+1, nan) proven, (−1, u) negative at u for every point, (0, nan)
    undecided within ``pieces`` sub-intervals (split geometrically across decades).
    """
    poly = _as_poly(c)
    stack = [(a, b)]
    used = 0
    while stack:
        lo, hi = stack.pop()
        used += 1
        s, u = _bernstein(poly, lo, hi)
        if s == _NEG:
            return _NEG, u
        if s == _POS:
            continue
        if used + len(stack) + 2 > pieces:
            return _UNKNOWN, math.nan
        m = math.sqrt(lo * hi) if lo > 0.0 and hi > 4.0 * lo else 0.5 * (lo + hi)
        stack.extend([(m, hi), (lo, m)])
    return _POS, math.nan


def _u_range(w_min: float, w_max: float, te_lo: float, te_hi: float) -> tuple[float, float]:
    """[u_lo, u_hi] enclosing tan²(ωTe/2) for ω in [w_min, w_max] and Te in [te_lo, te_hi]."""
    lo = (arb(w_min) * arb(te_lo) / 2).tan() ** 2
    hi = (arb(w_max) * arb(te_hi) / 2).tan() ** 2
    return max(0.0, _lo(lo)), _hi(hi)


# -- the nominal certificate with delay and damping ---------------------------------------------
def _check(delay: int, operator_damping: float) -> tuple[int, float]:
    if isinstance(delay, bool) or not isinstance(delay, int | np.integer):
        raise ValidationError("delay", f"must be an integer (samples), got {delay!r}")
    if not 0 <= int(delay) <= MAX_DELAY:
        raise ValidationError("delay", f"must be in [0, {MAX_DELAY}] (samples), got {delay!r}")
    b = check_positive("operator_damping", operator_damping, allow_zero=True)
    return int(delay), b


def _first_failure_u(c: list[float], lo: float, hi: float) -> float | None:
    """First u in [lo, hi] where the float polynomial turns negative (None: none found).

    Raises ``ArithmeticError`` where floats cannot carry it (overflow at a large u).
    """
    while len(c) > 1 and c[-1] == 0.0:
        c = c[:-1]
    if _horner(c, lo) < 0.0:
        return lo
    top = hi if math.isfinite(hi) else max(_cauchy(c), 2.0 * max(lo, 1.0))
    if not math.isfinite(top) or not all(math.isfinite(x) for x in c):
        raise ArithmeticError("the polynomial's scale is beyond floating point")
    for x in _real_roots(c, lo, top):
        after = _horner(c, x * (1.0 + 1e-9))
        if not math.isfinite(after):
            raise ArithmeticError("the polynomial's value is beyond floating point")
        if after < 0.0:
            return x
    return None


# Not factored: llewellyn_certificate's signature spelled out, with delay and damping.
@fixed_precision
def general_certificate(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant | None = None,
    w_min: float = 1e-3,
    w_max: float | None = None,
    w_limit: float | None = None,
    *,
    delay: int | None = None,
    operator_damping: float = 0.0,
) -> LlewellynCertificate:
    """Llewellyn's conditions of the delayed, damped two-port on [w_min, w_max], proven.

    Without delay and damping it is ``llewellyn_certificate`` (the same object). Otherwise
    the sign polynomials are enclosed in ball arithmetic (``ball_sign_polynomials`` on a
    point plant) and their positivity on the band's u-interval proven from Bernstein
    coefficients; a sign they cannot decide falls back to the dense grid of the two-port
    (method "grid": it samples the first failure and never certifies). ``w_c``, the first
    failure up to ``w_limit``, is the first sign change of the polynomials' midpoints (to
    ~1e-12 relative), or, where floats cannot follow the polynomials up to π/Te (long
    delays), the dense grid's first failure refined by bisection.

    Parameters
    ----------
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).
    plant : Plant, optional
        Devices and Te; None: the paper's.
    w_min, w_max, w_limit : float
        The band (rad/s; w_max None: π/Te) and where the search for w_c stops (None: π/Te).
    delay : int, optional
        Transmission delay in each direction (samples); None: ``plant.delay``.
    operator_damping : float
        Lower bound of the operator's Re Zh (N·s/m, ≥ 0).

    Returns
    -------
    LlewellynCertificate
        ``method`` "exact" (proven by enclosures) or "grid" (not certified).
    """
    p = resolve_plant(plant)
    nd, bo = _check(p.delay if delay is None else delay, operator_damping)
    if nd == 0 and bo == 0.0:
        return llewellyn_certificate(kfp, bfp, g, p, w_min, w_max, w_limit)
    k, b, gg = check_positive("kfp", kfp), check_positive("bfp", bfp), check_positive("g", g)
    hi_w = p.nyquist if w_max is None else check_positive("w_max", w_max)
    lo_w = check_positive("w_min", w_min)
    if lo_w >= hi_w:
        raise ValidationError("w_min", f"must be < w_max ({hi_w!r} rad/s), got {lo_w!r}")
    lim = p.nyquist if w_limit is None else check_positive("w_limit", w_limit)
    if lim < hi_w:
        raise ValidationError("w_limit", f"must be >= w_max ({hi_w!r} rad/s), got {lim!r}")
    signs, _ = ball_sign_polynomials(k, b, gg, arb(p.mv), arb(p.bv), arb(p.te), nd, bo)
    u_lo, u_hi = _u_range(lo_w, min(hi_w, p.nyquist * (1 - 1e-12)), p.te, p.te)
    verdicts = [positive_on(c, u_lo, u_hi, 4 * U_PIECES)[0] for c in signs]
    u_lim = math.inf if lim >= p.nyquist * (1 - 1e-13) else (math.tan(0.5 * lim * p.te)) ** 2
    first, which = math.inf, None
    try:
        for i, c in enumerate(signs, 1):
            u = _first_failure_u([float(x.mid()) for x in c], u_lo, u_lim)
            if u is not None and u < first:
                first, which = u, i
    except (ArithmeticError, ValueError):
        # Floats cannot follow the polynomials up to π/Te (a long delay): w_c from the grid.
        grid = _grid(k, b, gg, p, lo_w, hi_w, lim, nd, bo)
        first, which = math.inf, grid.condition
        w_c = grid.w_c
    else:
        w_c = None
        if which is not None:
            w_c = lo_w if first <= u_lo else 2 * math.atan(math.sqrt(first)) / p.te
    if all(v == _POS for v in verdicts):
        if w_c is not None and w_c <= hi_w:
            w_c = None  # the proof wins over the midpoint's rounding: no failure on the band
        return LlewellynCertificate(True, w_c, which if w_c is not None else None, "exact")
    if any(v == _NEG for v in verdicts):
        if w_c is None or w_c > hi_w:  # the floats missed the proven failure: the grid finds it
            grid = _grid(k, b, gg, p, lo_w, hi_w, lim, nd, bo)
            w_c, which = grid.w_c, grid.condition
        return LlewellynCertificate(False, w_c, which, "exact")
    return _grid(k, b, gg, p, lo_w, hi_w, lim, nd, bo)


def _grid(
    k: float, b: float, g: float, p: Plant, lo: float, hi: float, lim: float, nd: int, bo: float
) -> LlewellynCertificate:
    from .fp import llewellyn_normalized  # late: models.fp imports the polynomial module

    top = min(lim, p.nyquist * (1.0 - 1e-12))
    n = max(64, math.ceil(2000 * math.log10(top / lo)) + 1)
    w = np.exp(np.linspace(math.log(lo), math.log(top), n))
    c = np.stack(llewellyn_normalized(k, b, g, w, p, delay=nd, operator_damping=bo))
    bad = np.flatnonzero((c < 0.0).any(axis=0))
    if bad.size == 0:
        return LlewellynCertificate(False, None, None, "grid")  # samples: no proof
    i = int(bad[0])
    which = int(np.flatnonzero(c[:, i] < 0.0)[0]) + 1
    if i == 0:
        return LlewellynCertificate(False, lo, which, "grid")
    a_, b_ = float(w[i - 1]), float(w[i])
    while b_ - a_ > 1e-12 * a_:  # bisection to the sign change
        m = math.sqrt(a_ * b_)
        cm = llewellyn_normalized(k, b, g, [m], p, delay=nd, operator_damping=bo)
        if any(float(x[0]) < 0.0 for x in cm):
            b_ = m
        else:
            a_ = m
    return LlewellynCertificate(False, b_, which, "grid")  # the first failure, sampled


# -- the robust certificate ------------------------------------------------------------------
@dataclass
class RobustCertificate:
    """Llewellyn's conditions proven for every plant of a box and every ω of the band.

    Attributes
    ----------
    certified : bool or None
        True: proven on the whole box (never a false true); False: a counterexample, confirmed
        by the exact certificate of its plant; None: undecided within the budget of boxes.
    method : str
        How it was decided, in words.
    boxes : int
        Parameter boxes processed (count).
    worst : dict
        The smallest margin found: plant {mv (kg), bv (N·s/m), tau1, tau2, te (s)}, ``w``
        (rad/s), ``condition`` (1, 2, 3) and ``value`` (C1, C2 in m/(N·s), C3 in m²/(N·s)²).
    counterexample : dict or None
        Same fields, a plant of the box and an ω of the band where the condition is < 0.
    """

    certified: bool | None
    method: str
    boxes: int
    worst: dict[str, Any] | None = None
    counterexample: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready form (``stability.robust``)."""
        return {
            "certified": self.certified,
            "method": self.method,
            "boxes": self.boxes,
            "worst": self.worst,
            "counterexample": self.counterexample,
        }


def _plant_at(nominal: Plant, values: dict[str, float]) -> Plant:
    return Plant(
        mv=values.get("mv", nominal.mv),
        bv=values.get("bv", nominal.bv),
        tau1=nominal.tau1,
        tau2=nominal.tau2,
        te=values.get("te", nominal.te),
        delay=nominal.delay,
    )


def _conditions_at(
    k: float, b: float, g: float, gn: float, p: Plant, w: np.ndarray, nd: int, bo: float
) -> np.ndarray:
    from .fp import llewellyn_normalized

    c1, c2n, c3n = llewellyn_normalized(k, b, g, w, p, delay=nd, operator_damping=bo)
    return np.stack([c1, gn * c2n, gn * c3n])


def _point(p: Plant, w: float, cond: int, value: float) -> dict[str, Any]:
    return {
        "mv": p.mv,
        "bv": p.bv,
        "tau1": p.tau1,
        "tau2": p.tau2,
        "te": p.te,
        "w": w,
        "condition": cond,
        "value": value,
    }


def _scan(
    k: float,
    b: float,
    g: float,
    gn: float,
    p: Plant,
    w_min: float,
    w_max: float,
    nd: int,
    bo: float,
) -> tuple[int, float, float, float]:
    """The smallest condition on a grid of the band, relative to its largest magnitude there
    (C3 divided by u first): (condition, w, value, relative value).
    """
    w = np.geomspace(w_min, w_max, 257)
    c = _conditions_at(k, b, g, gn, p, w, nd, bo)
    # C3 touches 0 as ω → 0 (like u = tan²(ωTe/2)) for every gain: compared as C3/u.
    shaped = c / np.stack([np.ones_like(w), np.ones_like(w), np.tan(0.5 * w * p.te) ** 2])
    scale = np.max(np.abs(shaped), axis=1)
    rel = shaped / np.where(scale > 0.0, scale, 1.0)[:, None]
    i, j = np.unravel_index(int(np.argmin(rel)), rel.shape)
    return int(i) + 1, float(w[j]), float(c[i, j]), float(rel[i, j])


@fixed_precision
def robust_certificate(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant | None,
    box: dict[str, tuple[float, float]],
    w_min: float,
    w_max: float,
    *,
    gn: float = 1.0,
    delay: int | None = None,
    operator_damping: float = 0.0,
    max_boxes: int = MAX_BOXES,
) -> RobustCertificate:
    """Prove Llewellyn's conditions of FP gains for every plant in a box and ω in the band.

    Branch and bound over the parameters the FP two-port depends on (``FP_PARAMETERS``:
    mv, bv, te; τ1 and τ2 are not in it, so their intervals cannot change the verdict):
    the corners and the centre first, each through the exact nominal certificate (a failure
    there is a confirmed counterexample); then, box by box, enclosures of the sign
    polynomials' coefficients (``ball_sign_polynomials``) and their Bernstein positivity on
    the u-interval of the band over the box's te range; a box that does not decide is split
    along its widest relative side. After ``max_boxes`` boxes the answer is undecided.

    Parameters
    ----------
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).
    plant : Plant or None
        The nominal plant (its τ1, τ2 and delay are used; None: the paper's).
    box : dict
        ``{name: (min, max)}`` for names of ``models.uncertainty.PARAMETERS``; a missing name
        is the nominal value.
    w_min, w_max : float
        The band (rad/s), w_max < π/te_max.
    gn : float
        Gn (m/(N·s)), to report C2 and C3 in their units (1: the normalized C2/gn, C3/gn).
    delay : int, optional
        Transmission delay in each direction (samples); None: ``plant.delay``.
    operator_damping : float
        Lower bound of the operator's Re Zh (N·s/m).
    max_boxes : int
        Budget of boxes (count).

    Returns
    -------
    RobustCertificate
    """
    return _finish([_begin(dict(locals()))])[0]  # locals(): the arguments, by name


@fixed_precision
def robust_certificates(requests: Sequence[Mapping[str, Any]]) -> list[RobustCertificate]:
    """``robust_certificate`` of each request (its arguments by name), the branch and bounds
    of those without delay and damping run together: the same answers, bit for bit, as one
    by one, in less time (a sweep's cases share each generation's array operations).

    Parameters
    ----------
    requests : sequence of mapping
        Keyword arguments of ``robust_certificate`` (``kfp``, ``bfp``, ``g``, ``plant``,
        ``box``, ``w_min``, ``w_max`` and the optional ones).

    Returns
    -------
    list of RobustCertificate
        In the requests' order.
    """
    sig = inspect.signature(robust_certificate)
    started = []
    for r in requests:
        bound = sig.bind(**r)
        bound.apply_defaults()
        started.append(_begin(bound.arguments))
    return _finish(started)


def _finish(started: list[RobustCertificate | _Search]) -> list[RobustCertificate]:
    """The answers, the searches run to their ends together."""
    _run([x for x in started if isinstance(x, _Search)])
    out = []
    for x in started:
        if isinstance(x, _Search):
            assert x.result is not None
            out.append(x.result)
        else:
            out.append(x)
    return out


def _begin(a: dict[str, Any]) -> RobustCertificate | _Search:
    """``robust_certificate`` of the arguments ``a`` up to its batched branch and bound (then a
    ``_Search``)."""
    kfp, bfp, g, plant, box = a["kfp"], a["bfp"], a["g"], a["plant"], a["box"]
    w_min, w_max, gn, delay = a["w_min"], a["w_max"], a["gn"], a["delay"]
    operator_damping, max_boxes = a["operator_damping"], a["max_boxes"]
    p0 = resolve_plant(plant)
    nd, bo = _check(p0.delay if delay is None else delay, operator_damping)
    k, b, gg = check_positive("kfp", kfp), check_positive("bfp", bfp), check_positive("g", g)
    gn = check_positive("gn", gn)
    lo_w, hi_w = check_positive("w_min", w_min), check_positive("w_max", w_max)
    if lo_w >= hi_w:
        raise ValidationError("w_min", f"must be < w_max ({hi_w!r} rad/s), got {lo_w!r}")
    full = {
        n: (float(getattr(p0, n)), float(getattr(p0, n)))
        for n in ("mv", "bv", "tau1", "tau2", "te")
    }
    for name, iv in box.items():
        if name not in full:
            raise ValidationError(name, f"unknown parameter (allowed: {', '.join(full)})")
        lo_v, hi_v = float(iv[0]), float(iv[1])
        if not (0.0 < lo_v <= hi_v and math.isfinite(hi_v)):
            raise ValidationError(name, f"must be [min, max] with 0 < min <= max, got {iv!r}")
        full[name] = (lo_v, hi_v)
    if not hi_w < math.pi / full["te"][1]:
        raise ValidationError("te", "the band's top must stay below pi/te_max")
    dims = [n for n in FP_PARAMETERS if full[n][1] > full[n][0]]
    method = (
        "branch and bound over (mv, bv, te) with Arb ball enclosures of the Llewellyn sign "
        "polynomials in u = tan²(ωTe/2) and Bernstein positivity on the band's u-interval; "
        "tau1 and tau2 are not in the FP two-port (reported at their nominal values)"
    )
    if nd:
        method += f"; delay {nd} samples each way"
    if bo:
        method += f"; operator damping {bo!r} N·s/m absorbed at port 1"

    def cert_of(values: dict[str, float]) -> tuple[Plant, LlewellynCertificate]:
        pp = _plant_at(p0, values)
        return pp, general_certificate(k, b, gg, pp, lo_w, hi_w, delay=nd, operator_damping=bo)

    # Corners and centre: cheap, and where a failure usually shows first.
    samples: list[dict[str, float]] = [{n: 0.5 * (full[n][0] + full[n][1]) for n in dims}]
    for bits in range(2 ** len(dims)):
        samples.append({n: full[n][(bits >> i) & 1] for i, n in enumerate(dims)})
    worst: dict[str, Any] | None = None
    worst_rel = math.inf
    for values in samples:
        pp, c = cert_of(values)
        if not c.certified:
            ce = _counterexample(k, b, gg, gn, pp, c, lo_w, hi_w, nd, bo)
            if ce is not None:
                return RobustCertificate(False, method, 0, ce, ce)
        i, w, v, rel = _scan(k, b, gg, gn, pp, lo_w, hi_w, nd, bo)
        if rel < worst_rel:
            worst_rel, worst = rel, _point(pp, w, i, v)
    if nd == 0 and bo == 0.0:
        return _Search((k, b, gg), full, (lo_w, hi_w), max_boxes, method, worst, cert_of, gn)
    # Each box carries the conditions already proven on a box containing it (they hold on
    # every sub-box: a subset of plants and of the u-interval).
    queue: list[tuple[dict[str, tuple[float, float]], frozenset[int]]] = [
        ({n: full[n] for n in FP_PARAMETERS}, frozenset())
    ]
    boxes = 0
    while queue:
        if boxes >= max_boxes:
            return RobustCertificate(
                None, method + f"; undecided after {boxes} boxes", boxes, worst, None
            )
        bx, proven = queue.pop()
        boxes += 1
        balls = {n: _ball(*bx[n]) for n in FP_PARAMETERS}
        signs = ball_sign_polynomials(k, b, gg, balls["mv"], balls["bv"], balls["te"], nd, bo)[0]
        mean_value: list[BallPolynomial] | None = None
        u_lo, u_hi = _u_range(lo_w, hi_w, bx["te"][0], bx["te"][1])
        split = False
        done = set(proven)
        for i in (2, 0, 1):  # C3 first: the condition that fails first on a band
            if i in done:
                continue
            s, _u = positive_on(signs[i], u_lo, u_hi, BOX_U_PIECES)
            if s == _UNKNOWN:
                # The naive enclosure is cheap; the mean value form, tighter, decides more.
                if mean_value is None:
                    mv_, bv_, te_ = balls["mv"], balls["bv"], balls["te"]
                    mean_value = (
                        fp_ball_polynomials(k, b, gg, mv_, bv_, te_)
                        if nd == 0 and bo == 0.0
                        else general_ball_polynomials(k, b, gg, mv_, bv_, te_, nd, bo)
                    )
                s, _u = positive_on(mean_value[i], u_lo, u_hi, BOX_U_PIECES)
            if s == _POS:
                done.add(i)
                continue
            if s == _NEG:
                # Negative at _u for every plant of the box: its centre is a candidate.
                centre = {n: 0.5 * (bx[n][0] + bx[n][1]) for n in FP_PARAMETERS}
                pp, cc = cert_of(centre)
                if not cc.certified:
                    ce = _counterexample(k, b, gg, gn, pp, cc, lo_w, hi_w, nd, bo)
                    if ce is not None:
                        return RobustCertificate(False, method, boxes, ce, ce)
            split = True
            break
        if split:
            widths = {n: (bx[n][1] - bx[n][0]) / max(abs(bx[n][0]), 1e-300) for n in FP_PARAMETERS}
            n = max(widths, key=lambda x: widths[x])
            if widths[n] <= 1e-12:
                return RobustCertificate(
                    None, method + "; undecided: a box shrank to a point", boxes, worst, None
                )
            lo, hi = bx[n]
            m = 0.5 * (lo + hi)
            keep = frozenset(done)
            queue.append(({**bx, n: (m, hi)}, keep))
            queue.append(({**bx, n: (lo, m)}, keep))
    return RobustCertificate(True, method, boxes, worst, None)


#: How a box the batched test does not decide is split: halved along every side at least
#: this fraction as wide (relatively) as its widest.
SPLIT_RATIO = 0.5
#: Halvings of the next generation where a generation decided none of its boxes.
SPLIT_TWICE = 2


class _Search:
    """One branch and bound without delay and damping, a generation of boxes at a time
    (``models.robust_float``: float64 intervals, outward rounded), in a fixed order. Several
    run side by side in one ``box_signs`` call (``_run``): each box is decided by its own
    elementwise operations, so a search's answer is the same alone or with others."""

    def __init__(
        self,
        gains: tuple[float, float, float],
        full: dict[str, tuple[float, float]],
        band: tuple[float, float],
        max_boxes: int,
        method: str,
        worst: dict[str, Any] | None,
        cert_of: Any,
        gn: float,
    ) -> None:
        self.gains, self.band, self.max_boxes, self.gn = gains, band, max_boxes, gn
        self.method = method + "; boxes decided in batches of float64 intervals rounded outward"
        self.worst, self.cert_of = worst, cert_of
        self.lo = np.array([[full[n][0]] for n in FP_PARAMETERS])
        self.hi = np.array([[full[n][1]] for n in FP_PARAMETERS])
        self.todo = np.ones((1, 3), dtype=bool)
        self.boxes = 0
        self.over = False
        self.result: RobustCertificate | None = None

    def _undecided(self, why: str) -> None:
        self.result = RobustCertificate(None, self.method + why, self.boxes, self.worst, None)

    def begin(self) -> bool:
        """This generation's boxes, cut to the budget; False when the search has ended."""
        if self.result is not None:
            return False
        room = self.max_boxes - self.boxes
        if room <= 0:
            self._undecided(f"; undecided after {self.boxes} boxes")
            return False
        self.over = self.lo.shape[1] > room
        if self.over:
            self.lo, self.hi, self.todo = self.lo[:, :room], self.hi[:, :room], self.todo[:room]
        self.boxes += self.lo.shape[1]
        return True

    def advance(self, signs: Any) -> None:
        """Take this generation's verdicts (``box_signs``): end, or the next generation."""
        lo, hi = self.lo, self.hi
        k, b, g = self.gains
        lo_w, hi_w = self.band
        for j in np.flatnonzero((signs == NEG).any(axis=1)):
            # Negative at some u for every plant of the box: its centre is a candidate.
            centre = {n: 0.5 * (lo[i, j] + hi[i, j]) for i, n in enumerate(FP_PARAMETERS)}
            pp, cc = self.cert_of(centre)
            if not cc.certified:
                ce = _counterexample(k, b, g, self.gn, pp, cc, lo_w, hi_w, 0, 0.0)
                if ce is not None:
                    self.result = RobustCertificate(False, self.method, self.boxes, ce, ce)
                    return
        open_ = np.flatnonzero((signs != POS).any(axis=1))
        if open_.size == 0 and not self.over:
            self.result = RobustCertificate(True, self.method, self.boxes, self.worst, None)
            return
        if self.over or open_.size == 0:
            self._undecided(f"; undecided after {self.boxes} boxes")
            return
        lo, hi = lo[:, open_], hi[:, open_]
        todo = signs[open_] != POS
        rel = (hi - lo) / np.maximum(np.abs(lo), 1e-300)
        widest = rel.max(axis=0)
        if (widest <= 1e-12).any():
            self._undecided("; undecided: a box shrank to a point")
            return
        cut = rel >= SPLIT_RATIO * widest  # (3, nbox): the sides each box is halved along
        # Where no box of a generation was decided, the next is split twice as finely: fewer
        # generations (each costs about the same, whatever its size).
        for _ in range(SPLIT_TWICE if open_.size == signs.shape[0] else 1):
            lo, hi, todo, cut = _halve(lo, hi, todo, cut)
        self.lo, self.hi, self.todo = lo, hi, todo


def _run(searches: list[_Search]) -> None:
    """Run the searches to their ends, each generation of all of them in one batch."""
    while True:
        live = [x for x in searches if x.begin()]
        if not live:
            return
        sizes = [x.lo.shape[1] for x in live]
        # Each box carries its search's gains and band.
        k, b, g, w_lo, w_hi = (
            np.repeat(np.array(v), sizes)
            for v in zip(*(x.gains + x.band for x in live), strict=True)
        )
        signs = box_signs(
            k,
            b,
            g,
            np.concatenate([x.lo for x in live], axis=1),
            np.concatenate([x.hi for x in live], axis=1),
            np.concatenate([x.todo for x in live]),
            w_lo,
            w_hi,
        )
        start = 0
        for x, n in zip(live, sizes, strict=True):
            x.advance(signs[start : start + n])
            start += n


def _halve(lo: Any, hi: Any, todo: Any, cut: Any) -> tuple[Any, Any, Any, Any]:
    """Each box (columns of ``lo``, ``hi``) halved along the sides ``cut`` marks."""
    for i in range(3):
        m = 0.5 * (lo[i] + hi[i])
        c = cut[i]
        idx = np.flatnonzero(c)
        n0 = c.size
        lo = np.concatenate([lo, lo[:, idx]], axis=1)
        hi = np.concatenate([hi, hi[:, idx]], axis=1)
        hi[i, idx] = m[idx]
        lo[i, n0:] = m[idx]
        todo = np.concatenate([todo, todo[idx]])
        cut = np.concatenate([cut, cut[:, idx]], axis=1)
    return lo, hi, todo, cut


def _counterexample(
    k: float,
    b: float,
    g: float,
    gn: float,
    p: Plant,
    cert: LlewellynCertificate,
    lo: float,
    hi: float,
    nd: int,
    bo: float,
) -> dict[str, Any] | None:
    """A plant and an ω of the band where a condition is < 0, from a failed certificate of that
    plant (None if no such ω is found: the failure is then not reported as a counterexample).
    """
    start = lo if cert.w_c is None else max(lo, cert.w_c)
    w = np.unique(
        np.concatenate([np.geomspace(max(lo, start), hi, 513), np.geomspace(lo, hi, 513)])
    )
    c = _conditions_at(k, b, g, gn, p, w, nd, bo)
    # The most negative point relative to each condition's scale on the band: far from the
    # rounding of a root, so its sign is the condition's.
    scale = np.max(np.abs(c), axis=1)
    rel = c / np.where(scale > 0.0, scale, 1.0)[:, None]
    i, j = np.unravel_index(int(np.argmin(rel)), rel.shape)
    if not c[i, j] < 0.0:
        return None
    return _point(p, float(w[j]), int(i) + 1, float(c[i, j]))
