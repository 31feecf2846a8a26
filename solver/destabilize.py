"""``stability.destabilizing``: the passive pair that makes a failing certificate grow.

The physics is ``bilatune.sim.destabilize`` (the construction and the pole of the simulated
loop); this turns it into the result's section.
"""

from __future__ import annotations

import dataclasses

from ..models import Plant
from ..sim import FPController
from ..sim.destabilize import destabilizing_pair
from .options import Gains
from .result import Destabilizing, LoopPole, PlantUsed, Termination

__all__ = ["destabilizing"]


def destabilizing(
    kc: float,
    af: float,
    ad: float,
    gains: Gains,
    plant: Plant,
    w_c: float | None,
    *,
    operator_damping: float = 0.0,
    band_top: float | None = None,
) -> Destabilizing:
    """The destabilizing hand and sample of FP ``gains`` (or why none), as a section.

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    af, ad : float
        Scaling factors (dimensionless).
    gains : Gains
        kfp (N/m), bfp (N·s/m), gn (m/(N·s)).
    plant : models.Plant
        The plant whose certificate fails (the nominal one, or a counterexample's).
    w_c : float or None
        The certificate's first failure (rad/s); None: none below π/Te.
    operator_damping : float
        The certificate's lower bound on the hand's damping (N·s/m): the hand built has at
        least this much.
    band_top : float, optional
        Top of the certificate's band (rad/s): the pair is sought inside it first.
    """
    if w_c is None:
        return Destabilizing(
            found=False, reason="every Llewellyn condition holds up to π/Te: nothing to build"
        )
    ctrl = FPController(gains.kfp, gains.bfp, gains.gn, af, ad, plant.te, plant.delay)
    d = destabilizing_pair(
        ctrl, kc, plant, w_c, operator_damping=operator_damping, band_top=band_top
    )
    if not d.found or d.pole is None or d.sample is None:
        return Destabilizing(found=False, reason=d.reason)
    z = d.pole
    return Destabilizing(
        found=True,
        reason=d.reason,
        plant=PlantUsed(**{f.name: getattr(plant, f.name) for f in dataclasses.fields(PlantUsed)}),
        hand=None if d.hand is None else Termination(**d.hand.to_dict()),
        environment=Termination(**d.sample.to_dict()),
        w=d.w,
        in_band=d.in_band,
        condition=d.condition,
        pole=LoopPole(
            re=z.real,
            im=z.imag,
            modulus=abs(z),
            growth_rate=float(d.growth_rate or 0.0),
            frequency=float(d.frequency or 0.0),
        ),
    )
