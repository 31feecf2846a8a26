"""Analysis of given gains: limits and their checks, Llewellyn curves, felt impedances."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import models
from ..models._validate import check_positive
from .dff import dff_report
from .fp import figures
from .grids import certificate_grid, margins
from .options import TuneOptions, check_kc
from .result import clean

__all__ = ["analyze"]

MAX_CURVE_POINTS = 5000


def _z(v: Any) -> dict[str, list[float]]:
    a = np.asarray(v, dtype=np.complex128)
    return {
        "re": a.real.tolist(),
        "im": a.imag.tolist(),
        "mag": np.abs(a).tolist(),
        "phase_deg": np.degrees(np.angle(a)).tolist(),
    }


def _gains(gains: Any) -> tuple[float, float, float]:
    if not isinstance(gains, dict):
        raise ValueError("gains: required for scheme fp, an object {kfp, bfp, gn}")
    for key in gains:
        if key not in ("kfp", "bfp", "gn"):
            raise ValueError(f"gains.{key}: unknown field (allowed: bfp, gn, kfp)")
    out = []
    for key in ("kfp", "bfp", "gn"):
        if key not in gains:
            raise ValueError(f"gains.{key}: required")
        out.append(check_positive(f"gains.{key}", gains[key]))
    return out[0], out[1], out[2]


def analyze(
    kc: float,
    *,
    scheme: str = "fp",
    gains: Any = None,
    scaling: Any = None,
    plant: Any = None,
    contact: Any = None,
    band: Any = None,
    margin: float = 0.9,
    points: int = 200,
) -> dict[str, Any]:
    """Full stability and transparency report for given gains (FP) or scaling (DFF).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    scheme : {"fp", "dff"}
    gains : dict
        ``kfp`` (N/m), ``bfp`` (N·s/m), ``gn`` (m/(N·s)); required for FP.
    scaling, plant, contact, band, margin
        As for ``solver.tune``.
    points : int
        Frequencies of the curves, log-spaced from band.w_min to 0.99·π/Te (2 to 5000).

    Returns
    -------
    dict
        JSON-ready: ``scheme``, ``kc``, ``keq`` (N/m), ``scaling``, ``gains``, ``limits``,
        ``checks`` (each ``value``, ``bound``, ``ok``), ``stability``, ``transparency`` and
        ``curves`` (``w`` in rad/s; ``c1``, ``c2``, ``c3``; impedances in N·s/m as re, im,
        mag, phase_deg).
    """
    if scheme not in ("fp", "dff"):
        raise ValueError(f"scheme: must be fp or dff, got {scheme!r}")
    if isinstance(points, bool) or not isinstance(points, int):
        raise ValueError(f"points: must be an integer, got {points!r}")
    if not 2 <= points <= MAX_CURVE_POINTS:
        raise ValueError(f"points: must be in [2, {MAX_CURVE_POINTS}], got {points}")
    opts = TuneOptions.build(
        scheme=scheme, plant=plant, contact=contact, scaling=scaling, band=band, margin=margin
    )
    p = opts.plant
    k = check_kc(kc)
    keq = opts.keq(k)
    af, ad = opts.scaling.resolve(k)
    w = np.geomspace(opts.band.w_min, 0.99 * p.nyquist, points)
    ideal = models.z_ideal(af, ad, keq, w)
    out: dict[str, Any] = {
        "scheme": scheme,
        "kc": k,
        "keq": keq,
        "scaling": {"af": af, "ad": ad},
        "band": [opts.band.w_min, opts.band.w_max],
    }
    if scheme == "dff":
        dff = dff_report(af, ad, keq, opts.margin, p, opts.scaling, k)
        ap = models.approx_dff(af, ad, keq, w, p)
        out.update(
            gains=None,
            dff=dff,
            limits={"r_max": dff["r_max"], "r_allowed": dff["r_allowed"]},
            checks={
                "routh_hurwitz": {
                    "value": dff["r"],
                    "bound": dff["r_max"],
                    "ok": dff["r"] < dff["r_max"],
                },
                "routh_hurwitz_margin": {
                    "value": dff["r"],
                    "bound": dff["r_allowed"],
                    "ok": dff["stable"],
                },
            },
            stability={"certified": dff["stable"], "criterion": "routh_hurwitz"},
            transparency={"contact_stiffness_ratio": 1.0, "free_motion_damping": p.bv},
            curves={
                "w": w.tolist(),
                "zop_contact": _z(models.zop_dff(af, ad, keq, w, p, contact=True)),
                "zop_free": _z(models.zop_dff(af, ad, keq, w, p, contact=False)),
                "ideal": _z(ideal),
                "approx": {
                    "contact_low": _z(ap.contact_low),
                    "free_low": _z(ap.free_low),
                    "high": _z(ap.high),
                },
            },
        )
        result: dict[str, Any] = clean(out)
        return result
    kfp, bfp, gn = _gains(gains)
    g = gn * ad / af
    s = af * keq / ad
    bounds = models.fp_bounds(kfp, p)
    gn_lim = models.gn_limit(af, ad, kfp, bfp, p)
    grid = certificate_grid(p, opts.band)
    a, b, c3n, q2 = margins(grid, kfp, bfp, g, p.te)
    certified = bool(np.all(a >= 0) and np.all(b >= 0) and np.all(c3n >= 0))
    w_c = models.first_failure(af, ad, kfp, bfp, gn, p, w_min=opts.band.w_min)
    c1, c2, c3 = models.llewellyn(af, ad, kfp, bfp, gn, w, p)
    ap = models.approx_fp(af, ad, kfp, gn, keq, w, p)
    checks: dict[str, dict[str, Any]] = {
        "gn_limit": {"value": gn, "bound": gn_lim, "ok": gn < gn_lim},
        "gn_margin": {"value": gn, "bound": opts.margin * gn_lim, "ok": gn <= opts.margin * gn_lim},
        "bfp_min": {"value": bfp, "bound": bounds.bfp_min, "ok": bfp > bounds.bfp_min},
        "bfp_max": {"value": bfp, "bound": bounds.bfp_max, "ok": bfp < bounds.bfp_max},
        "kfp_max": {"value": kfp, "bound": bounds.kfp_max, "ok": kfp < bounds.kfp_max},
        "llewellyn": {
            "value": w_c,
            "bound": opts.band.w_max,
            "ok": certified,
        },
    }
    out.update(
        gains={"kfp": kfp, "bfp": bfp, "gn": gn},
        limits={
            "gn_lim": gn_lim,
            "kfp_max": bounds.kfp_max,
            "bfp_min": bounds.bfp_min,
            "bfp_max": bounds.bfp_max,
        },
        checks=checks,
        stability={
            "certified": certified and all(c["ok"] for c in checks.values()),
            "llewellyn_on_band": certified,
            "band": [opts.band.w_min, opts.band.w_max],
            "w_c": w_c,
            "c1_min": float(np.min(a / q2)),
            "c2_min": float(gn * np.min(b / q2)),
            "c3_min": float(2.0 * gn * np.min(c3n / (q2 * q2))),
            "certified_points": len(grid),
        },
        transparency=figures(s, kfp, bfp, g, p.bv),
        curves={
            "w": w.tolist(),
            "c1": c1.tolist(),
            "c2": c2.tolist(),
            "c3": c3.tolist(),
            "zop_contact": _z(models.zop_fp(af, ad, kfp, bfp, gn, keq, w, p, contact=True)),
            "zop_free": _z(models.zop_fp(af, ad, kfp, bfp, gn, keq, w, p, contact=False)),
            "ideal": _z(ideal),
            "approx": {
                "contact_low": _z(ap.contact_low),
                "free_low": _z(ap.free_low),
                "high": _z(ap.high),
            },
        },
    )
    result2: dict[str, Any] = clean(out)
    return result2
