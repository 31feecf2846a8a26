"""What every route shares: the pool and settings, strict JSON bodies, error responses.

Solve routes use ``LeanRoute``: FastAPI reads their signature for the OpenAPI schema, but a
request is served by a short path of its own: the route's dependencies run first (the API key,
``auth.api_key``: before any byte of the body is read), then the Content-Type is checked
(415), the body is parsed as strict JSON (a duplicate key, an integer too long for any field
or nesting deeper than ``json_max_depth`` is a 422 naming it), validated by the route's
generated request model, and handed to the endpoint with the ``Request``. FastAPI's body
handling and response serialisation are skipped: they cost more than the rest of the
server's share of a tune.
"""

from __future__ import annotations

import inspect
import json
import typing
from collections.abc import Awaitable, Callable
from typing import Annotated, Any

import numpy as np
import pydantic
from fastapi import APIRouter, Depends, Request, Response
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from starlette.requests import ClientDisconnect
from starlette.types import Receive, Scope, Send

from ..auth import client_of
from ..errors import ApiError, engine_errors, field_errors, invalid_input, problem_response
from ..schemas import Problem
from ..settings import Settings
from ..workers import ClientGoneError, SolverPool

__all__ = [
    "V1_ERRORS",
    "FastLane",
    "JsonBytes",
    "LeanRoute",
    "PoolDep",
    "SettingsDep",
    "TooDeepError",
    "client_of",
    "errors",
    "gone_hooks",
    "lean_routes",
    "parse_json",
]


async def _pool(request: Request) -> SolverPool:
    pool: SolverPool = request.app.state.pool
    return pool


async def _settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


PoolDep = Annotated[SolverPool, Depends(_pool)]
SettingsDep = Annotated[Settings, Depends(_settings)]


def gone_hooks(request: Request) -> list[Callable[[], None]] | None:
    """The list where work registers its cancel for this client's disconnect (the server's
    protocol, ``app.server``, runs them); None when the server does not provide one."""
    hooks: list[Callable[[], None]] | None = request.scope.get("extensions", {}).get(
        "bilatune.gone"
    )
    return hooks


async def solve(request: Request, job: str, payload: Any, batch: Any = None) -> Any:
    """``job`` on the solver pool under the service's time limit, cancelled if the client
    leaves: its answer (the encoded response body). ``batch``: the pool's batch key (jobs
    of one key waiting at once go to a worker together), None to go alone."""
    state = request.app.state
    return await state.pool.run(
        job, payload, timeout=state.settings.time_limit, gone=gone_hooks(request), batch=batch
    )


def json_route(
    register: Callable[..., Any],
    path: str,
    operation_id: str,
    model: type[Any],
    summary: str,
    responses: dict[int | str, dict[str, Any]],
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """A route (``register``: ``router.get``, ``router.post``, ...) that answers ``model`` as
    JSON (the schema's media type, also for a streamed body), with ``responses``."""
    decorator: Callable[[Callable[..., Any]], Callable[..., Any]] = register(
        path,
        operation_id=operation_id,
        summary=summary,
        response_model=model,
        response_class=JsonBytes,
        responses=responses,
    )
    return decorator


def solve_route(
    router: APIRouter, path: str, model: type[Any], summary: str
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``router.post`` of a solver route: operation id its path's name, the v1 errors."""
    return json_route(router.post, path, path.lstrip("/"), model, summary, V1_ERRORS)


# -- strict JSON ------------------------------------------------------------------------------
#: Integers longer than this (digits) fit no field of the contract (counts are small, the
#: largest bound is 1e13): they are rejected by the field, not converted.
MAX_INT_DIGITS = 25


class HugeInt(str):
    """An integer literal too long to convert (it reaches the field, which rejects it)."""


class DuplicateKeyError(ValueError):
    """A JSON object repeats a key; ``path`` is the dotted path of the key."""

    def __init__(self, path: str) -> None:
        super().__init__(path)
        self.path = path


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    d = dict(pairs)
    if len(d) != len(pairs):
        raise DuplicateKeyError("")
    return d


def _int(text: str) -> int | HugeInt:
    if len(text) > MAX_INT_DIGITS:
        return HugeInt(text)
    return int(text)


def _duplicate_path(text: str | bytes) -> str:
    """The dotted path of the first duplicate key (parsed again, as lists of pairs)."""
    tree = json.loads(text, object_pairs_hook=lambda p: p, parse_int=_int)

    def walk(node: Any, path: str) -> str | None:
        if (
            isinstance(node, list)
            and node
            and all(isinstance(p, tuple) and len(p) == 2 for p in node)
        ):
            seen: set[str] = set()
            for k, v in node:
                sub = f"{path}.{k}" if path else k
                if k in seen:
                    return sub
                seen.add(k)
                found = walk(v, sub)
                if found:
                    return found
        elif isinstance(node, list):
            for i, v in enumerate(node):
                found = walk(v, f"{path}[{i}]")
                if found:
                    return found
        return None

    return walk(tree, "") or "body"


class TooDeepError(ValueError):
    """A JSON text nests arrays and objects deeper than ``limit`` levels."""

    def __init__(self, limit: int) -> None:
        super().__init__(f"nested deeper than {limit} levels")
        self.limit = limit


#: Byte value -> its change of the nesting depth ([ and { open, ] and } close).
_STEP = np.zeros(256, dtype=np.int8)
_STEP[[ord("["), ord("{")]] = 1
_STEP[[ord("]"), ord("}")]] = -1


def json_depth(body: bytes, limit: int) -> int:
    """A bound on the nesting of arrays and objects in a JSON text, found without parsing it:
    over ``limit`` exactly when the nesting is (a text with at most ``limit`` brackets in all
    is answered by their count). Linear in the text's length, no recursion, no regular
    expression to backtrack: brackets inside strings do not count (a quote is a string's
    when an even run of backslashes precedes it)."""
    opened = body.count(b"[") + body.count(b"{")
    if opened <= limit:
        return opened
    a = np.frombuffer(body, dtype=np.uint8)
    steps = _STEP[a]
    if b'"' in body:
        quote = a == 34
        if b"\\" in body:  # a quote is escaped by an odd run of backslashes before it
            at = np.arange(a.size, dtype=np.int32)
            last = np.maximum.accumulate(np.where(a == 92, -1, at))  # last non-backslash
            run = np.zeros(a.size, dtype=np.int32)
            run[1:] = at[:-1] - last[:-1]
            quote &= run % 2 == 0
        inside = np.cumsum(quote, dtype=np.int32) % 2 == 1
        steps[inside] = 0
    return int(np.cumsum(steps, dtype=np.int32).max(initial=0))


#: The strict parser (``json.loads`` with these hooks builds this decoder on every call).
_STRICT = json.JSONDecoder(object_pairs_hook=_pairs, parse_int=_int)


def parse_json(body: bytes, max_depth: int = 32) -> Any:
    """Strict JSON: a duplicate key is an error (``DuplicateKeyError``), nesting deeper than
    ``max_depth`` levels too (``TooDeepError``, found before the parser recurses), NaN and
    infinities are left to the models (they reject them), long integers stay text
    (``HugeInt``)."""
    if json_depth(body, max_depth) > max_depth:
        raise TooDeepError(max_depth)
    try:
        # what json.loads does with bytes: their encoding found (UTF-8, -16 or -32), then parsed
        return _STRICT.decode(body.decode(json.detect_encoding(body), "surrogatepass"))
    except DuplicateKeyError:
        raise DuplicateKeyError(_duplicate_path(body)) from None
    except RecursionError:  # not reached within the limit; a 422 all the same
        raise TooDeepError(max_depth) from None


def _json_error(
    reason: str, field: str = "body", kind: str = "json_invalid"
) -> list[dict[str, Any]]:
    return [{"field": field, "location": "body", "reason": reason, "type": kind}]


def _validation_errors(e: pydantic.ValidationError) -> list[dict[str, Any]]:
    raw = e.errors(include_url=False)
    for err in raw:
        if isinstance(err.get("input"), HugeInt):
            err["msg"] = f"Integer too large ({len(err['input'])} digits)"
            err["type"] = "int_too_large"
    return field_errors(raw)


def _is_json(content_type: str) -> bool:
    media = content_type.split(";", 1)[0].strip().lower()
    return media == "application/json" or (
        media.startswith("application/") and media.endswith("+json")
    )


Endpoint = Callable[[Any, Request], Awaitable[Response]]
Guard = Callable[[Request], Awaitable[Any]]


def _guard(dependency: Any) -> Guard:
    """A dependency of a ``LeanRoute``: a callable of the ``Request`` alone (the security
    dependency ``auth.api_key``); any other kind is refused when the route is built, never
    skipped."""
    if dependency is None:
        raise TypeError("a LeanRoute dependency needs its callable")
    params = list(inspect.signature(dependency).parameters.values())
    if len(params) != 1 or params[0].annotation not in (Request, "Request"):
        raise TypeError(
            f"LeanRoute runs dependencies that take the Request alone, not {dependency!r}"
        )
    call = dependency.__call__ if not inspect.isfunction(dependency) else dependency
    if not inspect.iscoroutinefunction(call):
        raise TypeError(f"LeanRoute runs async dependencies, not {dependency!r}")
    guard: Guard = dependency
    return guard


class LeanRoute(APIRoute):
    """A POST route whose body model is read from the endpoint's ``body`` parameter and
    whose endpoint is called as ``endpoint(body, request)`` (see the module's docstring).

    The route is served by ``serve``: FastAPI's request/response wrapping is not used, so
    the errors it raises are rendered here (``ApiError``, the engine's ``ValueError``);
    anything else reaches the app's last-resort handler (a 500 problem).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        hints = typing.get_type_hints(self.endpoint, include_extras=True)
        model = hints["body"]
        while typing.get_origin(model) is Annotated:
            model = typing.get_args(model)[0]
        self._validate = model.model_validate
        self._guards = [_guard(d.dependency) for d in self.dependencies]

    async def handle(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["method"] not in (self.methods or ()):
            await super().handle(scope, receive, send)  # 405
            return
        await self.serve(scope, receive, send)

    async def serve(self, scope: Scope, receive: Receive, send: Send) -> None:
        request = Request(scope, receive, send)
        try:
            for guard in self._guards:  # before the body: a 401 whatever the body is
                await guard(request)
            response = await self._respond(request)
        except ApiError as e:
            response = problem_response(
                e.status,
                e.slug,
                e.detail,
                instance=scope["path"],
                headers=e.headers,
                errors=e.errors,
                extra=e.extra,
            )
        except ValueError as e:  # the engine's verdict on options checked in this process
            field = getattr(e, "field", None)
            reason = getattr(e, "reason", None) or str(e)
            response = invalid_input(engine_errors(field, reason), instance=scope["path"])
        await response(scope, receive, send)

    async def _respond(self, request: Request) -> Response:
        scope = request.scope
        path = scope["path"]
        ctype = None
        for name, value in scope["headers"]:  # one pass, no Headers object
            if name == b"content-type":
                ctype = value.decode("latin-1")
                break
        if ctype is not None and not _is_json(ctype):
            raise ApiError(
                415,
                "unsupported-media-type",
                f"The body must be JSON (Content-Type: application/json), not {ctype!r}.",
                headers={"Accept-Post": "application/json"},
            )
        try:
            raw = await _body(request)
        except ClientDisconnect:
            return Response(status_code=499)
        try:
            data = parse_json(raw, request.app.state.settings.json_max_depth)
        except DuplicateKeyError as e:
            reason = "Duplicate key (each key once per object)"
            return invalid_input(_json_error(reason, e.path, "json_duplicate_key"), instance=path)
        except TooDeepError as e:
            reason = f"Arrays and objects nested deeper than {e.limit} levels (json_max_depth)"
            return invalid_input(_json_error(reason, kind="json_too_deep"), instance=path)
        except ValueError as e:  # JSONDecodeError, UnicodeDecodeError
            reason = getattr(e, "msg", None) or "not JSON in UTF-8"
            pos = getattr(e, "pos", None)
            where = f" (at character {pos})" if pos is not None else ""
            return invalid_input(_json_error(f"Malformed JSON: {reason}{where}"), instance=path)
        try:
            body = self._validate(data)
        except pydantic.ValidationError as e:
            return invalid_input(_validation_errors(e), instance=path)
        try:
            response: Response = await self.endpoint(body, request)
            return response
        except ClientGoneError:
            return Response(status_code=499)


async def _body(request: Request) -> bytes:
    """The request's body (Starlette's ``Request.body`` without its stream; the lean
    routes read it once)."""
    receive = request.receive
    chunks: list[bytes] = []
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            raise ClientDisconnect
        chunks.append(message.get("body", b""))
        if not message.get("more_body", False):
            break
    return chunks[0] if len(chunks) == 1 else b"".join(chunks)


class FastLane:
    """The service's lean path: a POST to the exact path of a ``LeanRoute`` in ``routes``
    (full path -> route) goes straight to the route, past FastAPI's exception and exit-stack
    layers and its router's matching (it sets what the router sets for the layers outside:
    ``route``, ``endpoint``, ``path_params``). Placed innermost of the app's middleware, so
    every layer the app adds (request id, access log, metrics, body limit, CORS) still runs;
    any other request goes the ordinary way."""

    # Not factored: ASGI middleware constructors, alike in shape only.
    def __init__(self, app: Any, routes: dict[str, LeanRoute]) -> None:
        self.app = app
        self.routes = dict(routes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] == "POST" and not scope.get("root_path"):
            route = self.routes.get(scope["path"])
            if route is not None:
                scope["route"] = route
                scope["endpoint"] = route.endpoint
                scope["path_params"] = {}
                await route.serve(scope, receive, send)
                return
        await self.app(scope, receive, send)


def lean_routes(prefix: str, *routers: APIRouter) -> dict[str, LeanRoute]:
    """The POST ``LeanRoute``s of ``routers`` without path parameters, by full path (the
    routers included under ``prefix``): the ``FastLane``'s table."""
    return {
        prefix + route.path: route
        for router in routers
        for route in router.routes
        if isinstance(route, LeanRoute)
        and "POST" in (route.methods or ())
        and "{" not in route.path
    }


_DESCRIPTIONS = {
    401: "Missing or wrong API key (only when the service has one).",
    404: "No such job (never created, or removed after its retention time).",
    406: "None of the media types in Accept can be produced.",
    408: "The request's headers or body did not arrive in time.",
    413: "Request body over the limit (1 MiB by default).",
    415: "The body is not JSON (Content-Type must be application/json).",
    422: "Invalid input: unknown or duplicate field, wrong type, out of range, malformed JSON, "
    "or a combination the solver rejects; `errors` names each field.",
    501: "This build lacks the part that serves the route (plots).",
    500: "Internal error (a fault, never a traceback); the service keeps serving.",
    503: "Busy (queue full: Retry-After is the expected wait), starting, shutting down, too "
    "many connections, or a worker was lost; on the jobs routes also: the job store is locked "
    "by another process or unavailable. Retry after Retry-After seconds.",
    504: "The solve passed the time limit.",
    507: "The job store is at its size cap (BILATUNE_MAX_STORE_MB): delete finished jobs.",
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
V1_ERRORS = errors(401, 408, 413, 415, 422, 500, 503, 504)


class JsonBytes(JSONResponse):
    """A JSON body already encoded (in a worker): sent as it is."""

    def render(self, content: Any) -> bytes:
        if isinstance(content, bytes):
            return content
        return super().render(content)
