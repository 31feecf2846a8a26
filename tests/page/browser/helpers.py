"""What the page's browser tests share: the browser's path and flags, loading, screenshots,
and the paper's case in the check form."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[3]
#: Where the screenshots go: build/screenshots (git ignores it: every run rewrites them, and
#: the sweep's show a new job id). BILATUNE_PAGE_SHOTS=docs/img refreshes the README's.
SHOTS = Path(os.environ.get("BILATUNE_PAGE_SHOTS", ROOT / "build" / "screenshots"))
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


@dataclass
class Service:
    """The running service: its base URL and an authenticated client for direct calls."""

    base: str
    client: httpx.Client

    def post(self, path: str, body: dict[str, Any], **headers: str) -> httpx.Response:
        return self.client.post(path, json=body, headers=headers)

    def offers(self, *routes: str) -> bool:
        """Whether the service's schema has these routes."""
        paths = self.client.get("/openapi.json").json()["paths"]
        return all(r in paths for r in routes)


#: The check form and its output.
CHECK_FORM, CHECK_OUT = "#analyze", "#check-output"
#: The paper's FP experiment (Bolopion et al. 2009, Sec. 5): kc 2.4 N/m, Af 6e6, Ad 5e4.
PAPER = {
    "kc": 2.4,
    "scaling": {"af": 6e6, "ad": 5e4},
    "gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0},
}


def fill_paper_gains(page: Any) -> None:
    """The paper's case (``PAPER``) in the check form, Advanced unfolded, not yet sent."""
    form = CHECK_FORM
    page.fill(f'{form} [name="kc"]', "2.4")
    page.fill(f'{form} [name="gains.kfp"]', "100")
    page.fill(f'{form} [name="gains.bfp"]', "2")
    page.fill(f'{form} [name="gains.gn"]', "48")
    page.click(f"{form} details.section > summary")
    page.fill(f'{form} [name="scaling.af"]', "6e6")
    page.fill(f'{form} [name="scaling.ad"]', "5e4")


def fill_box(page: Any, mv: str, bv: str) -> None:
    """An uncertainty box on mv and bv in the check form, as typed (``"0.32, 0.48"``)."""
    form = CHECK_FORM
    page.check(f'{form} [name="uncertainty"]')
    page.fill(f'{form} [name="uncertainty.mv"]', mv)
    page.fill(f'{form} [name="uncertainty.bv"]', bv)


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
    page.evaluate("document.activeElement && document.activeElement.blur()")  # no caret
    out = []
    for width in (WIDE, NARROW):
        page.set_viewport_size({"width": width, "height": 900})
        frames(page)
        page.wait_for_function(
            "() => [...document.querySelectorAll('.chart-box')].every(b => "
            "!b.firstElementChild || b.offsetParent === null || "
            "Math.abs(b.firstElementChild.getAttribute('width') - b.clientWidth) < 3)"
        )
        overflow = page.evaluate("document.documentElement.scrollWidth")
        assert overflow <= width, f"{view} at {width} px is {overflow} px wide"
        path = SHOTS / f"page-{view}-{width}.png"
        page.screenshot(path=str(path), full_page=True)
        out.append(path)
    page.set_viewport_size({"width": WIDE, "height": 900})
    return out
