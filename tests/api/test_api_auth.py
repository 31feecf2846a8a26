"""The API key: with BILATUNE_API_KEY set, every /v1 route needs 'Authorization: Bearer'."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from typing import Any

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


@pytest.mark.parametrize("header", [f"bearer {API_KEY}", f"BEARER {API_KEY}", f"Bearer  {API_KEY}"])
def test_only_the_exact_scheme_opens_it(auth_client: TestClient, problem, header: str) -> None:
    r = auth_client.post("/v1/tune", json={"kc": 2.4}, headers={"Authorization": header})
    problem(r, 401)


def test_a_malformed_or_deep_body_without_the_key_is_a_401(auth_client: TestClient, problem):
    for body in (b"{not json", b"[" * 10_000, b'{"a":' * 10_000):
        r = auth_client.post("/v1/tune", content=body, headers={"Content-Type": "application/json"})
        problem(r, 401)


def test_every_route_behind_the_key_refuses_a_request_without_it(
    auth_client: TestClient, problem
) -> None:
    """Every operation of the schema that declares the key is checked by the one dependency
    (FastAPI's routes and LeanRoute alike), and /metrics too."""
    schema = auth_client.get("/openapi.json").json()
    checked = 0
    for path, ops in schema["paths"].items():
        for method, op in ops.items():
            url = path.replace("{job_id}", "nosuchjob").replace("{kind}", "bode")
            r = auth_client.request(method, url, json={"kc": 2.4})
            if op.get("security"):
                problem(r, 401)
                checked += 1
            else:
                assert r.status_code != 401, url
    assert checked >= 18


def test_lean_routes_refuse_dependencies_they_cannot_run() -> None:
    from fastapi import APIRouter, Depends, Request

    from bilatune.app.routes.common import LeanRoute
    from bilatune.app.schemas import TuneRequest

    def needs_settings(x: int) -> None:  # not a function of the request alone
        pass

    router = APIRouter(route_class=LeanRoute, dependencies=[Depends(needs_settings)])

    async def endpoint(body: TuneRequest, request: Request) -> Any:
        return None

    endpoint.__annotations__ = {"body": TuneRequest, "request": Request, "return": Any}

    with pytest.raises(TypeError, match="LeanRoute"):
        router.post("/x")(endpoint)


def test_a_chunked_body_without_the_key_is_not_read(auth_client: TestClient, problem) -> None:
    """No Content-Length: the key is checked before a byte of the body is read (a 401, not
    the 413 of reading past the limit)."""

    def chunks() -> Iterator[bytes]:
        for _ in range(40):
            yield b"[" + b"1," * 20_000 + b"1]"

    r = auth_client.post(
        "/v1/sweep", content=chunks(), headers={"Content-Type": "application/json"}
    )
    problem(r, 401)
    ok = {"Authorization": f"Bearer {API_KEY}", "Content-Type": "application/json"}
    problem(auth_client.post("/v1/sweep", content=chunks(), headers=ok), 413)
