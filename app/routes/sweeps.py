"""Sweeps as jobs: POST /v1/sweeps (202 + Location), GET its status and its results,
POST .../cancel to cancel it (the record stays), DELETE to remove it (cancelled first).

Jobs live in the store of ``BILATUNE_DATA_DIR`` and survive a restart of the service;
finished ones are kept for ``BILATUNE_JOB_RETENTION`` seconds. Results stream in input order
as NDJSON (one /v1/tune result per line) or CSV (solver.io's columns), by ``Accept``.
A job is its creator's (``auth.Principal.owner``): anyone else gets the 404 of no job.
Every store access is off the event loop; a store locked by another process, or one that
could not be opened, makes these routes answer 503 (``jobs.store_problem``), and only these.
"""

from __future__ import annotations

import json
import re
from collections.abc import AsyncIterator
from typing import Any, Literal

from fastapi import APIRouter, Request, Response
from fastapi.responses import StreamingResponse
from fastapi.routing import APIRoute
from starlette.exceptions import HTTPException
from starlette.types import Receive, Scope, Send

from ..auth import AUTH, principal
from ..errors import ApiError
from ..jobs import JobManager
from ..schemas import Job, SweepRequest
from ..store import JobRow, JobStore
from .common import JsonBytes, LeanRoute, errors, json_route
from .plots import negotiate


class _JobRoute(APIRoute):
    """A job route whose 405 names every method of its path (GET and DELETE share one)."""

    allow = "GET"

    async def handle(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["method"] not in (self.methods or ()):
            raise HTTPException(405, headers={"Allow": self.allow})
        await super().handle(scope, receive, send)


router = APIRouter(prefix="/sweeps", tags=["jobs"], route_class=LeanRoute, dependencies=AUTH)
reads = APIRouter(prefix="/sweeps", tags=["jobs"], route_class=_JobRoute, dependencies=AUTH)

#: Media types of the results, the first the default.
RESULT_MEDIA = {"application/x-ndjson": "ndjson", "text/csv": "csv"}
#: Items of a job's results read from the store at a time (count; ~1 kB each in JSON).
RESULT_PAGE = 64


def _jobs(request: Request) -> JobManager:
    jobs: JobManager = request.app.state.jobs
    return jobs


#: What a job id looks like (``secrets.token_urlsafe``): only such an id is named in a 404.
_JOB_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def _not_found(job_id: str) -> ApiError:
    named = f"job {job_id!r}" if _JOB_ID.match(job_id) else "such job"
    reason = "never created, removed, expired, or not yours"
    return ApiError(404, "not-found", f"No {named} ({reason}).")


async def _row(request: Request, job_id: str) -> JobRow:
    """The job, if it is the requester's (or the requester is an admin); else a 404, the
    same whether the job is someone else's or does not exist, so ids leak nothing."""
    row = await _jobs(request).get(job_id) if _JOB_ID.match(job_id) else None
    if row is None or not principal(request).owns(row.owner or row.client):
        raise _not_found(job_id)
    return row


#: The errors of a route of one job.
_JOB_ERRORS = errors(401, 404, 500, 503)


def _json(body: Any, status: int = 200, headers: dict[str, str] | None = None) -> JsonBytes:
    return JsonBytes(body, status_code=status, headers=headers)


@router.post(
    "",
    operation_id="createSweepJob",
    summary="Start a sweep as a job (up to 10,000 kc); its status is at Location",
    status_code=202,
    response_model=Job,
    response_class=JsonBytes,
    responses={
        202: {
            "description": "Accepted: the job is queued.",
            "headers": {
                "Location": {
                    "description": "The job's status URL.",
                    "schema": {"type": "string"},
                }
            },
        },
        **errors(401, 408, 413, 415, 422, 500, 503, 507),
    },
)
async def create(body: SweepRequest, request: Request) -> JsonBytes:
    """The same request as POST /v1/sweep. The job runs in chunks beside the other work
    (never more than the sweep share of the workers, round-robin among clients); its items
    are those of the synchronous sweep. 503 when too many jobs are active or the store is
    locked or unavailable; 507 when the store would pass its size cap (MAX_STORE_MB)."""
    jobs = _jobs(request)
    who = principal(request).owner
    row = await jobs.submit(body.options(), who, owner=who)
    location = f"/v1/sweeps/{row.id}"
    return _json(jobs.describe(row), 202, {"Location": location})


@json_route(
    reads.get, "/{job_id}", "getSweepJob", Job, "A sweep job's status and progress", _JOB_ERRORS
)
async def status(job_id: str, request: Request) -> JsonBytes:
    """queued, running, done, cancelled, failed or interrupted; done/total, elapsed and the
    estimate of the time left (s)."""
    return _json(_jobs(request).describe(await _row(request, job_id)))


@reads.get(
    "/{job_id}/results",
    operation_id="getSweepJobResults",
    summary="The job's finished results, streamed in input order (NDJSON or CSV)",
    response_class=StreamingResponse,
    responses={
        200: {
            "description": "One line per finished item, in input order: as /v1/tune's "
            "result (NDJSON) or solver.io's flattened columns (CSV, with a header).",
            "content": {
                "application/x-ndjson": {"schema": {"type": "string"}},
                "text/csv": {"schema": {"type": "string"}},
            },
        },
        **errors(401, 404, 406, 500, 503),
    },
)
async def results(job_id: str, request: Request) -> StreamingResponse:
    """What is done so far (all of it once the job is done); a job still running gives
    its finished items and can be read again later. Read from the store a page at a time as
    the client reads: an unread download holds one page and the server's write buffer."""
    row = await _row(request, job_id)
    fmt = negotiate(request.headers.get("accept"), RESULT_MEDIA)
    media = next(m for m, f in RESULT_MEDIA.items() if f == fmt)
    return StreamingResponse(
        stream_results(_jobs(request).store, row, fmt),
        media_type=media,
        headers={"X-Job-Status": row.status},
    )


async def stream_results(
    store: JobStore, row: JobRow, fmt: str, page: int = RESULT_PAGE
) -> AsyncIterator[bytes]:
    """A job's stored items as NDJSON or CSV (a header first), ``page`` items a piece, each
    read off the event loop when the one before has been taken."""
    column: Literal["json", "csv"] = "csv" if fmt == "csv" else "json"
    if fmt == "csv":
        yield (",".join(json.loads(row.columns)) + "\r\n").encode()
    after = -1
    while True:
        after, items = await store.page(row.id, column, after, page)
        if not items:
            return
        if fmt == "csv":
            yield "".join(items).encode()
        else:
            yield b"\n".join(items) + b"\n"


@json_route(
    reads.post,
    "/{job_id}/cancel",
    "cancelSweepJob",
    Job,
    "Cancel a queued or running job; its record and finished results are kept",
    _JOB_ERRORS,
)
async def cancel(job_id: str, request: Request) -> JsonBytes:
    """A queued or running job is cancelled at once (its chunks stop on the workers): status
    cancelled, its finished results stay readable until it is removed or expires. A job
    that has already stopped is left as it is (its status says how it ended)."""
    jobs = _jobs(request)
    await _row(request, job_id)
    row = await jobs.cancel(job_id)
    if row is None:  # removed meanwhile
        raise _not_found(job_id)
    return _json(jobs.describe(row))


@reads.delete(
    "/{job_id}",
    operation_id="deleteSweepJob",
    summary="Remove a job and its results (cancelling it first if it runs)",
    status_code=204,
    response_class=Response,
    responses={
        204: {"description": "The job and its results were removed: GET now answers 404."},
        **errors(401, 404, 500, 503),
    },
)
async def delete(job_id: str, request: Request) -> Response:
    """A queued or running job is cancelled first (its chunks stop on the workers); then
    the job and its results are removed, and their space in the store handed back."""
    await _row(request, job_id)
    if not await _jobs(request).remove(job_id):
        raise _not_found(job_id)
    return Response(status_code=204)


def _allow() -> None:
    methods: dict[str, set[str]] = {}
    for r in reads.routes:
        if isinstance(r, APIRoute):
            methods.setdefault(r.path, set()).update(r.methods or ())
    for r in reads.routes:
        if isinstance(r, _JobRoute):
            r.allow = ", ".join(sorted(methods[r.path]))


_allow()
