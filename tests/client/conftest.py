"""Fixtures of the client tests: the app in process, a live server, a generated client.

``app_client`` is the service in this process (a TestClient with one solver worker);
``server`` is a real ``python -m bilatune serve`` on a free loopback port (with an API key),
for ``bilatune.connect``; ``generated`` is the package openapi-python-client generates from
the committed ``openapi.json``, generated once per session into a temporary directory.
"""

from __future__ import annotations

import importlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import types
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from bilatune.app.main import create_app
from bilatune.app.settings import Settings
from tests import live
from tests.helpers import wait_for

ROOT = Path(__file__).resolve().parents[2]
#: The key the live server is started with.
API_KEY = "client-tests-key"
#: Time a fresh service may take to import and warm its solvers (s).
READY_TIMEOUT = 120.0
#: The generated package's import name.
GENERATED = "bilatune_generated"

# Jobs of every app of these tests live in a fresh directory, never in the user's data dir.
os.environ.setdefault("BILATUNE_DATA_DIR", tempfile.mkdtemp(prefix="bilatune-tests-"))


@pytest.fixture(scope="session")
def app_client() -> Iterator[TestClient]:
    """The service in this process with one solver worker, started and warm."""
    settings = Settings(workers=1, data_dir=Path(tempfile.mkdtemp(prefix="bilatune-client-")))
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        wait_for(lambda: c.get("/readyz").status_code == 200, READY_TIMEOUT, "readiness")
        yield c


class LiveServer(live.LiveServer):
    """``python -m bilatune serve`` (two workers, no access log); ``url`` is its base URL."""

    def __init__(self, **env: str) -> None:
        super().__init__(ready_timeout=READY_TIMEOUT, BILATUNE_ACCESS_LOG="false", **env)

    def stop(self, sig: int = signal.SIGTERM, grace: float = 30.0) -> None:
        super().stop(sig, grace)
        shutil.rmtree(self.data, ignore_errors=True)


@pytest.fixture(scope="session")
def server() -> Iterator[LiveServer]:
    """A live service on loopback with an API key (``API_KEY``) and two solver workers."""
    s = LiveServer(BILATUNE_API_KEY=API_KEY)
    try:
        yield s
    finally:
        s.stop()


def generate(openapi: Path, out: Path) -> str:
    """Run openapi-python-client on ``openapi`` into ``out``; its output (stdout + stderr)."""
    bindir = str(Path(sys.executable).parent)  # its ruff post-hooks are on the venv's PATH
    env = {**os.environ, "PATH": bindir + os.pathsep + os.environ.get("PATH", "")}
    exe = shutil.which("openapi-python-client", path=env["PATH"])
    assert exe is not None, "openapi-python-client is not installed (the dev extra pins it)"
    # A record POSTed as CSV (/v1/identify/*) is a body of bytes to a generated client.
    config = out.parent / "generator.yaml"
    config.write_text("content_type_overrides:\n  text/csv: application/octet-stream\n")
    proc = subprocess.run(
        [
            exe,
            "generate",
            "--path",
            str(openapi),
            "--meta",
            "none",
            "--output-path",
            str(out),
            "--fail-on-warning",
            "--config",
            str(config),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    text = (proc.stdout + proc.stderr).strip()
    assert proc.returncode == 0, text
    return text


@pytest.fixture(scope="session")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Iterator[types.ModuleType]:
    """The client openapi-python-client generates from the committed openapi.json, imported
    (it must print nothing but the line naming where it writes)."""
    root = tmp_path_factory.mktemp("generated")
    out = root / GENERATED
    text = generate(ROOT / "openapi.json", out)
    assert text.splitlines() == [f"Generating {out}"], f"the generator printed:\n{text}"
    sys.path.insert(0, str(root))
    try:
        yield importlib.import_module(GENERATED)
    finally:
        sys.path.remove(str(root))
        for name in [m for m in sys.modules if m.split(".")[0] == GENERATED]:
            del sys.modules[name]
