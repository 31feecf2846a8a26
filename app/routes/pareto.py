"""POST /v1/pareto: the contact/free-motion trade-off at one cantilever."""

from __future__ import annotations

from fastapi import APIRouter

from ..schemas import ParetoRequest, ParetoResult
from .common import V1_ERRORS, JsonBytes, PoolDep, SettingsDep

router = APIRouter(tags=["tuning"])


@router.post(
    "/pareto",
    operation_id="pareto",
    summary="The Pareto front of contact error against free-motion error (FP)",
    response_model=ParetoResult,
    response_class=JsonBytes,
    responses=V1_ERRORS,
)
async def pareto(body: ParetoRequest, pool: PoolDep, settings: SettingsDep) -> JsonBytes:
    """Certified FP tunings for weights running from contact to free motion, with the
    slope d e_c / d e_n along the front."""
    payload = body.options()
    data = await pool.run("pareto", payload, timeout=settings.time_limit)
    return JsonBytes(data)
