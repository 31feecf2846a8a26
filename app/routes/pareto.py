"""POST /v1/pareto: the contact/free-motion trade-off at one cantilever."""

from __future__ import annotations

from fastapi import APIRouter, Request

from ..auth import AUTH
from ..schemas import ParetoRequest, ParetoResult
from .common import V1_ERRORS, JsonBytes, LeanRoute, gone_hooks

router = APIRouter(tags=["tuning"], route_class=LeanRoute, dependencies=AUTH)


@router.post(
    "/pareto",
    operation_id="pareto",
    summary="The Pareto front of contact error against free-motion error (FP)",
    response_model=ParetoResult,
    response_class=JsonBytes,
    responses=V1_ERRORS,
)
async def pareto(body: ParetoRequest, request: Request) -> JsonBytes:
    """Certified FP tunings for weights running from contact to free motion, with the
    slope d e_c / d e_n along the front."""
    state = request.app.state
    data = await state.pool.run(
        "pareto", body.options(), timeout=state.settings.time_limit, gone=gone_hooks(request)
    )
    return JsonBytes(data)
