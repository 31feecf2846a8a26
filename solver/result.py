"""The results of the engine, typed once: tune (and a sweep item), analyze, Pareto.

Every result and every section of one is a dataclass whose fields are declared with a
``Spec`` (unit, help), like the request's options: the service's response schemas are
generated from these declarations, so the JSON, the Python objects and the published schema
cannot drift apart. Sections are read with attributes (``r.gains.kfp``,
``r.stability.w_c``) and, for scripts written against plain dicts, as read-only mappings
(``r.gains["kfp"]``). ``to_dict()`` is the contract's JSON (floats, lists, None for values
that do not apply or are not finite); ``from_dict()`` reads it back (the remote client).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..sim.destabilize import Destabilizing, LoopPole, PlantUsed, Termination
from ..sim.result import SimEvent, SimSeries, SimSummary, SimTuning, SimulationResult
from ..sim.verdict import Oscillation, Verdict
from ._section import Section, clean, deferrable, out, section, values
from .options import Gains

__all__ = [
    "AnalyzeResult",
    "AppliedScaling",
    "Check",
    "Checks",
    "Choice",
    "ComplexCurve",
    "CurveApprox",
    "Curves",
    "Destabilizing",
    "DffLoop",
    "DffReport",
    "Diagnosis",
    "Limits",
    "LoopPole",
    "LowerAf",
    "ParetoPoint",
    "ParetoResult",
    "PlantUsed",
    "RaiseAd",
    "RobustPlant",
    "RobustPoint",
    "RobustStability",
    "SimEvent",
    "SimOscillation",
    "SimSeries",
    "SimSummary",
    "SimTuning",
    "SimVerdict",
    "SimulateResult",
    "SolverStats",
    "Stability",
    "Termination",
    "Transparency",
    "TuneResult",
    "WaysOut",
    "clean",
    "engine_gains",
    "trusted_gains",
]


def engine_gains(kfp: float, bfp: float, gn: float) -> Gains:
    """The ``Gains`` of an engine's result: Kfp (N/m), Bfp (N·s/m), Gn (m/(N·s)).

    Checked here (finite and > 0, Python floats) and built without ``Gains``'s per-field
    validation, which a request's gains need; anything else goes through it (and its error).
    """
    if trusted_gains(kfp, bfp, gn):
        return Gains.trusted(kfp=kfp, bfp=bfp, gn=gn)
    return Gains(kfp=kfp, bfp=bfp, gn=gn)


def trusted_gains(kfp: Any, bfp: Any, gn: Any) -> bool:
    """Whether ``engine_gains`` takes these as they are: Python floats, finite and > 0."""
    return type(kfp) is type(bfp) is type(gn) is float and (
        0.0 < kfp < math.inf and 0.0 < bfp < math.inf and 0.0 < gn < math.inf
    )


# -- the sections -------------------------------------------------------------------------------
@dataclass(frozen=True)
class AppliedScaling(Section):
    """The scaling factors a result was computed with."""

    af: float = out(unit="", help="Force amplification Af", required=True)
    ad: float = out(unit="", help="Motion reduction Ad", required=True)


@dataclass(frozen=True)
class Limits(Section):
    """Necessary bounds at the result's gains (FP, Table 2) or the DFF bound."""

    gn_lim: float | None = out(
        unit="m/(N·s)",
        help="Numerical-stability bound Gn_lim = Af/(Ad·(Kfp·Te/2 + Bfp)); null for DFF and "
        "without gains",
    )
    kfp_max: float | None = out(unit="N/m", help="Kfp < 4·Mv/Te²; null for DFF")
    bfp_min: float | None = out(
        unit="N·s/m", help="Bfp > Kfp·Te/2 − Bv; null for DFF and without gains"
    )
    bfp_max: float | None = out(unit="N·s/m", help="Bfp < Bv·(1+δ)/(1−δ); null for DFF")
    r_max: float | None = out(unit="", help="DFF: the paper's Rmax = γ/keq (continuous loop)")
    r_max_sampled: float | None = out(
        unit="", help="DFF: γs/keq, the bound of the loop sampled at Te (the verdict's)"
    )
    r_allowed: float | None = out(unit="", help="DFF: margin times the bound the verdict uses")

    _OMIT_NONE = frozenset({"r_max", "r_max_sampled", "r_allowed"})


@dataclass(frozen=True)
class RobustPoint(Section):
    """A plant of the box and a frequency, with the value of one Llewellyn condition there."""

    # Not factored: field declarations alike in shape only (each its own unit and help).
    mv: float = out(unit="kg", help="Mass of the haptic master Mv", required=True)
    bv: float = out(unit="N·s/m", help="Viscous friction of the haptic master Bv", required=True)
    tau1: float = out(
        unit="s", help="τ1 (nominal for FP: the two-port does not contain it)", required=True
    )
    tau2: float = out(
        unit="s", help="τ2 (nominal for FP: the two-port does not contain it)", required=True
    )
    te: float = out(unit="s", help="Sampling period Te", required=True)
    w: float = out(unit="rad/s", help="Angular frequency", required=True)
    condition: int = out(
        "int", help="Which Llewellyn condition, 1, 2 or 3 (dimensionless)", required=True
    )
    value: float = out(
        unit="the unit of the value",
        help="The condition's value, negative where it fails: m/(N·s) for C1 and C2, "
        "m²/(N·s)² for C3",
        required=True,
    )


@dataclass(frozen=True)
class RobustStability(Section):
    """Llewellyn's conditions for every plant of the uncertainty box and every ω of the band."""

    certified: bool | None = out(
        "bool",
        help="true: proven on the whole box (outward-rounded enclosures); false: a "
        "counterexample confirmed by its plant's exact certificate; null: undecided within "
        "the budget of boxes",
    )
    method: str = out("str", help="How it was decided", required=True)
    boxes: int | None = out(
        "int",
        help="Parameter boxes processed by the branch and bound (count); null: no search ran",
    )
    # Not factored: alike in shape only; each field declares its own help.
    worst: RobustPoint | None = section(
        RobustPoint,
        "The smallest margin found (relative to its condition); null where the "
        "conditions are not FP's (DFF) or where no gains were found (infeasible)",
        required=False,
    )
    counterexample: RobustPoint | None = section(
        RobustPoint,
        "A plant of the box and an ω of the band where a condition is negative; null "
        "when certified, undecided or no gains were found (infeasible)",
        required=False,
    )


@dataclass(frozen=True)
class Stability(Section):
    """The stability certificate: Llewellyn on the band (FP) or Routh-Hurwitz (DFF)."""

    certified: bool = out(
        "bool",
        help="Llewellyn's C1, C2, C3 >= 0 on the whole band (FP); DFF stable (DFF)",
        required=True,
    )
    band: list[float] | None = values(
        "float", "[w_min, w_max]; null for DFF", unit="rad/s", required=False
    )
    w_c: float | None = out(
        unit="rad/s",
        help="First frequency where a Llewellyn condition fails; null if none below π/Te, "
        "and for DFF",
    )
    c1_min: float | None = out(
        unit="m/(N·s)",
        help="Minimum of C1 = Re p11 on the band; null for DFF and without gains",
    )
    c2_min: float | None = out(
        unit="m/(N·s)",
        help="Minimum of C2 = Re p22 on the band; null for DFF and without gains",
    )
    c3_min: float | None = out(
        unit="m²/(N·s)²", help="Minimum of C3 on the band; null for DFF and without gains"
    )
    certified_points: int | None = out(
        "int",
        help="Frequencies of the certificate grid when it fell back to one (count); null when "
        "the certificate is exact (method exact: proven on the whole band)",
    )
    method: str | None = out(
        "str",
        help="How the certificate was obtained: exact (the conditions' polynomials in "
        "tan(ωTe/2) have no sign change on the band) or grid (the polynomials could not "
        "decide: a dense grid samples the first failure, and the gains are not certified)",
    )
    criterion: str | None = out("str", help="DFF: the stability criterion")
    llewellyn_on_band: bool | None = out(
        "bool", help="Analyze: Llewellyn's conditions alone hold on the band"
    )
    robust: RobustStability | None = section(
        RobustStability,
        "With uncertainty: the certificate on the whole box (FP: Llewellyn; DFF: the "
        "sampled bound's minimum over the box); absent (never null) without uncertainty",
        required=False,
    )
    destabilizing: Destabilizing | None = section(
        Destabilizing,
        "Analyze (FP), where Llewellyn's conditions fail on the band: a passive hand and "
        "sample that make the sampled loop grow, or why none was built",
        required=False,
    )

    _OMIT_NONE = frozenset({"method", "criterion", "llewellyn_on_band", "robust", "destabilizing"})


@dataclass(frozen=True)
class Transparency(Section):
    """How close the felt impedance is to the ideal (Eq. 27, 30) and the objective."""

    # (describe() appends "(dimensionless)" to a float without a unit)
    contact_error: float | None = out(
        help="e_c = s/Kfp, s = Af·keq/Ad; 0 for DFF; null without gains (infeasible)"
    )
    free_motion_error: float | None = out(
        help="e_n = Af/(Ad·Gn·Bv); 0 for DFF; null without gains (infeasible)"
    )
    damping_error: float | None = out(
        help="e_b = Bfp/Bv; 0 for DFF; null without gains (infeasible)"
    )
    objective: float | None = out(
        help="J, the weighted sum of the errors; null without gains, and for given gains "
        "of an FP analysis (no objective was minimized)"
    )
    relaxed_bound: float | None = out(
        help="Lower bound on J from the convex relaxation of the nominal case (its optimum "
        "with the true weights); also given when infeasible, as what no gains could beat; "
        "null for DFF, for given gains, for the optimal answers of the finite-plant engine "
        "(delay, operator damping, uncertainty), and where the relaxation is infeasible"
    )
    contact_stiffness_ratio: float | None = out(
        help="Felt/ideal contact stiffness at low frequency, 1/(1+e_c); null without gains"
    )
    free_motion_damping: float | None = out(
        unit="N·s/m", help="Viscosity felt in free motion Af/(Ad·Gn) + Bv; null without gains"
    )
    robustness_cost: float | None = out(
        help="With uncertainty: J of this (robust) tuning over J of the nominal tuning (the "
        "same request without uncertainty), >= 1; null (left out) without uncertainty or gains"
    )
    robustness_driver: str | None = out(
        "str",
        help="With uncertainty: the interval (mv, bv or te) that drives the cost, the one whose "
        "end plants alone cost the most; null (left out) without uncertainty, or when no "
        "interval of mv, bv, te has a width (tau1, tau2 do not enter FP's two-port)",
    )
    robustness_intervals: dict[str, float] | None = out(
        "object",
        help="With uncertainty: each interval's cost alone (mv, bv, te: J ratio to the nominal "
        "tuning with the interval's two end plants only, a lower bound of its own cost, "
        "dimensionless); null (left out) without uncertainty",
    )

    _OMIT_NONE = frozenset({"robustness_cost", "robustness_driver", "robustness_intervals"})


@dataclass(frozen=True)
class Diagnosis(Section):
    """Why a request is infeasible and what to relax."""

    reason: str = out("str", help="Kind of conflict", required=True)
    conflicts: list[str] = values("str", "The conflicting requirements and constraints")
    best: dict[str, Any] = out(
        "object",
        help="The best values reachable for each requirement, alone and together",
        required=True,
    )
    relax: list[str] = values("str", "What to relax, each a sentence with its value")
    message: str = out("str", help="The diagnosis in one sentence", required=True)


@dataclass(frozen=True)
class SolverStats(Section):
    """How the result was computed (informative: not part of the answer)."""

    iterations: int | None = out(
        "int", help="Solver iterations (count); null for a rejected sweep item"
    )
    time_ms: float | None = out(
        unit="ms", help="Wall time of the request in the engine; null for a rejected sweep item"
    )
    rounds: int | None = out("int", help="Cutting-plane rounds (count)")
    nlp: str | None = out("str", help="NLP method that produced the gains")
    return_status: str | None = out("str", help="The NLP's return status")
    cached: bool | None = out("bool", help="The case was solved before and reused")

    _OMIT_NONE = frozenset({"rounds", "nlp", "return_status", "cached"})


@dataclass(frozen=True)
class RaiseAd(Section):
    """DFF made stable by a larger Ad: slower manipulation."""

    # null where no Ad is enough: the stable bound proven over an uncertainty box is 0.
    ad: float | None = out(
        unit="", help="The Ad that makes DFF stable; null: none is (the proven bound is 0)"
    )
    factor: float | None = out(unit="", help="Its ratio to the requested Ad; null: no Ad is enough")
    handle_travel: float | None = out(
        unit="m", help="Handle travel to cross the slave's range; null: no Ad is enough"
    )
    exceeds_master_range: bool = out(
        "bool", help="That travel is beyond the handle's range", required=True
    )
    time_to_cross_slave_range: float | None = out(
        unit="s",
        help="Time to cross the slave's range at 1 cm/s at the handle; null: no Ad is enough",
    )
    summary: str = out("str", help="The way out in one sentence", required=True)


@dataclass(frozen=True)
class LowerAf(Section):
    """DFF made stable by a smaller Af: less force felt."""

    af: float = out(unit="", help="The Af that makes DFF stable", required=True)
    factor: float = out(unit="", help="Its ratio to the requested Af", required=True)
    felt_force_at_deflection: float = out(
        unit="N", help="Force felt at the reference deflection with it", required=True
    )
    summary: str = out("str", help="The way out in one sentence", required=True)


@dataclass(frozen=True)
class WaysOut(Section):
    """The two ways to make an unstable DFF scaling stable."""

    raise_ad: RaiseAd = section(RaiseAd, "Raise Ad")
    lower_af: LowerAf = section(LowerAf, "Lower Af")


@dataclass(frozen=True)
class DffLoop(Section):
    """The sampled DFF loop that ``r_max_sampled`` bounds."""

    structure: str = out("str", help="The loop in words: holds, integration, delays", required=True)
    te: float = out(unit="s", help="Sampling period", required=True)
    delay: int = out(
        "int",
        help="Samples of delay in the loop (count): 2·plant.delay, one plant.delay each way",
        required=True,
    )


# Not factored: alike in shape only (sim's PlantUsed carries the delay, and its own help).
@dataclass(frozen=True)
class RobustPlant(Section):
    """A plant of the uncertainty box."""

    mv: float = out(unit="kg", help="Mass of the haptic master Mv", required=True)
    bv: float = out(unit="N·s/m", help="Viscous friction of the haptic master Bv", required=True)
    tau1: float = out(unit="s", help="τ1", required=True)
    tau2: float = out(unit="s", help="τ2", required=True)
    te: float = out(unit="s", help="Sampling period Te", required=True)


@dataclass(frozen=True)
class DffReport(Section):
    """The DFF verdict (the sampled loop's; the paper's Routh-Hurwitz bound, Eq. 6, beside it)."""

    gamma: float = out(unit="N/m", help="γ of Routh-Hurwitz, Rmax = γ/keq", required=True)
    gamma_sampled: float = out(
        unit="N/m", help="γs of the loop sampled at Te: stable iff R·keq < γs", required=True
    )
    r: float = out(unit="", help="R = Af/Ad", required=True)
    r_max: float = out(unit="", help="The paper's Rmax = γ/keq (continuous loop)", required=True)
    r_max_sampled: float = out(
        unit="", help="γs/keq: the bound of the sampled loop, which decides", required=True
    )
    r_allowed: float = out(
        unit="", help="margin·r_max_sampled: the largest R accepted", required=True
    )
    margin: float = out(unit="", help="The safety factor", required=True)
    stable: bool = out(
        "bool", help="R <= margin·r_max_sampled: stable with the margin", required=True
    )
    stable_nominal: bool = out(
        "bool", help="R < r_max_sampled: the sampled loop stable without margin", required=True
    )
    stable_continuous: bool = out(
        "bool", help="R < r_max: the paper's continuous verdict", required=True
    )
    loop: DffLoop = section(DffLoop, "The sampled loop bounded")
    poles: list[list[float]] = values(
        "pair", "Closed-loop poles of the continuous loop as [re, im]", unit="rad/s"
    )
    max_real_pole: float = out(unit="rad/s", help="Largest real part of the poles", required=True)
    poles_z: list[list[float]] = values(
        "pair", "Closed-loop poles of the sampled loop in the z-plane as [re, im] (dimensionless)"
    )
    max_pole_modulus: float = out(
        unit="", help="Largest |z| of the sampled poles: stable iff < 1", required=True
    )
    ways_out: WaysOut | None = section(
        WaysOut, "When unstable: raise Ad or lower Af; null when stable"
    )
    r_max_sampled_robust: float | None = out(
        unit="",
        help="With uncertainty: a proven lower bound of γs/keq over the box, which the "
        "verdict uses; absent (never null) without uncertainty",
    )
    r_max_sampled_attained: float | None = out(
        unit="",
        help="With uncertainty: γs/keq of robust_plant, the smallest found; the minimum over "
        "the box lies between r_max_sampled_robust and this; absent (never null) without",
    )
    robust_plant: RobustPlant | None = section(
        RobustPlant,
        "With uncertainty: the plant of the box attaining r_max_sampled_attained; "
        "absent (never null) without",
        required=False,
    )
    robust_boxes: int | None = out(
        "int", help="With uncertainty: plant boxes searched (count); absent (never null) without"
    )
    robust_converged: bool | None = out(
        "bool",
        help="With uncertainty: whether the gap between the proven bound and the attained "
        "value closed to 2 %; absent (never null) without",
    )

    _OMIT_NONE = frozenset(
        {
            "r_max_sampled_robust",
            "r_max_sampled_attained",
            "robust_plant",
            "robust_boxes",
            "robust_converged",
        }
    )


@dataclass(frozen=True)
class Choice(Section):
    """Which scheme ``auto`` chose, and why."""

    scheme: str = out("str", help="fp or dff", required=True)
    reason: str = out("str", help="Why, in one sentence", required=True)


# -- tune ---------------------------------------------------------------------------------------
#: The fields of a sweep item built when first read (``Section.deferred``).
DEFERRED = ("scaling", "gains", "limits", "stability", "transparency", "active", "solver")


@deferrable(*DEFERRED)
@dataclass
class TuneResult(Section):
    """Outcome of one tuning (and of a sweep item); ``to_dict()`` is the contract's JSON.

    Attributes
    ----------
    status : str
        "optimal", "infeasible", or "error" (sweeps only: the item's input was rejected).
    scheme : str
        "fp" or "dff" (the scheme chosen, also under ``scheme="auto"``).
    kc, keq : float
        Cantilever and environment stiffness (N/m).
    scaling : AppliedScaling
        ``af``, ``ad`` (dimensionless).
    gains : Gains or None
        ``kfp`` (N/m), ``bfp`` (N·s/m), ``gn`` (m/(N·s)); None for DFF or infeasible.
    limits : Limits or None
    stability : Stability or None
    transparency : Transparency or None
    active : list of str
        Constraints binding at the optimum.
    diagnosis : Diagnosis or None
        For "infeasible": what conflicts, the best reachable values, what to relax.
    solver : SolverStats
    dff : DffReport or None
        DFF's verdict (scheme dff, or auto when it looked at DFF).
    choice : Choice or None
        What ``auto`` chose and why.
    message : str or None
        Why a sweep item was rejected (status "error").
    field : str or None
        The path of the rejected field of a sweep item ("kc").
    """

    status: str = out(
        "str",
        help="optimal, infeasible (with a diagnosis), or error (a sweep item whose input was "
        "rejected, with a message)",
        required=True,
    )
    scheme: str = out("str", help="Scheme of the result: fp or dff", required=True)
    kc: float | None = out(
        unit="N/m",
        help="Cantilever stiffness kc; null for a sweep item whose kc is not a number",
        required=True,
    )
    keq: float | None = out(
        unit="N/m",
        help="Environment stiffness keq; null for a rejected sweep item",
        required=True,
    )
    scaling: AppliedScaling | None = section(
        AppliedScaling, "Scaling factors used; null for a rejected sweep item"
    )
    gains: Gains | None = section(
        Gains, "Certified gains; null for DFF, infeasible, or a rejected sweep item"
    )
    limits: Limits | None = section(
        Limits, "Necessary bounds at these gains; null for a rejected sweep item"
    )
    stability: Stability | None = section(
        Stability, "The stability certificate; null for a rejected sweep item"
    )
    transparency: Transparency | None = section(
        Transparency, "Transparency figures; null for a rejected sweep item"
    )
    active: list[str] = values("str", "Constraints binding at the optimum")
    diagnosis: Diagnosis | None = section(
        Diagnosis, "For infeasible: what conflicts, what to relax; null otherwise"
    )
    # never None once built (__post_init__ fills it in): not nullable in the schema
    solver: SolverStats = section(SolverStats, "How it was computed")
    dff: DffReport | None = section(DffReport, "DFF's verdict and ways out", required=False)
    choice: Choice | None = section(Choice, "What auto chose and why", required=False)
    message: str | None = out("str", help="Why a sweep item was rejected (status error)")
    field: str | None = out("str", help="The rejected field of a sweep item (status error)")

    _OMIT_NONE = frozenset({"dff", "choice", "message", "field"})

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.solver is None:
            self.solver = SolverStats()

    @property
    def ok(self) -> bool:
        """Whether the status is "optimal"."""
        return self.status == "optimal"

    @classmethod
    def error(cls, kc: Any, scheme: str, message: str, field: str | None = None) -> TuneResult:
        """An item of a sweep whose input was rejected (status "error")."""
        k = kc if isinstance(kc, int | float) and not isinstance(kc, bool) else None
        return cls(status="error", scheme=scheme, kc=k, keq=None, message=message, field=field)


# -- analyze ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Check(Section):
    """One necessary condition at given gains."""

    value: float | None = out(
        unit="the unit its condition in Checks names",
        help="The quantity checked; null when not finite (none found: the Llewellyn check's "
        "w_c when no condition fails)",
        required=True,
    )
    bound: float | None = out(
        unit="the unit of the value",
        help="Its bound; null when not finite (no bound at these gains)",
        required=True,
    )
    ok: bool = out("bool", help="Whether the condition holds", required=True)


@dataclass(frozen=True)
class Checks(Section):
    """The necessary conditions at given gains (FP) or scaling (DFF)."""

    gn_limit: Check | None = section(Check, "Gn < Gn_lim (m/(N·s))", required=False)
    gn_margin: Check | None = section(Check, "Gn <= margin·Gn_lim (m/(N·s))", required=False)
    bfp_min: Check | None = section(Check, "Bfp > Kfp·Te/2 − Bv (N·s/m)", required=False)
    bfp_max: Check | None = section(Check, "Bfp < Bv(1+δ)/(1−δ) (N·s/m)", required=False)
    kfp_max: Check | None = section(Check, "Kfp < 4Mv/Te² (N/m)", required=False)
    llewellyn: Check | None = section(
        Check, "Llewellyn on the band: value w_c, bound w_max (rad/s)", required=False
    )
    twoport: Check | None = section(
        Check,
        "FP with a delay or an operator damping: the two-port's own poles inside the unit "
        "circle, which Llewellyn's conditions presuppose; value its spectral radius, bound 1 "
        "(dimensionless); ok only where proven (Schur-Cohn in ball arithmetic)",
        required=False,
    )
    routh_hurwitz: Check | None = section(Check, "DFF: R < Rmax (dimensionless)", required=False)
    routh_hurwitz_margin: Check | None = section(
        Check, "DFF: R <= margin·Rmax (dimensionless)", required=False
    )

    _OMIT_NONE = frozenset(
        {
            "gn_limit",
            "gn_margin",
            "bfp_min",
            "bfp_max",
            "kfp_max",
            "llewellyn",
            "twoport",
            "routh_hurwitz",
            "routh_hurwitz_margin",
        }
    )


@dataclass(frozen=True)
class ComplexCurve(Section):
    """A complex curve on a frequency grid (an impedance, N·s/m)."""

    re: list[float | None] = values("float", "Real part; null where not finite", unit="N·s/m")
    im: list[float | None] = values("float", "Imaginary part; null where not finite", unit="N·s/m")
    mag: list[float | None] = values("float", "Magnitude; null where not finite", unit="N·s/m")
    phase_deg: list[float | None] = values("float", "Phase, unwrapped along the grid", unit="°")


@dataclass(frozen=True)
class CurveApprox(Section):
    """Table 1's asymptotes of the felt impedance."""

    contact_low: ComplexCurve = section(ComplexCurve, "In contact, low frequency")
    free_low: ComplexCurve = section(ComplexCurve, "Free motion, low frequency")
    high: ComplexCurve = section(ComplexCurve, "High frequency, Mv·jω")


@dataclass(frozen=True)
class Curves(Section):
    """The curves of an analysis on its frequency grid."""

    w: list[float] = values("float", "Frequencies", unit="rad/s")
    c1: list[float | None] | None = values(
        "float", "Llewellyn's C1 (FP)", unit="m/(N·s)", required=False
    )
    c2: list[float | None] | None = values(
        "float", "Llewellyn's C2 (FP)", unit="m/(N·s)", required=False
    )
    c3: list[float | None] | None = values(
        "float", "Llewellyn's C3 (FP)", unit="m²/(N·s)²", required=False
    )
    zop_contact: ComplexCurve = section(ComplexCurve, "Felt impedance in contact")
    zop_free: ComplexCurve = section(ComplexCurve, "Felt impedance in free motion")
    ideal: ComplexCurve = section(ComplexCurve, "The ideal (Af/Ad)·Ze")
    approx: CurveApprox = section(CurveApprox, "Table 1's asymptotes")

    _OMIT_NONE = frozenset({"c1", "c2", "c3"})


@dataclass
class AnalyzeResult(Section):
    """The report on given gains (FP) or scaling (DFF); ``to_dict()`` is /v1/analyze's JSON."""

    scheme: str = out("str", help="fp or dff", required=True)
    kc: float = out(unit="N/m", help="Cantilever stiffness kc", required=True)
    keq: float = out(unit="N/m", help="Environment stiffness keq", required=True)
    scaling: AppliedScaling = section(AppliedScaling, "Scaling factors used")
    band: list[float] = values("float", "[w_min, w_max]", unit="rad/s")
    gains: Gains | None = section(Gains, "The gains analyzed (null for DFF)")
    limits: Limits = section(Limits, "Necessary bounds")
    checks: Checks = section(Checks, "Each condition checked")
    stability: Stability = section(Stability, "The stability certificate")
    transparency: Transparency = section(Transparency, "Transparency figures")
    curves: Curves = section(Curves, "Curves on a frequency grid")
    dff: DffReport | None = section(DffReport, "DFF's verdict (scheme dff)", required=False)

    _OMIT_NONE = frozenset({"dff"})


# -- pareto -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParetoPoint(Section):
    """One certified tuning on the contact/free-motion front."""

    contact_error: float = out(help="e_c", required=True)
    free_motion_error: float = out(help="e_n", required=True)
    contact_stiffness_ratio: float = out(
        help="Felt/ideal contact stiffness, 1/(1+e_c)", required=True
    )
    free_motion_damping: float = out(
        unit="N·s/m", help="Viscosity felt in free motion", required=True
    )
    gains: Gains = section(Gains, "The gains of the point")
    certified: bool = out("bool", help="Llewellyn certificate on the band", required=True)
    w_c: float | None = out(
        unit="rad/s", help="First Llewellyn failure; null if none below π/Te", required=True
    )
    slope: float | None = out(
        help="d e_c / d e_n along the front, <= 0; null where it is not defined (a front of "
        "one point, or neighbours with the same e_n)",
        required=True,
    )


@dataclass
class ParetoResult(Section):
    """The front from the stiffest contact to the lightest free motion; ``to_dict()`` is JSON."""

    status: str = out(
        "str", help="optimal, or infeasible when no certified gains exist", required=True
    )
    kc: float = out(unit="N/m", help="Cantilever stiffness kc", required=True)
    keq: float = out(unit="N/m", help="Environment stiffness keq", required=True)
    scaling: AppliedScaling = section(AppliedScaling, "Scaling factors used")
    points: list[ParetoPoint] = values(ParetoPoint, "The front's points")
    message: str | None = out(
        "str", help="Why there is no front (infeasible); null when there is one", required=True
    )


# -- simulate -----------------------------------------------------------------------------------
# The simulator's sections are its own (``sim.result``, ``sim.verdict``): one definition.
SimOscillation = Oscillation
SimVerdict = Verdict


@dataclass
class SimulateResult(SimulationResult):
    """A simulated approach-retract; ``to_dict()`` is the contract's JSON (POST /v1/simulate).

    ``sim.SimulationResult`` with the tuning's sections typed (the same fields, in order).
    """

    keq: float = out(unit="N/m", help="Environment stiffness keq of the tuning", required=True)
    scaling: AppliedScaling = section(AppliedScaling, "The scaling factors that ran")
    gains: Gains | None = section(Gains, "The FP gains that ran; null for DFF")
    tune: SimTuning | None = section(
        SimTuning, "The tuning that gave the gains, when one ran; null for given gains and for dff"
    )
    dff: DffReport | None = section(DffReport, "DFF's verdict (scheme dff)", required=False)
