"""Direct Force Feedback: the Routh-Hurwitz bound and the closed-loop poles (Section 3)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._validate import check_positive
from .plant import Plant, resolve_plant

__all__ = ["dff_characteristic", "dff_gamma", "dff_poles", "dff_r_max"]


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
