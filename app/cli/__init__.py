"""bilatune's command line: ``tune``, ``analyze``, ``sweep``, ``pareto``, ``simulate``,
``export``, ``plot``, ``serve``.

Thin, like the rest of app/: it parses, calls the engine, and formats. The options are the
engine's request fields, generated from their definitions (``--af`` is ``scaling.af``,
``--w-max`` is ``band.w_max``); an engine ``ValidationError`` is reported against the option
that set its field ("--af: must be > 0, got -1.0"), from the error's ``field``.

- ``options``: the options from the definitions, the command line's own syntaxes.
- ``parser``: the argument parser; ``commands``: the subcommands; ``output``: the tables;
  ``executors``: local pools, Dask, Ctrl-C and progress.

Exit codes: 0 done, 1 infeasible (the diagnosis is printed), failed checks (``analyze``) or
not bounded (``simulate``), 2 bad arguments (one line on stderr, no traceback), 130
interrupted.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Sequence

from ...solver.plotdata import PLOT_KINDS
from .commands import EXIT_INFEASIBLE, EXIT_INTERRUPTED, EXIT_OK
from .options import UsageError, flag_for, kc_values
from .parser import EXIT_BAD_ARGS, PROG, build_parser

__all__ = [
    "EXIT_BAD_ARGS",
    "EXIT_INFEASIBLE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "PLOT_KINDS",
    "UsageError",
    "build_parser",
    "kc_values",
    "main",
    "option_message",
]


def option_message(err: ValueError, args: object = None) -> str:
    """An engine error as the command line says it: its field replaced by the option's flag.

    The field comes from the error (``err.field``), never from its message; a field that no
    option of the command sets is kept as the engine named it.
    """
    field = getattr(err, "field", None)
    reason = getattr(err, "reason", None)
    if field is None or reason is None:
        return str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    options = getattr(args, "cli_options", [])
    extra = getattr(args, "cli_extra", {})
    flag = flag_for(field, options, {"kc": "--kc", **extra})
    return f"{flag or field}: {reason}" if field else reason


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
    except ValueError as e:  # the engine's bad input: err.field is the field's path
        print(f"{PROG}: error: {option_message(e, args)}", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `bilatune sweep ... | head`
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return EXIT_OK
    return EXIT_BAD_ARGS
