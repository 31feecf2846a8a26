"""Fixtures of the service tests: the app in-process with a real pool of solver workers."""

from __future__ import annotations

import asyncio
import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient

from bilatune.app.main import create_app
from bilatune.app.settings import Settings
from bilatune.app.workers import SolverPool
from tests.helpers import wait_for

# Every app of the tests keeps its jobs in a fresh directory, never in the user's data dir.
os.environ["BILATUNE_DATA_DIR"] = tempfile.mkdtemp(prefix="bilatune-tests-")

#: Time a fresh pool may take to import and warm its solvers (s).
READY_TIMEOUT = 120.0


def wait_ready(client: TestClient, timeout: float = READY_TIMEOUT) -> None:
    """Poll /readyz until 200; fail the test after ``timeout`` seconds."""
    wait_for(lambda: client.get("/readyz").status_code == 200, timeout, "readiness")


def make_client(**settings: Any) -> TestClient:
    """A TestClient (not started) of an app with these settings (jobs in a fresh directory
    unless ``data_dir`` is given)."""
    settings.setdefault("data_dir", tempfile.mkdtemp(prefix="bilatune-test-"))
    return TestClient(create_app(Settings(**settings)), raise_server_exceptions=False)


def started(**settings: Any) -> TestClient:
    """A started, ready TestClient; the caller exits it (``c.__exit__(None, None, None)``)."""
    c = make_client(**settings)
    c.__enter__()
    wait_ready(c)
    return c


@contextlib.contextmanager
def running(**settings: Any) -> Iterator[TestClient]:
    """``started`` as a context: the app is shut down when the block is left."""
    c = started(**settings)
    try:
        yield c
    finally:
        c.__exit__(None, None, None)


@pytest.fixture(scope="session")
def client() -> Iterator[TestClient]:
    """The service with one solver worker process, started and warm (shared by the tests)."""
    with make_client(workers=1) as c:
        wait_ready(c)
        yield c


ProblemCheck = Callable[..., dict[str, Any]]


@pytest.fixture
def problem() -> ProblemCheck:
    """Check an RFC 9457 problem response; returns its body."""

    def check(response: httpx.Response, status: int) -> dict[str, Any]:
        assert response.status_code == status, response.text[:500]
        assert response.headers["content-type"].startswith("application/problem+json")
        body: dict[str, Any] = response.json()
        for key in ("type", "title", "status", "detail"):
            assert key in body, body
        assert body["status"] == status
        assert "Traceback" not in response.text
        return body

    return check


async def ready_pool(pool: SolverPool) -> None:
    """Start ``pool`` and wait until every worker is warm (at most 120 s)."""
    pool.start()
    for _ in range(2400):
        if pool.ready:
            return
        await asyncio.sleep(0.05)
    raise AssertionError("the pool was not ready")
