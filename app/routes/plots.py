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
from ...solver.requests import duration_steps
from ..auth import AUTH
from ..errors import ApiError
from ..schemas import (
    MAX_SIMULATE_SAMPLES,
    PlotApproachRequest,
    PlotBodeRequest,
    PlotData,
    PlotLlewellynRequest,
    PlotParetoRequest,
    PlotRegionRequest,
    PlotSweepRequest,
)
from .common import LeanRoute, errors, solve

router = APIRouter(prefix="/plots", tags=["plots"], route_class=LeanRoute, dependencies=AUTH)
Endpoint = TypeVar("Endpoint", bound=Callable[..., Awaitable[Response]])

#: Media types served, in order of preference when the client accepts several equally.
MEDIA = {"image/png": "png", "image/svg+xml": "svg", "application/json": "json"}


def negotiate(accept: str | None, offers: dict[str, str] | None = None) -> str:
    """The format for an Accept header (RFC 9110 §12.5.1), or a 406 problem.

    Each offered media type takes the q of the most specific range that matches it (the
    type itself, then ``type/*``, then ``*/*``), so ``image/png;q=0, */*;q=0.1`` refuses PNG;
    ties go to the order of ``offers`` (default ``MEDIA``: PNG, SVG, JSON).
    """
    offers = MEDIA if offers is None else offers
    if not accept or not accept.strip():
        return next(iter(offers.values()))
    ranges: list[tuple[str, float]] = []
    for item in accept.split(","):
        parts = [p.strip() for p in item.split(";")]
        media = parts[0].lower()
        if not media:
            continue
        q = 1.0
        for p in parts[1:]:
            if p.lower().startswith("q="):
                try:
                    q = float(p[2:])
                except ValueError:
                    q = 0.0
        ranges.append((media, q if 0 <= q <= 1 else 0.0))
    best: tuple[float, int, str] | None = None
    for rank, (m, fmt) in enumerate(offers.items()):
        kind = m.partition("/")[0]
        q_of: float | None = None
        specificity = -1
        for media, q in ranges:
            level = 2 if media == m else 1 if media == f"{kind}/*" else 0 if media == "*/*" else -1
            if level > specificity:
                specificity, q_of = level, q
        if q_of is None or q_of <= 0:
            continue
        cand = (q_of, -rank, fmt)
        if best is None or cand > best:
            best = cand
    if best is None:
        raise ApiError(
            406,
            "not-acceptable",
            f"Accept {accept!r} matches none of: {', '.join(offers)}.",
        )
    return best[2]


_PLOT_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The plot (PNG or SVG) or its data (JSON), by the Accept header.",
        "content": {
            "image/png": {"schema": {"type": "string", "format": "binary"}},
            "image/svg+xml": {"schema": {"type": "string"}},
        },
        "model": PlotData,  # application/json: a named component
    },
    **errors(401, 406, 408, 413, 415, 422, 500, 501, 503, 504),
}


async def _plot(request: Request, kind: str, options: dict[str, Any]) -> Response:
    fmt = negotiate(request.headers.get("accept"))
    data = await solve(request, "plot", {"kind": kind, "fmt": fmt, "options": options})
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
async def plot_bode(body: PlotBodeRequest, request: Request) -> Response:
    """|Zop| (N·s/m) and phase (°) in contact and free motion, with Table 1's asymptotes."""
    return await _plot(request, "bode", body.options())


@_route("llewellyn", "Llewellyn's conditions C1, C2, C3 against frequency (Fig. 14)")
async def plot_llewellyn(body: PlotLlewellynRequest, request: Request) -> Response:
    """C1, C2 (m/(N·s)), C3 (m²/(N·s)²) against ω (rad/s), with the band and w_c."""
    return await _plot(request, "llewellyn", body.options())


@_route("region", "The DFF stable region in the (Ad, Af) plane (Fig. 7)")
async def plot_region(body: PlotRegionRequest, request: Request) -> Response:
    """R = Af/Ad < Rmax = γ/keq for several keq (N/m); the request's (Ad, Af) marked."""
    return await _plot(request, "region", body.options())


@_route("sweep", "Tuned gains and transparency against kc")
async def plot_sweep(body: PlotSweepRequest, request: Request) -> Response:
    """Kfp (N/m), Bfp (N·s/m), Gn (m/(N·s)) and the transparency figures against kc (N/m)."""
    options = body.options()
    options["kc"] = kc_values(options["kc"])
    return await _plot(request, "sweep", options)


@_route("pareto", "The contact/free-motion Pareto front (FP)")
async def plot_pareto(body: PlotParetoRequest, request: Request) -> Response:
    """Contact error against free-motion error along the front, with the gains."""
    return await _plot(request, "pareto", body.options())


@_route("approach", "The force felt and Af·Fe against time, events marked (Figs. 8-10, 15)")
async def plot_approach(body: PlotApproachRequest, request: Request) -> Response:
    """A simulated approach-retract (as /v1/simulate): Fm (N, felt) and Af·Fe (N) against
    time (s), pull-in, contact and pull-off marked, the verdict in the title."""
    check_samples(body)
    return await _plot(request, "approach", body.options())


def check_samples(body: Any) -> None:
    """Reject a simulation longer than the service runs, naming experiment.duration."""
    try:
        duration_steps(
            body.experiment.duration, body.plant.te, MAX_SIMULATE_SAMPLES, "the service's "
        )
    except ValidationError as e:
        raise e.within("experiment") from None
