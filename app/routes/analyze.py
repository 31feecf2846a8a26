"""POST /v1/analyze: the stability and transparency report of given gains."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Request

from ..auth import AUTH
from ..schemas import PAPER_EXAMPLE, AnalyzeRequest, AnalyzeResult
from .common import JsonBytes, LeanRoute, solve, solve_route

_SUMMARY = "Analyze given gains: limits, checks, Llewellyn curves, impedances, transparency"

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


@solve_route(router, "/analyze", AnalyzeResult, _SUMMARY)
async def analyze(
    body: Annotated[AnalyzeRequest, Body(openapi_examples=_EXAMPLES)], request: Request
) -> JsonBytes:
    """The necessary limits (Gn_lim, Kfp_max, Bfp_min, Bfp_max) and their checks, Llewellyn's
    C1, C2, C3 on a frequency grid with w_c, the felt and ideal impedances Zop, and the
    transparency figures of the given gains (FP) or scaling (DFF)."""
    return JsonBytes(await solve(request, "analyze", body.options()))
