"""GET /: the bench page, a static single page (app/static/) served by the service itself.

The page is plain HTML, CSS and JavaScript modules, with nothing fetched from elsewhere (a lab
network may have no internet): it builds its forms from the published schema
(``/openapi.json``) and ``GET /v1/defaults`` and calls the /v1 routes from the browser. It is
not part of the API, so neither ``/`` nor ``/static`` appears in the OpenAPI schema, and it
needs no API key (the page asks for one and sends it to /v1 only).
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse
from starlette.responses import Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

__all__ = ["HEADERS", "STATIC", "install_page", "router"]

#: The page's files, installed with the package (pyproject's package-data).
STATIC = Path(__file__).resolve().parent.parent / "static"

#: Sent with the page and its files: everything from this origin only (no inline script, no
#: third-party host), revalidated on each load so that an upgraded service serves its page.
HEADERS = {
    "Content-Security-Policy": (
        "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
        "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
        "frame-ancestors 'none'"
    ),
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}

router = APIRouter(include_in_schema=False)


@router.get("/", include_in_schema=False)
async def page() -> FileResponse:
    """The bench page."""
    return FileResponse(STATIC / "index.html", media_type="text/html", headers=HEADERS)


class _Files(StaticFiles):
    """The page's scripts, styles and icon, with the page's headers."""

    async def get_response(self, path: str, scope: Scope) -> Response:
        response = await super().get_response(path, scope)
        response.headers.update(HEADERS)
        return response


def install_page(app: FastAPI) -> None:
    """Serve the page at ``/`` and its files under ``/static`` (outside the API's schema)."""
    app.include_router(router)
    app.mount("/static", _Files(directory=STATIC), name="static")
