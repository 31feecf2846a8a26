"""The outcome of a simulated experiment: series, events, verdict, and what ran.

One result type for every face: ``SimulationResult`` is what ``sim.approach_retract``
returns, and ``solver.SimulateResult`` (what ``solver.simulate``, the service, the command
line and the client give) is the same class with the tuning's sections typed; the JSON
(``to_dict``), the CSV (``to_csv``) and the published schema all come from these fields.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from ..models._section import Section, out, section, values
from .loop import SERIES
from .verdict import Verdict

__all__ = ["SimEvent", "SimSeries", "SimSummary", "SimTuning", "SimulationResult", "summary_of"]

R = TypeVar("R", bound="SimulationResult")


def _series(unit: str, help: str) -> Any:
    return values("float", help, unit=unit)


@dataclass(frozen=True)
class SimSeries(Section):
    """The time series of a simulated experiment: one value per sample, all of equal length.

    Positions and forces are positive away from the sample (a repulsive force is positive).
    The simulator holds numpy arrays; the JSON has lists, null where not finite.
    """

    t: Any = _series("s", "Time of the sample")
    xm: Any = _series("m", "Position of the master handle, from its start")
    vm: Any = _series("m/s", "Velocity of the master handle")
    fm: Any = _series("N", "Force felt: sent to the master, after the saturation")
    fm_command: Any = _series("N", "Force the coupling commands, before the saturation")
    fop: Any = _series("N", "The operator's force on the handle")
    xs: Any = _series("m", "Position of the nanotranslator, from its start")
    xs_ref: Any = _series("m", "Position reference sent to the nanotranslator")
    deflection: Any = _series("m", "Deflection of the cantilever")
    fe: Any = _series("N", "Force on the tip, kc times the deflection")
    af_fe: Any = _series("N", "Af·Fe: the tip force scaled, as DFF would feel it")

    @classmethod
    def units(cls) -> dict[str, str]:
        """Each series' unit, by name."""
        return {f.name: f.metadata["spec"].unit for f in dataclasses.fields(cls)}


# Not factored: alike in shape only; each field declares its own unit, help and bounds.
@dataclass(frozen=True)
class SimEvent(Section):
    """A discontinuity of the tip-sample interaction."""

    kind: str = out(
        "str",
        help="pull_in (the tip snaps onto the sample), contact (its force turns repulsive) "
        "or pull_off (released)",
        required=True,
    )
    t: float = out(unit="s", help="Time of the sample where it is seen", required=True)
    force_tip: float = out(
        unit="N",
        help="Force on the tip: at the last sample before the jump (pull-in, pull-off), or "
        "at the event (contact)",
        required=True,
    )
    force_felt: float = out(unit="N", help="Force felt at that sample", required=True)


@dataclass(frozen=True)
class SimSummary(Section):
    """The figures a person reads first."""

    duration: float = out(unit="s", help="Time simulated", required=True)
    samples: int = out("int", help="Samples simulated (count)", required=True)
    fm_max: float | None = out(
        unit="N", help="Largest force felt; null when not finite (diverged)", required=True
    )
    fm_min: float | None = out(
        unit="N",
        help="Smallest (most attractive) force felt; null when not finite (diverged)",
        required=True,
    )
    fe_max: float | None = out(
        unit="N", help="Largest force on the tip; null when not finite (diverged)", required=True
    )
    fe_min: float | None = out(
        unit="N", help="Smallest force on the tip; null when not finite (diverged)", required=True
    )
    events: int = out("int", help="Events (count)", required=True)
    bounded: bool = out("bool", help="The verdict", required=True)


@dataclass(frozen=True)
class SimTuning(Section):
    """The tuning whose gains ran (when the gains were not given)."""

    status: str = out("str", help="optimal or infeasible", required=True)
    scheme: str = out("str", help="The scheme tune chose (fp or dff)", required=True)
    certified: bool | None = out(
        "bool", help="Its stability certificate; null when it has none", required=True
    )
    w_c: float | None = out(
        unit="rad/s",
        help="Its first Llewellyn failure; null if none below π/Te, and for DFF",
        required=True,
    )


def summary_of(
    series: dict[str, Any], events: list[dict[str, Any]], verdict: Verdict
) -> SimSummary:
    """The summary of a run's series (numpy arrays), events and verdict."""

    def ext(name: str, f: Any) -> float | None:
        a = series[name]
        return float(f(a)) if a.size else None

    t = series["t"]
    return SimSummary(
        duration=float(t[-1]) if t.size else 0.0,
        samples=int(t.size),
        fm_max=ext("fm", np.max),
        fm_min=ext("fm", np.min),
        fe_max=ext("fe", np.max),
        fe_min=ext("fe", np.min),
        events=len(events),
        bounded=verdict.bounded,
    )


@dataclass
class SimulationResult(Section):
    """A simulated approach-retract; ``to_dict()`` is the contract's JSON, ``to_csv()`` its series.

    ``solver.SimulateResult`` is this class with ``scaling``, ``gains``, ``tune`` and ``dff``
    typed as the engine's sections; a run of the simulator alone leaves the tuning's fields
    null.
    """

    scheme: str = out("str", help="fp or dff: the coupling that ran", required=True)
    kc: float = out(unit="N/m", help="Cantilever stiffness kc", required=True)
    keq: float | None = out(
        unit="N/m", help="Environment stiffness keq of the tuning; null without one"
    )
    te: float = out(unit="s", help="Sampling period", required=True)
    scaling: Any = out("object", help="The scaling factors that ran: af, ad", required=True)
    gains: Any = out(
        "object", help="The FP gains that ran: kfp, bfp, gn; null for DFF", required=True
    )
    gains_source: str | None = out(
        "str", help="given or tune (where the gains came from); null for DFF", required=True
    )
    tune: Any = out(
        "object",
        help="The tuning that gave the gains, when one ran; null otherwise",
        required=True,
    )
    series: SimSeries = section(SimSeries, "The time series")
    events: list[SimEvent] = values(SimEvent, "The events, in time order")
    verdict: Verdict = section(Verdict, "The verdict")
    summary: SimSummary = section(SimSummary, "Key figures")
    reversed_at: float | None = out(
        unit="s",
        help="When the operator stopped pressing (motion mode); null in force mode or when "
        "the press force was never reached",
        required=True,
    )
    experiment: dict[str, Any] = out(
        "object",
        help="The experiment's options that ran (the request's, defaults filled in)",
        required=True,
    )
    dff: Any = out("object", help="DFF's verdict (scheme dff, from a tuning request)")

    _OMIT_NONE = frozenset({"dff"})

    @property
    def bounded(self) -> bool:
        """The verdict: whether the run stayed bounded."""
        return self.verdict.bounded

    def event(self, kind: str) -> SimEvent | None:
        """The first event of ``kind`` ("pull_in", "contact", "pull_off"), or None."""
        return next((e for e in self.events if e.kind == kind), None)

    @classmethod
    def of(cls: type[R], run: SimulationResult, **fields: Any) -> R:
        """This class from a run, with ``fields`` (the tuning's) set or replaced."""
        values = {name: getattr(run, name) for name in SimulationResult._names()}
        values.update(fields)
        return cls(**values)

    def to_csv(self) -> str:
        """The series as CSV text: a header of names with units, one row per sample.

        Values round-trip exactly (``repr``); a value that is not finite is empty.
        """
        units = SimSeries.units()
        names = list(SERIES)
        lines = [",".join(f"{n} ({units[n]})" for n in names)]
        cols = [self.series[n] for n in names]
        cols = [c.tolist() if isinstance(c, np.ndarray) else c for c in cols]

        def cell(v: float | None) -> str:
            return "" if v is None or not math.isfinite(v) else repr(float(v))

        lines += [",".join(cell(v) for v in row) for row in zip(*cols, strict=True)]
        return "\n".join(lines) + "\n"
