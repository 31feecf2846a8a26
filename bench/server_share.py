"""The server's share of a POST /v1/tune, piece by piece, in this process.

usage: python bench/server_share.py

Medians of CPU time per request (``time.process_time``; this process only) of:

1. strict JSON parse of a tune body (duplicate keys and long integers checked);
2. validation by the generated request model, and its options;
3. the ASGI app end to end (middleware, routing, the lean route, the response) with the
   pool replaced by a stub that answers at once: everything but HTTP parsing and IPC;
4. the same for GET /healthz (FastAPI's ordinary path), for comparison;
5. dispatch and IPC: ``SolverPool.run("ping")`` to one real worker (a job that does
   nothing), with its wall time (the round trip, both processes);
6. the engine alone: ``solver.tune`` of a new case, as the reference.

The HTTP layer (uvicorn and httptools, the socket) is what bench/load.py's measured server
CPU per request has beyond (3) + (5).
"""

from __future__ import annotations

import asyncio
import json
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent


def _median_cpu(fn: Any, n: int = 2000) -> float:
    from bench._timing import median_s  # the root is on the path once main runs

    return median_s(fn, repeat=n, warmup=50, clock=time.process_time)


def _batch_cpu(fn: Any, n: int = 2000) -> float:
    """CPU per call over a batch (process_time's resolution is coarse for µs calls)."""
    for _ in range(50):
        fn()
    t = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t) / n


class _StubPool:
    ready = True
    workers = 1
    retry_after = 1

    def __init__(self, reply: bytes) -> None:
        self.reply = reply

    async def run(self, job: str, payload: dict[str, Any], **_: Any) -> bytes:
        return self.reply


async def _asgi_cpu(app: Any, method: str, path: str, body: bytes, n: int) -> float:
    headers = [(b"host", b"x"), (b"content-type", b"application/json")]
    if body:
        headers.append((b"content-length", str(len(body)).encode()))

    async def one() -> None:
        sent: list[Any] = []
        delivered = False

        async def receive() -> dict[str, Any]:
            nonlocal delivered
            if not delivered:
                delivered = True
                return {"type": "http.request", "body": body, "more_body": False}
            await asyncio.sleep(3600)
            return {"type": "http.disconnect"}

        async def send(message: dict[str, Any]) -> None:
            sent.append(message)

        scope = {
            "type": "http",
            "asgi": {"version": "3.0", "spec_version": "2.3"},
            "http_version": "1.1",
            "method": method,
            "scheme": "http",
            "path": path,
            "raw_path": path.encode(),
            "query_string": b"",
            "root_path": "",
            "headers": headers,
            "client": ("127.0.0.1", 1),
            "server": ("127.0.0.1", 8000),
            "state": {},
        }
        await app(scope, receive, send)
        assert sent[0]["status"] == 200, sent

    for _ in range(50):
        await one()
    t = time.process_time()
    for _ in range(n):
        await one()
    return (time.process_time() - t) / n


async def _ipc(n: int) -> tuple[float, float]:
    from bilatune.app.workers import SolverPool

    pool = SolverPool(1, 64)
    pool.start()
    while not pool.ready:
        await asyncio.sleep(0.05)
    for _ in range(50):
        await pool.run("ping", {}, timeout=10)
    walls, t0 = [], time.process_time()
    for _ in range(n):
        t = time.perf_counter()
        await pool.run("ping", {}, timeout=10)
        walls.append(time.perf_counter() - t)
    cpu = (time.process_time() - t0) / n
    await pool.close()
    return cpu, statistics.median(walls)


def main() -> int:
    from bench._timing import once_s
    from bilatune import solver
    from bilatune.app.main import create_app
    from bilatune.app.routes.common import parse_json
    from bilatune.app.schemas import TuneRequest
    from bilatune.app.settings import Settings

    body = json.dumps({"kc": 2.4, "scaling": {"af": 6e6}}).encode()
    parse = _batch_cpu(lambda: parse_json(body), 20000)
    data = parse_json(body)
    validate = _batch_cpu(lambda: TuneRequest.model_validate(data).options(), 20000)

    solver.warmup()
    reply = json.dumps(solver.tune(2.4, scaling={"af": 6e6}).to_dict()).encode()
    app = create_app(Settings(workers=0, access_log=False, data_dir=Path(tempfile.mkdtemp())))
    app.state.pool = _StubPool(reply)
    n = 3000
    asgi_tune = asyncio.run(_asgi_cpu(app, "POST", "/v1/tune", body, n))
    asgi_health = asyncio.run(_asgi_cpu(app, "GET", "/healthz", b"", n))
    ipc_cpu, ipc_wall = asyncio.run(_ipc(2000))

    rng = random.Random(3)
    kcs = [10 ** rng.uniform(-2, 1.7) for _ in range(300)]
    engine = statistics.median(once_s(lambda k=k: solver.tune(k, scaling={"af": 6e6})) for k in kcs)
    us = 1e6
    print("server CPU per POST /v1/tune, by piece (this process, medians):")
    print(f"  strict JSON parse            {parse * us:8.1f} µs")
    print(f"  validation and options       {validate * us:8.1f} µs")
    print(
        f"  ASGI app end to end (stub)   {asgi_tune * us:8.1f} µs"
        f"  (GET /healthz: {asgi_health * us:.1f} µs)"
    )
    print(
        f"  dispatch + IPC (ping)        {ipc_cpu * us:8.1f} µs  CPU here,"
        f" {ipc_wall * us:.1f} µs round trip"
    )
    print(f"  engine alone (solver.tune)   {engine * us:8.1f} µs  (new case, af = 6e6)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent))
    raise SystemExit(main())
