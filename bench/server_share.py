"""The server's share of a POST /v1/tune, piece by piece, in this process.

usage: python bench/server_share.py

Medians of CPU time per request (``time.process_time``; this process only) of:

1. strict JSON parse of a tune body (duplicate keys and long integers checked);
2. validation by the generated request model, and its options;
3. the ASGI app end to end (middleware, routing, the lean route, the response) with the
   pool replaced by a stub that answers at once: everything but HTTP parsing and IPC;
4. the same for GET /healthz (FastAPI's ordinary path), for comparison;
5. dispatch and IPC: ``SolverPool.run("ping")`` to one real worker (a job that does
   nothing), with its wall time (the round trip, both processes); then 16 pings at once
   with a batch key (they go to the worker together): the CPU per job here;
6. a worker's reply JSON for a tune result: ``Section.to_json`` (what the workers send)
   against the compact JSON of ``to_dict()`` (what they sent before: the same bytes,
   checked), interleaved rounds in this process, on new cases and on a sweep's items;
7. the engine alone: ``solver.tune`` of a new case, as the reference; and the engine's
   batched path (``solver.sweep.run_chunk``) on 4 and 16 scattered new cases (what 16
   concurrent clients send), per case, against the same cases tuned one by one (the
   service batches a worker's turn, not the engine: the path pays for dense families);
8. the whole server over loopback (``bilatune serve``: uvicorn, its protocol and every ASGI
   layer, access log on) with its pool answering at once (bench/_stub_server.py), 16
   clients of bench/load.py's generator: the server process's CPU per request (psutil) for
   GET /healthz and POST /v1/tune, and the generator's (this process);
9. the engine as a worker runs it between requests: ``solver.tune`` of a new case right
   after the last one, after sleeping 0.1 ms and 1 ms (the process idles, as a worker does
   while it waits for its next job), and after spinning 1 ms (busy, no sleep); interleaved
   rounds in this process, each case new, median wall times and ratios against back to
   back.

What bench/load.py's measured server CPU per request has beyond (8) is the pool's share of
a real tune (IPC, waiting, the reply), and caches the workers cool between requests.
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


async def _ipc(n: int) -> tuple[float, float, float]:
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
    t0 = time.process_time()
    for _ in range(n // 16):
        await asyncio.gather(*(pool.run("ping", {}, timeout=10, batch="b") for _ in range(16)))
    batched = (time.process_time() - t0) / (n // 16 * 16)
    await pool.close()
    return cpu, statistics.median(walls), batched


def _engine_batch(sizes: tuple[int, ...], repeat: int) -> dict[int, tuple[float, float]]:
    """Per case (s): the engine's batched path on ``size`` scattered new cases, and the same
    cases tuned one by one; medians over ``repeat`` draws (memo cleared each time)."""
    from bilatune import solver
    from bilatune.solver.options import TuneOptions
    from bilatune.solver.sweep import run_chunk

    opts = TuneOptions.build(scaling={"af": 6e6})
    rng = random.Random(11)
    out = {}
    for size in sizes:
        batched, single = [], []
        for _ in range(repeat):
            kcs = [10 ** rng.uniform(-2, 1.7) for _ in range(size)]
            solver.clear_cache()
            t = time.perf_counter()
            run_chunk(kcs, opts)
            batched.append((time.perf_counter() - t) / size)
            solver.clear_cache()
            t = time.perf_counter()
            for kc in kcs:
                solver.tune(kc, scaling={"af": 6e6})
            single.append((time.perf_counter() - t) / size)
        out[size] = (statistics.median(batched), statistics.median(single))
    return out


def _engine_after(rounds: int = 5, n: int = 60) -> dict[str, float]:
    """Median time of a new case's ``solver.tune`` (s) right after the previous one, after a
    sleep (``sleep 0.1 ms``, ``sleep 1 ms``) and after 1 ms of spinning; interleaved rounds,
    every case distinct (nothing the memo could answer)."""
    from bilatune import solver

    def spin() -> None:
        end = time.perf_counter() + 1e-3
        while time.perf_counter() < end:
            pass

    gaps: dict[str, Any] = {
        "back to back": None,
        "sleep 0.1 ms": lambda: time.sleep(1e-4),
        "sleep 1 ms": lambda: time.sleep(1e-3),
        "spin 1 ms": spin,
    }
    rng = random.Random(29)
    times: dict[str, list[float]] = {name: [] for name in gaps}
    for _ in range(rounds):
        for name, gap in gaps.items():
            for _ in range(n):
                kc = 10 ** rng.uniform(-2, 1.7)
                if gap is not None:
                    gap()
                t = time.perf_counter()
                solver.tune(kc, scaling={"af": 6e6})
                times[name].append(time.perf_counter() - t)
    return {name: statistics.median(v) for name, v in times.items()}


def _reply_json(rounds: int = 7) -> dict[str, tuple[float, float]]:
    """CPU per result (s) of the reply's JSON, ``to_json`` and ``JSON.encode(to_dict())``
    (the same bytes), medians of interleaved rounds: new tunes, and a sweep's items."""
    from bilatune import solver
    from bilatune.models._json import JSON

    rng = random.Random(11)
    kcs = [10 ** rng.uniform(-2, 1.7) for _ in range(200)]
    sets = {
        "tune": [solver.tune(kc, scaling={"af": 6e6}) for kc in kcs],
        "sweep item": solver.sweep(sorted(kcs), scaling={"af": 6e6}),
    }
    out = {}
    for name, results in sets.items():
        for r in results:
            assert r.to_json() == JSON.encode(r.to_dict())
        new: list[float] = []
        old: list[float] = []
        for _ in range(rounds):
            new.append(_batch_cpu(lambda rs=results: [r.to_json().encode() for r in rs], 20))
            old.append(
                _batch_cpu(lambda rs=results: [JSON.encode(r.to_dict()).encode() for r in rs], 20)
            )
        out[name] = (statistics.median(new) / len(results), statistics.median(old) / len(results))
    return out


def _http(reply: bytes, n: int) -> dict[str, tuple[float, float]]:
    """Server CPU and generator CPU per request (s) over loopback, the pool stubbed."""
    import os
    import subprocess

    import psutil

    from bench.load import _run, free_port, run_load, stop_server, wait_ready

    tmp = Path(tempfile.mkdtemp(prefix="bilatune-share-"))
    (tmp / "reply.json").write_bytes(reply)
    port = free_port()
    env = {
        **os.environ,
        "BILATUNE_DATA_DIR": str(tmp / "data"),
        "BILATUNE_LOG_LEVEL": "warning",
        "PYTHONPATH": os.pathsep.join(
            filter(None, [str(HERE.parent), os.environ.get("PYTHONPATH")])
        ),
    }
    cmd = [sys.executable, str(HERE / "_stub_server.py"), str(port), str(tmp / "reply.json")]
    with open(tmp / "server.log", "wb") as log:
        server = subprocess.Popen(cmd, env=env, stderr=log)
    proc = psutil.Process(server.pid)
    base = f"http://127.0.0.1:{port}"
    out: dict[str, list[tuple[float, float]]] = {"/healthz": [], "/v1/tune": []}
    try:
        _run(wait_ready(base, 120.0))
        for _ in range(3):  # interleaved: drift of the machine hits both alike
            for path in out:
                c0 = proc.cpu_times()
                _, errors, _, gen = _run(run_load(base, n, 16, 1, 120.0, 6e6, path=path))
                c1 = proc.cpu_times()
                assert not errors, errors[:3]
                server_cpu = c1.user + c1.system - c0.user - c0.system
                out[path].append((server_cpu / n, gen / n))
    finally:
        stop_server(server)
    return {
        path: (statistics.median(x for x, _ in v), statistics.median(y for _, y in v))
        for path, v in out.items()
    }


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
    reply = json.dumps(solver.tune(2.4, scaling={"af": 6e6}).to_dict(), separators=(",", ":"))
    reply = reply.encode()  # as a worker encodes it
    app = create_app(Settings(workers=0, access_log=False, data_dir=Path(tempfile.mkdtemp())))
    app.state.pool = _StubPool(reply)
    n = 3000
    asgi_tune = asyncio.run(_asgi_cpu(app, "POST", "/v1/tune", body, n))
    asgi_health = asyncio.run(_asgi_cpu(app, "GET", "/healthz", b"", n))
    ipc_cpu, ipc_wall, ipc_batched = asyncio.run(_ipc(2000))
    batch = _engine_batch((4, 16), 15)
    reply_json = _reply_json()
    after = _engine_after()
    http = _http(reply, 3000)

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
        f" {ipc_wall * us:.1f} µs round trip; 16 at once, batched: {ipc_batched * us:.1f} µs"
        f" a job (x{ipc_batched / ipc_cpu:.2f})"
    )
    for name, (new, old) in reply_json.items():
        print(
            f"  reply JSON, {name:10s}       {new * us:8.1f} µs  (to_json; the JSON of to_dict: "
            f"{old * us:.1f} µs, x{new / old:.2f})"
        )
    print(f"  engine alone (solver.tune)   {engine * us:8.1f} µs  (new case, af = 6e6)")
    for size, (batched, single) in batch.items():
        print(
            f"  engine batch of {size:2d} scattered {batched * us:8.1f} µs a case; one by one "
            f"{single * us:.1f} µs (x{batched / single:.2f})"
        )
    b2b = after["back to back"]
    print(
        "  engine between requests      "
        + ", ".join(f"{name} {v * us:.1f} µs (x{v / b2b:.2f})" for name, v in after.items())
    )
    (hz, _), (tn, tn_gen) = http["/healthz"], http["/v1/tune"]
    print(
        f"  the server over loopback, pool stubbed, 16 clients: POST /v1/tune {tn * us:.1f} µs,"
        f" GET /healthz {hz * us:.1f} µs (x{tn / hz:.2f}); the generator {tn_gen * us:.1f} µs"
        f" a request"
    )
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent))
    raise SystemExit(main())
