"""The outcome of a simulated experiment: series, events, verdict, and what ran."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..models._json import json_ready
from .loop import SERIES
from .verdict import Verdict

__all__ = ["SimulationResult"]


@dataclass
class SimulationResult:
    """One simulated approach-retract; ``to_dict()`` is the contract's JSON.

    Attributes
    ----------
    scheme : str
        "fp" or "dff".
    kc : float
        Cantilever stiffness (N/m).
    te : float
        Sampling period (s).
    scaling : dict
        ``af``, ``ad`` that ran (dimensionless).
    gains : dict or None
        FP gains that ran: ``kfp`` (N/m), ``bfp`` (N·s/m), ``gn`` (m/(N·s)); None for DFF.
    series : dict of str to numpy.ndarray
        Equal-length arrays (SI): t (s), xm (m, handle), vm (m/s), fm (N, force felt:
        sent to the master after the saturation), fm_command (N, before it), fop (N, the
        operator's force on the handle), xs (m, stage), xs_ref (m, its reference),
        deflection (m), fe (N, force on the tip), af_fe (N, Af·Fe).
    events : list of dict
        {kind: "pull_in" | "contact" | "pull_off", t (s), force_tip (N), force_felt (N)}.
    verdict : Verdict
    experiment : dict
        The experiment's options that ran.
    extra : dict
        Whatever the caller adds (the solver: keq, the tuning's status).
    """

    scheme: str
    kc: float
    te: float
    scaling: dict[str, float]
    gains: dict[str, float] | None
    series: dict[str, NDArray[np.float64]]
    events: list[dict[str, Any]]
    verdict: Verdict
    experiment: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def bounded(self) -> bool:
        """The verdict: whether the run stayed bounded."""
        return self.verdict.bounded

    def event(self, kind: str) -> dict[str, Any] | None:
        """The first event of ``kind`` ("pull_in", "contact", "pull_off"), or None."""
        return next((e for e in self.events if e["kind"] == kind), None)

    def summary(self) -> dict[str, Any]:
        """The figures a person reads: extremes of the forces, events, verdict."""
        s = self.series
        return {
            "duration": float(s["t"][-1]) if s["t"].size else 0.0,
            "samples": int(s["t"].size),
            "fm_max": float(np.max(s["fm"])) if s["fm"].size else None,
            "fm_min": float(np.min(s["fm"])) if s["fm"].size else None,
            "fe_max": float(np.max(s["fe"])) if s["fe"].size else None,
            "fe_min": float(np.min(s["fe"])) if s["fe"].size else None,
            "events": len(self.events),
            "bounded": self.verdict.bounded,
        }

    def to_dict(self) -> dict[str, Any]:
        """The contract's JSON: series, events, verdict, and the gains and scaling that ran."""
        d: dict[str, Any] = {
            "scheme": self.scheme,
            "kc": self.kc,
            "te": self.te,
            "scaling": dict(self.scaling),
            "gains": None if self.gains is None else dict(self.gains),
            "series": {k: self.series[k] for k in SERIES},
            "units": dict(SERIES),
            "events": [dict(e) for e in self.events],
            "verdict": self.verdict.to_dict(),
            "summary": self.summary(),
            "experiment": self.experiment,
        }
        d.update(self.extra)
        out: dict[str, Any] = json_ready(d)
        return out

    def to_csv(self) -> str:
        """The series as CSV text, one row per sample, a header of names with units."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([f"{k} ({u})" for k, u in SERIES.items()])
        cols = [self.series[k] for k in SERIES]
        for row in zip(*cols, strict=True):
            w.writerow([repr(float(v)) for v in row])
        return buf.getvalue()
