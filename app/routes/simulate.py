"""POST /v1/simulate: the approach-retract in time (JSON, or the series as CSV by Accept);
POST /v1/export: the controller a lab embeds (JSON coefficients, or a C header by Accept)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Request, Response

from ..auth import AUTH
from ..schemas import Controller, ExportRequest, SimulateRequest, SimulateResult
from .common import V1_ERRORS, LeanRoute, errors, solve
from .plots import check_samples, negotiate

router = APIRouter(tags=["simulation"], route_class=LeanRoute, dependencies=AUTH)

#: Media types of /v1/simulate and /v1/export, the default first.
SIMULATE_MEDIA = {"application/json": "json", "text/csv": "csv"}
EXPORT_MEDIA = {"application/json": "json", "text/x-c": "c"}

_SIMULATE_EXAMPLES = {
    "default": {"summary": "FP with tune's gains at kc = 2.4 N/m", "value": {"kc": 2.4}},
    "fig8": {
        "summary": "Fig. 8: DFF, Af = 0.12e6, Ad = 0.05e6, pull-off 1.08 µN",
        "value": {
            "kc": 2.4,
            "scheme": "dff",
            "scaling": {"af": 1.2e5, "ad": 5e4},
            "experiment": {"interaction": {"pull_off": 1.08e-6}},
        },
    },
    "fig9": {
        "summary": "Fig. 9: DFF, Af = 6e6: R = 120, oscillates on contact",
        "value": {"kc": 2.4, "scheme": "dff", "scaling": {"af": 6e6, "ad": 5e4}},
    },
}
_SIMULATE_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The result (JSON), or its series as CSV (text/csv), by Accept.",
        "content": {"text/csv": {"schema": {"type": "string"}}},
    },
    **V1_ERRORS,
    **errors(406),
}
_EXPORT_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The controller as JSON coefficients, or a C99 header (text/x-c).",
        "content": {
            "text/x-c": {"schema": {"type": "string"}},
        },
        "model": Controller,  # application/json: a named component
    },
    **V1_ERRORS,
    **errors(406),
}


def _media(table: dict[str, str], fmt: str) -> str:
    return next(m for m, f in table.items() if f == fmt)


@router.post(
    "/simulate",
    operation_id="simulate",
    summary="Simulate the approach-retract of the tuned (or given) coupling in time",
    response_model=SimulateResult,
    responses=_SIMULATE_RESPONSES,
)
async def simulate(
    body: Annotated[SimulateRequest, Body(openapi_examples=_SIMULATE_EXAMPLES)],
    request: Request,
) -> Response:
    """The loop at Te (Figs. 3, 4, 11) with the nanotranslator, a quasi-static cantilever
    with van der Waals pull-in, a DMT contact with adhesion and pull-off, and the operator's
    hand: the series (SI), the events (pull_in, contact, pull_off) and the verdict (bounded;
    the oscillation after contact). The gains are those given, or those /v1/tune returns for
    the same request (a 422 `infeasible-tuning` with its result when there are none)."""
    fmt = negotiate(request.headers.get("accept"), SIMULATE_MEDIA)
    check_samples(body)
    data = await solve(request, "simulate", {"fmt": fmt, "options": body.options()})
    return Response(content=data, media_type=_media(SIMULATE_MEDIA, fmt))


@router.post(
    "/export",
    operation_id="exportController",
    summary="The controller a lab embeds: JSON coefficients or a C header",
    response_class=Response,
    responses=_EXPORT_RESPONSES,
)
async def export(body: ExportRequest, request: Request) -> Response:
    """The DFF or FP controller of the request (the gains given, or tune's), exactly as
    /v1/simulate runs it: its difference equations at Te and their coefficients (JSON), or
    a self-contained C99 header with a state struct, `reset` and `step` (text/x-c)."""
    fmt = negotiate(request.headers.get("accept"), EXPORT_MEDIA)
    data = await solve(request, "export", {"fmt": fmt, "options": body.options()})
    return Response(content=data, media_type=_media(EXPORT_MEDIA, fmt))
