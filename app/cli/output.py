"""Human-readable output of the command line: aligned tables with units, the diagnosis.

Units are read from the result classes' definitions (``solver.result``), never restated.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Iterator, Mapping, Sequence
from functools import cache
from typing import IO, Any

from ...models._validate import Spec
from ...solver import result as res
from ...solver.options import Gains

__all__ = ["format_pareto", "format_result", "format_simulation", "print_json", "units"]

_SECTIONS = ("scaling", "gains", "limits", "stability", "transparency", "dff", "choice")
_SKIP = {
    "status",
    "scheme",
    "kc",
    "keq",
    "band",
    "active",
    "diagnosis",
    "solver",
    "message",
    "field",
    "curves",
}
#: Values longer than this leave the table's value column unpadded (they are sentences).
_VALUE_WIDTH = 24
#: Left out of the table (``--json`` has them): raw poles, and the DFF ways out, which the
#: diagnosis states in words.
_HIDDEN = {"poles", "ways_out"}
#: Units of the diagnosis's values (sentences of the engine; not typed fields).
_DIAGNOSIS_UNITS = {"free_motion_damping": "N·s/m"}


@cache
def units(cls: type = res.TuneResult) -> dict[str, str]:
    """Unit of every leaf field of a result class, by its dotted path ("gains.kfp": "N/m")."""
    out: dict[str, str] = {}

    def walk(c: type, prefix: str) -> None:
        for f in dataclasses.fields(c):
            spec: Spec | None = f.metadata.get("spec")
            if spec is None:
                continue
            path = f"{prefix}{f.name}"
            if spec.group is not None and spec.kind in ("group", "list"):
                walk(spec.group, path + ".")
            elif spec.unit:
                out[path] = spec.unit

    walk(cls, "")
    return out


def _value(v: Any, key: str = "") -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if key == "band" and isinstance(v, list) and len(v) == 2:
        return f"{_value(v[0])} – {_value(v[1])}"
    if isinstance(v, list) and v and all(isinstance(x, list) and len(x) == 2 for x in v):
        return ", ".join(f"{x[0]:.4g}{x[1]:+.4g}j" for x in v)  # complex numbers as [re, im]
    if isinstance(v, list):
        return ", ".join(_value(x) for x in v) if v else "none"
    if isinstance(v, dict):
        return json.dumps(v, separators=(", ", ": "))
    return str(v)


def _rows(
    section: str, d: Mapping[str, Any], table: Mapping[str, str], prefix: str, fp: bool
) -> Iterator[tuple[str, str, str, str]]:
    for k, v in d.items():
        name = f"{prefix}{k}"
        if k in _HIDDEN:
            continue
        if isinstance(v, Mapping):
            yield from _rows(section, v, table, f"{name}.", fp)
        elif k == "w_c" and v is None and section == "stability" and fp:
            yield section, name, "none below π/Te", ""
        elif v is not None and v != "":
            yield section, name, _value(v, k), table.get(f"{section}.{name}", "")


def _table(rows: Sequence[tuple[str, str, str, str]]) -> str:
    """Rows (section, name, value, unit) as an aligned table, the section named once.

    Values are right-aligned in their column; sentences longer than the column run on.
    """
    if not rows:
        return ""
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    w2 = max((len(r[2]) for r in rows if len(r[2]) <= _VALUE_WIDTH), default=0)
    lines, last = [], None
    for section, name, value, unit in rows:
        label = section if section != last else ""
        last = section
        cell = value.rjust(w2)
        lines.append(f"{label:<{w0}}  {name:<{w1}}  {cell}  {unit}".rstrip())
    return "\n".join(lines)


def _headline(d: Mapping[str, Any]) -> str:
    parts = [f"{d.get('scheme', '?')}"]
    if d.get("status") is not None:
        parts.append(str(d["status"]))
    parts += [f"kc = {_value(d.get('kc'))} N/m", f"keq = {_value(d.get('keq'))} N/m"]
    return "  ".join(parts)


def format_result(d: Mapping[str, Any], cls: type = res.TuneResult) -> str:
    """A tuning result (or, with ``cls=AnalyzeResult``, an analysis) as an aligned table."""
    table = units(cls)
    rows: list[tuple[str, str, str, str]] = []
    fp = d.get("scheme") != "dff"
    for section in _SECTIONS:
        value = d.get(section)
        if isinstance(value, Mapping) and value:
            rows.extend(_rows(section, value, table, "", fp))
    for k, v in d.items():
        if k not in _SKIP and k not in _SECTIONS and not isinstance(v, Mapping) and v is not None:
            rows.append(("other", k, _value(v, k), table.get(k, "")))
    for name, c in (d.get("checks") or {}).items():  # analyze: value, bound, verdict
        verdict = "ok" if c.get("ok") else "FAILS"
        rows.append(
            ("checks", name, _value(c.get("value")), f"bound {_value(c.get('bound'))}  {verdict}")
        )
    if "active" in d:
        rows.append(("active", "constraints", _value(d.get("active") or []), ""))
    s = d.get("solver")
    if isinstance(s, Mapping) and s:
        kept = {k: s[k] for k in ("iterations", "time_ms") if k in s}
        rows.extend(_rows("solver", kept, table, "", fp))
    out = [_headline(d), _table(rows)]
    if d.get("message"):
        out.append(f"message: {d['message']}")
    diagnosis = d.get("diagnosis")
    if diagnosis:
        out.append("diagnosis:")
        out.append(format_diagnosis(diagnosis, "  "))
    return "\n".join(x for x in out if x)


def format_diagnosis(v: Any, indent: str) -> str:
    """Nested diagnosis fields as indented lines; lists of sentences as bullets."""
    lines = []
    if isinstance(v, Mapping):
        for k, x in v.items():
            if isinstance(x, Mapping) or (
                isinstance(x, list)
                and any(isinstance(y, Mapping | list) or len(str(y)) > 40 for y in x)
            ):
                lines.append(f"{indent}{k}:")
                lines.append(format_diagnosis(x, indent + "  "))
            elif x is not None:
                unit = _DIAGNOSIS_UNITS.get(k, "")
                lines.append(f"{indent}{k}: {_value(x, k)}" + (f" {unit}" if unit else ""))
    elif isinstance(v, list):
        for x in v:
            if isinstance(x, Mapping):
                lines.append(
                    format_diagnosis(x, indent + "  ").replace(indent + "  ", indent + "- ", 1)
                )
            else:
                lines.append(f"{indent}- {_value(x)}")
    else:
        lines.append(f"{indent}{_value(v)}")
    return "\n".join(lines)


def _point_cell(p: Mapping[str, Any], field: str) -> Any:
    v: Any = p
    for part in field.split("."):
        v = v.get(part) if isinstance(v, Mapping) else None
    return v


def format_pareto(d: Mapping[str, Any]) -> str:
    """A Pareto front as a table: one row a point, units in the headers."""
    point_units = units(res.ParetoPoint)
    columns = [
        ("contact_err", "contact_error"),
        ("free_err", "free_motion_error"),
        ("ratio", "contact_stiffness_ratio"),
        ("damping", "free_motion_damping"),
        *((n, f"gains.{n}") for n in (f.name for f in dataclasses.fields(Gains))),
        ("certified", "certified"),
        ("w_c", "w_c"),
    ]
    scaling = d.get("scaling") or {}
    head = (
        f"pareto  {d.get('status', '')}  kc = {_value(d.get('kc'))} N/m  "
        f"keq = {_value(d.get('keq'))} N/m  af = {_value(scaling.get('af'))}  "
        f"ad = {_value(scaling.get('ad'))}"
    )
    lines = [head]
    points = d.get("points") or []
    if points:
        headers = [f"{h} {point_units[f]}" if f in point_units else h for h, f in columns]
        table = [headers] + [[_value(_point_cell(p, f)) for _, f in columns] for p in points]
        ws = [max(len(r[i]) for r in table) for i in range(len(columns))]
        lines += ["  ".join(f"{c:>{w}}" for c, w in zip(r, ws, strict=True)) for r in table]
    if d.get("message"):
        lines.append(f"message: {d['message']}")
    return "\n".join(lines)


def format_simulation(d: Mapping[str, Any]) -> str:
    """A simulated approach-retract: what ran, the verdict, the events, the key figures."""
    table = units(res.SimulateResult)
    rows: list[tuple[str, str, str, str]] = []
    fp = d.get("scheme") != "dff"
    for section in ("scaling", "gains"):
        value = d.get(section)
        if isinstance(value, Mapping) and value:
            rows.extend(_rows(section, value, table, "", fp))
    if d.get("gains_source"):
        rows.append(("gains", "source", str(d["gains_source"]), ""))
    v = d.get("verdict") or {}
    rows.append(("verdict", "bounded", _value(v.get("bounded")), ""))
    osc = v.get("oscillation")
    if isinstance(osc, Mapping):
        for k in ("amplitude", "frequency", "growth_rate"):
            rows.append(
                ("verdict", k, _value(osc.get(k)), table.get(f"verdict.oscillation.{k}", ""))
            )
    else:
        rows.append(("verdict", "oscillation", "none", ""))
    rows.append(("verdict", "saturated", _value(v.get("saturated")), ""))
    if v.get("diverged_at") is not None:
        rows.append(("verdict", "diverged_at", _value(v["diverged_at"]), "s"))
    summary = d.get("summary") or {}
    rows.extend(_rows("summary", summary, table, "", fp))
    head = (
        f"{d.get('scheme', '?')}  simulate  kc = {_value(d.get('kc'))} N/m  "
        f"keq = {_value(d.get('keq'))} N/m  te = {_value(d.get('te'))} s"
    )
    out = [head, _table(rows), f"reason: {v.get('reason', '')}"]
    events = d.get("events") or []
    if events:
        w = max(len(e["kind"]) for e in events)
        out.append(f"{'event':<{w}}  {'t s':>10}  {'force_tip N':>12}  {'force_felt N':>12}")
        out += [
            f"{e['kind']:<{w}}  {_value(e['t']):>10}  {_value(e['force_tip']):>12}  "
            f"{_value(e['force_felt']):>12}"
            for e in events
        ]
    else:
        out.append("no events (the tip never reached the sample)")
    return "\n".join(x for x in out if x)


def print_json(value: Any, stream: IO[str] | None = None) -> None:
    """``value`` as indented strict JSON (no NaN) and a newline."""
    out = stream or sys.stdout
    json.dump(value, out, indent=2, allow_nan=False)
    out.write("\n")
