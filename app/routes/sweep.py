"""POST /v1/sweep: a small sweep answered at once, streamed in input order.

Up to ``sync_sweep_max`` stiffnesses (larger sweeps are jobs: POST /v1/sweeps). The sweep
runs in chunks on the workers' bulk share, at most a few chunks ahead of what the client has
read: a client that stops reading stops the work (and is cut after the write timeout), one
that disconnects cancels it. The body is ``{"count", "results": [...], "summary"}``.
"""

from __future__ import annotations

import asyncio
import json
import time
from array import array
from collections.abc import AsyncIterator

from fastapi import APIRouter, Request, Response
from fastapi.responses import StreamingResponse

from ...solver.options import TuneOptions, kc_values
from ..auth import AUTH
from ..errors import ApiError, invalid_input
from ..jobs import Chunk, LocalChunks, ordered_chunks
from ..schemas import SweepRequest, SweepResult
from .common import LeanRoute, client_of, gone_hooks, solve_route

_SUMMARY = "Tune many cantilevers at once (a list of kc or a grid), streamed"

router = APIRouter(tags=["tuning"], route_class=LeanRoute, dependencies=AUTH)


@solve_route(router, "/sweep", SweepResult, _SUMMARY)
async def sweep(body: SweepRequest, request: Request) -> Response:
    """One result per kc, in input order; a rejected item has status "error" and a
    message, the others are as from /v1/tune. At most `BILATUNE_SYNC_SWEEP_MAX` kc (2,000 by
    default); POST /v1/sweeps runs larger sweeps as jobs."""
    state = request.app.state
    settings = state.settings
    options = body.options(exclude={"kc"})
    kcs = kc_values(body.options()["kc"])
    if len(kcs) > settings.sync_sweep_max:
        reason = (
            f"at most {settings.sync_sweep_max} kc in a synchronous sweep, got {len(kcs)}; "
            "POST /v1/sweeps runs it as a job"
        )
        return invalid_input(
            [{"field": "kc", "location": "body", "reason": reason, "type": "too_long"}],
            instance=request.scope["path"],
        )
    TuneOptions.build(**options)  # a bad option is a 422 before the stream starts
    count = len(kcs)
    chunks = LocalChunks(state.pool, settings.chunk_time_limit)
    gone = gone_hooks(request)
    deadline = time.monotonic() + settings.sweep_time_limit
    # Held as doubles, the batches made as they are sent: a reader that stalls keeps 8 bytes a
    # kc, not a Python float and a list slot (10,000 kc: 80 kB instead of ~0.3 MB of small
    # objects, which the allocator cannot hand back while anything else lives beside them).
    values = array("d", kcs)
    del kcs
    size = settings.sync_chunk_size
    batches = (values[i : i + size].tolist() for i in range(0, len(values), size))
    stream = ordered_chunks(
        chunks,
        batches,
        options,
        client_of(request),
        gone,
        window=chunks.slots + 1,
    )
    # The first chunk is solved before the response starts: its errors are still a status.
    first = await _next(stream, deadline, settings.sweep_time_limit)
    return StreamingResponse(
        _body(count, first, stream, deadline, settings.sweep_time_limit),
        media_type="application/json",
    )


async def _next(stream: AsyncIterator[Chunk], deadline: float, limit: float) -> Chunk | None:
    left = deadline - time.monotonic()
    try:
        if left <= 0:
            raise TimeoutError
        async with asyncio.timeout(left):
            return await anext(stream)
    except StopAsyncIteration:
        return None
    except TimeoutError:
        await stream.aclose()  # type: ignore[attr-defined]
        raise ApiError(504, "time-limit", f"The sweep did not finish within {limit:g} s.") from None


async def _body(
    count: int,
    first: Chunk | None,
    stream: AsyncIterator[Chunk],
    deadline: float,
    limit: float,
) -> AsyncIterator[bytes]:
    summary = {"optimal": 0, "infeasible": 0, "error": 0}
    sep = b""
    chunk = first
    try:
        yield b'{"count":%d,"results":[' % count
        while chunk is not None:
            counts, items, _ = chunk
            for k, v in counts.items():
                summary[k] = summary.get(k, 0) + v
            yield sep + b",".join(items)
            sep = b","
            # past the limit mid-stream the status is sent: the connection is cut (ApiError)
            chunk = await _next(stream, deadline, limit)
        yield b'],"summary":' + json.dumps(summary, separators=(",", ":")).encode() + b"}"
    finally:
        await stream.aclose()  # type: ignore[attr-defined]
