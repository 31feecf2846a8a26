"""POST /v1/sweep: many cantilevers, one problem, results in input order."""

from __future__ import annotations

import json
import math
from typing import Any

from fastapi import APIRouter

from ...solver.options import kc_values
from ..schemas import SweepRequest, SweepResult
from .common import V1_ERRORS, JsonBytes, PoolDep, SettingsDep

router = APIRouter(tags=["tuning"])

#: Chunks per worker: enough to balance uneven solves, few enough to keep IPC small.
CHUNKS_PER_WORKER = 4
#: Smallest chunk worth a round trip to a worker.
MIN_CHUNK = 16


def chunks(values: list[float], workers: int) -> list[list[float]]:
    """Split ``values`` into contiguous chunks for ``workers`` workers."""
    size = max(MIN_CHUNK, math.ceil(len(values) / (max(workers, 1) * CHUNKS_PER_WORKER)))
    return [values[i : i + size] for i in range(0, len(values), size)]


async def run_sweep(
    pool: Any, kcs: list[float], options: dict[str, Any], timeout: float
) -> tuple[dict[str, int], list[bytes]]:
    """Run a sweep over the pool: status counts and the results' JSON fragments, in order."""
    payloads = [{"kcs": c, **options} for c in chunks(kcs, pool.workers)]
    outs = await pool.map("sweep", payloads, timeout=timeout)
    summary = {"optimal": 0, "infeasible": 0, "error": 0}
    for counts, _ in outs:
        for k, v in counts.items():
            summary[k] = summary.get(k, 0) + v
    return summary, [frag for _, frag in outs if frag]


@router.post(
    "/sweep",
    operation_id="sweep",
    summary="Tune many cantilevers (a list of kc or a grid), at most 10,000 per request",
    response_model=SweepResult,
    response_class=JsonBytes,
    responses=V1_ERRORS,
)
async def sweep(body: SweepRequest, pool: PoolDep, settings: SettingsDep) -> JsonBytes:
    """One result per kc, in input order; a rejected item has status "error" and a
    message, the others are as from /v1/tune."""
    options = body.options(exclude={"kc"})
    kcs = kc_values(body.options()["kc"])
    summary, fragments = await run_sweep(pool, kcs, options, settings.sweep_time_limit)
    head = f'{{"count":{len(kcs)},"summary":{json.dumps(summary, separators=(",", ":"))},'
    return JsonBytes(head.encode() + b'"results":[' + b",".join(fragments) + b"]}")
