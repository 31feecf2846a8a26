"""The page's route: served at / with its files, outside the API's schema, with no key, and
nothing in it that needs another host (a lab network may have no internet)."""

from __future__ import annotations

import re
from pathlib import Path

from fastapi.testclient import TestClient

from bilatune.app.main import create_app
from bilatune.app.routes.page import STATIC
from bilatune.app.settings import Settings

ROOT = Path(__file__).resolve().parents[2]


def _client() -> TestClient:
    # No lifespan: the page needs no solver, and an API key must not guard it.
    return TestClient(create_app(Settings(workers=0, api_key="secret")))


def _files() -> list[Path]:
    return sorted(p for p in STATIC.rglob("*") if p.is_file())


def test_the_page_and_its_files_are_served_without_the_key() -> None:
    client = _client()
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "script-src 'self'" in r.headers["content-security-policy"]
    assert '<form id="auth"' in r.text
    for path in _files():
        rel = path.relative_to(STATIC).as_posix()
        got = client.get(f"/static/{rel}")
        assert got.status_code == 200, rel
        assert got.content == path.read_bytes()
        assert got.headers["x-content-type-options"] == "nosniff"
    assert (
        client.get("/static/js/main.js")
        .headers["content-type"]
        .startswith(("text/javascript", "application/javascript"))
    )
    assert client.get("/static/../routes/page.py").status_code == 404
    assert client.post("/v1/tune", json={"kc": 2.4}).status_code == 401


def test_the_page_is_not_in_the_api_schema() -> None:
    schema = _client().app.openapi()  # type: ignore[attr-defined]
    assert "/" not in schema["paths"]
    assert not [p for p in schema["paths"] if p.startswith("/static")]
    committed = (ROOT / "openapi.json").read_text(encoding="utf-8")
    assert '"/": {' not in committed


def test_every_file_the_page_loads_is_its_own() -> None:
    html = (STATIC / "index.html").read_text(encoding="utf-8")
    refs = re.findall(r'(?:src|href)="([^"]+)"', html)
    scripts = [p for p in _files() if p.suffix == ".js"]
    for p in scripts:
        refs += re.findall(r'from "\./([^"]+)"', p.read_text(encoding="utf-8"))
    assert refs
    for ref in refs:
        if ref.startswith("#"):
            continue
        assert not re.match(r"^[a-z]+:|^//", ref), f"a reference to another host: {ref}"
        if ref.startswith("/static/"):
            assert (STATIC / ref.removeprefix("/static/")).is_file(), ref
        elif not ref.startswith("/"):
            assert (STATIC / "js" / ref).is_file(), ref
    for p in _files():
        text = p.read_text(encoding="utf-8")
        urls = set(re.findall(r"https?://[^\s\"')]+", text))
        assert urls <= {"http://www.w3.org/2000/svg"}, (p.name, urls)
