"""The environment: cantilever and Hertz tip-sample contact in series (Eq. 1, 4-5)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from ._validate import check_fraction, check_positive

__all__ = ["PAPER_CONTACT", "Contact", "equivalent_stiffness", "hertz_stiffness"]


@dataclass(frozen=True)
class Contact:
    """Sphere-plane Hertz contact between the tip and the sample.

    Parameters
    ----------
    tip_radius : float
        Tip radius Rt (m).
    tip_young : float
        Young's modulus of the tip E1 (Pa).
    tip_poisson : float
        Poisson ratio of the tip ν1 (dimensionless, in [0, 0.5)).
    sample_young : float
        Young's modulus of the sample E2 (Pa).
    sample_poisson : float
        Poisson ratio of the sample ν2 (dimensionless, in [0, 0.5)).

    Raises
    ------
    ValueError
        If a field is out of range; the message names the field.
    """

    tip_radius: float = 10e-9
    tip_young: float = 150e9
    tip_poisson: float = 0.17
    sample_young: float = 69e9
    sample_poisson: float = 0.25

    def __post_init__(self) -> None:
        for f in fields(self):
            name = f.name
            value = getattr(self, name)
            if name.endswith("poisson"):
                v = check_fraction(name, value, closed_low=True)
                if v >= 0.5:
                    raise ValueError(f"{name}: must be < 0.5 for an elastic solid, got {v!r}")
            else:
                v = check_positive(name, value)
            object.__setattr__(self, name, v)

    @property
    def reduced_modulus(self) -> float:
        """K = (4/3)·[(1 − ν1²)/E1 + (1 − ν2²)/E2]⁻¹ (Pa)."""
        compliance = (1.0 - self.tip_poisson**2) / self.tip_young + (
            1.0 - self.sample_poisson**2
        ) / self.sample_young
        return (4.0 / 3.0) / compliance


PAPER_CONTACT = Contact()


def hertz_stiffness(force: float, contact: Contact | None = None) -> float:
    """Contact stiffness ks of a Hertz sphere-plane contact under a load (N/m).

    a³ = Rt·F/K and ks = (3/2)·K·a (Eq. 4-5).

    Parameters
    ----------
    force : float
        Normal load on the contact, F > 0 (N).
    contact : Contact, optional
        Tip and sample; None means the paper's silicon tip on glass.

    Returns
    -------
    float
        ks (N/m).
    """
    f = check_positive("force", force)
    if contact is not None and not isinstance(contact, Contact):
        raise ValueError(f"contact: must be a models.Contact, got {type(contact).__name__}")
    c = PAPER_CONTACT if contact is None else contact
    k = c.reduced_modulus
    a: float = (c.tip_radius * f / k) ** (1.0 / 3.0)
    return 1.5 * k * a


def equivalent_stiffness(kc: float, ks: float | None = None) -> float:
    """Stiffness of the cantilever and the contact in series, 1/keq = 1/kc + 1/ks (N/m).

    Parameters
    ----------
    kc : float
        Cantilever stiffness (N/m).
    ks : float, optional
        Contact stiffness (N/m); None means a rigid contact, keq = kc (the paper's worst case
        for stability).

    Returns
    -------
    float
        keq (N/m).
    """
    k = check_positive("kc", kc)
    if ks is None:
        return k
    s = check_positive("ks", ks)
    # 1/(1/k + 1/s): no overflow of k·s nor underflow to 0 at extreme magnitudes.
    return 1.0 / (1.0 / k + 1.0 / s)
