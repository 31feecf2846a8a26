"""The real server, ``python -m bilatune serve`` on loopback: header, body and write
timeouts, the connection limit, client disconnects, and SIGTERM.

Each wait is on a condition (a response, a metric, a closed socket), never on a guessed time;
the timeouts under test are set short so that the conditions come quickly.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import sqlite3
import subprocess
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.live import LiveServer

from .conftest import wait_for

ROOT = Path(__file__).resolve().parents[2]
HEADER_TIMEOUT = 1.5
BODY_TIMEOUT = 0.5
WRITE_TIMEOUT = 1.0
MAX_CONNECTIONS = 40


def _workers(pid: int) -> list[int]:
    """The solver workers: the children of the server's fork server."""
    import psutil

    return [g.pid for c in psutil.Process(pid).children() for g in c.children()]


class Server(LiveServer):
    """A live server with one worker (by default), killed at the end."""

    def __init__(self, **env: str) -> None:
        data = Path(tempfile.mkdtemp(prefix="bilatune-server-"))
        super().__init__(workers=1, data=data, **env)

    def connect(self) -> socket.socket:
        return socket.create_connection(("127.0.0.1", self.port), timeout=30)

    def metric(self, name: str, **labels: str) -> float:
        from prometheus_client.parser import text_string_to_metric_families

        text = httpx.get(f"{self.base}/metrics", timeout=10).text
        for family in text_string_to_metric_families(text):
            for s in family.samples:
                if s.name == name and all(s.labels.get(k) == v for k, v in labels.items()):
                    return float(s.value)
        return 0.0

    def stop(self, sig: int = signal.SIGKILL, grace: float = 30.0) -> None:
        super().stop(sig, grace)


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    s = Server(
        BILATUNE_HEADER_TIMEOUT=str(HEADER_TIMEOUT),
        BILATUNE_BODY_TIMEOUT=str(BODY_TIMEOUT),
        BILATUNE_WRITE_TIMEOUT=str(WRITE_TIMEOUT),
        BILATUNE_WRITE_BUFFER="16384",
        BILATUNE_MAX_CONNECTIONS=str(MAX_CONNECTIONS),
        BILATUNE_SYNC_SWEEP_MAX="10000",
    )
    try:
        yield s
    finally:
        s.stop()


def test_the_pinned_uvicorn_has_what_the_server_relies_on() -> None:
    """What app/server.py uses of uvicorn, on the pinned version: the protocol it picks is an
    asyncio protocol readable after ``Config.load()`` (the httptools one, which ``told``
    extends; h11's it leaves alone), built with keyword arguments only, and
    ``Server.startup``/``shutdown`` take the sockets."""
    import asyncio
    import inspect

    import uvicorn

    from bilatune.app.server import Server, told

    async def app(scope: Any, receive: Any, send: Any) -> None:
        pass

    config = uvicorn.Config(app, http="httptools", log_config=None)
    config.load()
    cls = config.http_protocol_class
    assert issubclass(cls, asyncio.Protocol)
    # ``told`` extends it: httptools' message callbacks, a scope per request
    for name in ("on_message_begin", "on_headers_complete", "on_message_complete"):
        assert callable(getattr(cls, name, None)), name
    assert cls is not told(cls) and issubclass(told(cls), cls)  # type: ignore[arg-type]
    h11 = uvicorn.Config(app, http="h11", log_config=None)
    h11.load()
    assert told(h11.http_protocol_class) is h11.http_protocol_class  # timed as before
    params = inspect.signature(config.http_protocol_class).parameters
    assert {"config", "server_state"} <= set(params)
    for name in ("startup", "shutdown"):
        base = inspect.signature(getattr(uvicorn.Server, name)).parameters
        assert list(base) == ["self", "sockets"], name
        assert getattr(Server, name) is not getattr(uvicorn.Server, name)


def _response(sock: socket.socket) -> tuple[int, dict[str, str], bytes]:
    """Read one response (Content-Length bodies), up to the end of the connection."""
    data = b""
    while b"\r\n\r\n" not in data:
        got = sock.recv(65536)
        if not got:
            break
        data += got
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1]) if lines and lines[0] else 0
    headers = dict(line.split(": ", 1) for line in lines[1:] if ": " in line)
    headers = {k.lower(): v for k, v in headers.items()}
    n = int(headers.get("content-length", "0"))
    while len(body) < n:
        got = sock.recv(65536)
        if not got:
            break
        body += got
    return status, headers, body


def test_a_truncated_body_gets_a_408(server: Server) -> None:
    with server.connect() as sock:
        sock.sendall(
            b"POST /v1/tune HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: 100\r\n\r\n" + b'{"kc": 2.4,'
        )
        status, headers, body = _response(sock)
    assert status == 408
    assert headers["content-type"] == "application/problem+json"
    assert json.loads(body)["type"] == "urn:bilatune:request-timeout"


def test_slow_headers_get_a_408_and_do_not_hold_the_others(server: Server) -> None:
    slow = [server.connect() for _ in range(MAX_CONNECTIONS // 2)]
    try:
        for s in slow:
            s.sendall(b"POST /v1/tune HTTP/1.1\r\nHost: x\r\n")  # and never the rest
        r = httpx.post(f"{server.base}/v1/tune", json={"kc": 2.4}, timeout=30)
        assert r.status_code == 200  # served beside them
        status, _, body = _response(slow[0])
        assert status == 408 and json.loads(body)["status"] == 408
        for s in slow[1:]:  # each is answered and closed
            assert _response(s)[0] == 408
            assert s.recv(1) == b""
    finally:
        for s in slow:
            s.close()


def test_a_kept_alive_connection_times_its_next_headers_not_its_idleness(server: Server):
    request = b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n"
    with server.connect() as sock:  # the next request's headers stall: 408
        sock.sendall(request)
        assert _response(sock)[0] == 200
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
        status, _, body = _response(sock)
        assert status == 408 and json.loads(body)["type"] == "urn:bilatune:request-timeout"
    with server.connect() as sock:  # idle after its response: closed by keep-alive, silently
        sock.sendall(request)
        assert _response(sock)[0] == 200
        assert sock.recv(65536) == b""


def test_a_partial_request_pipelined_behind_a_complete_one_has_its_headers_timed(
    server: Server,
) -> None:
    # Both in one read: the first request's app call disarmed the header timer, and no later
    # byte came to arm it for the second, whose headers never end: it waited for keep-alive
    # and was closed without an answer.
    with server.connect() as sock:
        sock.sendall(
            b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\nGET /healthz HTTP/1.1\r\nHost: x\r\n"
        )
        assert _response(sock)[0] == 200
        status, _, body = _response(sock)
        assert status == 408 and json.loads(body)["type"] == "urn:bilatune:request-timeout"


def test_a_late_body_of_an_answered_request_is_no_request_to_time(server: Server) -> None:
    # /healthz answers without reading its declared body; the body's bytes, when they come,
    # begin no request: no 408 "headers took over" on the kept-alive connection, closed
    # without a word after the header timeout, as an idle one is after keep-alive.
    with server.connect() as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 10\r\n\r\n")
        assert _response(sock)[0] == 200
        sock.sendall(b"0123456789")
        assert sock.recv(65536) == b""


def test_connections_beyond_the_limit_get_a_503(server: Server) -> None:
    held = []
    try:
        for _ in range(MAX_CONNECTIONS):
            held.append(server.connect())
        # the server sees them all before it sees the next one
        wait_for(lambda: _open_connections(server) >= MAX_CONNECTIONS, 30, "the connections")
        with server.connect() as sock:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
            status, headers, body = _response(sock)
        assert status == 503 and headers["content-type"] == "application/problem+json"
        assert json.loads(body)["type"] == "urn:bilatune:too-many-connections"
        assert int(headers["retry-after"]) >= 1
    finally:
        for s in held:
            s.close()
    wait_for(
        lambda: httpx.get(f"{server.base}/healthz", timeout=5).status_code == 200,
        30,
        "service after the connections closed",
    )


def _open_connections(server: Server) -> int:
    out = subprocess.run(
        ["ss", "-Htn", "state", "established", f"sport = :{server.port}"],
        capture_output=True,
        text=True,
    )
    return len(out.stdout.splitlines())


def test_a_reader_that_stalls_is_cut_after_the_write_timeout(server: Server) -> None:
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connecting: the window
    sock.settimeout(30)
    sock.connect(("127.0.0.1", server.port))
    # the paper's scaling: one case for every kc, so the answer (~10 MB) comes fast
    body = json.dumps({"kc": {"min": 0.01, "max": 50, "num": 10000}}).encode()
    sock.sendall(
        b"POST /v1/sweep HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Content-Length: %d\r\n\r\n%s" % (len(body), body)
    )

    local = sock.getsockname()[1]

    def cut() -> bool:  # the server's end is no longer established (it aborted it)
        out = subprocess.run(
            [
                "ss",
                "-Htn",
                "state",
                "established",
                f"( sport = :{server.port} and dport = :{local} )",
            ],
            capture_output=True,
            text=True,
        )
        return not out.stdout.strip()

    try:
        wait_for(cut, 60, "the server cutting the stalled reader")
    finally:
        sock.close()
    # the sweep's chunks stopped with it
    wait_for(lambda: server.metric("bilatune_workers", state="busy_bulk") == 0, 30, "freed")
    assert httpx.post(f"{server.base}/v1/tune", json={"kc": 2.4}, timeout=30).status_code == 200


def test_a_client_that_disconnects_cancels_its_sweep(server: Server) -> None:
    body = json.dumps({"kc": {"min": 0.01, "max": 50, "num": 2000}, "scaling": {"af": 7e6}})
    sock = server.connect()
    sock.sendall(
        b"POST /v1/sweep HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Content-Length: %d\r\n\r\n%s" % (len(body), body.encode())
    )
    wait_for(lambda: server.metric("bilatune_workers", state="busy_bulk") == 1, 30, "the sweep")
    sock.close()  # gone before the first chunk is back
    wait_for(lambda: server.metric("bilatune_workers", state="busy_bulk") == 0, 30, "the stop")
    assert server.metric("bilatune_workers_restarted_total") == 0  # told to stop, not killed


def test_sigterm_finishes_the_request_in_flight_stops_the_job_then_exits() -> None:
    s = Server(BILATUNE_WORKERS="2", BILATUNE_HEARTBEAT_TIMEOUT="3600")  # the stops are holds
    try:
        workers = _workers(s.proc.pid)
        assert len(workers) == 2
        job = httpx.post(
            f"{s.base}/v1/sweeps",
            json={"kc": {"min": 0.01, "max": 50, "num": 10000}, "scaling": {"af": 6e6}},
            timeout=30,
        ).json()
        wait_for(
            lambda: httpx.get(f"{s.base}/v1/sweeps/{job['id']}").json()["progress"]["done"] > 0,
            60,
            "the job's progress",
        )
        out: dict[str, Any] = {}

        def tune() -> None:
            out["r"] = httpx.post(f"{s.base}/v1/tune", json={"kc": 2.4}, timeout=60)

        for pid in workers:  # the tune below is in flight when SIGTERM comes, and the chunk
            os.kill(pid, signal.SIGSTOP)
        t = threading.Thread(target=tune)
        t.start()
        wait_for(lambda: s.metric("bilatune_workers", state="busy_short") == 1, 30, "the tune")
        s.proc.send_signal(signal.SIGTERM)
        # the job stops at once: marked interrupted in the store
        db = s.data / "jobs.sqlite3"

        def interrupted() -> bool:
            with contextlib.closing(sqlite3.connect(db)) as con:
                row = con.execute("SELECT status FROM jobs WHERE id = ?", (job["id"],)).fetchone()
            return bool(row) and row[0] == "interrupted"

        wait_for(interrupted, 30, "the job's interruption")
        for pid in workers:
            os.kill(pid, signal.SIGCONT)
        t.join(60)
        assert out["r"].status_code == 200 and out["r"].json()["status"] == "optimal"
        # uvicorn re-raises the signal once it has shut down gracefully
        assert s.proc.wait(60) in (0, -signal.SIGTERM)
        with contextlib.closing(sqlite3.connect(db)) as con:
            done, stored = con.execute(
                "SELECT done, (SELECT COUNT(*) FROM items WHERE job = jobs.id) FROM jobs"
            ).fetchone()
        assert 0 < done == stored  # whole chunks only
        for pid in workers:  # the pool went down with it
            wait_for(lambda p=pid: _gone(p), 15, f"worker {pid}'s exit")
    finally:
        s.stop()


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1].split()[0] == "Z"
    except (FileNotFoundError, IndexError):
        return True


class _Transport:
    """The event loop's transport as the protocols see it, keeping what is written."""

    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes) -> None:
        self.data += data

    def is_closing(self) -> bool:
        return False

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        return {"peername": ("127.0.0.1", 5), "sockname": ("127.0.0.1", 80)}.get(name, default)

    def set_write_buffer_limits(self, high: int | None = None) -> None:
        pass

    def pause_reading(self) -> None:
        pass

    def resume_reading(self) -> None:
        pass

    def close(self) -> None:
        pass


@pytest.mark.parametrize("others", [0, 1])
def test_a_lone_finished_response_leaves_at_once_not_after_the_layers_unwind(
    others: int,
) -> None:
    """A response's writes are held for one loop iteration (its head and body leave in one
    send), but alone in the server its last body message sends them at once: the bytes do
    not wait for what the layers do after it (the access log, the metrics). With other
    requests in flight they leave with the iteration's other writes."""
    import asyncio

    from bilatune.app.server import Connections, Linked, guarded
    from bilatune.app.settings import Settings

    class Inner(asyncio.Protocol):  # uvicorn's protocol: it writes a head, then a body
        def __init__(self, **_: Any) -> None:
            self.transport: Any = None

        def connection_made(self, transport: Any) -> None:
            self.transport = transport

    seen: dict[str, bytes] = {}

    async def main() -> None:
        conns = Connections(Settings(data_dir=Path(tempfile.mkdtemp())))
        guard = guarded(Inner, conns)()
        t = _Transport()
        guard.connection_made(t)  # type: ignore[arg-type]
        conns.active += others  # requests of other connections in flight

        async def send(message: dict[str, Any]) -> None:
            head = message["type"] == "http.response.start"
            guard.inner.transport.write(b"head;" if head else message["body"])

        async def receive() -> dict[str, Any]:
            return {"type": "http.request", "body": b"{}", "more_body": False}

        async def app(scope: Any, receive: Any, send: Any) -> None:
            await receive()
            await send({"type": "http.response.start", "status": 200, "headers": []})
            seen["head"] = t.data
            await send({"type": "http.response.body", "body": b"body"})
            seen["done"] = t.data  # what the layers after this line run behind
            await asyncio.sleep(0)
            seen["next"] = t.data

        scope = {
            "type": "http",
            "method": "POST",
            "path": "/v1/tune",
            "client": ("127.0.0.1", 5),
            "headers": [(b"content-length", b"2")],
        }
        await Linked(app, conns)(scope, receive, send)
        guard.connection_lost(None)

    asyncio.run(main())
    done = b"" if others else b"head;body"
    assert seen == {"head": b"", "done": done, "next": b"head;body"}


def _guard_on(app: Any) -> Any:
    """uvicorn's httptools protocol extended by ``told`` behind a ``Guard``, serving the ASGI
    ``app`` (inside ``Linked``) in this process (call inside a running loop)."""
    import uvicorn
    from uvicorn.server import ServerState

    from bilatune.app.server import Connections, Linked, guarded, told
    from bilatune.app.settings import Settings

    conns = Connections(Settings(data_dir=Path(tempfile.mkdtemp())))
    config = uvicorn.Config(Linked(app, conns), http="httptools", log_config=None)
    config.load()
    return guarded(told(config.http_protocol_class), conns)(
        config=config, server_state=ServerState(), app_state={}
    )


@pytest.mark.parametrize("split", [False, True])
def test_a_body_parsed_with_its_headers_is_told_to_the_app_and_not_timed(split: bool) -> None:
    """uvicorn's httptools protocol extended by ``told``, behind the connection's
    guard: a request whose body came in the read of its headers reaches the app marked
    complete (``BODY_IN``), and ``Linked`` gives the app uvicorn's own ``receive`` (no body
    timer); a body still to come is not marked and its reads are timed. Either way the app
    reads the same body and the response leaves."""
    import asyncio

    from bilatune.app.server import BODY_IN

    head = b"POST /v1/tune HTTP/1.1\r\nHost: x\r\nContent-Length: 11\r\n\r\n"
    body = b'{"kc": 2.4}'
    seen: dict[str, Any] = {}

    async def main() -> None:
        done = asyncio.Event()

        async def app(scope: Any, receive: Any, send: Any) -> None:
            seen["told"] = BODY_IN in scope["extensions"]
            seen["own"] = getattr(receive, "__name__", "") == "receive"  # not Linked's
            seen["body"] = (await receive())["body"]
            headers = [(b"content-length", b"2")]
            await send({"type": "http.response.start", "status": 200, "headers": headers})
            await send({"type": "http.response.body", "body": b"ok"})
            done.set()

        guard = _guard_on(app)
        t = _Transport()
        guard.connection_made(t)  # type: ignore[arg-type]
        guard.data_received(head if split else head + body)
        if split:
            await asyncio.sleep(0)  # the app has started, and waits for its body
            guard.data_received(body)
        await asyncio.wait_for(done.wait(), 5)
        await asyncio.sleep(0)
        seen["wire"] = t.data
        guard.connection_lost(None)

    asyncio.run(main())
    assert seen["told"] is (not split)
    assert seen["own"] is (not split)
    assert seen["body"] == body
    assert seen["wire"].startswith(b"HTTP/1.1 200 OK\r\n")
    assert seen["wire"].endswith(b"\r\n\r\nok")


def test_a_request_after_bytes_that_began_none_is_timed_from_its_own_first_byte() -> None:
    """After a response, a CRLF (or a late body) begins no request but starts the header
    timer, as any byte does; a request that then begins restarts it, so that its headers
    are timed from its own first byte (a reviewer's live run: CRLF, the next GET 1.0 s
    later, its headers in 0.6 s: a 408 against a 1.5 s timeout)."""
    import asyncio

    timers: dict[str, Any] = {}

    async def main() -> None:
        done = asyncio.Event()

        async def app(scope: Any, receive: Any, send: Any) -> None:
            headers = [(b"content-length", b"2")]
            await send({"type": "http.response.start", "status": 200, "headers": headers})
            await send({"type": "http.response.body", "body": b"ok"})
            done.set()

        guard = _guard_on(app)
        guard.connection_made(_Transport())  # type: ignore[arg-type]
        guard.data_received(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        await asyncio.wait_for(done.wait(), 5)
        await asyncio.sleep(0)  # the app's end
        guard.data_received(b"\r\n")
        timers["crlf"] = guard._timer
        guard.data_received(b"GET /hea")
        timers["request"] = guard._timer
        guard.connection_lost(None)

    asyncio.run(main())
    assert timers["crlf"] is not None and timers["request"] is not None
    assert timers["request"] is not timers["crlf"]  # armed again at the request's first byte
    assert timers["request"].when() >= timers["crlf"].when()
