"""POST /v1/pareto: the contact/free-motion trade-off at one cantilever."""

from __future__ import annotations

from fastapi import APIRouter, Request

from ..auth import AUTH
from ..schemas import ParetoRequest, ParetoResult
from .common import JsonBytes, LeanRoute, solve, solve_route

_SUMMARY = "The Pareto front of contact error against free-motion error (FP)"

router = APIRouter(tags=["tuning"], route_class=LeanRoute, dependencies=AUTH)


@solve_route(router, "/pareto", ParetoResult, _SUMMARY)
async def pareto(body: ParetoRequest, request: Request) -> JsonBytes:
    """Certified FP tunings for weights running from contact to free motion, with the
    slope d e_c / d e_n along the front."""
    return JsonBytes(await solve(request, "pareto", body.options()))
