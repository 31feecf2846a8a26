"""Curves on a frequency grid: the felt impedances and Llewellyn's conditions of a case.

Computed once here for ``analyze`` and the plots; ``complex_curve`` is the one serialiser of
complex curves (real, imaginary, magnitude, phase unwrapped along the grid).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import models
from .case import Case
from .options import Gains

__all__ = ["complex_curve", "impedance_curves", "llewellyn_curves"]

FloatArray = NDArray[np.float64]


def _list(a: ArrayLike) -> list[Any]:
    """Array to a JSON-ready list: non-finite values become None."""
    arr = np.asarray(a, dtype=np.float64)
    return [float(x) if np.isfinite(x) else None for x in arr.tolist()]


def complex_curve(z: ArrayLike) -> dict[str, list[Any]]:
    """A complex curve as ``{re, im, mag, phase_deg}`` (phase in degrees, unwrapped)."""
    a = np.asarray(z, dtype=np.complex128)
    return {
        "re": _list(a.real),
        "im": _list(a.imag),
        "mag": _list(np.abs(a)),
        "phase_deg": _list(np.degrees(np.unwrap(np.angle(a)))),
    }


def impedance_curves(case: Case, gains: Gains | None, w: FloatArray) -> dict[str, Any]:
    """Felt impedance Zop in contact and free motion, the ideal (Af/Ad)·Ze and Table 1's
    asymptotes, each a ``complex_curve`` (N·s/m), for FP ``gains`` or DFF (None)."""
    plant, keq, af, ad = case.opts.plant, case.keq, case.af, case.ad
    if gains is None:
        contact = models.zop_dff(af, ad, keq, w, plant)
        free = models.zop_dff(af, ad, keq, w, plant, contact=False)
        approx = models.approx_dff(af, ad, keq, w, plant)
    else:
        k, b, g = gains.kfp, gains.bfp, gains.gn
        contact = models.zop_fp(af, ad, k, b, g, keq, w, plant)
        free = models.zop_fp(af, ad, k, b, g, keq, w, plant, contact=False)
        approx = models.approx_fp(af, ad, k, g, keq, w, plant)
    return {
        "zop_contact": complex_curve(contact),
        "zop_free": complex_curve(free),
        "ideal": complex_curve(models.z_ideal(af, ad, keq, w)),
        "approx": {
            "contact_low": complex_curve(approx.contact_low),
            "free_low": complex_curve(approx.free_low),
            "high": complex_curve(approx.high),
        },
    }


def llewellyn_curves(case: Case, gains: Gains, w: FloatArray) -> dict[str, Any]:
    """Llewellyn's C1, C2 (m/(N·s)) and C3 (m²/(N·s)²) of FP ``gains`` on ``w`` (rad/s)."""
    c1, c2, c3 = models.llewellyn(
        case.af,
        case.ad,
        gains.kfp,
        gains.bfp,
        gains.gn,
        w,
        case.opts.plant,
        operator_damping=case.opts.operator_damping,
    )
    return {"c1": _list(c1), "c2": _list(c2), "c3": _list(c3)}
