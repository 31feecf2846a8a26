"""DFF advice: the sampled loop's verdict, the paper's bound beside it, the price of stability.

The verdict is the sampled loop's (``models.dff_r_max_sampled``: the loop the rig and
``bilatune.sim`` run, at Te with zero-order holds); the paper's continuous Routh-Hurwitz bound
(Eq. 6) stays in the report as ``r_max``, beside ``r_max_sampled``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..models import (
    SAMPLED_LOOP,
    Uncertainty,
    dff_gamma,
    dff_gamma_sampled,
    dff_poles,
    dff_poles_sampled,
    resolve_plant,
)
from ..models._doc import fill
from ..models.dff_robust import dff_gamma_sampled_robust
from .options import Scaling

__all__ = ["HAND_SPEED", "dff_report"]

#: Hand speed used to express the cost of a larger Ad as time (m/s): the paper's 1 cm/s.
HAND_SPEED = 0.01


@fill()
def dff_report(
    af: float,
    ad: float,
    keq: float,
    margin: float,
    plant: Any,
    scaling: Scaling,
    kc: float,
    uncertainty: Uncertainty | None = None,
) -> dict[str, Any]:
    """The DFF section of a result: verdict, bounds, poles and, when unstable, the two ways out.

    The verdict is the sampled loop's: R ≤ margin·r_max_sampled, where r_max_sampled =
    γ_s/keq bounds the loop described by ``loop`` (``models.SAMPLED_LOOP``). The paper's
    continuous bound r_max = γ/keq (Eq. 6) is reported beside it, with its own verdict
    ``stable_continuous``; it is several times larger (52.1 against 12.96 N/m for γ with the
    paper's plant at Te = 5 ms), so a scaling can pass it and still oscillate on the rig.

    %(Parameters: scaling, keq)s
    margin : float
        Required R ≤ margin·Rmax (dimensionless, in (0, 1)).
    plant : models.Plant
    scaling : Scaling
        For the operator's workspace and felt force.
    kc : float
        Cantilever stiffness (N/m), for the felt force at the reference deflection.
    uncertainty : models.Uncertainty, optional
        A box of plants: the verdict then uses ``r_max_sampled_robust``, a proven lower bound
        of γs/keq over the box (``models.dff_robust``), reported with the plant attaining the
        smallest γs found (``robust_plant``) and ``robust_gap``.

    Returns
    -------
    dict
        ``gamma`` and ``gamma_sampled`` (N/m); ``r``, ``r_max`` (the paper's, continuous) and
        ``r_max_sampled`` (dimensionless); ``r_allowed`` = margin·r_max_sampled; ``stable``
        (sampled, with the margin), ``stable_nominal`` (sampled, without), and
        ``stable_continuous`` (the paper's Routh-Hurwitz verdict, R < r_max); ``loop``
        (the sampled loop's structure, and its ``delay`` in samples); ``poles`` and
        ``max_real_pole`` (continuous, rad/s); ``poles_z`` and ``max_pole_modulus``
        (sampled, dimensionless); and ``ways_out`` (None when stable).
    """
    gamma = dff_gamma(plant)
    # plant.delay is per direction (models.TRANSMISSION_DELAY): the loop carries it twice.
    loop_delay = 2 * resolve_plant(plant).delay
    gamma_s = dff_gamma_sampled(plant, loop_delay)
    r = af / ad
    r_max = gamma / keq
    r_max_s = gamma_s / keq
    robust = None
    if uncertainty is not None:
        p = resolve_plant(plant)
        robust = dff_gamma_sampled_robust(p, uncertainty.box(p), loop_delay)
    # With a box the verdict uses the bound proven for every plant of it.
    r_used = r_max_s if robust is None else robust.gamma_lower / keq
    allowed = margin * r_used
    poles = dff_poles(af, ad, keq, plant)
    poles_z = dff_poles_sampled(af, ad, keq, plant, loop_delay)
    out: dict[str, Any] = {
        "gamma": gamma,
        "gamma_sampled": gamma_s,
        "r": r,
        "r_max": r_max,
        "r_max_sampled": r_max_s,
        "r_allowed": allowed,
        "margin": margin,
        "stable": bool(r <= allowed),
        "stable_nominal": bool(r < r_max_s),
        "stable_continuous": bool(r < r_max),
        "loop": {"structure": SAMPLED_LOOP, "te": resolve_plant(plant).te, "delay": loop_delay},
        "poles": [[float(p.real), float(p.imag)] for p in poles],
        "max_real_pole": float(np.max(poles.real)),
        "poles_z": [[float(p.real), float(p.imag)] for p in poles_z],
        "max_pole_modulus": float(np.max(np.abs(poles_z))),
        "ways_out": None,
    }
    if robust is not None:
        out["r_max_sampled_robust"] = robust.gamma_lower / keq
        out["robust_plant"] = dict(robust.plant)
        out["r_max_sampled_attained"] = robust.gamma_attained / keq
        out["robust_boxes"] = robust.boxes
        out["robust_converged"] = robust.converged
    if out["stable"]:
        return out
    # A box on which no positive R is proven (a lower bound of 0): no Ad is enough.
    ad_needed = af / allowed if allowed > 0.0 else math.inf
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
                if allowed > 0.0
                else "no ad is enough: the stable bound proven over the box is 0"
            ),
        },
        "lower_af": {
            "af": af_needed,
            "factor": af_needed / af,
            "felt_force_at_deflection": felt,
            "summary": (
                f"lower af to {af_needed:.4g} (x{af_needed / af:.3g}): forces feel "
                f"{af / af_needed:.3g} times weaker, {felt:.3g} N at {scaling.deflection:.3g} m"
                if af_needed > 0.0
                else "only af = 0 (no force felt): the stable bound proven over the box is 0"
            ),
        },
    }
    return out
