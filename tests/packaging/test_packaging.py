"""Packaging: one import namespace, ``bilatune``, and nothing else in a user's site-packages.

The wheel is built from the checkout and installed into a fresh virtual environment outside
it, as a user would; the dependencies come from this test run's environment (a path on
``sys.path``, not a site directory, so the checkout's editable install is not active there).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

import bilatune

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
from subpackages import subpackages  # noqa: E402  (tools/ is no package)

sys.path.remove(str(ROOT / "tools"))

#: pyproject.toml's package list, the one list of the subpackages: top level and nested.
SUBPACKAGES = subpackages()
NESTED = subpackages(nested=True)
#: Folders of the checkout with an __init__.py that are not part of the package: the
#: benchmarks (a package so that its scripts share bench/_timing.py).
NOT_SHIPPED = {"bench"}


def _source_tree(dest: Path) -> Path:
    """The checkout's files (tracked, and new ones git does not ignore), copied to ``dest``.

    Built from a copy: setuptools reuses a ``build/`` folder left in the checkout, which once
    put a stale module in the wheel while the test passed.
    """
    listed = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"],
        cwd=ROOT,
        check=True,
        capture_output=True,
    ).stdout.split(b"\0")
    for name in (n.decode() for n in listed if n):
        src = ROOT / name
        if src.is_file():
            target = dest / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)
    return dest


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    src = _source_tree(tmp_path_factory.mktemp("src"))
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(out), str(src)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    (found,) = out.glob("bilatune-*.whl")
    return found


@pytest.fixture(scope="module")
def clean_env(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A new venv, outside the checkout, with only the wheel installed (deps by path)."""
    env = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(with_pip=False).create(env)
    py = env / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)  # a wheel of pure Python is its own installation
    # The console script, as an installer writes it from entry_points.txt.
    script = env / "bin" / "bilatune"
    script.write_text(f"#!{py}\nimport sys\nfrom bilatune.app.cli import main\nsys.exit(main())\n")
    script.chmod(0o755)
    deps = sysconfig.get_paths()["purelib"]
    (Path(site) / "deps.pth").write_text(deps + "\n")
    return env


def _run(env: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        list(args),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=env,  # outside the checkout: its folders are not on sys.path
        env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"MPLBACKEND": "Agg"},
        check=False,
    )


def test_wheel_holds_one_package(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
    tops = {n.split("/")[0] for n in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"bilatune"}
    assert "bilatune/py.typed" in names
    assert "bilatune/__main__.py" in names
    for sub in NESTED:
        assert f"bilatune/{sub.replace('.', '/')}/__init__.py" in names
    static = ROOT / "app" / "static"  # the bench page (GET /) ships with the package
    for path in static.rglob("*"):
        if path.is_file():
            assert f"bilatune/app/static/{path.relative_to(static).as_posix()}" in names
    # Every module of the checkout's packages is in the wheel (none forgotten in the list).
    for pkg in SUBPACKAGES:
        for py in (ROOT / pkg).rglob("*.py"):
            assert f"bilatune/{py.relative_to(ROOT).as_posix()}" in names, py
    assert not any(
        n.startswith(("bilatune/tests", "bilatune/bench", "bilatune/docs")) for n in names
    )
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    with zipfile.ZipFile(wheel) as zf:
        assert "bilatune = bilatune.app.cli:main" in zf.read(entry).decode()


def test_clean_install_tunes_and_hides_generic_names(clean_env: Path) -> None:
    py = str(clean_env / "bin" / "python")
    code = (
        "import bilatune, importlib\n"
        "print(bilatune.__version__)\n"
        "print(bilatune.tune(2.4).gains['kfp'])\n"
        f"for name in {tuple(SUBPACKAGES)!r}:\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except ModuleNotFoundError:\n"
        "        print('absent', name)\n"
        "print(bilatune.__file__)\n"
    )
    proc = _run(clean_env, py, "-c", code)
    assert proc.returncode == 0, proc.stderr
    version, kfp, *absent, where = proc.stdout.split("\n")[:-1]
    assert version == bilatune.__version__
    assert kfp.startswith("110.49"), kfp
    assert absent == [f"absent {name}" for name in SUBPACKAGES]
    assert str(clean_env) in where and str(ROOT) not in where


def test_clean_install_command_line(clean_env: Path) -> None:
    proc = _run(clean_env, str(clean_env / "bin" / "bilatune"), "--help")
    assert proc.returncode == 0, proc.stderr
    assert "tune" in proc.stdout and "serve" in proc.stdout
    proc = _run(clean_env, str(clean_env / "bin" / "python"), "-m", "bilatune", "tune", "--kc", "0")
    assert proc.returncode == 2 and proc.stderr.startswith("bilatune: error: --kc"), proc.stderr


def test_clean_install_serves_the_page(clean_env: Path) -> None:
    code = (
        "from fastapi.testclient import TestClient\n"
        "from bilatune.app.main import create_app\n"
        "from bilatune.app.settings import Settings\n"
        "c = TestClient(create_app(Settings(workers=0)))\n"
        "for path in ('/', '/static/js/main.js', '/static/style.css'):\n"
        "    r = c.get(path)\n"
        "    print(path, r.status_code, len(r.content))\n"
    )
    proc = _run(clean_env, str(clean_env / "bin" / "python"), "-c", code)
    assert proc.returncode == 0, proc.stderr
    for line in proc.stdout.splitlines():
        _, status, size = line.split()
        assert status == "200" and int(size) > 100, line


def test_editable_install_is_the_checkout() -> None:
    assert Path(bilatune.__file__).resolve() == ROOT / "__init__.py"
    assert (ROOT / "py.typed").exists()


def test_every_subpackage_of_the_checkout_is_in_the_package_list() -> None:
    """A new folder with an __init__.py (identify/, app/x/) must be in pyproject's list."""
    found = {
        init.parent.relative_to(ROOT).as_posix().replace("/", ".")
        for init in ROOT.glob("**/__init__.py")
        if init.parent != ROOT
        and not {".venv", "tests", "build"} & set(init.relative_to(ROOT).parts)
        and init.relative_to(ROOT).parts[0] not in NOT_SHIPPED
    }
    assert found == set(NESTED), f"pyproject.toml's packages differ: {sorted(found ^ set(NESTED))}"


def test_the_root_package_names_each_subpackage() -> None:
    """``bilatune.<sub>`` on first access, in ``__all__`` and for type checkers: the same list."""
    assert set(SUBPACKAGES) == bilatune._SUBPACKAGES
    assert set(bilatune.__all__) >= set(SUBPACKAGES)
    source = (ROOT / "__init__.py").read_text()
    typed = re.search(r"^    from \. import (.+)$", source, re.MULTILINE)
    assert typed and {n.strip() for n in typed.group(1).split(",")} == set(SUBPACKAGES)
    for name in SUBPACKAGES:
        assert getattr(bilatune, name).__name__ == f"bilatune.{name}"


def test_the_makefile_reads_the_package_list() -> None:
    """mypy checks every subpackage: the Makefile takes them from pyproject, not a list."""
    out = subprocess.run(
        ["make", "-n", "typecheck"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    assert all(f"-p bilatune.{name}" in out for name in SUBPACKAGES), out
