"""The environment: cantilever and Hertz tip-sample contact in series (Eq. 1, 4-5)."""

from __future__ import annotations

from typing import Any

from ._doc import option
from ._validate import ValidationError, check_positive, positive, quantity

__all__ = ["PAPER_CONTACT", "Contact", "equivalent_stiffness", "hertz_stiffness"]


# The tip and the sample are each an elastic solid: the same two properties, the same bounds.
def _young(default: float, of: str) -> Any:
    return positive(default, "Pa", f"Young's modulus of {of}")


def _poisson(default: float, of: str) -> Any:
    return quantity(
        default,
        unit="",
        help=f"Poisson ratio of {of}, in [0, 0.5) for an elastic solid",
        ge=0,
        lt=0.5,
    )


@option
class Contact:
    """Sphere-plane Hertz contact between the tip and the sample."""

    tip_radius: float = positive(10e-9, "m", "Tip radius Rt")
    tip_young: float = _young(150e9, "the tip E1")
    tip_poisson: float = _poisson(0.17, "the tip ν1")
    sample_young: float = _young(69e9, "the sample E2")
    sample_poisson: float = _poisson(0.25, "the sample ν2")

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
        raise ValidationError("contact", f"must be a models.Contact, got {type(contact).__name__}")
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
