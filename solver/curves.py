"""Curves on a frequency grid: the felt impedances and Llewellyn's conditions of a case.

Computed once here for ``analyze`` and the plots; ``complex_curve`` is the one serialiser of
complex curves (real, imaginary, magnitude, phase unwrapped along the grid).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import models
from ..models._json import json_ready
from .case import Case
from .options import Gains

__all__ = ["complex_curve", "impedance_curves", "llewellyn_curves", "llewellyn_envelope"]

FloatArray = NDArray[np.float64]


def _list(a: ArrayLike) -> list[Any]:
    """Array to a JSON-ready list: non-finite values become None."""
    out: list[Any] = json_ready(np.asarray(a, dtype=np.float64))
    return out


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


#: Points per uncertain parameter (Mv, Bv, Te) of the plants an envelope is drawn from.
ENVELOPE_POINTS = 5


def llewellyn_envelope(case: Case, gains: Gains, w: FloatArray) -> dict[str, Any] | None:
    """Each condition's least and greatest value over the box, on ``w`` (rad/s).

    Drawn from a grid of plants of the box (``ENVELOPE_POINTS`` per uncertain Mv, Bv, Te,
    corners included; τ1, τ2 do not enter FP's two-port): a picture of the spread, not a
    proof (``stability.robust`` is the proof). None without uncertainty. Beyond a plant's own
    Nyquist frequency π/Te its conditions do not exist: the envelope is null there.
    """
    unc = case.opts.uncertainty
    if unc is None:
        return None
    plant = case.opts.plant
    box = unc.box(plant)
    axes = [
        np.linspace(*box[n], ENVELOPE_POINTS) if box[n][1] > box[n][0] else [box[n][0]]
        for n in ("mv", "bv", "te")
    ]
    lo = np.full((3, w.shape[0]), np.inf)
    hi = np.full((3, w.shape[0]), -np.inf)
    n = 0
    damping = float(case.opts.operator_damping)
    for mv in axes[0]:
        for bv in axes[1]:
            for te in axes[2]:
                p = models.Plant(
                    mv=float(mv),
                    bv=float(bv),
                    tau1=plant.tau1,
                    tau2=plant.tau2,
                    te=float(te),
                    delay=plant.delay,
                )
                inside = w < p.nyquist
                c = np.vstack(
                    models.llewellyn(
                        case.af,
                        case.ad,
                        gains.kfp,
                        gains.bfp,
                        gains.gn,
                        w[inside],
                        p,
                        operator_damping=damping,
                    )
                )
                lo[:, inside] = np.minimum(lo[:, inside], c)
                hi[:, inside] = np.maximum(hi[:, inside], c)
                n += 1
    out: dict[str, Any] = {"plants": n}
    for i, name in enumerate(("c1", "c2", "c3")):
        out[name] = {"min": _list(lo[i]), "max": _list(hi[i])}
    return out
