"""The tuning request: options as frozen dataclasses, built from the contract's dicts.

Each option of ``solver.tune`` takes the contract's dict (missing fields take their defaults,
unknown fields are rejected) or the dataclass itself. Errors are ``ValueError`` whose message
starts with the field's path, e.g. ``"scaling.af: must be > 0, got -1.0"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any, TypeVar

import numpy as np

from ..models import (
    Contact,
    Plant,
    Uncertainty,
    equivalent_stiffness,
    hertz_stiffness,
    scale_factors,
)
from ..models._doc import option
from ..models._validate import (
    Spec,
    ValidationError,
    check_positives,
    from_mapping,
    group,
    nonnegative,
    positive,
    quantity,
    same_as,
    specs,
    validate,
)
from ..models.scaling import OperatorNeeds, factors_of
from ._section import Section

__all__ = [
    "KC",
    "MARGIN",
    "MAX_SWEEP",
    "SCHEME",
    "SCHEMES",
    "Band",
    "ContactSpec",
    "Gains",
    "KcRange",
    "Requirements",
    "Scaling",
    "TuneOptions",
    "Weights",
    "check_kc",
    "coerce",
    "coerce_gains",
    "coerce_plant",
    "kc_values",
]

SCHEMES = ("fp", "dff", "auto")
#: Upper bound on grid sizes a request may ask for (memory and time stay bounded).
MAX_BAND_POINTS = 5000

T = TypeVar("T")


@option
class ContactSpec:
    """Hertz tip-sample contact in series with the cantilever."""

    force: float = positive(10e-9, "N", "Normal load on the contact Fe", flag="--contact-force")
    tip_radius: float = same_as(Contact, "tip_radius")
    tip_young: float = same_as(Contact, "tip_young")
    tip_poisson: float = same_as(Contact, "tip_poisson")
    sample_young: float = same_as(Contact, "sample_young")
    sample_poisson: float = same_as(Contact, "sample_poisson")

    def contact(self) -> Contact:
        """The material description as a ``models.Contact``."""
        d = asdict(self)
        d.pop("force")
        return Contact(**d)

    def stiffness(self) -> float:
        """Hertz contact stiffness ks at ``force`` (N/m)."""
        return hertz_stiffness(self.force, self.contact())


def _factor(help: str) -> Any:
    """A scaling factor (dimensionless, > 0); null: derived from the operator's needs."""
    return positive(None, "", help, nullable=True)


@option
class Scaling:
    """Force and motion scaling, given or derived from the operator's needs."""

    af: float | None = _factor(
        "Force amplification Af; when not given (null): felt_force/(kc·deflection)"
    )
    ad: float | None = _factor(
        "Motion reduction Ad; when not given (null): master_range/slave_range"
    )
    felt_force: float = same_as(OperatorNeeds, "felt_force")
    deflection: float = same_as(OperatorNeeds, "deflection")
    master_range: float = same_as(OperatorNeeds, "master_range")
    slave_range: float = same_as(OperatorNeeds, "slave_range")

    def resolve(self, kc: float) -> tuple[float, float]:
        """Return (af, ad) for the cantilever stiffness ``kc`` (N/m)."""
        try:
            af0, ad0 = scale_factors(
                kc, self.felt_force, self.deflection, self.master_range, self.slave_range
            )
        except ValidationError as e:
            raise (e if e.field == "kc" else e.within("scaling")) from None
        return self._pick(af0, ad0)

    def resolver(self) -> Callable[[float], tuple[float, float]]:
        """``resolve`` for many kc (each already checked by ``check_kc``): the operator's
        needs are checked once, not per kc; the answers and errors are ``resolve``'s."""
        needs = self._needs()
        if needs is None:
            return self.resolve  # each kc then fails as resolve says

        def one(kc: float) -> tuple[float, float]:
            try:
                af0, ad0 = factors_of(kc, *needs)
            except ValidationError as e:
                raise (e if e.field == "kc" else e.within("scaling")) from None
            return self._pick(af0, ad0)

        return one

    def resolve_many(self, kcs: list[float]) -> tuple[list[float], list[float]] | None:
        """``resolve`` of many kc, each a float already checked by ``check_kc``: the same
        (af, ad) element by element (IEEE × and /, as ``factors_of``), or None where any kc
        would raise (resolve those one by one for their errors)."""
        needs = self._needs()
        if needs is None:
            return None
        f, d, m, s = needs
        ad0 = m / s
        # An overflowing kc·deflection is an error of that kc (factors_of's): no warning here.
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            kd = np.asarray(kcs, dtype=np.float64) * d
            af0 = f / kd
        # factors_of's and _pick's checks, all at once.
        if not (
            math.isfinite(ad0)
            and ad0 > 0
            and bool(((kd > 0.0) & (kd < math.inf) & np.isfinite(af0) & (af0 > 0)).all())
        ):
            return None
        n = len(kcs)
        af = af0.tolist() if self.af is None else [self.af] * n
        ad = [ad0 if self.ad is None else self.ad] * n
        return af, ad

    def _needs(self) -> tuple[float, ...] | None:
        """The operator's needs checked > 0 (``factors_of``'s order), None if one is not."""
        try:
            return check_positives(
                felt_force=self.felt_force,
                deflection=self.deflection,
                master_range=self.master_range,
                slave_range=self.slave_range,
            )
        except ValidationError:
            return None

    def _pick(self, af0: float, ad0: float) -> tuple[float, float]:
        """(af, ad): the given factors, else those derived from the needs (af0, ad0)."""
        af = af0 if self.af is None else self.af
        ad = ad0 if self.ad is None else self.ad
        if not math.isfinite(af) or not math.isfinite(ad) or af <= 0 or ad <= 0:
            name, value = ("af", af) if not (math.isfinite(af) and af > 0) else ("ad", ad)
            raise ValidationError(
                f"scaling.{name}",
                f"derived from the operator's needs it is {value!r}; "
                "give it, or other felt_force/deflection/ranges",
            )
        return af, ad


@option
class Band:
    """Frequency band on which Llewellyn's conditions must hold."""

    w_min: float = positive(
        0.01, "rad/s", "Lowest frequency of the band, > 0 (C(z) has a pole at 0) and < w_max"
    )
    w_max: float = positive(
        35.0, "rad/s", "Highest frequency of the band, below the Nyquist frequency π/Te"
    )
    points: int = quantity(
        400,
        unit="",
        kind="int",
        help="Points of a logarithmic grid on the band (count); the certificate is exact, so "
        "tunings do not depend on it (kept for the v1 contract)",
        ge=2,
        le=MAX_BAND_POINTS,
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.w_min >= self.w_max:
            raise ValidationError(
                "w_min", f"must be < w_max = {self.w_max!r} rad/s, got {self.w_min!r}"
            )

    def check_plant(self, plant: Plant) -> None:
        """Raise ``ValidationError`` if the band reaches the Nyquist frequency of ``plant``."""
        if self.w_max >= plant.nyquist:
            raise ValidationError(
                "band.w_max",
                f"must be below the Nyquist frequency pi/te = {plant.nyquist:.6g} rad/s, "
                f"got {self.w_max!r}",
            )


#: Least non-zero weight (dimensionless): below it a weight is a typo, not a preference.
MIN_WEIGHT = 1e-9


def _weight(default: float, help: str, flag: str) -> Any:
    """A weight of the objective: dimensionless, >= 0, 0 (off) or at least ``MIN_WEIGHT``."""
    return quantity(default, unit="", help=help, ge=0, flag=flag, off_below=MIN_WEIGHT)


@option
class Weights:
    """Weights of the FP objective J = w_c·e_c + w_n·e_n + w_b·e_b (dimensionless, >= 0)."""

    contact: float = _weight(
        1.0,
        "Weight of the contact error e_c = s/Kfp; 0 only with "
        "requirements.contact_stiffness_ratio set",
        "--weight-contact",
    )
    free_motion: float = _weight(
        1.0, "Weight of the free-motion error e_n = Af/(Ad·Gn·Bv)", "--weight-free-motion"
    )
    damping: float = _weight(0.0, "Weight of the damping error e_b = Bfp/Bv", "--weight-damping")

    def __post_init__(self) -> None:
        validate(self)
        if self.contact == 0.0 and self.free_motion == 0.0:
            # Without either the objective has no reason to keep any gain finite.
            raise ValidationError("contact", "contact and free_motion weights cannot both be 0")


@option
class Requirements:
    """Hard limits on the transparency of the tuned coupling (None: no limit)."""

    contact_stiffness_ratio: float | None = quantity(
        None,
        unit="",
        help="Felt/ideal contact stiffness at low frequency must be at least this, in (0, 1) "
        "(1 needs an infinite Kfp); null: no limit",
        gt=0,
        lt=1,
        nullable=True,
    )
    free_motion_damping: float | None = positive(
        None,
        "N·s/m",
        "Viscosity felt in free motion Af/(Ad·Gn) + Bv must be at most this; null: no limit",
        nullable=True,
    )

    @property
    def any(self) -> bool:
        """Whether any requirement is set."""
        return self.contact_stiffness_ratio is not None or self.free_motion_damping is not None


def coerce(cls: type[T], value: Any, name: str) -> T:
    """Build option ``cls`` from None, an instance, or a mapping; errors name ``name.field``."""
    return from_mapping(cls, value, name)


def coerce_plant(value: Any) -> Plant:
    """Build a ``models.Plant`` from None, a Plant or the contract's dict."""
    return from_mapping(Plant, value, "plant")


#: The cantilever stiffness of every request (N/m).
KC = Spec("float", "N/m", "Cantilever stiffness kc (the paper's range: 0.01 to 50)", gt=0)


@option
class Gains(Section):
    """Gains of the Force-Position PI coupling (given to analyze, plots and simulate)."""

    kfp: float = positive(None, "N/m", "Integral (stiffness) gain Kfp")
    bfp: float = positive(None, "N·s/m", "Proportional (damping) gain Bfp")
    gn: float = positive(None, "m/(N·s)", "Slave velocity gain Gn")

    def __post_init__(self) -> None:
        for name in ("kfp", "bfp", "gn"):
            if getattr(self, name) is None:
                raise ValidationError(name, "required with the other gains")
        validate(self)


def coerce_gains(value: Any, name: str = "gains") -> Gains:
    """``Gains`` from an instance or a dict {kfp, bfp, gn} (all three required)."""
    if value is None:
        raise ValidationError(name, "required for scheme fp (kfp, bfp and gn)")
    return from_mapping(Gains, value, name)


@dataclass(frozen=True)
class TuneOptions:
    """Every option of a tuning, validated; ``kc`` separate so a sweep shares one of these.

    Each field takes the contract's dict (missing keys: defaults; unknown keys: errors), the
    option object itself, or None (the default). Cross-field rules are checked here too.

    Attributes
    ----------
    scheme : str
        "fp", "dff" or "auto".
    plant : models.Plant
    contact : ContactSpec or None
        None means keq = kc (the paper's worst case).
    scaling : Scaling
    band : Band
    margin : float
        Safety factor in (0, 1): Gn ≤ margin·Gn_lim, and R ≤ margin·Rmax for DFF.
    weights : Weights
    requirements : Requirements
    uncertainty : models.Uncertainty or None
        Intervals of the plant's parameters; None: the nominal plant only.
    operator_damping : float
        Lower bound b on the operator's Re Zh (N·s/m); 0: any passive operator (Llewellyn).
    """

    scheme: str = quantity(
        "fp",
        unit="",
        kind="str",
        help="Coupling scheme: fp (Force-Position), dff (Direct Force Feedback) or auto "
        "(DFF when it is stable at the requested scaling, else FP)",
        choices=SCHEMES,
    )
    plant: Plant = group(Plant, help="Haptic master, nanotranslator and sampling period")
    contact: ContactSpec | None = group(
        ContactSpec,
        help="Hertz tip-sample contact in series with the cantilever; null: keq = kc "
        "(the worst case)",
        nullable=True,
    )
    scaling: Scaling = group(
        Scaling, help="Force and motion scaling, given or derived from the operator's needs"
    )
    band: Band = group(Band, help="Frequency band on which Llewellyn's conditions must hold")
    margin: float = quantity(
        0.9,
        unit="",
        help="Safety factor in (0, 1): Gn <= margin·Gn_lim, R <= margin·Rmax",
        gt=0,
        lt=1,
    )
    weights: Weights = group(Weights, help="Weights of the FP objective")
    requirements: Requirements = group(
        Requirements, help="Hard limits on the transparency of the tuned coupling"
    )
    uncertainty: Uncertainty | None = group(
        Uncertainty,
        help="The plant known within bounds: [min, max] per parameter, each holding the "
        "nominal plant's value; the robust certificate (stability.robust) is proven on the "
        "whole box; null: the nominal plant only",
        nullable=True,
    )
    operator_damping: float = nonnegative(
        0.0,
        "N·s/m",
        "Certify for every operator whose impedance has Re Zh >= this at every frequency "
        "(and every passive environment); 0: any passive operator (Llewellyn's criterion)",
    )

    def __post_init__(self) -> None:
        validate(self)
        p = self.plant
        if not 0.0 < p.delta < 1.0 or not math.isfinite(4.0 * p.mv / p.te**2):
            # exp(−Bv·Te/Mv) rounds to 1 or 0: the bounds of Table 2 are 0/0 or infinite.
            raise ValidationError(
                "plant.te",
                f"Bv·Te/Mv = {p.bv * p.te / p.mv:.3g} is out of the range a sampled "
                "coupling can have",
            )
        self.band.check_plant(p)
        if self.uncertainty is not None:
            try:
                self.uncertainty.check(p, self.band.w_max)
            except ValidationError as e:
                raise e.within("uncertainty") from None
        if self.weights.contact == 0.0 and self.requirements.contact_stiffness_ratio is None:
            # Nothing would then keep Kfp from 0: no contact stiffness felt at all, and the
            # optimum is not attained. A floor on the felt stiffness makes it well posed.
            raise ValidationError(
                "weights.contact",
                "must be > 0 unless requirements.contact_stiffness_ratio is set (with no "
                "weight on contact the optimum drives Kfp to 0)",
            )

    @classmethod
    def build(cls, **options: Any) -> TuneOptions:
        """Validate the options of ``solver.tune`` (dicts or option objects, None: default)."""
        known = specs(cls)
        for key in options:
            if key not in known:
                raise ValidationError(key, f"unknown option (allowed: {', '.join(known)})")
        given = {k: v for k, v in options.items() if v is not None or known[k].nullable}
        return cls(**given)

    @classmethod
    def pick(cls, arguments: Mapping[str, Any]) -> TuneOptions:
        """``build`` from the options among ``arguments`` (an engine function's keywords, as
        ``requests.takes`` passes them: its other fields, such as ``gains`` or ``points``,
        are left aside), so the options are forwarded by the one list of fields."""
        known = specs(cls)
        return cls.build(**{k: v for k, v in arguments.items() if k in known})

    def keq(self, kc: float) -> float:
        """Environment stiffness for cantilever ``kc`` (N/m): kc, or kc in series with Hertz ks."""
        k = check_kc(kc)
        return equivalent_stiffness(k, None if self.contact is None else self.contact.stiffness())


#: The default scheme and margin, read from the option specs above (the engine functions'
#: signatures take every default from the specs: ``requests.takes``).
SCHEME: str = specs(TuneOptions)["scheme"].default
MARGIN: float = specs(TuneOptions)["margin"].default


def check_kc(kc: Any) -> float:
    """Validate a cantilever stiffness (N/m)."""
    v: float = KC.check("kc", kc)
    return v


#: Most kc values one sweep request may carry through the service (the library takes any).
MAX_SWEEP = 10_000


@option
class KcRange:
    """A grid of cantilever stiffnesses: ``num`` values from ``min`` to ``max``."""

    min: float = positive(None, "N/m", "Smallest kc")
    max: float = positive(None, "N/m", "Largest kc")
    num: int = quantity(None, unit="", kind="int", help="Number of kc values (count)", ge=1)
    spacing: str = quantity(
        "log", unit="", kind="str", help="Spacing of the grid", choices=("log", "linear")
    )

    def __post_init__(self) -> None:
        for name in ("min", "max", "num"):
            if getattr(self, name) is None:
                raise ValidationError(name, "required")
        validate(self)
        if self.min > self.max:
            raise ValidationError("max", f"must be >= min = {self.min!r} N/m, got {self.max!r}")

    def values(self) -> list[float]:
        """The grid's stiffnesses (N/m), its ends exactly ``min`` and ``max``."""
        n, lo, hi = self.num, self.min, self.max
        if n == 1:
            return [lo]
        if self.spacing == "log":
            a, b = math.log(lo), math.log(hi)
            out = [math.exp(a + (b - a) * i / (n - 1)) for i in range(n)]
        else:
            out = [lo + (hi - lo) * i / (n - 1) for i in range(n)]
        out[0], out[-1] = lo, hi
        return out


def kc_values(spec: Any) -> list[Any]:
    """The stiffnesses of a sweep: a ``KcRange`` (or its dict) as its grid, else the items.

    Items are not validated here: a bad one becomes that item's status "error".
    """
    if isinstance(spec, KcRange):
        return spec.values()
    if isinstance(spec, dict):
        return from_mapping(KcRange, spec, "kc").values()
    if isinstance(spec, str | bytes) or not hasattr(spec, "__iter__"):
        raise ValidationError("kc", "must be a list of stiffnesses (N/m) or {min, max, num}")
    return list(spec)
