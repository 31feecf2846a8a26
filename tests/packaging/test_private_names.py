"""No import of a private name of uvicorn, Starlette, cvxpy, CasADi, numpy or scipy anywhere in
the tree: their internals change without notice (uvicorn's protocols, ``_``-prefixed modules and
names). uvicorn, which the server relies on most, is pinned to one version and checked."""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LIBRARIES = ("uvicorn", "starlette", "cvxpy", "casadi", "numpy", "scipy")
#: Modules of those libraries that are internals even without a leading underscore.
INTERNAL = ("uvicorn.protocols", "uvicorn.lifespan", "uvicorn.loops", "uvicorn.middleware")


def _sources() -> list[Path]:
    skip = {".venv", ".git", "build", "node_modules"}
    return [
        p
        for p in ROOT.rglob("*.py")
        if not skip & set(p.relative_to(ROOT).parts) and not p.name.startswith(".")
    ]


def _private(module: str, names: list[str]) -> list[str]:
    top = module.split(".")[0]
    if top not in LIBRARIES:
        return []
    found = []
    if any(part.startswith("_") for part in module.split(".")) or module.startswith(INTERNAL):
        found.append(module)
    found += [f"{module}.{n}" for n in names if n.startswith("_") and n != "__version__"]
    return found


def private_imports(text: str) -> list[str]:
    """The private names a Python source imports from those libraries."""
    found: list[str] = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found += _private(node.module, [a.name for a in node.names])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                found += _private(alias.name, [])
        elif isinstance(node, ast.Call) and getattr(node.func, "id", "") == "import_module":
            arg = node.args[0] if node.args else None
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                found += _private(arg.value, [])
    return found


def test_the_check_finds_private_imports() -> None:
    bad = (
        "from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol\n"
        "import starlette._utils\n"
        "from cvxpy.reductions import _private_thing\n"
        "from casadi import _casadi\n"
        "from numpy.linalg import _umath_linalg\n"
        "import scipy.optimize._slsqp\n"
    )
    assert len(private_imports(bad)) == 6
    ok = "import uvicorn\nfrom starlette.types import Scope\nimport cvxpy as cp\nimport casadi\n"
    assert private_imports(ok) == []


def test_no_private_imports_in_the_tree() -> None:
    found = {}
    for path in _sources():
        names = private_imports(path.read_text(encoding="utf-8"))
        if names:
            found[str(path.relative_to(ROOT))] = names
    assert not found, found


def test_no_private_attribute_of_those_libraries_is_read() -> None:
    """``uvicorn.protocols.x`` or ``cvxpy._y`` reached through an attribute, not an import."""
    pattern = re.compile(rf"\b({'|'.join(LIBRARIES)})\.(?:[a-z]+\.)*_[a-z]\w*")
    found = {}
    for path in _sources():
        hits = pattern.findall(path.read_text(encoding="utf-8"))
        if hits and path.name != Path(__file__).name:
            found[str(path.relative_to(ROOT))] = hits
    assert not found, found


def test_uvicorn_is_pinned_to_the_version_installed() -> None:
    import uvicorn

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = [d for d in project["dependencies"] if re.match(r"uvicorn\b", d)]
    assert pins == [f"uvicorn=={uvicorn.__version__}"], pins
