"""GET /v1/defaults, /healthz (alive), /readyz (workers warm, heartbeats fresh), /metrics."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from ..auth import AUTH
from ..errors import ApiError
from ..metrics import CONTENT_TYPE
from ..schemas import Health, TuneRequest
from .common import JsonBytes, PoolDep, SettingsDep, errors, json_route

router = APIRouter(tags=["meta"], dependencies=AUTH)
probes = APIRouter(tags=["meta"])


_DEFAULTS = "The default request: the paper's plant, scaling, band, margin and weights"


@json_route(
    router.get, "/defaults", "getDefaults", TuneRequest, _DEFAULTS, errors(401, 500, 503, 504)
)
async def defaults(request: Request, pool: PoolDep, settings: SettingsDep) -> JsonBytes:
    """Every option of /v1/tune with the value used when it is left out (SI units)."""
    cached: bytes | None = getattr(request.app.state, "defaults", None)
    if cached is None:
        cached = await pool.run("defaults", {}, timeout=settings.time_limit)
        request.app.state.defaults = cached
    return JsonBytes(cached)


@probes.get(
    "/healthz",
    operation_id="healthz",
    summary="Liveness: the server answers",
    response_model=Health,
)
async def healthz() -> Health:
    """Always 200 while the process serves requests."""
    return Health(status="ok")


@probes.get(
    "/readyz",
    operation_id="readyz",
    summary="Readiness: every solver worker is warm and its heartbeat is fresh",
    response_model=Health,
    responses=errors(503),
)
async def readyz(request: Request, pool: PoolDep) -> Health:
    """200 once the workers are warm; 503 (with Retry-After) while they start or restart, or
    while a worker misses its heartbeat (hung). ``jobs`` says whether the job store is open:
    when it is not, only the jobs routes are down, and readiness stands."""
    jobs = getattr(request.app.state, "jobs", None)
    store = None if jobs is None else (jobs.unavailable or "ok")
    if not pool.ready:
        raise ApiError(
            503,
            "not-ready",
            "A solver worker is starting, restarting or not answering its heartbeat.",
            headers={"Retry-After": str(pool.retry_after)},
            extra={"jobs": store},
        )
    return Health(status="ready", workers=pool.workers, jobs=store)


ops = APIRouter(tags=["meta"], dependencies=AUTH)


@ops.get(
    "/metrics",
    operation_id="metrics",
    summary="Metrics in the Prometheus text format",
    response_class=Response,
    responses={
        200: {
            "description": "Requests and latency by route and status, queue depth, workers "
            "busy and restarted, jobs by state.",
            "content": {CONTENT_TYPE: {"schema": {"type": "string"}}},
        },
        **errors(401),
    },
)
async def metrics(request: Request) -> Response:
    """The Prometheus exposition format (text 0.0.4); behind the API key when one is set."""
    jobs = getattr(request.app.state, "jobs", None)
    if jobs is not None:
        await jobs.refresh_counts()  # the store is read off the event loop, not in the render
    return Response(request.app.state.metrics.render(), media_type=CONTENT_TYPE)
