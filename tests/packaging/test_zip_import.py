"""The package imports and tunes from a zip (zipimport: no files on disk), and without the
jets' source the lean jets fall back to the full ones (the same values)."""

from __future__ import annotations

import inspect
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SKIP = {".venv", ".git", "build", "tests", "node_modules", "bench", "tools", "docs"}


def test_the_package_tunes_from_a_zip(tmp_path: Path) -> None:
    zpath = tmp_path / "bilatune.zip"
    with zipfile.ZipFile(zpath, "w") as z:
        for p in ROOT.rglob("*.py"):
            rel = p.relative_to(ROOT)
            if SKIP & set(rel.parts) or rel.parts[0].endswith(".egg-info"):
                continue
            z.write(p, Path("bilatune") / rel)
    code = (
        "import bilatune.solver._llewellyn_jets_lean as lean, bilatune.solver._llewellyn_jets as f;"
        "from bilatune import solver;"
        "assert lean.JETS_X[2] is not f.JETS[2];"  # the lean ones, built from the zip's source
        "r = solver.tune(2.4, scaling={'af': 6e6});"
        "print(repr((r.status, r.gains.kfp, r.gains.bfp, r.gains.gn)))"
    )
    env = {"PYTHONPATH": str(zpath), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(zpath)!r}); {code}"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    from bilatune import solver

    r = solver.tune(2.4, scaling={"af": 6e6})
    assert out.stdout.strip() == repr((r.status, r.gains.kfp, r.gains.bfp, r.gains.gn))


def test_without_the_source_the_lean_jets_are_the_full_ones(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from bilatune.solver import _llewellyn_jets, _llewellyn_jets_lean

    def no_source(obj: object) -> str:
        raise OSError("could not get source code")

    monkeypatch.setattr(inspect, "getsource", no_source)
    built = _llewellyn_jets_lean._build(x=_llewellyn_jets_lean.KEEP_X)
    assert built == [_llewellyn_jets.JETS]
