"""The lean path (``routes.common.FastLane``): POSTs of the solve routes go straight to their
route, and answer exactly what the router's path answers (errors and metrics included)."""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bilatune.app.main import create_app
from bilatune.app.routes import common
from bilatune.app.settings import Settings
from tests.api.conftest import wait_ready

#: (body, headers): a good tune, and the ways a body can be wrong.
CASES: list[tuple[bytes, dict[str, str]]] = [
    (b'{"kc": 2.4}', {}),
    (b'{"kc": 2.4, "scaling": {"af": 6e6}}', {}),
    (b'{"kc": -1}', {}),
    (b'{"kc": 2.4, "kc": 3}', {}),
    (b'{"kc": 2.4', {}),
    (b"[" * 100 + b"]" * 100, {}),
    (b'{"kc": 2.4, "plant": {"mv": "x"}}', {}),
    (b'{"kc": 2.4}', {"content-type": "text/plain"}),
    (b'{"kc": 1e999}', {}),
]


def _app(lane: bool, **settings: Any) -> TestClient:
    app = create_app(
        Settings(workers=0, access_log=False, data_dir=Path(tempfile.mkdtemp()), **settings)
    )
    if not lane:
        app.user_middleware = [m for m in app.user_middleware if m.cls is not common.FastLane]
    return TestClient(app, raise_server_exceptions=False)


@pytest.fixture(scope="module")
def clients() -> Iterator[tuple[TestClient, TestClient]]:
    with _app(True, api_key="k" * 20) as lean, _app(False, api_key="k" * 20) as routed:
        wait_ready(lean)
        wait_ready(routed)
        yield lean, routed


def _answer(c: TestClient, body: bytes, headers: dict[str, str], key: bool = True) -> Any:
    h = {"content-type": "application/json", **headers}
    if key:
        h["authorization"] = "Bearer " + "k" * 20
    r = c.post("/v1/tune", content=body, headers=h)
    d = r.json()
    if isinstance(d, dict) and isinstance(d.get("solver"), dict):
        d["solver"].pop("time_ms")
        d["solver"].pop("cached")
    return r.status_code, r.headers["content-type"], d


def test_the_lean_path_answers_as_the_router(
    clients: tuple[TestClient, TestClient], monkeypatch: pytest.MonkeyPatch
) -> None:
    lean, routed = clients
    handled = []
    original = common.LeanRoute.handle

    async def handle(self: common.LeanRoute, *args: Any) -> None:
        handled.append(self.path)
        await original(self, *args)

    monkeypatch.setattr(common.LeanRoute, "handle", handle)
    for body, headers in CASES:
        a = _answer(lean, body, headers)
        assert handled == [], "the lean path went through the router"
        b = _answer(routed, body, headers)
        assert handled == ["/tune"]
        handled.clear()
        assert a == b, body
    assert _answer(lean, b'{"kc": 2.4}', {}, key=False) == _answer(
        routed, b'{"kc": 2.4}', {}, key=False
    )
    statuses = {_answer(lean, body, headers)[0] for body, headers in CASES}
    assert statuses == {200, 415, 422}


def test_the_lean_path_is_counted_under_its_route(clients: tuple[TestClient, TestClient]) -> None:
    lean, _ = clients
    _answer(lean, b'{"kc": 2.4}', {})
    text = lean.get("/metrics", headers={"authorization": "Bearer " + "k" * 20}).text
    assert 'route="/v1/tune"' in text
    assert 'route="unmatched",method="POST"' not in text


def test_other_methods_and_paths_go_the_ordinary_way(
    clients: tuple[TestClient, TestClient],
) -> None:
    lean, _ = clients
    h = {"authorization": "Bearer " + "k" * 20}
    assert lean.get("/v1/tune", headers=h).status_code == 405
    slash = lean.post("/v1/tune/", json={"kc": 2.4}, headers=h, follow_redirects=False)
    assert slash.status_code in (307, 404)  # the router's answer, not the lane's
    assert lean.post("/v1/nowhere", json={"kc": 2.4}, headers=h).status_code == 404
