"""Records in: columns checked (each error names its column and the reason), CSV read.

A record is a set of named columns of equal length (``t`` in s, then the signals in SI).
``column`` makes one a finite float array, ``sampling`` checks a time base (strictly
increasing, uniform to 1 %), ``clipped`` finds the samples at a rail (left out of a fit;
over 20 % is an error). ``CsvReader`` parses a CSV incrementally, chunk by chunk, so a
service can stream a body of up to ``MAX_ROWS`` rows without holding its text.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..models._validate import ValidationError

__all__ = [
    "MAX_CLIPPED",
    "MAX_ROWS",
    "MIN_SAMPLES",
    "CsvReader",
    "TooManyRowsError",
    "clipped",
    "column",
    "read_csv",
    "sampling",
]

#: Most rows of a record (count): a 1e6-sample record is identified in well under 1 s.
MAX_ROWS = 1_000_000
#: Fewest samples of a time record (count).
MIN_SAMPLES = 64
#: Largest fraction of clipped samples a fit accepts (dimensionless).
MAX_CLIPPED = 0.20
#: Relative spread of the time step accepted as uniform (loggers round their timestamps).
UNIFORM_RTOL = 0.01

Array = NDArray[np.float64]


class TooManyRowsError(ValidationError):
    """A record over ``MAX_ROWS`` rows (the service answers 413)."""


def column(name: str, values: Any, rows: int | None = None) -> Array:
    """``values`` as a finite 1-D float array, or ``ValidationError`` naming ``name``.

    Parameters
    ----------
    name : str
        The column's name (used in errors).
    values : array_like
        The samples (in the column's SI unit).
    rows : int, optional
        The length the column must have (that of the record's other columns).
    """
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(name, "must be a list of numbers") from None
    if arr.ndim != 1:
        raise ValidationError(name, f"must be a 1-D list of numbers, got shape {arr.shape}")
    if arr.size > MAX_ROWS:
        raise TooManyRowsError(name, f"has {arr.size} rows, more than the limit of {MAX_ROWS}")
    bad = ~np.isfinite(arr)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValidationError(name, f"must be finite: row {k} is {arr[k]!r}")
    if rows is not None and arr.size != rows:
        raise ValidationError(name, f"has {arr.size} rows, the record's other columns {rows}")
    return arr


def sampling(t: Array, name: str = "t", minimum: int = MIN_SAMPLES) -> float:
    """The sampling period of a time base (s), checked: long enough, increasing, uniform.

    Raises
    ------
    ValidationError
        Too short, not strictly increasing (the first offending row named), or not uniform
        (a step more than 1 % away from the median step).
    """
    n = t.size
    if n < minimum:
        raise ValidationError(name, f"too short: {n} samples, at least {minimum} needed")
    dt = np.diff(t)
    bad = dt <= 0
    if bad.any():
        k = int(np.argmax(bad)) + 1
        raise ValidationError(
            name, f"must be strictly increasing: row {k} ({t[k]!r} s) follows {t[k - 1]!r} s"
        )
    te = float(np.median(dt))
    spread = np.abs(dt - te) > UNIFORM_RTOL * te
    if spread.any():
        k = int(np.argmax(spread)) + 1
        raise ValidationError(
            name,
            f"must be uniformly sampled: the step before row {k} is {dt[k - 1]:.6g} s, the "
            f"median step {te:.6g} s (resample the record at one rate)",
        )
    # The mean step over the record is the sampling period; the median only found outliers.
    return float((t[-1] - t[0]) / (n - 1))


def clipped(name: str, y: Array) -> NDArray[np.bool_]:
    """Samples at a rail: equal to the record's maximum or minimum, when that value repeats.

    A sensor or an ADC at its limit holds one value while the signal goes on; a smooth,
    noisy signal touches its extremes once or twice. A value at an extreme counts as a rail
    when it holds for at least 3 samples and 0.2 % of the record.

    Raises
    ------
    ValidationError
        Over 20 % of the samples clipped, or every sample at one value (constant).
    """
    n = y.size
    hi, lo = float(np.max(y)), float(np.min(y))
    if hi == lo:
        raise ValidationError(name, f"is constant ({hi!r}): nothing to identify")
    need = max(3, math.ceil(0.002 * n))
    mask = np.zeros(n, dtype=bool)
    for v in (hi, lo):
        at = y == v
        if int(np.count_nonzero(at)) >= need:
            mask |= at
    frac = float(np.count_nonzero(mask)) / n
    if frac > MAX_CLIPPED:
        raise ValidationError(
            name,
            f"{100 * frac:.1f} % of the samples are clipped at the record's extremes (over "
            f"{100 * MAX_CLIPPED:.0f} %): the sensor saturated; record with a smaller input",
        )
    return mask


# -- CSV ------------------------------------------------------------------------------------------
def _name(raw: str) -> str:
    """A header cell as a column name: trimmed, lower case, a unit in brackets dropped."""
    s = raw.strip().strip('"').strip()
    for opener in ("(", "["):
        if opener in s:
            s = s.split(opener, 1)[0]
    return s.strip().lower()


class CsvReader:
    """An incremental CSV parser: ``feed`` chunks of bytes, then ``close`` for the columns.

    The first line is the header (names, optionally with a unit in brackets: ``t (s)``),
    then one row of numbers per line. Accepted: a UTF-8 byte-order mark, CRLF line ends,
    ``,`` ``;`` or tab as the separator, and a comma as the decimal separator when the
    separator is ``;`` or a tab. Rejected with the row and the reason: a comma decimal with
    ``,`` separators (ambiguous), a row with a wrong number of fields, text, a header only.

    Parameters
    ----------
    max_rows : int
        Most data rows; more is a ``TooManyRowsError``.
    """

    def __init__(self, max_rows: int = MAX_ROWS) -> None:
        self.max_rows = max_rows
        self._pending = b""
        self._header: list[str] | None = None
        self._sep = ","
        self._decimal_comma = False
        self._blocks: list[Array] = []
        self._rows = 0
        self._line = 0  # lines consumed, header included (for error messages)
        self._first = True

    @property
    def names(self) -> list[str]:
        """The header's column names (after the first line has arrived)."""
        return list(self._header or [])

    def feed(self, chunk: bytes) -> None:
        """Parse the complete lines of ``chunk`` (the rest waits for the next chunk)."""
        data = self._pending + chunk
        if self._first:
            if len(data) < 3 and not chunk:
                self._pending = data
                return
            if data.startswith(b"\xef\xbb\xbf"):
                data = data[3:]
            self._first = False
        cut = data.rfind(b"\n")
        if cut < 0:
            self._pending = data
            return
        self._pending = data[cut + 1 :]
        self._lines(data[: cut + 1])

    def close(self) -> dict[str, Array]:
        """The columns by name (float arrays), after the last chunk."""
        if self._pending.strip():
            self._lines(self._pending + b"\n")
        self._pending = b""
        if self._header is None:
            raise ValidationError("body", "empty CSV: a header line and data rows are needed")
        if self._rows == 0:
            raise ValidationError(
                "body", f"the CSV has a header ({', '.join(self._header)}) but no data rows"
            )
        table = np.concatenate(self._blocks).reshape(self._rows, len(self._header))
        return {name: np.ascontiguousarray(table[:, j]) for j, name in enumerate(self._header)}

    # -- parsing -----------------------------------------------------------------------------
    def _lines(self, raw: bytes) -> None:
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ValidationError("body", "the CSV is not UTF-8 text") from None
        if self._header is None:
            first, _, text = text.partition("\n")
            self._line += 1
            self._set_header(first.rstrip("\r"))
            if not text:
                return
        if "\r" in text:
            text = text.replace("\r", "")
        lines = text.split("\n")
        if lines and lines[-1] == "":
            lines.pop()
        kept = [ln for ln in lines if ln.strip()]
        if not kept:
            self._line += len(lines)
            return
        if self._rows + len(kept) > self.max_rows:
            raise TooManyRowsError(
                "body", f"more than {self.max_rows} data rows (the limit of a record)"
            )
        assert self._header is not None
        width = len(self._header)
        body = "\n".join(kept)
        if self._decimal_comma:
            body = body.replace(",", ".")
        tokens = body.replace(self._sep, "\n").split("\n") if self._sep != "\n" else []
        if len(tokens) != width * len(kept):
            self._bad_row(lines, width)
        try:
            block = np.array(tokens, dtype=np.float64)
        except ValueError:
            self._bad_row(lines, width)
            raise  # pragma: no cover - _bad_row always raises
        self._blocks.append(block)
        self._rows += len(kept)
        self._line += len(lines)

    def _set_header(self, line: str) -> None:
        seps = {s: line.count(s) for s in (";", "\t", ",")}
        sep = max(seps, key=lambda s: seps[s])
        self._sep = sep if seps[sep] else ","
        names = [_name(c) for c in line.split(self._sep)]
        if not any(names):
            raise ValidationError("body", "the CSV's first line must be a header of names")
        for i, n in enumerate(names):
            if not n:
                raise ValidationError("body", f"the CSV header's column {i + 1} has no name")
            try:
                float(n.replace(",", "."))
            except ValueError:
                continue
            raise ValidationError(
                "body", f"the CSV's first line must be a header of names, got {line.strip()!r}"
            )
        dup = [n for n in names if names.count(n) > 1]
        if dup:
            raise ValidationError(dup[0], "appears twice in the CSV header")
        self._header = names
        self._decimal_comma = self._sep in (";", "\t")

    def _bad_row(self, lines: Sequence[str], width: int) -> None:
        """Find the first malformed row of a block and raise its error."""
        assert self._header is not None
        for i, ln in enumerate(lines):
            if not ln.strip():
                continue
            row = self._line + i + 1
            cells = ln.split(self._sep)
            if len(cells) != width:
                hint = ""
                if self._sep == "," and len(cells) > width:
                    hint = (
                        ": is the decimal separator a comma? use a dot (or ';' between the columns)"
                    )
                raise ValidationError(
                    "body", f"row {row} has {len(cells)} fields, the header {width}{hint}"
                )
            for name, cell in zip(self._header, cells, strict=True):
                c = cell.replace(",", ".") if self._decimal_comma else cell
                try:
                    float(c)
                except ValueError:
                    raise ValidationError(
                        name, f"row {row}: {cell.strip()!r} is not a number"
                    ) from None
        raise ValidationError("body", "malformed CSV")  # pragma: no cover


def read_csv(source: bytes | str | Iterable[bytes], max_rows: int = MAX_ROWS) -> dict[str, Array]:
    """Read a CSV record (bytes, text, or an iterable of byte chunks) into its columns.

    Returns
    -------
    dict of str to numpy.ndarray
        The columns by their lower-case header name (units in brackets dropped).
    """
    reader = CsvReader(max_rows)
    if isinstance(source, str):
        reader.feed(source.encode())
    elif isinstance(source, bytes | bytearray):
        reader.feed(bytes(source))
    else:
        for chunk in source:
            reader.feed(chunk)
    return reader.close()


def pick(
    columns: Mapping[str, Any], required: Sequence[str], one_of: Sequence[str] = ()
) -> dict[str, Any]:
    """The record's columns that a fit uses: ``required`` ones, and exactly one of ``one_of``.

    Raises
    ------
    ValidationError
        A required column is missing (named), or none / both of ``one_of`` are given.
    """
    out: dict[str, Any] = {}
    for name in required:
        if columns.get(name) is None:
            have = ", ".join(k for k, v in columns.items() if v is not None) or "none"
            raise ValidationError(name, f"missing column (the record has: {have})")
        out[name] = columns[name]
    if one_of:
        given = [n for n in one_of if columns.get(n) is not None]
        if len(given) != 1:
            what = "missing" if not given else "both given"
            raise ValidationError(
                one_of[0], f"{what}: give exactly one of the columns {' or '.join(one_of)}"
            )
        out[given[0]] = columns[given[0]]
    return out
