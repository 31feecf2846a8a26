"""Stability of the FP two-port itself, proven: its poles inside the unit circle (Schur-Cohn).

Llewellyn's conditions on the unit circle prove absolute stability only for a two-port whose
immittance parameters are stable: no pole on or outside the unit circle. Without delay and
operator damping the engine's bounds keep the paper's two-port stable; with a transmission
delay they need not: for the paper's case at plant.delay = 5 the gains that meet the
conditions on the band have a pole at |z| ≈ 1.0014, so the coupling oscillates with any
termination, and Llewellyn's conditions alone would certify it falsely.

The poles of p11, p12, p21, p22 (``models.fp.admittance``, the damper absorbed at port 1) are
the roots of the polynomial

    N(z) = z^{2d}(z − 1)(z − δ) + g·c(z)·(z − δ) + β·z^{2d}·c(z) + b·β·((z − 1)·z^{2d} + g·c(z)),

with c(z) = Bfp·(z − 1) + h·(z + 1), h = Kfp·Te/2, β = (1 − δ)/Bv, δ = exp(−Bv·Te/Mv),
g = Gn·Ad/Af, d the delay and b the operator damping: Q·(1 + b·p11) times (z − 1)(z − δ)z^{2d},
where Q = 1 + g·C·z^{−2d} + C·V is the loop's denominator (N(1) = 2h·(g(1 − δ) + β(1 + b·g))
> 0: the integrator's pole at z = 1 cancels).

All its roots lie in |z| < 1 iff the Schur-Cohn recursion holds: |a_0| < |a_n| and the
reduced polynomial (a_n·p(z) − a_0·z^n·p(1/z))/z, of degree n − 1, has the same property.
Evaluated in Arb ball arithmetic (python-flint), from enclosures of δ and β for a plant or a
whole box of plants: a decided "all inside" is a proof for every plant of the box; where the
balls cannot decide, the answer is None (undecided), never True.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from flint import arb

from ._doc import fill
from ._precision import ball_precision
from .plant import Plant

__all__ = ["schur_stable", "twoport_poly", "twoport_stable"]

#: Working precisions (bits) tried in turn: rounding only widens the balls.
PRECISIONS = (106, 424)
#: The parameter blocks of this module's functions (``_doc.fill``).
_DOC = {
    "twoport_gains": "kfp, bfp, g : float\n    Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).",
    "delay_damping": "delay : int\n    Samples in each direction.\n"
    "damping : float\n    Operator damping (N·s/m).",
    "max_boxes": "max_boxes : int\n    Budget of boxes (count).",
}

#: Budget of boxes of ``schur_stable`` and ``twoport_stable`` (count).
MAX_BOXES = 64


def _mul(a: list[arb], b: list[arb]) -> list[arb]:
    out = [arb(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = out[i + j] + x * y
    return out


def _add(*ps: list[arb]) -> list[arb]:
    n = max(len(p) for p in ps)
    out = [arb(0)] * n
    for p in ps:
        for i, x in enumerate(p):
            out[i] = out[i] + x
    return out


def _scale(a: arb, p: list[arb]) -> list[arb]:
    return [a * x for x in p]


@fill(**_DOC)
def twoport_poly(
    kfp: float, bfp: float, g: float, mv: arb, bv: arb, te: arb, delay: int, damping: float
) -> list[arb]:
    """Ascending coefficients of N(z) (above), enclosing it for every plant of the balls.

    Parameters
    ----------
    %(twoport_gains)s
    mv, bv, te : flint.arb
        Balls of Mv (kg), Bv (N·s/m) and Te (s).
    %(delay_damping)s

    Returns
    -------
    list of flint.arb
        Degree 2 + 2·delay.
    """
    x = bv * te / mv
    delta = (-x).exp()
    beta = -((-x).expm1()) / bv
    h = arb(kfp) * te / 2
    b, gg, bo = arb(bfp), arb(g), arb(damping)
    c = [h - b, h + b]  # Bfp·(z − 1) + h·(z + 1)
    zm1 = [arb(-1), arb(1)]
    zmd = [-delta, arb(1)]
    z2d = [arb(0)] * (2 * delay) + [arb(1)]
    terms = [
        _mul(z2d, _mul(zm1, zmd)),
        _scale(gg, _mul(c, zmd)),
        _scale(beta, _mul(z2d, c)),
    ]
    if damping:
        terms.append(_scale(bo * beta, _add(_mul(zm1, z2d), _scale(gg, c))))
    return _add(*terms)


def _schur(p: list[arb]) -> bool | None:
    q = list(p)
    while len(q) > 1:
        a0, an = q[0], q[-1]
        gap = abs(an) - abs(a0)
        if gap > 0:
            pass
        elif gap < 0:
            return False
        else:
            return None
        n = len(q) - 1
        # The constant term a_n·a_0 − a_0·a_n is 0 for every plant of the balls: dropped.
        q = [an * q[k] - a0 * q[n - k] for k in range(1, n + 1)]
    return True


Box3 = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]


def _box3(ivs: list[tuple[float, float]]) -> Box3:
    """Three intervals (Mv, Bv, Te) as a typed triple."""
    a, b, c = ivs
    return (a, b, c)


def _ball(lo: float, hi: float) -> arb:
    """An arb enclosing [lo, hi] (its radius one ulp wider)."""
    return arb(0.5 * (lo + hi), 0.5 * (hi - lo) + math.ulp(max(abs(lo), abs(hi))))


def _decide(p: Callable[[], list[arb]]) -> bool | None:
    for prec in PRECISIONS:
        with ball_precision(prec):
            out = _schur(p())
        if out is not None:
            return out
    return None


def _bisect(box: Box3, holds: Callable[[Box3], bool], max_boxes: int) -> bool | None:
    """True when ``holds`` is proven on every piece of ``box``: a piece where it is not is
    split in halves along its widest relative side (last in, first out); None past
    ``max_boxes`` pieces or at a piece too thin to split."""
    queue = [box]
    n = 0
    while queue:
        n += 1
        if n > max_boxes:
            return None
        bx = queue.pop()
        if holds(bx):
            continue
        rel = [(hi - lo) / hi for lo, hi in bx]
        k = max(range(3), key=lambda i: rel[i])
        if rel[k] <= 1e-12:
            return None
        lo, hi = bx[k]
        m = 0.5 * (lo + hi)
        for half in ((lo, m), (m, hi)):
            queue.append(_box3([half if i == k else bx[i] for i in range(3)]))
    return True


@fill(**_DOC)
def schur_stable(
    kfp: float,
    bfp: float,
    g: float,
    mv: tuple[float, float],
    bv: tuple[float, float],
    te: tuple[float, float],
    delay: int = 0,
    damping: float = 0.0,
    max_boxes: int = MAX_BOXES,
) -> bool | None:
    """Whether the two-port's poles are inside the unit circle for every plant of a box.

    The corners and the centre are tested as point plants first (a failure there is a proof
    of instability at that plant); then boxes, split along their widest relative side where
    the balls do not decide, up to ``max_boxes``.

    Parameters
    ----------
    %(twoport_gains)s
    mv, bv, te : (float, float)
        Intervals of Mv (kg), Bv (N·s/m) and Te (s); (v, v) for a point plant.
    %(delay_damping)s
    %(max_boxes)s

    Returns
    -------
    bool or None
        True: proven for every plant of the box; False: a plant of the box (a corner or the
        centre) has a pole on or outside the circle; None: undecided within the budget.
    """
    box: Box3 = (mv, bv, te)

    def poly(v: Box3) -> Callable[[], list[arb]]:
        return lambda: twoport_poly(
            kfp, bfp, g, _ball(*v[0]), _ball(*v[1]), _ball(*v[2]), delay, damping
        )

    points: list[Box3] = [_box3([(0.5 * (lo + hi),) * 2 for lo, hi in box])]
    points += [_box3([(iv[(i >> k) & 1],) * 2 for k, iv in enumerate(box)]) for i in range(8)]
    for pt in dict.fromkeys(points):
        if _decide(poly(pt)) is not True:
            return False if _decide(poly(pt)) is False else None
    return _bisect(box, lambda bx: _decide(poly(bx)) is True, max_boxes)


@fill(**_DOC)
def twoport_stable(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant,
    box: Mapping[str, tuple[float, float]] | None = None,
    delay: int = 0,
    damping: float = 0.0,
    max_boxes: int = MAX_BOXES,
) -> bool | None:
    """Whether the two-port is stable for the nominal plant and every plant of a box, proven.

    The nominal plant by the Schur-Cohn recursion (``schur_stable``); the box by zero
    exclusion: N has degree 2 + 2d with leading coefficient 1 for every plant, so its roots
    move continuously over the (connected) box and none crosses the unit circle while
    |N(e^{jω})|² > 0 for every ω. That is the denominator of Llewellyn's sign polynomials
    (``models.robust.ball_sign_polynomials``), a polynomial in u = tan²(ωTe/2) whose
    positivity on u ∈ [0, 1] and, reversed, on u ≥ 1 (to ω = π/Te) is proven from Bernstein
    coefficients, the box split along its widest relative side where they do not decide.

    Parameters
    ----------
    %(twoport_gains)s
    plant : Plant
        The nominal plant.
    box : mapping, optional
        ``{"mv": (min, max), "bv": ..., "te": ...}`` (kg, N·s/m, s); missing: nominal.
    %(delay_damping)s
    %(max_boxes)s

    Returns
    -------
    bool or None
        True: stable for every plant (proven); False: unstable at the nominal plant or at a
        corner; None: undecided within the budget.
    """
    from .robust import _POS, ball_sign_polynomials, positive_on

    nominal = _box3([(float(getattr(plant, n)),) * 2 for n in ("mv", "bv", "te")])
    p0 = schur_stable(kfp, bfp, g, *nominal, delay, damping)
    ivs = _box3([(box or {}).get(n, nominal[i]) for i, n in enumerate(("mv", "bv", "te"))])
    if p0 is not True or all(lo == hi for lo, hi in ivs):
        return p0
    for i in range(8):
        corner = _box3([(iv[(i >> k) & 1],) * 2 for k, iv in enumerate(ivs)])
        c = schur_stable(kfp, bfp, g, *corner, delay, damping)
        if c is not True:
            return c

    def excluded(bx: Box3) -> bool:  # |N(e^{jω})|² > 0 on the whole circle, for all of bx
        _, den = ball_sign_polynomials(
            kfp, bfp, g, _ball(*bx[0]), _ball(*bx[1]), _ball(*bx[2]), delay, damping
        )
        return positive_on(den, 0.0, 1.0)[0] == _POS and positive_on(den[::-1], 0.0, 1.0)[0] == _POS

    return _bisect(ivs, excluded, max_boxes)
