"""The job store on the real server (``python -m bilatune serve``): unread downloads of a
large job's results cost the server a bounded amount of memory, and a store locked by
another process leaves the tunes alone and gives ``POST /v1/sweeps`` a 503.

Each wait is on a condition (a response, a readable socket), never on a guessed time.
"""

from __future__ import annotations

import select
import socket
import time

import httpx
import psutil

from ._locks import locked
from .conftest import wait_for
from .test_api_server import Server

#: A 10,000-kc job of new cases (af fixed): ~10 MB of NDJSON results.
BIG = {"kc": {"min": 0.01, "max": 50, "num": 10000}, "scaling": {"af": 6e6}}
UNREAD = 100
MB = 1024 * 1024


def _done(s: Server, job_id: str) -> dict:  # type: ignore[type-arg]
    def done() -> dict | None:  # type: ignore[type-arg]
        body = httpx.get(f"{s.base}/v1/sweeps/{job_id}", timeout=30).json()
        return body if body["status"] == "done" else None

    out: dict = wait_for(done, 240, f"job {job_id}")  # type: ignore[type-arg]
    return out


def test_unread_downloads_of_a_large_result_cost_a_bounded_memory() -> None:
    """100 clients ask for a 10,000-kc job's results and read nothing: each costs the
    server the write buffer plus a page, not the whole result (it was ~9.5 MB each)."""
    s = Server(BILATUNE_WRITE_TIMEOUT="120")
    socks: list[socket.socket] = []
    try:
        job = httpx.post(f"{s.base}/v1/sweeps", json=BIG, timeout=30).json()
        _done(s, job["id"])
        size = len(httpx.get(f"{s.base}/v1/sweeps/{job['id']}/results", timeout=60).content)
        assert size > 8 * MB
        ps = psutil.Process(s.proc.pid)
        before = ps.memory_info().rss
        request = f"GET /v1/sweeps/{job['id']}/results HTTP/1.1\r\nHost: x\r\n\r\n".encode()
        for _ in range(UNREAD):
            k = socket.socket()
            k.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # the client reads nothing
            k.connect(("127.0.0.1", s.port))
            k.sendall(request)
            socks.append(k)
        # every response has started: the server has answered each as far as it will
        waiting = list(socks)
        deadline = time.monotonic() + 120
        while waiting:
            assert time.monotonic() < deadline, f"{len(waiting)} responses did not start"
            ready, _, _ = select.select(waiting, [], [], 1.0)
            waiting = [k for k in waiting if k not in ready]
        r = httpx.post(f"{s.base}/v1/tune", json={"kc": 3.1, "scaling": {"af": 6e6}}, timeout=30)
        assert r.status_code == 200 and r.json()["status"] == "optimal"
        rise = (ps.memory_info().rss - before) / MB
        assert rise <= 100, f"server RSS rose {rise:.0f} MB under {UNREAD} unread downloads"
    finally:
        for k in socks:
            k.close()
        s.stop()


def test_a_store_locked_by_another_process_on_the_real_server() -> None:
    s = Server(BILATUNE_STORE_BUSY_TIMEOUT="1")
    try:
        with locked(s.data / "jobs.sqlite3"):
            r = httpx.post(f"{s.base}/v1/tune", json={"kc": 2.4}, timeout=30)
            assert r.status_code == 200
            r = httpx.post(f"{s.base}/v1/sweeps", json={"kc": [2.4]}, timeout=30)
            assert r.status_code == 503, r.text
            assert r.headers["content-type"].startswith("application/problem+json")
            assert int(r.headers["retry-after"]) >= 1
        r = httpx.post(f"{s.base}/v1/sweeps", json={"kc": [2.4]}, timeout=30)
        assert r.status_code == 202
    finally:
        s.stop()
