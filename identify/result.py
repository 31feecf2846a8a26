"""The answers of the identification, typed once: the service's schema is generated from them.

Every field is declared with a ``Spec`` (kind, unit, help) like the engine's results, so
the JSON (``to_dict()``), the Python objects and the published schema cannot drift apart.
``plant`` and ``uncertainty`` carry only what a record identifies (absent keys take the
tuning's defaults), so ``tune(kc, plant=r.plant, uncertainty=r.uncertainty)`` takes them as
they are.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

from ..models._json import json_ready
from ..models._section import out as section_out
from ..models._section import section, values

__all__ = [
    "CantileverEstimates",
    "CantileverResult",
    "Estimate",
    "Fit",
    "IdentifiedPlant",
    "IdentifiedUncertainty",
    "MasterEstimates",
    "MasterResult",
    "Result",
    "StageEstimates",
    "StageResult",
    "Warning",
]


def out(kind: str = "float", *, required: bool = True, **spec: Any) -> Any:
    """A result field (``models._section.out``: its ``Spec``), required unless told: the
    identification's fields are always present in the JSON but for the plant's parts."""
    return section_out(kind, required=required, **spec)


class Result:
    """Base of the identification's result classes: attributes, ``to_dict()``, mapping reads.

    Fields listed in ``_OMIT_NONE`` are left out of the JSON when None (the parts of a plant
    a record does not identify).
    """

    _OMIT_NONE: ClassVar[frozenset[str]] = frozenset()

    def to_dict(self) -> dict[str, Any]:
        """The contract's JSON (floats, lists, dicts, None)."""
        d: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if v is None and f.name in self._OMIT_NONE:
                continue
            d[f.name] = json_ready(v, _as_dict)
        return d

    def __getitem__(self, key: str) -> Any:
        if key in {f.name for f in dataclasses.fields(self)}:  # type: ignore[arg-type]
            return getattr(self, key)
        raise KeyError(key)


def _as_dict(value: Any) -> Any:
    return value.to_dict() if isinstance(value, Result) else NotImplemented


@dataclass(frozen=True)
class Estimate(Result):
    """A parameter's estimate and its 95 % interval, in the parameter's SI unit."""

    value: float = out(unit="the parameter's SI unit", help="The estimate")
    low: float = out(unit="the parameter's SI unit", help="Low end of the 95 % interval")
    high: float = out(unit="the parameter's SI unit", help="High end of the 95 % interval")

    def pair(self) -> list[float]:
        """[low, high] (the uncertainty block's form)."""
        return [self.low, self.high]


@dataclass(frozen=True)
class Fit(Result):
    """How well the model explains the record."""

    nrmse: float = out(
        help="‖measured − predicted‖/‖measured − its mean‖ (0: perfect; for the cantilever, "
        "of the PSD in the fitted band)"
    )
    whiteness_p: float | None = out(
        required=False,
        help="Ljung-Box p-value that the residuals are white (small: coloured residuals, "
        "which the robust intervals account for); null when undefined",
    )
    samples: int = out("int", help="Samples (or PSD bins) that entered the fit (count)")
    iterations: int = out("int", help="Levenberg-Marquardt iterations (count)")


@dataclass(frozen=True)
class Warning(Result):
    """Something an experimentalist should look at before trusting the estimates."""

    code: str = out("str", help="A stable identifier of the warning")
    message: str = out("str", help="What was seen, and what to do")


@dataclass(frozen=True)
class IdentifiedPlant(Result):
    """The plant fields a record identifies (the others are absent: the tuning's defaults)."""

    mv: float | None = out(required=False, unit="kg", help="Mass of the haptic master Mv")
    bv: float | None = out(
        required=False, unit="N·s/m", help="Viscous friction of the haptic master Bv"
    )
    tau1: float | None = out(
        required=False, unit="s", help="First time constant of the nanotranslator τ1"
    )
    tau2: float | None = out(
        required=False, unit="s", help="Second time constant of the nanotranslator τ2"
    )
    te: float | None = out(
        required=False, unit="s", help="Sampling period of the coupling Te (the record's)"
    )

    _OMIT_NONE = frozenset({"mv", "bv", "tau1", "tau2", "te"})


@dataclass(frozen=True)
class IdentifiedUncertainty(Result):
    """[min, max] of each identified plant field: its 95 % interval (absent: not identified)."""

    mv: list[float] | None = values("float", "[min, max] of Mv", unit="kg")
    bv: list[float] | None = values("float", "[min, max] of Bv", unit="N·s/m")
    tau1: list[float] | None = values("float", "[min, max] of τ1", unit="s")
    tau2: list[float] | None = values("float", "[min, max] of τ2", unit="s")

    _OMIT_NONE = frozenset({"mv", "bv", "tau1", "tau2"})

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if getattr(self, f.name) == []:
                object.__setattr__(self, f.name, None)


# Not factored: small classes of sections alike in shape only (the engine's WaysOut too).
@dataclass(frozen=True)
class MasterEstimates(Result):
    """The haptic master V(s) = 1/(Mv·s + Bv)."""

    mv: Estimate = section(Estimate, "Mass Mv (kg)")
    bv: Estimate = section(Estimate, "Viscous friction Bv (N·s/m)")


@dataclass(frozen=True)
class StageEstimates(Result):
    """The nanotranslator K·e^(−s·d)/((τ1·s + 1)(τ2·s + 1)), τ1 ≥ τ2."""

    tau1: Estimate = section(Estimate, "Slow time constant τ1 (s)")
    tau2: Estimate = section(Estimate, "Fast time constant τ2 (s)")
    gain: Estimate = section(Estimate, "Static gain K (dimensionless; the model has K = 1)")
    delay: Estimate = section(
        Estimate,
        "Dead time d (s), a whole number of samples: the interval is the delays the "
        "record cannot tell apart",
    )


@dataclass(frozen=True)
class CantileverEstimates(Result):
    """The cantilever's first flexural mode."""

    kc: Estimate = section(Estimate, "Stiffness kc by the thermal method (N/m)")
    f0: Estimate = section(Estimate, "Resonance frequency f0 (Hz)")
    q: Estimate = section(Estimate, "Quality factor Q (dimensionless)")
    kc_sader: Estimate | None = section(
        Estimate,
        "Stiffness by the Sader method (N/m); null without the plan dimensions",
        required=False,
    )
    background: Estimate = section(Estimate, "White background of the PSD (m²/Hz)")


# Not factored: MasterResult and StageResult are alike in shape only (the same contract's
# keys, each with its own types and help, which the schema shows).
@dataclass(frozen=True)
class MasterResult(Result):
    """The haptic master identified from a record."""

    kind: str = out("str", help="master")
    estimates: MasterEstimates = section(MasterEstimates, "Mv and Bv")
    fit: Fit = section(Fit, "Fit quality")
    warnings: list[Warning] = values(Warning, "What to look at")
    plant: IdentifiedPlant = section(
        IdentifiedPlant, "mv, bv and te, as a tuning's plant takes them"
    )
    uncertainty: IdentifiedUncertainty = section(
        IdentifiedUncertainty,
        "[min, max] of mv and bv, as a robust tuning's uncertainty takes them",
    )


@dataclass(frozen=True)
class StageResult(Result):
    """The nanotranslator identified from a record."""

    kind: str = out("str", help="stage")
    estimates: StageEstimates = section(StageEstimates, "τ1, τ2, gain, delay")
    fit: Fit = section(Fit, "Fit quality")
    warnings: list[Warning] = values(Warning, "What to look at")
    plant: IdentifiedPlant = section(
        IdentifiedPlant, "tau1 and tau2, as a tuning's plant takes them"
    )
    uncertainty: IdentifiedUncertainty = section(
        IdentifiedUncertainty,
        "[min, max] of tau1 and tau2, as a robust tuning's uncertainty takes them",
    )


@dataclass(frozen=True)
class CantileverResult(Result):
    """The cantilever calibrated from its thermal noise (and Sader's method)."""

    kind: str = out("str", help="cantilever")
    estimates: CantileverEstimates = section(
        CantileverEstimates, "kc, f0, Q, the background and Sader's kc"
    )
    fit: Fit = section(Fit, "Fit quality of the PSD")
    warnings: list[Warning] = values(Warning, "What to look at")
    kc: Estimate = section(Estimate, "kc and its 95 % interval (N/m)")
