"""What the three fits share: estimates with intervals, warnings, the fit summary."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._fit import Z95, WhitenedFit, ljung_box, nrmse
from .records import clipped
from .result import Estimate, Fit, Warning

__all__ = [
    "Series",
    "Warnings",
    "estimate",
    "fit_summary",
    "log_estimate",
    "relative_width",
    "used_samples",
]

Array = NDArray[np.float64]


def estimate(value: float, se: float) -> Estimate:
    """value ± 1.96·se (the delta method's interval)."""
    return Estimate(value=float(value), low=float(value - Z95 * se), high=float(value + Z95 * se))


def log_estimate(value: float, se_log: float) -> Estimate:
    """value·exp(±1.96·se_log): the interval of a positive quantity from its log's se."""
    return Estimate(
        value=float(value),
        low=float(value * np.exp(-Z95 * se_log)),
        high=float(value * np.exp(Z95 * se_log)),
    )


def relative_width(e: Estimate) -> float:
    """Half-width of the interval over |value| (dimensionless)."""
    return float((e.high - e.low) / 2.0 / abs(e.value)) if e.value else float("inf")


class Warnings(list[Warning]):
    """The warnings of one fit, in the order they were found."""

    def add(self, code: str, message: str) -> None:
        """Append warning ``code`` with its ``message``."""
        self.append(Warning(code=code, message=message))


def used_samples(name: str, y: Array, warnings: Warnings) -> NDArray[np.bool_]:
    """The samples of output ``name`` a time fit uses: those not at a rail
    (``records.clipped``), with a ``clipped`` warning when some are left out."""
    rail = clipped(name, y)
    if rail.any():
        warnings.add(
            "clipped",
            f"{int(rail.sum())} samples ({100 * rail.mean():.1f} %) of {name} are at the "
            "record's extremes (a sensor at its limit); they were left out of the fit",
        )
    return ~rail


def fit_summary(y: Array, wf: WhitenedFit) -> Fit:
    """NRMSE of the output, whiteness of the innovations, and the counts of a time fit.

    ``y`` is the measured output on the samples used.
    """
    p = ljung_box(wf.normalized)
    return Fit(
        nrmse=nrmse(y, wf.residual),
        whiteness_p=None if not np.isfinite(p) else p,
        samples=int(y.size),
        iterations=wf.iterations,
    )


@dataclass
class Series:
    """What a plot of a fit shows: the measured and predicted series on one axis."""

    x: Array
    measured: Array
    predicted: Array
    x_name: str
    y_name: str
    x_unit: str
    y_unit: str
    used: NDArray[np.bool_] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
