"""The REST service: ``create_app(settings)`` builds it; ``uvicorn app.main:app`` serves it.

Routes (v1 contract, design.md): POST /v1/tune, /v1/analyze, /v1/sweep, /v1/pareto,
/v1/plots/{kind}; GET /v1/defaults, /healthz, /readyz. Every error is problem+json
(app/errors.py); solves run in a pool of worker processes (app/workers.py).
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from . import errors, openapi
from .routes import analyze, meta, pareto, plots, simulate, sweep, tune
from .routes.common import require_api_key
from .routes.page import install_page
from .settings import Settings
from .workers import SolverPool

__all__ = ["app", "create_app"]

logger = logging.getLogger("bilatune.app")

VERSION = "1.0.0"
DESCRIPTION = """\
Certified gains for bilateral haptic coupling in AFM nanomanipulation: the Force-Position
(FP) gains Kfp, Bfp, Gn that maximize transparency under Llewellyn absolute stability, and
the Routh-Hurwitz verdict of Direct Force Feedback (DFF).

All quantities are SI (N, m, s, kg, rad/s); every field states its unit. Defaults reproduce
Bolopion et al., J. Micro-Nano Mech. 4:145-158 (2009). Errors are RFC 9457 problem details
(`application/problem+json`).
"""


class BodyLimit:
    """Answer 413 (problem+json) to a request body over ``limit`` bytes, before reading it.

    A declared Content-Length is checked up front; a body without one (chunked) is counted as
    it arrives and buffered (it is small by construction).
    """

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = None
        for name, value in scope["headers"]:
            if name == b"content-length":
                length = value
                break
        if length is not None:
            if length.isdigit() and int(length) > self.limit:
                await self._reject(scope, receive, send)
                return
            await self.app(scope, receive, send)
            return
        if scope.get("method") in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        messages: list[Message] = []
        size = 0
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                break
            size += len(message.get("body", b""))
            if size > self.limit:
                await self._reject(scope, receive, send)
                return
            if not message.get("more_body", False):
                break

        async def replay() -> Message:
            return messages.pop(0) if messages else await receive()

        await self.app(scope, replay, send)

    async def _reject(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = errors.problem_response(
            413,
            "body-too-large",
            f"The request body is over the limit of {self.limit} bytes.",
            instance=scope.get("path"),
            headers={"Connection": "close"},
        )
        await response(scope, receive, send)


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the service.

    Parameters
    ----------
    settings : Settings, optional
        Configuration; None reads the environment (``BILATUNE_*``).

    Returns
    -------
    FastAPI
        The application; its lifespan starts the solver pool and stops it gracefully.
    """
    cfg = settings if settings is not None else Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        pool = SolverPool(
            cfg.workers,
            cfg.queue_size,
            retry_after=cfg.retry_after,
            startup_timeout=cfg.startup_timeout,
        )
        pool.start()
        app.state.pool = pool
        logger.info(
            "bilatune: %d solver worker(s), queue %d, time limit %g s, auth %s",
            cfg.workers,
            cfg.queue_size,
            cfg.time_limit,
            "on" if cfg.api_key is not None else "off",
        )
        try:
            yield
        finally:
            await pool.close()

    app = FastAPI(
        title="bilatune",
        version=VERSION,
        summary="Certified gains for bilateral haptic coupling in AFM nanomanipulation.",
        description=DESCRIPTION,
        lifespan=lifespan,
        openapi_tags=[
            {"name": "tuning", "description": "Gains from the solver: tune, sweep, Pareto."},
            {"name": "analysis", "description": "Reports on given gains."},
            {
                "name": "simulation",
                "description": "The approach-retract in time, and the controller to embed.",
            },
            {"name": "plots", "description": "Plots (PNG, SVG) and their data (JSON)."},
            {"name": "meta", "description": "Defaults, liveness and readiness."},
        ],
    )
    app.state.settings = cfg
    errors.install(app)

    v1 = [Depends(require_api_key)]
    for module in (tune, analyze, sweep, pareto, simulate, plots):
        app.include_router(module.router, prefix="/v1", dependencies=v1)
    app.include_router(meta.router, prefix="/v1", dependencies=v1)
    app.include_router(meta.probes)
    install_page(app)  # GET /: the bench page (not in the API's schema)

    if cfg.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=cfg.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(BodyLimit, limit=cfg.max_body_size)
    openapi.install(app)
    return app


app = create_app()
