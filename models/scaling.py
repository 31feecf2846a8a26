"""Scaling factors from the operator's needs (Sections 3.5, 4.4.1, 4.5; ref. [4])."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._doc import fill, option, option_params
from ._validate import ValidationError, check_positives, positive, specs

__all__ = ["OperatorNeeds", "ScalingIndicators", "scale_factors", "scaling_indicators"]


@option
class OperatorNeeds:
    """What the operator needs of the scaling: the options ``scale_factors`` derives it from."""

    felt_force: float = positive(5.0, "N", "Force the operator should feel")
    deflection: float = positive(5e-7, "m", "Cantilever deflection that should produce felt_force")
    master_range: float = positive(0.25, "m", "Motion range of the haptic handle")
    slave_range: float = positive(5e-6, "m", "Motion range of the nanotranslator")


_NEEDS = specs(OperatorNeeds)
_NEEDS_DOC = option_params(OperatorNeeds)


@fill(needs=_NEEDS_DOC)
def scale_factors(
    kc: float,
    felt_force: float = _NEEDS["felt_force"].default,
    deflection: float = _NEEDS["deflection"].default,
    master_range: float = _NEEDS["master_range"].default,
    slave_range: float = _NEEDS["slave_range"].default,
) -> tuple[float, float]:
    """Force and motion scaling factors from the force to feel and the workspaces.

    Af = felt_force / (kc·deflection): the deflection ``deflection`` of the cantilever is felt as
    ``felt_force`` at the handle. Ad = master_range / slave_range: the handle's range maps onto
    the slave's.

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    %(needs)s

    Returns
    -------
    af, ad : float
        Force amplification (dimensionless) and motion reduction (dimensionless).
    """
    k, f, d, m, s = check_positives(
        kc=kc,
        felt_force=felt_force,
        deflection=deflection,
        master_range=master_range,
        slave_range=slave_range,
    )
    kd = k * d
    if not 0.0 < kd < math.inf:
        raise ValidationError("kc", f"kc·deflection = {kd!r} N is out of the floating-point range")
    af, ad = f / kd, m / s
    if not (math.isfinite(af) and math.isfinite(ad) and af > 0 and ad > 0):
        name = "felt_force" if not (math.isfinite(af) and af > 0) else "slave_range"
        raise ValidationError(name, "gives a scaling factor out of the floating-point range")
    return af, ad


@dataclass(frozen=True)
class ScalingIndicators:
    """How far a scaling is from the dimensional-analysis ideals of ref. [4].

    Attributes
    ----------
    surface : float
        log10(Af/Ad): 0 for surface-dominated interactions (Af = Ad) (decades).
    structural : float
        log10(Af/Ad²): 0 for structurally dominated interactions (Af = Ad²) (decades).
    ratio : float
        R = Af/Ad, the DFF loop gain ratio (dimensionless).
    """

    surface: float
    structural: float
    ratio: float


def scaling_indicators(af: float, ad: float) -> ScalingIndicators:
    """Distances of (Af, Ad) from Af = Ad and Af = Ad², in decades.

    Parameters
    ----------
    af : float
        Force amplification (dimensionless).
    ad : float
        Motion reduction (dimensionless).

    Returns
    -------
    ScalingIndicators
        The two distances and the ratio Af/Ad.
    """
    a, d = check_positives(af=af, ad=ad)
    return ScalingIndicators(
        surface=math.log10(a / d), structural=math.log10(a / d**2), ratio=a / d
    )
