"""One entry for every face: a kind, its columns and options in, a result (or plot data) out."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..models._json import json_ready
from ..models._validate import ValidationError, specs
from ._common import Series
from .cantilever import fit_cantilever
from .master import fit_master
from .options import CantileverOptions, MasterOptions, StageOptions
from .result import CantileverResult, MasterResult, Result, StageResult

__all__ = ["KINDS", "Kind", "combine", "identify", "plot_data"]

#: Points of a plotted series at most (count): a 1e6-sample record is decimated.
PLOT_POINTS = 4000


@dataclass(frozen=True)
class Kind:
    """A fit: its columns (required, then alternatives), options and function."""

    name: str
    required: tuple[str, ...]
    optional: tuple[str, ...]
    options: type
    fit: Callable[..., tuple[Result, Series]]
    result: type
    summary: str

    @property
    def columns(self) -> tuple[str, ...]:
        """Every column the fit reads."""
        return self.required + self.optional


def _stage_fit(**kw: Any) -> tuple[Result, Series]:
    from .stage import fit_stage

    return fit_stage(**kw)


KINDS: dict[str, Kind] = {
    "master": Kind(
        "master",
        ("t", "force"),
        ("position", "velocity"),
        MasterOptions,
        fit_master,
        MasterResult,
        "The haptic master V(s) = 1/(Mv·s + Bv) from t (s), force (N) and position (m) or "
        "velocity (m/s)",
    ),
    "stage": Kind(
        "stage",
        ("t", "reference", "position"),
        (),
        StageOptions,
        _stage_fit,
        StageResult,
        "The nanotranslator 1/((τ1·s + 1)(τ2·s + 1)) from t (s), reference (m), position (m)",
    ),
    "cantilever": Kind(
        "cantilever",
        (),
        ("t", "deflection", "f", "psd"),
        CantileverOptions,
        fit_cantilever,
        CantileverResult,
        "The cantilever's kc, f0 and Q from its thermal noise: t (s) and deflection (m, or V "
        "with invols), or f (Hz) and psd (m²/Hz)",
    ),
}


def _kind(kind: str) -> Kind:
    found = KINDS.get(kind)
    if found is None:
        raise ValidationError("kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    return found


def _run(
    kind: str, columns: Mapping[str, Any], options: Mapping[str, Any]
) -> tuple[Result, Series]:
    k = _kind(kind)
    known = set(specs(k.options))
    for name in options:
        if name not in known:
            raise ValidationError(
                name, f"unknown option of {kind} (allowed: {', '.join(sorted(known)) or 'none'})"
            )
    cols = {c: columns.get(c) for c in k.columns if columns.get(c) is not None}
    if kind != "cantilever":
        for c in k.required:
            if c not in cols:
                have = ", ".join(columns) or "none"
                raise ValidationError(c, f"missing column (the record has: {have})")
    return k.fit(**cols, **dict(options))


def identify(kind: str, columns: Mapping[str, Any], **options: Any) -> Result:
    """Identify ``kind`` ("master", "stage", "cantilever") from a record's ``columns``.

    Columns the fit does not read are ignored (a CSV may carry more); ``options`` are the
    fit's scalars (``MasterOptions``, ``StageOptions``, ``CantileverOptions``).
    """
    return _run(kind, columns, options)[0]


def _decimate(n: int) -> slice:
    return slice(None, None, max(1, -(-n // PLOT_POINTS)))


def plot_data(kind: str, columns: Mapping[str, Any], **options: Any) -> Any:
    """What the ``identify`` plot shows: measured against predicted, and the residuals.

    Returns the result's JSON under ``result`` and the series (decimated to at most
    ``PLOT_POINTS`` points): for the master and the stage the output in time, for the
    cantilever the PSD and its fit (``log`` true: a log-log plot).
    """
    result, s = _run(kind, columns, options)
    cut = _decimate(s.x.size)
    used = s.used if s.used is not None else np.ones(s.x.size, dtype=bool)
    residual = np.where(used, s.measured - s.predicted, np.nan)
    return json_ready(
        {
            "kind": "identify",
            "record": kind,
            "result": result.to_dict(),
            "x": {"name": s.x_name, "unit": s.x_unit, "values": s.x[cut]},
            "measured": {"name": s.y_name, "unit": s.y_unit, "values": s.measured[cut]},
            "predicted": {"name": s.y_name, "unit": s.y_unit, "values": s.predicted[cut]},
            "residual": {"name": "residual", "unit": s.y_unit, "values": residual[cut]},
            "fitted": used[cut].tolist(),
            "log": kind == "cantilever",
        }
    )


def combine(
    master: MasterResult | None = None,
    stage: StageResult | None = None,
    cantilever: CantileverResult | None = None,
) -> dict[str, Any]:
    """The tuning's inputs from the identified parts: {"kc", "plant", "uncertainty"}.

    ``plant`` and ``uncertainty`` merge what each record identified (absent: the tuning's
    defaults); ``kc`` is the thermal estimate (N/m), ``kc_interval`` its 95 % interval.
    """
    plant: dict[str, Any] = {}
    unc: dict[str, Any] = {}
    for r in (master, stage):
        if r is not None:
            plant.update(r.plant.to_dict())
            unc.update(r.uncertainty.to_dict())
    out: dict[str, Any] = {"plant": plant, "uncertainty": unc}
    if cantilever is not None:
        out["kc"] = cantilever.kc.value
        out["kc_interval"] = cantilever.kc.pair()
    return out
