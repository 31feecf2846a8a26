"""The data behind bilatune's plots, as JSON-ready dicts (compute here, draw in app/plots.py).

Every curve is evaluated with models/ (the felt impedance, Llewellyn's conditions, the DFF
Routh-Hurwitz bound) at gains that are either given or tuned with ``solver.tune``; nothing is
drawn here. ``plot_data(kind, **options)`` is the one entry point:

=============  ==========================================================================
kind           what it holds
=============  ==========================================================================
``bode``       |Zop| and phase in contact and free motion, the ideal (Af/Ad)·Ze and
               Table 1's asymptotes (the paper's Figs. 5, 6, 12, 13)
``llewellyn``  C1, C2, C3 against ω, the band and ω_c (Fig. 14)
``region``     the DFF stable region R = Af/Ad < Rmax = γ/keq in (Ad, Af) for several keq (Fig. 7)
``sweep``      the tuned gains and transparency against kc, from a sweep's results
``pareto``     the contact/free-motion front of ``solver.pareto``
``approach``   the force felt and Af·Fe against time of ``solver.simulate``, events marked
               (the paper's Figs. 8-10, 15)
=============  ==========================================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .. import models
from ..models._validate import ValidationError
from .case import Case, NoResultError, resolve
from .curves import impedance_curves, llewellyn_curves, llewellyn_envelope
from .options import Gains, TuneOptions, coerce_gains
from .requests import PLOT_BODE, PLOT_LLEWELLYN, PLOT_REGION, REQUESTS, RequestDef
from .result import TuneResult, clean
from .robust import is_general, nominal_certificate

__all__ = ["PLOT_KINDS", "InfeasiblePlotError", "plot_data"]

#: Frequency axis of the Bode diagrams (rad/s): the span of the paper's Figs. 5, 6, 12, 13.
BODE_W_RANGE = (1e-2, 1e3)
#: The Llewellyn curves extend this factor beyond the band (capped below the Nyquist frequency).
LLEWELLYN_SPAN = 2.0


class InfeasiblePlotError(NoResultError):
    """The plot needs tuned gains but the tuning is infeasible; ``result`` holds its diagnosis.

    Attributes
    ----------
    result : dict
        The infeasible tuning's result JSON (``TuneResult.to_dict()``).
    """

    @staticmethod
    def reason_of(result: dict[str, Any]) -> str:
        return f"no gains to plot, {NoResultError.reason_of(result)}"


# -- shared helpers ---------------------------------------------------------------------------
def _list(a: Any) -> list[Any]:
    """Array to a JSON-ready list (non-finite values become None)."""
    out: list[Any] = clean(np.asarray(a).tolist())
    return out


def _pair(request: RequestDef, name: str, value: Any) -> tuple[float, float]:
    checked: list[float] = request.check(name, value)  # type: ignore[assignment]
    lo, hi = checked
    if lo >= hi:
        raise ValidationError(name, f"low must be < high, got [{lo!r}, {hi!r}]")
    return float(lo), float(hi)


def _header(case: Case, scheme: str, gains: Gains | None) -> dict[str, Any]:
    band = case.opts.band
    return {
        "scheme": scheme,
        "kc": case.kc,
        "keq": case.keq,
        "scaling": case.scaling,
        "gains": None if gains is None else gains.to_dict(),
        "band": [band.w_min, band.w_max],
    }


def _resolve(
    kc: Any, gains: Any, tune_options: dict[str, Any], *, need_gains: bool
) -> tuple[Case, str, Gains | None]:
    """The case, the scheme plotted and the gains: the given ones, or ``solver.tune``'s."""
    opts = TuneOptions.build(**tune_options)
    case = resolve(kc, opts)
    if gains is not None:
        if opts.scheme == "dff":
            raise ValidationError("gains", "DFF has no gains; leave them out or use scheme fp")
        return case, "fp", coerce_gains(gains)
    if opts.scheme == "dff" and not need_gains:
        return case, "dff", None
    from .tune import tune_with  # late: the tuning engine is only needed when no gains are given

    res = tune_with(case.kc, opts)
    if not res.ok or (need_gains and res.gains is None):
        raise InfeasiblePlotError(res.to_dict())
    return case, res.scheme, res.gains


# -- the kinds --------------------------------------------------------------------------------
def bode_data(
    kc: float,
    *,
    gains: Mapping[str, float] | Gains | None = None,
    w_range: Sequence[float] | None = None,
    points: int = PLOT_BODE.fields["points"].default,
    **tune_options: Any,
) -> dict[str, Any]:
    """Felt impedance against the ideal, contact and free motion (Figs. 5, 6, 12, 13).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    gains : dict, optional
        FP gains ``kfp`` (N/m), ``bfp`` (N·s/m), ``gn`` (m/(N·s)); None tunes them
        (``scheme="dff"`` needs none).
    w_range : (float, float), optional
        Frequency axis (rad/s), logarithmic; None: 0.01 to 1000 rad/s.
    points : int
        Frequencies on the axis.
    **tune_options
        The problem, as for ``solver.tune`` (scheme, plant, contact, scaling, band, ...).

    Returns
    -------
    dict
        ``w`` (rad/s); ``contact``, ``free``, ``ideal`` and ``asymptotes`` {``contact_low``,
        ``free_low``, ``high``} each as {``re``, ``im``, ``mag`` (N·s/m), ``phase_deg`` (°,
        unwrapped)}; the resolved ``scheme``, ``kc``, ``keq``, ``scaling``, ``gains``, ``band``.
    """
    req = PLOT_BODE
    n = int(req.check("points", points))  # type: ignore[call-overload]
    lo, hi = _pair(req, "w_range", BODE_W_RANGE if w_range is None else w_range)
    case, scheme, g = _resolve(kc, gains, tune_options, need_gains=False)
    w = np.geomspace(lo, hi, n)
    z = impedance_curves(case, g, w)
    return {
        "kind": "bode",
        **_header(case, scheme, g),
        "w": _list(w),
        "contact": z["zop_contact"],
        "free": z["zop_free"],
        "ideal": z["ideal"],
        "asymptotes": z["approx"],
        "units": {"w": "rad/s", "mag": "N·s/m", "phase_deg": "deg"},
    }


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
def llewellyn_data(
    kc: float,
    *,
    gains: Mapping[str, float] | Gains | None = None,
    w_range: Sequence[float] | None = None,
    points: int = PLOT_LLEWELLYN.fields["points"].default,
    **tune_options: Any,
) -> dict[str, Any]:
    """Llewellyn's conditions C1, C2, C3 against ω, with the band and ω_c (Fig. 14).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    gains : dict, optional
        FP gains ``kfp`` (N/m), ``bfp`` (N·s/m), ``gn`` (m/(N·s)); None tunes them.
    w_range : (float, float), optional
        Frequency axis (rad/s), linear, below π/Te; None spans the band's w_min to twice its
        w_max (below the Nyquist frequency π/Te).
    points : int
        Frequencies on the axis.
    **tune_options
        The problem, as for ``solver.tune``.

    Returns
    -------
    dict
        ``w`` (rad/s), ``c1``, ``c2`` (m/(N·s)), ``c3`` (m²/(N·s)²), ``band`` [w_min, w_max]
        (rad/s), ``w_c`` (rad/s: the first failure above w_min, None if none below π/Te),
        ``certified`` (no failure inside the band), and the resolved problem. With
        ``uncertainty``: ``envelope`` {``c1``, ``c2``, ``c3``: {``min``, ``max``} on ``w``,
        ``plants``: how many plants of the box drew it} (``solver.curves.llewellyn_envelope``).
    """
    req = PLOT_LLEWELLYN
    if tune_options.get("scheme") == "dff":
        raise ValidationError(
            "scheme", "Llewellyn's conditions are the FP scheme's; use fp or auto"
        )
    if "scheme" in tune_options:
        req.check("scheme", tune_options["scheme"])
    n = int(req.check("points", points))  # type: ignore[call-overload]
    tune_options = {**tune_options, "scheme": "fp"}  # "auto" could choose DFF, which has none
    case, _, g = _resolve(kc, gains, tune_options, need_gains=True)
    assert g is not None  # need_gains
    plant, band = case.opts.plant, case.opts.band
    if w_range is None:
        lo, hi = band.w_min, min(LLEWELLYN_SPAN * band.w_max, 0.999 * plant.nyquist)
    else:
        lo, hi = _pair(req, "w_range", w_range)
        if hi >= plant.nyquist:
            raise ValidationError(
                "w_range",
                f"must stay below the Nyquist frequency pi/te = {plant.nyquist:.6g} rad/s "
                f"(C(z) and the conditions repeat beyond it), got {hi!r}",
            )
    w = np.linspace(lo, hi, n)
    if is_general(case.opts):  # the delayed, damped two-port the request describes
        gs = g.gn * case.ad / case.af
        w_c = nominal_certificate(case.opts, g.kfp, g.bfp, gs)[0].w_c
    else:
        w_c = models.first_failure(case.af, case.ad, g.kfp, g.bfp, g.gn, plant, w_min=band.w_min)
    out = {
        "kind": "llewellyn",
        **_header(case, "fp", g),
        "w": _list(w),
        **llewellyn_curves(case, g, w),
        "w_c": w_c,
        "certified": w_c is None or w_c > band.w_max,
        "units": {"w": "rad/s", "c1": "m/(N·s)", "c2": "m/(N·s)", "c3": "m²/(N·s)²"},
    }
    envelope = llewellyn_envelope(case, g, w)
    if envelope is not None:
        out["envelope"] = envelope
    return out


def region_data(
    kc: float | None = None,
    *,
    keqs: Iterable[float] | None = None,
    ad_range: Sequence[float] | None = None,
    af_range: Sequence[float] | None = None,
    points: int = PLOT_REGION.fields["points"].default,
    **tune_options: Any,
) -> dict[str, Any]:
    """DFF stable region R = Af/Ad < Rmax = γ/keq in the (Ad, Af) plane (Fig. 7).

    Parameters
    ----------
    kc : float, optional
        Cantilever stiffness (N/m): its keq joins ``keqs`` and its (Ad, Af) is marked.
    keqs : iterable of float, optional
        Environment stiffnesses (N/m), one boundary each; None: 0.05, 2.4 and 48 N/m.
    ad_range, af_range : (float, float), optional
        The plane's window (dimensionless), logarithmic axes; None: 1e4-1e8 and 1e5-1e10.
    points : int
        Grid points per axis.
    **tune_options
        The problem (plant, contact, scaling, ...), as for ``solver.tune``.

    Returns
    -------
    dict
        ``ad`` and ``af`` (the grid's axes), ``gamma`` and ``gamma_sampled`` (N/m: the
        paper's continuous bound and the sampled loop's at Te), ``regions``: one per keq with
        ``keq`` (N/m), ``r_max`` and ``r_max_sampled``, ``af_boundary`` and
        ``af_boundary_sampled`` (R·Ad along ``ad``) and ``stable`` (the sampled loop's; rows
        along ``af``, columns along ``ad``); ``point``: the marked (Ad, Af) or None.
    """
    req = PLOT_REGION
    opts = TuneOptions.build(**{**tune_options, "scheme": "dff"})
    plant = opts.plant
    n = int(req.check("points", points))  # type: ignore[call-overload]
    ad = np.geomspace(
        *_pair(req, "ad_range", req.fields["ad_range"].default if ad_range is None else ad_range), n
    )
    af = np.geomspace(
        *_pair(req, "af_range", req.fields["af_range"].default if af_range is None else af_range), n
    )
    given = req.fields["keqs"].default if keqs is None else keqs
    checked: list[float] = req.check("keqs", list(given))  # type: ignore[assignment]
    ks = [float(k) for k in checked]
    point = None
    gamma_s = models.dff_gamma_sampled(plant)
    if kc is not None:
        case = resolve(kc, opts)
        r_max = models.dff_r_max(case.keq, plant)
        r_max_s = gamma_s / case.keq
        r = case.af / case.ad
        point = {
            "kc": case.kc,
            "keq": case.keq,
            "af": case.af,
            "ad": case.ad,
            "r": r,
            "r_max": r_max,
            "r_max_sampled": r_max_s,
            # The verdict is the sampled loop's (the rig runs at Te), as tune's is.
            "stable": r < r_max_s,
            "stable_continuous": r < r_max,
        }
        if not any(math.isclose(case.keq, x, rel_tol=1e-12) for x in ks):
            ks.append(case.keq)
    ratio = af[:, None] / ad[None, :]
    regions = []
    for keq in sorted(ks):
        r_max = models.dff_r_max(keq, plant)
        r_max_s = gamma_s / keq
        regions.append(
            {
                "keq": keq,
                "r_max": r_max,
                "r_max_sampled": r_max_s,
                "af_boundary": _list(r_max * ad),
                "af_boundary_sampled": _list(r_max_s * ad),
                "stable": (ratio < r_max_s).tolist(),
            }
        )
    return {
        "kind": "region",
        "gamma": models.dff_gamma(plant),
        "gamma_sampled": gamma_s,
        "ad": _list(ad),
        "af": _list(af),
        "regions": regions,
        "point": point,
        "units": {"ad": "", "af": "", "keq": "N/m", "gamma": "N/m"},
    }


#: Columns of the sweep plot: (section, field) of the result JSON.
_SWEEP_FIELDS = {
    "gains": ("kfp", "bfp", "gn"),
    "transparency": (
        "contact_error",
        "free_motion_error",
        "objective",
        "contact_stiffness_ratio",
        "free_motion_damping",
    ),
}


def sweep_data(results: Iterable[Mapping[str, Any] | TuneResult]) -> dict[str, Any]:
    """Tuned gains and transparency against kc, from a sweep's results.

    Parameters
    ----------
    results : iterable of dict or TuneResult
        ``solver.sweep``'s results or their ``to_dict()`` (e.g. read back from a sweep file).

    Returns
    -------
    dict
        Lists in input order: ``kc`` (N/m), ``status``, ``certified``, ``gains`` {``kfp``,
        ``bfp``, ``gn``} and ``transparency`` {errors, objective, ratio, damping}; None where a
        result has no such value (infeasible or error).
    """
    rows = [r.to_dict() if isinstance(r, TuneResult) else r for r in results]
    for i, r in enumerate(rows):
        if not isinstance(r, Mapping):
            raise ValidationError(
                f"results[{i}]", f"must be a result object, got {type(r).__name__}"
            )
    out: dict[str, Any] = {
        "kind": "sweep",
        "kc": [r.get("kc") for r in rows],
        "status": [r.get("status") for r in rows],
        "certified": [(r.get("stability") or {}).get("certified") for r in rows],
    }
    for section, names in _SWEEP_FIELDS.items():
        out[section] = {n: [(r.get(section) or {}).get(n) for r in rows] for n in names}
    out["units"] = {"kc": "N/m", "kfp": "N/m", "bfp": "N·s/m", "gn": "m/(N·s)"}
    cleaned: dict[str, Any] = clean(out)
    return cleaned


def pareto_data(kc: float, *, points: int = 20, **problem: Any) -> dict[str, Any]:
    """The contact/free-motion front of ``solver.pareto`` (its ``to_dict()``, with ``kind``).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    points : int
        Points of the front.
    **problem
        plant, contact, scaling, band, margin, as for ``solver.pareto``.
    """
    from .pareto import pareto  # late: the tuning engine

    return {"kind": "pareto", **pareto(kc, points=points, **problem).to_dict()}


def approach_data(kc: float, **options: Any) -> dict[str, Any]:
    """The force felt and Af·Fe against time of a simulated approach-retract (Figs. 8-10, 15).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    **options
        As for ``solver.simulate``: the problem, ``gains`` and ``experiment``.

    Returns
    -------
    dict
        ``t`` (s), ``fm`` (N, felt), ``af_fe`` (N), ``fm_command`` (N), the ``events``,
        the ``verdict``, ``saturation`` (N or None), and the header (scheme, kc, keq,
        scaling, gains).
    """
    from .simulate import NoGainsError, simulate  # late: the tuning engine, for the gains

    try:
        d = simulate(kc, **options).to_dict()
    except NoGainsError as e:
        raise InfeasiblePlotError(e.result) from None
    s = d["series"]
    return {
        "kind": "approach",
        "scheme": d["scheme"],
        "kc": d["kc"],
        "keq": d["keq"],
        "scaling": d["scaling"],
        "gains": d["gains"],
        "t": s["t"],
        "fm": s["fm"],
        "af_fe": s["af_fe"],
        "fm_command": s["fm_command"],
        "events": d["events"],
        "verdict": d["verdict"],
        "saturation": d["experiment"]["saturation"],
        "units": {"t": "s", "fm": "N", "af_fe": "N", "fm_command": "N"},
    }


_KINDS: dict[str, Callable[..., dict[str, Any]]] = {
    "bode": bode_data,
    "llewellyn": llewellyn_data,
    "region": region_data,
    "sweep": sweep_data,
    "pareto": pareto_data,
    "approach": approach_data,
}
PLOT_KINDS = tuple(_KINDS)


def plot_data(kind: str, **options: Any) -> dict[str, Any]:
    """The data behind a plot, JSON-ready (floats, lists, None).

    Parameters
    ----------
    kind : str
        One of ``PLOT_KINDS``: "bode", "llewellyn", "region", "sweep", "pareto", "approach".
    **options
        The kind's options (see ``bode_data``, ``llewellyn_data``, ``region_data``,
        ``sweep_data``, ``pareto_data``); ``kc`` and the options of ``solver.tune`` for all
        but "sweep", which takes ``results``.

    Returns
    -------
    dict
        ``kind`` and the kind's data.

    Raises
    ------
    ValidationError
        On a bad kind or option; ``err.field`` names it.
    InfeasiblePlotError
        (a ValidationError) When the plot needs tuned gains and the tuning is infeasible.
    """
    fn = _KINDS.get(kind)
    if fn is None:
        raise ValidationError("kind", f"must be one of {', '.join(PLOT_KINDS)}, got {kind!r}")
    if kind == "sweep":
        allowed = {"results"}
        required = ["results"]
    else:
        request = REQUESTS[f"plot.{kind}"]
        allowed = set(request.fields)
        required = [n for n in request.required if n not in options]
    for name in options:
        if name not in allowed:
            raise ValidationError(name, f"unknown option of the {kind} plot")
    if kind == "sweep" and "results" not in options:
        raise ValidationError("results", "required for the sweep plot")
    if required and kind != "sweep":
        raise ValidationError(required[0], f"required for the {kind} plot")
    return fn(**options)
