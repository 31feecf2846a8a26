"""Bad arguments: one clear line on stderr naming the option and the reason, exit 2, no
traceback, nothing written. Driven through the console script like a user (subprocess), and
in-process through ``app.cli.main`` for the many cases that differ only in the message.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from bilatune.app import cli

#: A few bad invocations through the real console script: (argv, option named).
SCRIPT_CASES = [
    pytest.param([], "command", id="no-command"),
    pytest.param(["tune"], "--kc", id="missing-kc"),
    pytest.param(["tune", "--kc", "-1"], "--kc", id="negative-kc"),
    pytest.param(["tune", "--kc", "2.4", "--af", "-6e6"], "--af", id="negative-af-to-solver"),
    pytest.param(["tune", "--kc", "2.4", "--w-max", "700"], "--w-max", id="above-nyquist"),
    pytest.param(["sweep", "--kc", "1:2", "--out", "x.csv"], "--kc", id="bad-range"),
    pytest.param(["plot", "bode", "--kc", "2.4", "--out", "x.pdf"], "--out", id="bad-image"),
]


def _argv(line: str) -> list[str]:
    """A command line's words (a long one stays on one line)."""
    return line.split()


@pytest.mark.parametrize(("argv", "flag"), SCRIPT_CASES)
def test_console_script_bad_arguments(run, one_line_error, argv, flag, tmp_path: Path) -> None:
    proc = run(*argv, cwd=tmp_path)
    one_line_error(proc, flag)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_kc_must_be_positive_message(run, one_line_error) -> None:
    line = one_line_error(run("tune", "--kc", "-1"), "--kc")
    assert line == "bilatune: error: --kc: must be > 0, got -1"


def test_python_dash_m_app(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "bilatune", "tune", "--kc", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr == "bilatune: error: --kc: must be > 0, got 0\n"


def test_help_exits_0(run) -> None:
    proc = run("--help")
    assert proc.returncode == 0
    for command in ("tune", "analyze", "sweep", "pareto", "plot", "serve"):
        assert command in proc.stdout


#: In-process cases: (argv, the whole expected error line after "bilatune: error: ").
MAIN_CASES = [
    (["tune", "--kc", "abc"], "--kc: must be a number, got 'abc'"),
    (["tune", "--kc", "nan"], "--kc: must be finite, got 'nan'"),
    (["tune", "--kc", "2.4", "--points", "1.5"], "--points: must be an integer, got '1.5'"),
    (["tune", "--kc", "2.4", "--frobnicate"], "unrecognized arguments: --frobnicate"),
    (
        ["tune", "--kc", "2.4", "--scheme", "pid"],
        "--scheme: invalid choice: 'pid' (choose from 'fp', 'dff', 'auto')",
    ),
    (["tune", "--kc", "2.4", "--af"], "--af: expected one argument"),
    (["sweep", "--kc", "a,b"], "--kc: must be a number, got 'a'"),
    (["sweep", "--kc", "1,-2"], "--kc: must be > 0, got -2"),
    (["sweep", "--kc", "-1:5:10", "--log"], "--kc: must be > 0, got -1"),
    (["sweep", "--kc", "1:5:0"], "--kc: COUNT must be >= 1, got 0"),
    (["sweep", "--kc", "1:5:x"], "--kc: must be an integer, got 'x'"),
    (["sweep", "--kc", ","], "--kc: no stiffness in ','"),
    (["sweep", "--kc", "1:5:3", "--workers", "0"], "--workers: must be >= 1, got 0"),
    (
        ["sweep", "--kc", "1:5:3", "--out", "a.txt"],
        "--out: must end in .csv, .json or .jsonl, got 'a.txt'",
    ),
    (
        ["sweep", "--kc", "1:5:3", "--dask", "tcp://x:1", "--workers", "2"],
        "--workers: a remote --dask cluster brings its own workers",
    ),
    (["plot", "bode", "--kc", "2.4"], "--out: required (a .png or .svg file) unless --json"),
    (
        ["plot", "bode", "--kc", "2.4", "--kfp", "1", "--json"],
        "--bfp: required with --kfp, --bfp and --gn together",
    ),
    (
        ["plot", "nope", "--json"],
        "kind: invalid choice: 'nope' "
        "(choose from 'bode', 'llewellyn', 'region', 'sweep', 'pareto', 'approach')",
    ),
    (
        ["plot", "sweep", "--json"],
        "--from: required for the sweep plot (a sweep's .csv/.json/.jsonl)",
    ),
    (
        ["plot", "region", "--from", "x.csv", "--json"],
        "--from: only for the sweep plot, not region",
    ),
    (["plot", "region", "--w-range", "1", "--json"], "--w-range: expected LOW:HIGH, got '1'"),
    (
        ["plot", "region", "--keq", "1,x", "--json"],
        "--keq: must be a number, got 'x' (in the list '1,x')",
    ),
    (
        ["plot", "region", "--keq", "1", "--af", "-3", "--kc", "1", "--json"],
        "--af: must be > 0, got -3.0",
    ),
    (
        ["plot", "region", "--ad-range", "5:1", "--json"],
        "--ad-range: low must be < high, got [5.0, 1.0]",
    ),
    (
        _argv("plot bode --kc 2.4 --kfp 1 --bfp 1 --gn 1 --keq 1 --json"),
        "--keq: unknown option of the bode plot",
    ),
    (
        ["plot", "llewellyn", "--kc", "2.4", "--scheme", "dff", "--json"],
        "--scheme: Llewellyn's conditions are the FP scheme's; use fp or auto",
    ),
    (
        ["plot", "bode", "--kc", "2.4", "--front-points", "3", "--json"],
        "--front-points: only for the pareto plot, not bode",
    ),
    (["serve", "--port", "70000"], "--port: Input should be less than or equal to 65535"),
    # a solver's "points" is the command's own option, not the band's --points
    (
        ["plot", "region", "--plot-points", "6000", "--json"],
        "--plot-points: must be in [2, 1000], got 6000",
    ),
    (
        ["plot", "pareto", "--kc", "2.4", "--plot-points", "9", "--json"],
        "--plot-points: not for the pareto plot (use --front-points)",
    ),
    (
        ["pareto", "--kc", "2.4", "--front-points", "100000"],
        "--front-points: must be in [2, 200], got 100000",
    ),
    (
        _argv("analyze --kc 2.4 --kfp 1 --bfp 1 --gn 1 --curve-points 9999"),
        "--curve-points: must be in [2, 5000], got 9999",
    ),
    (["tune", "--kc", "2.4", "--points", "1"], "--points: must be in [2, 5000], got 1"),
]


@pytest.mark.parametrize(("argv", "message"), MAIN_CASES)
def test_main_bad_arguments(argv, message, capsys) -> None:
    assert cli.main(argv) == cli.EXIT_BAD_ARGS
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"bilatune: error: {message}\n"


def test_plot_from_missing_file(capsys, tmp_path: Path) -> None:
    missing = tmp_path / "none.csv"
    assert cli.main(["plot", "sweep", "--from", str(missing), "--json"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bilatune: error: --from: cannot read ") and err.count("\n") == 1


@pytest.mark.parametrize(
    ("command", "field", "expected"),
    [
        ("tune", "scaling.af", "--af"),
        ("tune", "band.w_max", "--w-max"),
        ("tune", "plant.te", "--te"),
        ("tune", "contact.tip_poisson", "--tip-poisson"),
        ("tune", "contact.force", "--contact-force"),
        ("tune", "requirements.free_motion_damping", "--free-motion-damping"),
        ("tune", "weights.contact", "--weight-contact"),
        ("tune", "kc", "--kc"),
        ("tune", "margin", "--margin"),
        ("tune", "band.points", "--points"),
        ("analyze", "gains.kfp", "--kfp"),
        ("analyze", "gains", "--kfp"),
        ("analyze", "points", "--curve-points"),
        ("pareto", "points", "--front-points"),
        ("sweep", "kc[3]", "--kc"),
        ("tune", "zeta.eta", "zeta.eta"),
    ],
)
def test_engine_errors_name_the_option(command: str, field: str, expected: str) -> None:
    """The option comes from the error's field (data), never from parsing its message."""
    from bilatune.app.cli.parser import OPTIONS
    from bilatune.models import ValidationError

    args = argparse.Namespace(cli_options=OPTIONS[command], cli_extra={})
    err = ValidationError(field, "must be > 0, got -1.0")
    assert cli.option_message(err, args) == f"{expected}: must be > 0, got -1.0"
    # A message that merely looks like "field: reason" is not parsed.
    assert cli.option_message(ValueError("scaling.af: odd"), args) == "scaling.af: odd"


@pytest.mark.parametrize(
    ("spec", "log", "expected"),
    [
        ("2.4", False, [2.4]),
        ("0.05,2.4, 48", False, [0.05, 2.4, 48.0]),
        ("1:3:3", False, [1.0, 2.0, 3.0]),
        ("0.01:100:5", True, [0.01, 0.1, 1.0, 10.0, 100.0]),
    ],
)
def test_kc_values(spec: str, log: bool, expected: list[float]) -> None:
    assert cli.kc_values(spec, log) == pytest.approx(expected)


def test_kc_values_from_file(tmp_path: Path) -> None:
    f = tmp_path / "kcs.txt"
    f.write_text("# cantilevers of the lab\n0.05\n\n2.4  # the paper's\n48\n")
    assert cli.kc_values(f"@{f}") == [0.05, 2.4, 48.0]
    f.write_text("1\n-2\n")
    with pytest.raises(cli.UsageError, match=r"^--kc: must be > 0, got -2$"):
        cli.kc_values(f"@{f}")
    with pytest.raises(cli.UsageError, match=r"^--kc: cannot read "):
        cli.kc_values(f"@{tmp_path / 'missing.txt'}")


def test_options_nest_only_the_given_fields() -> None:
    from bilatune.app.cli.options import collect
    from bilatune.app.cli.parser import OPTIONS

    def problem(*argv: str) -> dict:
        return collect(cli.build_parser().parse_args(["tune", *argv]), OPTIONS["tune"])

    got = problem("--kc", "2.4", "--af", "6e6", "--te", "0.004", "--w-max", "30", "--margin", "0.8")
    assert got == {
        "kc": 2.4,
        "plant": {"te": 0.004},
        "scaling": {"af": 6e6},
        "band": {"w_max": 30.0},
        "margin": 0.8,
    }
    assert problem("--kc", "2.4", "--hertz") == {"kc": 2.4, "contact": {}}
    assert problem("--kc", "2.4", "--contact-force", "1e-8") == {
        "kc": 2.4,
        "contact": {"force": 1e-8},
    }


def test_every_option_of_the_requests_is_an_option_of_its_command() -> None:
    """The command line is generated from the engine's definitions: nothing is left out."""
    from bilatune.app.cli.parser import OPTIONS
    from bilatune.models._validate import specs
    from bilatune.solver import requests

    for command, req in (("tune", requests.TUNE), ("analyze", requests.ANALYZE)):
        paths = {o.path for o in OPTIONS[command]}
        for name, spec in req.fields.items():
            if spec.kind == "group":
                assert {f"{name}.{f}" for f in specs(spec.group)} <= paths, (command, name)
            else:
                assert name in paths, (command, name)
