"""RFC 9457 problem details for every error: ``application/problem+json``, never a traceback.

Bodies carry ``type``, ``title``, ``status``, ``detail``, ``instance`` and, for invalid input,
``errors``: one ``{field, location, reason, type}`` per invalid field. The handlers cover
request validation (malformed JSON too), the engine's ``ValidationError`` (its ``field``
attribute is the field's path), HTTP errors, and, as a last resort, any exception (500
without details; the traceback goes to the server's log only).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

__all__ = [
    "PROBLEM_JSON",
    "ApiError",
    "engine_errors",
    "install",
    "invalid_input",
    "problem_response",
]

PROBLEM_JSON = "application/problem+json"
#: Longest request path echoed as a problem's ``instance`` (characters); longer, it is left out.
MAX_INSTANCE = 256
logger = logging.getLogger("bilatune.app")

#: Problem types: a URN per problem this service defines (RFC 9457 §3.1.1).
TYPES = {
    "invalid-input": "Invalid input",
    "unauthorized": "Missing or wrong API key",
    "body-too-large": "Request body too large",
    "not-acceptable": "No acceptable representation",
    "unsupported-media-type": "Unsupported media type",
    "request-timeout": "Request not received in time",
    "not-found": "No such resource",
    "too-many-connections": "Too many connections",
    "client-gone": "Client closed the request",
    "busy": "Service busy",
    "not-ready": "Service not ready",
    "time-limit": "Time limit exceeded",
    "worker-lost": "Solver worker lost",
    "store-busy": "Job store locked",
    "store-unavailable": "Job store unavailable",
    "store-full": "Job store full",
    "infeasible-plot": "Nothing to plot",
    "infeasible-tuning": "No gains to run",
    "not-implemented": "Not implemented",
    "internal": "Internal error",
}


def type_uri(slug: str) -> str:
    """The URN of problem type ``slug``."""
    return f"urn:bilatune:{slug}"


class ApiError(Exception):
    """An error with its problem details; raised anywhere, rendered by ``install``'s handler.

    Parameters
    ----------
    status : int
        HTTP status code.
    slug : str
        Problem type, a key of ``TYPES``.
    detail : str
        Explanation of this occurrence.
    headers : mapping, optional
        Extra response headers (Retry-After, WWW-Authenticate).
    extra : mapping, optional
        Extension members of the problem body.
    """

    def __init__(
        self,
        status: int,
        slug: str,
        detail: str,
        *,
        headers: Mapping[str, str] | None = None,
        errors: list[dict[str, Any]] | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__(detail)
        self.status = status
        self.slug = slug
        self.detail = detail
        self.headers = dict(headers or {})
        self.errors = errors
        self.extra = dict(extra or {})


def problem_body(
    status: int,
    slug: str | None,
    detail: str,
    *,
    instance: str | None = None,
    errors: list[dict[str, Any]] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Problem details as a dict; ``slug`` None means a plain HTTP error ("about:blank")."""
    if slug is None:
        from http import HTTPStatus

        try:
            title = HTTPStatus(status).phrase
        except ValueError:
            title = "Error"
        body: dict[str, Any] = {"type": "about:blank", "title": title}
    else:
        body = {"type": type_uri(slug), "title": TYPES[slug]}
    body.update(status=status, detail=detail)
    if instance is not None and len(instance) <= MAX_INSTANCE:  # a huge path is not echoed
        body["instance"] = instance
    if errors is not None:
        body["errors"] = errors
    if extra:
        body.update(extra)
    return body


def problem_response(
    status: int,
    slug: str | None,
    detail: str,
    *,
    instance: str | None = None,
    headers: Mapping[str, str] | None = None,
    errors: list[dict[str, Any]] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> JSONResponse:
    """A ``JSONResponse`` of problem details with the problem+json media type."""
    body = problem_body(status, slug, detail, instance=instance, errors=errors, extra=extra)
    return JSONResponse(
        body, status_code=status, headers=dict(headers or {}), media_type=PROBLEM_JSON
    )


# -- validation errors --------------------------------------------------------------------------
_FIELD_NAME = re.compile(r"^[a-z_][a-z0-9_]*$")
_LOCATIONS = {"body", "query", "path", "header", "cookie"}


def _dotted(loc: Sequence[Any]) -> str:
    """``('gains', 'kfp_max')`` → ``gains.kfp_max``; ``('kc', 3)`` → ``kc[3]``.

    Segments that are not field names (union tags such as ``kc-list``, validator names) are
    dropped: they are pydantic's, not the contract's.
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif isinstance(part, str) and _FIELD_NAME.match(part):
            out += f".{part}" if out else part
    return out


def field_errors(errors: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Pydantic/FastAPI errors → ``[{field, location, reason, type}]`` (no input echoed)."""
    out = []
    seen = set()
    for e in errors:
        loc = list(e.get("loc", ()))
        location = loc.pop(0) if loc and loc[0] in _LOCATIONS else "body"
        kind = str(e.get("type", "value_error"))
        reason = str(e.get("msg", "invalid"))
        if kind == "json_invalid":
            ctx = e.get("ctx") or {}
            err = ctx.get("error")
            reason = f"Malformed JSON: {err}" if err else "Malformed JSON"
            if loc and isinstance(loc[0], int):
                reason += f" (at character {loc[0]})"
            loc = []
        elif kind == "extra_forbidden":
            reason = "Unknown field (not in the v1 contract)"
        if reason.startswith("Value error, "):
            reason = reason[len("Value error, ") :]
        field = _dotted(loc)
        key = (field, location, reason)
        if key in seen:
            continue
        seen.add(key)
        out.append(
            {"field": field or location, "location": location, "reason": reason, "type": kind}
        )
    return out


#: Field errors listed in a 422 at most (count): a body of 20,000 unknown keys gets the first
#: ones and their count, not an answer larger than itself.
MAX_ERRORS = 50


def invalid_input(errors: list[dict[str, Any]], *, instance: str | None = None) -> JSONResponse:
    """A 422 naming each invalid field (the first ``MAX_ERRORS``; the detail counts all)."""
    fields = ", ".join(e["field"] for e in errors[:5])
    more = "" if len(errors) <= 5 else f" and {len(errors) - 5} more"
    detail = f"Invalid input: {fields}{more}." if fields else "Invalid input."
    return problem_response(
        422, "invalid-input", detail, instance=instance, errors=errors[:MAX_ERRORS]
    )


def engine_errors(field: str | None, reason: str) -> list[dict[str, Any]]:
    """The engine's ``ValidationError`` (its ``field`` and ``reason``) as field errors."""
    return [{"field": field or "body", "location": "body", "reason": reason, "type": "value_error"}]


# -- handlers -----------------------------------------------------------------------------------
async def _on_validation(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    return invalid_input(field_errors(exc.errors()), instance=request.url.path)


async def _on_api_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ApiError)
    return problem_response(
        exc.status,
        exc.slug,
        exc.detail,
        instance=request.url.path,
        headers=exc.headers,
        errors=exc.errors,
        extra=exc.extra,
    )


async def _on_http(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    if exc.status_code == 400:  # the framework could not read the body: bad input, a 422
        reason = "Malformed request body (not JSON in UTF-8)"
        errors = [{"field": "body", "location": "body", "reason": reason, "type": "json_invalid"}]
        return invalid_input(errors, instance=request.url.path)
    detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
    return problem_response(
        exc.status_code, None, detail, instance=request.url.path, headers=exc.headers
    )


async def _on_value_error(request: Request, exc: Exception) -> JSONResponse:
    field = getattr(exc, "field", None)
    reason = getattr(exc, "reason", None) or str(exc)
    return invalid_input(engine_errors(field, reason), instance=request.url.path)


async def _on_exception(request: Request, exc: Exception) -> JSONResponse:
    logger.error(
        "unhandled %s on %s %s",
        type(exc).__name__,
        request.method,
        request.url.path,
        exc_info=exc,
    )
    return problem_response(
        500,
        "internal",
        "The service failed on this request; it keeps serving.",
        instance=request.url.path,
    )


def install(app: FastAPI) -> None:
    """Register the problem+json handlers on ``app``."""
    app.add_exception_handler(RequestValidationError, _on_validation)
    app.add_exception_handler(ApiError, _on_api_error)
    app.add_exception_handler(StarletteHTTPException, _on_http)
    app.add_exception_handler(ValueError, _on_value_error)
    app.add_exception_handler(Exception, _on_exception)
