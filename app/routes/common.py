"""What every route shares: the pool and settings as dependencies, auth, error responses."""

from __future__ import annotations

import secrets
from typing import Annotated, Any

from fastapi import Depends, Request
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from ..errors import ApiError
from ..schemas import Problem
from ..settings import Settings
from ..workers import SolverPool

__all__ = [
    "V1_ERRORS",
    "JsonBytes",
    "PoolDep",
    "SettingsDep",
    "errors",
    "require_api_key",
]


async def _pool(request: Request) -> SolverPool:
    pool: SolverPool = request.app.state.pool
    return pool


async def _settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


PoolDep = Annotated[SolverPool, Depends(_pool)]
SettingsDep = Annotated[Settings, Depends(_settings)]

_bearer = HTTPBearer(
    auto_error=False,
    description="Required on /v1 routes when the service is started with BILATUNE_API_KEY.",
)


async def require_api_key(
    settings: SettingsDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """With an API key configured, ``Authorization: Bearer <key>`` or a 401 problem."""
    if settings.api_key is None:
        return
    expected = settings.api_key.get_secret_value().encode()
    given = b"" if credentials is None else credentials.credentials.encode()
    if credentials is None or not secrets.compare_digest(given, expected):
        raise ApiError(
            401,
            "unauthorized",
            "This service requires 'Authorization: Bearer <key>'.",
            headers={"WWW-Authenticate": 'Bearer realm="bilatune"'},
        )


_DESCRIPTIONS = {
    401: "Missing or wrong API key (only when the service has one).",
    406: "None of the media types in Accept can be produced.",
    413: "Request body over the limit (1 MiB by default).",
    422: "Invalid input: unknown field, wrong type, out of range, malformed JSON, or a "
    "combination the solver rejects; `errors` names each field.",
    501: "This build lacks the part that serves the route (plots).",
    500: "Internal error (a fault, never a traceback); the service keeps serving.",
    503: "Busy (queue full), starting, or a worker was lost; retry after Retry-After seconds.",
    504: "The solve passed the time limit.",
}
_RETRY_AFTER = {
    "Retry-After": {
        "description": "Seconds to wait before retrying (s).",
        "schema": {"type": "integer"},
    }
}


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for these error codes, each a problem+json ``Problem``."""
    out: dict[int | str, dict[str, Any]] = {}
    for code in codes:
        entry: dict[str, Any] = {"model": Problem, "description": _DESCRIPTIONS[code]}
        if code == 503:
            entry["headers"] = _RETRY_AFTER
        out[code] = entry
    return out


#: Errors any /v1 solve can answer.
V1_ERRORS = errors(401, 413, 422, 500, 503, 504)


class JsonBytes(JSONResponse):
    """A JSON body already encoded (in a worker): sent as it is."""

    def render(self, content: Any) -> bytes:
        if isinstance(content, bytes):
            return content
        return super().render(content)
