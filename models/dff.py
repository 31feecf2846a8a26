"""Direct Force Feedback: the Routh-Hurwitz bound, its sampled counterpart, the poles (Section 3).

The paper's bound (Eq. 6) is for the continuous loop. The rig runs the loop sampled at Te;
``dff_gamma_sampled`` is the bound of that sampled loop (``SAMPLED_LOOP`` describes it), and
it is several times smaller: 12.96 N/m against 52.1 N/m for the paper's plant at Te = 5 ms.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import NDArray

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


def dff_gamma(plant: Plant | None = None) -> float:
    """γ of the Routh-Hurwitz bound Rmax = γ/keq (N/m), Eq. 6.

    γ = Bv(τ1+τ2)·[Mv² + Mv·Bv(τ1+τ2) + Bv²·τ1τ2] / [Mv(τ1+τ2) + Bv·τ1τ2]².

    Parameters
    ----------
    plant : Plant, optional
        Devices; None means the paper's.

    Returns
    -------
    float
        γ (N/m).
    """
    p = resolve_plant(plant)
    m, b, t1, t2 = p.mv, p.bv, p.tau1, p.tau2
    ts, tp = t1 + t2, t1 * t2
    return b * ts * (m * m + m * b * ts + b * b * tp) / (m * ts + b * tp) ** 2


def dff_r_max(keq: float, plant: Plant | None = None) -> float:
    """Largest stable ratio R = Af/Ad of DFF, Rmax = γ/keq (dimensionless), Eq. 6.

    Parameters
    ----------
    keq : float
        Environment stiffness (N/m).
    plant : Plant, optional
        Devices; None means the paper's.

    Returns
    -------
    float
        Rmax: DFF is stable if and only if Af/Ad < Rmax.
    """
    return dff_gamma(plant) / check_positive("keq", keq)


def dff_characteristic(
    af: float, ad: float, keq: float, plant: Plant | None = None
) -> NDArray[np.float64]:
    """Coefficients (highest power first) of the DFF contact loop's characteristic polynomial.

    s·(Bv + Mv·s)·(1 + τ1·s)(1 + τ2·s) + R·keq with R = Af/Ad.

    Parameters
    ----------
    af, ad : float
        Force and motion scaling factors (dimensionless).
    keq : float
        Environment stiffness (N/m).
    plant : Plant, optional
        Devices; None means the paper's.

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


def dff_poles(
    af: float, ad: float, keq: float, plant: Plant | None = None
) -> NDArray[np.complex128]:
    """Closed-loop poles of DFF in contact (rad/s): roots of the characteristic polynomial.

    Parameters
    ----------
    af, ad : float
        Force and motion scaling factors (dimensionless).
    keq : float
        Environment stiffness (N/m).
    plant : Plant, optional
        Devices; None means the paper's.

    Returns
    -------
    numpy.ndarray
        The four poles; the loop is stable iff all have a negative real part.
    """
    return np.asarray(np.roots(dff_characteristic(af, ad, keq, plant)), dtype=np.complex128)


# -- the sampled loop --------------------------------------------------------------------------
def _check_delay(delay: int) -> int:
    if isinstance(delay, bool) or not isinstance(delay, int | np.integer) or delay < 0:
        raise ValidationError("delay", f"must be an integer >= 0 (samples), got {delay!r}")
    return int(delay)


def _sampled_parts(plant: Plant, delay: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """D(z) and M(z), ascending powers: the loop closes as D(z) + R·keq·M(z) = 0.

    D(z) = z^delay·(z − δ)(z − 1)(z − e1)(z − e2) and M(z) = b·(te/2)(z + 1)(n1·z + n0),
    with V_zoh(z) = b/(z − δ), b = (1 − δ)/Bv (Eq. 18), the Tustin integrator
    (te/2)(z + 1)/(z − 1), and N_zoh(z) = (n1·z + n0)/((z − e1)(z − e2)) (Eq. 19).
    """
    te, t1, t2 = plant.te, plant.tau1, plant.tau2
    d = plant.delta
    b = (1.0 - d) / plant.bv
    if plant.tau_equal:
        tau = 0.5 * (t1 + t2)
        e1 = e2 = math.exp(-te / tau)
        n1 = 1.0 - (1.0 + te / tau) * e1  # step response of N(s) at t = te
    else:
        e1, e2 = math.exp(-te / t1), math.exp(-te / t2)
        a1, a2 = t1 / (t1 - t2), t2 / (t2 - t1)
        n1 = 1.0 - a1 * e1 - a2 * e2
    n0 = (1.0 - e1) * (1.0 - e2) - n1  # N_zoh(1) = 1: unit static gain
    den = npoly.polyfromroots([d, 1.0, e1, e2])
    den = np.concatenate([np.zeros(delay), den])
    num = b * (te / 2.0) * npoly.polymul([1.0, 1.0], [n0, n1])
    return np.asarray(den, dtype=np.float64), np.asarray(num, dtype=np.float64)


def dff_characteristic_sampled(
    af: float, ad: float, keq: float, plant: Plant | None = None, delay: int = 0
) -> NDArray[np.float64]:
    """Coefficients in z (highest power first) of the sampled DFF loop in contact.

    z^delay·(z − δ)(z − 1)(z − e1)(z − e2) + R·keq·b·(te/2)(z + 1)(n1·z + n0), the loop of
    ``SAMPLED_LOOP``: master V_zoh(z) = b/(z − δ), Tustin integration of Vm/Ad into the
    nanotranslator's position reference, N_zoh(z) = (n1·z + n0)/((z − e1)(z − e2)).

    Parameters
    ----------
    af, ad : float
        Force and motion scaling factors (dimensionless).
    keq : float
        Environment stiffness (N/m).
    plant : Plant, optional
        Devices and sampling period; None means the paper's.
    delay : int
        Extra samples of delay in the loop (0: the force is sent in the sample it is read).

    Returns
    -------
    numpy.ndarray
        ``5 + delay`` coefficients, z^(4+delay) first (dimensionless ratios of m/N·N/m).
    """
    p = resolve_plant(plant)
    g = check_positive("af", af) / check_positive("ad", ad) * check_positive("keq", keq)
    den, num = _sampled_parts(p, _check_delay(delay))
    poly = npoly.polyadd(den, g * num)
    return np.asarray(poly[::-1], dtype=np.float64)


def dff_poles_sampled(
    af: float, ad: float, keq: float, plant: Plant | None = None, delay: int = 0
) -> NDArray[np.complex128]:
    """Closed-loop poles in z of the sampled DFF loop in contact (dimensionless).

    Parameters
    ----------
    af, ad : float
        Force and motion scaling factors (dimensionless).
    keq : float
        Environment stiffness (N/m).
    plant : Plant, optional
        Devices and sampling period; None means the paper's.
    delay : int
        Extra samples of delay in the loop.

    Returns
    -------
    numpy.ndarray
        The ``4 + delay`` poles; the sampled loop is stable iff all have |z| < 1.
    """
    coeffs = dff_characteristic_sampled(af, ad, keq, plant, delay)
    return np.asarray(np.roots(coeffs), dtype=np.complex128)


def dff_gamma_sampled(plant: Plant | None = None, delay: int = 0) -> float:
    """γ_s of the sampled DFF loop: stable iff R·keq < γ_s (N/m).

    The loop is ``SAMPLED_LOOP``: the continuous loop of Eq. 6 with a zero-order hold on the
    force sent to the master and on the nanotranslator's position reference (the Tustin
    integral of Vm/Ad), Fe read at the samples, and ``delay`` extra samples of delay. Its
    characteristic polynomial is D(z) + g·M(z) with g = R·keq (``dff_characteristic_sampled``).

    γ_s is where the root locus first leaves the unit circle. On z = e^{jθ} the loop
    closes for the real g = −D/M, so the crossings are the zeros of Im(D·conj(M)), a sine
    polynomial Σ s_k sin(kθ) = sin θ·Σ s_k U_{k−1}(cos θ): the real roots in (−1, 1) of a
    polynomial in cos θ (U: Chebyshev polynomials of the second kind). γ_s is the smallest
    positive g at those crossings. At g → 0⁺ the loop is stable (the integrator's root
    z = 1 moves inside, the other open-loop poles δ, e1, e2 and 0 are inside); z = −1 is
    never a crossing (M(−1) = 0, D(−1) ≠ 0).

    For the paper's plant at Te = 5 ms, γ_s = 12.96 N/m (7.87 with one more sample of
    delay), against γ = 52.1 N/m for the continuous loop (``dff_gamma``).

    Parameters
    ----------
    plant : Plant, optional
        Devices and sampling period; None means the paper's.
    delay : int
        Extra samples of delay in the loop.

    Returns
    -------
    float
        γ_s (N/m); ``inf`` if no positive gain destabilizes the loop.
    """
    p = resolve_plant(plant)
    den, num = _sampled_parts(p, _check_delay(delay))
    # D(z)·M(1/z) = Σ c_k z^k, k from −deg M to deg D; its imaginary part on the circle
    # is Σ_{k>0} (c_k − c_{−k}) sin(kθ).
    c = np.convolve(den, num[::-1])  # index i is the power i − deg M
    off = len(num) - 1
    kmax = max(len(den) - 1, off)
    s = [
        (c[off + k] if off + k < len(c) else 0.0) - (c[off - k] if off - k >= 0 else 0.0)
        for k in range(1, kmax + 1)
    ]
    # Σ s_k U_{k−1}(x) as a power series in x = cos θ.
    q = np.zeros(kmax)
    u_prev, u = np.array([0.0]), np.array([1.0])  # U_{-1} = 0, U_0 = 1
    for k in range(1, kmax + 1):
        q[: len(u)] += s[k - 1] * u
        u_prev, u = u, npoly.polysub(npoly.polymulx(2.0 * u), u_prev)
    q = np.trim_zeros(q, "b")
    best = math.inf
    if len(q) > 1:
        scale = float(np.max(np.abs(q)))
        for x in npoly.polyroots(q / scale):
            if abs(x.imag) > 1e-9 or not -1.0 < x.real < 1.0:
                continue
            z = complex(math.cos(math.acos(x.real)), math.sin(math.acos(x.real)))
            g = -npoly.polyval(z, den) / npoly.polyval(z, num)
            if g.real > 0.0 and abs(g.imag) <= 1e-6 * abs(g.real):
                best = min(best, float(g.real))
    return best


def dff_r_max_sampled(keq: float, plant: Plant | None = None, delay: int = 0) -> float:
    """Largest stable R = Af/Ad of the sampled DFF loop, γ_s/keq (dimensionless).

    Parameters
    ----------
    keq : float
        Environment stiffness (N/m).
    plant : Plant, optional
        Devices and sampling period; None means the paper's.
    delay : int
        Extra samples of delay in the loop.

    Returns
    -------
    float
        R_max,s: the sampled loop of ``SAMPLED_LOOP`` is stable iff Af/Ad < R_max,s.
    """
    k = check_positive("keq", keq)
    return dff_gamma_sampled(plant, delay) / k
