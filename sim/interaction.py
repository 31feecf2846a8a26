"""The tip-sample interaction: van der Waals pull-in, DMT contact with adhesion, pull-off.

The cantilever is a quasi-static spring kc: its first flexural resonance (10-300 kHz for
contact-mode levers of 0.05-50 N/m) lies two to three decades above everything the loop can
excite (the sampling rate 1/Te = 200 Hz, the nanotranslator's poles 1/(2πτ) = 120 and 280 Hz,
the haptic band of a few Hz). Within one sample it rings ≥ 50 periods and, in air, decays in
a few milliseconds, so at each sample the tip sits at an equilibrium of
kc·(zt − zb) = F(zt): zb is the height of the cantilever's base above the sample, zt the
tip's, and the photodiode reads Fe = kc·(zt − zb), the deflection times kc (Eq. 1).

Axis and signs: every position and force is along the vertical, positive away from the
sample; a repulsive force is positive (the paper's plots: pressing is positive, adhesion
and the pull-off negative).

Law "dmt" (the default): the tip is a sphere of radius R facing a plane.
- Out of contact (h = zt > a0): Hamaker's sphere-plane attraction
  F(h) = −2HR³/(3h²(h + 2R)²) (→ −HR/(6h²) near the surface), H the Hamaker constant.
  The equilibrium is stable while dF/dh < kc. Where the attraction's gradient reaches kc
  (at h*, if h* > a0) the equilibrium vanishes and the tip snaps onto the sample: pull-in.
  A cantilever stiffer than the largest gradient (at h = a0) meets the surface at h = a0.
- In contact (indentation δ = a0 − h ≥ 0): DMT, a Hertz sphere-plane contact with the
  contact's materials (``models.Contact``: K = (4/3)E*, F = K·√R·δ^{3/2}, local stiffness
  (3/2)K·a = ``models.hertz_stiffness``) shifted by the adhesion force:
  F = K·√R·δ^{3/2} − F_ad. The contact holds while an equilibrium with δ ≥ 0 exists,
  i.e. until the cantilever pulls with F_ad: pull-off, where the tip jumps back to the
  non-contact branch. F_ad is the pull-off force; by default DMT's own, the attraction at
  contact F(a0) ≈ HR/(6a0²) (= 4πRγ with γ = H/(24πa0²)); on the real rig humidity and the
  capillary meniscus dominate it, so it can be set directly (the paper felt 1.08 µN at
  kc = 2.4 N/m, Fig. 8, and 10 nN at 0.05 N/m, Figs. 10 and 16).
- The two branches overlap: the tip's branch is tracked (hysteresis). Switches are
  detected at the samples, the instants the sensor reads; an excursion across a threshold
  and back within one sample (5 ms) is not seen.

Law "linear": the environment of the paper's analysis, a Kelvin-Voigt sample (stiffness ks,
damping bs, and a mass ms moving with the tip: a mass-spring-damper, every coefficient
≥ 0; ks null: rigid, so keq = kc) in series with the cantilever, engaged when the tip
first reaches the sample and bonded from then on (no adhesion, no pull-off): with the gap 0
the loop is linear and time-invariant throughout.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ..models import Contact
from ..models._validate import ValidationError, nonnegative, positive, quantity, validate

__all__ = ["LAWS", "Interaction", "TipSample", "vdw_force", "vdw_gradient"]

LAWS = ("dmt", "linear")


def _material(name: str) -> Any:
    """Field ``name`` declared as ``models.Contact``'s, with its own command-line flag.

    (A simulation request has both the tuning's contact and these: "--interaction-tip-radius"
    keeps the two apart.)
    """
    f = next(f for f in dataclasses.fields(Contact) if f.name == name)
    spec = dataclasses.replace(f.metadata["spec"], flag="--interaction-" + name.replace("_", "-"))
    return dataclasses.field(default=f.default, metadata={"spec": spec})


@dataclass(frozen=True)
class Interaction:
    """The tip-sample interaction of an experiment (see the module's description).

    Parameters
    ----------
    law : {"dmt", "linear"}
        "dmt": van der Waals pull-in, DMT contact with adhesion, pull-off; "linear": a
        bonded Kelvin-Voigt sample, the linear environment of the paper's analysis.
    hamaker : float
        Hamaker constant H of the tip-sample pair (J); ~1e-19 J for silicon on glass in air.
    intermolecular_distance : float
        Contact distance a0 (m): the gap at which the surfaces touch (0.165 nm, the cut-off
        distance that relates H to the surface energy).
    pull_off : float or None
        Adhesion force in contact F_ad (N), felt as the pull-off; None: DMT's, F(a0).
    tip_radius, tip_young, tip_poisson, sample_young, sample_poisson : float
        The tip's and sample's materials (m, Pa, dimensionless), as ``models.Contact``.
    sample_stiffness : float or None
        Law "linear": stiffness of the sample ks (N/m); None: rigid (keq = kc).
    sample_damping : float
        Law "linear": damping of the sample bs (N·s/m).
    sample_mass : float
        Law "linear": mass of the sample ms (kg) on its spring and damper, moving with the
        tip; 0: massless (needs ``sample_stiffness``).
    """

    law: str = quantity(
        "dmt",
        unit="",
        kind="str",
        help="Tip-sample law: dmt (van der Waals pull-in, DMT contact with adhesion, "
        "pull-off) or linear (a bonded spring-damper sample, the paper's linear environment)",
        choices=LAWS,
    )
    hamaker: float = positive(1e-19, "J", "Hamaker constant of the tip-sample pair")
    intermolecular_distance: float = positive(
        0.165e-9, "m", "Contact distance a0: the gap at which tip and sample touch"
    )
    pull_off: float | None = positive(
        None,
        "N",
        "Adhesion force in contact, felt as the pull-off (humidity dominates it on the "
        "rig: 1.08e-6 at kc 2.4, 1e-8 at kc 0.05); null: DMT's, the attraction at contact",
        nullable=True,
    )
    tip_radius: float = _material("tip_radius")
    tip_young: float = _material("tip_young")
    tip_poisson: float = _material("tip_poisson")
    sample_young: float = _material("sample_young")
    sample_poisson: float = _material("sample_poisson")
    sample_stiffness: float | None = positive(
        None,
        "N/m",
        "Law linear: stiffness of the sample in series with the cantilever; null: rigid (keq = kc)",
        nullable=True,
    )
    sample_damping: float = nonnegative(0.0, "N·s/m", "Law linear: damping of the sample")
    sample_mass: float = nonnegative(
        0.0,
        "kg",
        "Law linear: mass of the sample moving behind the cantilever (needs "
        "sample_stiffness); 0: massless",
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.intermolecular_distance >= self.tip_radius:
            raise ValidationError(
                "intermolecular_distance",
                f"must be < tip_radius = {self.tip_radius!r} m, got "
                f"{self.intermolecular_distance!r}",
            )
        if self.sample_mass > 0.0 and self.sample_stiffness is None:
            raise ValidationError(
                "sample_mass", "needs sample_stiffness: a rigid sample has no mass that moves"
            )

    def contact(self) -> Contact:
        """The materials as a ``models.Contact``."""
        return Contact(
            self.tip_radius,
            self.tip_young,
            self.tip_poisson,
            self.sample_young,
            self.sample_poisson,
        )

    def adhesion(self) -> float:
        """Adhesion force in contact F_ad (N): ``pull_off``, or DMT's F(a0)."""
        if self.pull_off is not None:
            return self.pull_off
        return -vdw_force(self.intermolecular_distance, self.hamaker, self.tip_radius)


def vdw_force(h: float, hamaker: float, radius: float) -> float:
    """Hamaker's sphere-plane van der Waals force at gap ``h`` (N, negative: attractive).

    F(h) = −2HR³/(3h²(h + 2R)²).

    Parameters
    ----------
    h : float
        Tip-sample gap (m), > 0.
    hamaker : float
        Hamaker constant H (J).
    radius : float
        Tip radius R (m).

    Returns
    -------
    float
        The force on the tip (N).
    """
    return -2.0 * hamaker * radius**3 / (3.0 * h * h * (h + 2.0 * radius) ** 2)


def vdw_gradient(h: float, hamaker: float, radius: float) -> float:
    """dF/dh of ``vdw_force`` (N/m, positive): 8HR³(h + R)/(3h³(h + 2R)³)."""
    return 8.0 * hamaker * radius**3 * (h + radius) / (3.0 * h**3 * (h + 2.0 * radius) ** 3)


class TipSample:
    """Quasi-static tip-sample equilibrium with branch tracking (law "dmt").

    Parameters
    ----------
    interaction : Interaction
        Its law must be "dmt".
    kc : float
        Cantilever stiffness (N/m).
    zb : float
        Initial height of the cantilever's base above the sample (m): the gap of an
        undeflected cantilever.

    Attributes
    ----------
    contact : bool
        The branch: True once pulled in, until pulled off.
    zb_snap : float
        Base height at which the tip snaps in (m).
    zb_release : float
        Base height beyond which the contact cannot hold (m): a0 + F_ad/kc.

    Raises
    ------
    ValidationError
        ``pull_off`` too small for the contact to hold right after pull-in.
    """

    def __init__(self, interaction: Interaction, kc: float, zb: float) -> None:
        c = interaction.contact()
        self.kc = kc
        self.h_ = interaction.hamaker
        self.r = interaction.tip_radius
        self.a0 = interaction.intermolecular_distance
        self.k_hertz = c.reduced_modulus * math.sqrt(self.r)  # F = k_hertz·δ^{3/2}
        self.f_ad = interaction.adhesion()
        a0 = self.a0
        # Where the non-contact equilibrium vanishes: dF/dh = kc at h* (bisection on the
        # monotone gradient), or the surface itself for a cantilever stiffer than F'(a0).
        if vdw_gradient(a0, self.h_, self.r) <= kc:
            h_star = a0
        else:
            lo, hi = a0, self.r
            while vdw_gradient(hi, self.h_, self.r) > kc:
                hi *= 2.0
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                if vdw_gradient(mid, self.h_, self.r) > kc:
                    lo = mid
                else:
                    hi = mid
                if hi - lo <= 1e-15 * hi:
                    break
            h_star = hi
        self.h_star = h_star
        self.zb_snap = h_star - vdw_force(h_star, self.h_, self.r) / kc
        self.zb_release = a0 + self.f_ad / kc
        if self.zb_release < self.zb_snap:
            need = kc * (self.zb_snap - a0)
            raise ValidationError(
                "pull_off",
                f"must be at least {need:.4g} N with kc = {kc:g} N/m: with less, the contact "
                "could not hold right after pull-in",
            )
        self.contact = zb <= self.zb_snap
        self._h = max(zb, h_star)  # warm start of the non-contact solve (m)
        self._u = 0.0  # warm start of the contact solve, √δ (√m)
        self.deflection = 0.0
        self.force = 0.0
        self.update(zb)

    def update(self, zb: float) -> str | None:
        """Move the base to height ``zb`` (m); return "pull_in", "pull_off" or None.

        ``force`` (N, the photodiode's kc·deflection) and ``deflection`` (m) are updated.
        """
        event = None
        if self.contact:
            if zb > self.zb_release:
                self.contact = False
                event = "pull_off"
                self._h = max(zb, self.h_star)
        elif zb <= self.zb_snap:
            self.contact = True
            event = "pull_in"
            self._u = 0.0
        if self.contact:
            self._contact(zb)
        else:
            self._free(zb)
        return event

    def _contact(self, zb: float) -> None:
        # k_hertz·u³ + kc·u² = c with u = √δ ≥ 0: monotone and convex, so Newton from a
        # point at or right of the root converges monotonically.
        kc, kh = self.kc, self.k_hertz
        c = self.f_ad + kc * (self.a0 - zb)
        if c <= 0.0:  # at the release point exactly
            u = 0.0
        else:
            u = self._u
            f = (kh * u + kc) * u * u - c
            if f < 0.0:
                # Left of the root: jump to an upper bound (each term alone reaches c).
                u = min(math.sqrt(c / kc), (c / kh) ** (1.0 / 3.0))
            for _ in range(60):
                f = (kh * u + kc) * u * u - c
                df = (3.0 * kh * u + 2.0 * kc) * u
                if df <= 0.0:
                    break
                step = f / df
                u -= step
                if step <= 4e-16 * u:
                    break
        self._u = u
        delta = u * u
        self.deflection = self.a0 - delta - zb
        self.force = kh * delta * u - self.f_ad

    def _free(self, zb: float) -> None:
        # kc·(h − zb) = F(h) on the stable branch h > h*: g(h) = kc(h − zb) − F(h) is
        # increasing there (g' = kc − F'(h) > 0), g(h*) < 0 < g(zb). Newton, kept inside the
        # bracket [lo, hi] (bisection when it would leave it).
        kc, hm, r = self.kc, self.h_, self.r
        lo, hi = self.h_star, zb
        h = min(max(self._h, lo), hi)
        for _ in range(200):
            g = kc * (h - zb) - vdw_force(h, hm, r)
            if g > 0.0:
                hi = h
            else:
                lo = h
            dg = kc - vdw_gradient(h, hm, r)
            nxt = h - g / dg if dg > 0.0 else 0.5 * (lo + hi)
            if not lo <= nxt <= hi:
                nxt = 0.5 * (lo + hi)
            done = abs(nxt - h) <= 4e-16 * h
            h = nxt
            if done or hi - lo <= 4e-16 * hi:
                break
        self._h = h
        # F(h)/kc, not h − zb: far from the sample the deflection is many decades below h.
        self.force = vdw_force(h, hm, r)
        self.deflection = self.force / kc
