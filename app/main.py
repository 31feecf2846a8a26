"""The REST service: ``create_app(settings)`` builds it; ``bilatune serve`` serves it.

Routes (v1 contract, design.md): POST /v1/tune, /v1/analyze, /v1/sweep, /v1/pareto,
/v1/plots/{kind}; sweep jobs at /v1/sweeps; GET /v1/defaults, /healthz, /readyz, /metrics.
Every error is problem+json (app/errors.py); solves run in a pool of worker processes
(app/workers.py), sweep jobs in chunks (app/jobs.py) stored in SQLite (app/store.py).
``bilatune serve`` (app/server.py) adds the connection limits and timeouts; plain
``uvicorn --factory bilatune.app.main:create_app`` serves the same routes without them.
Importing this module reads nothing: ``app`` is built on first use (``uvicorn
bilatune.app.main:app`` works too), from the environment then.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware

from . import errors, openapi
from .auth import KeyRing, load_keys
from .jobs import Chunks, DaskChunks, JobManager, LocalChunks
from .metrics import Metrics
from .middleware import BodyLimit, Observe
from .routes import analyze, identify, meta, pareto, plots, simulate, sweep, sweeps, tune
from .routes.common import FastLane, lean_routes
from .routes.page import install_page
from .settings import Settings
from .store import JobStore
from .workers import SolverPool

__all__ = ["app", "create_app"]  # noqa: F822 (``app`` is built on first use)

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

    Raises
    ------
    auth.KeyFileError
        The keys file (``api_keys``) cannot be read or has a bad line (named).
    """
    cfg = settings if settings is not None else Settings()
    keys = KeyRing(
        cfg.api_key.get_secret_value() if cfg.api_key is not None else None,
        load_keys(cfg.api_keys) if cfg.api_keys is not None else None,
    )

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        pool = SolverPool(
            cfg.workers,
            cfg.queue_size,
            retry_after=cfg.retry_after,
            startup_timeout=cfg.startup_timeout,
            sweep_share=cfg.sweep_share,
            heartbeat_interval=cfg.heartbeat_interval,
            heartbeat_timeout=cfg.heartbeat_timeout,
            affinity=cfg.worker_affinity,
        )
        pool.start()
        app.state.pool = pool
        dask: DaskChunks | None = None
        chunks: Chunks = LocalChunks(pool, cfg.chunk_time_limit)
        if cfg.dask_scheduler:
            dask = DaskChunks(cfg.dask_scheduler)
            await dask.start()
            chunks = dask
        store = JobStore(cfg.data_dir, busy_timeout=cfg.store_busy_timeout)
        cap = None if cfg.max_store_mb is None else int(cfg.max_store_mb * 1024 * 1024)
        jobs = JobManager(
            store,
            chunks,
            chunk_size=cfg.chunk_size,
            batch=cfg.sync_chunk_size,
            max_jobs=cfg.max_jobs,
            retention=cfg.job_retention,
            resume=cfg.resume_jobs,
            max_store_bytes=cap,
        )
        await jobs.start()  # a store that cannot be opened leaves the other routes up
        app.state.jobs = jobs
        logger.info(
            "bilatune: %d solver worker(s) (sweeps on at most %d), queue %d, time limit %g s, "
            "jobs in %s (%s) on %s, keys: %s",
            cfg.workers,
            pool.bulk_slots,
            cfg.queue_size,
            cfg.time_limit,
            store.path,
            store.unavailable or "open",
            chunks.name,
            keys.describe(),
        )
        try:
            yield
        finally:
            await jobs.stop()
            await store.close()
            if dask is not None:
                await dask.close()
            await pool.close()

    app = FastAPI(
        title="bilatune",
        version=VERSION,
        summary="Certified gains for bilateral haptic coupling in AFM nanomanipulation.",
        description=DESCRIPTION,
        lifespan=lifespan,
        # The service's observability is its own (metrics, access log, request ids): FastAPI's
        # native OpenTelemetry would look up the global providers on every request.
        telemetry={"tracing": False, "metrics": False, "logs": False},
        openapi_tags=[
            {"name": "tuning", "description": "Gains from the solver: tune, sweep, Pareto."},
            {"name": "jobs", "description": "Large sweeps as jobs: status, results, cancel."},
            {"name": "analysis", "description": "Reports on given gains."},
            {
                "name": "simulation",
                "description": "The approach-retract in time, and the controller to embed.",
            },
            {"name": "plots", "description": "Plots (PNG, SVG) and their data (JSON)."},
            {
                "name": "identification",
                "description": "The rig from its records: haptic master, stage, cantilever.",
            },
            {"name": "meta", "description": "Defaults, liveness, readiness and metrics."},
        ],
    )
    app.state.settings = cfg
    app.state.keys = keys
    metrics = Metrics(lambda: app.state)
    app.state.metrics = metrics
    errors.install(app)

    # each router declares its own security dependency (auth.AUTH): LeanRoute runs the
    # route's dependencies, not those given here
    routers = (tune, analyze, sweep, pareto, simulate, plots, sweeps, identify)
    for module in routers:
        app.include_router(module.router, prefix="/v1")
    app.include_router(sweeps.reads, prefix="/v1")
    app.include_router(meta.router, prefix="/v1")
    app.include_router(meta.probes)
    app.include_router(meta.ops)
    install_page(app)  # GET /: the bench page (not in the API's schema)

    # innermost: the lean path of the solve routes, inside every layer added below
    app.add_middleware(FastLane, routes=lean_routes("/v1", *(m.router for m in routers)))
    if cfg.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=cfg.cors_origins,
            allow_methods=["GET", "POST", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    app.add_middleware(
        BodyLimit,
        limit=cfg.max_body_size,
        streamed={
            identify.PREFIX: cfg.identify_max_body_size,
            identify.PLOT_PATH: cfg.identify_max_body_size,
        },
    )
    app.add_middleware(Observe, metrics=metrics, access_log=cfg.access_log)
    openapi.install(app, secured=keys.required)
    return app


_app: FastAPI | None = None


def __getattr__(name: str) -> Any:
    """``app``: the service of the environment's settings, built when first asked for."""
    global _app
    if name != "app":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    if _app is None:
        _app = create_app()
    return _app
