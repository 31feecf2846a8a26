"""The plant known within bounds: an interval [min, max] per device parameter (SI units).

``Uncertainty`` is the request option ``uncertainty``; ``box`` turns it and the nominal plant
into the parameter box the robust certificate (``models.robust``) proves a coupling on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ._validate import Spec, ValidationError, validate
from .plant import Plant

__all__ = ["PARAMETERS", "Uncertainty"]

#: The plant parameters an uncertainty may bound, in order.
PARAMETERS = ("mv", "bv", "tau1", "tau2", "te")

_UNITS = {"mv": "kg", "bv": "N·s/m", "tau1": "s", "tau2": "s", "te": "s"}
_NAMES = {
    "mv": "mass of the haptic master Mv",
    "bv": "viscous friction of the haptic master Bv",
    "tau1": "first time constant of the nanotranslator τ1",
    "tau2": "second time constant of the nanotranslator τ2",
    "te": "sampling period Te; the band must stay below π/te_max",
}


def _interval(name: str) -> Any:
    spec = Spec(
        "list",
        _UNITS[name],
        f"Interval [min, max] of the {_NAMES[name]}, holding plant.{name}; null: exactly "
        f"plant.{name}",
        item="float",
        gt=0,
        min_items=2,
        max_items=2,
        nullable=True,
        flag=f"--uncertainty-{name}",
    )
    return dataclasses.field(default=None, metadata={"spec": spec})


@dataclass(frozen=True)
class Uncertainty:
    """Intervals of the plant's parameters: every plant in the box must be certified.

    Parameters
    ----------
    mv : [float, float], optional
        Interval of the master's mass (kg).
    bv : [float, float], optional
        Interval of the master's viscous friction (N·s/m).
    tau1, tau2 : [float, float], optional
        Intervals of the nanotranslator's time constants (s).
    te : [float, float], optional
        Interval of the sampling period (s).

    Each is [min, max], 0 < min ≤ max, finite; None means the nominal value exactly.

    Raises
    ------
    ValidationError
        Naming the field (``mv``; the caller prefixes ``uncertainty.``) and the reason.
    """

    mv: list[float] | None = _interval("mv")
    bv: list[float] | None = _interval("bv")
    tau1: list[float] | None = _interval("tau1")
    tau2: list[float] | None = _interval("tau2")
    te: list[float] | None = _interval("te")

    def __post_init__(self) -> None:
        validate(self)
        for name in PARAMETERS:
            iv = getattr(self, name)
            if iv is None:
                continue
            lo, hi = iv
            if lo > hi:
                raise ValidationError(name, f"min must be <= max, got [{lo!r}, {hi!r}]")
            object.__setattr__(self, name, [float(lo), float(hi)])

    def box(self, plant: Plant) -> dict[str, tuple[float, float]]:
        """The parameter box: each interval, or (nominal, nominal) where none is given."""
        out: dict[str, tuple[float, float]] = {}
        for name in PARAMETERS:
            iv = getattr(self, name)
            nominal = float(getattr(plant, name))
            out[name] = (nominal, nominal) if iv is None else (float(iv[0]), float(iv[1]))
        return out

    def check(self, plant: Plant, w_max: float) -> None:
        """Raise ``ValidationError`` unless the nominal plant lies in the box, and the band's
        top ``w_max`` (rad/s) stays below π/te_max.
        """
        for name, (lo, hi) in self.box(plant).items():
            nominal = float(getattr(plant, name))
            if not lo <= nominal <= hi:
                raise ValidationError(
                    name,
                    f"must hold the nominal plant.{name} = {nominal!r}, got [{lo!r}, {hi!r}]",
                )
        te_max = self.box(plant)["te"][1]
        if not w_max < math.pi / te_max:
            raise ValidationError(
                "te",
                f"the band's top w_max = {w_max!r} rad/s must stay below pi/te_max = "
                f"{math.pi / te_max:.6g} rad/s (the Nyquist frequency of the slowest sampling)",
            )
        b = self.box(plant)
        x_hi = b["bv"][1] * b["te"][1] / b["mv"][0]
        x_lo = b["bv"][0] * b["te"][0] / b["mv"][1]
        if not (math.isfinite(x_hi) and math.exp(-x_hi) > 0.0 and math.exp(-x_lo) < 1.0):
            raise ValidationError(
                "bv", "the box reaches Bv·Te/Mv where exp(−Bv·Te/Mv) is 0 or 1 in floating point"
            )

    @property
    def any(self) -> bool:
        """Whether any interval is given."""
        return any(getattr(self, n) is not None for n in PARAMETERS)
