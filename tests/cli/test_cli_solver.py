"""The command line end to end, as a user drives it (subprocess): tune, analyze, pareto, sweep
(serial, local processes, Dask LocalCluster), plot and serve, checked against the library.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models
from bilatune.app import cli
from bilatune.solver.options import KcRange

KC = 2.4  # N/m, the paper's cantilever
AF, AD = 6e6, 0.05e6  # the paper's scaling (Remark 1)
PAPER_GAINS = ["--kfp", "100", "--bfp", "2", "--gn", "48"]
#: A small sweep: 20 stiffnesses log-spaced over the paper's range (N/m).
SWEEP_SPEC = "0.01:50:20"
#: What START:STOP:COUNT with --log means: the engine's KcRange grid (its ends exact).
SWEEP_KCS = KcRange(min=0.01, max=50.0, num=20, spacing="log").values()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


#: The engine's answer is a function of the request alone (the same bits in any process, after
#: any history, in a sweep or alone), so the command line and the library agree exactly; the
#: references are still computed in fresh processes (``_library``), as a user's would be.


def _same(a, b, path: str = "") -> None:
    """Two results agree exactly, every key and value but the ``solver`` section (timing)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) - {"solver"} == set(b) - {"solver"}, path
        for k in a:
            if k != "solver":
                _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{path}[{i}]")
    else:
        assert a == b, path


def _library(expr: str):
    """``expr`` (Python, with ``solver`` imported) evaluated in a fresh process, as JSON."""
    code = f"import json; from bilatune import solver; print(json.dumps({expr}))"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(proc.stdout)


# -- tune ------------------------------------------------------------------------------------------
def test_tune_human_table(run) -> None:
    proc = run("tune", "--kc", str(KC))
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert out.splitlines()[0].startswith("fp  optimal  kc = 2.4 N/m")
    d = _library("solver.tune(2.4).to_dict()")
    for section in ("scaling", "gains", "limits", "stability", "transparency"):
        assert any(line.startswith(section) for line in out.splitlines()), section
    kfp_line = next(line for line in out.splitlines() if " kfp " in f" {line} ")
    assert f"{d['gains']['kfp']:.4g}" in kfp_line and kfp_line.endswith("N/m")
    assert any(line.split()[-1] == "rad/s" for line in out.splitlines() if "w_c" in line)
    # aligned: the unit column starts at the same place on every row that has a unit
    rows = [line for line in out.splitlines()[1:] if line.endswith(("N/m", "N·s/m", "m/(N·s)"))]
    assert len(rows) >= 8
    assert len({len(line) - len(line.split()[-1]) for line in rows}) == 1, rows


def test_tune_json_is_the_contract(run) -> None:
    proc = run("tune", "--kc", str(KC), "--af", str(AF), "--json")
    assert proc.returncode == 0, proc.stderr
    _same(json.loads(proc.stdout), _library("solver.tune(2.4, scaling={'af': 6e6}).to_dict()"))


def test_tune_infeasible_prints_diagnosis_exit_1(run) -> None:
    # Free motion always feels at least the master's own Bv = 0.1 N·s/m: asking for less fails.
    proc = run("tune", "--kc", str(KC), "--free-motion-damping", "0.1")
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    assert "infeasible" in proc.stdout.splitlines()[0]
    assert "diagnosis" in proc.stdout
    assert "Traceback" not in proc.stderr
    proc = run("tune", "--kc", str(KC), "--free-motion-damping", "0.1", "--json")
    assert proc.returncode == 1
    d = json.loads(proc.stdout)
    assert d["status"] == "infeasible" and d["diagnosis"]


def test_tune_solver_errors_name_the_option(capsys) -> None:
    for argv, message in [
        (["--af", "-1"], "--af: must be > 0, got -1.0"),
        (["--margin", "1.5"], "--margin: must be in (0, 1), got 1.5"),
        (["--te", "0.01", "--w-max", "400"], "--w-max: must be below the Nyquist frequency"),
        (["--tip-poisson", "0.7"], "--tip-poisson: must be in [0, 0.5)"),
        (["--weight-contact", "0", "--weight-free-motion", "0"], "--weight-contact: "),
    ]:
        assert cli.main(["tune", "--kc", "2.4", *argv]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.startswith(f"bilatune: error: {message}"), err
        assert err.count("\n") == 1


def test_dff_tune(run) -> None:
    """Paper: Af = 6e6 gives R = 120 > Rmax = 21.7 (unstable: exit 1, the ways out printed);
    Af = 0.12e6 gives R = 2.4 (stable: exit 0)."""
    proc = run("tune", "--kc", str(KC), "--scheme", "dff", "--af", str(AF), "--ad", str(AD))
    assert proc.returncode == 1, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if "r_max" in x)
    assert f"{models.dff_r_max(KC):.4g}" in line
    assert "raise ad" in proc.stdout and "lower af" in proc.stdout
    proc = run("tune", "--kc", str(KC), "--scheme", "dff", "--af", "0.12e6", "--ad", str(AD))
    assert proc.returncode == 0, proc.stdout
    assert proc.stdout.startswith("dff  optimal")


# -- analyze and pareto ----------------------------------------------------------------------------
def test_analyze_paper_gains(run) -> None:
    args = ["analyze", "--kc", str(KC), "--af", str(AF), "--ad", str(AD), *PAPER_GAINS]
    proc = run(*args, "--w-max", "30", "--json")
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["gains"] == {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
    assert d["limits"]["gn_lim"] == pytest.approx(models.gn_limit(AF, AD, 100.0, 2.0))
    # The paper's gains fail at 34.8 rad/s, inside the default band: exit 1, a failed check.
    proc = run(*args)
    assert proc.returncode == 1, proc.stdout
    assert "checks" in proc.stdout


def test_analyze_needs_gains(capsys) -> None:
    assert cli.main(["analyze", "--kc", "2.4"]) == 2
    assert capsys.readouterr().err.startswith("bilatune: error: --kfp: required")


def test_pareto(run) -> None:
    proc = run("pareto", "--kc", str(KC), "--front-points", "5", "--json")
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert len(d["points"]) == 5
    proc = run("pareto", "--kc", str(KC), "--front-points", "5")
    assert proc.returncode == 0
    assert len(proc.stdout.splitlines()) == 2 + 5  # title, header, a row per point


# -- sweep -----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def serial() -> list[dict]:
    """The library's serial sweep, in a fresh process."""
    return _library(f"[r.to_dict() for r in solver.sweep({SWEEP_KCS!r}, scaling={{'af': 6e6}})]")


def _read(path: Path) -> list[dict]:
    from bilatune.solver.io import read_sweep

    return read_sweep(path)


@pytest.mark.parametrize("ext", [".csv", ".json", ".jsonl"])
def test_sweep_formats(run, serial, tmp_path: Path, ext: str) -> None:
    out = tmp_path / f"sweep{ext}"
    proc = run("sweep", "--kc", SWEEP_SPEC, "--log", "--af", str(AF), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == ""
    assert "20 stiffnesses" in proc.stderr and "\r" not in proc.stderr  # no bar off a terminal
    rows = _read(out)
    assert [r["kc"] for r in rows] == SWEEP_KCS
    if ext == ".csv":
        for row, ref in zip(rows, serial, strict=True):
            assert row["status"] == ref["status"]
            if ref["gains"]:
                for k in ("kfp", "bfp", "gn"):
                    assert row["gains"][k] == pytest.approx(ref["gains"][k], rel=1e-12)
                assert row["stability"]["certified"] == ref["stability"]["certified"]
    else:
        for row, ref in zip(rows, serial, strict=True):
            _same(row, ref)


def test_sweep_to_stdout_is_jsonl(run, serial) -> None:
    proc = run("sweep", "--kc", "0.05,2.4,48", "--af", str(AF))
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r["kc"] for r in rows] == [0.05, 2.4, 48.0]


def test_sweep_bad_shared_option_writes_nothing(run, one_line_error, tmp_path: Path) -> None:
    out = tmp_path / "s.csv"
    one_line_error(run("sweep", "--kc", "1:2:3", "--af", "-1", "--out", str(out)), "--af")
    assert not out.exists()


def test_sweep_workers_equal_serial(run, serial, tmp_path: Path) -> None:
    out = tmp_path / "w.jsonl"
    args = ["sweep", "--kc", SWEEP_SPEC, "--log", "--af", str(AF), "--out", str(out)]
    proc = run(*args, "--workers", "2", "--chunksize", "3")
    assert proc.returncode == 0, proc.stderr
    for row, ref in zip(_read(out), serial, strict=True):
        _same(row, ref)


def test_sweep_dask_local_cluster_equals_serial(run, serial, tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    out = tmp_path / "d.jsonl"
    args = ["sweep", "--kc", SWEEP_SPEC, "--log", "--af", str(AF), "--out", str(out)]
    proc = run(*args, "--dask", "local", "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    rows = _read(out)
    assert len(rows) == len(serial)
    for row, ref in zip(rows, serial, strict=True):
        _same(row, ref)


def test_sweep_interrupted_keeps_what_it_did(tmp_path: Path) -> None:
    """Ctrl-C mid-sweep: exit 130, and the file holds the first results, in order, valid.

    With af fixed every kc is a new case (with the paper's scaling they are one case, solved
    once), and a million of them take minutes: the interruption lands mid-sweep whatever the
    engine's speed. The test waits for results in the file, then interrupts.
    """
    n = 1_000_000
    out = tmp_path / "big.json"
    exe = Path(sys.executable).with_name("bilatune")
    proc = subprocess.Popen(
        [str(exe), "sweep", "--kc", f"0.01:50:{n}", "--log", "--af", "6e6", "--out", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while out.read_text().count("\n") < 4 if out.exists() else True:
        assert time.monotonic() < deadline and proc.poll() is None, "no results were written"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "interrupted: kept" in err and "Traceback" not in err
    rows = json.loads(out.read_text())  # the JSON list was closed
    assert 3 <= len(rows) < n
    expected = np.exp(np.linspace(np.log(0.01), np.log(50), n))[: len(rows)]
    assert [r["kc"] for r in rows] == pytest.approx(list(expected), rel=1e-12)
    assert all(r["status"] == "optimal" for r in rows)


# -- plot ------------------------------------------------------------------------------------------
def test_plot_bode_png_svg_json(run, tmp_path: Path) -> None:
    png, svg = tmp_path / "b.png", tmp_path / "b.svg"
    proc = run("plot", "bode", "--kc", str(KC), "--out", str(png), "--json")
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes().startswith(PNG_MAGIC)
    data = json.loads(proc.stdout)
    tuned = _library("solver.tune(2.4).to_dict()")
    _same(data["gains"], tuned["gains"])
    _same(data["scaling"], tuned["scaling"])
    g, sc = data["gains"], data["scaling"]
    w = np.asarray(data["w"])
    zop = models.zop_fp(sc["af"], sc["ad"], g["kfp"], g["bfp"], g["gn"], KC, w)
    assert_allclose(np.asarray(data["contact"]["mag"]), np.abs(zop), rtol=1e-12)
    proc = run("plot", "bode", "--kc", str(KC), "--out", str(svg))
    assert proc.returncode == 0 and proc.stdout == ""
    assert b"<svg" in svg.read_bytes()[:1000]


def test_plot_llewellyn_of_the_tuned_gains_is_certified(run) -> None:
    proc = run("plot", "llewellyn", "--kc", str(KC), "--json")
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["certified"] is True
    w = np.asarray(d["w"])
    inside = w <= d["band"][1]
    c = np.minimum(np.minimum(d["c1"], d["c2"]), d["c3"])
    assert np.all(c[inside] >= 0)


def test_plot_infeasible_exit_1(run) -> None:
    proc = run("plot", "bode", "--kc", str(KC), "--free-motion-damping", "0.1", "--json")
    assert proc.returncode == 1, proc.stderr
    assert "diagnosis" in proc.stdout and "Traceback" not in proc.stderr


def test_plot_sweep_from_csv_and_pareto(run, tmp_path: Path) -> None:
    csv_path = tmp_path / "s.csv"
    assert run("sweep", "--kc", "0.05,2.4,48", "--out", str(csv_path)).returncode == 0
    img = tmp_path / "s.png"
    proc = run("plot", "sweep", "--from", str(csv_path), "--out", str(img), "--json")
    assert proc.returncode == 0, proc.stderr
    assert img.read_bytes().startswith(PNG_MAGIC)
    d = json.loads(proc.stdout)
    with csv_path.open() as f:
        rows = list(csv.DictReader(f))
    assert d["kc"] == [float(r["kc"]) for r in rows]
    assert d["gains"]["kfp"] == [float(r["gains.kfp"]) if r["gains.kfp"] else None for r in rows]
    img = tmp_path / "p.svg"
    proc = run("plot", "pareto", "--kc", str(KC), "--front-points", "4", "--out", str(img))
    assert proc.returncode == 0, proc.stderr
    assert b"<svg" in img.read_bytes()[:1000]


# -- serve -----------------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_serve_answers_healthz(tmp_path: Path) -> None:
    pytest.importorskip("bilatune.app.main")
    port = _free_port()
    exe = Path(sys.executable).with_name("bilatune")
    proc = subprocess.Popen(
        [str(exe), "serve", "--host", "127.0.0.1", "--port", str(port), "--workers", "0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=2) as r:
                    assert r.status == 200
                    break
            except OSError:
                assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
                assert time.monotonic() < deadline, "bilatune serve did not come up"
                time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)


def test_sweep_progress_bar_on_a_terminal(tmp_path: Path) -> None:
    """A tqdm bar on stderr when stderr is a terminal (off otherwise, see test_sweep_formats)."""
    pty = pytest.importorskip("pty")
    import fcntl
    import struct
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    out = tmp_path / "t.csv"
    exe = Path(sys.executable).with_name("bilatune")
    proc = subprocess.Popen(
        [str(exe), "sweep", "--kc", "0.01:50:50", "--log", "--out", str(out)],
        stderr=follower,
        stdout=subprocess.DEVNULL,
    )
    os.close(follower)
    seen = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the follower closed: the process is done
            break
        if not chunk:
            break
        seen += chunk
    os.close(leader)
    assert proc.wait(timeout=60) == 0
    assert b"50/50" in seen and b"kc/s" in seen
    assert len(_read(out)) == 50
