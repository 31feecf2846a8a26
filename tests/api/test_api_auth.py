"""The API key: with BILATUNE_API_KEY set, every /v1 route needs 'Authorization: Bearer'."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from bilatune.app.main import create_app
from bilatune.app.settings import Settings

API_KEY = "test-key-0123456789"


@pytest.fixture(scope="module")
def auth_client() -> Iterator[TestClient]:
    """The service with an API key (in-process solver thread: auth needs no worker)."""
    app = create_app(Settings(workers=0, api_key=API_KEY))
    with TestClient(app, raise_server_exceptions=False) as c:
        t0 = time.monotonic()
        while c.get("/readyz").status_code != 200:
            assert time.monotonic() - t0 < 120, "not ready"
            time.sleep(0.05)
        yield c


V1 = [
    ("post", "/v1/tune"),
    ("post", "/v1/analyze"),
    ("post", "/v1/sweep"),
    ("post", "/v1/pareto"),
    ("post", "/v1/plots/bode"),
    ("get", "/v1/defaults"),
]


@pytest.mark.parametrize(("method", "path"), V1)
@pytest.mark.parametrize("header", [None, "Bearer wrong", f"Basic {API_KEY}", "Bearer"])
def test_v1_needs_the_key(auth_client: TestClient, problem, method, path, header) -> None:
    headers = {} if header is None else {"Authorization": header}
    r = auth_client.request(method, path, json={"kc": 2.4}, headers=headers)
    body = problem(r, 401)
    assert body["type"] == "urn:bilatune:unauthorized"
    assert r.headers["www-authenticate"].startswith("Bearer")
    assert API_KEY not in r.text


def test_auth_comes_before_validation(auth_client: TestClient, problem) -> None:
    problem(auth_client.post("/v1/tune", json={"kc": -1}), 401)
    r = auth_client.post(
        "/v1/tune", json={"kc": -1}, headers={"Authorization": f"Bearer {API_KEY}"}
    )
    problem(r, 422)


def test_the_key_opens_v1_and_probes_stay_open(auth_client: TestClient) -> None:
    ok = {"Authorization": f"Bearer {API_KEY}"}
    r = auth_client.post("/v1/tune", json={"kc": 2.4}, headers=ok)
    assert r.status_code == 200, r.text
    assert auth_client.get("/healthz").status_code == 200
    assert auth_client.get("/readyz").status_code == 200
    assert auth_client.get("/openapi.json").status_code == 200


def test_no_key_no_auth(client: TestClient) -> None:
    assert client.get("/v1/defaults").status_code == 200


def test_the_key_is_not_logged(caplog: pytest.LogCaptureFixture) -> None:
    settings = Settings(workers=0, api_key=API_KEY)
    assert API_KEY not in repr(settings) and API_KEY not in str(settings.model_dump())
    with caplog.at_level(logging.DEBUG), TestClient(create_app(settings)) as c:
        c.post("/v1/tune", json={"kc": 2.4}, headers={"Authorization": "Bearer nope"})
    assert API_KEY not in caplog.text
