"""Direct Force Feedback advice: the Routh-Hurwitz verdict and the price of stability."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..models import dff_gamma, dff_poles
from .options import Scaling

__all__ = ["HAND_SPEED", "dff_report"]

#: Hand speed used to express the cost of a larger Ad as time (m/s): the paper's 1 cm/s.
HAND_SPEED = 0.01


def dff_report(
    af: float, ad: float, keq: float, margin: float, plant: Any, scaling: Scaling, kc: float
) -> dict[str, Any]:
    """The DFF section of a result: verdict, poles and, when unstable, the two ways out.

    Parameters
    ----------
    af, ad : float
        Force and motion scaling factors (dimensionless).
    keq : float
        Environment stiffness (N/m).
    margin : float
        Required R ≤ margin·Rmax (dimensionless, in (0, 1)).
    plant : models.Plant
    scaling : Scaling
        For the operator's workspace and felt force.
    kc : float
        Cantilever stiffness (N/m), for the felt force at the reference deflection.

    Returns
    -------
    dict
        ``gamma`` (N/m), ``r`` and ``r_max`` (dimensionless), ``r_allowed`` = margin·r_max,
        ``stable`` (with the margin), ``stable_nominal`` (without), ``poles`` and
        ``max_real_pole`` (rad/s), and ``ways_out`` (None when stable).
    """
    gamma = dff_gamma(plant)
    r = af / ad
    r_max = gamma / keq
    allowed = margin * r_max
    poles = dff_poles(af, ad, keq, plant)
    out: dict[str, Any] = {
        "gamma": gamma,
        "r": r,
        "r_max": r_max,
        "r_allowed": allowed,
        "margin": margin,
        "stable": bool(r <= allowed),
        "stable_nominal": bool(r < r_max),
        "poles": [[float(p.real), float(p.imag)] for p in poles],
        "max_real_pole": float(np.max(poles.real)),
        "ways_out": None,
    }
    if out["stable"]:
        return out
    ad_needed = af / allowed
    af_needed = allowed * ad
    travel = scaling.slave_range * ad_needed  # handle travel to cross the slave's range (m)
    felt = af_needed * kc * scaling.deflection  # force felt at the reference deflection (N)
    out["ways_out"] = {
        "raise_ad": {
            "ad": ad_needed,
            "factor": ad_needed / ad,
            "handle_travel": travel,
            "exceeds_master_range": bool(travel > scaling.master_range),
            "time_to_cross_slave_range": travel / HAND_SPEED,
            "summary": (
                f"raise ad to {ad_needed:.4g} ({ad_needed / ad:.3g}x): the hand moves "
                f"{ad_needed / ad:.3g} times further; crossing the {scaling.slave_range:.3g} m "
                f"slave range takes {travel / HAND_SPEED:.3g} s at 1 cm/s"
            ),
        },
        "lower_af": {
            "af": af_needed,
            "factor": af_needed / af,
            "felt_force_at_deflection": felt,
            "summary": (
                f"lower af to {af_needed:.4g} (x{af_needed / af:.3g}): forces feel "
                f"{af / af_needed:.3g} times weaker, {felt:.3g} N at {scaling.deflection:.3g} m"
            ),
        },
    }
    return out
