"""The contact/free-motion trade-off: a front of certified FP tunings (epsilon-constraint)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .fp import FPSolution, figures, solve_case
from .options import Requirements, TuneOptions, Weights, check_kc
from .result import clean
from .tune import context

__all__ = ["ParetoResult", "pareto"]

MAX_POINTS = 200
#: Contact weight at the light end of the front (relative to free motion): with none, Kfp
#: would go to 0 and the front would stretch to an infinite contact error.
LIGHT_END = 1e-3


@dataclass
class ParetoResult:
    """Points of the front, from the stiffest contact to the lightest free motion.

    Attributes
    ----------
    kc, keq : float
        Cantilever and environment stiffness (N/m).
    scaling : dict
        ``af``, ``ad`` (dimensionless).
    points : list of dict
        Each: ``contact_error``, ``free_motion_error`` (dimensionless),
        ``contact_stiffness_ratio`` (dimensionless), ``free_motion_damping`` (N·s/m), ``gains``
        (``kfp`` N/m, ``bfp`` N·s/m, ``gn`` m/(N·s)), ``certified``, ``w_c`` (rad/s) and
        ``slope`` = d contact_error / d free_motion_error (dimensionless; what one more unit of
        free-motion error buys in contact error, ≤ 0).
    """

    kc: float
    keq: float
    scaling: dict[str, float]
    points: list[dict[str, Any]] = field(default_factory=list)
    status: str = "optimal"
    message: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        out: dict[str, Any] = clean(
            {
                "status": self.status,
                "kc": self.kc,
                "keq": self.keq,
                "scaling": self.scaling,
                "points": self.points,
                "message": self.message,
            }
        )
        return out


def pareto(kc: float, *, points: int = 20, **options: Any) -> ParetoResult:
    """The front of contact_error against free_motion_error for cantilever ``kc``.

    Each point minimizes the free-motion error under a bound on the contact error (the
    epsilon-constraint method, which also finds non-convex parts of the front); bounds are
    log-spaced between the two extremes: the stiffest contact Llewellyn allows, and the
    lightest free motion with a token weight of 1e-3 on contact (none would drive Kfp to 0).
    Every point is certified like a tuning.

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    points : int
        Number of points, 2 to 200.
    **options
        The options of ``solver.tune`` (``weights`` and ``requirements`` are set per point).

    Returns
    -------
    ParetoResult
    """
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= MAX_POINTS:
        raise ValueError(f"points: must be an integer in [2, {MAX_POINTS}], got {points!r}")
    options = {k: v for k, v in options.items() if k not in ("weights", "requirements")}
    opts = TuneOptions.build(**options)
    k = check_kc(kc)
    keq = opts.keq(k)
    af, ad = opts.scaling.resolve(k)
    s = af * keq / ad
    base = context(opts)
    bv = opts.plant.bv
    stiff = solve_case(base.with_weights(Weights(1.0, 0.0, 0.0), Requirements()), s)
    light = solve_case(base.with_weights(Weights(LIGHT_END, 1.0, 0.0), Requirements()), s)
    res = ParetoResult(kc=k, keq=keq, scaling={"af": af, "ad": ad})
    if stiff.status != "optimal" or light.status != "optimal":
        res.status = "infeasible"
        res.message = "no certified FP gains exist for this band and plant"
        return res
    ec_lo, ec_hi = s / stiff.kfp, s / light.kfp
    sols: list[FPSolution] = []
    for ec in np.geomspace(ec_lo, max(ec_hi, ec_lo * (1 + 1e-9)), points):
        ratio = min(1.0 / (1.0 + float(ec)) * (1.0 - 1e-9), 1.0 - 1e-12)
        ctx = base.with_weights(Weights(0.0, 1.0, 0.0), Requirements(contact_stiffness_ratio=ratio))
        sols.append(solve_case(ctx, s))
    pts: list[dict[str, Any]] = []
    for sol in sols:
        if sol.status != "optimal":
            continue
        pts.append(
            {
                **{
                    k: v
                    for k, v in figures(s, sol.kfp, sol.bfp, sol.g, bv).items()
                    if k != "damping_error"
                },
                "gains": {"kfp": sol.kfp, "bfp": sol.bfp, "gn": sol.g * af / ad},
                "certified": sol.certified,
                "w_c": sol.w_c,
            }
        )
    ec = np.array([p["contact_error"] for p in pts])
    en = np.array([p["free_motion_error"] for p in pts])
    slope = np.gradient(ec, en) if len(pts) > 1 else np.array([math.nan])
    for p, sl in zip(pts, slope, strict=False):
        p["slope"] = float(sl)
    res.points = pts
    return res
