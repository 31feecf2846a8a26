"""``stability.destabilizing``: the passive pair that makes a failing certificate grow.

The physics and the section are ``bilatune.sim.destabilize``'s (the construction and the
pole of the simulated loop); this builds the controller a result describes and calls it.
"""

from __future__ import annotations

from typing import Any

from ..models import Plant
from ..sim import FPController
from ..sim.destabilize import Destabilizing, destabilizing_pair
from .options import Gains

__all__ = ["destabilizing"]


def destabilizing(
    kc: float,
    af: float,
    ad: float,
    gains: Gains,
    plant: Plant,
    w_c: float | None,
    **search: Any,
) -> Destabilizing:
    """The destabilizing hand and sample of FP ``gains`` (or why none).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    af, ad : float
        Scaling factors (dimensionless).
    gains : Gains
        kfp (N/m), bfp (N·s/m), gn (m/(N·s)).
    plant : models.Plant
        The plant whose certificate fails (the nominal one, or a counterexample's), with
        its transmission delay.
    w_c : float or None
        The certificate's first failure (rad/s); None: none below π/Te.
    **search
        ``operator_damping`` (N·s/m: the certificate's lower bound on the hand's damping)
        and ``band_top`` (rad/s: the top of its band), as for
        ``sim.destabilize.destabilizing_pair``.
    """
    if w_c is None:
        return Destabilizing(
            found=False, reason="every Llewellyn condition holds up to π/Te: nothing to build"
        )
    ctrl = FPController(gains.kfp, gains.bfp, gains.gn, af, ad, plant.te, plant.delay)
    return destabilizing_pair(ctrl, kc, plant, w_c, **search)
