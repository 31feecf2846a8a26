"""``approach_retract``: one simulated approach-retract of a coupling on a cantilever."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..models import Plant, resolve_plant
from ..models._validate import ValidationError, check_positive
from .controllers import Controller, DFFController, FPController
from .experiment import coerce_experiment
from .loop import run
from .result import SimEvent, SimSeries, SimulationResult, summary_of
from .verdict import judge

__all__ = ["approach_retract"]


def approach_retract(
    controller: Controller,
    kc: float,
    *,
    plant: Plant | None = None,
    experiment: Any = None,
    progress: Callable[[float], None] | None = None,
) -> SimulationResult:
    """Simulate the paper's approach-retract (or the ``experiment`` given) in time.

    The loop of Figs. 3, 4 and 11 at Te (``sim.loop``): the haptic master and the
    nanotranslator integrated exactly between samples, the quasi-static cantilever and the
    tip-sample interaction with pull-in and pull-off (``sim.interaction``), the operator
    (``sim.operator``), the force sent saturated.

    Parameters
    ----------
    controller : DFFController or FPController
        The coupling (reset before the run).
    kc : float
        Cantilever stiffness (N/m).
    plant : models.Plant, optional
        Devices and Te; None: the paper's. Its Te must be the controller's.
    experiment : dict or Experiment, optional
        Operator, hand, interaction, gap, duration, saturation; None: the paper's.
    progress : callable, optional
        Called with the fraction done (0-1) about a hundred times (for long runs).

    Returns
    -------
    SimulationResult
        Series, events, verdict; ``to_dict()`` is the contract's JSON.
    """
    k = check_positive("kc", kc)
    p = resolve_plant(plant)
    exp = coerce_experiment(experiment)
    if not isinstance(controller, DFFController | FPController):
        raise ValidationError(
            "controller",
            f"must be a DFFController or FPController, got {type(controller).__name__}",
        )
    if abs(controller.te - p.te) > 1e-12 * p.te:
        raise ValidationError(
            "plant.te",
            f"the controller runs at te = {controller.te!r} s, the plant at {p.te!r} s",
        )
    try:
        trace = run(controller, k, p, exp, progress)
    except ValidationError as e:
        raise e.within(
            "experiment.interaction" if e.field == "pull_off" else "experiment"
        ) from None
    verdict = judge(trace, p.te, exp.saturation)
    gains = None
    if isinstance(controller, FPController):
        gains = {"kfp": controller.kfp, "bfp": controller.bfp, "gn": controller.gn}
    return SimulationResult(
        scheme=controller.scheme,
        kc=k,
        te=p.te,
        scaling={"af": controller.af, "ad": controller.ad},
        gains=gains,
        series=SimSeries(**trace.series),
        events=[SimEvent(**e) for e in trace.events],
        verdict=verdict,
        summary=summary_of(trace.series, trace.events, verdict),
        reversed_at=trace.reversed_at,
        experiment=exp.to_dict(),
    )
