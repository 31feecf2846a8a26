"""The contact/free-motion trade-off: a front of certified FP tunings (epsilon-constraint)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .batch import solve_family
from .case import resolve
from .fp import Context, FPSolution, figures, solve_case
from .options import Requirements, TuneOptions, Weights
from .requests import PARETO, takes
from .result import AppliedScaling, ParetoPoint, ParetoResult
from .robust import is_general, nominal_certificate, twoport_check
from .robust_tune import GeneralCase, box_of, solve_general
from .tune import context

__all__ = ["ParetoResult", "pareto"]

#: Contact weight at the light end of the front (relative to free motion): with none, Kfp
#: would go to 0 and the front would stretch to an infinite contact error.
LIGHT_END = 1e-3


@takes(PARETO)
def pareto(kc: float, **options: Any) -> ParetoResult:
    """The front of contact_error against free_motion_error for cantilever ``kc``.

    Each point minimizes the free-motion error under a bound on the contact error (the
    epsilon-constraint method, which also finds non-convex parts of the front); bounds are
    log-spaced between the two extremes: the stiffest contact Llewellyn allows, and the
    lightest free motion with a token weight of 1e-3 on contact (none would drive Kfp to 0).
    Every point is certified like a tuning.

    %(Parameters: kc)s
    points : int
        Number of points, 2 to 200.
    plant, contact, scaling, band, margin, uncertainty, operator_damping
        As for ``solver.tune``; the weights and requirements are set per point.

    Returns
    -------
    ParetoResult
        ``status``, ``kc``, ``keq`` (N/m), ``scaling`` and the ``points``; its ``to_dict()`` is
        the JSON of /v1/pareto.
    """
    n = int(PARETO.check("points", options["points"]))  # type: ignore[call-overload]
    opts = TuneOptions.pick(options)
    case = resolve(kc, opts)
    k, keq, af, ad, s = case.kc, case.keq, case.af, case.ad, case.s
    base = context(opts)
    bv = opts.plant.bv
    general = opts.plant.delay != 0 or opts.operator_damping != 0.0 or opts.uncertainty is not None
    box = box_of(opts.uncertainty)

    def solve(c: Context) -> FPSolution:
        # With delay, operator damping or a box, each point by the finite-plant engine.
        if general:
            return solve_general(
                GeneralCase(c, opts.plant.delay, float(opts.operator_damping), box), s
            ).sol
        return solve_case(c, s)

    stiff = solve(base.with_weights(Weights(1.0, 0.0, 0.0), Requirements()))
    light = solve(base.with_weights(Weights(LIGHT_END, 1.0, 0.0), Requirements()))
    res = ParetoResult(
        status="optimal",
        kc=k,
        keq=keq,
        scaling=AppliedScaling(af=case.af, ad=case.ad),
        points=[],
        message=None,
    )
    if stiff.status != "optimal" or light.status != "optimal":
        res.status = "infeasible"
        res.message = "no certified FP gains exist for this band and plant"
        return res
    ec_lo, ec_hi = s / stiff.kfp, s / light.kfp
    ctxs = []
    for ec in np.geomspace(ec_lo, max(ec_hi, ec_lo * (1 + 1e-9)), n):
        ratio = min(1.0 / (1.0 + float(ec)) * (1.0 - 1e-9), 1.0 - 1e-12)
        ctxs.append(
            base.with_weights(Weights(0.0, 1.0, 0.0), Requirements(contact_stiffness_ratio=ratio))
        )
    # One family (the engine's batched path): the same s, the contact requirement moving along
    # the front; each point is the tuning its own request would give.
    sols: list[FPSolution] = (
        [solve(c) for c in ctxs]
        if general
        else solve_family([(c, s) for c in ctxs], [math.log(c.k_lo(s)) for c in ctxs])
    )
    pts: list[dict[str, Any]] = []
    for sol in sols:
        if sol.status != "optimal":
            continue
        certified, w_c = sol.certified, sol.w_c
        if is_general(opts):
            # With a delay or an operator damping: the point's own two-port decides.
            cert, _ = nominal_certificate(opts, sol.kfp, sol.bfp, sol.g)
            twoport = twoport_check(opts, sol.kfp, sol.bfp, sol.g)
            certified = cert.certified and (twoport is None or twoport.ok)
            w_c = cert.w_c
        pts.append(
            {
                **{
                    k: v
                    for k, v in figures(s, sol.kfp, sol.bfp, sol.g, bv).items()
                    if k != "damping_error"
                },
                "gains": {"kfp": sol.kfp, "bfp": sol.bfp, "gn": sol.g * af / ad},
                "certified": certified,
                "w_c": w_c,
            }
        )
    ec = np.array([p["contact_error"] for p in pts])
    en = np.array([p["free_motion_error"] for p in pts])
    slope = np.gradient(ec, en) if len(pts) > 1 else np.array([math.nan])
    for p, sl in zip(pts, slope, strict=False):
        p["slope"] = float(sl)
    res.points = [ParetoPoint.from_dict(p) for p in pts]
    return res
