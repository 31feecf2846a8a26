"""The ``bilatune`` argument parser: subcommands whose options are the engine's fields.

Each command's options come from its ``solver.requests.RequestDef`` (``options_for``); the
tables below are the command line's own: which request a command takes, the flag of each
command's ``points``, and the options that are not request fields (output, workers, ...).
"""

from __future__ import annotations

import argparse
import re
from typing import Any, NoReturn

from ...identify.run import KINDS
from ...models._validate import specs
from ...solver.plotdata import PLOT_KINDS
from ...solver.requests import (
    ANALYZE,
    EXPORT,
    PARETO,
    PLOT_APPROACH,
    PLOT_BODE,
    PLOT_LLEWELLYN,
    PLOT_PARETO,
    PLOT_REGION,
    PLOT_SWEEP,
    SIMULATE,
    SWEEP,
    TUNE,
)
from .options import CliOption, add_options, count, integer, options_for

__all__ = ["EXIT_BAD_ARGS", "IDENTIFY_OPTIONS", "OPTIONS", "PLOT_OPTIONS", "PROG", "build_parser"]

PROG = "bilatune"
EXIT_BAD_ARGS = 2

#: Each command's request options.
OPTIONS: dict[str, list[CliOption]] = {
    "tune": options_for(TUNE),
    "analyze": options_for(ANALYZE, flags={"points": "--curve-points"}),
    "sweep": options_for(SWEEP, skip={"kc"}),
    "pareto": options_for(PARETO, flags={"points": "--front-points"}),
    "simulate": options_for(SIMULATE),
    "export": options_for(EXPORT),
}
#: Each plot kind's request options; ``points`` is --plot-points, a front's --front-points.
PLOT_OPTIONS: dict[str, list[CliOption]] = {
    "bode": options_for(PLOT_BODE, flags={"points": "--plot-points"}),
    "llewellyn": options_for(PLOT_LLEWELLYN, flags={"points": "--plot-points"}),
    "region": options_for(PLOT_REGION, flags={"points": "--plot-points"}),
    "sweep": options_for(PLOT_SWEEP, skip={"kc"}),
    "pareto": options_for(PLOT_PARETO, flags={"points": "--front-points"}),
    "approach": options_for(PLOT_APPROACH),
}

#: Each identification's options (its scalars: ``identify.options``).
IDENTIFY_OPTIONS: dict[str, list[CliOption]] = {
    kind: [
        CliOption(spec.flag or "--" + name.replace("_", "-"), name, spec, f"{kind} options")
        for name, spec in specs(k.options).items()
    ]
    for kind, k in KINDS.items()
}


def _plot_union() -> list[CliOption]:
    """Every plot option once, by flag (a field shared by kinds is one option)."""
    seen: dict[str, CliOption] = {}
    for opts in PLOT_OPTIONS.values():
        for o in opts:
            seen.setdefault(o.flag, o)
    return list(seen.values())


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
                message += (
                    " (one of tune, analyze, sweep, pareto, simulate, export, plot, serve; "
                    "see --help)"
                )
        self.exit(EXIT_BAD_ARGS, f"{PROG}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``bilatune`` argument parser with its subcommands."""
    from . import commands

    parser = _Parser(
        prog=PROG,
        description="Certified gains for bilateral haptic coupling in AFM nanomanipulation. "
        "All quantities SI (N, m, s, rad/s).",
        epilog="exit codes: 0 done, 1 infeasible or failed checks, 2 bad arguments",
    )
    sub = parser.add_subparsers(dest="command", metavar="command", required=True)

    p = sub.add_parser("tune", help="tune certified gains for one cantilever")
    p.add_argument("--json", action="store_true", help="print the contract's result JSON")
    p.add_argument(
        "--records",
        nargs=3,
        metavar=("MASTER", "STAGE", "THERMAL"),
        help="identify the plant and kc from three CSV records (the haptic master, the stage, "
        "the cantilever's thermal noise) and tune with them (--kc then optional)",
    )
    add_options(p, OPTIONS["tune"], hertz=True)
    p.set_defaults(run=commands.tune)

    p = sub.add_parser("identify", help="identify the master, the stage or the cantilever")
    kinds = p.add_subparsers(dest="kind", metavar="kind", required=True)
    for kind, opts in IDENTIFY_OPTIONS.items():
        k = kinds.add_parser(kind, help=KINDS[kind].summary)
        k.add_argument("file", metavar="FILE", help="the record: a CSV with a header ('-': stdin)")
        k.add_argument("--json", action="store_true", help="print the result's JSON")
        k.add_argument("--plot", metavar="FILE", help="draw the fit to FILE (.png or .svg)")
        add_options(k, opts)
        k.set_defaults(run=commands.identify)

    p = sub.add_parser("analyze", help="stability and transparency report of given gains")
    p.add_argument(
        "--json", action="store_true", help="print the full report as JSON (with curves)"
    )
    add_options(p, OPTIONS["analyze"], required={"kc"}, hertz=True)
    p.set_defaults(run=commands.analyze)

    p = sub.add_parser("sweep", help="tune many stiffnesses, streaming results to a file")
    p.add_argument(
        "--kc",
        required=True,
        metavar="SPEC",
        help="cantilever stiffnesses (N/m): START:STOP:COUNT (with --log: log-spaced), a "
        "comma list, or @FILE (one per line)",
    )
    p.add_argument("--log", action="store_true", help="logarithmic spacing of START:STOP:COUNT")
    p.add_argument(
        "--out", metavar="FILE", help="output .csv, .json or .jsonl (default: JSON lines on stdout)"
    )
    p.add_argument("--workers", type=count, metavar="N", help="local worker processes")
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask cluster at ADDRESS ('local': a LocalCluster)",
    )
    p.add_argument("--chunksize", type=count, metavar="N", help="stiffnesses per task")
    add_options(p, OPTIONS["sweep"], hertz=True)
    p.set_defaults(run=commands.sweep)

    p = sub.add_parser("pareto", help="the contact/free-motion front for one cantilever")
    p.add_argument("--json", action="store_true", help="print the front as JSON")
    add_options(p, OPTIONS["pareto"], required={"kc"}, hertz=True)
    p.set_defaults(run=commands.pareto)

    p = sub.add_parser(
        "simulate", help="the approach-retract in time: pull-in, contact, pull-off, verdict"
    )
    p.add_argument(
        "--out", metavar="FILE", help="write the series (.csv) or the whole result (.json)"
    )
    p.add_argument("--json", action="store_true", help="print the contract's result JSON")
    add_options(p, OPTIONS["simulate"], required={"kc"}, hertz=True)
    p.set_defaults(run=commands.simulate)

    p = sub.add_parser("export", help="the controller to embed: a C header or JSON coefficients")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--c", dest="c_header", action="store_true", help="a C99 header")
    fmt.add_argument("--json", action="store_true", help="JSON coefficients (the default)")
    p.add_argument("--out", metavar="FILE", help="write to FILE instead of stdout")
    add_options(p, OPTIONS["export"], required={"kc"}, hertz=True)
    p.set_defaults(run=commands.export)

    p = sub.add_parser("plot", help="draw a plot (PNG or SVG by the file's extension)")
    p.add_argument("kind", choices=PLOT_KINDS, help="what to draw")
    p.add_argument("--out", metavar="FILE", help="image file, .png or .svg")
    p.add_argument("--json", action="store_true", help="print the plot's data as JSON")
    p.add_argument(
        "--from", dest="source", metavar="FILE", help="sweep plot: a sweep's .csv/.json/.jsonl"
    )
    add_options(p, _plot_union(), hertz=True)
    p.set_defaults(run=commands.plot)

    p = sub.add_parser("serve", help="serve the REST API (uvicorn)")
    p.add_argument("--host", help="interface to bind (default: BILATUNE_HOST or 127.0.0.1)")
    p.add_argument("--port", type=integer, help="TCP port (default: BILATUNE_PORT or 8000)")
    p.add_argument(
        "--workers",
        type=integer,
        metavar="N",
        help="solver processes (default: BILATUNE_WORKERS or 2)",
    )
    p.set_defaults(run=commands.serve)
    return parser
