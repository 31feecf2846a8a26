"""Serving with uvicorn, with the limits uvicorn lacks: header, body and write timeouts, a
bounded write buffer, a connection limit answered with problem+json, and disconnects that
cancel the work of the request.

uvicorn's httptools protocol parses a request, calls the app when the headers are complete,
and feeds the body to the app's ``receive`` as it arrives; a response's ``send`` waits
(``FlowControl.drain``) while the transport's buffer is over its high-water mark. It has no
timeout on any of these. ``Protocol`` adds them where they happen:

- headers: a timer from the connection's first byte (or from the start of the next request
  on a kept-alive connection) to the end of the headers; past it, 408 problem+json and close;
- body: a timer from the end of the headers to the end of the body; past it, 408
  problem+json if no response has started (the app sees a disconnect), else close;
- writes: ``pause_writing`` (the buffer is full: the client does not read) starts a timer
  that ``resume_writing`` stops; past it the connection is aborted, and the app's pending
  ``send`` returns as for a disconnect. The buffer's high-water mark is ``write_buffer``,
  and so is the socket's kernel send buffer (``SO_SNDBUF``);
- connections beyond ``max_connections``: the request is answered 503 problem+json with
  Retry-After, and the connection closed;
- a lost connection runs the callbacks registered in ``scope["extensions"]["bilatune.gone"]``
  (``routes.common.gone_hooks``): the solver pool drops the request's work.

``serve(settings)`` runs it, with ``Server``: on SIGTERM the jobs stop at once (marked
interrupted, resumed at the next start), requests in flight get ``shutdown_grace`` seconds.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import json
import logging
import socket
from collections.abc import Callable
from typing import Any

import uvicorn
from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from .errors import problem_body
from .settings import Settings

__all__ = ["Protocol", "Server", "log_config", "protocol_for", "serve"]

logger = logging.getLogger("bilatune.server")


def _raw(status: int, slug: str, detail: str, extra_headers: bytes = b"") -> bytes:
    """A complete problem+json response that closes the connection, as bytes."""
    from http import HTTPStatus

    body = json.dumps(problem_body(status, slug, detail), separators=(",", ":")).encode()
    return (
        b"HTTP/1.1 %d %s\r\ncontent-type: application/problem+json\r\n"
        b"content-length: %d\r\nconnection: close\r\n%s\r\n"
        % (status, HTTPStatus(status).phrase.encode(), len(body), extra_headers)
    ) + body


class _Corked:
    """A transport whose writes of one loop iteration leave in one ``send``: uvicorn writes a
    response's head and body apart, which would cost the client two wake-ups."""

    __slots__ = ("_buf", "_loop", "_t")

    def __init__(self, transport: Any, loop: Any) -> None:
        self._t = transport
        self._loop = loop
        self._buf: list[bytes] = []

    def write(self, data: bytes) -> None:
        if not self._buf:
            self._loop.call_soon(self._flush)
        self._buf.append(data)

    def _flush(self) -> None:
        if self._buf:
            data = b"".join(self._buf)
            self._buf.clear()
            if not self._t.is_closing():
                self._t.write(data)

    def close(self) -> None:
        self._flush()
        self._t.close()

    def abort(self) -> None:
        self._buf.clear()
        self._t.abort()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._t, name)


class Protocol(HttpToolsProtocol):
    """uvicorn's httptools protocol with timeouts, a write bound and a connection limit
    (see the module's docstring). ``settings`` is set by ``protocol_for``."""

    settings: Settings

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._timer: Any = None
        self._write_timer: Any = None
        self._over_limit = False

    # -- connection ---------------------------------------------------------------------------
    def connection_made(self, transport: Any) -> None:
        super().connection_made(transport)
        cfg = self.settings
        transport.set_write_buffer_limits(high=cfg.write_buffer)
        # The kernel's send buffer grows to megabytes on a fast link: an unread response
        # would make the server produce that much per connection before it waits.
        sock = transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, cfg.write_buffer)
        corked: Any = _Corked(transport, self.loop)
        self.transport = corked
        self._over_limit = len(self.connections) > cfg.max_connections
        self._arm(cfg.header_timeout, self._headers_late)

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        if self._write_timer is not None:
            self._write_timer.cancel()
            self._write_timer = None
        cycle = self.cycle
        super().connection_lost(exc)
        if cycle is not None and not cycle.response_complete:
            extensions: Any = cycle.scope.get("extensions") or {}
            hooks: list[Callable[[], None]] = extensions.get("bilatune.gone", [])
            for hook in list(hooks):
                hook()

    def _arm(self, delay: float, callback: Callable[[], None]) -> None:
        self._disarm()
        self._timer = self.loop.call_later(delay, callback)

    def _disarm(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    # -- parser callbacks -----------------------------------------------------------------------
    def on_message_begin(self) -> None:
        super().on_message_begin()
        extensions: Any = {"bilatune.gone": []}
        self.scope["extensions"] = extensions
        if self._timer is None:  # a kept-alive connection's next request
            self._arm(self.settings.header_timeout, self._headers_late)

    def on_headers_complete(self) -> None:
        self._disarm()
        has_body = False
        for name, value in self.headers:
            if name == b"content-length":
                has_body = value.strip() not in (b"", b"0")
            elif name == b"transfer-encoding":
                has_body = True
        if self._over_limit:
            app, self.app = self.app, _too_many(self.settings.retry_after)
            try:
                super().on_headers_complete()
            finally:
                self.app = app
        else:
            super().on_headers_complete()
        if has_body:
            self._arm(self.settings.body_timeout, self._body_late)

    def on_message_complete(self) -> None:
        self._disarm()
        super().on_message_complete()

    # -- timeouts -------------------------------------------------------------------------------
    def _headers_late(self) -> None:
        self._timer = None
        if self.transport.is_closing():
            return
        cfg = self.settings
        self.transport.write(
            _raw(
                408, "request-timeout", f"The request's headers took over {cfg.header_timeout:g} s."
            )
        )
        self.transport.close()

    def _body_late(self) -> None:
        self._timer = None
        if self.transport.is_closing():
            return
        cycle = self.cycle
        if cycle is not None and not cycle.response_started:
            cfg = self.settings
            self.transport.write(
                _raw(
                    408, "request-timeout", f"The request's body took over {cfg.body_timeout:g} s."
                )
            )
            cycle.response_started = cycle.response_complete = True
            cycle.disconnected = True  # the app's receive() and send() see a disconnect
            cycle.message_event.set()
        self.transport.close()

    def pause_writing(self) -> None:
        super().pause_writing()
        if self._write_timer is None:
            self._write_timer = self.loop.call_later(self.settings.write_timeout, self._write_late)

    def resume_writing(self) -> None:
        super().resume_writing()
        if self._write_timer is not None:
            self._write_timer.cancel()
            self._write_timer = None

    def _write_late(self) -> None:
        self._write_timer = None
        logger.info(
            "cut a connection whose client read nothing for %g s", self.settings.write_timeout
        )
        self.transport.abort()


def _too_many(retry_after: int) -> Any:
    body = _raw(
        503,
        "too-many-connections",
        "The service has too many open connections; retry shortly.",
        b"retry-after: %d\r\n" % retry_after,
    )
    head, _, payload = body.partition(b"\r\n\r\n")
    headers = [tuple(h.split(b": ", 1)) for h in head.split(b"\r\n")[1:]]

    async def app(scope: Any, receive: Any, send: Any) -> None:
        await send({"type": "http.response.start", "status": 503, "headers": headers})
        await send({"type": "http.response.body", "body": payload})

    return app


def protocol_for(settings: Settings) -> type[Protocol]:
    """``Protocol`` bound to these settings (uvicorn instantiates it per connection)."""
    return type("BoundProtocol", (Protocol,), {"settings": settings})


def _malloc_trim() -> Callable[[], Any] | None:
    """glibc's ``malloc_trim(0)``, or None where there is none."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        trim: Callable[[], Any] = lambda: libc.malloc_trim(0)  # noqa: E731
        return trim
    except (OSError, AttributeError):
        return None


class Server(uvicorn.Server):
    """uvicorn's server; at shutdown, stops the jobs first, then drains the requests.

    When many connections have closed since it last looked (slow readers cut, a burst
    over), it hands the memory they used back to the system (``malloc_trim``): the
    allocator keeps freed pages otherwise, and the process would stay at its peak.
    """

    #: Connections closed since the last trim that make the next one worthwhile (count).
    TRIM_AFTER = 16
    #: How often it looks (s).
    TRIM_PERIOD = 2.0

    async def startup(self, sockets: Any = None) -> None:
        await super().startup(sockets)
        trim = _malloc_trim()
        if trim is not None:
            self._trim_task = asyncio.get_running_loop().create_task(self._trim(trim))

    async def _trim(self, trim: Callable[[], Any]) -> None:
        peak = 0
        while True:
            await asyncio.sleep(self.TRIM_PERIOD)
            now = len(self.server_state.connections)
            peak = max(peak, now)
            if peak - now >= self.TRIM_AFTER:
                gc.collect()
                trim()
                peak = now

    async def shutdown(self, sockets: Any = None) -> None:
        app = self.config.app
        jobs = getattr(getattr(app, "state", None), "jobs", None)
        if jobs is not None:
            await jobs.stop()
        await super().shutdown(sockets)


def log_config(level: str) -> dict[str, Any]:
    """Logging: lines for people on stderr, and the access log as raw JSON lines."""
    lvl = level.upper()
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {
            "plain": {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"},
            "raw": {"format": "%(message)s"},
        },
        "handlers": {
            "plain": {
                "class": "logging.StreamHandler",
                "formatter": "plain",
                "stream": "ext://sys.stderr",
            },
            "raw": {  # the access log: a line per request, written in batches
                "()": "bilatune.app.logs.BatchingStreamHandler",
                "formatter": "raw",
            },
        },
        "loggers": {
            "uvicorn": {"handlers": ["plain"], "level": lvl, "propagate": False},
            "uvicorn.access": {"handlers": [], "level": "WARNING", "propagate": False},
            "bilatune": {"handlers": ["plain"], "level": lvl, "propagate": False},
            "bilatune.access": {"handlers": ["raw"], "level": "INFO", "propagate": False},
        },
    }


def serve(settings: Settings) -> None:
    """Serve the app with these settings until SIGINT or SIGTERM."""
    from .main import create_app

    app = create_app(settings)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        http=protocol_for(settings),
        loop="auto",
        log_level=settings.log_level,
        log_config=log_config(settings.log_level),
        access_log=False,
        proxy_headers=False,  # loopback by default: no proxy's headers to trust
        timeout_keep_alive=int(max(1, settings.keep_alive)),
        timeout_graceful_shutdown=int(settings.shutdown_grace),
    )
    Server(config).run()
