"""``bilatune identify`` and ``bilatune tune --records``: files in, estimates and gains out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bilatune import identify
from bilatune.models import Plant
from bilatune.sim.records import Sensor, master_records, stage_records, thermal_records


def _write(path: Path, columns: dict[str, np.ndarray]) -> Path:
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    text = ",".join(names) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in r) for r in rows)
    path.write_text(text + "\n")
    return path


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("records")
    rng = np.random.default_rng(11)
    t, f, x = master_records(Plant(), 1500, 1, rng, sensor=Sensor(white=2e-6, quantum=1e-6))
    t2, r, y = stage_records(Plant(te=1e-4), 1500, 1, rng, sensor=Sensor(white=2e-9))
    chi = identify.DETECTION_FACTORS["optical_lever"]
    t3, z = thermal_records(2.4, 70e3, 60.0, 280e3, 2**15, 1, rng, background=1e-28, factor=chi)
    return {
        "master": _write(d / "master.csv", {"t": t, "force": f[0], "position": x[0]}),
        "stage": _write(d / "stage.csv", {"t": t2, "reference": r[0], "position": y[0]}),
        "thermal": _write(d / "thermal.csv", {"t": t3, "deflection": z[0]}),
    }


def test_identify_prints_estimates_and_json(run, records, tmp_path: Path) -> None:
    p = run("identify", "master", str(records["master"]), "--plot", str(tmp_path / "m.svg"))
    assert p.returncode == 0, p.stderr
    assert "mv" in p.stdout and "uncertainty" in p.stdout
    assert (tmp_path / "m.svg").read_text().lstrip().startswith("<?xml")
    p = run("identify", "cantilever", str(records["thermal"]), "--json", "--temperature", "295")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["kc"]["low"] <= 2.4 <= d["kc"]["high"]


def test_bad_files_are_one_line_and_exit_2(run, records, tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,force\n0,1\n")
    p = run("identify", "master", str(bad))
    assert p.returncode == 2 and "position" in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    p = run("identify", "stage", str(tmp_path / "missing.csv"))
    assert p.returncode == 2 and "missing.csv" in p.stderr
    p = run("tune")
    assert p.returncode == 2 and "--kc" in p.stderr


def test_tune_from_records(run, records) -> None:
    p = run(
        "tune",
        "--records",
        str(records["master"]),
        str(records["stage"]),
        str(records["thermal"]),
        "--json",
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["status"] == "optimal" and d["stability"]["certified"]
    assert "identified" in p.stderr
