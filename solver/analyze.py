"""Analysis of given gains: limits and their checks, Llewellyn curves, felt impedances."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .. import models
from ..models._validate import ValidationError
from .case import resolve
from .curves import impedance_curves, llewellyn_curves
from .destabilize import destabilizing
from .dff import dff_report
from .fp import figures
from .options import TuneOptions, coerce_gains
from .requests import ANALYZE, takes
from .result import (
    AnalyzeResult,
    Check,
    Checks,
    Curves,
    DffReport,
    Limits,
    Stability,
    Transparency,
)
from .robust import (
    dff_robust_stability,
    is_general,
    nominal_certificate,
    robust_stability,
    twoport_check,
)

__all__ = ["analyze"]


@takes(ANALYZE)
def analyze(kc: float, **options: Any) -> AnalyzeResult:
    """Full stability and transparency report for given gains (FP) or scaling (DFF).

    %(Parameters: kc)s
    scheme : {"fp", "dff"}
    gains : dict or Gains
        ``kfp`` (N/m), ``bfp`` (N·s/m), ``gn`` (m/(N·s)); required for FP.
    scaling, plant, contact, band, margin, uncertainty, operator_damping
        As for ``solver.tune``.
    points : int
        Frequencies of the curves, log-spaced from band.w_min to 0.99·π/Te (2 to 5000).

    Returns
    -------
    AnalyzeResult
        ``scheme``, ``kc``, ``keq`` (N/m), ``scaling``, ``band``, ``gains``, ``limits``,
        ``checks`` (each ``value``, ``bound``, ``ok``), ``stability``, ``transparency`` and
        ``curves`` (``w`` in rad/s; ``c1``, ``c2``, ``c3``; impedances in N·s/m); its
        ``to_dict()`` is the JSON of /v1/analyze.

    Raises
    ------
    ValidationError
        Naming the field at fault.
    """
    scheme, gains = ANALYZE.check("scheme", options["scheme"]), options["gains"]
    n = int(ANALYZE.check("points", options["points"]))  # type: ignore[call-overload]
    opts = TuneOptions.pick(options)
    if scheme == "dff" and gains is not None:
        raise ValidationError("gains", "DFF has no gains; leave them out or use scheme fp")
    case = resolve(kc, opts)
    p = opts.plant
    w = np.geomspace(opts.band.w_min, 0.99 * p.nyquist, n)
    band_pair = [opts.band.w_min, opts.band.w_max]
    head: dict[str, Any] = {
        "scheme": scheme,
        "kc": case.kc,
        "keq": case.keq,
        "scaling": case.scaling,
        "band": band_pair,
    }
    if scheme == "dff":
        dff = dff_report(
            case.af, case.ad, case.keq, opts.margin, p, opts.scaling, case.kc, opts.uncertainty
        )
        return AnalyzeResult(
            **head,
            gains=None,
            dff=DffReport.from_dict(dff),
            limits=Limits(r_max=dff["r_max"], r_allowed=dff["r_allowed"]),
            checks=Checks(
                routh_hurwitz=Check(value=dff["r"], bound=dff["r_max"], ok=dff["r"] < dff["r_max"]),
                routh_hurwitz_margin=Check(
                    value=dff["r"], bound=dff["r_allowed"], ok=dff["stable"]
                ),
            ),
            stability=Stability(
                certified=dff["stable"],
                criterion="routh_hurwitz",
                robust=dff_robust_stability(dff),
            ),
            transparency=Transparency(contact_stiffness_ratio=1.0, free_motion_damping=p.bv),
            curves=Curves(w=w.tolist(), **impedance_curves(case, None, w)),
        )
    g = coerce_gains(gains)
    kfp, bfp, gn = g.kfp, g.bfp, g.gn
    gs = gn * case.ad / case.af
    bounds = models.fp_bounds(kfp, p)
    gn_lim = models.gn_limit(case.af, case.ad, kfp, bfp, p)
    if is_general(opts):
        # The delayed, damped two-port: proven with enclosures (models.robust).
        cert, (m1, m2, m3) = nominal_certificate(opts, kfp, bfp, gs)
    else:
        # Exact: proven on the band, w_c the first root up to π/Te (models.llewellyn_poly).
        cert = models.llewellyn_certificate(
            kfp, bfp, gs, p, w_min=opts.band.w_min, w_max=opts.band.w_max
        )
        m1, m2, m3 = models.llewellyn_minima(kfp, bfp, gs, p, opts.band.w_min, opts.band.w_max)
    on_band, w_c = cert.certified, cert.w_c
    checks = Checks(
        gn_limit=Check(value=gn, bound=gn_lim, ok=gn < gn_lim),
        gn_margin=Check(value=gn, bound=opts.margin * gn_lim, ok=gn <= opts.margin * gn_lim),
        bfp_min=Check(value=bfp, bound=bounds.bfp_min, ok=bfp > bounds.bfp_min),
        bfp_max=Check(value=bfp, bound=bounds.bfp_max, ok=bfp < bounds.bfp_max),
        kfp_max=Check(value=kfp, bound=bounds.kfp_max, ok=kfp < bounds.kfp_max),
        llewellyn=Check(value=w_c, bound=opts.band.w_max, ok=on_band),
        twoport=twoport_check(opts, kfp, bfp, gs),
    )
    all_ok = all(c is None or c.ok for c in checks.values())
    robust = robust_stability(opts, kfp, bfp, gs, gn)
    return AnalyzeResult(
        **head,
        gains=g,
        limits=Limits(
            gn_lim=gn_lim,
            kfp_max=bounds.kfp_max,
            bfp_min=bounds.bfp_min,
            bfp_max=bounds.bfp_max,
        ),
        checks=checks,
        stability=Stability(
            certified=on_band and all_ok,
            llewellyn_on_band=on_band,
            band=band_pair,
            w_c=w_c,
            c1_min=m1,
            c2_min=gn * m2,
            c3_min=gn * m3,
            certified_points=None,
            method=cert.method,
            robust=robust,
            destabilizing=_destabilizing(case, g, p, opts, on_band, w_c, robust),
        ),
        transparency=Transparency(**figures(case.s, kfp, bfp, gs, p.bv)),
        curves=Curves(w=w.tolist(), **llewellyn_curves(case, g, w), **impedance_curves(case, g, w)),
    )


def _destabilizing(
    case: Any,
    g: Any,
    p: models.Plant,
    opts: TuneOptions,
    on_band: bool,
    w_c: float | None,
    robust: Any,
) -> Any:
    """``stability.destabilizing``: where the nominal certificate fails, its plant's pair;
    where only the robust one does, the counterexample's plant's. None when neither fails."""
    b = opts.operator_damping
    if not on_band:
        return destabilizing(
            case.kc, case.af, case.ad, g, p, w_c, operator_damping=b, band_top=opts.band.w_max
        )
    if robust is not None and robust.certified is False and robust.counterexample is not None:
        ce = robust.counterexample
        plant = dataclasses.replace(p, mv=ce.mv, bv=ce.bv, te=ce.te)
        w_from = min(ce.w, opts.band.w_min)
        return destabilizing(
            case.kc,
            case.af,
            case.ad,
            g,
            plant,
            w_from,
            operator_damping=b,
            band_top=opts.band.w_max,
        )
    return None
