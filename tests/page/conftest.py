"""Fixtures of the page tests: the real service and a real headless Chromium, one each per run.

The service is ``python -m bilatune serve`` on a free loopback port with an API key (so that
the page's key handling is exercised by every test); the browser is the system's Chromium
(Debian's ``chromium``) driven by Playwright, with a fresh profile per launch (Playwright
creates a new user-data-dir for each launch). Every test gets a new browser context (fresh
storage) and fails if the page logged an error to the console, raised, or asked any host but
the service for anything.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
#: Where the screenshots go (the README shows one of them).
SHOTS = Path(os.environ.get("BILATUNE_PAGE_SHOTS", ROOT / "docs" / "img"))
CHROMIUM = os.environ.get("BILATUNE_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
HOW = (
    "no Chromium for the page's browser tests: `sudo apt-get install chromium` "
    "(or set BILATUNE_CHROMIUM to a Chromium binary)"
)
#: A closed network stalls Chromium's background services without these.
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
API_KEY = "page-tests-key"
WIDE, NARROW = 1280, 390
READY_TIMEOUT = 120.0


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "console_allows(text): console errors containing text are expected"
    )
    config.addinivalue_line("markers", "no_key: the page starts without the API key")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class Service:
    """The running service: its base URL and an authenticated client for direct calls."""

    base: str
    client: httpx.Client

    def post(self, path: str, body: dict[str, Any], **headers: str) -> httpx.Response:
        return self.client.post(path, json=body, headers=headers)


@pytest.fixture(scope="session")
def chromium() -> str:
    """The browser's path; skip (fail in CI, which installs it) when there is none."""
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the page tests: {HOW}")
        pytest.skip(HOW)
    return CHROMIUM


@pytest.fixture(scope="session")
def service(chromium: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    port = _free_port()
    env = {
        **os.environ,
        "BILATUNE_WORKERS": "1",
        "BILATUNE_API_KEY": API_KEY,
        "BILATUNE_DATA_DIR": str(tmp_path_factory.mktemp("data")),
        "BILATUNE_LOG_LEVEL": "warning",
    }
    cmd = [sys.executable, "-m", "bilatune", "serve", "--host", "127.0.0.1", "--port", str(port)]
    server = subprocess.Popen(cmd, cwd=ROOT, env=env)
    base = f"http://127.0.0.1:{port}"
    client = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {API_KEY}"}, timeout=60)
    try:
        t0 = time.monotonic()
        while True:
            assert server.poll() is None, "the service exited"
            try:
                if client.get("/readyz", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() - t0 < READY_TIMEOUT, "the service did not get ready"
            time.sleep(0.1)
        yield Service(base, client)
    finally:
        client.close()
        server.terminate()
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


@pytest.fixture(scope="session")
def browser(chromium: str) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


@dataclass
class Watch:
    """What a page said that it should not have: console errors, exceptions, foreign hosts."""

    base: str
    errors: list[str] = field(default_factory=list)
    foreign: list[str] = field(default_factory=list)

    def console(self, message: Any) -> None:
        if message.type == "error":
            self.errors.append(message.text)

    def exception(self, error: Any) -> None:
        self.errors.append(f"uncaught: {error}")

    def request(self, request: Any) -> None:
        url: str = request.url
        if not url.startswith((self.base + "/", "data:", "blob:", "about:")):
            self.foreign.append(url)


@pytest.fixture
def page(browser: Any, service: Service, request: pytest.FixtureRequest) -> Iterator[Any]:
    """A fresh context and page on the service, its API key in this tab's sessionStorage."""
    ctx = browser.new_context(viewport={"width": WIDE, "height": 900}, base_url=service.base)
    ctx.grant_permissions(["clipboard-read", "clipboard-write"], origin=service.base)
    if not request.node.get_closest_marker("no_key"):
        ctx.add_init_script(f"sessionStorage.setItem('bilatune.apiKey', {API_KEY!r})")
    watch = Watch(service.base)
    ctx.on("request", watch.request)
    pg = ctx.new_page()
    pg.on("console", watch.console)
    pg.on("pageerror", watch.exception)
    pg.set_default_timeout(30_000)
    try:
        yield pg
    finally:
        ctx.close()
    allowed = [m.args[0] for m in request.node.iter_markers("console_allows")]
    unexpected = [e for e in watch.errors if not any(a in e for a in allowed)]
    assert unexpected == [], f"errors in the browser console: {unexpected}"
    assert watch.foreign == [], f"the page asked other hosts: {watch.foreign}"


def open_page(page: Any, query: str = "") -> None:
    """Load the page (with a query string, as a shared link) and wait until it is built."""
    page.goto(f"/{query}")
    page.wait_for_selector("body[data-ready]")


def frames(page: Any) -> None:
    """Let two animation frames pass (charts redraw at a new width after a frame)."""
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def shoot(page: Any, view: str) -> list[Path]:
    """Screenshots of the page as it is, at 1280 and 390 px; check 390 px needs no sideways
    scrolling. Returns the files written (docs/img/page-VIEW-WIDTH.png)."""
    SHOTS.mkdir(parents=True, exist_ok=True)
    out = []
    for width in (WIDE, NARROW):
        page.set_viewport_size({"width": width, "height": 900})
        frames(page)
        page.wait_for_function(
            "() => [...document.querySelectorAll('.chart-box')].every(b => "
            "!b.firstElementChild || Math.abs(b.firstElementChild.getAttribute('width') - "
            "b.clientWidth) < 3)"
        )
        overflow = page.evaluate("document.documentElement.scrollWidth")
        assert overflow <= width, f"{view} at {width} px is {overflow} px wide"
        path = SHOTS / f"page-{view}-{width}.png"
        page.screenshot(path=str(path), full_page=True)
        out.append(path)
    page.set_viewport_size({"width": WIDE, "height": 900})
    return out
