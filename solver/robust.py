"""The certificates of a request beyond the nominal paper's: delay, operator damping, a box.

``nominal_certificate`` is the exact certificate of FP gains for the request's plant with its
transmission delay and operator damping (the closed form of ``models.llewellyn_poly``
without them); ``robust_stability`` is ``stability.robust`` when the request gives an
``uncertainty`` (``models.robust.robust_certificate`` for FP).
"""

from __future__ import annotations

import numpy as np

from .. import models
from ..models.llewellyn_poly import LlewellynCertificate
from ..models.robust import general_certificate, robust_certificate
from .options import TuneOptions
from .result import RobustPoint, RobustStability

__all__ = ["MINIMA_POINTS", "is_general", "nominal_certificate", "robust_stability"]

#: Grid of the reported minima with delay or damping (the certificate itself is proven).
MINIMA_POINTS = 4001


def is_general(opts: TuneOptions) -> bool:
    """Whether the request has a delay or an operator damping (not the paper's two-port)."""
    return opts.plant.delay != 0 or opts.operator_damping != 0.0


def nominal_certificate(
    opts: TuneOptions, kfp: float, bfp: float, g: float
) -> tuple[LlewellynCertificate, tuple[float, float, float]]:
    """The certificate of FP gains with the request's delay and damping, and the minima.

    Parameters
    ----------
    opts : TuneOptions
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).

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
    )
    return RobustStability(
        certified=rc.certified,
        method=rc.method,
        boxes=rc.boxes,
        worst=None if rc.worst is None else RobustPoint(**rc.worst),
        counterexample=None if rc.counterexample is None else RobustPoint(**rc.counterexample),
    )
