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
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import httpx
import pytest

from tests.page.browser.helpers import (
    API_KEY,
    ARGS,
    CHROMIUM,
    HOW,
    READY_TIMEOUT,
    ROOT,
    WIDE,
    Service,
)

# No browser: this folder's tests are skipped, with one line saying how to get one; in CI,
# which installs it (.ci/run), they run and fail instead.
if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)) and not os.environ.get("CI"):
    pytest.skip(HOW, allow_module_level=True)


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


@pytest.fixture(scope="session")
def chromium() -> str:
    """The browser's path; skip (fail in CI, which installs it) when there is none."""
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        pytest.fail(f"CI must run the page tests: {HOW}")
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
