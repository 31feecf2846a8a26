"""The subcommands: parse, call the engine, format. Thin, like the rest of app/."""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from ...models import Plant
from ...models._validate import specs
from ...sim.experiment import Experiment
from ...solver import result as res
from ...solver.io import CSV_COLUMNS, CSV_DFF_COLUMNS, SWEEP_FORMATS, SweepWriter, read_sweep
from .executors import deferred_interrupt, executor, progress
from .options import CliOption, UsageError, collect, kc_values
from .output import format_pareto, format_result, format_simulation, print_json
from .parser import OPTIONS, PLOT_OPTIONS, PROG

__all__ = [
    "EXIT_INFEASIBLE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "analyze",
    "export",
    "identify",
    "pareto",
    "plot",
    "serve",
    "simulate",
    "sweep",
    "tune",
]

EXIT_OK = 0
EXIT_INFEASIBLE = 1
EXIT_INTERRUPTED = 130
#: Plot image formats, by the file's extension.
PLOT_FORMATS = {".png": "png", ".svg": "svg"}
#: Output formats of ``simulate --out``, by the file's extension.
SIMULATE_FORMATS = (".csv", ".json")
#: The defaults a simulation's length is estimated with (s), from the option specs.
_DURATION: float = specs(Experiment)["duration"].default
_TE: float = specs(Plant)["te"].default
#: Simulations longer than this (samples) show a progress bar on a terminal.
PROGRESS_SAMPLES = 50_000


def _use(args: argparse.Namespace, options: list[CliOption], extra: dict[str, str]) -> None:
    """Remember the options behind this command's fields, for its error messages."""
    args.cli_options = options
    args.cli_extra = extra


def _options(args: argparse.Namespace, name: str, extra: dict[str, str] | None = None) -> Any:
    """The engine options of command ``name`` from its flags (remembered for its errors)."""
    opts = collect(args, OPTIONS[name])
    _use(args, OPTIONS[name], extra or {})
    return opts


def _solve(args: argparse.Namespace, name: str) -> dict[str, Any]:
    """The result JSON of engine function ``name`` on the command's options."""
    from ... import solver

    d: dict[str, Any] = getattr(solver, name)(**_options(args, name)).to_dict()
    return d


def _show(args: argparse.Namespace, d: Any, text: Callable[[], str]) -> None:
    """The result as JSON with --json, else as ``text()``."""
    if args.json:
        print_json(d)
    else:
        print(text())


def _record(kind: str, path: str, options: dict[str, Any] | None = None) -> Any:
    """A CSV record identified (its errors name the file)."""
    from ... import identify as idf

    try:
        if path == "-":
            columns = idf.read_csv(sys.stdin.buffer.read())
        else:
            with open(path, "rb") as fh:
                columns = idf.read_csv(iter(lambda: fh.read(1 << 20), b""))
    except OSError as e:
        raise UsageError(f"{path}: {e.strerror or e}") from None
    try:
        return idf.identify(kind, columns, **(options or {}))
    except ValueError as e:
        field = getattr(e, "field", None)
        reason = getattr(e, "reason", None) or str(e)
        raise UsageError(f"{path}: {field + ': ' if field else ''}{reason}") from None


def _tune_with_records(opts: dict[str, Any], paths: list[str]) -> dict[str, Any]:
    """The tuning's request completed by three records (the user's options win)."""
    from ... import identify as idf

    m, s, c = (_record(k, p) for k, p in zip(("master", "stage", "cantilever"), paths, strict=True))
    got = idf.combine(m, s, c)
    opts.setdefault("kc", got["kc"])
    opts["plant"] = {**got["plant"], **opts.get("plant", {})}
    lo, hi = got["kc_interval"]
    lines = [
        f"identified: mv {m.plant.mv:.4g} kg, bv {m.plant.bv or float('nan'):.4g} N·s/m, "
        f"te {m.plant.te:.4g} s; tau1 {s.plant.tau1:.4g} s, tau2 {s.plant.tau2:.4g} s; "
        f"kc {got['kc']:.4g} N/m [{lo:.4g}, {hi:.4g}]",
    ]
    for r in (m, s, c):
        lines += [f"  warning ({r.kind}): {w.code}: {w.message}" for w in r.warnings]
    opts.setdefault("uncertainty", got["uncertainty"])
    lines.append("robust tuning over the identified 95 % intervals")
    print("\n".join(lines), file=sys.stderr)
    return opts


def tune(args: argparse.Namespace) -> int:
    """``bilatune tune``: certified gains for one cantilever (or from three records)."""
    from ... import solver

    opts = _options(args, "tune")
    if args.records:
        opts = _tune_with_records(opts, list(args.records))
    elif "kc" not in opts:
        raise UsageError("--kc: required (or --records MASTER STAGE THERMAL)")
    d = solver.tune(**opts).to_dict()
    _show(args, d, lambda: format_result(d))
    return EXIT_OK if d.get("status") == "optimal" else EXIT_INFEASIBLE


def identify(args: argparse.Namespace) -> int:
    """``bilatune identify KIND FILE``: a record's estimates with their 95 % intervals."""
    from .parser import IDENTIFY_OPTIONS

    options = IDENTIFY_OPTIONS[args.kind]
    opts = collect(args, options)
    _use(args, options, {})
    fmt = PLOT_FORMATS.get(Path(args.plot).suffix.lower(), "") if args.plot else ""
    if args.plot and not fmt:
        raise UsageError(f"--plot: {args.plot}: the file must end in .png or .svg")
    r = _record(args.kind, args.file, opts)
    d = r.to_dict()
    if args.plot:
        from ... import identify as idf
        from ..plots import render

        with (
            open(args.file, "rb")
            if args.file != "-"
            else contextlib.nullcontext(sys.stdin.buffer) as fh
        ):
            columns = idf.read_csv(fh.read())
        Path(args.plot).write_bytes(
            render("identify", idf.plot_data(args.kind, columns, **opts), fmt)
        )
    if args.json:
        print_json(d)
        return EXIT_OK
    print(
        f"{args.kind}: NRMSE {d['fit']['nrmse']:.3g}, {d['fit']['samples']} samples, "
        f"whiteness p {d['fit']['whiteness_p'] if d['fit']['whiteness_p'] is not None else 'n/a'}"
    )
    for name, e in d["estimates"].items():
        if e is not None:
            print(f"  {name:<10} {e['value']:<12.6g} [{e['low']:.6g}, {e['high']:.6g}]")
    for w in d["warnings"]:
        print(f"  warning: {w['code']}: {w['message']}")
    if "plant" in d:
        print(f"  plant: {json.dumps(d['plant'])}")
        print(f"  uncertainty: {json.dumps(d['uncertainty'])}")
    return EXIT_OK


def analyze(args: argparse.Namespace) -> int:
    """``bilatune analyze``: the report on given gains (exit 1 if a check fails, or if the
    robust certificate of a given uncertainty is not proven: false or undecided)."""
    d = _solve(args, "analyze")
    _show(args, d, lambda: format_result(d, res.AnalyzeResult))
    stability = d.get("stability") or {}
    ok = all(c.get("ok") for c in (d.get("checks") or {}).values())
    ok = ok and stability.get("certified", True) is not False
    if "robust" in stability:  # the box was asked for: the nominal plant alone does not do
        ok = ok and stability["robust"].get("certified") is True
    return EXIT_OK if ok else EXIT_INFEASIBLE


def pareto(args: argparse.Namespace) -> int:
    """``bilatune pareto``: the contact/free-motion front."""
    d = _solve(args, "pareto")
    _show(args, d, lambda: format_pareto(d))
    return EXIT_OK if d.get("status") == "optimal" else EXIT_INFEASIBLE


def simulate(args: argparse.Namespace) -> int:
    """``bilatune simulate``: the approach-retract in time (exit 1 if it is not bounded)."""
    from ... import solver
    from ...solver.simulate import NoGainsError

    if args.out is not None and Path(args.out).suffix.lower() not in SIMULATE_FORMATS:
        raise UsageError(f"--out: must end in .csv or .json, got {args.out!r}")
    opts = _options(args, "simulate")
    exp = opts.get("experiment") or {}
    plant = opts.get("plant") or {}
    samples = exp.get("duration", _DURATION) / plant.get("te", _TE)
    try:
        with progress(100, unit="%") as step:
            done = [0]

            def advance(fraction: float) -> None:
                while done[0] < int(100 * fraction):
                    done[0] += 1
                    step()

            cb = advance if samples > PROGRESS_SAMPLES else None
            r = solver.simulate(**opts, progress=cb)
    except NoGainsError as e:
        print(format_result(e.result))
        print(f"{PROG}: nothing to simulate: {e.reason}", file=sys.stderr)
        return EXIT_INFEASIBLE
    d = r.to_dict()
    if args.out is not None:
        text = r.to_csv() if args.out.lower().endswith(".csv") else _json_text(d)
        try:
            Path(args.out).write_text(text, encoding="utf-8")
        except OSError as e:
            raise UsageError(f"--out: cannot write {args.out!r}: {e.strerror}") from None
    if args.json:
        print_json(d)
    else:
        print(format_simulation(d))
    return EXIT_OK if d["verdict"]["bounded"] else EXIT_INFEASIBLE


def _json_text(d: Any) -> str:
    import io

    buf = io.StringIO()
    print_json(d, buf)
    return buf.getvalue()


def export(args: argparse.Namespace) -> int:
    """``bilatune export``: the controller to embed, a C header (--c) or JSON coefficients."""
    from ... import solver

    opts = _options(args, "export")
    out = solver.export_controller(fmt="c" if args.c_header else "json", **opts)
    text = out if isinstance(out, str) else _json_text(out)
    if args.out is None:
        sys.stdout.write(text)
        return EXIT_OK
    try:
        Path(args.out).write_text(text, encoding="utf-8")
    except OSError as e:
        raise UsageError(f"--out: cannot write {args.out!r}: {e.strerror}") from None
    print(f"{PROG}: {opts.get('scheme', 'fp')} controller -> {args.out}", file=sys.stderr)
    return EXIT_OK


def sweep(args: argparse.Namespace) -> int:
    """``bilatune sweep``: many stiffnesses, each result streamed to the file when done."""
    kcs = kc_values(args.kc, args.log)
    fmt = ".jsonl" if args.out is None else Path(args.out).suffix.lower()
    if fmt not in SWEEP_FORMATS:
        raise UsageError(f"--out: must end in .csv, .json or .jsonl, got {args.out!r}")
    if args.dask and args.workers and args.dask != "local":
        raise UsageError("--workers: a remote --dask cluster brings its own workers")
    opts = _options(args, "sweep", {"kc": "--kc"})
    columns = CSV_COLUMNS + (CSV_DFF_COLUMNS if opts.get("scheme") in ("dff", "auto") else ())
    from ... import solver

    counts: dict[str, int] = {}
    start = time.perf_counter()
    writer: SweepWriter | None = None
    where = "stdout" if args.out is None else args.out
    try:
        with contextlib.ExitStack() as stack:  # unwinds progress, file, then the workers
            interrupted = stack.enter_context(deferred_interrupt())
            ex = stack.enter_context(executor(args.workers, args.dask))
            # The engine's chunks are solved as batches and reach the file chunk by chunk.
            results = solver.iter_sweep(kcs, executor=ex, chunksize=args.chunksize, **opts)
            # The first result comes before the file: a bad shared option raises (exit 2)
            # without leaving an empty file behind.
            first = next(results, None)
            stream = sys.stdout if args.out is None else stack.enter_context(_open_out(args.out))
            writer = SweepWriter(stream, fmt, columns)
            stack.callback(writer.close)
            step = stack.enter_context(progress(len(kcs)))
            for r in itertools.chain([] if first is None else [first], results):
                writer.write(r)
                counts[r.status] = counts.get(r.status, 0) + 1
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


@contextlib.contextmanager
def _open_out(path: str) -> Iterator[IO[str]]:
    try:
        f = open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed below
    except OSError as e:
        raise UsageError(f"--out: cannot write {path!r}: {e.strerror}") from None
    with f:
        yield f


def _plot_options(args: argparse.Namespace) -> dict[str, Any]:
    """The plot kind's options; options of other kinds are named as errors."""
    kind = args.kind
    mine = PLOT_OPTIONS[kind]
    own = {o.flag for o in mine}
    if kind == "sweep":
        if args.source is None:
            raise UsageError("--from: required for the sweep plot (a sweep's .csv/.json/.jsonl)")
        given = [
            o.flag
            for opts in PLOT_OPTIONS.values()
            for o in opts
            if getattr(args, o.dest, None) is not None
        ]
        if given:
            raise UsageError(f"{given[0]}: not used by the sweep plot (it reads --from)")
        try:
            rows = read_sweep(args.source)
        except OSError as e:
            raise UsageError(f"--from: cannot read {args.source!r}: {e.strerror}") from None
        except ValueError as e:
            raise UsageError(f"--from: {getattr(e, 'reason', e)}") from None
        _use(args, [], {"results": "--from"})
        return {"results": rows}
    if args.source is not None:
        raise UsageError(f"--from: only for the sweep plot, not {kind}")
    if kind == "pareto" and getattr(args, "plot_points", None) is not None:
        raise UsageError("--plot-points: not for the pareto plot (use --front-points)")
    if kind != "pareto" and getattr(args, "front_points", None) is not None:
        raise UsageError(f"--front-points: only for the pareto plot, not {kind}")
    others = {o.flag: o for opts in PLOT_OPTIONS.values() for o in opts if o.flag not in own}
    for flag, o in others.items():
        if getattr(args, o.dest, None) is not None:
            raise UsageError(f"{flag}: unknown option of the {kind} plot")
    _use(args, mine, {})
    return collect(args, mine)


def plot(args: argparse.Namespace) -> int:
    """``bilatune plot KIND``: draw a plot, or print its data with --json."""
    fmt = None
    if args.out is not None:
        fmt = PLOT_FORMATS.get(Path(args.out).suffix.lower())
        if fmt is None:
            raise UsageError(f"--out: must end in .png or .svg, got {args.out!r}")
    elif not args.json:
        raise UsageError("--out: required (a .png or .svg file) unless --json")
    opts = _plot_options(args)
    from ...solver.plotdata import InfeasiblePlotError, plot_data

    try:
        data = plot_data(args.kind, **opts)
    except InfeasiblePlotError as e:
        print(format_result(e.result))
        print(f"{PROG}: nothing to plot: {e.reason}", file=sys.stderr)
        return EXIT_INFEASIBLE
    if args.out is not None and fmt is not None:
        from ..plots import render

        image = render(args.kind, data, fmt)
        try:
            Path(args.out).write_bytes(image)
        except OSError as e:
            raise UsageError(f"--out: cannot write {args.out!r}: {e.strerror}") from None
    if args.json:
        print_json(data)
    return EXIT_OK


def serve(args: argparse.Namespace) -> int:
    """``bilatune serve``: the REST API with uvicorn, with the service's connection limits and
    timeouts (``app.server``)."""
    from pydantic import ValidationError

    from ..settings import Settings

    given = {"host": args.host, "port": args.port, "workers": args.workers}
    given = {k: v for k, v in given.items() if v is not None}
    try:
        settings = Settings(**given)  # options over BILATUNE_* variables over defaults
    except ValidationError as e:
        err = e.errors()[0]
        name = str(err["loc"][0]) if err.get("loc") else ""
        where = f"--{name}" if name in given else f"BILATUNE_{name.upper()}"
        raise UsageError(f"{where}: {err['msg']}") from None
    from ..server import serve as run_server

    run_server(settings)
    return EXIT_OK
