"""``simulate``: a tuning request run in time (the approach-retract bench), and the export.

The request is resolved as ``tune`` resolves it (the same options, keq, scaling); the gains
are those given or those ``tune`` returns; ``bilatune.sim.approach_retract`` runs them, and the
run is returned typed (``solver.result.SimulateResult``: the service's response schema is
generated from it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..models._validate import ValidationError
from ..sim import (
    DFFController,
    FPController,
    SimulationResult,
    approach_retract,
    coerce_experiment,
    to_c_header,
    to_json,
)
from .case import NoResultError, resolve
from .dff import dff_report
from .options import TuneOptions, coerce_gains
from .requests import EXPORT, SIMULATE, TUNE, takes
from .result import DffReport, SimulateResult
from .tune import tune_with

__all__ = ["EXPORT_FORMATS", "NoGainsError", "export_controller", "resolve_controller", "simulate"]

EXPORT_FORMATS = ("json", "c")


class NoGainsError(NoResultError):
    """FP without given gains, and ``tune`` finds none: nothing to run.

    Attributes
    ----------
    result : dict
        The infeasible tuning's result JSON (its diagnosis says what to relax).
    """

    FIELD = "gains"

    @staticmethod
    def reason_of(result: dict[str, Any]) -> str:
        return (
            f"tune found no certified FP gains for kc = {result.get('kc')!r} N/m "
            f"({result.get('status')}): give gains {{kfp, bfp, gn}} to run"
        )


@takes(TUNE)
def resolve_controller(
    kc: float, *, gains: Any = None, **options: Any
) -> tuple[DFFController | FPController, TuneOptions, dict[str, Any]]:
    """The controller a request describes, its options, and where its gains came from.

    Parameters are ``tune``'s, plus ``gains`` ({kfp, bfp, gn}; None: those ``tune`` returns).

    Returns
    -------
    controller : DFFController or FPController
    options : TuneOptions
    info : dict
        ``kc``, ``keq`` (N/m), ``gains_source`` ("given", "tune" or None for DFF), ``tune``
        (status, certified, w_c of the tuning, when one ran), ``dff`` (the DFF report).
    """
    return controller_of(kc, TuneOptions.pick(options), gains)


def controller_of(
    kc: float, opts: TuneOptions, gains: Any = None
) -> tuple[DFFController | FPController, TuneOptions, dict[str, Any]]:
    """``resolve_controller`` of validated options."""
    case = resolve(kc, opts)
    k, keq, af, ad = case.kc, case.keq, case.af, case.ad
    te, delay = opts.plant.te, opts.plant.delay
    info: dict[str, Any] = {"kc": k, "keq": keq, "gains_source": None, "tune": None}
    chosen = opts.scheme
    if gains is not None:
        if chosen == "dff":
            raise ValidationError("gains", "DFF has no gains (Fm = Af*Fe, Vs = Vm/Ad): drop them")
        if chosen == "auto":
            raise ValidationError("gains", "given gains are FP's: use scheme fp with them")
        g = coerce_gains(gains)
        info["gains_source"] = "given"
        return FPController(g.kfp, g.bfp, g.gn, af, ad, te, delay), opts, info
    if chosen in ("fp", "auto"):
        res = tune_with(k, opts)
        d = res.to_dict()
        info["tune"] = {
            "status": d["status"],
            "scheme": d["scheme"],
            "certified": (d.get("stability") or {}).get("certified"),
            "w_c": (d.get("stability") or {}).get("w_c"),
        }
        if d["scheme"] == "fp":
            if d["status"] != "optimal" or not d.get("gains"):  # infeasible: nothing to run
                raise NoGainsError(d)
            g = d["gains"]
            info["gains_source"] = "tune"
            return FPController(g["kfp"], g["bfp"], g["gn"], af, ad, te, delay), opts, info
    info["dff"] = dff_report(
        af, ad, keq, opts.margin, opts.plant, opts.scaling, k, opts.uncertainty
    )
    # The force reaches the master, the motion the slave, each delay samples late.
    return DFFController(af, ad, te, delay, delay), opts, info


@takes(SIMULATE)
def simulate(
    kc: float, *, progress: Callable[[float], None] | None = None, **options: Any
) -> SimulateResult:
    """Simulate the approach-retract of a tuning request in time.

    %(Parameters: kc)s
    scheme : {"fp", "dff", "auto"}
        The coupling; "auto" simulates the one ``tune`` chooses.
    plant, contact, scaling, band, margin, weights, requirements
        As ``solver.tune`` (dicts or option objects).
    gains : dict or Gains, optional
        FP gains {kfp (N/m), bfp (N·s/m), gn (m/(N·s))}; None: those ``tune`` returns.
    experiment : dict or sim.Experiment, optional
        Operator (motion or force), hand, interaction, gap, duration, saturation; None:
        the paper's approach-retract.
    progress : callable, optional
        Called with the fraction done (0-1) about a hundred times.

    Returns
    -------
    SimulateResult
        ``to_dict()``: ``series`` {t, xm, vm, fm, fm_command, fop, xs, xs_ref, deflection,
        fe, af_fe} (equal-length lists, SI), ``events`` [{kind, t, force_tip,
        force_felt}], ``verdict`` {bounded, oscillation {amplitude, frequency, growth_rate}
        or null, ...}, the ``gains`` and ``scaling`` that ran, ``keq`` and where the gains
        came from (``gains_source``, ``tune``); ``to_csv()`` the series.

    Raises
    ------
    ValidationError
        For input that makes no sense (the field is named), or FP without gains when
        ``tune`` finds none.
    """
    exp = coerce_experiment(options["experiment"])
    ctrl, opts, info = controller_of(kc, TuneOptions.pick(options), options["gains"])
    run = approach_retract(ctrl, info["kc"], plant=opts.plant, experiment=exp, progress=progress)
    return typed(run, info)


def typed(run: SimulationResult, info: dict[str, Any]) -> SimulateResult:
    """The run as the engine's result, with its request's resolution (``resolve_controller``)."""
    return SimulateResult.of(
        run,
        keq=info["keq"],
        gains_source=info["gains_source"],
        tune=info["tune"],
        dff=DffReport.from_dict(info["dff"]) if "dff" in info else None,
    )


@takes(EXPORT)
def export_controller(kc: float, *, fmt: str = "json", **options: Any) -> dict[str, Any] | str:
    """The controller of a request, as JSON coefficients or a C header (what a lab embeds).

    %(Parameters: kc)s
    fmt : {"json", "c"}
        JSON dict (``sim.to_json``) or C99 header text (``sim.to_c_header``).
    saturation : float or None
        Largest |fm| sent (N): recorded in the JSON, applied in the header; None: none.
    prefix : str
        C identifier prefix of the header.
    scheme, plant, contact, scaling, band, margin, weights, requirements, gains
        As ``simulate``.

    Returns
    -------
    dict or str
    """
    if fmt not in EXPORT_FORMATS:
        raise ValidationError("fmt", f"must be one of {', '.join(EXPORT_FORMATS)}, got {fmt!r}")
    # The rule of the request's option, here as in the service.
    saturation, prefix = options["saturation"], options["prefix"]
    EXPORT.fields["prefix"].check("prefix", prefix)
    ctrl, _, info = controller_of(kc, TuneOptions.pick(options), options["gains"])
    if fmt == "c":
        return to_c_header(ctrl, saturation=saturation, prefix=prefix)
    out = to_json(ctrl, saturation=saturation)
    out["request"] = {"kc": info["kc"], "keq": info["keq"], "gains_source": info["gains_source"]}
    return out
