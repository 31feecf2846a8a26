"""Load test of the REST service: a real uvicorn on loopback, concurrent clients, /v1/tune.

usage: python bench/load.py [--requests 2000] [--clients 16] [--workers 2] [--json FILE]

Starts ``uvicorn bilatune.app.main:app`` on 127.0.0.1 with a free port, waits for /readyz, then runs
``--clients`` concurrent clients (lean keep-alive HTTP/1.1 on asyncio streams, one
connection each, so the load generator's own CPU stays small) that send
``--requests`` POST /v1/tune in total, kc varied log-uniformly in 0.01..50 N/m. Prints the
median and p95 latency, the throughput and the error count against their targets (zero
errors, median latency <= 10 ms, >= 200 requests/s: ok or MISS); stops the server. Only
loopback, bounded in count and time. Exit status 1 on an error (a request that failed), or
with --strict on a MISS too.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import random
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
TARGET_MEDIAN_MS = 10.0
TARGET_RPS = 200.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def start_server(port: int, workers: int) -> subprocess.Popen[bytes]:
    env = {**os.environ, "BILATUNE_WORKERS": str(workers), "BILATUNE_QUEUE_SIZE": "256"}
    cmd = [
        sys.executable, "-m", "uvicorn", "bilatune.app.main:app",
        "--host", "127.0.0.1", "--port", str(port),
        "--log-level", "warning", "--no-access-log",
    ]  # fmt: skip
    return subprocess.Popen(cmd, cwd=ROOT, env=env)


async def wait_ready(base: str, timeout: float) -> float:
    t0 = time.perf_counter()
    async with httpx.AsyncClient(base_url=base, timeout=2.0) as c:
        while time.perf_counter() - t0 < timeout:
            with contextlib.suppress(httpx.TransportError):
                if (await c.get("/readyz")).status_code == 200:
                    return time.perf_counter() - t0
            await asyncio.sleep(0.1)
    raise TimeoutError(f"the service was not ready within {timeout:g} s")


async def run_load(
    base: str, n_requests: int, n_clients: int, seed: int, limit: float, af: float | None = None
) -> tuple[list[float], list[str], float]:
    rng = random.Random(seed)
    kcs = [10 ** rng.uniform(-2, 1.69897) for _ in range(n_requests)]  # 0.01..50 N/m
    queue: asyncio.Queue[float] = asyncio.Queue()
    for kc in kcs:
        queue.put_nowait(kc)
    latencies: list[float] = []
    errors: list[str] = []
    host, port = base.removeprefix("http://").split(":")

    async def client() -> None:
        # A lean HTTP/1.1 keep-alive client on asyncio streams, as wrk would be: httpx costs
        # ~1.3 ms of CPU per request, which on 2 shared cores would measure the client.
        reader, writer = await asyncio.open_connection(host, int(port))
        try:
            while True:
                try:
                    kc = queue.get_nowait()
                except asyncio.QueueEmpty:
                    return
                req: dict[str, object] = {"kc": kc}
                if af is not None:
                    req["scaling"] = {"af": af}
                body = json.dumps(req).encode()
                head = (
                    f"POST /v1/tune HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json"
                    f"\r\nContent-Length: {len(body)}\r\n\r\n"
                ).encode()
                t = time.perf_counter()
                try:
                    writer.write(head + body)
                    status_line = await reader.readline()
                    length = 0
                    while (line := await reader.readline()) not in (b"\r\n", b""):
                        name, _, value = line.partition(b":")
                        if name.strip().lower() == b"content-length":
                            length = int(value)
                    payload = await reader.readexactly(length)
                except (OSError, asyncio.IncompleteReadError, ValueError) as e:
                    errors.append(f"kc={kc:.4g}: {type(e).__name__}")
                    return
                latencies.append(time.perf_counter() - t)
                code = int(status_line.split()[1]) if status_line else 0
                ok = code == 200 and json.loads(payload).get("status") in ("optimal", "infeasible")
                if not ok:
                    errors.append(f"kc={kc:.4g}: HTTP {code} {payload[:200]!r}")
        finally:
            writer.close()

    # warm the connections' code paths, not measured
    async with httpx.AsyncClient(base_url=base, timeout=30.0) as c:
        for kc in (0.05, 2.4, 48.0):
            await c.post("/v1/tune", json={"kc": kc})
    t0 = time.perf_counter()
    await asyncio.wait_for(asyncio.gather(*(client() for _ in range(n_clients))), limit)
    return latencies, errors, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--requests", type=int, default=2000)
    p.add_argument("--clients", type=int, default=16)
    p.add_argument("--workers", type=int, default=2, help="solver worker processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-limit", type=float, default=300.0, help="bound on the run (s)")
    p.add_argument("--json", type=Path, help="also write the figures to this file")
    p.add_argument(
        "--af",
        type=float,
        help="fix af (every kc is then a different case; default: af from the operator's "
        "needs, where s = af*kc/ad is the same for every kc and the workers reuse the solve)",
    )
    p.add_argument("--strict", action="store_true", help="exit 1 when a target is missed")
    args = p.parse_args(argv)
    if not 1 <= args.requests <= 100_000 or not 1 <= args.clients <= 256:
        p.error("--requests must be in [1, 100000] and --clients in [1, 256]")

    port = free_port()
    base = f"http://127.0.0.1:{port}"
    server = start_server(port, args.workers)
    try:
        startup = asyncio.run(wait_ready(base, 300.0))
        lat, errors, elapsed = asyncio.run(
            run_load(base, args.requests, args.clients, args.seed, args.time_limit, args.af)
        )
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()

    ms = sorted(x * 1e3 for x in lat)
    figures = {
        "requests": args.requests,
        "clients": args.clients,
        "workers": args.workers,
        "startup_s": round(startup, 2),
        "elapsed_s": round(elapsed, 3),
        "requests_per_s": round(args.requests / elapsed, 1),
        "median_ms": round(statistics.median(ms), 2) if ms else None,
        "p95_ms": round(ms[int(0.95 * (len(ms) - 1))], 2) if ms else None,
        "max_ms": round(ms[-1], 2) if ms else None,
        "errors": len(errors),
    }
    print(
        f"{figures['requests']} POST /v1/tune, {figures['clients']} clients, "
        f"{figures['workers']} workers: median {figures['median_ms']} ms, "
        f"p95 {figures['p95_ms']} ms, {figures['requests_per_s']} req/s, "
        f"{figures['errors']} errors (startup {figures['startup_s']} s)"
    )
    for e in errors[:10]:
        print("  error:", e)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    median, rps = figures["median_ms"], figures["requests_per_s"]
    checks = [
        ("errors", len(errors), "", "=", 0, not errors),
        ("median latency", median, " ms", "≤", TARGET_MEDIAN_MS,
         median is not None and median <= TARGET_MEDIAN_MS),
        ("throughput", rps, " req/s", "≥", TARGET_RPS, rps >= TARGET_RPS),
    ]  # fmt: skip
    for name, value, unit, rel, target, ok in checks:
        print(f"  {name}: {value}{unit} (target {rel} {target:g}) {'ok' if ok else 'MISS'}")
    if errors:
        return 1
    return 1 if args.strict and not all(c[-1] for c in checks) else 0


if __name__ == "__main__":
    raise SystemExit(main())
