"""The service's ASGI middleware: request ids, access log and metrics; body limit.

- ``Observe`` (outermost): gives each request an id (``X-Request-ID``: the client's, if it
  is a short token, else a new one), echoes it on the response, writes one JSON line per
  request to the ``bilatune.access`` logger (straight to its handler when that is its one
  ``BatchingStreamHandler``, as ``bilatune serve`` configures it: ``logs.direct_handler``)
  and counts the request in ``metrics``.
- ``BodyLimit``: a body over the limit is a 413 before it is read.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import os
import re
import time
from typing import TYPE_CHECKING, Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from . import errors
from .logs import direct_handler

if TYPE_CHECKING:
    from .metrics import Metrics

__all__ = ["BodyLimit", "Observe"]

access_logger = logging.getLogger("bilatune.access")
#: The access log's lines: compact JSON (``json.dumps`` with these arguments builds this
#: encoder on every call).
_LINE = json.JSONEncoder(separators=(",", ":"))
_STR = json.encoder.encode_basestring_ascii  # the encoder's own strings (``ensure_ascii``)
#: The line's fields, in their order (the template below writes them in this order).
_FIELDS = ("ts", "id", "method", "path", "route", "status", "ms", "bytes", "client")
_TEMPLATE = (
    '{"ts":%r,"id":%s,"method":%s,"path":%s,"route":%s,"status":%d,"ms":%r,"bytes":%d,"client":%s}'
)
_TOKEN = re.compile(rb"^[A-Za-z0-9._:-]{1,64}$")


class Observe:
    """Request id, one JSON access-log line and the request metrics, per request."""

    def __init__(self, app: ASGIApp, metrics: Metrics | None, access_log: bool = True) -> None:
        self.app = app
        self.metrics = metrics
        self.access_log = access_log
        self._prefix = os.urandom(4).hex()
        self._count = itertools.count(1)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        rid: bytes | None = None
        for name, value in scope["headers"]:
            if name == b"x-request-id":
                rid = value if _TOKEN.match(value) else None
                break
        if rid is None:
            rid = f"{self._prefix}-{next(self._count)}".encode()
        out = {"status": 500, "bytes": 0}

        async def send_with_id(message: Message) -> None:
            if message["type"] == "http.response.start":
                out["status"] = message["status"]
                message["headers"] = [*message.get("headers", ()), (b"x-request-id", rid)]
            elif message["type"] == "http.response.body":
                out["bytes"] += len(message.get("body", b""))
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            seconds = time.perf_counter() - t0
            template = _template(scope)
            status = out["status"]
            if self.metrics is not None:
                self.metrics.observe(template, scope["method"], status, seconds)
            if self.access_log and access_logger.isEnabledFor(logging.INFO):
                client = scope.get("client")
                text = _access_line(
                    round(time.time(), 3),
                    rid.decode(),
                    scope["method"],
                    scope["path"],
                    template,
                    status,
                    round(seconds * 1e3, 3),
                    out["bytes"],
                    client[0] if client else None,
                )
                handler = direct_handler(access_logger)
                if handler is not None:  # bilatune serve's access log: no record to make
                    handler.write_line(text)
                else:
                    access_logger.info(text)


def _access_line(*values: Any) -> str:
    """The access log's line for ``values`` (``_FIELDS``, in order): the compact JSON of the
    object of those fields, written by one template where every value is of the usual type
    (the same text as ``_LINE.encode``, which writes any other)."""
    ts, rid, method, path, route, status, ms, size, client = values
    if (
        type(ts) is float
        and type(ms) is float
        and math.isfinite(ts)
        and math.isfinite(ms)
        and type(status) is int
        and type(size) is int
        and type(rid) is str
        and type(method) is str
        and type(path) is str
        and type(route) is str
        and (client is None or type(client) is str)
    ):
        who = "null" if client is None else _STR(client)
        strings = _STR(rid), _STR(method), _STR(path), _STR(route)
        return _TEMPLATE % (ts, *strings, status, ms, size, who)
    return _LINE.encode(dict(zip(_FIELDS, values, strict=True)))


def _template(scope: Scope) -> str:
    """The matched route's path template (path parameters as {name}), for bounded labels."""
    if "endpoint" not in scope:
        return "unmatched"
    path: str = scope["path"]
    for name, value in (scope.get("path_params") or {}).items():
        path = path.replace(f"/{value}", "/{" + name + "}", 1)
    return path


class BodyLimit:
    """Answer 413 (problem+json) to a request body over ``limit`` bytes.

    A declared Content-Length is checked up front, before any of the body is read. A body
    without one (chunked) is counted as the app reads it: past the limit the request is
    answered 413 and the app reads a disconnect (its own answer goes nowhere); nothing is
    read before the app asks, so the route's security check still comes first.

    Paths under a prefix of ``streamed`` (the records of /v1/identify) have a limit of their
    own and are passed on unbuffered: their routes read them as streams and count.
    """

    def __init__(self, app: ASGIApp, limit: int, streamed: dict[str, int] | None = None) -> None:
        self.app = app
        self.limit = limit
        self.streamed = dict(streamed or {})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for prefix, limit in self.streamed.items():
            if scope["path"].startswith(prefix):
                await self._streamed(limit, scope, receive, send)
                return
        length = None
        for name, value in scope["headers"]:
            if name == b"content-length":
                length = value
                break
        if length is not None:
            if length.isdigit() and int(length) > self.limit:
                await self._reject(scope, receive, send)
                return
            await self.app(scope, receive, send)
            return
        if scope.get("method") in ("GET", "HEAD", "OPTIONS", "DELETE"):
            await self.app(scope, receive, send)
            return
        state = {"size": 0, "started": False, "cut": False}

        async def counted() -> Message:
            if state["cut"]:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                state["size"] += len(message.get("body", b""))
                if state["size"] > self.limit:
                    state["cut"] = True
                    if not state["started"]:
                        await self._reject(scope, receive, send)
                    return {"type": "http.disconnect"}
            return message

        async def guarded(message: Message) -> None:
            if state["cut"]:
                return  # answered 413 already
            if message["type"] == "http.response.start":
                state["started"] = True
            await send(message)

        await self.app(scope, counted, guarded)

    async def _streamed(self, limit: int, scope: Scope, receive: Receive, send: Send) -> None:
        for name, value in scope["headers"]:
            if name == b"content-length" and value.isdigit() and int(value) > limit:
                await self._reject(scope, receive, send, limit)
                return
        await self.app(scope, receive, send)

    async def _reject(
        self, scope: Scope, receive: Receive, send: Send, limit: int | None = None
    ) -> None:
        response = errors.problem_response(
            413,
            "body-too-large",
            f"The request body is over the limit of {limit or self.limit} bytes.",
            instance=scope.get("path"),
            headers={"Connection": "close"},
        )
        await response(scope, receive, send)
