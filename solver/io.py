"""Sweep results to and from files: CSV (flattened columns), JSON (a list), JSON lines.

``write_sweep`` writes results as they come (one at a time, flushed), so an interrupted sweep
leaves a valid file with everything before the interruption; ``read_sweep`` reads any of the
three back as the contract's nested dicts (e.g. for ``plot_data("sweep", results=...)``).
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from ..models._validate import ValidationError
from .result import TuneResult

__all__ = [
    "CSV_COLUMNS",
    "CSV_DFF_COLUMNS",
    "SWEEP_FORMATS",
    "SweepWriter",
    "read_sweep",
    "write_sweep",
]

#: Sweep file formats, by the file's extension.
SWEEP_FORMATS = (".csv", ".json", ".jsonl")
#: The CSV columns: the contract's scalar result fields, flattened with dots.
CSV_COLUMNS = (
    "kc",
    "status",
    "scheme",
    "keq",
    "scaling.af",
    "scaling.ad",
    "gains.kfp",
    "gains.bfp",
    "gains.gn",
    "limits.gn_lim",
    "limits.kfp_max",
    "limits.bfp_min",
    "limits.bfp_max",
    "stability.certified",
    "stability.w_c",
    "stability.c1_min",
    "stability.c2_min",
    "stability.c3_min",
    "stability.certified_points",
    "transparency.contact_error",
    "transparency.free_motion_error",
    "transparency.damping_error",
    "transparency.objective",
    "transparency.relaxed_bound",
    "transparency.contact_stiffness_ratio",
    "transparency.free_motion_damping",
    "active",
    "solver.iterations",
    "solver.time_ms",
    "message",
)
#: Added when DFF results are possible (scheme dff or auto).
CSV_DFF_COLUMNS = ("dff.gamma", "dff.r", "dff.r_max", "dff.stable")


def _cell(d: Mapping[str, Any], column: str | tuple[str, ...]) -> Any:
    v: Any = d
    for part in column.split(".") if isinstance(column, str) else column:
        v = v.get(part) if isinstance(v, Mapping) else None
    if isinstance(v, list):
        return ";".join(str(x) for x in v)
    if isinstance(v, Mapping):
        return json.dumps(v, separators=(",", ":"))
    return "" if v is None else v


def _format(path: str | Path) -> str:
    fmt = Path(path).suffix.lower()
    if fmt not in SWEEP_FORMATS:
        raise ValidationError("path", f"must end in .csv, .json or .jsonl, got {str(path)!r}")
    return fmt


#: Seconds between two flushes of a sweep file: what was written reaches the disk within this
#: even if the process is killed (an interruption, Ctrl-C, closes the file with everything).
FLUSH_EVERY = 0.25


class SweepWriter:
    """Writes results to a .csv, .json or .jsonl stream one at a time, flushed every 0.25 s.

    Parameters
    ----------
    stream : text stream
        Where to write.
    fmt : {".csv", ".json", ".jsonl"}
        The format.
    columns : sequence of str, optional
        CSV columns (default ``CSV_COLUMNS``).
    """

    def __init__(self, stream: IO[str], fmt: str, columns: Sequence[str] = CSV_COLUMNS) -> None:
        if fmt not in SWEEP_FORMATS:
            raise ValidationError("fmt", f"must be one of {', '.join(SWEEP_FORMATS)}, got {fmt!r}")
        self.stream, self.fmt, self.count = stream, fmt, 0
        self._flushed = time.monotonic()
        self._csv = csv.writer(stream)
        self._columns = [tuple(c.split(".")) for c in columns]
        if fmt == ".csv":
            self._csv.writerow(columns)
        elif fmt == ".json":
            stream.write("[")
        stream.flush()

    def write(self, result: Mapping[str, Any] | TuneResult) -> None:
        """Write one result (a ``TuneResult`` or its ``to_dict()``)."""
        d = result.to_dict() if isinstance(result, TuneResult) else result
        if self.fmt == ".csv":
            self._csv.writerow([_cell(d, c) for c in self._columns])
        elif self.fmt == ".json":
            self.stream.write(("," if self.count else "") + "\n" + json.dumps(d, allow_nan=False))
        else:
            self.stream.write(json.dumps(d, allow_nan=False) + "\n")
        self.count += 1
        now = time.monotonic()
        if now - self._flushed >= FLUSH_EVERY:
            self.stream.flush()
            self._flushed = now

    def close(self) -> None:
        """End the document (the JSON list's bracket); the stream stays open."""
        if self.fmt == ".json":
            self.stream.write("\n]\n" if self.count else "]\n")
        self.stream.flush()


def write_sweep(
    results: Iterable[TuneResult | Mapping[str, Any]],
    path: str | Path,
    *,
    columns: Sequence[str] | None = None,
) -> int:
    """Write a sweep's results to ``path`` as they come; the format follows the extension.

    Parameters
    ----------
    results : iterable of TuneResult or dict
        E.g. ``solver.iter_sweep(...)``: each is written as soon as it arrives.
    path : str or Path
        A .csv, .json or .jsonl file (overwritten).
    columns : sequence of str, optional
        CSV columns; default ``CSV_COLUMNS`` (add ``CSV_DFF_COLUMNS`` for DFF results).

    Returns
    -------
    int
        Results written. An exception from ``results`` (Ctrl-C) leaves a valid file with the
        results before it.
    """
    fmt = _format(path)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = SweepWriter(f, fmt, CSV_COLUMNS if columns is None else columns)
        try:
            for r in results:
                writer.write(r)
        finally:
            writer.close()
    return writer.count


def _parse_cell(text: str) -> Any:
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def read_sweep(path: str | Path) -> list[dict[str, Any]]:
    """Results from a sweep file (.csv, .json or .jsonl), as the contract's nested dicts.

    Raises
    ------
    OSError
        The file cannot be read.
    ValidationError
        The extension is not one of the three, or the content is not a sweep's.
    """
    fmt = _format(path)
    text = Path(path).read_text(encoding="utf-8")
    try:
        if fmt == ".json":
            rows = json.loads(text)
            if not isinstance(rows, list):
                raise ValidationError("path", f"{str(path)!r} is not a JSON list of results")
            return rows
        if fmt == ".jsonl":
            return [json.loads(ln) for ln in text.splitlines() if ln.strip()]
    except json.JSONDecodeError as e:
        raise ValidationError("path", f"{str(path)!r} is not valid JSON: {e}") from None
    out = []
    for row in csv.DictReader(io.StringIO(text)):
        d: dict[str, Any] = {}
        for column, cell in row.items():
            if column is None:
                continue
            *sections, leaf = column.split(".")
            node = d
            for s in sections:
                node = node.setdefault(s, {})
            node[leaf] = _parse_cell(cell or "")
        out.append(d)
    return out
