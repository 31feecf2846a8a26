"""Fixtures of the command-line tests: run ``bilatune`` as a user would, in a subprocess."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: The console script installed next to the interpreter (``pip install -e .``).
SCRIPT = Path(sys.executable).with_name("bilatune")
#: A subprocess of the CLI must finish within this (s); a tuning takes well under a second.
TIMEOUT = 120

Run = Callable[..., subprocess.CompletedProcess[str]]


def _bilatune(*args: str, cwd: Path | None = None, stdin: str | None = None):
    exe = str(SCRIPT) if SCRIPT.exists() else shutil.which("bilatune")
    assert exe, "the bilatune console script is not installed (pip install -e .)"
    return subprocess.run(
        [exe, *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        cwd=cwd or ROOT,
        env={**os.environ, "MPLBACKEND": "Agg"},
        input=stdin,
        check=False,
    )


@pytest.fixture
def run() -> Run:
    """Run the ``bilatune`` console script; returns the CompletedProcess (text)."""
    return _bilatune


@pytest.fixture
def one_line_error() -> Callable[[subprocess.CompletedProcess[str], str], str]:
    """Check exit 2, nothing on stdout, one line on stderr naming the option, no traceback."""

    def check(proc: subprocess.CompletedProcess[str], flag: str) -> str:
        assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
        assert proc.stdout == ""
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.splitlines()
        assert len(lines) == 1, proc.stderr
        assert lines[0].startswith(f"bilatune: error: {flag}: "), lines[0]
        return lines[0]

    return check
