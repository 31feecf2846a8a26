"""POST /v1/plots/{kind}: a plot as PNG or SVG, or its data as JSON, by the Accept header.

The data come from ``solver.plot_data`` and the drawing from ``app.plots.render``; both run in
a solver worker, off the event loop.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

from fastapi import APIRouter, Request, Response

from ...models._validate import ValidationError
from ...solver.options import kc_values
from ..errors import ApiError
from ..schemas import (
    MAX_SIMULATE_SAMPLES,
    PlotApproachRequest,
    PlotBodeRequest,
    PlotLlewellynRequest,
    PlotParetoRequest,
    PlotRegionRequest,
    PlotSweepRequest,
)
from .common import PoolDep, SettingsDep, errors

router = APIRouter(prefix="/plots", tags=["plots"])
Endpoint = TypeVar("Endpoint", bound=Callable[..., Awaitable[Response]])

#: Media types served, in order of preference when the client accepts several equally.
MEDIA = {"image/png": "png", "image/svg+xml": "svg", "application/json": "json"}


def negotiate(accept: str | None, offered: dict[str, str] | None = None) -> str:
    """The format for an Accept header ("png", "svg", "json" of ``MEDIA``), or a 406 problem.

    ``offered`` maps other routes' media types to their formats (the first is the default).
    """
    table = MEDIA if offered is None else offered
    if not accept or not accept.strip():
        return next(iter(table.values()))
    best: tuple[float, int, str] | None = None
    for item in accept.split(","):
        parts = [p.strip() for p in item.split(";")]
        media = parts[0].lower()
        q = 1.0
        for p in parts[1:]:
            if p.lower().startswith("q="):
                try:
                    q = float(p[2:])
                except ValueError:
                    q = 0.0
        if not 0 < q <= 1:
            continue
        for rank, (m, fmt) in enumerate(table.items()):
            kind = m.partition("/")[0]
            if media in (m, "*/*", f"{kind}/*"):
                cand = (q, -rank, fmt)
                if best is None or cand > best:
                    best = cand
    if best is None:
        raise ApiError(
            406,
            "not-acceptable",
            f"Accept {accept!r} matches none of: {', '.join(table)}.",
        )
    return best[2]


_PLOT_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The plot (PNG or SVG) or its data (JSON), by the Accept header.",
        "content": {
            "image/png": {"schema": {"type": "string", "format": "binary"}},
            "image/svg+xml": {"schema": {"type": "string"}},
            "application/json": {"schema": {"type": "object", "additionalProperties": True}},
        },
    },
    **errors(401, 406, 413, 422, 500, 501, 503, 504),
}


async def _plot(
    request: Request, pool: Any, settings: Any, kind: str, options: dict[str, Any]
) -> Response:
    fmt = negotiate(request.headers.get("accept"))
    data = await pool.run(
        "plot", {"kind": kind, "fmt": fmt, "options": options}, timeout=settings.time_limit
    )
    media = next(m for m, f in MEDIA.items() if f == fmt)
    return Response(content=data, media_type=media)


def _route(kind: str, summary: str) -> Callable[[Endpoint], Endpoint]:
    return router.post(
        f"/{kind}",
        operation_id=f"plot{kind.capitalize()}",
        summary=summary,
        response_class=Response,
        responses=_PLOT_RESPONSES,
    )


@_route("bode", "Bode diagrams of the felt impedance against the ideal (Figs. 5, 6, 12, 13)")
async def plot_bode(
    body: PlotBodeRequest, request: Request, pool: PoolDep, settings: SettingsDep
) -> Response:
    """|Zop| (N·s/m) and phase (°) in contact and free motion, with Table 1's asymptotes."""
    return await _plot(request, pool, settings, "bode", body.options())


@_route("llewellyn", "Llewellyn's conditions C1, C2, C3 against frequency (Fig. 14)")
async def plot_llewellyn(
    body: PlotLlewellynRequest, request: Request, pool: PoolDep, settings: SettingsDep
) -> Response:
    """C1, C2 (m/(N·s)), C3 (m²/(N·s)²) against ω (rad/s), with the band and w_c."""
    return await _plot(request, pool, settings, "llewellyn", body.options())


@_route("region", "The DFF stable region in the (Ad, Af) plane (Fig. 7)")
async def plot_region(
    body: PlotRegionRequest, request: Request, pool: PoolDep, settings: SettingsDep
) -> Response:
    """R = Af/Ad < Rmax = γ/keq for several keq (N/m); the request's (Ad, Af) marked."""
    return await _plot(request, pool, settings, "region", body.options())


@_route("sweep", "Tuned gains and transparency against kc")
async def plot_sweep(
    body: PlotSweepRequest, request: Request, pool: PoolDep, settings: SettingsDep
) -> Response:
    """Kfp (N/m), Bfp (N·s/m), Gn (m/(N·s)) and the transparency figures against kc (N/m)."""
    options = body.options()
    options["kc"] = kc_values(options["kc"])
    return await _plot(request, pool, settings, "sweep", options)


@_route("pareto", "The contact/free-motion Pareto front (FP)")
async def plot_pareto(
    body: PlotParetoRequest, request: Request, pool: PoolDep, settings: SettingsDep
) -> Response:
    """Contact error against free-motion error along the front, with the gains."""
    return await _plot(request, pool, settings, "pareto", body.options())


@_route("approach", "The force felt and Af·Fe against time, events marked (Figs. 8-10, 15)")
async def plot_approach(
    body: PlotApproachRequest, request: Request, pool: PoolDep, settings: SettingsDep
) -> Response:
    """A simulated approach-retract (as /v1/simulate): Fm (N, felt) and Af·Fe (N) against
    time (s), pull-in, contact and pull-off marked, the verdict in the title."""
    check_samples(body)
    return await _plot(request, pool, settings, "approach", body.options())


def check_samples(body: Any) -> None:
    """Reject a simulation longer than the service runs, naming experiment.duration."""
    te = body.plant.te
    duration = body.experiment.duration
    n = duration / te + 1
    if n > MAX_SIMULATE_SAMPLES:
        raise ValidationError(
            "experiment.duration",
            f"duration/te = {n - 1:.6g} samples exceeds the service's {MAX_SIMULATE_SAMPLES} "
            f"(at most {MAX_SIMULATE_SAMPLES * te:.6g} s at te = {te:g} s)",
        )
