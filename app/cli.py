"""bilatune's command line: ``tune``, ``analyze``, ``sweep``, ``pareto``, ``plot``, ``serve``.

Thin, like the rest of app/: it parses, calls solver/, and formats. Options mirror the v1
contract's fields (``--af`` is ``scaling.af``, ``--w-max`` is ``band.w_max``, ...); a solver
``ValueError`` ("scaling.af: must be > 0, got -1.0") is reported against the option that set
the field ("--af: must be > 0, got -1.0").

Exit codes: 0 done, 1 infeasible (the diagnosis is printed) or failed checks (``analyze``),
2 bad arguments (one line on stderr, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import itertools
import json
import math
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NoReturn

__all__ = ["EXIT_BAD_ARGS", "EXIT_INFEASIBLE", "EXIT_OK", "build_parser", "main"]

EXIT_OK = 0
EXIT_INFEASIBLE = 1
EXIT_BAD_ARGS = 2
EXIT_INTERRUPTED = 130
PROG = "bilatune"

#: Sweep output formats, by the file's extension.
SWEEP_FORMATS = (".csv", ".json", ".jsonl")
#: Plot image formats, by the file's extension.
PLOT_FORMATS = {".png": "png", ".svg": "svg"}
PLOT_KINDS = ("bode", "llewellyn", "region", "sweep", "pareto")


class UsageError(Exception):
    """A bad argument found after parsing; the message starts with the option's name."""


# -- the contract's fields as options --------------------------------------------------------------
@dataclass(frozen=True)
class Field:
    """One contract field exposed as an option."""

    flag: str
    path: str
    kind: str  # "float" or "int"
    unit: str
    help: str

    @property
    def dest(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")


_PLANT = (
    Field("--mv", "plant.mv", "float", "kg", "mass of the haptic master"),
    Field("--bv", "plant.bv", "float", "N·s/m", "viscous friction of the haptic master"),
    Field("--tau1", "plant.tau1", "float", "s", "first time constant of the nanotranslator"),
    Field("--tau2", "plant.tau2", "float", "s", "second time constant of the nanotranslator"),
    Field("--te", "plant.te", "float", "s", "sampling period of the coupling"),
)
_CONTACT = (
    Field("--contact-force", "contact.force", "float", "N", "load on the Hertz tip-sample contact"),
    Field("--tip-radius", "contact.tip_radius", "float", "m", "tip radius"),
    Field("--tip-young", "contact.tip_young", "float", "Pa", "Young's modulus of the tip"),
    Field("--tip-poisson", "contact.tip_poisson", "float", "", "Poisson ratio of the tip"),
    Field("--sample-young", "contact.sample_young", "float", "Pa", "Young's modulus of the sample"),
    Field("--sample-poisson", "contact.sample_poisson", "float", "", "Poisson ratio of the sample"),
)
_SCALING = (
    Field("--af", "scaling.af", "float", "", "force amplification (default felt_force/(kc·d))"),
    Field("--ad", "scaling.ad", "float", "", "motion reduction (default master/slave range)"),
    Field("--felt-force", "scaling.felt_force", "float", "N", "force the operator should feel"),
    Field("--deflection", "scaling.deflection", "float", "m", "deflection felt as --felt-force"),
    Field("--master-range", "scaling.master_range", "float", "m", "motion range of the handle"),
    Field("--slave-range", "scaling.slave_range", "float", "m", "range of the nanotranslator"),
)
_BAND = (
    Field("--w-min", "band.w_min", "float", "rad/s", "lowest frequency of the stability band"),
    Field("--w-max", "band.w_max", "float", "rad/s", "highest frequency of the stability band"),
    Field("--points", "band.points", "int", "", "frequencies of the optimizer's band grid"),
)
_MARGIN = (
    Field("--margin", "margin", "float", "", "safety factor: Gn <= margin·Gn_lim, in (0, 1)"),
)
_WEIGHTS = (
    Field("--weight-contact", "weights.contact", "float", "", "weight of the contact error"),
    Field(
        "--weight-free-motion",
        "weights.free_motion",
        "float",
        "",
        "weight of the free-motion error",
    ),
    Field("--weight-damping", "weights.damping", "float", "", "weight of the damping error"),
)
_REQUIREMENTS = (
    Field(
        "--contact-stiffness-ratio",
        "requirements.contact_stiffness_ratio",
        "float",
        "",
        "require felt/ideal contact stiffness >= this (0-1)",
    ),
    Field(
        "--free-motion-damping",
        "requirements.free_motion_damping",
        "float",
        "N·s/m",
        "require the viscosity felt in free motion <= this",
    ),
)
_GAINS = (
    Field("--kfp", "gains.kfp", "float", "N/m", "integral (stiffness) gain of the PI coupling"),
    Field("--bfp", "gains.bfp", "float", "N·s/m", "proportional (damping) gain of the PI coupling"),
    Field("--gn", "gains.gn", "float", "m/(N·s)", "velocity gain of the slave"),
)
_PROBLEM = (*_PLANT, *_CONTACT, *_SCALING, *_BAND, *_MARGIN)
_TUNE = (*_PROBLEM, *_WEIGHTS, *_REQUIREMENTS)

#: Solver field paths (and option names of solver functions) to the options that set them.
_FLAGS: dict[str, str] = {f.path: f.flag for f in (*_TUNE, *_GAINS)} | {
    "kc": "--kc",
    "kcs": "--kc",
    "scheme": "--scheme",
    "keqs": "--keq",
    "w_range": "--w-range",
    "ad_range": "--ad-range",
    "af_range": "--af-range",
    "results": "--from",
    "gains": "--kfp",
}


def _flag_for(path: str, flags: Mapping[str, str] | None = None) -> str | None:
    """The option behind a solver field path ("scaling.af" → "--af"), if any; ``flags`` are
    the command's own (e.g. ``points`` is ``--plot-points`` for ``plot``)."""
    table = {**_FLAGS, **(flags or {})}
    base = re.sub(r"\[\d+\]$", "", path)
    for p in (path, base):
        if p in table:
            return table[p]
    leaf = base.rpartition(".")[2]
    matches = {flag for p, flag in _FLAGS.items() if p.rpartition(".")[2] == leaf}
    return matches.pop() if len(matches) == 1 else None


def _option_message(err: Exception, flags: Mapping[str, str] | None = None) -> str:
    """Rewrite "scaling.af: must be > 0" as "--af: must be > 0" (unknown paths stay)."""
    msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    m = re.match(r"^([A-Za-z_][\w.\[\]]*): (.*)$", msg)
    if m:
        flag = _flag_for(m.group(1), flags)
        if flag is not None:
            return f"{flag}: {m.group(2)}"
    return msg


# -- argument types --------------------------------------------------------------------------------
def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def _count(text: str) -> int:
    n = _integer(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return n


def _stiffness(text: str) -> float:
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def _pair(text: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected LOW:HIGH, got {text!r}")
    lo, hi = (_number(p) for p in parts)
    return lo, hi


def _number_list(text: str) -> list[float]:
    try:
        return [_stiffness(t) for t in text.split(",") if t.strip()]
    except argparse.ArgumentTypeError as e:
        raise argparse.ArgumentTypeError(f"{e} (in the list {text!r})") from None


def kc_values(spec: str, log: bool = False) -> list[float]:
    """The stiffnesses of ``--kc``: ``a:b:n`` (linear, or logarithmic with ``log``), a comma
    list, or ``@file`` (one kc per line; blank lines and ``#`` comments skipped), in N/m.

    Raises
    ------
    UsageError
        With a message naming ``--kc`` and the reason.
    """
    try:
        if spec.startswith("@"):
            path = Path(spec[1:])
            try:
                text = path.read_text()
            except OSError as e:
                raise UsageError(f"--kc: cannot read {str(path)!r}: {e.strerror}") from None
            items = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
            values = [_stiffness(t) for t in items if t]
        elif ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise UsageError(f"--kc: expected START:STOP:COUNT, got {spec!r}")
            a, b = _stiffness(parts[0]), _stiffness(parts[1])
            n = _integer(parts[2])
            if n < 1:
                raise UsageError(f"--kc: COUNT must be >= 1, got {parts[2]}")
            import numpy as np

            grid = np.geomspace(a, b, n) if log else np.linspace(a, b, n)
            values = [float(v) for v in grid]
        else:
            values = [_stiffness(t) for t in spec.split(",") if t.strip()]
    except argparse.ArgumentTypeError as e:
        raise UsageError(f"--kc: {e}") from None
    if not values:
        raise UsageError(f"--kc: no stiffness in {spec!r}")
    return values


# -- parser ----------------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: "bilatune: error: --kc: must be > 0, got -1", exit 2.

    Negative numbers in any notation ("-6e6", "-1:5:10") are values, not options, so a
    negative ``--af`` is reported as out of range rather than as a missing argument.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d|\.\d)[\w.:+-]*$")

    def error(self, message: str) -> NoReturn:
        message = re.sub(r"^argument ([^:]+): ", r"\1: ", message)
        m = re.match(r"^the following arguments are required: (.*)$", message)
        if m:
            message = f"{m.group(1)}: required"
            if m.group(1) == "command":
                message += " (one of tune, analyze, sweep, pareto, plot, serve; see --help)"
        self.exit(EXIT_BAD_ARGS, f"{PROG}: error: {message}\n")


def _help(f: Field) -> str:
    return f"{f.help} ({f.unit})" if f.unit else f.help


def _add_fields(parser: argparse.ArgumentParser, title: str, fields: Sequence[Field]) -> None:
    group = parser.add_argument_group(title)
    for f in fields:
        group.add_argument(
            f.flag,
            dest=f.dest,
            type=_integer if f.kind == "int" else _number,
            metavar="N" if f.kind == "int" else "X",
            help=_help(f),
        )


def _add_problem(
    parser: argparse.ArgumentParser,
    *,
    tune: bool = True,
    schemes: Sequence[str] = ("fp", "dff", "auto"),
) -> None:
    parser.add_argument("--scheme", choices=schemes, help="coupling scheme (default fp)")
    _add_fields(parser, "plant (defaults: the paper's devices)", _PLANT)
    group = parser.add_argument_group("contact (default none: keq = kc, the worst case)")
    group.add_argument(
        "--hertz",
        action="store_true",
        help="put the Hertz tip-sample contact in series (the paper's silicon tip on glass)",
    )
    for f in _CONTACT:
        group.add_argument(f.flag, dest=f.dest, type=_number, metavar="X", help=_help(f))
    _add_fields(parser, "scaling", _SCALING)
    _add_fields(parser, "stability band", _BAND)
    _add_fields(parser, "margin", _MARGIN)
    if tune:
        _add_fields(parser, "objective weights", _WEIGHTS)
        _add_fields(parser, "requirements (hard limits)", _REQUIREMENTS)


def build_parser() -> argparse.ArgumentParser:
    """The ``bilatune`` argument parser with its six subcommands."""
    parser = _Parser(
        prog=PROG,
        description="Certified gains for bilateral haptic coupling in AFM nanomanipulation. "
        "All quantities SI (N, m, s, rad/s).",
        epilog="exit codes: 0 done, 1 infeasible or failed checks, 2 bad arguments",
    )
    sub = parser.add_subparsers(dest="command", metavar="command", required=True)

    p = sub.add_parser("tune", help="tune certified gains for one cantilever")
    p.add_argument(
        "--kc", type=_stiffness, required=True, metavar="X", help="cantilever stiffness (N/m)"
    )
    p.add_argument("--json", action="store_true", help="print the contract's result JSON")
    _add_problem(p)
    p.set_defaults(run=_cmd_tune)

    p = sub.add_parser("analyze", help="stability and transparency report of given gains")
    p.add_argument(
        "--kc", type=_stiffness, required=True, metavar="X", help="cantilever stiffness (N/m)"
    )
    p.add_argument(
        "--json", action="store_true", help="print the full report as JSON (with curves)"
    )
    _add_fields(p, "gains (required for fp)", _GAINS)
    p.add_argument("--curve-points", type=_count, metavar="N", help="points of the report's curves")
    _add_problem(p, tune=False, schemes=("fp", "dff"))
    p.set_defaults(run=_cmd_analyze, flags={"points": "--curve-points"})

    p = sub.add_parser("sweep", help="tune many stiffnesses, streaming results to a file")
    p.add_argument(
        "--kc",
        required=True,
        metavar="SPEC",
        help="START:STOP:COUNT (with --log: log-spaced), a comma list, or @FILE (one per line)",
    )
    p.add_argument("--log", action="store_true", help="logarithmic spacing of START:STOP:COUNT")
    p.add_argument(
        "--out", metavar="FILE", help="output .csv, .json or .jsonl (default: JSON lines on stdout)"
    )
    p.add_argument("--workers", type=_count, metavar="N", help="local worker processes")
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask cluster at ADDRESS ('local': a LocalCluster)",
    )
    p.add_argument("--chunksize", type=_count, metavar="N", help="stiffnesses per task")
    _add_problem(p)
    p.set_defaults(run=_cmd_sweep)

    p = sub.add_parser("pareto", help="the contact/free-motion front for one cantilever")
    p.add_argument(
        "--kc", type=_stiffness, required=True, metavar="X", help="cantilever stiffness (N/m)"
    )
    p.add_argument(
        "--front-points", type=_count, metavar="N", help="points on the front (default 20)"
    )
    p.add_argument("--json", action="store_true", help="print the front as JSON")
    _add_problem(p, tune=False)
    _add_fields(p, "objective weights", _WEIGHTS[2:])
    _add_fields(p, "requirements (hard limits)", _REQUIREMENTS)
    p.set_defaults(run=_cmd_pareto, flags={"points": "--front-points"})

    p = sub.add_parser("plot", help="draw a plot (PNG or SVG by the file's extension)")
    p.add_argument("kind", choices=PLOT_KINDS, help="what to draw")
    p.add_argument("--kc", type=_stiffness, metavar="X", help="cantilever stiffness (N/m)")
    p.add_argument("--out", metavar="FILE", help="image file, .png or .svg")
    p.add_argument("--json", action="store_true", help="print the plot's data as JSON")
    _add_fields(p, "gains (bode, llewellyn; default: tuned)", _GAINS)
    g = p.add_argument_group("axes")
    g.add_argument("--w-range", type=_pair, metavar="LO:HI", help="frequency axis (rad/s)")
    g.add_argument("--plot-points", type=_count, metavar="N", help="points on the plot's axis")
    g.add_argument("--keq", type=_number_list, metavar="K,K,...", help="region: keq values (N/m)")
    g.add_argument("--ad-range", type=_pair, metavar="LO:HI", help="region: Ad axis")
    g.add_argument("--af-range", type=_pair, metavar="LO:HI", help="region: Af axis")
    g.add_argument(
        "--from", dest="source", metavar="FILE", help="sweep: a sweep's .csv/.json/.jsonl"
    )
    g.add_argument("--front-points", type=_count, metavar="N", help="pareto: points on the front")
    _add_problem(p)
    p.set_defaults(run=_cmd_plot, flags={"points": "--plot-points"})

    p = sub.add_parser("serve", help="serve the REST API (uvicorn)")
    p.add_argument("--host", help="interface to bind (default: BILATUNE_HOST or 127.0.0.1)")
    p.add_argument("--port", type=_integer, help="TCP port (default: BILATUNE_PORT or 8000)")
    p.add_argument(
        "--workers",
        type=_integer,
        metavar="N",
        help="solver processes (default: BILATUNE_WORKERS or 2)",
    )
    p.set_defaults(run=_cmd_serve)
    return parser


# -- request building ------------------------------------------------------------------------------
def _problem(args: argparse.Namespace, fields: Sequence[Field] = _TUNE) -> dict[str, Any]:
    """The solver options the user set, nested as in the contract (unset fields omitted)."""
    out: dict[str, Any] = {}
    if getattr(args, "scheme", None) is not None:
        out["scheme"] = args.scheme
    for f in fields:
        v = getattr(args, f.dest, None)
        if v is None:
            continue
        section, _, leaf = f.path.rpartition(".")
        if section:
            out.setdefault(section, {})[leaf] = v
        else:
            out[leaf] = v
    if getattr(args, "hertz", False):
        out.setdefault("contact", {})
    return out


def _gains(args: argparse.Namespace) -> dict[str, float] | None:
    given = {f.path.split(".")[1]: getattr(args, f.dest) for f in _GAINS}
    if all(v is None for v in given.values()):
        return None
    missing = [f.flag for f in _GAINS if getattr(args, f.dest) is None]
    if missing:
        raise UsageError(f"{missing[0]}: required with --kfp, --bfp and --gn together")
    return {k: float(v) for k, v in given.items()}


# -- human output ----------------------------------------------------------------------------------
_UNITS = {
    "kc": "N/m",
    "keq": "N/m",
    "kfp": "N/m",
    "bfp": "N·s/m",
    "gn": "m/(N·s)",
    "gn_lim": "m/(N·s)",
    "kfp_max": "N/m",
    "bfp_min": "N·s/m",
    "bfp_max": "N·s/m",
    "band": "rad/s",
    "w_c": "rad/s",
    "c1_min": "m/(N·s)",
    "c2_min": "m/(N·s)",
    "c3_min": "m²/(N·s)²",
    "free_motion_damping": "N·s/m",
    "gamma": "N/m",
    "poles": "rad/s",
    "max_real_pole": "rad/s",
    "handle_travel": "m",
    "time_to_cross_slave_range": "s",
    "felt_force_at_deflection": "N",
    "time_ms": "ms",
}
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
    "curves",
}
#: Values longer than this leave the table's value column unpadded (they are sentences).
_VALUE_WIDTH = 24
#: Left out of the table (``--json`` has them): raw poles, and the DFF ways out, which the
#: diagnosis states in words.
_HIDDEN = {"poles", "ways_out"}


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
    section: str, d: Mapping[str, Any], prefix: str = "", fp: bool = True
) -> Iterator[tuple[str, str, str, str]]:
    for k, v in d.items():
        name = f"{prefix}{k}"
        if k in _HIDDEN:
            continue
        if isinstance(v, Mapping):
            yield from _rows(section, v, f"{name}.", fp)
        elif k == "w_c" and v is None and section == "stability" and fp:
            yield section, name, "none below π/Te", ""
        elif v is not None and v != "":
            yield section, name, _value(v, k), _UNITS.get(k, "")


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


def format_result(d: Mapping[str, Any]) -> str:
    """A tuning result (or an analysis report) as a short aligned table with units."""
    rows: list[tuple[str, str, str, str]] = []
    for section in _SECTIONS:
        value = d.get(section)
        if isinstance(value, Mapping) and value:
            rows.extend(_rows(section, value, fp=d.get("scheme") != "dff"))
    for k, v in d.items():
        if k not in _SKIP and k not in _SECTIONS and not isinstance(v, Mapping) and v is not None:
            rows.append(("other", k, _value(v, k), _UNITS.get(k, "")))
    for name, c in (d.get("checks") or {}).items():  # analyze: value, bound, verdict
        verdict = "ok" if c.get("ok") else "FAILS"
        rows.append(
            ("checks", name, _value(c.get("value")), f"bound {_value(c.get('bound'))}  {verdict}")
        )
    if "active" in d:
        rows.append(("active", "constraints", _value(d.get("active") or []), ""))
    s = d.get("solver")
    if isinstance(s, Mapping) and s:
        rows.extend(_rows("solver", {k: s[k] for k in ("iterations", "time_ms") if k in s}))
    out = [_headline(d), _table(rows)]
    if d.get("message"):
        out.append(f"message: {d['message']}")
    diagnosis = d.get("diagnosis")
    if diagnosis:
        out.append("diagnosis:")
        out.append(_format_diagnosis(diagnosis, "  "))
    return "\n".join(x for x in out if x)


def _format_diagnosis(v: Any, indent: str) -> str:
    """Nested diagnosis fields as indented lines; lists of sentences as bullets."""
    lines = []
    if isinstance(v, Mapping):
        for k, x in v.items():
            if isinstance(x, Mapping) or (
                isinstance(x, list)
                and any(isinstance(y, Mapping | list) or len(str(y)) > 40 for y in x)
            ):
                lines.append(f"{indent}{k}:")
                lines.append(_format_diagnosis(x, indent + "  "))
            elif x is not None:
                unit = _UNITS.get(k, "")
                lines.append(f"{indent}{k}: {_value(x, k)}" + (f" {unit}" if unit else ""))
    elif isinstance(v, list):
        for x in v:
            if isinstance(x, Mapping):
                lines.append(
                    _format_diagnosis(x, indent + "  ").replace(indent + "  ", indent + "- ", 1)
                )
            else:
                lines.append(f"{indent}- {_value(x)}")
    else:
        lines.append(f"{indent}{_value(v)}")
    return "\n".join(lines)


def _print_json(value: Any, stream: IO[str] | None = None) -> None:
    out = stream or sys.stdout
    json.dump(value, out, indent=2, allow_nan=False)
    out.write("\n")


# -- commands --------------------------------------------------------------------------------------
def _cmd_tune(args: argparse.Namespace) -> int:
    from .. import solver

    d = solver.tune(args.kc, **_problem(args)).to_dict()
    if args.json:
        _print_json(d)
    else:
        print(format_result(d))
    return EXIT_OK if d.get("status") == "optimal" else EXIT_INFEASIBLE


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .. import solver

    opts = _problem(args, _PROBLEM)
    if args.curve_points is not None:
        opts["points"] = args.curve_points
    gains = _gains(args)
    if gains is None and args.scheme != "dff":
        raise UsageError("--kfp: required (with --bfp and --gn) to analyze the fp scheme")
    d = solver.analyze(args.kc, gains=gains, **opts)
    if args.json:
        _print_json(d)
    else:
        print(format_result(d))
    ok = all(c.get("ok") for c in (d.get("checks") or {}).values())
    ok = ok and (d.get("stability") or {}).get("certified", True) is not False
    return EXIT_OK if ok else EXIT_INFEASIBLE


#: Columns of the pareto table: (header, field of a point; "gains.kfp" reads a gain).
_PARETO_COLUMNS = (
    ("w_contact", "weight_contact"),
    ("w_free", "weight_free_motion"),
    ("contact_err", "contact_error"),
    ("free_err", "free_motion_error"),
    ("ratio", "contact_stiffness_ratio"),
    ("damping N·s/m", "free_motion_damping"),
    ("kfp N/m", "gains.kfp"),
    ("bfp N·s/m", "gains.bfp"),
    ("gn m/(N·s)", "gains.gn"),
    ("certified", "certified"),
    ("w_c rad/s", "w_c"),
)


def _cmd_pareto(args: argparse.Namespace) -> int:
    from .. import solver

    opts = _problem(args, (*_PROBLEM, *_WEIGHTS[2:], *_REQUIREMENTS))
    if args.front_points is not None:
        opts["points"] = args.front_points
    d = solver.pareto(args.kc, **opts).to_dict()
    code = EXIT_OK if d.get("status", "optimal") == "optimal" else EXIT_INFEASIBLE
    if args.json:
        _print_json(d)
        return code
    scaling = d.get("scaling") or {}
    print(
        f"pareto  {d.get('status', '')}  kc = {_value(d.get('kc'))} N/m  "
        f"keq = {_value(d.get('keq'))} N/m  af = {_value(scaling.get('af'))}  "
        f"ad = {_value(scaling.get('ad'))}".replace("    ", "  ")
    )
    points = d.get("points") or []
    cells = [[_cell(p, field) for _, field in _PARETO_COLUMNS] for p in points]
    keep = [j for j in range(len(_PARETO_COLUMNS)) if any(c[j] != "" for c in cells)]
    table = [[_PARETO_COLUMNS[j][0] for j in keep]]
    table += [[_value(c[j]) for j in keep] for c in cells]
    if points:
        ws = [max(len(r[i]) for r in table) for i in range(len(keep))]
        for r in table:
            print("  ".join(f"{c:>{w}}" for c, w in zip(r, ws, strict=True)))
    if d.get("diagnosis"):
        print("diagnosis:")
        print(_format_diagnosis(d["diagnosis"], "  "))
    return code


# -- sweep -----------------------------------------------------------------------------------------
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


def _cell(d: Mapping[str, Any], column: str) -> Any:
    v: Any = d
    for part in column.split("."):
        v = v.get(part) if isinstance(v, Mapping) else None
    if isinstance(v, list):
        return ";".join(str(x) for x in v)
    if isinstance(v, Mapping):
        return json.dumps(v, separators=(",", ":"))
    return "" if v is None else v


class SweepWriter:
    """Writes results to a .csv, .json or .jsonl stream one at a time, flushing each."""

    def __init__(self, stream: IO[str], fmt: str, columns: Sequence[str]) -> None:
        self.stream, self.fmt, self.count = stream, fmt, 0
        self._csv = csv.DictWriter(stream, fieldnames=list(columns), extrasaction="ignore")
        if fmt == ".csv":
            self._csv.writeheader()
        elif fmt == ".json":
            stream.write("[")
        stream.flush()

    def write(self, d: Mapping[str, Any]) -> None:
        if self.fmt == ".csv":
            self._csv.writerow({c: _cell(d, c) for c in self._csv.fieldnames})
        elif self.fmt == ".json":
            self.stream.write(("," if self.count else "") + "\n" + json.dumps(d, allow_nan=False))
        else:
            self.stream.write(json.dumps(d, allow_nan=False) + "\n")
        self.count += 1
        self.stream.flush()

    def close(self) -> None:
        if self.fmt == ".json":
            self.stream.write("\n]\n" if self.count else "]\n")
        self.stream.flush()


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


def read_sweep(path: Path) -> list[dict[str, Any]]:
    """Results from a sweep file (.csv, .json or .jsonl), as nested dicts."""
    fmt = path.suffix.lower()
    if fmt not in SWEEP_FORMATS:
        raise UsageError(f"--from: must end in .csv, .json or .jsonl, got {str(path)!r}")
    try:
        text = path.read_text()
    except OSError as e:
        raise UsageError(f"--from: cannot read {str(path)!r}: {e.strerror}") from None
    try:
        if fmt == ".json":
            rows = json.loads(text)
            if not isinstance(rows, list):
                raise UsageError(f"--from: {str(path)!r} is not a JSON list of results")
            return rows
        if fmt == ".jsonl":
            return [json.loads(ln) for ln in text.splitlines() if ln.strip()]
    except json.JSONDecodeError as e:
        raise UsageError(f"--from: {str(path)!r} is not valid JSON: {e}") from None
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


@contextlib.contextmanager
def _executor(args: argparse.Namespace) -> Iterator[Executor | None]:
    """None (serial), a local process pool (--workers) or a Dask executor (--dask)."""
    from .. import solver

    if args.dask:
        import importlib
        import logging

        try:
            dist: Any = importlib.import_module("distributed")  # untyped; optional extra
        except ImportError:
            raise UsageError("--dask: needs the dask extra: pip install 'bilatune[dask]'") from None

        cluster: Any = None
        try:
            if args.dask == "local":
                cluster = dist.LocalCluster(
                    n_workers=args.workers or os.cpu_count() or 1,
                    threads_per_worker=1,  # the solvers are not thread-safe
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                client = dist.Client(cluster)
            else:
                client = dist.Client(args.dask, timeout="10s")
        except (OSError, TimeoutError, ValueError) as e:
            if cluster is not None:
                cluster.close()
            raise UsageError(f"--dask: cannot connect to {args.dask!r}: {e}") from None
        try:
            client.run(solver.warmup)
            yield client.get_executor()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif args.workers and args.workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=args.workers, initializer=_worker_init)
        try:
            yield pool
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    else:
        yield None


def _worker_init() -> None:
    """Initializer of local sweep workers: Ctrl-C is the parent's to handle; warm the solvers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from .. import solver

    solver.warmup()


@contextlib.contextmanager
def _deferred_interrupt() -> Iterator[Callable[[], bool]]:
    """Make Ctrl-C set a flag, checked between results, instead of raising inside a solve.

    CasADi turns a KeyboardInterrupt raised during a solve into a RuntimeError, or drops it,
    so the sweep stops cleanly between two results instead. A second Ctrl-C raises at once.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    hit = threading.Event()

    def handler(signum: int, frame: Any) -> None:
        if hit.is_set():
            raise KeyboardInterrupt
        hit.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield hit.is_set
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _progress(total: int) -> Iterator[Callable[[], None]]:
    """A tqdm bar on stderr when stderr is a terminal; yields its step function."""
    from tqdm import tqdm

    bar = tqdm(total=total, unit="kc", file=sys.stderr, disable=not sys.stderr.isatty())
    try:
        yield lambda: bar.update(1)
    finally:
        bar.close()


def _cmd_sweep(args: argparse.Namespace) -> int:
    kcs = kc_values(args.kc, args.log)
    fmt = ".jsonl" if args.out is None else Path(args.out).suffix.lower()
    if fmt not in SWEEP_FORMATS:
        raise UsageError(f"--out: must end in .csv, .json or .jsonl, got {args.out!r}")
    if args.dask and args.workers and args.dask != "local":
        raise UsageError("--workers: a remote --dask cluster brings its own workers")
    opts = _problem(args)
    columns = CSV_COLUMNS + (CSV_DFF_COLUMNS if opts.get("scheme") in ("dff", "auto") else ())
    from .. import solver

    counts: dict[str, int] = {}
    start = time.perf_counter()
    writer: SweepWriter | None = None
    where = "stdout" if args.out is None else args.out
    try:
        with contextlib.ExitStack() as stack:  # unwinds progress, file, then the workers
            interrupted = stack.enter_context(_deferred_interrupt())
            executor = stack.enter_context(_executor(args))
            # Serially, one case per chunk: each result reaches the file as soon as it is done.
            chunksize = args.chunksize or (1 if executor is None else None)
            results = solver.iter_sweep(kcs, executor=executor, chunksize=chunksize, **opts)
            # The first result comes before the file: a bad shared option raises ValueError
            # (exit 2) without leaving an empty file behind.
            first = next(results, None)
            stream = sys.stdout if args.out is None else stack.enter_context(_open_out(args.out))
            writer = SweepWriter(stream, fmt, columns)
            stack.callback(writer.close)
            step = stack.enter_context(_progress(len(kcs)))
            for r in itertools.chain([] if first is None else [first], results):
                d = r.to_dict()
                writer.write(d)
                counts[d["status"]] = counts.get(d["status"], 0) + 1
                step()
                if interrupted():
                    raise KeyboardInterrupt
    except KeyboardInterrupt:
        kept = 0 if writer is None else writer.count
        print(f"{PROG}: interrupted: kept {kept} of {len(kcs)} results in {where}", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) or "no results"
    elapsed = time.perf_counter() - start
    print(
        f"{PROG}: {len(kcs)} stiffnesses in {elapsed:.1f} s -> {where}: {summary}", file=sys.stderr
    )
    return EXIT_OK


def _open_out(path: str) -> IO[str]:
    try:
        return open(path, "w", newline="", encoding="utf-8")
    except OSError as e:
        raise UsageError(f"--out: cannot write {path!r}: {e.strerror}") from None


# -- plot ------------------------------------------------------------------------------------------
def _plot_options(args: argparse.Namespace) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    if args.kind == "sweep":
        if args.source is None:
            raise UsageError("--from: required for the sweep plot (a sweep's .csv/.json/.jsonl)")
        opts["results"] = read_sweep(Path(args.source))
        given = [f.flag for f in (*_TUNE, *_GAINS) if getattr(args, f.dest) is not None]
        if args.kc is not None:
            given.insert(0, "--kc")
        if given:
            raise UsageError(f"{given[0]}: not used by the sweep plot (it reads --from)")
        return opts
    if args.source is not None:
        raise UsageError(f"--from: only for the sweep plot, not {args.kind}")
    opts.update(_problem(args))
    if args.kc is not None:
        opts["kc"] = args.kc
    gains = _gains(args)
    if gains is not None:
        opts["gains"] = gains
    extra = {
        "w_range": args.w_range,
        "points": args.plot_points,
        "keqs": args.keq,
        "ad_range": args.ad_range,
        "af_range": args.af_range,
    }
    if args.kind == "pareto":
        if args.plot_points is not None:
            raise UsageError("--plot-points: not for the pareto plot (use --front-points)")
        extra["points"] = args.front_points
        args.flags = {"points": "--front-points"}
    elif args.front_points is not None:
        raise UsageError(f"--front-points: only for the pareto plot, not {args.kind}")
    opts.update({k: v for k, v in extra.items() if v is not None})
    return opts


def _cmd_plot(args: argparse.Namespace) -> int:
    fmt = None
    if args.out is not None:
        fmt = PLOT_FORMATS.get(Path(args.out).suffix.lower())
        if fmt is None:
            raise UsageError(f"--out: must end in .png or .svg, got {args.out!r}")
    elif not args.json:
        raise UsageError("--out: required (a .png or .svg file) unless --json")
    opts = _plot_options(args)
    from ..solver.plotdata import InfeasiblePlotError, plot_data

    try:
        data = plot_data(args.kind, **opts)
    except InfeasiblePlotError as e:
        print(format_result(e.result))
        print(f"{PROG}: nothing to plot: {_option_message(e)}", file=sys.stderr)
        return EXIT_INFEASIBLE
    if args.out is not None and fmt is not None:
        from .plots import render

        image = render(args.kind, data, fmt)
        try:
            Path(args.out).write_bytes(image)
        except OSError as e:
            raise UsageError(f"--out: cannot write {args.out!r}: {e.strerror}") from None
    if args.json:
        _print_json(data)
    return EXIT_OK


# -- serve -----------------------------------------------------------------------------------------
def _cmd_serve(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from .settings import Settings

    given = {"host": args.host, "port": args.port, "workers": args.workers}
    given = {k: v for k, v in given.items() if v is not None}
    try:
        settings = Settings(**given)  # options over BILATUNE_* variables over defaults
    except ValidationError as e:
        err = e.errors()[0]
        name = str(err["loc"][0]) if err.get("loc") else ""
        where = f"--{name}" if name in given else f"BILATUNE_{name.upper()}"
        raise UsageError(f"{where}: {err['msg']}") from None
    # The app builds its own Settings from the environment: hand it the same values.
    for name, value in given.items():
        os.environ[f"BILATUNE_{name.upper()}"] = str(value)
    import uvicorn

    uvicorn.run(
        "bilatune.app.main:app",
        host=settings.host,
        port=settings.port,
        log_level=settings.log_level,
    )
    return EXIT_OK


# -- entry point -----------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bilatune`` with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    0 done, 1 infeasible (or failed checks), 2 bad arguments (one line on stderr), 130
    interrupted.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a bad argument (2, already reported)
        return int(e.code) if isinstance(e.code, int) else EXIT_BAD_ARGS
    try:
        code: int = args.run(args)
        return code
    except UsageError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
    except ValueError as e:  # the solver's bad input: the message starts with the field path
        print(f"{PROG}: error: {_option_message(e, getattr(args, 'flags', None))}", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `bilatune sweep ... | head`
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return EXIT_OK
    return EXIT_BAD_ARGS
