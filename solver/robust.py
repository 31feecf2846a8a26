"""The certificates of a request beyond the nominal paper's: delay, operator damping, a box.

``nominal_certificate`` is the exact certificate of FP gains for the request's plant with its
transmission delay and operator damping (the closed form of ``models.llewellyn_poly``
without them); ``robust_stability`` is ``stability.robust`` when the request gives an
``uncertainty`` (``models.robust.robust_certificate`` for FP).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import models
from ..models._doc import fill
from ..models.llewellyn_poly import LlewellynCertificate
from ..models.robust import general_certificate, robust_certificate
from ..models.twoport_stability import twoport_stable
from .options import TuneOptions
from .result import Check, RobustPoint, RobustStability
from .sip import spectral_radius

__all__ = [
    "MINIMA_POINTS",
    "ROBUST_BOXES",
    "dff_robust_stability",
    "is_general",
    "nominal_certificate",
    "robust_stability",
    "twoport_check",
]

#: Grid of the reported minima with delay or damping (the certificate itself is proven).
MINIMA_POINTS = 4001
#: Boxes of a request's robust certificate without delay; with d samples of delay the
#: polynomials have degree 2 + 2d and each box costs ~(1 + d)² more: the budget shrinks so.
ROBUST_BOXES = 4000

#: The Parameters section of the functions of a request's FP gains.
_GAINS_OF_A_REQUEST = fill(
    request_gains="Parameters\n----------\nopts : TuneOptions\n"
    "kfp, bfp, g : float\n    Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s))."
)


def is_general(opts: TuneOptions) -> bool:
    """Whether the request has a delay or an operator damping (not the paper's two-port)."""
    return opts.plant.delay != 0 or opts.operator_damping != 0.0


@_GAINS_OF_A_REQUEST
def nominal_certificate(
    opts: TuneOptions, kfp: float, bfp: float, g: float
) -> tuple[LlewellynCertificate, tuple[float, float, float]]:
    """The certificate of FP gains with the request's delay and damping, and the minima.

    %(request_gains)s

    Returns
    -------
    cert : models.LlewellynCertificate
        Proven on the band (method "exact") or the grid fallback.
    minima : (float, float, float)
        C1 (m/(N·s)), C2/gn (dimensionless), C3/gn (m/(N·s)) minima on a log grid of the band
        (``MINIMA_POINTS`` points, the ends included).
    """
    p, band, bo = opts.plant, opts.band, opts.operator_damping
    cert = general_certificate(
        kfp, bfp, g, p, band.w_min, band.w_max, delay=p.delay, operator_damping=bo
    )
    w = np.geomspace(band.w_min, band.w_max, MINIMA_POINTS)
    c1, c2n, c3n = models.llewellyn_normalized(
        kfp, bfp, g, w, p, delay=p.delay, operator_damping=bo
    )
    return cert, (float(np.min(c1)), float(np.min(c2n)), float(np.min(c3n)))


@_GAINS_OF_A_REQUEST
def twoport_check(opts: TuneOptions, kfp: float, bfp: float, g: float) -> Check | None:
    """``checks.twoport``: the two-port's own poles inside the unit circle; None without a
    delay or an operator damping (the paper's two-port, kept stable by the algebraic bounds).

    Llewellyn's conditions prove absolute stability of a stable two-port only: with a delay,
    gains can meet them on the band while a pole of the two-port lies outside the circle.

    %(request_gains)s

    Returns
    -------
    Check or None
        value: the spectral radius (dimensionless, in floats); bound 1; ok: proven stable.
    """
    if not is_general(opts):
        return None
    p, b = opts.plant, opts.operator_damping
    proven = twoport_stable(kfp, bfp, g, p, None, p.delay, b) is True
    return Check(value=spectral_radius(kfp, bfp, g, p, p.delay, b), bound=1.0, ok=proven)


def robust_stability(
    opts: TuneOptions, kfp: float, bfp: float, g: float, gn: float
) -> RobustStability | None:
    """``stability.robust`` of FP gains: None without uncertainty.

    Parameters
    ----------
    opts : TuneOptions
    kfp, bfp, g, gn : float
        Gains (N/m, N·s/m), g = Gn·Ad/Af (m/(N·s)) and Gn (m/(N·s)).

    Returns
    -------
    RobustStability or None
    """
    if opts.uncertainty is None:
        return None
    rc = robust_certificate(
        kfp,
        bfp,
        g,
        opts.plant,
        opts.uncertainty.box(opts.plant),
        opts.band.w_min,
        opts.band.w_max,
        gn=gn,
        operator_damping=opts.operator_damping,
        max_boxes=max(16, ROBUST_BOXES // (1 + opts.plant.delay) ** 2),
    )
    certified, method = rc.certified, rc.method
    if certified is True:
        # The conditions hold on the whole box; they presuppose a stable two-port there.
        box = {
            n: iv for n, iv in opts.uncertainty.box(opts.plant).items() if n in ("mv", "bv", "te")
        }
        stable = twoport_stable(
            kfp, bfp, g, opts.plant, box, opts.plant.delay, opts.operator_damping
        )
        if stable is not True:
            certified = None if stable is None else False
            method += "; the two-port itself is " + (
                "unstable at a plant of the box" if stable is False else "not proven stable"
            )
    return RobustStability(
        certified=certified,
        method=method,
        boxes=rc.boxes,
        worst=None if rc.worst is None else RobustPoint(**rc.worst),
        counterexample=None if rc.counterexample is None else RobustPoint(**rc.counterexample),
    )


def dff_robust_stability(dff: dict[str, Any]) -> RobustStability | None:
    """``stability.robust`` of a DFF report (``solver.dff.dff_report``): None without a box.

    certified is true when R ≤ margin·r_max_sampled_robust (a bound proven for every plant of
    the box), false when R > margin·r_max_sampled_attained (``robust_plant`` fails the
    verdict), null in between (the bound's gap did not close within the budget).
    """
    if "r_max_sampled_robust" not in dff:
        return None
    r, m = dff["r"], dff["margin"]
    certified: bool | None
    if r <= m * dff["r_max_sampled_robust"]:
        certified = True
    elif r > m * dff["r_max_sampled_attained"]:
        certified = False
    else:
        certified = None
    return RobustStability(
        certified=certified,
        method=(
            "branch and bound over (mv, bv, tau1, tau2, te) with Arb enclosures of the sampled "
            "loop's crossing gains on the unit circle: dff.r_max_sampled_robust is a proven "
            "lower bound of gamma_s/keq over the box, dff.r_max_sampled_attained its value at "
            "dff.robust_plant"
        ),
        boxes=dff["robust_boxes"],
        worst=None,
        counterexample=None,
    )
