"""Force-Position coupling: necessary bounds and Llewellyn absolute stability (Section 4).

The Llewellyn signs and Gn_lim depend on gn only through g = gn·ad/af (dimensionless·m/(N·s)):
D = af·(1 + g·C + V·C), so p11 is a function of g, p22 and C3 are gn times functions of g.
The ``*_normalized`` helpers use that form; the solver builds on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._doc import fill
from ._validate import ValidationError, as_frequencies, check_positive
from .llewellyn_poly import W_MIN, llewellyn_certificate
from .plant import MAX_DELAY, Plant, resolve_plant

__all__ = [
    "FPBounds",
    "admittance",
    "bfp_max",
    "bfp_min",
    "first_failure",
    "first_failure_normalized",
    "fp_bounds",
    "gn_limit",
    "gn_limit_normalized",
    "kfp_max",
    "llewellyn",
    "llewellyn_normalized",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


# -- Table 2: the necessary bounds, defined here once (the solver uses these) ------------------
def kfp_max(plant: Plant | None = None) -> float:
    """Kfp < 4·Mv/Te² (N/m), Eq. 42-44 together."""
    p = resolve_plant(plant)
    return 4.0 * p.mv / (p.te * p.te)


def bfp_max(plant: Plant | None = None) -> float:
    """Bfp < Bv·(1 + δ)/(1 − δ) (N·s/m), Eq. 43; 1 − δ from expm1 (no cancellation)."""
    p = resolve_plant(plant)
    a0 = -math.expm1(-p.bv * p.te / p.mv)
    return p.bv * (2.0 - a0) / a0


def bfp_min(kfp: float, plant: Plant | None = None) -> float:
    """Bfp > Kfp·Te/2 − Bv (N·s/m), Eq. 42; negative means any Bfp > 0 meets it."""
    p = resolve_plant(plant)
    v: float = bfp_min_of(check_positive("kfp", kfp), p.te, p.bv)
    return v


def bfp_min_of(kfp: Any, te: float, bv: float) -> Any:
    """``bfp_min`` of checked gains, floats or arrays (the same operations element by element:
    a batch of results has the bits of single ones)."""
    return kfp * te / 2.0 - bv


def gn_limit_normalized(kfp: float, bfp: float, plant: Plant | None = None) -> float:
    """Gn_lim·Ad/Af = 1/(Kfp·Te/2 + Bfp) (m/(N·s)): the bound on g = Gn·Ad/Af, Eq. 36."""
    p = resolve_plant(plant)
    k = check_positive("kfp", kfp)
    b = check_positive("bfp", bfp)
    v: float = g_limit_of(k, b, p.te)
    return v


def g_limit_of(kfp: Any, bfp: Any, te: float) -> Any:
    """``gn_limit_normalized`` of checked gains, floats or arrays (the same operations)."""
    return 1.0 / (kfp * te / 2.0 + bfp)


@fill()
def gn_limit(af: float, ad: float, kfp: float, bfp: float, plant: Plant | None = None) -> float:
    """Numerical-stability bound on Gn, Gn_lim = Af/(Ad·(Kfp·Te/2 + Bfp)) (m/(N·s)), Eq. 36.

    %(Parameters: scaling)s
    kfp : float
        Integral (stiffness) gain of the PI coupling (N/m).
    bfp : float
        Proportional (damping) gain of the PI coupling (N·s/m).
    plant : Plant, optional
        Devices and sampling period; None means the paper's.

    Returns
    -------
    float
        Gn_lim (m/(N·s)); Gn must stay below it.
    """
    a = check_positive("af", af)
    d = check_positive("ad", ad)
    v: float = gn_limit_of(a, d, gn_limit_normalized(kfp, bfp, plant))
    return v


def gn_limit_of(af: Any, ad: Any, g_lim: Any) -> Any:
    """``gn_limit`` from checked factors and ``g_limit_of``, floats or arrays."""
    return af / ad * g_lim


@dataclass(frozen=True)
class FPBounds:
    """Necessary bounds on the PI gains (Eq. 42-44, Table 2).

    Attributes
    ----------
    kfp_max : float
        Kfp < 4·Mv/Te² (N/m).
    bfp_min : float
        Bfp > Kfp·Te/2 − Bv (N·s/m); may be negative, in which case any Bfp > 0 satisfies it.
    bfp_max : float
        Bfp < Bv·(1 + δ)/(1 − δ) (N·s/m).
    """

    kfp_max: float
    bfp_min: float
    bfp_max: float


def fp_bounds(kfp: float, plant: Plant | None = None) -> FPBounds:
    """Necessary bounds of Table 2 for a given integral gain.

    Parameters
    ----------
    kfp : float
        Integral (stiffness) gain of the PI coupling (N/m).
    plant : Plant, optional
        Devices and sampling period; None means the paper's.

    Returns
    -------
    FPBounds
        kfp_max (N/m), bfp_min and bfp_max (N·s/m).
    """
    p = resolve_plant(plant)
    return FPBounds(kfp_max=kfp_max(p), bfp_min=bfp_min(kfp, p), bfp_max=bfp_max(p))


def _c_z(z: ComplexArray, kfp: float, bfp: float, te: float) -> ComplexArray:
    """PI coupling C(z) = Bfp + Kfp·Te·(z + 1)/(2(z − 1)) (N·s/m), on the unit circle.

    (z + 1)/(z − 1) = −j·cot(ωTe/2), evaluated from the angle: z − 1 loses digits as ωTe → 0.
    """
    return np.asarray(bfp - 1j * (0.5 * kfp * te) / np.tan(0.5 * np.angle(z)))


def _delay_of(plant: Plant, delay: int | None) -> int:
    """The transmission delay (samples): ``delay``, or the plant's when it is None."""
    if delay is None:
        return plant.delay
    if isinstance(delay, bool) or not isinstance(delay, int | np.integer):
        raise ValidationError("delay", f"must be an integer (samples), got {delay!r}")
    if not 0 <= int(delay) <= MAX_DELAY:
        raise ValidationError("delay", f"must be in [0, {MAX_DELAY}] (samples), got {delay!r}")
    return int(delay)


def _twoport_g(
    z: ComplexArray,
    v: ComplexArray,
    c: ComplexArray,
    g: float,
    delay: int,
    damping: float,
) -> tuple[ComplexArray, ComplexArray, ComplexArray]:
    """p11, p22/gn and w with p12·p21/gn = g·w², the delayed two-port with the damper absorbed.

    With λ = z^-d (``TRANSMISSION_DELAY``), X = C·V and Q = 1 + g·C·λ² + X:
    p11 = V·(1 + g·C·λ²)/Q, p22/gn = (1 + X)/Q, p12·p21/gn = g·(X·λ/Q)². A damper b at
    port 1 (the operator's Re Zh ≥ b) gives p11/(1 + b·p11), p22 − b·p12·p21/(1 + b·p11) and
    p12·p21/(1 + b·p11)².
    """
    lam = z ** (-delay) if delay else np.ones_like(z)
    x = c * v
    inv_q = 1.0 / (1.0 + g * c * lam * lam + x)
    p11 = v * (1.0 + g * c * lam * lam) * inv_q
    p22n = (1.0 + x) * inv_q
    w = x * lam * inv_q
    if damping:
        q = 1.0 + damping * p11
        p22n = p22n - damping * g * w * w / q
        p11, w = p11 / q, w / q
    return p11, p22n, w


@fill()
def admittance(
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    gn: float,
    w: ArrayLike,
    plant: Plant | None = None,
    *,
    delay: int | None = None,
    operator_damping: float = 0.0,
) -> tuple[ComplexArray, ComplexArray, ComplexArray, ComplexArray]:
    """Admittance matrix [Vm; Vc] = P(z)·[Fop; Fe] of the FP coupling at z = e^{jωTe}, Eq. 20.

    The loop: Vm = V·(Fop + Fm), Fm = C·(Ad·z^-d·Vc − Vm), Vc = Gn·(Fe − z^-d·Fm/Af), d the
    transmission delay of ``models.TRANSMISSION_DELAY`` (d = 0: the paper's two-port). An
    operator damping b absorbs a damper at port 1 (Fop = Fop′ − b·Vm): the two-port seen by
    the rest of the operator, p11/(1 + b·p11), p12/(1 + b·p11), p21/(1 + b·p11),
    p22 − b·p12·p21/(1 + b·p11). Llewellyn on it certifies every operator with Re Zh ≥ b.

    %(Parameters: scaling, gains, w, plant)s
    delay : int, optional
        Transmission delay in each direction (samples, 0 to 50); None: ``plant.delay``.
    operator_damping : float
        Lower bound b on the operator's Re Zh (N·s/m, ≥ 0); 0: any passive operator.

    Returns
    -------
    p11, p12, p21, p22 : numpy.ndarray
        Complex, same shape as ``w``: p11 in m/(N·s), p12 dimensionless·m/(N·s) (Vm per Fe),
        p21 (Vc per Fop) in m/(N·s), p22 in m/(N·s).
    """
    p = resolve_plant(plant)
    a = check_positive("af", af)
    d = check_positive("ad", ad)
    k = check_positive("kfp", kfp)
    b = check_positive("bfp", bfp)
    g = check_positive("gn", gn)
    nd = _delay_of(p, delay)
    bo = check_positive("operator_damping", operator_damping, allow_zero=True)
    ww = as_frequencies(w)
    z = p.z(ww)
    v = p.v_z(z)
    c = _c_z(z, k, b, p.te)
    if nd == 0 and bo == 0.0:
        den = a + d * g * c + a * v * c
        p11 = v * (a + d * g * c) / den
        p12 = a * d * g * c * v / den
        p21 = g * v * c / den
        p22 = a * g * (1.0 + c * v) / den
        return p11, p12, p21, p22
    lam = z ** (-nd)
    den = a + d * g * c * lam * lam + a * v * c
    p11 = v * (a + d * g * c * lam * lam) / den
    p12 = a * d * g * c * v * lam / den
    p21 = g * v * c * lam / den
    p22 = a * g * (1.0 + c * v) / den
    if bo:
        q = 1.0 + bo * p11
        p22 = p22 - bo * p12 * p21 / q
        p11, p12, p21 = p11 / q, p12 / q, p21 / q
    return p11, p12, p21, p22


def _llewellyn_g(
    z: ComplexArray, v: ComplexArray, kfp: float, bfp: float, g: float, te: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """C1, C2/gn, C3/gn from precomputed z and V(z), with g = gn·ad/af.

    With X = C·V and Q = 1 + g·C + X: p11 = (V + g·X)/Q, p22/gn = (1 + X)/Q and
    p12·p21/gn = g·(X/Q)². For w = g·y², |w| + Re w = 2g·(Re y)², so C3/gn =
    2·(Re p11·Re p22/gn − g·x²) = 2·[u·r + x·(u + g·r)] with u = Re(V/Q), r = Re(1/Q),
    x = Re(X/Q): the last form has no g·x² terms, which cancel to ~ω² at low frequency and
    lose every digit below ~1e-5 rad/s when subtracted numerically.
    """
    # (z + 1)/(z − 1) = −j·cot(ωTe/2): from ω, since z − 1 loses digits as ωTe → 0.
    wte = np.angle(z)
    c = bfp - 1j * (0.5 * kfp * te) / np.tan(0.5 * wte)
    cv = c * v
    inv_q = 1.0 / (1.0 + g * c + cv)
    u = (v * inv_q).real
    r = inv_q.real
    x = (cv * inv_q).real
    c1 = u + g * x
    c2 = r + x
    c3 = 2.0 * (u * r + x * (u + g * r))
    return c1, c2, c3


def _llewellyn_general(
    z: ComplexArray,
    v: ComplexArray,
    kfp: float,
    bfp: float,
    g: float,
    te: float,
    delay: int,
    damping: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """C1, C2/gn, C3/gn of the delayed two-port with the damper absorbed (``_twoport_g``)."""
    c = bfp - 1j * (0.5 * kfp * te) / np.tan(0.5 * np.angle(z))
    p11, p22n, w = _twoport_g(z, v, c, g, delay, damping)
    r11, r22, rw = p11.real, p22n.real, w.real
    # |w²| + Re(w²) = 2·(Re w)²: C3/gn = 2·(Re p11·Re p22/gn − g·(Re w)²).
    return r11, r22, 2.0 * (r11 * r22 - g * rw * rw)


def llewellyn_normalized(
    kfp: float,
    bfp: float,
    g: float,
    w: ArrayLike,
    plant: Plant | None = None,
    *,
    delay: int | None = None,
    operator_damping: float = 0.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Llewellyn conditions in the scale-free form: C1, C2/gn and C3/gn as functions of g.

    Parameters
    ----------
    kfp : float
        Integral gain (N/m).
    bfp : float
        Proportional gain (N·s/m).
    g : float
        Normalized velocity gain g = gn·ad/af (m/(N·s)).
    w : array_like
        Angular frequencies, > 0 (rad/s).
    plant : Plant, optional
        Devices and sampling period; None means the paper's.
    delay : int, optional
        Transmission delay in each direction (samples); None: ``plant.delay``.
    operator_damping : float
        Lower bound on the operator's Re Zh (N·s/m, ≥ 0), absorbed at port 1.

    Returns
    -------
    c1, c2n, c3n : numpy.ndarray
        C1 (m/(N·s)), C2/gn (dimensionless) and C3/gn (m/(N·s)); each has the sign of the
        corresponding Llewellyn condition.
    """
    p = resolve_plant(plant)
    ww = as_frequencies(w)
    z = p.z(ww)
    k, b, gg = check_positive("kfp", kfp), check_positive("bfp", bfp), check_positive("g", g)
    nd = _delay_of(p, delay)
    bo = check_positive("operator_damping", operator_damping, allow_zero=True)
    if nd or bo:
        return _llewellyn_general(z, p.v_z(z), k, b, gg, p.te, nd, bo)
    return _llewellyn_g(z, p.v_z(z), k, b, gg, p.te)


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
@fill()
def llewellyn(
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    gn: float,
    w: ArrayLike,
    plant: Plant | None = None,
    *,
    delay: int | None = None,
    operator_damping: float = 0.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Llewellyn's absolute-stability conditions C1, C2, C3 on a frequency grid, Eq. 21-23.

    The two-port is unconditionally stable at ω iff C1 = Re p11 ≥ 0, C2 = Re p22 ≥ 0 and
    C3 = 2·Re p11·Re p22 − |p12·p21| − Re(p12·p21) ≥ 0. With a delay or an operator damping
    they are those of the two-port of ``admittance`` with the same arguments.

    %(Parameters: scaling, gains, w, plant)s
    delay : int, optional
        Transmission delay in each direction (samples); None: ``plant.delay``.
    operator_damping : float
        Lower bound on the operator's Re Zh (N·s/m, ≥ 0), absorbed at port 1.

    Returns
    -------
    c1, c2, c3 : numpy.ndarray
        C1 (m/(N·s)), C2 (m/(N·s)), C3 (m²/(N·s)²), same shape as ``w``.
    """
    a = check_positive("af", af)
    d = check_positive("ad", ad)
    gn_ = check_positive("gn", gn)
    c1, c2n, c3n = llewellyn_normalized(
        kfp, bfp, gn_ * d / a, w, plant, delay=delay, operator_damping=operator_damping
    )
    return c1, gn_ * c2n, gn_ * c3n


# Not factored: the certificates' public signature (gains, plant, band), spelled out in each.
def first_failure_normalized(
    kfp: float,
    bfp: float,
    g: float,
    plant: Plant | None = None,
    w_min: float = W_MIN,
    w_max: float | None = None,
) -> float | None:
    """``first_failure`` with the normalized gain g = gn·ad/af (m/(N·s)); see ``first_failure``."""
    p = resolve_plant(plant)
    lo = check_positive("w_min", w_min)
    hi = p.nyquist if w_max is None else check_positive("w_max", w_max)
    if lo >= hi:
        raise ValidationError("w_min", f"must be < w_max ({hi!r} rad/s), got {lo!r}")
    return llewellyn_certificate(kfp, bfp, g, p, w_min=lo, w_max=hi, w_limit=hi).w_c


@fill()
def first_failure(
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    gn: float,
    plant: Plant | None = None,
    w_min: float = W_MIN,
    w_max: float | None = None,
) -> float | None:
    """First angular frequency at which a Llewellyn condition fails (rad/s).

    Exact: the first root where one of the sign polynomials of C1, C2, C3 in tan²(ωTe/2)
    turns negative (``models.llewellyn_certificate``), to ~1e-15 relative; a dense grid only
    where the polynomials cannot decide (a tangency within rounding of 0, say). C3's touch
    of 0 as ω → 0 (factored out exactly) does not fail.

    %(Parameters: scaling, gains, plant)s
    w_min : float
        Lowest frequency checked, > 0 (rad/s).
    w_max : float, optional
        Highest frequency checked (rad/s); None means the Nyquist frequency π/Te.

    Returns
    -------
    float or None
        ω_c (rad/s), the first frequency where a condition turns negative (``w_min`` if one
        already fails there), or None if all three hold up to ``w_max``.

    Raises
    ------
    ValueError
        On a non-positive or non-finite input, or ``w_min >= w_max``; names the field.
    """
    a = check_positive("af", af)
    d = check_positive("ad", ad)
    g = check_positive("gn", gn) * d / a
    return first_failure_normalized(kfp, bfp, g, plant, w_min, w_max)
