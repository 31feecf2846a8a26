"""The experiment's options: an approach-retract, defaulted to the paper's (Section 3.5)."""

from __future__ import annotations

import dataclasses
from typing import Any

from ..models._doc import option
from ..models._validate import (
    ValidationError,
    from_mapping,
    group,
    nonnegative,
    positive,
)
from .interaction import Interaction
from .operator import Hand, Operator

__all__ = ["MAX_SAMPLES", "Experiment", "coerce_experiment", "duration_steps"]

#: Longest simulation, in periods (duration/Te, inclusive): 1e6 samples are 80 MB of series.
MAX_SAMPLES = 1_000_000


def duration_steps(duration: float, te: float, limit: int = MAX_SAMPLES, whose: str = "") -> int:
    """Periods simulated, round(duration/te), at most ``limit`` (inclusive).

    Parameters
    ----------
    duration : float
        Simulated time (s).
    te : float
        Sampling period (s).
    limit : int
        Most periods allowed (count).
    whose : str
        Whose limit it is, for the message ("the service's "); empty: the library's.

    Raises
    ------
    ValidationError
        On "duration", stating the limit in periods and in seconds.
    """
    n = round(duration / te)
    if n > limit:
        raise ValidationError(
            "duration",
            f"duration/te = {n} samples exceeds {whose}limit: at most {limit} "
            f"(duration <= {limit * te:g} s at te = {te:g} s); shorten the experiment",
        )
    return n


@option
class Experiment:
    """An approach-retract experiment (every field defaulted to the paper's protocol)."""

    duration: float = positive(20.0, "s", "Simulated time")
    gap: float = nonnegative(
        0.2e-6, "m", "Initial distance between the tip and the sample, the cantilever undeflected"
    )
    saturation: float | None = positive(
        5.0,
        "N",
        "Largest force sent to the operator |Fm| (5 N in Fig. 10); null: none",
        nullable=True,
    )
    operator: Operator = group(Operator, help="The operator's motion or force profile")
    hand: Hand = group(
        Hand,
        help="The operator's hand holding the handle (a light grip by default; held false: none)",
    )
    interaction: Interaction = group(Interaction, help="The tip-sample interaction")

    def samples(self, te: float) -> int:
        """Number of samples for period ``te`` (s): ``duration_steps`` + 1 (the start)."""
        return duration_steps(self.duration, te) + 1

    def to_dict(self) -> dict[str, Any]:
        """The options as the contract's dict."""
        return dataclasses.asdict(self)


def coerce_experiment(value: Any) -> Experiment:
    """``Experiment`` from None, an instance or the contract's dict (errors: experiment.…)."""
    return from_mapping(Experiment, value, "experiment")
