"""``bilatune simulate``, ``export`` and ``plot approach``, as a user runs them."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from bilatune import sim, solver
from bilatune.app import cli

FIG8 = ["--kc", "2.4", "--scheme", "dff", "--af", "1.2e5", "--ad", "5e4", "--pull-off", "1.08e-6"]


def test_simulate_summary_json_and_files(run, tmp_path: Path) -> None:
    p = run("simulate", *FIG8, "--duration", "16", "--out", str(tmp_path / "s.csv"))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("dff  simulate  kc = 2.4 N/m")
    assert any(line.split()[-1] == "yes" and "bounded" in line for line in lines)
    events = [line.split()[0] for line in lines if line.startswith(("pull_", "contact"))]
    assert events == ["pull_in", "contact", "pull_off"]
    rows = list(csv.reader((tmp_path / "s.csv").open()))
    assert rows[0][0] == "t (s)" and len(rows) == 1 + round(16 / 0.005) + 1
    j = run("simulate", *FIG8, "--duration", "16", "--json", "--out", str(tmp_path / "s.json"))
    assert j.returncode == 0, j.stderr
    d = json.loads(j.stdout)
    assert d == json.loads((tmp_path / "s.json").read_text())
    expected = solver.simulate(
        2.4,
        scheme="dff",
        scaling={"af": 1.2e5, "ad": 5e4},
        experiment={"duration": 16.0, "interaction": {"pull_off": 1.08e-6}},
    ).to_dict()
    assert d == expected  # the contract's JSON, as POST /v1/simulate answers it
    assert [float(r[3]) for r in rows[1:]] == d["series"]["fm"]


def test_simulate_not_bounded_exits_1(run) -> None:
    p = run("simulate", "--kc", "2.4", "--scheme", "dff", "--af", "6e6", "--ad", "5e4",
            "--duration", "6", "--hand", "true")  # fmt: skip
    assert p.returncode == 1, p.stderr
    assert "grows" in p.stdout


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--speed", "-1"], "--speed"),
        (["--pull-off", "1e-15"], "--pull-off"),
        (["--hand", "maybe"], "--hand"),
        (["--out", "x.txt"], "--out"),
        (["--interaction-tip-radius", "0"], "--interaction-tip-radius"),
        (["--scheme", "dff", "--kfp", "1", "--bfp", "1", "--gn", "1"], "--kfp"),
    ],
)
def test_simulate_errors_name_the_option(argv: list[str], flag: str, capsys) -> None:
    # In process (the messages are the subprocess's: tests/cli/test_cli_args.py runs both).
    assert cli.main(["simulate", "--kc", "2.4", *argv]) == cli.EXIT_BAD_ARGS
    out, err = capsys.readouterr()
    assert out == "" and err.startswith(f"bilatune: error: {flag}: ") and err.count("\n") == 1


def test_simulate_infeasible(run) -> None:
    p = run("simulate", "--kc", "2.4", "--free-motion-damping", "0.1")
    assert p.returncode == 1
    assert "nothing to simulate" in p.stderr and "diagnosis" in p.stdout


def test_export_c_and_json(run, tmp_path: Path) -> None:
    c = run("export", "--kc", "2.4", "--af", "6e6", "--c")
    assert c.returncode == 0, c.stderr
    assert "static inline void bilatune_step(" in c.stdout and "BILATUNE_FM_MAX 5.0" in c.stdout
    out = tmp_path / "ctrl.json"
    j = run("export", "--kc", "2.4", "--af", "6e6", "--json", "--out", str(out), "--prefix", "lab")
    assert j.returncode == 0, j.stderr
    ctrl = sim.from_json(json.loads(out.read_text()))
    assert isinstance(ctrl, sim.FPController) and ctrl.af == 6e6
    both = run("export", "--kc", "2.4", "--c", "--json")
    assert both.returncode == 2 and "not allowed with" in both.stderr


def test_plot_approach(run, tmp_path: Path) -> None:
    png = tmp_path / "a.png"
    p = run("plot", "approach", *FIG8, "--duration", "16", "--out", str(png), "--json")
    assert p.returncode == 0, p.stderr
    assert png.read_bytes().startswith(b"\x89PNG")
    d = json.loads(p.stdout)
    assert d["kind"] == "approach" and [e["kind"] for e in d["events"]][-1] == "pull_off"
