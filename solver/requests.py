"""Each request of the engine defined once: its fields (``Spec``), what is required, its rules.

``tune``, ``sweep``, ``analyze``, ``pareto``, the plots and ``simulate`` take these fields as
keyword arguments; the service's request schemas and the command line's options are generated
from these definitions (``bilatune.app.schemas``, ``bilatune.app.cli``), which add only what
is theirs (tighter bounds and examples for a shared service, flag spellings).
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from ..models._doc import fill
from ..models._validate import Spec, specs
from ..sim.experiment import MAX_SAMPLES, Experiment, duration_steps
from .options import KC, MAX_SWEEP, Gains, KcRange, TuneOptions

#: A C identifier (the export's ``prefix``).
C_IDENTIFIER = r"[A-Za-z_][A-Za-z0-9_]*"

__all__ = [
    "ANALYZE",
    "EXPORT",
    "PARETO",
    "PLOT_APPROACH",
    "PLOT_BODE",
    "PLOT_LLEWELLYN",
    "PLOT_PARETO",
    "PLOT_REGION",
    "PLOT_SWEEP",
    "REQUESTS",
    "SIMULATE",
    "SWEEP",
    "TUNE",
    "RequestDef",
    "duration_steps",
    "takes",
]

F = TypeVar("F", bound=Callable[..., Any])

#: Most points of a Pareto front, of analyze's curves and of a plot's axis.
MAX_PARETO_POINTS = 200
MAX_CURVE_POINTS = 5000
#: Most kc values of one sweep plot.
MAX_SWEEP_PLOT = 2000


@dataclass(frozen=True)
class RequestDef:
    """One request: its fields in order, those required, and its cross-field rules in words.

    Attributes
    ----------
    name : str
        Its name in the published schema ("TuneRequest").
    summary : str
        One line.
    fields : dict of str to Spec
        The top-level fields, in order; groups nest their option classes.
    required : tuple of str
        Fields without a default.
    rules : tuple of str
        Rules between fields, checked by the engine (not expressible per field).
    """

    name: str
    summary: str
    fields: dict[str, Spec]
    required: tuple[str, ...]
    rules: tuple[str, ...] = ()

    def check(self, name: str, value: object) -> object:
        """``value`` of field ``name`` validated by its spec, or ``ValidationError``."""
        return self.fields[name].check(name, value)


#: The annotation a parameter of each kind of field shows (the others: any option form), as
#: the source would write it (annotations stay unevaluated, ``from __future__ import
#: annotations``).
_ANNOTATIONS = {"float": "float", "int": "int", "str": "str", "bool": "bool"}


def _parameter(name: str, spec: Spec) -> inspect.Parameter:
    """The keyword parameter of a request field: its spec's default (None for an option group:
    its class's defaults), annotated with the field's type."""
    kind = _ANNOTATIONS.get(spec.kind)
    annotation = "Any" if kind is None else f"{kind} | None" if spec.nullable else kind
    default = None if spec.kind == "group" else spec.default
    return inspect.Parameter(
        name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation
    )


def takes(request: RequestDef) -> Callable[[F], F]:
    """A decorator giving an engine function the keyword parameters of ``request``'s fields.

    The function is written ``fn(kc, *, <its own keywords>, **options)``; its signature (what
    ``help()`` and ``inspect.signature`` show) becomes ``kc``, then every field of the request
    other than ``kc`` as a keyword with its spec's default, then its own keywords. A call is
    bound to that signature (an unknown keyword or a missing ``kc`` is a ``TypeError``, as it
    would be for a spelled-out one) and ``options`` receives every field, defaults filled in,
    so no signature restates an option or its default. The docstring's fragment placeholders
    are filled (``models._doc.fill``).
    """

    def decorate(fn: F) -> F:
        fill()(fn)
        declared = inspect.signature(fn)
        head, *rest = declared.parameters.values()
        own = [p for p in rest if p.kind is inspect.Parameter.KEYWORD_ONLY]
        fields = [_parameter(n, s) for n, s in request.fields.items() if n != head.name]
        signature = declared.replace(parameters=[head, *fields, *own])
        names = frozenset(signature.parameters) - {head.name}
        defaults = {p.name: p.default for p in fields}

        first = head.name

        @functools.wraps(fn)
        def call(*args: Any, **kwargs: Any) -> Any:
            # The usual calls, kc and keywords, without binding (it costs more than a memo hit).
            if len(args) == 1 and kwargs.keys() <= names:
                return fn(args[0], **{**defaults, **kwargs})
            if not args and first in kwargs and kwargs.keys() - {first} <= names:
                kw = dict(kwargs)
                return fn(kw.pop(first), **{**defaults, **kw})
            try:
                bound = signature.bind(*args, **kwargs)
            except TypeError as e:
                raise TypeError(f"{fn.__qualname__}() {e}") from None
            bound.apply_defaults()
            return fn(*bound.args, **bound.kwargs)

        call.__signature__ = signature  # type: ignore[attr-defined]
        return call  # type: ignore[return-value]

    return decorate


_TUNE_OPTIONS = specs(TuneOptions)

_RULE_WEIGHTS = (
    "weights.contact may be 0 only with requirements.contact_stiffness_ratio set, and "
    "weights.contact and weights.free_motion are not both 0"
)
_RULE_BAND = "band.w_min < band.w_max < π/plant.te (the Nyquist frequency)"
_RULE_TE = "plant.bv·plant.te/plant.mv must give exp(−Bv·Te/Mv) strictly between 0 and 1"
_RULE_UNCERTAINTY = (
    "each uncertainty interval [min, max] has min <= max and holds the nominal plant value; "
    "band.w_max < π/te_max; Bv·Te/Mv over the box gives exp(−Bv·Te/Mv) strictly between 0 and 1"
)


_TUNE_RULES = (_RULE_WEIGHTS, _RULE_BAND, _RULE_TE, _RULE_UNCERTAINTY)


def _options(*names: str) -> dict[str, Spec]:
    return {n: _TUNE_OPTIONS[n] for n in names}


_PROBLEM = (
    "plant",
    "contact",
    "scaling",
    "band",
    "margin",
    "uncertainty",
    "operator_damping",
)
# Optional fields without a meaningful null: absent means "tune them" / "the default".
_GAINS_GIVEN = Spec(
    "group", "", "FP gains to analyze; required for scheme fp, none for dff", group=Gains
)
_GAINS_OR_TUNED = Spec("group", "", "FP gains; absent: tuned (scheme dff takes none)", group=Gains)


def _w_range(help: str, example: list[float]) -> Spec:
    """A plot's frequency axis [low, high] (rad/s)."""
    return Spec(
        "list", "rad/s", help, item="float", gt=0, min_items=2, max_items=2, example=example
    )


_W_RANGE = _w_range(
    "Frequency axis [low, high], low < high; absent: 0.01 to 1000 rad/s", [0.01, 1000.0]
)


def _scheme(help: str, *choices: str) -> Spec:
    """A request's own ``scheme``: fewer choices than a tuning's, FP by default."""
    return Spec("str", "", help, choices=choices, default="fp")


def _kcs(limit: int) -> Spec:
    return Spec(
        "kcs",
        "N/m",
        f"Cantilever stiffnesses: a list, or a grid {{min, max, num, spacing}}; at most {limit}",
        group=KcRange,
        max_items=limit,
    )


def _sweep(name: str, summary: str, limit: int) -> RequestDef:
    """A request of tunings over many kc (at most ``limit``), one problem: ``tune``'s rules."""
    return RequestDef(name, summary, {"kc": _kcs(limit), **_TUNE_OPTIONS}, ("kc",), _TUNE_RULES)


TUNE = RequestDef(
    "TuneRequest",
    "A tuning: the cantilever and the problem (missing fields: the paper's)",
    {"kc": KC, **_TUNE_OPTIONS},
    ("kc",),
    _TUNE_RULES,
)

SWEEP = _sweep(
    "SweepRequest",
    "Many cantilevers, one problem: a list of kc or a grid {min, max, num, spacing}",
    MAX_SWEEP,
)

ANALYZE = RequestDef(
    "AnalyzeRequest",
    "Given gains (FP) or a scaling (DFF): limits and checks, Llewellyn curves and w_c, "
    "impedances, transparency",
    {
        "kc": KC,
        "scheme": _scheme("Coupling scheme: fp (Force-Position) or dff", "fp", "dff"),
        "gains": _GAINS_GIVEN,
        **_options(*_PROBLEM),
        "points": Spec(
            "int",
            "",
            "Points of the curves' frequency grid, log-spaced from band.w_min to 0.99·π/Te (count)",
            ge=2,
            le=MAX_CURVE_POINTS,
            default=200,
        ),
    },
    ("kc",),
    (
        "gains is required for scheme fp and not taken by dff",
        _RULE_BAND,
        _RULE_TE,
        _RULE_UNCERTAINTY,
    ),
)

PARETO = RequestDef(
    "ParetoRequest",
    "The contact/free-motion trade-off of the FP scheme at one kc",
    {
        "kc": KC,
        "points": Spec(
            "int", "", "Points of the front (count)", ge=2, le=MAX_PARETO_POINTS, default=20
        ),
        **_options(*_PROBLEM),
    },
    ("kc",),
    (_RULE_BAND, _RULE_TE, _RULE_UNCERTAINTY),
)

PLOT_BODE = RequestDef(
    "PlotBodeRequest",
    "|Zop| and phase in contact and free motion against the ideal (Figs. 5, 6, 12, 13)",
    {
        "kc": KC,
        **_TUNE_OPTIONS,
        "gains": _GAINS_OR_TUNED,
        "w_range": _W_RANGE,
        "points": Spec(
            "int", "", "Frequencies on the axis (count)", ge=2, le=MAX_CURVE_POINTS, default=400
        ),
    },
    ("kc",),
    ("scheme dff takes no gains", *_TUNE_RULES),
)

PLOT_LLEWELLYN = RequestDef(
    "PlotLlewellynRequest",
    "Llewellyn's C1, C2, C3 against ω, with the band and w_c (Fig. 14; FP scheme)",
    {
        "kc": KC,
        **_TUNE_OPTIONS,
        "scheme": _scheme("Coupling scheme: fp, or auto (FP here)", "fp", "auto"),
        "gains": _GAINS_OR_TUNED,
        "w_range": _w_range(
            "Frequency axis [low, high], low < high < π/Te; absent: the band to twice its w_max",
            [0.01, 70.0],
        ),
        "points": Spec(
            "int", "", "Frequencies on the axis (count)", ge=2, le=MAX_CURVE_POINTS, default=800
        ),
    },
    ("kc",),
    ("w_range stays below π/plant.te", *_TUNE_RULES),
)


def _pair(help: str, default: list[float]) -> Spec:
    return Spec("list", "", help, item="float", gt=0, min_items=2, max_items=2, default=default)


PLOT_REGION = RequestDef(
    "PlotRegionRequest",
    "The DFF stable region R = Af/Ad < Rmax = γ/keq in the (Ad, Af) plane (Fig. 7)",
    {
        "kc": Spec("float", "N/m", "Cantilever stiffness kc; its (Ad, Af) is marked", gt=0),
        **_TUNE_OPTIONS,
        "keqs": Spec(
            "list",
            "N/m",
            "Environment stiffnesses keq, one boundary each",
            item="float",
            gt=0,
            min_items=1,
            max_items=10,
            flag="--keq",
            default=[0.05, 2.4, 48.0],
        ),
        "ad_range": _pair("Ad axis [low, high] (dimensionless)", [1e4, 1e8]),
        "af_range": _pair("Af axis [low, high] (dimensionless)", [1e5, 1e10]),
        # points² cells per boundary: 1000 keeps a region plot's data within ~10 MB.
        "points": Spec("int", "", "Grid points per axis (count)", ge=2, le=1000, default=60),
    },
    (),
    ("ad_range and af_range: low < high", _RULE_TE, _RULE_UNCERTAINTY),
)

PLOT_SWEEP = _sweep(
    "PlotSweepRequest", "Tuned gains and transparency against kc (a sweep, plotted)", MAX_SWEEP_PLOT
)

PLOT_PARETO = RequestDef(
    "PlotParetoRequest",
    "The contact/free-motion front of the FP scheme at one kc",
    dict(PARETO.fields),
    ("kc",),
    PARETO.rules,
)

_EXPERIMENT = Spec(
    "group",
    "",
    "The approach-retract: operator (motion or force), hand, tip-sample interaction, gap, "
    "duration, saturation; missing fields: the paper's protocol",
    group=Experiment,
)
_SIMULATE_FIELDS: dict[str, Spec] = {
    "kc": KC,
    **_TUNE_OPTIONS,
    "gains": Spec(
        "group",
        "",
        "FP gains to run; absent: those tune returns (scheme dff and auto take none)",
        group=Gains,
    ),
    "experiment": _EXPERIMENT,
}
_SIMULATE_RULES = (
    "gains only with scheme fp; dff takes none, auto runs what tune chooses",
    f"experiment.duration/plant.te is at most {MAX_SAMPLES} samples",
    "experiment.interaction.intermolecular_distance < experiment.interaction.tip_radius",
    "experiment.operator in force mode: push_force or pull_force > 0",
    "experiment.interaction.pull_off holds the tip after pull-in: at least kc times the "
    "snap height above contact",
    *_TUNE_RULES,
)

SIMULATE = RequestDef(
    "SimulateRequest",
    "A tuning request run in time: the approach-retract of the tuned (or given) coupling, "
    "with pull-in and pull-off (Figs. 8-10, 15, 16)",
    dict(_SIMULATE_FIELDS),
    ("kc",),
    _SIMULATE_RULES,
)

PLOT_APPROACH = RequestDef(
    "PlotApproachRequest",
    "The force felt and Af·Fe against time, the events marked (Figs. 8-10, 15)",
    dict(_SIMULATE_FIELDS),
    ("kc",),
    _SIMULATE_RULES,
)

EXPORT = RequestDef(
    "ExportRequest",
    "The controller of a request as a lab embeds it: JSON coefficients or a C header",
    {
        "kc": KC,
        **_TUNE_OPTIONS,
        "gains": _SIMULATE_FIELDS["gains"],
        "saturation": Spec(
            "float",
            "N",
            "Largest force sent |Fm|, applied in the header; null: none",
            gt=0,
            nullable=True,
            default=5.0,
        ),
        "prefix": Spec(
            "str",
            "",
            "Prefix of the C identifiers: a C identifier of at most 64 characters",
            default="bilatune",
            pattern=C_IDENTIFIER,
            max_length=64,
        ),
    },
    ("kc",),
    (
        "gains only with scheme fp",
        f"prefix is a C identifier ({C_IDENTIFIER}) of at most 64 characters",
        *_TUNE_RULES,
    ),
)

#: Every request, by the engine function (or plot kind) it is for.
REQUESTS: dict[str, RequestDef] = {
    "tune": TUNE,
    "sweep": SWEEP,
    "analyze": ANALYZE,
    "pareto": PARETO,
    "simulate": SIMULATE,
    "export": EXPORT,
    "plot.bode": PLOT_BODE,
    "plot.llewellyn": PLOT_LLEWELLYN,
    "plot.region": PLOT_REGION,
    "plot.sweep": PLOT_SWEEP,
    "plot.pareto": PLOT_PARETO,
    "plot.approach": PLOT_APPROACH,
}
