"""Print the top-level subpackages of ``bilatune`` as pyproject.toml lists them, one a line.

pyproject.toml's ``[tool.setuptools] packages`` is the one list of the package's folders: the
wheel installs it, the Docker image builds from it (``pip install .``), and this script gives
it to the Makefile (mypy checks each); tests/packaging checks the rest against it.

usage: python tools/subpackages.py [--all]   (--all: nested ones too, dotted: app.routes)
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def subpackages(nested: bool = False) -> list[str]:
    """The subpackages below ``bilatune`` ("models", ...; with ``nested`` also "app.cli")."""
    with (ROOT / "pyproject.toml").open("rb") as f:
        packages: list[str] = tomllib.load(f)["tool"]["setuptools"]["packages"]
    names = [p.removeprefix("bilatune.") for p in packages if p.startswith("bilatune.")]
    return [n for n in names if nested or "." not in n]


if __name__ == "__main__":
    print("\n".join(subpackages(nested="--all" in sys.argv[1:])))
