"""Pydantic models of the v1 contract (design.md): requests, results and problem details.

Every quantity is SI (N, m, s, kg, rad/s) and every field documents its unit. Request models
forbid unknown fields, reject NaN and infinities, accept JSON numbers only (no numeric
strings) and bound every size. Response models document the result JSON of ``solver``; they
allow extra keys, so nothing the solver adds is hidden from the schema's readers, and the
routes return the solver's dicts as they are.

The bounds below are the service's: physically plausible ranges that keep one request's work
bounded. The library (``solver.tune``) accepts any positive value.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Self

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    GetJsonSchemaHandler,
    Tag,
    model_validator,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import CoreSchema

__all__ = [
    "MAX_SWEEP",
    "AnalyzeRequest",
    "AnalyzeResult",
    "BandIn",
    "ContactIn",
    "DefaultsResult",
    "FieldError",
    "Gains",
    "Health",
    "KcRange",
    "ParetoRequest",
    "ParetoResult",
    "PlantIn",
    "PlotBodeRequest",
    "PlotLlewellynRequest",
    "PlotParetoRequest",
    "PlotRegionRequest",
    "PlotSweepRequest",
    "Problem",
    "RequirementsIn",
    "ScalingIn",
    "SweepRequest",
    "SweepResult",
    "TuneRequest",
    "TuneResult",
    "WeightsIn",
]

#: Most kc values one sweep request may carry.
MAX_SWEEP = 10_000
#: Largest optimizer grid a request may ask for (solver.options.MAX_BAND_POINTS; a test
#: keeps these copies equal to the solver's, app/ does not import solver at start-up).
MAX_BAND_POINTS = 5000
#: Largest curve grid of /v1/analyze and of the plots.
MAX_CURVE_POINTS = 5000
#: Most kc values of one sweep plot.
MAX_SWEEP_PLOT = 2000
#: Most points of a Pareto front.
MAX_PARETO_POINTS = 200

Scheme = Literal["fp", "dff", "auto"]


def _integral(value: Any) -> Any:
    """2.0 is the integer 2 (JSON Schema counts it as one); 2.5 and "2" stay invalid."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


#: A count: a JSON integer (2 or 2.0), never a bool or a string.
Count = Annotated[int, BeforeValidator(_integral)]


class Strict(BaseModel):
    """Base of the request models: unknown fields, NaN, infinities and numeric strings fail."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

    def options(self, *, exclude: set[str] | None = None) -> dict[str, Any]:
        """The fields the client sent, as keyword arguments of ``solver``.

        A top-level null means "the default" in the contract, so it is left out.
        """
        data = self.model_dump(exclude_unset=True, exclude=exclude)
        return {k: v for k, v in data.items() if v is not None}


class Out(BaseModel):
    """Base of the response models: documents the keys, keeps any the solver adds."""

    model_config = ConfigDict(extra="allow")


def _f(desc: str, example: Any, default: Any = ..., **bounds: Any) -> Any:
    return Field(default, description=desc, examples=[example], **bounds)


# -- the problem ------------------------------------------------------------------------------
KC_DESC = "Cantilever stiffness kc (N/m); the paper's range is 0.01-50 N/m."
Kc = Annotated[float, Field(ge=1e-4, le=1000, description=KC_DESC, examples=[2.4])]


class PlantIn(Strict):
    """Haptic master, nanotranslator and sampling period (missing fields: the paper's)."""

    mv: float = _f("Mass of the haptic master Mv (kg).", 0.4, 0.4, ge=1e-4, le=1000)
    bv: float = _f("Viscous friction of the haptic master Bv (N·s/m).", 0.1, 0.1, ge=1e-6, le=1e4)
    tau1: float = _f(
        "First time constant of the nanotranslator τ1 (s).", 1.35e-3, 1.35e-3, ge=1e-7, le=10
    )
    tau2: float = _f(
        "Second time constant of the nanotranslator τ2 (s).", 0.57e-3, 0.57e-3, ge=1e-7, le=10
    )
    te: float = _f(
        "Sampling period of the coupling Te (s); the band must stay below π/Te (rad/s) and "
        "Bv·Te/Mv in the range of a sampled coupling (exp(−Bv·Te/Mv) in (0, 1)).",
        0.005,
        0.005,
        ge=1e-6,
        le=1,
    )


class ContactIn(Strict):
    """Hertz sphere-plane tip-sample contact in series with the cantilever."""

    force: float = _f("Normal load on the contact Fe (N).", 10e-9, 10e-9, ge=1e-15, le=1e-3)
    tip_radius: float = _f("Tip radius Rt (m).", 10e-9, 10e-9, ge=1e-10, le=1e-3)
    tip_young: float = _f("Young's modulus of the tip E1 (Pa).", 150e9, 150e9, ge=1e6, le=1e13)
    tip_poisson: float = _f(
        "Poisson ratio of the tip ν1 (dimensionless).", 0.17, 0.17, ge=0, lt=0.5
    )
    sample_young: float = _f("Young's modulus of the sample E2 (Pa).", 69e9, 69e9, ge=1e6, le=1e13)
    sample_poisson: float = _f(
        "Poisson ratio of the sample ν2 (dimensionless).", 0.25, 0.25, ge=0, lt=0.5
    )


class ScalingIn(Strict):
    """Force and motion scaling factors, given or derived from the operator's needs."""

    af: float | None = _f(
        "Force amplification Af (dimensionless); null derives felt_force/(kc·deflection).",
        6e6,
        None,
        ge=1,
        le=1e13,
    )
    ad: float | None = _f(
        "Motion reduction Ad (dimensionless); null derives master_range/slave_range.",
        5e4,
        None,
        ge=1,
        le=1e10,
    )
    felt_force: float = _f("Force the operator should feel (N).", 5.0, 5.0, ge=1e-3, le=100)
    deflection: float = _f(
        "Cantilever deflection that should produce felt_force (m).",
        5e-7,
        5e-7,
        ge=1e-12,
        le=1e-3,
    )
    master_range: float = _f("Motion range of the haptic handle (m).", 0.25, 0.25, ge=1e-3, le=10)
    slave_range: float = _f("Motion range of the nanotranslator (m).", 5e-6, 5e-6, ge=1e-9, le=0.1)


class BandIn(Strict):
    """Frequency band on which Llewellyn's conditions must hold."""

    w_min: float = _f(
        "Lowest frequency of the band (rad/s), > 0 (C(z) has a pole at 0) and < w_max.",
        0.01,
        0.01,
        ge=1e-6,
        le=1e4,
    )
    w_max: float = _f(
        "Highest frequency of the band (rad/s), below the Nyquist frequency π/Te.",
        35.0,
        35.0,
        ge=1e-6,
        le=1e5,
    )
    points: Count = _f(
        "Points of the optimizer's logarithmic grid (count); the certificate uses 20x more.",
        400,
        400,
        ge=2,
        le=MAX_BAND_POINTS,
    )


#: Smallest positive objective weight (dimensionless): a weight is 0 (off) or at least this.
MIN_WEIGHT = 1e-9


def _weight(value: float) -> float:
    if 0 < value < MIN_WEIGHT:
        raise ValueError(f"must be 0 (off) or at least {MIN_WEIGHT:g}")
    return value


Weight = Annotated[
    float,
    Field(
        ge=0,
        le=1e6,
        json_schema_extra={"anyOf": [{"const": 0}, {"minimum": MIN_WEIGHT}]},
    ),
    AfterValidator(_weight),
]
_WEIGHT_RANGE = f"0 or {MIN_WEIGHT:g} to 1e6"


class WeightsIn(Strict):
    """Weights of the FP objective J = w_c·e_c + w_n·e_n + w_b·e_b (dimensionless)."""

    model_config = ConfigDict(
        json_schema_extra={
            "anyOf": [
                {"properties": {"contact": {"exclusiveMinimum": 0}}},
                {"properties": {"free_motion": {"exclusiveMinimum": 0}}},
            ]
        }
    )

    contact: Weight = _f(
        f"Weight of the contact error e_c = s/Kfp (dimensionless, {_WEIGHT_RANGE}); 0 only "
        "with requirements.contact_stiffness_ratio set; contact and free_motion not both 0.",
        1.0,
        1.0,
    )
    free_motion: Weight = _f(
        f"Weight of the free-motion error e_n = Af/(Ad·Gn·Bv) (dimensionless, {_WEIGHT_RANGE}).",
        1.0,
        1.0,
    )
    damping: Weight = _f(
        f"Weight of the damping error e_b = Bfp/Bv (dimensionless, {_WEIGHT_RANGE}).", 0.0, 0.0
    )

    @model_validator(mode="after")
    def _not_both_zero(self) -> WeightsIn:
        if self.contact == 0 and self.free_motion == 0:
            raise ValueError("contact and free_motion weights cannot both be 0")
        return self


class RequirementsIn(Strict):
    """Optional hard limits on the transparency of the tuned coupling (null: no limit)."""

    contact_stiffness_ratio: float | None = _f(
        "Felt/ideal contact stiffness at low frequency must be at least this "
        "(dimensionless, in (0, 1)); the service takes it from 1e-6.",
        0.3,
        None,
        ge=1e-6,
        lt=1,
    )
    free_motion_damping: float | None = _f(
        "Viscosity felt in free motion Af/(Ad·Gn) + Bv must be at most this (N·s/m).",
        3.0,
        None,
        ge=1e-6,
        le=1e6,
    )


class Gains(Strict):
    """Gains of the Force-Position PI coupling."""

    kfp: float = _f("Integral (stiffness) gain Kfp (N/m).", 100.0, ge=1e-9, le=1e9)
    bfp: float = _f("Proportional (damping) gain Bfp (N·s/m).", 2.0, ge=1e-9, le=1e9)
    gn: float = _f("Slave velocity gain Gn (m/(N·s)).", 48.0, ge=1e-9, le=1e12)


_SCHEME_DESC = (
    "Coupling scheme: 'fp' (Force-Position), 'dff' (Direct Force Feedback) or 'auto' "
    "(FP unless DFF is stable at the requested scaling)."
)
_MARGIN_DESC = "Safety factor (dimensionless, in [0.01, 1)): Gn ≤ margin·Gn_lim, R ≤ margin·Rmax."


#: weights.contact may be 0 only with a floor on the felt contact stiffness.
_CONTACT_WEIGHT_RULE = [
    {
        "properties": {
            "weights": {
                "anyOf": [{"type": "null"}, {"properties": {"contact": {"exclusiveMinimum": 0}}}]
            }
        }
    },
    {
        "required": ["requirements"],
        "properties": {
            "requirements": {
                "type": "object",
                "required": ["contact_stiffness_ratio"],
                "properties": {"contact_stiffness_ratio": {"type": "number"}},
            }
        },
    },
]


class ProblemIn(Strict):
    """The tuning problem: the options of ``solver.tune``, shared by several routes."""

    scheme: Scheme = _f(_SCHEME_DESC, "fp", "fp")
    plant: PlantIn | None = Field(
        None, description="Devices and sampling period; null: the paper's."
    )
    contact: ContactIn | None = Field(
        None, description="Hertz tip-sample contact; null: keq = kc (the worst case)."
    )
    scaling: ScalingIn | None = Field(None, description="Scaling factors; null: derived.")
    band: BandIn | None = Field(
        None, description="Stability band; null: 0.01-35 rad/s, 400 points."
    )
    margin: float = _f(_MARGIN_DESC, 0.9, 0.9, ge=0.01, lt=1)
    weights: WeightsIn | None = Field(None, description="Objective weights; null: 1, 1, 0.")
    requirements: RequirementsIn | None = Field(
        None, description="Hard transparency limits; null: none."
    )

    @model_validator(mode="after")
    def _contact_weight(self) -> Self:
        if self.weights is not None and self.weights.contact == 0:
            req = self.requirements
            if req is None or req.contact_stiffness_ratio is None:
                raise ValueError(
                    "weights.contact: must be > 0 unless requirements.contact_stiffness_ratio "
                    "is set (nothing else keeps Kfp from 0)"
                )
        return self

    @classmethod
    def __get_pydantic_json_schema__(
        cls, core_schema: CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        schema = handler.resolve_ref_schema(handler(core_schema))
        schema["anyOf"] = _CONTACT_WEIGHT_RULE
        return schema


PAPER_EXAMPLE: dict[str, Any] = {
    "kc": 2.4,
    "scheme": "fp",
    "scaling": {"af": 6e6, "ad": 5e4},
    "band": {"w_min": 0.01, "w_max": 35.0, "points": 400},
    "margin": 0.9,
}


class TuneRequest(ProblemIn):
    """Request of a tuning: the cantilever and the problem (missing fields: the paper's)."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"kc": 2.4}, PAPER_EXAMPLE]},
    )

    kc: Kc


class KcRange(Strict):
    """A grid of cantilever stiffnesses."""

    min: float = _f("Smallest kc (N/m).", 0.01, ge=1e-4, le=1000)
    max: float = _f("Largest kc (N/m).", 50.0, ge=1e-4, le=1000)
    num: Count = _f("Number of kc values (count).", 100, ge=1, le=MAX_SWEEP)
    spacing: Literal["log", "linear"] = _f("Spacing of the grid.", "log", "log")


class KcRangePlot(KcRange):
    """A grid of cantilever stiffnesses, small enough for one plot."""

    num: Count = _f("Number of kc values (count).", 100, ge=1, le=MAX_SWEEP_PLOT)


def _kc_kind(value: Any) -> str | None:
    if isinstance(value, list):
        return "kc-list"
    if isinstance(value, dict):
        return "kc-range"
    return None


_KC_DISCRIMINATOR = Discriminator(
    _kc_kind,
    custom_error_type="kc_spec",
    custom_error_message="Input should be a list of kc (N/m) or {min, max, num, spacing}",
)
KcSpec = Annotated[
    Annotated[list[Kc], Field(min_length=1, max_length=MAX_SWEEP), Tag("kc-list")]
    | Annotated[KcRange, Tag("kc-range")],
    _KC_DISCRIMINATOR,
]
KcSpecPlot = Annotated[
    Annotated[list[Kc], Field(min_length=1, max_length=MAX_SWEEP_PLOT), Tag("kc-list")]
    | Annotated[KcRangePlot, Tag("kc-range")],
    _KC_DISCRIMINATOR,
]


class SweepRequest(ProblemIn):
    """Many cantilevers, one problem: a list of kc or a grid {min, max, num, spacing}."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"kc": [0.05, 2.4, 48.0]},
                {"kc": {"min": 0.01, "max": 50.0, "num": 50, "spacing": "log"}},
            ]
        }
    )

    kc: KcSpec = Field(
        description=f"kc values (N/m): a list, or a grid; at most {MAX_SWEEP} per request.",
        examples=[[0.05, 2.4, 48.0]],
    )


class ParetoRequest(Strict):
    """The contact/free-motion trade-off of the FP scheme at one kc."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"kc": 2.4, "points": 20}]})

    kc: Kc
    points: Count = _f("Points of the front (count).", 20, 20, ge=2, le=MAX_PARETO_POINTS)
    plant: PlantIn | None = Field(
        None, description="Devices and sampling period; null: the paper's."
    )
    contact: ContactIn | None = Field(None, description="Hertz contact; null: keq = kc.")
    scaling: ScalingIn | None = Field(None, description="Scaling factors; null: derived.")
    band: BandIn | None = Field(None, description="Stability band; null: the paper's.")
    margin: float = _f(_MARGIN_DESC, 0.9, 0.9, ge=0.01, lt=1)
    requirements: RequirementsIn | None = Field(None, description="Hard limits; null: none.")


class AnalyzeRequest(Strict):
    """Given gains: their limits and checks, Llewellyn curves and w_c, impedances, transparency.

    ``gains`` is required for the FP scheme; DFF has no gains.
    """

    model_config = ConfigDict(
        json_schema_extra={
            "anyOf": [
                {"required": ["gains"], "properties": {"gains": {"type": "object"}}},
                {"required": ["scheme"], "properties": {"scheme": {"const": "dff"}}},
            ],
            "examples": [
                {**PAPER_EXAMPLE, "gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}},
                {"kc": 2.4, "scheme": "dff", "scaling": {"af": 1.2e5, "ad": 5e4}},
            ],
        }
    )

    kc: Kc
    scheme: Literal["fp", "dff"] = _f("Coupling scheme: 'fp' or 'dff'.", "fp", "fp")
    gains: Gains | None = Field(None, description="FP gains; required for 'fp', ignored for 'dff'.")
    plant: PlantIn | None = Field(
        None, description="Devices and sampling period; null: the paper's."
    )
    contact: ContactIn | None = Field(None, description="Hertz contact; null: keq = kc.")
    scaling: ScalingIn | None = Field(None, description="Scaling factors; null: derived.")
    band: BandIn | None = Field(None, description="Stability band; null: the paper's.")
    margin: float = _f(_MARGIN_DESC, 0.9, 0.9, ge=0.01, lt=1)
    points: Count = _f(
        "Points of the frequency grid of the curves (count).",
        200,
        200,
        ge=2,
        le=MAX_CURVE_POINTS,
    )

    @model_validator(mode="after")
    def _gains_for_fp(self) -> AnalyzeRequest:
        if self.scheme == "fp" and self.gains is None:
            raise ValueError("gains: required for the fp scheme")
        return self


# -- plots ------------------------------------------------------------------------------------
Range = Annotated[
    list[Annotated[float, Field(ge=1e-9, le=1e13)]], Field(min_length=2, max_length=2)
]


class PlotBodeRequest(ProblemIn):
    """|Zop| and phase in contact and free motion against the ideal (Figs. 5, 6, 12, 13)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [{"kc": 2.4}],
            "not": {
                "required": ["scheme", "gains"],
                "properties": {"scheme": {"const": "dff"}, "gains": {"type": "object"}},
            },
        }
    )

    kc: Kc
    gains: Gains | None = Field(None, description="FP gains; null tunes them (DFF takes none).")
    w_range: Range | None = Field(
        None, description="Frequency axis [low, high] (rad/s), low < high; null: 0.01-1000."
    )
    points: Count = _f("Frequencies on the axis (count).", 400, 400, ge=2, le=MAX_CURVE_POINTS)

    @model_validator(mode="after")
    def _no_dff_gains(self) -> Self:
        if self.scheme == "dff" and self.gains is not None:
            raise ValueError("gains: DFF has no gains; leave them out or use scheme fp")
        return self


class PlotLlewellynRequest(ProblemIn):
    """Llewellyn's C1, C2, C3 against ω, with the band and w_c (Fig. 14; FP scheme)."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"kc": 2.4}]})

    scheme: Literal["fp", "auto"] = _f("Coupling scheme: 'fp' or 'auto'.", "fp", "fp")
    kc: Kc
    gains: Gains | None = Field(None, description="FP gains; null tunes them.")
    w_range: Range | None = Field(
        None, description="Frequency axis [low, high] (rad/s), below π/Te; null: the band."
    )
    points: Count = _f("Frequencies on the axis (count).", 800, 800, ge=2, le=MAX_CURVE_POINTS)


class PlotRegionRequest(ProblemIn):
    """The DFF stable region R = Af/Ad < Rmax = γ/keq in the (Ad, Af) plane (Fig. 7)."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"kc": 2.4}]})

    kc: Kc | None = Field(
        None, description=KC_DESC + " Its (Ad, Af) is marked; optional.", examples=[2.4]
    )
    keqs: list[Annotated[float, Field(ge=1e-6, le=1e6)]] = Field(
        [0.05, 2.4, 48.0],
        min_length=1,
        max_length=10,
        description="Environment stiffnesses keq (N/m), one boundary each.",
        examples=[[0.05, 2.4, 48.0]],
    )
    ad_range: Range = Field(
        [1e4, 1e8], description="Ad axis [low, high] (dimensionless).", examples=[[1e4, 1e8]]
    )
    af_range: Range = Field(
        [1e5, 1e10], description="Af axis [low, high] (dimensionless).", examples=[[1e5, 1e10]]
    )
    points: Count = _f("Grid points per axis (count).", 60, 60, ge=2, le=100)


class PlotSweepRequest(SweepRequest):
    """Tuned gains and transparency against kc (a sweep, plotted)."""

    kc: KcSpecPlot = Field(
        description=f"kc values (N/m): a list, or a grid; at most {MAX_SWEEP_PLOT} per plot.",
        examples=[[0.05, 2.4, 48.0]],
    )


class PlotParetoRequest(ParetoRequest):
    """The contact/free-motion front of the FP scheme at one kc."""


# -- results ----------------------------------------------------------------------------------
Num = float | None


class ScalingOut(Out):
    af: Num = Field(description="Force amplification Af (dimensionless).", examples=[4166666.7])
    ad: Num = Field(description="Motion reduction Ad (dimensionless).", examples=[50000.0])


class GainsOut(Out):
    kfp: Num = Field(description="Integral (stiffness) gain Kfp (N/m).", examples=[110.5])
    bfp: Num = Field(description="Proportional (damping) gain Bfp (N·s/m).", examples=[2.01])
    gn: Num = Field(description="Slave velocity gain Gn (m/(N·s)).", examples=[32.8])


class LimitsOut(Out):
    gn_lim: Num = Field(
        None,
        description="Numerical-stability bound Gn_lim = Af/(Ad·(Kfp·Te/2 + Bfp)) (m/(N·s)).",
        examples=[36.4],
    )
    kfp_max: Num = Field(None, description="Kfp < 4·Mv/Te² (N/m).", examples=[64000.0])
    bfp_min: Num = Field(None, description="Bfp > Kfp·Te/2 − Bv (N·s/m).", examples=[0.176])
    bfp_max: Num = Field(None, description="Bfp < Bv·(1+δ)/(1−δ) (N·s/m).", examples=[160.0])
    r_max: Num = Field(None, description="DFF: Rmax = γ/keq (dimensionless).", examples=[21.7])
    r_allowed: Num = Field(None, description="DFF: margin·Rmax (dimensionless).", examples=[19.5])


class StabilityOut(Out):
    certified: bool | None = Field(
        None,
        description="Llewellyn's C1, C2, C3 ≥ 0 on the whole band (dense certificate grid).",
        examples=[True],
    )
    band: list[Num] | None = Field(
        None, description="[w_min, w_max] (rad/s).", examples=[[0.01, 35.0]]
    )
    w_c: Num = Field(
        None,
        description="First frequency where a Llewellyn condition fails (rad/s); null if none "
        "below π/Te.",
        examples=[35.0],
    )
    c1_min: Num = Field(None, description="Minimum of C1 = Re p11 on the band (m/(N·s)).")
    c2_min: Num = Field(None, description="Minimum of C2 = Re p22 on the band (m/(N·s)).")
    c3_min: Num = Field(None, description="Minimum of C3 on the band (m²/(N·s)²).")
    certified_points: int | None = Field(
        None, description="Frequencies of the certificate grid (count).", examples=[8000]
    )


class TransparencyOut(Out):
    contact_error: Num = Field(
        None, description="e_c = s/Kfp, s = Af·keq/Ad (dimensionless).", examples=[1.81]
    )
    free_motion_error: Num = Field(
        None, description="e_n = Af/(Ad·Gn·Bv) (dimensionless).", examples=[25.4]
    )
    damping_error: Num = Field(None, description="e_b = Bfp/Bv (dimensionless).", examples=[20.1])
    objective: Num = Field(None, description="J, the weighted sum (dimensionless).")
    relaxed_bound: Num = Field(
        None, description="Lower bound on J from the convex relaxation (dimensionless)."
    )
    contact_stiffness_ratio: Num = Field(
        None,
        description="Felt/ideal contact stiffness at low frequency, 1/(1+e_c) (dimensionless).",
    )
    free_motion_damping: Num = Field(
        None, description="Viscosity felt in free motion Af/(Ad·Gn) + Bv (N·s/m)."
    )


class DffOut(Out):
    gamma: Num = Field(None, description="γ of Routh-Hurwitz, Rmax = γ/keq (N/m).")
    r: Num = Field(None, description="R = Af/Ad (dimensionless).")
    r_max: Num = Field(None, description="Rmax = γ/keq (dimensionless).")
    stable: bool | None = Field(None, description="R < Rmax: the DFF contact loop is stable.")


class TuneResult(Out):
    """Result of a tuning: ``solver.TuneResult.to_dict()``."""

    status: Literal["optimal", "infeasible", "error"] = Field(
        description="'optimal', or 'infeasible' with a diagnosis ('error': a sweep item whose "
        "input was rejected, with a message).",
        examples=["optimal"],
    )
    scheme: str = Field(description="Scheme of the result: 'fp' or 'dff'.", examples=["fp"])
    kc: Num = Field(description="Cantilever stiffness kc (N/m).", examples=[2.4])
    keq: Num = Field(description="Environment stiffness keq (N/m).", examples=[2.4])
    scaling: ScalingOut | None = Field(None, description="Scaling factors used.")
    gains: GainsOut | None = Field(None, description="Certified gains; null for DFF/infeasible.")
    limits: LimitsOut | None = Field(None, description="Necessary bounds at these gains.")
    stability: StabilityOut | None = Field(None, description="Llewellyn certificate.")
    transparency: TransparencyOut | None = Field(None, description="Transparency figures.")
    active: list[str] = Field(
        default_factory=list,
        description="Constraints binding at the optimum.",
        examples=[["gn_limit", "llewellyn"]],
    )
    diagnosis: dict[str, Any] | None = Field(
        None, description="For 'infeasible': what conflicts and what to relax."
    )
    solver: dict[str, Any] = Field(
        default_factory=dict,
        description="Solve details: iterations (count), time_ms (ms), ...",
        examples=[{"iterations": 12, "time_ms": 3.1}],
    )
    dff: DffOut | None = Field(None, description="DFF results: Routh-Hurwitz and the ways out.")
    message: str | None = Field(None, description="Why a sweep item was rejected ('error').")


class SweepSummary(Out):
    optimal: int = Field(description="Results with status 'optimal' (count).", examples=[3])
    infeasible: int = Field(description="Results with status 'infeasible' (count).", examples=[0])
    error: int = Field(description="Results with status 'error' (count).", examples=[0])


class SweepResult(Out):
    """Results of a sweep, in input order."""

    count: int = Field(description="Number of results (count).", examples=[3])
    summary: SweepSummary
    results: list[TuneResult]


class ParetoPoint(Out):
    weight_contact: Num = Field(None, description="Weight of e_c (dimensionless).")
    weight_free_motion: Num = Field(None, description="Weight of e_n (dimensionless).")
    contact_error: Num = Field(None, description="e_c (dimensionless).")
    free_motion_error: Num = Field(None, description="e_n (dimensionless).")
    objective: Num = Field(None, description="J (dimensionless).")
    gains: GainsOut | None = None
    certified: bool | None = Field(None, description="Llewellyn certificate on the band.")
    w_c: Num = Field(None, description="First Llewellyn failure (rad/s).")
    slope: Num = Field(None, description="d e_c / d e_n along the front (dimensionless).")


class ParetoResult(Out):
    """The contact/free-motion front: ``solver.ParetoResult.to_dict()``."""

    kc: Num = Field(description="Cantilever stiffness kc (N/m).", examples=[2.4])
    keq: Num = Field(description="Environment stiffness keq (N/m).", examples=[2.4])
    scaling: ScalingOut | None = None
    points: list[ParetoPoint]


class CheckOut(Out):
    value: Num = Field(None, description="The quantity checked (its unit).")
    bound: Num = Field(None, description="Its bound (same unit).")
    ok: bool | None = Field(None, description="Whether the check holds.")


class AnalyzeResult(Out):
    """Analysis of given gains: ``solver.analyze(...)``."""

    scheme: str = Field(description="'fp' or 'dff'.", examples=["fp"])
    kc: Num = Field(description="Cantilever stiffness kc (N/m).", examples=[2.4])
    keq: Num = Field(description="Environment stiffness keq (N/m).", examples=[2.4])
    scaling: ScalingOut | None = None
    gains: GainsOut | None = None
    limits: dict[str, Any] | None = Field(None, description="Bounds (units as in TuneResult).")
    checks: dict[str, CheckOut] | None = Field(
        None, description="Each necessary condition: value, bound, ok."
    )
    stability: StabilityOut | None = None
    transparency: dict[str, Any] | None = Field(None, description="Transparency figures.")
    curves: dict[str, Any] | None = Field(
        None,
        description="On the grid w (rad/s): c1, c2 (m/(N·s)), c3 (m²/(N·s)²); zop_contact, "
        "zop_free, ideal, approx as {re, im, mag (N·s/m), phase_deg (°)}.",
    )


class DefaultsResult(Out):
    """The default request: the contract's request JSON with the paper's values."""

    kc: Num = Field(None, description=KC_DESC, examples=[2.4])
    scheme: str = Field("fp", description=_SCHEME_DESC)
    plant: dict[str, Any] | None = Field(
        None, description="mv (kg), bv (N·s/m), tau1, tau2, te (s)."
    )
    contact: dict[str, Any] | None = Field(None, description="Hertz contact (N, m, Pa).")
    scaling: dict[str, Any] | None = Field(None, description="af, ad, felt_force (N), ... (m).")
    band: dict[str, Any] | None = Field(None, description="w_min, w_max (rad/s), points.")
    margin: Num = Field(0.9, description=_MARGIN_DESC)
    weights: dict[str, Any] | None = Field(None, description="Objective weights (dimensionless).")
    requirements: dict[str, Any] | None = Field(None, description="Hard limits.")


class Health(Out):
    status: str = Field(description="'ok' or 'ready'.", examples=["ok"])
    workers: int | None = Field(None, description="Warm solver workers (count).", examples=[2])


# -- errors -----------------------------------------------------------------------------------
class FieldError(Out):
    field: str = Field(description="Dotted path of the field.", examples=["gains.kfp_max"])
    location: str = Field(description="body, query, path or header.", examples=["body"])
    reason: str = Field(description="What is wrong.", examples=["Extra inputs are not permitted"])
    type: str = Field(description="Machine-readable error code.", examples=["extra_forbidden"])


class Problem(Out):
    """RFC 9457 problem details (application/problem+json)."""

    type: str = Field(
        description="URI of the problem type.", examples=["urn:bilatune:invalid-input"]
    )
    title: str = Field(description="Short summary of the problem type.", examples=["Invalid input"])
    status: int = Field(description="HTTP status code.", examples=[422])
    detail: str = Field(description="Explanation of this occurrence.")
    instance: str | None = Field(None, description="Path of the request.", examples=["/v1/tune"])
    errors: list[FieldError] | None = Field(None, description="Each invalid field (validation).")
