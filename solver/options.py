"""The tuning request: options as frozen dataclasses, built from the contract's dicts.

Each option of ``solver.tune`` takes the contract's dict (missing fields take their defaults,
unknown fields are rejected) or the dataclass itself. Errors are ``ValueError`` whose message
starts with the field's path, e.g. ``"scaling.af: must be > 0, got -1.0"``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from typing import Any, TypeVar

from ..models import Contact, Plant, equivalent_stiffness, hertz_stiffness, scale_factors
from ..models._validate import check_positive

__all__ = [
    "SCHEMES",
    "Band",
    "ContactSpec",
    "Requirements",
    "Scaling",
    "TuneOptions",
    "Weights",
    "coerce",
    "coerce_plant",
]

SCHEMES = ("fp", "dff", "auto")
#: Upper bound on grid sizes a request may ask for (memory and time stay bounded).
MAX_BAND_POINTS = 5000

T = TypeVar("T")


@dataclass(frozen=True)
class ContactSpec:
    """Hertz tip-sample contact in series with the cantilever.

    Parameters
    ----------
    force : float
        Normal load on the contact (N).
    tip_radius : float
        Tip radius (m).
    tip_young, sample_young : float
        Young's moduli of tip and sample (Pa).
    tip_poisson, sample_poisson : float
        Poisson ratios of tip and sample (dimensionless).
    """

    force: float = 10e-9
    tip_radius: float = 10e-9
    tip_young: float = 150e9
    tip_poisson: float = 0.17
    sample_young: float = 69e9
    sample_poisson: float = 0.25

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", check_positive("force", self.force))
        self.contact()  # validates the material fields, naming the one that is wrong

    def contact(self) -> Contact:
        """The material description as a ``models.Contact``."""
        d = asdict(self)
        d.pop("force")
        return Contact(**d)

    def stiffness(self) -> float:
        """Hertz contact stiffness ks at ``force`` (N/m)."""
        return hertz_stiffness(self.force, self.contact())


@dataclass(frozen=True)
class Scaling:
    """Force and motion scaling, given or derived from the operator's needs.

    Parameters
    ----------
    af : float, optional
        Force amplification (dimensionless); None derives it as felt_force/(kc·deflection).
    ad : float, optional
        Motion reduction (dimensionless); None derives it as master_range/slave_range.
    felt_force : float
        Force the operator should feel (N).
    deflection : float
        Cantilever deflection that should produce it (m).
    master_range : float
        Motion range of the haptic handle (m).
    slave_range : float
        Motion range of the nanotranslator (m).
    """

    af: float | None = None
    ad: float | None = None
    felt_force: float = 5.0
    deflection: float = 5e-7
    master_range: float = 0.25
    slave_range: float = 5e-6

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None or f.name not in ("af", "ad"):
                object.__setattr__(self, f.name, check_positive(f.name, v))

    def resolve(self, kc: float) -> tuple[float, float]:
        """Return (af, ad) for the cantilever stiffness ``kc`` (N/m)."""
        try:
            af0, ad0 = scale_factors(
                kc, self.felt_force, self.deflection, self.master_range, self.slave_range
            )
        except ValueError as e:
            msg = str(e)
            raise ValueError(msg if msg.startswith("kc") else f"scaling.{msg}") from None
        af = af0 if self.af is None else self.af
        ad = ad0 if self.ad is None else self.ad
        if not math.isfinite(af) or not math.isfinite(ad) or af <= 0 or ad <= 0:
            name, value = ("af", af) if not (math.isfinite(af) and af > 0) else ("ad", ad)
            raise ValueError(
                f"scaling.{name}: derived from the operator's needs it is {value!r}; "
                "give it, or other felt_force/deflection/ranges"
            )
        return af, ad


@dataclass(frozen=True)
class Band:
    """Frequency band on which Llewellyn's conditions must hold.

    Parameters
    ----------
    w_min : float
        Lowest frequency, > 0 (rad/s); C(z) has a pole at ω = 0.
    w_max : float
        Highest frequency (rad/s); must lie below the Nyquist frequency π/Te.
    points : int
        Logarithmic grid size of the optimizer (the certificate uses 20× more).
    """

    w_min: float = 0.01
    w_max: float = 35.0
    points: int = 400

    def __post_init__(self) -> None:
        lo = check_positive("w_min", self.w_min)
        hi = check_positive("w_max", self.w_max)
        if lo >= hi:
            raise ValueError(f"w_min: must be < w_max = {hi!r} rad/s, got {lo!r}")
        if isinstance(self.points, bool) or not isinstance(self.points, numbers.Real):
            raise ValueError(f"points: must be an integer, got {self.points!r}")
        if float(self.points) != int(self.points):
            raise ValueError(f"points: must be an integer, got {self.points!r}")
        n = int(self.points)
        if not 2 <= n <= MAX_BAND_POINTS:
            raise ValueError(f"points: must be in [2, {MAX_BAND_POINTS}], got {n}")
        object.__setattr__(self, "w_min", lo)
        object.__setattr__(self, "w_max", hi)
        object.__setattr__(self, "points", n)

    def check_plant(self, plant: Plant) -> None:
        """Raise ``ValueError`` if the band reaches the Nyquist frequency of ``plant``."""
        if self.w_max >= plant.nyquist:
            raise ValueError(
                f"band.w_max: must be below the Nyquist frequency pi/te = "
                f"{plant.nyquist:.6g} rad/s, got {self.w_max!r}"
            )


@dataclass(frozen=True)
class Weights:
    """Weights of the FP objective J = w_c·e_c + w_n·e_n + w_b·e_b (dimensionless, >= 0).

    Parameters
    ----------
    contact : float
        Weight of the contact error e_c = s/Kfp.
    free_motion : float
        Weight of the free-motion error e_n = Af/(Ad·Gn·Bv).
    damping : float
        Weight of the damping error e_b = Bfp/Bv.
    """

    contact: float = 1.0
    free_motion: float = 1.0
    damping: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(
                self, f.name, check_positive(f.name, getattr(self, f.name), allow_zero=True)
            )
        if self.contact == 0.0 and self.free_motion == 0.0:
            # Without either the objective has no reason to keep any gain finite.
            raise ValueError("contact: contact and free_motion weights cannot both be 0")


@dataclass(frozen=True)
class Requirements:
    """Hard limits on the transparency of the tuned coupling (None: no limit).

    Parameters
    ----------
    contact_stiffness_ratio : float, optional
        Felt/ideal contact stiffness at low frequency must be at least this (in (0, 1)).
    free_motion_damping : float, optional
        Viscosity felt in free motion, Af/(Ad·Gn) + Bv, must be at most this (N·s/m).
    """

    contact_stiffness_ratio: float | None = None
    free_motion_damping: float | None = None

    def __post_init__(self) -> None:
        r = self.contact_stiffness_ratio
        if r is not None:
            r = check_positive("contact_stiffness_ratio", r)
            if r >= 1.0:
                raise ValueError(
                    f"contact_stiffness_ratio: must be < 1 (1 needs an infinite Kfp), got {r!r}"
                )
            object.__setattr__(self, "contact_stiffness_ratio", r)
        d = self.free_motion_damping
        if d is not None:
            object.__setattr__(
                self, "free_motion_damping", check_positive("free_motion_damping", d)
            )

    @property
    def any(self) -> bool:
        """Whether any requirement is set."""
        return self.contact_stiffness_ratio is not None or self.free_motion_damping is not None


def _prefixed(name: str, err: ValueError) -> ValueError:
    msg = str(err)
    return ValueError(msg if msg.startswith(name + ".") else f"{name}.{msg}")


def coerce(cls: type[T], value: Any, name: str) -> T:
    """Build option ``cls`` from None, an instance, or a mapping; errors name ``name.field``.

    Parameters
    ----------
    cls : type
        One of the option dataclasses.
    value : None, cls or Mapping
        The option as given by the caller.
    name : str
        The option's name in the contract ("scaling", "band", ...).

    Returns
    -------
    cls
        The validated option.
    """
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"{name}: must be an object, got {type(value).__name__}")
    assert is_dataclass(cls)
    known = {f.name for f in fields(cls)}
    for key in value:
        if key not in known:
            raise ValueError(f"{name}.{key}: unknown field (allowed: {', '.join(sorted(known))})")
    try:
        return cls(**dict(value))
    except ValueError as e:
        raise _prefixed(name, e) from None
    except TypeError as e:
        raise ValueError(f"{name}: {e}") from None


def coerce_plant(value: Any) -> Plant:
    """Build a ``models.Plant`` from None, a Plant or the contract's dict."""
    return coerce(Plant, value, "plant")


def _coerce_contact(value: Any) -> ContactSpec | None:
    return None if value is None else coerce(ContactSpec, value, "contact")


@dataclass(frozen=True)
class TuneOptions:
    """Every option of a tuning, validated; ``kc`` separate so a sweep shares one of these.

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
    """

    scheme: str = "fp"
    plant: Plant = field(default_factory=Plant)
    contact: ContactSpec | None = None
    scaling: Scaling = field(default_factory=Scaling)
    band: Band = field(default_factory=Band)
    margin: float = 0.9
    weights: Weights = field(default_factory=Weights)
    requirements: Requirements = field(default_factory=Requirements)

    @classmethod
    def build(
        cls,
        *,
        scheme: str = "fp",
        plant: Any = None,
        contact: Any = None,
        scaling: Any = None,
        band: Any = None,
        margin: float = 0.9,
        weights: Any = None,
        requirements: Any = None,
    ) -> TuneOptions:
        """Validate the options of ``solver.tune`` (dicts or dataclasses)."""
        if scheme not in SCHEMES:
            raise ValueError(f"scheme: must be one of {', '.join(SCHEMES)}, got {scheme!r}")
        p = coerce_plant(plant)
        if not 0.0 < p.delta < 1.0 or not math.isfinite(4.0 * p.mv / p.te**2):
            # exp(−Bv·Te/Mv) rounds to 1 or 0: the bounds of Table 2 are 0/0 or infinite.
            raise ValueError(
                f"plant.te: Bv·Te/Mv = {p.bv * p.te / p.mv:.3g} is out of the range a sampled "
                "coupling can have"
            )
        b = coerce(Band, band, "band")
        b.check_plant(p)
        m = check_positive("margin", margin)
        if m >= 1.0:
            raise ValueError(f"margin: must be in (0, 1), got {m!r}")
        w = coerce(Weights, weights, "weights")
        req = coerce(Requirements, requirements, "requirements")
        if w.contact == 0.0 and req.contact_stiffness_ratio is None:
            # Nothing would then keep Kfp from 0: no contact stiffness felt at all, and the
            # optimum is not attained. A floor on the felt stiffness makes it well posed.
            raise ValueError(
                "weights.contact: must be > 0 unless requirements.contact_stiffness_ratio is "
                "set (with no weight on contact the optimum drives Kfp to 0)"
            )
        return cls(
            scheme=scheme,
            plant=p,
            contact=_coerce_contact(contact),
            scaling=coerce(Scaling, scaling, "scaling"),
            band=b,
            margin=m,
            weights=w,
            requirements=req,
        )

    def keq(self, kc: float) -> float:
        """Environment stiffness for cantilever ``kc`` (N/m): kc, or kc in series with Hertz ks."""
        k = check_kc(kc)
        return equivalent_stiffness(k, None if self.contact is None else self.contact.stiffness())


def check_kc(kc: Any) -> float:
    """Validate a cantilever stiffness (N/m)."""
    if isinstance(kc, bool):
        raise ValueError(f"kc: must be a real number, got {kc!r}")
    v = check_positive("kc", kc)
    if not math.isfinite(v):  # pragma: no cover - check_positive already rejects inf
        raise ValueError("kc: must be finite")
    return v
