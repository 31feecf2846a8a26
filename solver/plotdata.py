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
=============  ==========================================================================
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import models
from ..models._validate import check_positive
from .options import TuneOptions, check_kc
from .result import TuneResult, clean

__all__ = ["PLOT_KINDS", "InfeasiblePlotError", "plot_data"]

#: Frequency axis of the Bode diagrams (rad/s): the span of the paper's Figs. 5, 6, 12, 13.
BODE_W_RANGE = (1e-2, 1e3)
#: Points of the Bode diagrams' logarithmic frequency axis.
BODE_POINTS = 400
#: Points of the Llewellyn curves' linear frequency axis.
LLEWELLYN_POINTS = 800
#: The Llewellyn curves extend this factor beyond the band (capped below the Nyquist frequency).
LLEWELLYN_SPAN = 2.0
#: keq of the paper's Fig. 7b (N/m): its soft, medium and stiff cantilevers.
REGION_KEQS = (0.05, 2.4, 48.0)
#: Default (Ad, Af) window of the region plot: the paper's typical magnitudes.
REGION_AD_RANGE = (1e4, 1e8)
REGION_AF_RANGE = (1e5, 1e10)
#: Points per axis of the region's stability grid.
REGION_POINTS = 60
#: Largest grid a plot may ask for (memory and time stay bounded).
MAX_PLOT_POINTS = 5000

#: Options shared with ``solver.tune`` (the problem being plotted).
_TUNE_OPTIONS = frozenset(
    {"scheme", "plant", "contact", "scaling", "band", "margin", "weights", "requirements"}
)


class InfeasiblePlotError(ValueError):
    """The plot needs tuned gains but the tuning is infeasible; ``result`` holds its diagnosis.

    Attributes
    ----------
    result : dict
        The infeasible tuning's result JSON (``TuneResult.to_dict()``).
    """

    def __init__(self, result: dict[str, Any]) -> None:
        self.result = result
        super().__init__(
            f"kc: no gains to plot, the tuning of kc = {result.get('kc')!r} N/m is "
            f"{result.get('status')}"
        )


# -- shared helpers ---------------------------------------------------------------------------
FloatArray = NDArray[np.float64]


def _points(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise ValueError(f"{name}: must be an integer, got {value!r}")
    n = int(value)
    if not 2 <= n <= MAX_PLOT_POINTS:
        raise ValueError(f"{name}: must be in [2, {MAX_PLOT_POINTS}], got {n}")
    return n


def _range(name: str, value: Any) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a pair [low, high], got {value!r}") from None
    lo_, hi_ = check_positive(f"{name}[0]", lo), check_positive(f"{name}[1]", hi)
    if lo_ >= hi_:
        raise ValueError(f"{name}: low must be < high, got [{lo_!r}, {hi_!r}]")
    return lo_, hi_


def _list(a: Any) -> list[Any]:
    """Array to a JSON-ready list (non-finite values become None)."""
    out: list[Any] = clean(np.asarray(a).tolist())
    return out


def _curve(z: Any) -> dict[str, list[Any]]:
    """Magnitude (N·s/m) and unwrapped phase (degrees) of a complex impedance curve."""
    zz = np.asarray(z, dtype=np.complex128)
    return {"mag": _list(np.abs(zz)), "phase_deg": _list(np.degrees(np.unwrap(np.angle(zz))))}


def _gains(value: Any) -> dict[str, float]:
    if not isinstance(value, Mapping):
        raise ValueError(f"gains: must be an object with kfp, bfp, gn, got {value!r}")
    unknown = sorted(set(value) - {"kfp", "bfp", "gn"})
    if unknown:
        raise ValueError(f"gains.{unknown[0]}: unknown field (allowed: bfp, gn, kfp)")
    out = {}
    for k in ("kfp", "bfp", "gn"):
        if value.get(k) is None:
            raise ValueError(f"gains.{k}: required with the other gains")
        out[k] = check_positive(f"gains.{k}", value[k])
    return out


@dataclass(frozen=True)
class _Case:
    """One resolved coupling: the problem, the scheme plotted and the gains (None for DFF)."""

    kc: float
    keq: float
    af: float
    ad: float
    scheme: str
    gains: dict[str, float] | None
    options: TuneOptions

    def header(self) -> dict[str, Any]:
        return {
            "scheme": self.scheme,
            "kc": self.kc,
            "keq": self.keq,
            "scaling": {"af": self.af, "ad": self.ad},
            "gains": self.gains,
            "band": [self.options.band.w_min, self.options.band.w_max],
        }


def _case(kc: Any, gains: Any, tune_options: dict[str, Any], *, need_gains: bool) -> _Case:
    """Resolve keq, (Af, Ad) and the gains: the given ones, or ``solver.tune``'s."""
    k = check_kc(kc)
    opts = TuneOptions.build(**tune_options)
    keq = opts.keq(k)
    af, ad = opts.scaling.resolve(k)
    if gains is not None:
        if opts.scheme == "dff":
            raise ValueError("gains: DFF has no gains; leave them out or use scheme fp")
        return _Case(k, keq, af, ad, "fp", _gains(gains), opts)
    if opts.scheme == "dff" and not need_gains:
        return _Case(k, keq, af, ad, "dff", None, opts)
    from .tune import tune  # late: the tuning engine is only needed when no gains are given

    res: TuneResult = tune(k, **tune_options)
    if not res.ok or (need_gains and res.gains is None):
        raise InfeasiblePlotError(res.to_dict())
    scaling = res.scaling or {}
    g = None if res.gains is None else {n: float(res.gains[n]) for n in ("kfp", "bfp", "gn")}
    return _Case(
        k,
        float(res.keq if res.keq is not None else keq),
        float(scaling.get("af", af)),
        float(scaling.get("ad", ad)),
        res.scheme,
        g,
        opts,
    )


# -- the kinds --------------------------------------------------------------------------------
def bode_data(
    kc: float,
    *,
    gains: Mapping[str, float] | None = None,
    w_range: Sequence[float] = BODE_W_RANGE,
    points: int = BODE_POINTS,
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
    w_range : (float, float)
        Frequency axis (rad/s), logarithmic.
    points : int
        Frequencies on the axis.
    **tune_options
        The problem, as for ``solver.tune`` (scheme, plant, contact, scaling, band, ...).

    Returns
    -------
    dict
        ``w`` (rad/s); ``contact``, ``free``, ``ideal`` and ``asymptotes`` {``contact_low``,
        ``free_low``, ``high``} each as {``mag`` (N·s/m), ``phase_deg`` (°, unwrapped)};
        the resolved ``scheme``, ``kc``, ``keq``, ``scaling``, ``gains``, ``band``.
    """
    case = _case(kc, gains, tune_options, need_gains=False)
    lo, hi = _range("w_range", w_range)
    w = np.geomspace(lo, hi, _points("points", points))
    plant, keq, af, ad = case.options.plant, case.keq, case.af, case.ad
    if case.gains is None:
        contact = models.zop_dff(af, ad, keq, w, plant)
        free = models.zop_dff(af, ad, keq, w, plant, contact=False)
        approx = models.approx_dff(af, ad, keq, w, plant)
    else:
        kfp, bfp, gn = case.gains["kfp"], case.gains["bfp"], case.gains["gn"]
        contact = models.zop_fp(af, ad, kfp, bfp, gn, keq, w, plant)
        free = models.zop_fp(af, ad, kfp, bfp, gn, keq, w, plant, contact=False)
        approx = models.approx_fp(af, ad, kfp, gn, keq, w, plant)
    return {
        "kind": "bode",
        **case.header(),
        "w": _list(w),
        "contact": _curve(contact),
        "free": _curve(free),
        "ideal": _curve(models.z_ideal(af, ad, keq, w)),
        "asymptotes": {
            "contact_low": _curve(approx.contact_low),
            "free_low": _curve(approx.free_low),
            "high": _curve(approx.high),
        },
        "units": {"w": "rad/s", "mag": "N·s/m", "phase_deg": "deg"},
    }


def llewellyn_data(
    kc: float,
    *,
    gains: Mapping[str, float] | None = None,
    w_range: Sequence[float] | None = None,
    points: int = LLEWELLYN_POINTS,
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
        Frequency axis (rad/s), linear; None spans the band's w_min to twice its w_max
        (below the Nyquist frequency π/Te).
    points : int
        Frequencies on the axis.
    **tune_options
        The problem, as for ``solver.tune``.

    Returns
    -------
    dict
        ``w`` (rad/s), ``c1``, ``c2`` (m/(N·s)), ``c3`` (m²/(N·s)²), ``band`` [w_min, w_max]
        (rad/s), ``w_c`` (rad/s: the first failure above w_min, None if none below π/Te),
        ``certified`` (no failure inside the band), and the resolved problem.
    """
    if tune_options.get("scheme") == "dff":
        raise ValueError("scheme: Llewellyn's conditions are the FP scheme's; use fp or auto")
    tune_options = {**tune_options, "scheme": "fp"}  # "auto" could choose DFF, which has none
    case = _case(kc, gains, tune_options, need_gains=True)
    assert case.gains is not None  # need_gains
    plant, band = case.options.plant, case.options.band
    if w_range is None:
        lo, hi = band.w_min, min(LLEWELLYN_SPAN * band.w_max, 0.999 * plant.nyquist)
    else:
        lo, hi = _range("w_range", w_range)
    w = np.linspace(lo, hi, _points("points", points))
    kfp, bfp, gn = case.gains["kfp"], case.gains["bfp"], case.gains["gn"]
    c1, c2, c3 = models.llewellyn(case.af, case.ad, kfp, bfp, gn, w, plant)
    w_c = models.first_failure(case.af, case.ad, kfp, bfp, gn, plant, w_min=band.w_min)
    return {
        "kind": "llewellyn",
        **case.header(),
        "w": _list(w),
        "c1": _list(c1),
        "c2": _list(c2),
        "c3": _list(c3),
        "w_c": w_c,
        "certified": w_c is None or w_c > band.w_max,
        "units": {"w": "rad/s", "c1": "m/(N·s)", "c2": "m/(N·s)", "c3": "m²/(N·s)²"},
    }


def region_data(
    kc: float | None = None,
    *,
    keqs: Iterable[float] = REGION_KEQS,
    ad_range: Sequence[float] = REGION_AD_RANGE,
    af_range: Sequence[float] = REGION_AF_RANGE,
    points: int = REGION_POINTS,
    **tune_options: Any,
) -> dict[str, Any]:
    """DFF stable region R = Af/Ad < Rmax = γ/keq in the (Ad, Af) plane (Fig. 7).

    Parameters
    ----------
    kc : float, optional
        Cantilever stiffness (N/m): its keq joins ``keqs`` and its (Ad, Af) is marked.
    keqs : iterable of float
        Environment stiffnesses (N/m), one boundary each.
    ad_range, af_range : (float, float)
        The plane's window (dimensionless), logarithmic axes.
    points : int
        Grid points per axis.
    **tune_options
        The problem (plant, contact, scaling, ...), as for ``solver.tune``.

    Returns
    -------
    dict
        ``ad`` and ``af`` (the grid's axes), ``gamma`` (N/m), ``regions``: one per keq with
        ``keq`` (N/m), ``r_max``, ``af_boundary`` (Rmax·Ad along ``ad``) and ``stable``
        (rows along ``af``, columns along ``ad``); ``point``: the marked (Ad, Af) or None.
    """
    opts = TuneOptions.build(**{**tune_options, "scheme": "dff"})
    plant = opts.plant
    n = _points("points", points)
    ad = np.geomspace(*_range("ad_range", ad_range), n)
    af = np.geomspace(*_range("af_range", af_range), n)
    ks = [check_positive("keqs", k) for k in keqs]
    point = None
    if kc is not None:
        k = check_kc(kc)
        keq = opts.keq(k)
        a_f, a_d = opts.scaling.resolve(k)
        r_max = models.dff_r_max(keq, plant)
        point = {"kc": k, "keq": keq, "af": a_f, "ad": a_d, "r": a_f / a_d, "r_max": r_max}
        point["stable"] = point["r"] < r_max
        if not any(math.isclose(keq, x, rel_tol=1e-12) for x in ks):
            ks.append(keq)
    if not ks:
        raise ValueError("keqs: must not be empty")
    ratio = af[:, None] / ad[None, :]
    regions = []
    for keq in sorted(ks):
        r_max = models.dff_r_max(keq, plant)
        regions.append(
            {
                "keq": keq,
                "r_max": r_max,
                "af_boundary": _list(r_max * ad),
                "stable": (ratio < r_max).tolist(),
            }
        )
    return {
        "kind": "region",
        "gamma": models.dff_gamma(plant),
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
            raise ValueError(f"results[{i}]: must be a result object, got {type(r).__name__}")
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


def pareto_data(kc: float, *, points: int = 20, **tune_options: Any) -> dict[str, Any]:
    """The contact/free-motion front of ``solver.pareto`` (its ``to_dict()``, with ``kind``).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    points : int
        Points of the front.
    **tune_options
        The problem, as for ``solver.tune``.
    """
    from .pareto import pareto  # late: the tuning engine

    return {"kind": "pareto", **pareto(kc, points=points, **tune_options).to_dict()}


_KINDS: dict[str, Callable[..., dict[str, Any]]] = {
    "bode": bode_data,
    "llewellyn": llewellyn_data,
    "region": region_data,
    "sweep": sweep_data,
    "pareto": pareto_data,
}
PLOT_KINDS = tuple(_KINDS)


def plot_data(kind: str, **options: Any) -> dict[str, Any]:
    """The data behind a plot, JSON-ready (floats, lists, None).

    Parameters
    ----------
    kind : str
        One of ``PLOT_KINDS``: "bode", "llewellyn", "region", "sweep", "pareto".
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
    ValueError
        On a bad kind or option; the message starts with the option's name.
    InfeasiblePlotError
        (a ValueError) When the plot needs tuned gains and the tuning is infeasible.
    """
    fn = _KINDS.get(kind)
    if fn is None:
        raise ValueError(f"kind: must be one of {', '.join(PLOT_KINDS)}, got {kind!r}")
    params = inspect.signature(fn).parameters
    takes_tune = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    allowed = set(params) - {"tune_options"} | (_TUNE_OPTIONS if takes_tune else set())
    for name in options:
        if name not in allowed:
            raise ValueError(f"{name}: unknown option of the {kind} plot")
    required = [
        n
        for n, p in params.items()
        if p.default is inspect.Parameter.empty
        and p.kind is not inspect.Parameter.VAR_KEYWORD
        and n not in options
    ]
    if required:
        raise ValueError(f"{required[0]}: required for the {kind} plot")
    return fn(**options)
