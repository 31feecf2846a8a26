"""Direct Force Feedback: the Routh-Hurwitz bound, its sampled counterpart, the poles (Section 3).

The paper's bound (Eq. 6) is for the continuous loop. The rig runs the loop sampled at Te;
``dff_gamma_sampled`` is the bound of that sampled loop (``SAMPLED_LOOP`` describes it), and
it is several times smaller: 12.96 N/m against 52.1 N/m for the paper's plant at Te = 5 ms.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import NDArray

from ._doc import fill
from ._validate import ValidationError, check_positive
from .plant import Plant, resolve_plant

__all__ = [
    "SAMPLED_LOOP",
    "dff_characteristic",
    "dff_characteristic_sampled",
    "dff_gamma",
    "dff_gamma_sampled",
    "dff_poles",
    "dff_poles_sampled",
    "dff_r_max",
    "dff_r_max_sampled",
]

#: The sampled DFF loop that ``dff_gamma_sampled`` bounds, in words (reported with the bound).
SAMPLED_LOOP = (
    "sampled at te: Fm(k) = Af*Fe(k - delay) held by a zero-order hold on the master's force; "
    "the nanotranslator's position reference Xs(k) = Xs(k-1) + te/2*(Vm(k) + Vm(k-1))/Ad "
    "(Vs = Vm/Ad integrated by Tustin) held by a zero-order hold, N(s) its position response; "
    "Fe(k) = -keq*Xc(k*te) sampled; no other delay; the operator's force exogenous"
)


@fill()
def dff_gamma(plant: Plant | None = None) -> float:
    """γ of the Routh-Hurwitz bound Rmax = γ/keq (N/m), Eq. 6.

    γ = Bv(τ1+τ2)·[Mv² + Mv·Bv(τ1+τ2) + Bv²·τ1τ2] / [Mv(τ1+τ2) + Bv·τ1τ2]².

    %(Parameters: devices)s

    Returns
    -------
    float
        γ (N/m).
    """
    p = resolve_plant(plant)
    m, b, t1, t2 = p.mv, p.bv, p.tau1, p.tau2
    ts, tp = t1 + t2, t1 * t2
    return b * ts * (m * m + m * b * ts + b * b * tp) / (m * ts + b * tp) ** 2


@fill()
def dff_r_max(keq: float, plant: Plant | None = None) -> float:
    """Largest stable ratio R = Af/Ad of DFF, Rmax = γ/keq (dimensionless), Eq. 6.

    %(Parameters: keq, devices)s

    Returns
    -------
    float
        Rmax: DFF is stable if and only if Af/Ad < Rmax.
    """
    return dff_gamma(plant) / check_positive("keq", keq)


@fill()
def dff_characteristic(
    af: float, ad: float, keq: float, plant: Plant | None = None
) -> NDArray[np.float64]:
    """Coefficients (highest power first) of the DFF contact loop's characteristic polynomial.

    s·(Bv + Mv·s)·(1 + τ1·s)(1 + τ2·s) + R·keq with R = Af/Ad.

    %(Parameters: scaling, keq, devices)s

    Returns
    -------
    numpy.ndarray
        Five coefficients, s⁴ first (units N·s³/m down to N/m).
    """
    p = resolve_plant(plant)
    r = check_positive("af", af) / check_positive("ad", ad)
    k = check_positive("keq", keq)
    poly = np.polymul([p.mv, p.bv, 0.0], [p.tau1 * p.tau2, p.tau1 + p.tau2, 1.0])
    poly[-1] += r * k
    return np.asarray(poly, dtype=np.float64)


@fill()
def dff_poles(
    af: float, ad: float, keq: float, plant: Plant | None = None
) -> NDArray[np.complex128]:
    """Closed-loop poles of DFF in contact (rad/s): roots of the characteristic polynomial.

    %(Parameters: scaling, keq, devices)s

    Returns
    -------
    numpy.ndarray
        The four poles; the loop is stable iff all have a negative real part.
    """
    return np.asarray(np.roots(dff_characteristic(af, ad, keq, plant)), dtype=np.complex128)


# -- the sampled loop --------------------------------------------------------------------------
#: Grid of the crossing search: points per decade of tan(θ/2) on the unit circle, and the
#: decades covered on either side of the loop's own scale (1/Te, the devices' 1/τ, Bv/Mv).
_CROSSING_POINTS_PER_DECADE = 200
_CROSSING_DECADES = 6.0


def _check_delay(delay: int) -> int:
    if isinstance(delay, bool) or not isinstance(delay, int | np.integer) or delay < 0:
        raise ValidationError("delay", f"must be an integer >= 0 (samples), got {delay!r}")
    return int(delay)


def _zoh_slave(plant: Plant) -> tuple[float, float, float, float, float]:
    """e1, e2, 1 − e1, 1 − e2 and n1 of N_zoh(z) = (n1·z + n0)/((z − e1)(z − e2)).

    n1 is the step response of N(s) at t = Te, written with expm1 so that it keeps its
    digits when Te ≪ τ; n1 + n0 = (1 − e1)(1 − e2) (unit static gain).
    """
    te, t1, t2 = plant.te, plant.tau1, plant.tau2
    if plant.tau_equal:
        tau = 0.5 * (t1 + t2)
        x = te / tau
        m = math.expm1(-x)
        n1 = math.exp(-x) * (math.expm1(x) - x)  # 1 − (1 + x)e^{−x}
        return 1.0 + m, 1.0 + m, -m, -m, n1
    m1, m2 = math.expm1(-te / t1), math.expm1(-te / t2)
    n1 = -(t1 * m1 - t2 * m2) / (t1 - t2)  # 1 − (τ1·e1 − τ2·e2)/(τ1 − τ2)
    return 1.0 + m1, 1.0 + m2, -m1, -m2, n1


def _sampled_parts(plant: Plant, delay: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """D(z) and M(z), ascending powers: the loop closes as D(z) + R·keq·M(z) = 0.

    D(z) = z^delay·(z − δ)(z − 1)(z − e1)(z − e2) and M(z) = b·(te/2)(z + 1)(n1·z + n0),
    with V_zoh(z) = b/(z − δ), b = (1 − δ)/Bv (Eq. 18), the Tustin integrator
    (te/2)(z + 1)/(z − 1), and N_zoh(z) = (n1·z + n0)/((z − e1)(z − e2)) (Eq. 19).
    """
    e1, e2, c1, c2, n1 = _zoh_slave(plant)
    n0 = c1 * c2 - n1
    b = -math.expm1(-plant.bv * plant.te / plant.mv) / plant.bv
    den = npoly.polyfromroots([plant.delta, 1.0, e1, e2])
    den = np.concatenate([np.zeros(delay), den])
    num = b * (plant.te / 2.0) * npoly.polymul([1.0, 1.0], [n0, n1])
    return np.asarray(den, dtype=np.float64), np.asarray(num, dtype=np.float64)


def _w_factors(
    plant: Plant, delay: int
) -> tuple[list[tuple[float, float]], list[tuple[float, float]], float]:
    """The loop in the scaled w-plane: z = (1 + w)/(1 − w), w = Te·ω′ (ω′ in rad/s).

    On the unit circle w = j·tan(θ/2); (1 − w)^n·D and (1 − w)^n·M become products of
    linear factors a·ω′ + c, each computed from 1 − r = −expm1(·) without cancellation
    (z − r → ((1 + r)w + (1 − r))/(1 − w)), all divided by Te^n. Returns the factors of D,
    those of M, and M's constant b.
    """
    te = plant.te
    e1, e2, c1, c2, n1 = _zoh_slave(plant)
    n0 = c1 * c2 - n1
    one_minus_delta = -math.expm1(-plant.bv * te / plant.mv)
    d_f = [
        (2.0 - one_minus_delta, one_minus_delta / te),  # z − δ
        (2.0, 0.0),  # z − 1
        (1.0 + e1, c1 / te),
        (1.0 + e2, c2 / te),
    ] + [(1.0, 1.0 / te)] * delay  # z
    n = 4 + delay
    # (1 − w)^n·b(te/2)(z + 1)(n1 z + n0) = b·te·((n1 − n0)w + (n1 + n0))(1 − w)^(n−2)
    m_f = [(n1 - n0, (n1 + n0) / te)] + [(-1.0, 1.0 / te)] * (n - 2)
    return d_f, m_f, one_minus_delta / plant.bv


def _eval(factors: list[tuple[float, float]], w: NDArray[np.complex128]) -> NDArray[np.complex128]:
    out = np.ones_like(w)
    for a, c in factors:
        out = out * (a * w + c)
    return out


def _ratio(
    num: list[tuple[float, float]], den: list[tuple[float, float]], w: NDArray[np.complex128]
) -> NDArray[np.complex128]:
    """Π num / Π den, factor by factor: each product alone overflows with a long delay."""
    out = np.ones_like(w)
    for i in range(max(len(num), len(den))):
        if i < len(num):
            out = out * (num[i][0] * w + num[i][1])
        if i < len(den):
            out = out / (den[i][0] * w + den[i][1])
    return out


@fill()
def dff_characteristic_sampled(
    af: float, ad: float, keq: float, plant: Plant | None = None, delay: int = 0
) -> NDArray[np.float64]:
    """Coefficients in z (highest power first) of the sampled DFF loop in contact.

    z^delay·(z − δ)(z − 1)(z − e1)(z − e2) + R·keq·b·(te/2)(z + 1)(n1·z + n0), the loop of
    ``SAMPLED_LOOP``: master V_zoh(z) = b/(z − δ), Tustin integration of Vm/Ad into the
    nanotranslator's position reference, N_zoh(z) = (n1·z + n0)/((z − e1)(z − e2)).

    %(Parameters: scaling, keq, plant)s
    delay : int
        Extra samples of delay in the loop (0: the force is sent in the sample it is read).

    Returns
    -------
    numpy.ndarray
        ``5 + delay`` coefficients, z^(4+delay) first (dimensionless).
    """
    p = resolve_plant(plant)
    g = check_positive("af", af) / check_positive("ad", ad) * check_positive("keq", keq)
    den, num = _sampled_parts(p, _check_delay(delay))
    poly = npoly.polyadd(den, g * num)
    return np.asarray(poly[::-1], dtype=np.float64)


@fill()
def dff_poles_sampled(
    af: float, ad: float, keq: float, plant: Plant | None = None, delay: int = 0
) -> NDArray[np.complex128]:
    """Closed-loop poles in z of the sampled DFF loop in contact (dimensionless).

    %(Parameters: scaling, keq, plant)s
    delay : int
        Extra samples of delay in the loop.

    Returns
    -------
    numpy.ndarray
        The ``4 + delay`` poles; the sampled loop is stable iff all have |z| < 1.
    """
    p = resolve_plant(plant)
    d = _check_delay(delay)
    g = check_positive("af", af) / check_positive("ad", ad) * check_positive("keq", keq)
    z = _closed_loop_roots(_sampled_parts(p, d), g)
    # δ, 1, e1 and e2 crowd near z = 1 when Te ≪ Mv/Bv or τ: there the coefficients in z lose
    # their digits (moduli off by 2.5e-6 against mpmath) and those in x = z − 1 keep them. The
    # delay's roots crowd near z = 0, where x's (1 + x)^delay loses them instead. Each root is
    # taken from the form that keeps it, in the order np.roots gives in z; if the two forms
    # disagree on how many lie near z = 1, the form in z alone.
    x = _closed_loop_roots(_shifted_parts(p, d), g)
    near = list(1.0 + x[np.abs(x) <= 0.5])
    at = np.flatnonzero(np.abs(z - 1.0) <= 0.5)
    if at.size == len(near):
        z = z.copy()
        for i in at:  # each by its nearest: the two forms differ by far less than the roots
            j = int(np.argmin(np.abs(np.asarray(near) - z[i])))
            z[i] = near.pop(j)
    return np.asarray(z, dtype=np.complex128)


def _closed_loop_roots(
    parts: tuple[NDArray[np.float64], NDArray[np.float64]], g: float
) -> NDArray[np.complex128]:
    """The roots of D + g·M (both in ascending powers), as ``dff_characteristic_sampled``."""
    den, num = parts
    return np.asarray(np.roots(npoly.polyadd(den, g * num)[::-1]), dtype=np.complex128)


def _shifted_parts(plant: Plant, delay: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """D and M of ``_sampled_parts`` in x = z − 1, ascending powers.

    Each factor z − r is x + (1 − r), with 1 − r from expm1 (``_zoh_slave``): no cancellation.
    """
    _, _, c1, c2, n1 = _zoh_slave(plant)
    n0 = c1 * c2 - n1
    one_minus_delta = -math.expm1(-plant.bv * plant.te / plant.mv)
    den = npoly.polyfromroots([-one_minus_delta, 0.0, -c1, -c2])
    den = npoly.polymul(den, npoly.polypow([1.0, 1.0], delay))  # z^delay = (1 + x)^delay
    b = one_minus_delta / plant.bv
    # (z + 1)(n1·z + n0) = (x + 2)(n1·x + n1 + n0)
    num = b * (plant.te / 2.0) * npoly.polymul([2.0, 1.0], [n1 + n0, n1])
    return np.asarray(den, dtype=np.float64), np.asarray(num, dtype=np.float64)


@fill()
def dff_gamma_sampled(plant: Plant | None = None, delay: int = 0) -> float:
    """γ_s of the sampled DFF loop: stable iff R·keq < γ_s (N/m).

    The loop is ``SAMPLED_LOOP``: the continuous loop of Eq. 6 with a zero-order hold on the
    force sent to the master and on the nanotranslator's position reference (the Tustin
    integral of Vm/Ad), Fe read at the samples, and ``delay`` extra samples of delay. Its
    characteristic polynomial is D(z) + g·M(z) with g = R·keq (``dff_characteristic_sampled``).

    γ_s is where the root locus first leaves the unit circle. On z = e^{jθ} the loop closes
    for the real g = −D/M, so the crossings are the zeros of Im(D·conj(M)). They are found in
    the bilinear plane w = j·tan(θ/2), where the loop is a product of well-conditioned linear
    factors even for Te ≪ τ (``_w_factors``): sign changes on a logarithmic grid around the
    loop's scales, refined by bisection to the last bit. γ_s is the smallest positive g at
    a crossing. At g → 0⁺ the loop is stable (the integrator's root z = 1 moves inside, the
    other open-loop poles δ, e1, e2 and 0 are inside); z = −1 is never a crossing
    (M(−1) = 0 by the Tustin zero, D(−1) ≠ 0).

    For the paper's plant at Te = 5 ms, γ_s = 12.96 N/m (7.87 with one more sample of
    delay), against γ = 52.1 N/m for the continuous loop (``dff_gamma``); γ_s → γ as Te → 0.

    %(Parameters: plant)s
    delay : int
        Extra samples of delay in the loop.

    Returns
    -------
    float
        γ_s (N/m); ``inf`` if no positive gain destabilizes the loop.
    """
    return _gamma_sampled(resolve_plant(plant), _check_delay(delay))


@lru_cache(maxsize=256)
def _gamma_sampled(p: Plant, d: int) -> float:
    # A plant's bound never changes: cached (a DFF sweep asks for it at every kc).
    d_f, m_f, b = _w_factors(p, d)
    # ω′ = tan(θ/2)/Te spans the loop's scales: Bv/Mv, 1/τ and 1/Te, with margins.
    scales = [p.bv / p.mv, 1.0 / p.tau1, 1.0 / p.tau2, 1.0 / p.te]
    lo = math.log10(min(scales)) - _CROSSING_DECADES
    hi = math.log10(max(scales)) + _CROSSING_DECADES
    w = np.logspace(lo, hi, int((hi - lo) * _CROSSING_POINTS_PER_DECADE) + 1)

    def h(x: NDArray[np.float64]) -> NDArray[np.float64]:
        jw = np.asarray(1j * x, dtype=np.complex128)
        return np.asarray(np.imag(_eval(d_f, jw) * np.conj(_eval(m_f, jw))))

    def h_ratio(x: NDArray[np.float64]) -> NDArray[np.float64]:
        # The sign of Im(D·conj M) is that of Im(D/M) (|M|² > 0), without the overflow.
        return np.asarray(np.imag(_ratio(d_f, m_f, np.asarray(1j * x, dtype=np.complex128))))

    with np.errstate(over="ignore", invalid="ignore"):
        hv = h(w)
    scaled = not np.all(np.isfinite(hv))  # a long delay: the products overflow
    if scaled:
        h = h_ratio
        hv = h(w)
    idx = np.flatnonzero(np.sign(hv[:-1]) * np.sign(hv[1:]) < 0)
    if idx.size == 0:
        return math.inf
    a, c = w[idx], w[idx + 1]
    ha = hv[idx]
    for _ in range(200):  # bisection in log ω′, all brackets at once
        mid = np.sqrt(a * c)
        hm = h(mid)
        left = np.sign(hm) == np.sign(ha)
        a = np.where(left, mid, a)
        ha = np.where(left, hm, ha)
        c = np.where(left, c, mid)
        if np.all(c - a <= 4e-16 * c):
            break
    jx = np.asarray(1j * np.sqrt(a * c), dtype=np.complex128)
    g = -_ratio(d_f, m_f, jx) / b if scaled else -_eval(d_f, jx) / (b * _eval(m_f, jx))
    ok = (g.real > 0.0) & (np.abs(g.imag) <= 1e-6 * np.abs(g.real))
    return float(np.min(g.real[ok])) if np.any(ok) else math.inf


@fill()
def dff_r_max_sampled(keq: float, plant: Plant | None = None, delay: int = 0) -> float:
    """Largest stable R = Af/Ad of the sampled DFF loop, γ_s/keq (dimensionless).

    %(Parameters: keq, plant)s
    delay : int
        Extra samples of delay in the loop.

    Returns
    -------
    float
        R_max,s: the sampled loop of ``SAMPLED_LOOP`` is stable iff Af/Ad < R_max,s.
    """
    k = check_positive("keq", keq)
    return dff_gamma_sampled(plant, delay) / k
