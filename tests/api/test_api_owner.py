"""Jobs belong to whoever created them: without a key and with the shared key, the client
(X-Client-ID, else the address); with named keys (BILATUNE_API_KEYS), the key's name; an admin
key sees all. Anyone else gets the 404 of a job that does not exist, on every job route."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bilatune.app.auth import KeyFileError, load_keys

from .conftest import make_client, wait_for

SHARED = "shared-key-0123456789"
ADA, BOB, ROOT = "ada-key-0123456789ab", "bob-key-0123456789ab", "root-key-0123456789a"
JOB = {"kc": [0.05, 2.4]}


def _bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


@pytest.fixture(scope="module")
def keys_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("keys") / "keys"
    path.write_text(f"# the lab's keys\nada:{ADA}\nbob:{BOB}  # a comment\n\nroot:{ROOT}:admin\n")
    return path


@pytest.fixture(scope="module")
def service(keys_file: Path) -> Iterator[TestClient]:
    """Named keys and the shared key both: every way of being someone, in one service."""
    with make_client(workers=0, api_key=SHARED, api_keys=keys_file) as c:
        wait_for(lambda: c.get("/readyz").status_code == 200, 120, "readiness")
        yield c


@pytest.fixture(scope="module")
def open_service() -> Iterator[TestClient]:
    with make_client(workers=0) as c:
        wait_for(lambda: c.get("/readyz").status_code == 200, 120, "readiness")
        yield c


def _create(c: TestClient, headers: dict[str, str]) -> str:
    r = c.post("/v1/sweeps", json=JOB, headers=headers)
    assert r.status_code == 202, r.text
    job_id: str = r.json()["id"]
    wait_for(
        lambda: c.get(f"/v1/sweeps/{job_id}", headers=headers).json()["status"] == "done",
        120,
        "the job's end",
    )
    return job_id


def _reads(c: TestClient, job_id: str, headers: dict[str, str]) -> list[int]:
    return [
        c.get(f"/v1/sweeps/{job_id}", headers=headers).status_code,
        c.get(f"/v1/sweeps/{job_id}/results", headers=headers).status_code,
    ]


def _refused(c: TestClient, job_id: str, headers: dict[str, str], problem: Any) -> None:
    """Every job route answers the 404 of no job, and the job stays."""
    for r in (
        c.get(f"/v1/sweeps/{job_id}", headers=headers),
        c.get(f"/v1/sweeps/{job_id}/results", headers=headers),
        c.delete(f"/v1/sweeps/{job_id}", headers=headers),
    ):
        body = problem(r, 404)
        assert body["type"] == "urn:bilatune:not-found"
    nothing = c.get("/v1/sweeps/AAAAAAAAAAAAAAAA", headers=headers)
    assert problem(nothing, 404)["detail"].replace("AAAAAAAAAAAAAAAA", job_id) == body["detail"]


@pytest.mark.parametrize("shared_key", [False, True])
def test_without_names_a_job_is_its_clients(
    open_service: TestClient, service: TestClient, shared_key: bool, problem: Any
) -> None:
    c = service if shared_key else open_service
    key = _bearer(SHARED) if shared_key else {}
    a = {**key, "X-Client-ID": "client-a"}
    b = {**key, "X-Client-ID": "client-b"}
    job_id = _create(c, a)
    _refused(c, job_id, b, problem)
    _refused(c, job_id, key, problem)  # the address of the test client is not client-a
    assert _reads(c, job_id, a) == [200, 200]
    assert c.delete(f"/v1/sweeps/{job_id}", headers=a).status_code == 204
    assert c.get(f"/v1/sweeps/{job_id}", headers=a).status_code == 404


def test_with_named_keys_a_job_is_its_names(service: TestClient, problem: Any) -> None:
    job_id = _create(service, {**_bearer(ADA), "X-Client-ID": "laptop"})
    _refused(service, job_id, _bearer(BOB), problem)
    _refused(service, job_id, {**_bearer(BOB), "X-Client-ID": "laptop"}, problem)
    _refused(service, job_id, {**_bearer(SHARED), "X-Client-ID": "laptop"}, problem)
    # a client id cannot pose as a name
    _refused(service, job_id, {**_bearer(SHARED), "X-Client-ID": "key:ada"}, problem)
    # ada's, from any machine
    assert _reads(service, job_id, {**_bearer(ADA), "X-Client-ID": "desktop"}) == [200, 200]
    assert service.delete(f"/v1/sweeps/{job_id}", headers=_bearer(ADA)).status_code == 204


def test_an_admin_key_sees_and_removes_every_job(service: TestClient) -> None:
    job_id = _create(service, _bearer(BOB))
    assert _reads(service, job_id, _bearer(ROOT)) == [200, 200]
    assert service.delete(f"/v1/sweeps/{job_id}", headers=_bearer(ROOT)).status_code == 204
    assert service.get(f"/v1/sweeps/{job_id}", headers=_bearer(BOB)).status_code == 404


def test_named_keys_open_the_solve_routes_and_others_do_not(service: TestClient, problem):
    for key in (ADA, ROOT, SHARED):
        assert service.post("/v1/tune", json={"kc": 2.4}, headers=_bearer(key)).status_code == 200
    problem(service.post("/v1/tune", json={"kc": 2.4}, headers=_bearer(ADA[:-1])), 401)
    problem(service.post("/v1/tune", json={"kc": 2.4}, headers=_bearer(ADA + ":admin")), 401)


def test_a_long_job_id_is_not_echoed(open_service: TestClient, problem: Any) -> None:
    long_id = "x" * 10_000
    r = open_service.get(f"/v1/sweeps/{long_id}")
    problem(r, 404)
    assert long_id[:100] not in r.text and len(r.content) < 1000


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("ada\n", "expected 'name:key'"),
        (f"ada:{ADA}:root\n", "expected 'name:key'"),
        ("ada:short\n", "16-256 printable"),
        (f"a da:{ADA}\n", "a name is"),
        (f"ada:{ADA}\nada:{BOB}\n", "given twice"),
        (f"ada:{ADA}\nbob:{ADA}\n", "given twice"),
        ("# nothing\n", "no key"),
    ],
)
def test_a_bad_keys_file_is_named_at_start(tmp_path: Path, text: str, reason: str) -> None:
    path = tmp_path / "keys"
    path.write_text(text)
    with pytest.raises(KeyFileError, match=re.escape(reason)):
        load_keys(path)
    with pytest.raises(KeyFileError, match=r"line|no key"):
        make_client(workers=0, api_keys=path)


def test_serve_with_a_bad_keys_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    path = tmp_path / "keys"
    path.write_text("ada:short\n")
    env = {**os.environ, "BILATUNE_API_KEYS": str(path), "BILATUNE_WORKERS": "0"}
    out = subprocess.run(
        [sys.executable, "-m", "bilatune", "serve", "--port", "0"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "line 1" in lines[0] and "Traceback" not in out.stderr
