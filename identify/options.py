"""The scalar options of each fit, declared once (``quantity``): the library's keyword
arguments, the service's schema and query parameters, and the command line's flags."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..models._validate import nonnegative, positive, quantity, validate

__all__ = ["DETECTIONS", "CantileverOptions", "MasterOptions", "StageOptions"]


def _nullable(example: Any, **spec: Any) -> Any:
    """A ``quantity`` null by default, with a typical value for the documentation."""
    field = quantity(None, nullable=True, **spec)
    documented = dataclasses.replace(field.metadata["spec"], example=example)
    return dataclasses.field(default=None, metadata={"spec": documented})


@dataclass(frozen=True)
class _Options:
    """Base of the fits' options: every field checked by its spec on construction."""

    def __post_init__(self) -> None:
        validate(self)


#: How the deflection was detected (the thermal method's correction, see ``cantilever``).
DETECTIONS = ("optical_lever", "displacement", "none")


@dataclass(frozen=True)
class MasterOptions(_Options):
    """Options of the haptic master's fit."""

    force_limit: float | None = _nullable(
        5.0,
        unit="N",
        help="The device's force limit: samples at it count as saturated; null infers "
        "the rails from the record",
        gt=0,
    )


@dataclass(frozen=True)
class StageOptions(_Options):
    """Options of the nanotranslator's fit."""

    max_delay: float | None = _nullable(
        0.002,
        unit="s",
        help="Longest dead time tried; null: 20 samples (at most a tenth of the record)",
        ge=0,
    )


@dataclass(frozen=True)
class CantileverOptions(_Options):
    """Options of the cantilever's calibration (thermal noise, then Sader)."""

    temperature: float = positive(295.0, "K", "Temperature of the cantilever")
    invols: float | None = _nullable(
        5e-8,
        unit="m/V",
        help="Inverse optical lever sensitivity InvOLS when the deflection is in V; null: "
        "the deflection is in m",
        gt=0,
    )
    invols_error: float = nonnegative(0.0, "m/V", "Standard uncertainty (1σ) of the InvOLS")
    detection: str = quantity(
        "optical_lever",
        unit="",
        kind="str",
        choices=DETECTIONS,
        help="How the deflection was measured: optical_lever (kc = 0.817·kB·T/<z²>, "
        "Butt & Jaschke), displacement (the tip's true displacement: 0.971·kB·T/<z²>), or "
        "none (a single-mode oscillator: kB·T/<z²>)",
    )
    length: float | None = _nullable(
        2e-4,
        unit="m",
        help="Length of the rectangular lever (Sader); null: no Sader",
        gt=0,
    )
    width: float | None = _nullable(
        3e-5,
        unit="m",
        help="Width of the rectangular lever (Sader); null: no Sader",
        gt=0,
    )
    length_error: float = nonnegative(0.0, "m", "Standard uncertainty (1σ) of the length")
    width_error: float = nonnegative(0.0, "m", "Standard uncertainty (1σ) of the width")
    fluid_density: float = positive(
        1.18, "kg/m³", "Density of the surrounding fluid (air at 295 K, 1 atm)"
    )
    fluid_viscosity: float = positive(
        1.83e-5, "Pa·s", "Dynamic viscosity of the fluid (air at 295 K)"
    )
    f_min: float | None = _nullable(
        5e4,
        unit="Hz",
        help="Low end of the fitted band; null: chosen around the resonance",
        gt=0,
    )
    f_max: float | None = _nullable(
        9e4,
        unit="Hz",
        help="High end of the fitted band; null: chosen around the resonance",
        gt=0,
    )
