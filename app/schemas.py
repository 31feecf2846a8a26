"""The service's request and response models, generated from the engine's definitions.

Nothing about a field is written here twice: each request model is built from its
``solver.requests.RequestDef`` (types, units, defaults, the library's bounds, one-line help)
and each response model from its ``solver.result`` class. What this module adds is the
service's own: tighter bounds that keep one request's work bounded on a shared machine
(``SERVICE_BOUNDS``), strict JSON (unknown fields, NaN, infinities and numeric strings are
errors), examples, and the service-only models (problem details, health, sweep summary).

Cross-field rules (weights.contact = 0 needs a contact requirement, the band below π/Te, no
gains for DFF, ...) are checked by the engine and stated in each request's description; the
schemas carry no request-level ``anyOf``, so client generators see plain objects.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from typing import TYPE_CHECKING, Annotated, Any, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    RootModel,
    Tag,
    create_model,
)

from ..models._validate import Spec, specs
from ..solver import requests as rq
from ..solver import result as res
from ..solver.options import MAX_SWEEP as MAX_SWEEP_KC
from ..solver.options import KcRange
from .store import JobStatus

__all__ = [
    "MAX_SIMULATE_SAMPLES",
    "MAX_SWEEP",
    "PAPER_EXAMPLE",
    "REQUEST_MODELS",
    "SERVICE_BOUNDS",
    "AnalyzeRequest",
    "AnalyzeResult",
    "Controller",
    "ExportRequest",
    "FieldError",
    "Health",
    "Job",
    "JobLinks",
    "JobProgress",
    "ParetoRequest",
    "ParetoResult",
    "PlotApproachRequest",
    "PlotBodeRequest",
    "PlotData",
    "PlotLlewellynRequest",
    "PlotParetoRequest",
    "PlotRegionRequest",
    "PlotSweepRequest",
    "Problem",
    "SimulateRequest",
    "SimulateResult",
    "SweepRequest",
    "SweepResult",
    "TuneRequest",
    "TuneResult",
]

#: Most kc values of one sweep request (the engine's definition).
MAX_SWEEP = MAX_SWEEP_KC
#: Most samples (experiment.duration/plant.te) of one simulation the service runs: 50,000
#: samples are about 0.2 s of work and an 11 MB answer (the library allows 1e6).
MAX_SIMULATE_SAMPLES = 50_000

#: The service's bounds, tighter than the library's (which accepts any positive value):
#: physically plausible ranges that keep one request's work bounded. Keyed by the option
#: class's name and field; top-level fields by the request's name, "" for every request.
#: The tip's and the sample's materials (``models.Contact``'s fields, in a tuning's contact
#: and a simulation's interaction alike).
_MATERIALS: dict[str, dict[str, float]] = {
    "tip_radius": {"ge": 1e-10, "le": 1e-3},
    "tip_young": {"ge": 1e6, "le": 1e13},
    "sample_young": {"ge": 1e6, "le": 1e13},
}
#: The force sent to the operator (N): a simulation's top-level saturation and its experiment's.
_SATURATION: dict[str, float] = {"ge": 1e-6, "le": 1e3}
SERVICE_BOUNDS: dict[tuple[str, str], dict[str, float]] = {
    ("", "kc"): {"ge": 1e-4, "le": 1000},
    ("", "margin"): {"ge": 0.01, "lt": 1},
    ("", "keqs"): {"ge": 1e-6, "le": 1e6},
    ("", "w_range"): {"ge": 1e-9, "le": 1e13},
    ("", "ad_range"): {"ge": 1e-9, "le": 1e13},
    ("", "af_range"): {"ge": 1e-9, "le": 1e13},
    ("PlotRegionRequest", "points"): {"le": 100},
    ("Plant", "mv"): {"ge": 1e-4, "le": 1000},
    ("Plant", "bv"): {"ge": 1e-6, "le": 1e4},
    ("Plant", "tau1"): {"ge": 1e-7, "le": 10},
    ("Plant", "tau2"): {"ge": 1e-7, "le": 10},
    ("Plant", "te"): {"ge": 1e-6, "le": 1},
    ("ContactSpec", "force"): {"ge": 1e-15, "le": 1e-3},
    **{("ContactSpec", name): bounds for name, bounds in _MATERIALS.items()},
    ("Scaling", "af"): {"ge": 1, "le": 1e13},
    ("Scaling", "ad"): {"ge": 1, "le": 1e10},
    ("Scaling", "felt_force"): {"ge": 1e-3, "le": 100},
    ("Scaling", "deflection"): {"ge": 1e-12, "le": 1e-3},
    ("Scaling", "master_range"): {"ge": 1e-3, "le": 10},
    ("Scaling", "slave_range"): {"ge": 1e-9, "le": 0.1},
    ("Band", "w_min"): {"ge": 1e-6, "le": 1e4},
    ("Band", "w_max"): {"ge": 1e-6, "le": 1e5},
    ("Weights", "contact"): {"le": 1e6},
    ("Weights", "free_motion"): {"le": 1e6},
    ("Weights", "damping"): {"le": 1e6},
    ("Requirements", "contact_stiffness_ratio"): {"ge": 1e-6},
    ("Requirements", "free_motion_damping"): {"ge": 1e-6, "le": 1e6},
    ("Gains", "kfp"): {"ge": 1e-9, "le": 1e9},
    ("Gains", "bfp"): {"ge": 1e-9, "le": 1e9},
    ("Gains", "gn"): {"ge": 1e-9, "le": 1e12},
    ("KcRange", "min"): {"ge": 1e-4, "le": 1000},
    ("KcRange", "max"): {"ge": 1e-4, "le": 1000},
    ("", "saturation"): _SATURATION,
    ("Experiment", "duration"): {"le": 3600},
    ("Experiment", "gap"): {"le": 1e-3},
    ("Experiment", "saturation"): _SATURATION,
    ("Operator", "speed"): {"ge": 1e-6, "le": 10},
    ("Operator", "press_force"): {"ge": 1e-9, "le": 1e3},
    ("Operator", "dwell"): {"le": 3600},
    ("Operator", "push_force"): {"le": 1e3},
    ("Operator", "pull_force"): {"le": 1e3},
    ("Operator", "release_time"): {"le": 3600},
    ("Operator", "ramp_time"): {"le": 3600},
    ("Hand", "mass"): {"le": 100},
    ("Hand", "damping"): {"le": 1e4},
    ("Hand", "stiffness"): {"le": 1e6},
    ("Interaction", "hamaker"): {"ge": 1e-25, "le": 1e-15},
    ("Interaction", "intermolecular_distance"): {"ge": 1e-12, "le": 1e-8},
    ("Interaction", "pull_off"): {"ge": 1e-15, "le": 1e-3},
    **{("Interaction", name): bounds for name, bounds in _MATERIALS.items()},
    ("Interaction", "sample_stiffness"): {"ge": 1e-6, "le": 1e9},
    ("Interaction", "sample_damping"): {"le": 1e3},
    ("Interaction", "sample_mass"): {"le": 1e3},
}
#: Examples of the fields that have no default (the paper's values).
_FIELD_EXAMPLES: dict[tuple[str, str], Any] = {
    ("", "kc"): 2.4,
    ("Gains", "kfp"): 100.0,
    ("Gains", "bfp"): 2.0,
    ("Gains", "gn"): 48.0,
    ("KcRange", "min"): 0.01,
    ("KcRange", "max"): 50.0,
    ("Scaling", "af"): 6e6,
    ("Scaling", "ad"): 5e4,
    ("Requirements", "contact_stiffness_ratio"): 0.3,
    ("Requirements", "free_motion_damping"): 3.0,
}
#: Component names of option classes whose Python name is not the contract's.
_NAMES = {"ContactSpec": "Contact"}
#: The contract's examples of the request models.
PAPER_EXAMPLE: dict[str, Any] = {
    "kc": 2.4,
    "scheme": "fp",
    "scaling": {"af": 6e6, "ad": 5e4},
    "band": {"w_min": 0.01, "w_max": 35.0, "points": 400},
    "margin": 0.9,
}
_PAPER_GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
_EXAMPLES: dict[str, list[dict[str, Any]]] = {
    "TuneRequest": [{"kc": 2.4}, PAPER_EXAMPLE],
    "SweepRequest": [
        {"kc": [0.05, 2.4, 48.0]},
        {"kc": {"min": 0.01, "max": 50.0, "num": 50, "spacing": "log"}},
    ],
    "AnalyzeRequest": [
        {**PAPER_EXAMPLE, "gains": _PAPER_GAINS},
        {"kc": 2.4, "scheme": "dff", "scaling": {"af": 1.2e5, "ad": 5e4}},
    ],
    "ParetoRequest": [{"kc": 2.4, "points": 20}],
    "SimulateRequest": [
        {"kc": 2.4},
        {
            "kc": 2.4,
            "scheme": "dff",
            "scaling": {"af": 1.2e5, "ad": 5e4},
            "experiment": {"interaction": {"pull_off": 1.08e-6}},
        },
    ],
    "ExportRequest": [{"kc": 2.4, "scaling": {"af": 6e6, "ad": 5e4}}],
}


def _integral(value: Any) -> Any:
    """2.0 is the integer 2 (JSON Schema counts it as one); 2.5 and "2" stay invalid."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _off_below(least: float) -> Any:
    """The check of an option that 0 turns off (``Spec.off_below``), with the engine's words."""

    def check(value: float) -> float:
        if 0 < value < least:
            raise ValueError(f"must be 0 (off) or at least {least:g}")
        return value

    return check


class Strict(BaseModel):
    """Base of the request models: unknown fields, NaN, infinities and numeric strings fail."""

    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False, strict=True, use_enum_values=True
    )

    def options(self, *, exclude: set[str] | None = None) -> dict[str, Any]:
        """The fields the client sent, as keyword arguments of the engine's function."""
        out: dict[str, Any] = self.model_dump(exclude_unset=True, exclude=exclude)
        return out


class Out(BaseModel):
    """Base of the response models: every key documented, none undeclared (drift fails)."""

    model_config = ConfigDict(extra="forbid")


# -- request models from the engine's definitions ------------------------------------------------
def _bounds(spec: Spec, owner: str, name: str, request: str = "") -> dict[str, Any]:
    """The library's bounds, tightened by the service's."""
    lib = {k: getattr(spec, k) for k in ("gt", "ge", "lt", "le") if getattr(spec, k) is not None}
    svc = {**SERVICE_BOUNDS.get((owner, name), {}), **SERVICE_BOUNDS.get((request, name), {})}
    out = dict(lib)
    for k, v in svc.items():
        if k in ("ge", "gt"):
            lo = out.get("gt", out.get("ge"))
            if lo is None or v > lo or (v == lo and k == "gt"):
                out.pop("gt", None)
                out.pop("ge", None)
                out[k] = v
        else:
            hi = out.get("lt", out.get("le"))
            if hi is None or v < hi or (v == hi and k == "lt"):
                out.pop("lt", None)
                out.pop("le", None)
                out[k] = v
    return out


_MODELS: dict[str, type[BaseModel]] = {}


def _no_default(schema: dict[str, Any]) -> None:
    """An optional key without a meaningful null has no default: it is absent, not null."""
    schema.pop("default", None)


def _option_model(cls: type, suffix: str = "") -> type[BaseModel]:
    """The request model of an option class (one component per class)."""
    name = _NAMES.get(cls.__name__, cls.__name__) + suffix
    model = _MODELS.get(name)
    if model is not None:
        return model
    fields: dict[str, Any] = {}
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    for fname, spec in specs(cls).items():
        default = defaults.get(fname, dataclasses.MISSING)
        required = default is None and not spec.nullable
        fields[fname] = _field(spec, cls.__name__, fname, default, required=required)
    doc = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
    model = create_model(name, __base__=Strict, __doc__=doc, **fields)
    _MODELS[name] = model
    return model


def _kc_model(limit: int) -> type[BaseModel]:
    """The kc grid {min, max, num, spacing}, with the request's limit on ``num``."""
    suffix = "" if limit == MAX_SWEEP_KC else "Plot"
    name = f"KcRange{suffix}"
    if name in _MODELS:
        return _MODELS[name]
    base = _option_model(KcRange)
    num_spec = specs(KcRange)["num"]
    fields: dict[str, Any] = {
        n: (f.annotation, f) for n, f in base.model_fields.items() if n != "num"
    }
    fields["num"] = (
        Annotated[int, BeforeValidator(_integral)],
        Field(description=num_spec.describe(), ge=1, le=limit, examples=[100]),
    )
    model = create_model(name, __base__=Strict, __doc__=base.__doc__, **fields)
    _MODELS[name] = model
    return model


#: Component names of the option choices, by the choices (a set is one component).
_ENUM_NAMES: dict[tuple[str, ...], tuple[str, str]] = {
    ("fp", "dff", "auto"): ("Scheme", "A coupling scheme: fp, dff, or auto (DFF when stable)."),
    ("fp", "dff"): ("FixedScheme", "A coupling scheme: fp or dff."),
    ("fp", "auto"): ("FpScheme", "A scheme whose plot is FP's: fp, or auto (FP here)."),
    ("log", "linear"): ("Spacing", "Spacing of a kc grid."),
    ("dmt", "linear"): ("InteractionLaw", "The tip-sample interaction's law."),
    ("motion", "force"): ("OperatorMode", "How the operator drives the handle."),
}
_ENUMS: dict[str, type[enum.StrEnum]] = {}


def _choices(spec: Spec, owner: str, name: str) -> type[enum.StrEnum]:
    """The enum of a field's choices: a named component, the same for the same choices.

    Validated in lax mode (the JSON string, not an enum instance) and stored as its value
    (``use_enum_values``): the engine receives "fp", as from a Literal.
    """
    assert spec.choices is not None
    choices = tuple(spec.choices)
    cname, doc = _ENUM_NAMES.get(choices) or (
        f"{owner}{name.title().replace('_', '')}",
        spec.describe(),
    )
    found = _ENUMS.get(cname)
    if found is not None:
        if tuple(m.value for m in found) != choices:  # pragma: no cover - a naming slip
            raise TypeError(f"enum {cname} has two sets of choices")
        return found
    made = enum.StrEnum(cname, [(c.upper(), c) for c in choices])  # type: ignore[misc]
    made.__doc__ = doc
    _ENUMS[cname] = made
    return made


def _kc_kind(value: Any) -> str | None:
    if isinstance(value, list):
        return "kc-list"
    if isinstance(value, dict | BaseModel):  # a dict when parsing, the model when dumping
        return "kc-range"
    return None


def _field(
    spec: Spec,
    owner: str,
    name: str,
    default: Any,
    *,
    required: bool = False,
    request: str = "",
) -> tuple[Any, Any]:
    """(annotation, FieldInfo) of one option for pydantic's ``create_model``."""
    desc = spec.describe()
    bounds = _bounds(spec, owner, name, request)
    kind = spec.kind
    extra: dict[str, Any] = {}
    if kind == "float":
        ann: Any = float
        if spec.off_below is not None:
            # 0 (off) or at least off_below, as a `not` on the gap between: an anyOf of
            # {const 0} and {minimum} made generators build a union that rejected 1.0
            ann = Annotated[float, AfterValidator(_off_below(spec.off_below))]
            desc = desc.rstrip(".") + f"; 0 (off) or at least {spec.off_below:g}."
            extra["json_schema_extra"] = {
                "not": {"exclusiveMinimum": 0, "exclusiveMaximum": spec.off_below}
            }
    elif kind == "int":
        ann = Annotated[int, BeforeValidator(_integral)]
    elif kind == "str":
        # choices: a named enum component (one per set of choices, shared by every request)
        ann = Annotated[_choices(spec, owner, name), Field(strict=False)] if spec.choices else str
        if spec.pattern is not None:
            extra["pattern"] = f"^(?:{spec.pattern})$"
        if spec.max_length is not None:
            extra["max_length"] = spec.max_length
    elif kind == "bool":
        ann = bool
    elif kind == "group":
        assert spec.group is not None
        ann = _option_model(spec.group)
        if not spec.nullable and not required:
            try:
                spec.group()
            except ValueError:  # no defaults (the gains): optional, absent when not given
                return (ann, Field(None, description=desc, json_schema_extra=_no_default))
            return (ann, Field(default_factory=ann, description=desc))
    elif kind == "list":
        item = float if spec.item == "float" else str
        item_ann = Annotated[item, Field(**bounds)] if item is float else item
        ann = Annotated[
            list[item_ann],  # type: ignore[valid-type]
            Field(min_length=spec.min_items, max_length=spec.max_items),
        ]
        bounds = {}
    elif kind == "kcs":
        limit = spec.max_items or MAX_SWEEP_KC
        kc_item = Annotated[float, Field(**_bounds(rq.TUNE.fields["kc"], "", "kc"))]
        ann = Annotated[
            Annotated[list[kc_item], Field(min_length=1, max_length=limit), Tag("kc-list")]
            | Annotated[_kc_model(limit), Tag("kc-range")],
            Discriminator(
                _kc_kind,
                custom_error_type="kc_spec",
                custom_error_message="Input should be a list of kc (N/m) or "
                "{min, max, num, spacing}",
            ),
        ]
        bounds = {}
        extra["examples"] = [[0.05, 2.4, 48.0]]
    else:  # pragma: no cover - every kind of the requests is above
        raise TypeError(f"{owner}.{name}: no schema for kind {kind!r}")
    if spec.nullable:
        ann = Union[ann, None]  # noqa: UP007 - ann is a runtime object
    example = (
        spec.example if spec.example is not None else _FIELD_EXAMPLES.get((owner, name), default)
    )
    if example is not None and "examples" not in extra:
        extra["examples"] = [example]
    if required:
        return (ann, Field(description=desc, **bounds, **extra))
    if default is None and not spec.nullable:  # optional, absent when not given (not null)
        return (
            ann,
            Field(None, description=desc, json_schema_extra=_no_default, **bounds, **extra),
        )
    if isinstance(default, list):
        value = list(default)
        return (
            ann,
            Field(default_factory=lambda: list(value), description=desc, **bounds, **extra),
        )
    return (ann, Field(default, description=desc, **bounds, **extra))


def request_model(req: rq.RequestDef) -> type[BaseModel]:
    """The request model of an engine request (the service's bounds added)."""
    fields: dict[str, Any] = {}
    for name, spec in req.fields.items():
        required = name in req.required
        fields[name] = _field(spec, "", name, spec.default, required=required, request=req.name)
    rules = "".join(f"\n- {r}" for r in req.rules)
    doc = f"{req.summary}." + (f"\n\nRules checked by the engine:{rules}" if rules else "")
    examples = _EXAMPLES.get(req.name)
    config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        strict=True,
        use_enum_values=True,
        json_schema_extra={"examples": examples} if examples else None,  # type: ignore[dict-item]
    )
    model = create_model(req.name, __base__=Strict, __doc__=doc, **fields)
    model.model_config.update(config)
    model.model_rebuild(force=True)
    return model


# -- response models from the engine's result classes --------------------------------------------
_OUT: dict[str, type[BaseModel]] = {}


def _nullable(hint: Any) -> bool:
    return type(None) in typing.get_args(hint) or hint is type(None)


def _out_type(spec: Spec, hint: Any) -> Any:
    kind = spec.kind
    if kind == "float":
        ann: Any = float
    elif kind == "int":
        ann = int
    elif kind == "str":
        ann = str
    elif kind == "bool":
        ann = bool
    elif kind == "group":
        assert spec.group is not None
        ann = response_model(spec.group)
    elif kind == "list":
        if spec.group is not None:
            ann = list[response_model(spec.group)]  # type: ignore[misc]
        elif spec.item == "str":
            ann = list[str]
        elif spec.item == "pair":
            ann = list[Annotated[list[float], Field(min_length=2, max_length=2)]]
        else:
            ann = list[float | None]
    elif kind == "object":
        ann = dict[str, Any]
    else:  # pragma: no cover
        raise TypeError(f"no response schema for kind {kind!r}")
    return Union[ann, None] if _nullable(hint) else ann  # noqa: UP007


#: Response components named apart from the request's of the same class.
_OUT_NAMES = {"Gains": "GainsResult", "Oscillation": "SimOscillation", "Verdict": "SimVerdict"}


def response_model(cls: type) -> type[BaseModel]:
    """The response model of a result class (or of the gains): one component per class."""
    name = _OUT_NAMES.get(cls.__name__, cls.__name__)
    if name in _OUT:
        return _OUT[name]
    hints = typing.get_type_hints(cls)
    omit: frozenset[str] = getattr(cls, "_OMIT_NONE", frozenset())
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        spec: Spec | None = f.metadata.get("spec")
        if spec is None:
            continue
        desc = spec.describe()
        if f.name in omit:  # left out when it does not apply, never null
            hint = hints[f.name]
            args = [a for a in typing.get_args(hint) if a is not type(None)]
            ann = _out_type(spec, args[0] if len(args) == 1 else hint)
            fields[f.name] = (
                ann,
                Field(
                    None,
                    description=desc[:-1] + "; absent when it does not apply.",
                    json_schema_extra=_no_default,
                ),
            )
        else:
            fields[f.name] = (_out_type(spec, hints[f.name]), Field(description=desc))
    doc = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
    model = create_model(name, __base__=Out, __doc__=doc, **fields)
    _OUT[name] = model
    return model


# One name per request and result (for mypy and the imports), generated at run time from its
# definition; for the type checker they are Strict and Out models.
if TYPE_CHECKING:
    TuneRequest = Strict
    SweepRequest = Strict
    AnalyzeRequest = Strict
    ParetoRequest = Strict
    PlotBodeRequest = Strict
    PlotLlewellynRequest = Strict
    PlotRegionRequest = Strict
    PlotSweepRequest = Strict
    PlotParetoRequest = Strict
    SimulateRequest = Strict
    ExportRequest = Strict
    PlotApproachRequest = Strict
    TuneResult = Out
    AnalyzeResult = Out
    ParetoResult = Out
    SimulateResult = Out
else:
    TuneRequest = request_model(rq.TUNE)
    SweepRequest = request_model(rq.SWEEP)
    AnalyzeRequest = request_model(rq.ANALYZE)
    ParetoRequest = request_model(rq.PARETO)
    PlotBodeRequest = request_model(rq.PLOT_BODE)
    PlotLlewellynRequest = request_model(rq.PLOT_LLEWELLYN)
    PlotRegionRequest = request_model(rq.PLOT_REGION)
    PlotSweepRequest = request_model(rq.PLOT_SWEEP)
    PlotParetoRequest = request_model(rq.PLOT_PARETO)
    SimulateRequest = request_model(rq.SIMULATE)
    ExportRequest = request_model(rq.EXPORT)
    PlotApproachRequest = request_model(rq.PLOT_APPROACH)
    TuneResult = response_model(res.TuneResult)
    AnalyzeResult = response_model(res.AnalyzeResult)
    ParetoResult = response_model(res.ParetoResult)
    SimulateResult = response_model(res.SimulateResult)

#: Request model by engine request name ("tune", "plot.bode", ...).
REQUEST_MODELS: dict[str, type[BaseModel]] = {
    "tune": TuneRequest,
    "sweep": SweepRequest,
    "analyze": AnalyzeRequest,
    "pareto": ParetoRequest,
    "plot.bode": PlotBodeRequest,
    "plot.llewellyn": PlotLlewellynRequest,
    "plot.region": PlotRegionRequest,
    "plot.sweep": PlotSweepRequest,
    "plot.pareto": PlotParetoRequest,
    "simulate": SimulateRequest,
    "export": ExportRequest,
    "plot.approach": PlotApproachRequest,
}


class SweepSummary(Out):
    """How many results of a sweep have each status."""

    optimal: int = Field(description="Results with status optimal (count).", examples=[3])
    infeasible: int = Field(description="Results with status infeasible (count).", examples=[0])
    error: int = Field(description="Results with status error (count).", examples=[0])


class SweepResult(Out):
    """Results of a sweep, in input order."""

    count: int = Field(description="Number of results (count).", examples=[3])
    summary: SweepSummary = Field(description="Results by status.")
    results: list[TuneResult] = Field(description="One result per kc, in input order.")


class JobProgress(Out):
    """How far a sweep job is."""

    done: int = Field(description="Stiffnesses solved and stored (count).", examples=[2500])
    total: int = Field(description="Stiffnesses of the job (count).", examples=[10000])
    elapsed: float = Field(description="Time spent running so far (s).", examples=[3.2])
    estimate: float | None = Field(
        description="Expected time left (s), from the rate so far; null before the first "
        "chunk is done or once the job has stopped short of done.",
        examples=[9.6],
    )


class JobLinks(Out):
    """Where to find the job and its results."""

    self: str = Field(description="The job's status.", examples=["/v1/sweeps/3kT0yQ"])
    results: str = Field(
        description="Its results (NDJSON or CSV).", examples=["/v1/sweeps/3kT0yQ/results"]
    )
    cancel: str = Field(
        description="POST here to cancel it (the record and its results stay).",
        examples=["/v1/sweeps/3kT0yQ/cancel"],
    )


class Job(Out):
    """A sweep job: its status, progress and counts of results by status."""

    id: str = Field(description="The job's id.", examples=["3kT0yQ"])
    status: JobStatus = Field(
        description="queued (waiting), running, done, cancelled (by POST .../cancel), failed "
        "(see message) or interrupted (the service stopped while it ran; resumed at its next "
        "start when BILATUNE_RESUME_JOBS is on).",
        examples=["running"],
    )
    created: str = Field(description="When it was submitted (UTC, RFC 3339).")
    started: str | None = Field(
        description="When it first ran (UTC, RFC 3339); null while it is queued."
    )
    finished: str | None = Field(
        description="When it stopped (UTC, RFC 3339); null while it is queued or running."
    )
    progress: JobProgress = Field(description="Stiffnesses done out of total, and times.")
    summary: SweepSummary = Field(description="Results stored so far, by status.")
    message: str | None = Field(
        description="Why it failed, was cancelled or interrupted; null otherwise."
    )
    links: JobLinks = Field(description="Related resources.")


class Health(Out):
    """Liveness or readiness of the service."""

    status: str = Field(description="ok (alive) or ready (workers warm).", examples=["ok"])
    workers: int | None = Field(
        None,
        description="Warm solver workers (count); null from /healthz, which does not ask them.",
        examples=[2],
    )
    jobs: str | None = Field(
        None,
        description="The job store: 'ok', or why the jobs routes are unavailable (they answer "
        "503 while the other routes serve); null from /healthz.",
        examples=["ok"],
    )


# -- errors -----------------------------------------------------------------------------------
class FieldError(Out):
    """One invalid field of a request."""

    field: str = Field(description="Dotted path of the field.", examples=["gains.kfp_max"])
    location: str = Field(description="body, query, path or header.", examples=["body"])
    reason: str = Field(description="What is wrong.", examples=["Extra inputs are not permitted"])
    type: str = Field(description="Machine-readable error code.", examples=["extra_forbidden"])


class Problem(BaseModel):
    """RFC 9457 problem details (application/problem+json); extension members may follow."""

    model_config = ConfigDict(extra="allow")

    type: str = Field(
        description="URI of the problem type.", examples=["urn:bilatune:invalid-input"]
    )
    title: str = Field(description="Short summary of the problem type.", examples=["Invalid input"])
    status: int = Field(description="HTTP status code.", examples=[422])
    detail: str = Field(description="Explanation of this occurrence.")
    # absent, never null, when they do not apply
    instance: str = Field(
        None,  # type: ignore[assignment]
        description="Path of the request.",
        examples=["/v1/tune"],
        json_schema_extra=_no_default,
    )
    errors: list[FieldError] = Field(
        None,  # type: ignore[arg-type]
        description="Each invalid field (invalid input only).",
        json_schema_extra=_no_default,
    )


class PlotData(RootModel[dict[str, Any]]):
    """The data behind a plot (Accept: application/json): ``kind``, the request's case and
    the plotted series in SI units, each named with its unit (``solver.plot_data``)."""


class Controller(RootModel[dict[str, Any]]):
    """The exported controller (Accept: application/json): its difference equations at Te,
    their coefficients and its state space, as ``bilatune.sim.to_json`` gives them (SI)."""
