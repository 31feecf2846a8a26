"""POST /v1/analyze: the stability and transparency report of given gains."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Request

from ..auth import AUTH
from ..schemas import PAPER_EXAMPLE, AnalyzeRequest, AnalyzeResult
from .common import V1_ERRORS, JsonBytes, LeanRoute, gone_hooks

router = APIRouter(tags=["analysis"], route_class=LeanRoute, dependencies=AUTH)

_EXAMPLES = {
    "paper": {
        "summary": "The paper's FP gains at kc = 2.4 N/m",
        "value": {**PAPER_EXAMPLE, "gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}},
    },
    "dff": {
        "summary": "DFF, unstable scaling (R = 120 > Rmax = 21.7)",
        "value": {"kc": 2.4, "scheme": "dff", "scaling": {"af": 6e6, "ad": 5e4}},
    },
}


@router.post(
    "/analyze",
    operation_id="analyze",
    summary="Analyze given gains: limits, checks, Llewellyn curves, impedances, transparency",
    response_model=AnalyzeResult,
    response_class=JsonBytes,
    responses=V1_ERRORS,
)
async def analyze(
    body: Annotated[AnalyzeRequest, Body(openapi_examples=_EXAMPLES)], request: Request
) -> JsonBytes:
    """The necessary limits (Gn_lim, Kfp_max, Bfp_min, Bfp_max) and their checks, Llewellyn's
    C1, C2, C3 on a frequency grid with w_c, the felt and ideal impedances Zop, and the
    transparency figures of the given gains (FP) or scaling (DFF)."""
    state = request.app.state
    data = await state.pool.run(
        "analyze", body.options(), timeout=state.settings.time_limit, gone=gone_hooks(request)
    )
    return JsonBytes(data)
