"""Transparency: the impedance felt by the operator against the ideal (Eq. 8-9, 24-31, Table 1).

Continuous time, s = jω. The environment is a spring, Ze = keq/s; ``contact=False`` means
free motion, Ze = 0. All impedances are force over velocity (N·s/m), complex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._doc import fill
from ._validate import as_frequencies, check_positive, check_positives
from .plant import Plant, resolve_plant

__all__ = [
    "TransparencyApprox",
    "approx_dff",
    "approx_fp",
    "z_env",
    "z_ideal",
    "zop_dff",
    "zop_fp",
]

ComplexArray = NDArray[np.complex128]


@fill()
def z_env(keq: float, w: ArrayLike) -> ComplexArray:
    """Environment impedance Ze = keq/(jω) (N·s/m).

    %(Parameters: keq, w)s
    """
    return np.asarray(check_positive("keq", keq) / (1j * as_frequencies(w)))


@fill()
def z_ideal(af: float, ad: float, keq: float, w: ArrayLike) -> ComplexArray:
    """Ideal felt impedance (Af/Ad)·Ze (N·s/m), Eq. 8.

    %(Parameters: scaling, keq, w)s
    """
    r = check_positive("af", af) / check_positive("ad", ad)
    return r * z_env(keq, w)


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
@fill()
def zop_dff(
    af: float,
    ad: float,
    keq: float,
    w: ArrayLike,
    plant: Plant | None = None,
    contact: bool = True,
) -> ComplexArray:
    """Impedance felt through Direct Force Feedback, Zop = (Af/Ad)·Ze·N(s) + 1/V(s), Eq. 9.

    %(Parameters: scaling, keq, w, devices, contact)s

    %(zop_returns)s
    """
    p = resolve_plant(plant)
    ww = as_frequencies(w)
    s = 1j * ww
    master = p.bv + p.mv * s
    if not contact:
        check_positive("af", af), check_positive("ad", ad), check_positive("keq", keq)
        return np.asarray(master, dtype=np.complex128)
    return np.asarray(z_ideal(af, ad, keq, ww) * p.n_s(s) + master)


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
@fill()
def zop_fp(
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    gn: float,
    keq: float,
    w: ArrayLike,
    plant: Plant | None = None,
    contact: bool = True,
) -> ComplexArray:
    """Impedance felt through the Force-Position coupling, Eq. 24-26 (C(s) = Bfp + Kfp/s).

    Zop = [nze·Ze + Af·C·V + Af + Ad·Gn·C] / [dze·Ze + Af·V + Ad·Gn·C·V] with
    nze = Af·Gn·C·V·N + Af·Gn·N and dze = Af·Gn·V·N.

    %(Parameters: scaling, gains, keq, w, devices, contact)s

    %(zop_returns)s
    """
    p = resolve_plant(plant)
    a, d, k, b, g = check_positives(af=af, ad=ad, kfp=kfp, bfp=bfp, gn=gn)
    ze = z_env(keq, w)
    s = 1j * as_frequencies(w)
    c = b + k / s
    v = p.v_s(s)
    n = p.n_s(s)
    num = a + a * c * v + d * g * c
    den = a * v + d * g * c * v
    if contact:
        num = num + a * g * n * (c * v + 1.0) * ze
        den = den + a * g * v * n * ze
    return np.asarray(num / den, dtype=np.complex128)


@dataclass(frozen=True)
class TransparencyApprox:
    """Table 1's asymptotes of the felt impedance (N·s/m, complex arrays over ω).

    Attributes
    ----------
    contact_low : numpy.ndarray
        Contact, low frequencies.
    free_low : numpy.ndarray
        Free motion, low frequencies.
    high : numpy.ndarray
        High frequencies, contact or not: the master's inertia Mv·jω.
    """

    contact_low: ComplexArray
    free_low: ComplexArray
    high: ComplexArray


@fill()
def approx_dff(
    af: float, ad: float, keq: float, w: ArrayLike, plant: Plant | None = None
) -> TransparencyApprox:
    """Table 1, DFF: contact (Af/Ad)·Ze + Bv, free motion Bv, high frequency Mv·jω.

    %(Parameters: scaling, keq, w, devices)s
    """
    p = resolve_plant(plant)
    ww = as_frequencies(w)
    ideal = z_ideal(af, ad, keq, ww)
    return TransparencyApprox(
        contact_low=ideal + p.bv,
        free_low=np.full(ww.shape, p.bv, dtype=np.complex128),
        high=np.asarray(1j * p.mv * ww),
    )


@fill()
def approx_fp(
    af: float,
    ad: float,
    kfp: float,
    gn: float,
    keq: float,
    w: ArrayLike,
    plant: Plant | None = None,
) -> TransparencyApprox:
    """Table 1, FP: contact Af·Kfp/(Ad·Kfp + Af·keq)·Ze (Eq. 27), free Af/(Ad·Gn) + Bv (Eq. 30).

    %(Parameters: scaling)s
    kfp : float
        Integral gain (N/m).
    gn : float
        Proportional velocity gain of the slave (m/(N·s)).
    %(keq)s
    %(w)s
    %(devices)s
    """
    p = resolve_plant(plant)
    a, d, k, g = check_positives(af=af, ad=ad, kfp=kfp, gn=gn)
    ww = as_frequencies(w)
    ze = z_env(keq, ww)
    return TransparencyApprox(
        contact_low=a * k / (d * k + a * keq) * ze,
        free_low=np.full(ww.shape, a / (d * g) + p.bv, dtype=np.complex128),
        high=np.asarray(1j * p.mv * ww),
    )
