"""Serving with uvicorn, with the limits uvicorn lacks: header, body and write timeouts, a
bounded write buffer, a connection limit answered with problem+json, and disconnects that
cancel the work of the request.

uvicorn calls the app once a request's headers are complete, feeds it the body as it
arrives, and its ``send`` waits while the transport's buffer is over its high-water mark; it
has no timeout on any of these (its ``timeout_keep_alive`` covers only the idle time between
requests). They are added without touching uvicorn's internals, in two public places:

- ``Guard``, an asyncio protocol in front of the one uvicorn chose
  (``uvicorn.Config.http_protocol_class``, after ``Config.load()``): it passes every call
  through and owns the connection: its count (beyond ``max_connections``: 503 problem+json
  with Retry-After, closed), the header timer (from the connection's start, or the first
  byte of the next request on a kept-alive connection, or the end of the request ahead of
  one pipelined behind it, to the app's call: past it, 408 problem+json, closed; bytes
  after a response that begin no request are closed without a 408), the write buffer's
  high-water mark (``write_buffer``) and the
  write timer (a client that leaves the buffer full for ``write_timeout`` is aborted); the
  socket's kernel send buffer (``SO_SNDBUF``) is ``write_buffer`` too.
- ``Linked``, the outermost ASGI layer: it tells the connection's ``Guard`` (found by the
  client's address) that a request has begun and ended, gives the request the list of
  disconnect callbacks (``scope["extensions"]["bilatune.gone"]``, see
  ``routes.common.gone_hooks``: run when the connection is lost mid-request), and times the
  body (past ``body_timeout``: 408 problem+json if no response has started, the app then
  reads a disconnect; else the connection is aborted). A body that was all in when the
  app was called has nothing left to time: uvicorn's httptools protocol, extended by
  ``told`` (the one place that relies on more than uvicorn's public API: the protocol's
  per-request ``scope`` and httptools' ``on_message_begin``, ``on_headers_complete`` and
  ``on_message_complete`` callbacks, checked on the pinned version), says so in the scope
  (``scope["extensions"]["bilatune.body_in"]``), and the request then runs without the
  timer; it also tells the ``Guard`` where each request begins and its headers end.

``serve(settings)`` runs it, with ``Server``: on SIGTERM the jobs stop at once (marked
interrupted, resumed at the next start), requests in flight get ``shutdown_grace`` seconds.
uvicorn is pinned to one version (pyproject.toml): ``Server`` overrides its ``startup`` and
``shutdown``, and tests/api/test_api_server.py checks each limit on the real server.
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
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .errors import problem_body
from .settings import Settings

__all__ = ["Connections", "Guard", "Linked", "Server", "log_config", "serve", "told"]

logger = logging.getLogger("bilatune.server")
#: The scope's extension present when the request's body was complete as it was parsed.
BODY_IN = "bilatune.body_in"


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
    response's head and body apart, which would cost the client two wake-ups. ``flush``
    sends what is held at once (a response is complete: its bytes need not wait for the
    access log and the layers' unwinding)."""

    __slots__ = ("_buf", "_loop", "_t")

    def __init__(self, transport: Any, loop: Any) -> None:
        self._t = transport
        self._loop = loop
        self._buf: list[bytes] = []

    def write(self, data: bytes) -> None:
        if not self._buf:
            self._loop.call_soon(self.flush)
        self._buf.append(data)

    def flush(self) -> None:
        """Send the writes held so far (one ``send``)."""
        if self._buf:
            data = b"".join(self._buf)
            self._buf.clear()
            if not self._t.is_closing():
                self._t.write(data)

    def close(self) -> None:
        self.flush()
        self._t.close()

    def abort(self) -> None:
        self._buf.clear()
        self._t.abort()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._t, name)


def _peer(address: Any) -> tuple[str, int] | None:
    """A connection's key: the client's host and port (as in the ASGI scope's ``client``)."""
    if isinstance(address, list | tuple) and len(address) >= 2:
        return str(address[0]), int(address[1])
    return None


class Connections:
    """The open connections of one server, by the client's address, and their settings."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.open: dict[tuple[str, int] | None, Guard] = {}
        self.count = 0  # open connections, those answered 503 included
        self.active = 0  # requests whose app is running


class Guard(asyncio.Protocol):
    """One connection: uvicorn's protocol behind it (``inner``), the limits around it (see
    the module's docstring). ``guarded`` binds it to a server's ``Connections``."""

    inner_class: Callable[..., asyncio.Protocol]
    connections: Connections

    def __init__(self, **kwargs: Any) -> None:
        inner: Any = self.inner_class(**kwargs)
        self.inner = inner
        # ``told``'s protocol tells where a message begins and its headers end; another
        # (h11's) is timed from any byte of a kept-alive connection.
        self.told = hasattr(inner, "bilatune_guard")
        if self.told:
            inner.bilatune_guard = self
        self.heading = False  # a message has begun whose headers are not complete
        self.served = False  # a request's app was called
        self.reads = 0  # data_received calls
        self.armed_at = 0  # the read whose bytes started the header timer (0: not a read)
        self.loop = asyncio.get_running_loop()
        self.transport: Any = None
        self.key: tuple[str, int] | None = None
        self.over_limit = False
        self.active = False  # a request's app is running
        self.gone: list[Callable[[], None]] | None = None
        self.corked: _Corked | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._write_timer: asyncio.TimerHandle | None = None

    # -- asyncio.Protocol -------------------------------------------------------------------
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        conns = self.connections
        cfg = conns.settings
        self.transport = transport
        conns.count += 1
        self.over_limit = conns.count > cfg.max_connections
        self._arm(cfg.header_timeout, self._headers_late)
        if self.over_limit:
            return  # answered at its first bytes, never given to uvicorn
        self.key = _peer(transport.get_extra_info("peername"))
        conns.open[self.key] = self
        transport.set_write_buffer_limits(high=cfg.write_buffer)  # type: ignore[attr-defined]
        # The kernel's send buffer grows to megabytes on a fast link: an unread response
        # would make the server produce that much per connection before it waits.
        sock = transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, cfg.write_buffer)
        self.corked = _Corked(transport, self.loop)
        self.inner.connection_made(self.corked)

    def data_received(self, data: bytes) -> None:
        if self.over_limit:
            if not self.transport.is_closing():
                retry = self.connections.settings.retry_after
                detail = "The service has too many open connections; retry shortly."
                header = b"retry-after: %d\r\n" % retry
                self.transport.write(_raw(503, "too-many-connections", detail, header))
                self.transport.close()
            return
        self.reads += 1
        if self._timer is None and not self.active:  # a kept-alive connection's next request
            self._arm(self.connections.settings.header_timeout, self._headers_late)
            self.armed_at = self.reads
        self.inner.data_received(data)

    def eof_received(self) -> bool | None:
        if self.over_limit:
            return None
        result: bool | None = self.inner.eof_received()
        return result

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        if self._write_timer is not None:
            self._write_timer.cancel()
            self._write_timer = None
        conns = self.connections
        conns.count -= 1
        if self.over_limit:
            return
        if conns.open.get(self.key) is self:
            del conns.open[self.key]
        self.inner.connection_lost(exc)
        gone, self.gone = self.gone, None
        if self.active and gone:
            for hook in list(gone):
                hook()

    def pause_writing(self) -> None:
        if not self.over_limit:
            self.inner.pause_writing()
        if self._write_timer is None:
            delay = self.connections.settings.write_timeout
            self._write_timer = self.loop.call_later(delay, self._write_late)

    def resume_writing(self) -> None:
        if not self.over_limit:
            self.inner.resume_writing()
        if self._write_timer is not None:
            self._write_timer.cancel()
            self._write_timer = None

    # -- a request (told by ``Linked``) --------------------------------------------------------
    def begin(self, gone: list[Callable[[], None]]) -> None:
        """The app was called: the headers came in time."""
        self._disarm()
        self.active = True
        self.served = True
        self.connections.active += 1
        self.gone = gone

    def end(self) -> None:
        """The app returned: the next request's headers are timed from its first byte (an
        idle kept-alive connection is uvicorn's to close, after ``timeout_keep_alive``), or
        from now if its first bytes came already (pipelined behind the one that ended)."""
        self.active = False
        self.connections.active -= 1
        self.gone = None
        if self.heading and self._timer is None:
            self._arm(self.connections.settings.header_timeout, self._headers_late)

    def message_begun(self) -> None:
        """A request's first byte was parsed (``told``): its headers are timed from here (or
        from the ``end`` of the request whose app is running). A timer that bytes beginning
        no request started (a CRLF, a late body after a response) starts again: at most once
        a request, as ``heading`` holds until its headers are complete."""
        # the timer came with an earlier read, whose bytes began no request
        idle = self.served and not self.heading and self.armed_at != self.reads
        self.heading = True
        if not self.active and (self._timer is None or idle):
            self._arm(self.connections.settings.header_timeout, self._headers_late)
            self.armed_at = 0

    def headers_done(self) -> None:
        """A request's headers are complete (``told``); its app is called next."""
        self.heading = False

    def abort(self) -> None:
        if self.transport is not None:
            self.transport.abort()

    def flush(self) -> None:
        """A response is complete: alone in the server, its bytes leave now (they wait for
        nothing but the layers' unwinding); with other requests in flight they leave with
        the loop iteration's other writes (fewer wake-ups of the clients)."""
        if self.corked is not None and self.connections.active <= 1:
            self.corked.flush()

    # -- timers -------------------------------------------------------------------------------
    def _arm(self, delay: float, callback: Callable[[], None]) -> None:
        self._disarm()
        self._timer = self.loop.call_later(delay, callback)

    def _disarm(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _headers_late(self) -> None:
        self._timer = None
        if self.active or self.transport.is_closing():
            return
        if self.told and self.served and not self.heading:
            # Bytes after a response that begin no request (the late body of a request
            # answered without reading it): idle, closed as keep-alive would, without a 408.
            self.transport.close()
            return
        delay = self.connections.settings.header_timeout
        detail = f"The request's headers took over {delay:g} s."
        self.transport.write(_raw(408, "request-timeout", detail))
        self.transport.close()

    def _write_late(self) -> None:
        self._write_timer = None
        delay = self.connections.settings.write_timeout
        logger.info("cut a connection whose client read nothing for %g s", delay)
        self.transport.abort()


def told(inner: Callable[..., asyncio.Protocol]) -> Callable[..., asyncio.Protocol]:
    """uvicorn's httptools protocol ``inner`` (the class ``Config.load()`` picked), telling
    the app that a request's body is complete: at the end of each message (httptools'
    ``on_message_complete`` callback) the request's scope, the protocol's ``scope``, gets
    ``scope["extensions"][BODY_IN]``. uvicorn starts the app's task once the headers are
    parsed and the task runs at the loop's next turn; a body that came in the same read has
    been parsed by then, so ``Linked`` sees the mark when it is called and has no body to
    wait for. Its ``on_message_begin`` and ``on_headers_complete`` tell the connection's
    ``Guard`` (``bilatune_guard``) where a request begins and its headers end. A protocol
    without these callbacks (h11's) is returned as it is: its requests' bodies are timed,
    and its headers from any byte."""
    complete = getattr(inner, "on_message_complete", None)
    begin = getattr(inner, "on_message_begin", None)
    heads = getattr(inner, "on_headers_complete", None)
    if not isinstance(inner, type) or complete is None or begin is None or heads is None:
        return inner

    def on_message_complete(self: Any) -> None:
        complete(self)
        self.scope.setdefault("extensions", {})[BODY_IN] = {}

    # A message's first byte and the end of its headers, told to the connection's ``Guard``
    # (which times the headers between them, not bytes that begin no request).
    def on_message_begin(self: Any) -> None:
        begin(self)
        if self.bilatune_guard is not None:
            self.bilatune_guard.message_begun()

    def on_headers_complete(self: Any) -> None:
        if self.bilatune_guard is not None:
            self.bilatune_guard.headers_done()
        heads(self)

    doc = f"{inner.__name__}, marking a request whose body is complete (``told``)."
    attrs = {
        "on_message_complete": on_message_complete,
        "on_message_begin": on_message_begin,
        "on_headers_complete": on_headers_complete,
        "bilatune_guard": None,
        "__doc__": doc,
    }
    return type("BodyTold", (inner,), attrs)


def guarded(inner: Callable[..., asyncio.Protocol], connections: Connections) -> type[Guard]:
    """``Guard`` in front of uvicorn's protocol ``inner``, for one server's connections."""
    attrs = {"inner_class": staticmethod(inner), "connections": connections}
    return type("BoundGuard", (Guard,), attrs)


class Linked:
    """The outermost ASGI layer of ``bilatune serve``: links each request to its connection's
    ``Guard``, and times the request's body (see the module's docstring)."""

    # Not factored: ASGI middleware constructors, alike in shape only.
    def __init__(self, app: ASGIApp, connections: Connections) -> None:
        self.app = app
        self.connections = connections

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        conn = self.connections.open.get(_peer(scope.get("client")))
        gone: list[Callable[[], None]] = []
        scope["extensions"] = {**(scope.get("extensions") or {}), "bilatune.gone": gone}
        if conn is None:  # not one of ours (a test's transport): no limits to add
            await self.app(scope, receive, send)
            return
        conn.begin(gone)
        try:
            if _no_body(scope):  # nothing to time
                await self.app(scope, receive, send)
            elif BODY_IN in scope["extensions"]:  # all in already: nothing left to time
                await self.app(scope, receive, _flushing(conn, send))
            else:
                await self._timed(conn, scope, receive, send)
        finally:
            conn.end()

    async def _timed(self, conn: Guard, scope: Scope, receive: Receive, send: Send) -> None:
        cfg = self.connections.settings
        loop = asyncio.get_running_loop()
        deadline = loop.time() + cfg.body_timeout
        state = {"body": False, "started": False, "cut": False}

        async def timed_receive() -> Message:
            if state["cut"]:
                return {"type": "http.disconnect"}
            if state["body"]:  # the body is in: no limit on waiting for a disconnect
                return await receive()
            try:
                async with asyncio.timeout_at(deadline):
                    message = await receive()
            except TimeoutError:
                state["cut"] = True
                if state["started"]:
                    conn.abort()
                else:
                    detail = f"The request's body took over {cfg.body_timeout:g} s."
                    await _send_problem(send, 408, "request-timeout", detail)
                return {"type": "http.disconnect"}
            if message["type"] != "http.request" or not message.get("more_body", False):
                state["body"] = True
            return message

        async def tracked_send(message: Message) -> None:
            if state["cut"]:
                return  # answered already (408): the app's own response goes nowhere
            if message["type"] == "http.response.start":
                state["started"] = True
                await send(message)
                return
            await send(message)
            if message["type"] == "http.response.body" and not message.get("more_body", False):
                conn.flush()

        await self.app(scope, timed_receive, tracked_send)


def _flushing(conn: Guard, send: Send) -> Send:
    """``send`` that flushes the connection (``Guard.flush``) after a response's last body."""

    async def flushing_send(message: Message) -> None:
        await send(message)
        if message["type"] == "http.response.body" and not message.get("more_body", False):
            conn.flush()

    return flushing_send


def _no_body(scope: Scope) -> bool:
    """Whether a request has no body to wait for (neither a length nor chunks)."""
    for name, value in scope["headers"]:
        if name == b"content-length":
            return value.strip() in (b"", b"0")
        if name == b"transfer-encoding":
            return False
    return True


async def _send_problem(send: Send, status: int, slug: str, detail: str) -> None:
    body = json.dumps(problem_body(status, slug, detail), separators=(",", ":")).encode()
    headers = [
        (b"content-type", b"application/problem+json"),
        (b"content-length", str(len(body)).encode()),
        (b"connection", b"close"),
    ]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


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
    allocator keeps freed pages otherwise, and the process would stay at its peak. Once
    started, it freezes what start-up built (``gc.freeze``: the app, its models, the pool):
    the collector's older-generation passes then scan only what requests made.

    Parameters
    ----------
    config : uvicorn.Config
        The server's configuration.
    app : ASGI app, optional
        The service (its ``state.jobs`` is stopped first at shutdown).
    connections : Connections, optional
        The open connections (a fall of their count from its peak decides a trim).
    """

    #: Connections closed since the last trim that make the next one worthwhile (count).
    TRIM_AFTER = 16
    #: How often it looks (s).
    TRIM_PERIOD = 2.0

    def __init__(
        self, config: uvicorn.Config, app: Any = None, connections: Connections | None = None
    ) -> None:
        super().__init__(config)
        self.service = app
        self.connections = connections
        self._trim_task: asyncio.Task[None] | None = None

    async def startup(self, sockets: Any = None) -> None:
        await super().startup(sockets)
        gc.freeze()  # start-up's objects live as long as the process (the workers do the same)
        trim = _malloc_trim()
        if trim is not None and self.connections is not None:
            self._trim_task = asyncio.get_running_loop().create_task(
                self._trim(trim, self.connections)
            )

    async def _trim(self, trim: Callable[[], Any], connections: Connections) -> None:
        peak = 0
        while True:
            await asyncio.sleep(self.TRIM_PERIOD)
            now = connections.count
            peak = max(peak, now)
            if peak - now >= self.TRIM_AFTER:
                gc.collect()
                trim()
                peak = now

    async def shutdown(self, sockets: Any = None) -> None:
        jobs = getattr(getattr(self.service, "state", None), "jobs", None)
        if jobs is not None:
            await jobs.stop()
        if self._trim_task is not None:
            self._trim_task.cancel()
        await super().shutdown(sockets)


def log_config(level: str) -> dict[str, Any]:
    """Logging: lines for people on stderr, and the access log as raw JSON lines."""
    lvl = level.upper()
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {
            "plain": {"format": "%(asctime)s %(levelname)s %(name)s: %(message)s"},
        },
        "handlers": {
            "plain": {
                "class": "logging.StreamHandler",
                "formatter": "plain",
                "stream": "ext://sys.stderr",
            },
            # the access log: a line per request (its message, no formatter), in batches
            "raw": {"()": "bilatune.app.logs.BatchingStreamHandler"},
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
    connections = Connections(settings)
    # The access log makes a record per request: in this process (the service's own) a
    # record skips what no format of ``log_config`` shows: its caller's frame, thread and
    # process (the logging HOWTO's "Optimization").
    logging._srcfile = None
    logging.logThreads = False
    logging.logProcesses = False
    logging.logMultiprocessing = False
    config = uvicorn.Config(
        Linked(app, connections),
        host=settings.host,
        port=settings.port,
        http="httptools",
        loop="auto",
        log_level=settings.log_level,
        log_config=log_config(settings.log_level),
        access_log=False,
        proxy_headers=False,  # loopback by default: no proxy's headers to trust
        timeout_keep_alive=int(max(1, settings.keep_alive)),
        timeout_graceful_shutdown=int(settings.shutdown_grace),
    )
    config.load()
    # the protocol uvicorn chose, behind the connection's guard
    config.http_protocol_class = guarded(told(config.http_protocol_class), connections)
    Server(config, app, connections).run()
