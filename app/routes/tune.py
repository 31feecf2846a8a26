"""POST /v1/tune: certified gains for one cantilever."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Request

from ...solver.batching import exact_engine
from ..auth import AUTH
from ..schemas import PAPER_EXAMPLE, TuneRequest, TuneResult
from .common import JsonBytes, LeanRoute, solve, solve_route

_SUMMARY = "Tune and certify the coupling gains for one cantilever"

router = APIRouter(tags=["tuning"], route_class=LeanRoute, dependencies=AUTH)

# Not factored: each route's OpenAPI examples, alike in shape only.
_EXAMPLES = {
    "worst case": {"summary": "The paper's defaults at kc = 2.4 N/m", "value": {"kc": 2.4}},
    "paper": {"summary": "The paper's FP case (Af = 6e6, Ad = 5e4)", "value": PAPER_EXAMPLE},
    "dff": {
        "summary": "DFF at a stable scaling",
        "value": {"kc": 2.4, "scheme": "dff", "scaling": {"af": 1.2e5, "ad": 5e4}},
    },
}


@solve_route(router, "/tune", TuneResult, _SUMMARY)
async def tune(
    body: Annotated[TuneRequest, Body(openapi_examples=_EXAMPLES)], request: Request
) -> JsonBytes:
    """Recommend gains (FP: Kfp, Bfp, Gn) certified by Llewellyn's conditions on the band,
    or the Routh-Hurwitz verdict (DFF). An infeasible tuning is a 200 with
    `status: "infeasible"` and a `diagnosis`."""
    options = body.options()
    # Tunes of the exact engine (milliseconds each) that wait at once share a worker's turn.
    batch = "tune" if exact_engine(options) else None
    return JsonBytes(await solve(request, "tune", options, batch))
