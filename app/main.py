"""The REST service: ``create_app(settings)`` builds it; ``bilatune serve`` serves it.

Routes (v1 contract, design.md): POST /v1/tune, /v1/analyze, /v1/sweep, /v1/pareto,
/v1/plots/{kind}; sweep jobs at /v1/sweeps; GET /v1/defaults, /healthz, /readyz, /metrics.
Every error is problem+json (app/errors.py); solves run in a pool of worker processes
(app/workers.py), sweep jobs in chunks (app/jobs.py) stored in SQLite (app/store.py).
``bilatune serve`` (app/server.py) adds the connection limits and timeouts; plain
``uvicorn bilatune.app.main:app`` serves the same routes without them.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware

from . import errors, openapi
from .jobs import Chunks, DaskChunks, JobManager, LocalChunks
from .metrics import Metrics
from .middleware import Auth, BodyLimit, Observe
from .routes import analyze, identify, meta, pareto, plots, simulate, sweep, sweeps, tune
from .routes.common import require_api_key
from .routes.page import install_page
from .settings import Settings
from .store import JobStore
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
            sweep_share=cfg.sweep_share,
            heartbeat_interval=cfg.heartbeat_interval,
            heartbeat_timeout=cfg.heartbeat_timeout,
        )
        pool.start()
        app.state.pool = pool
        dask: DaskChunks | None = None
        chunks: Chunks = LocalChunks(pool, cfg.chunk_time_limit)
        if cfg.dask_scheduler:
            dask = DaskChunks(cfg.dask_scheduler)
            await dask.start()
            chunks = dask
        store = JobStore(cfg.data_dir)
        jobs = JobManager(
            store,
            chunks,
            chunk_size=cfg.chunk_size,
            max_jobs=cfg.max_jobs,
            retention=cfg.job_retention,
            resume=cfg.resume_jobs,
        )
        jobs.start()
        app.state.jobs = jobs
        logger.info(
            "bilatune: %d solver worker(s) (sweeps on at most %d), queue %d, time limit %g s, "
            "jobs in %s on %s, auth %s",
            cfg.workers,
            pool.bulk_slots,
            cfg.queue_size,
            cfg.time_limit,
            store.path,
            chunks.name,
            "on" if cfg.api_key is not None else "off",
        )
        try:
            yield
        finally:
            await jobs.stop()
            store.close()
            if dask is not None:
                await dask.close()
            await pool.close()

    app = FastAPI(
        title="bilatune",
        version=VERSION,
        summary="Certified gains for bilateral haptic coupling in AFM nanomanipulation.",
        description=DESCRIPTION,
        lifespan=lifespan,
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
    metrics = Metrics(lambda: app.state)
    app.state.metrics = metrics
    errors.install(app)

    v1 = [Depends(require_api_key)]
    for module in (tune, analyze, sweep, pareto, simulate, plots, sweeps, identify):
        app.include_router(module.router, prefix="/v1", dependencies=v1)
    app.include_router(sweeps.reads, prefix="/v1", dependencies=v1)
    app.include_router(meta.router, prefix="/v1", dependencies=v1)
    app.include_router(meta.probes)
    app.include_router(meta.ops, dependencies=v1)
    install_page(app)  # GET /: the bench page (not in the API's schema)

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
        streamed={identify.PREFIX: cfg.identify_max_body_size},
    )
    key = cfg.api_key.get_secret_value() if cfg.api_key is not None else None
    app.add_middleware(Auth, key=key)
    app.add_middleware(Observe, metrics=metrics, access_log=cfg.access_log)
    openapi.install(app)
    return app


app = create_app()
