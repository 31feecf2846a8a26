"""Load test of the REST service: ``bilatune serve`` on loopback, concurrent clients, /v1/tune.

usage: python bench/load.py [--requests 2000] [--clients 16] [--workers 2] [--af 6e6]
                            [--json FILE]

Starts ``python -m bilatune serve`` on 127.0.0.1 with a free port (access log on, to a
file), waits for /readyz, then runs ``--clients`` concurrent clients (lean keep-alive
HTTP/1.1 on asyncio streams, one connection each, so the load generator's own CPU stays
small) that send ``--requests`` POST /v1/tune in total, kc varied log-uniformly in 0.01..50
N/m (with ``--af`` every request is a new case), then one client alone. In the same run, as
baselines: the same clients on GET /healthz (the HTTP ceiling: no solver), and the engine
alone in this process on the same cases (``solver.tune``, no HTTP). The server's share is
the server process's CPU time per request (psutil), beside the workers'. Prints medians,
p95, throughput, errors and the targets (zero errors, >= 1,500 requests/s with 16 clients,
1-client median <= 1.5 ms: ok or MISS). Only loopback, bounded in count and time. Exit
status 1 on an error (a request that failed), or with --strict on a MISS too.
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
import tempfile
import time
from pathlib import Path

import httpx
import psutil

ROOT = Path(__file__).resolve().parent.parent
#: The targets: 16 clients, every request a new case, on 2 cores.
TARGET_RPS = 1500.0
TARGET_MEDIAN_1_MS = 1.5


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def start_server(port: int, workers: int, data: Path, log: Path) -> subprocess.Popen[bytes]:
    env = {
        **os.environ,
        "BILATUNE_WORKERS": str(workers),
        "BILATUNE_QUEUE_SIZE": "256",
        "BILATUNE_DATA_DIR": str(data),
        "BILATUNE_LOG_LEVEL": "warning",
    }
    cmd = [sys.executable, "-m", "bilatune", "serve", "--host", "127.0.0.1", "--port", str(port)]
    with open(log, "wb") as err:
        return subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=err)


async def wait_ready(base: str, timeout: float) -> float:
    t0 = time.perf_counter()
    async with httpx.AsyncClient(base_url=base, timeout=2.0) as c:
        while time.perf_counter() - t0 < timeout:
            with contextlib.suppress(httpx.TransportError):
                if (await c.get("/readyz")).status_code == 200:
                    return time.perf_counter() - t0
            await asyncio.sleep(0.1)
    raise TimeoutError(f"the service was not ready within {timeout:g} s")


def cases(n: int, seed: int) -> list[float]:
    rng = random.Random(seed)
    return [10 ** rng.uniform(-2, 1.69897) for _ in range(n)]  # 0.01..50 N/m


async def run_load(
    base: str,
    n_requests: int,
    n_clients: int,
    seed: int,
    limit: float,
    af: float | None = None,
    path: str = "/v1/tune",
) -> tuple[list[float], list[str], float]:
    kcs = cases(n_requests, seed)
    queue: asyncio.Queue[float] = asyncio.Queue()
    for kc in kcs:
        queue.put_nowait(kc)
    latencies: list[float] = []
    errors: list[str] = []
    host, port = base.removeprefix("http://").split(":")

    async def client() -> None:
        # A lean HTTP/1.1 keep-alive client on asyncio streams, as wrk would be: httpx costs
        # more CPU per request than the server, which on 2 shared cores would measure the client.
        reader, writer = await asyncio.open_connection(host, int(port))
        try:
            while True:
                try:
                    kc = queue.get_nowait()
                except asyncio.QueueEmpty:
                    return
                if path == "/v1/tune":
                    req: dict[str, object] = {"kc": kc}
                    if af is not None:
                        req["scaling"] = {"af": af}
                    body = json.dumps(req).encode()
                    head = (
                        f"POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: "
                        f"application/json\r\nContent-Length: {len(body)}\r\n\r\n"
                    ).encode()
                else:
                    body, head = b"", f"GET {path} HTTP/1.1\r\nHost: {host}\r\n\r\n".encode()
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
                ok = code == 200 and json.loads(payload).get("status") in (
                    "optimal",
                    "infeasible",
                    "ok",
                )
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


def _ms(lat: list[float]) -> dict[str, float | None]:
    ms = sorted(x * 1e3 for x in lat)
    if not ms:
        return {"median_ms": None, "p95_ms": None}
    return {
        "median_ms": round(statistics.median(ms), 3),
        "p95_ms": round(ms[int(0.95 * (len(ms) - 1))], 3),
    }


def _cpu(proc: psutil.Process) -> tuple[float, float]:
    """CPU seconds (user + system) of the server process and of its children (workers)."""
    t = proc.cpu_times()
    kids = 0.0
    for c in proc.children(recursive=True):
        with contextlib.suppress(psutil.Error):
            ct = c.cpu_times()
            kids += ct.user + ct.system
    return t.user + t.system, kids


def engine_baseline(n: int, seed: int, af: float | None) -> float:
    """Median time of ``solver.tune`` on the same cases in this process, no HTTP (s)."""
    from bilatune import solver

    solver.warmup()
    options = {} if af is None else {"scaling": {"af": af}}
    times = []
    for kc in cases(n, seed + 1):
        t = time.perf_counter()
        solver.tune(kc, **options).to_dict()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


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
    tmp = Path(tempfile.mkdtemp(prefix="bilatune-load-"))
    server = start_server(port, args.workers, tmp / "data", tmp / "server.log")
    proc = psutil.Process(server.pid)
    n1 = max(100, args.requests // 4)
    try:
        startup = asyncio.run(wait_ready(base, 300.0))
        cpu_h = _cpu(proc)
        hz, hz_err, hz_s = asyncio.run(
            run_load(base, args.requests, args.clients, args.seed, args.time_limit, path="/healthz")
        )
        cpu0 = _cpu(proc)
        lat, errors, elapsed = asyncio.run(
            run_load(base, args.requests, args.clients, args.seed, args.time_limit, args.af)
        )
        cpu1 = _cpu(proc)
        lat1, errors1, _ = asyncio.run(
            run_load(base, n1, 1, args.seed + 7, args.time_limit, args.af)
        )
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    log_lines = sum(1 for _ in (tmp / "server.log").open("rb"))
    engine = engine_baseline(min(n1, 500), args.seed, args.af)
    errors = errors + errors1 + hz_err

    n = args.requests
    figures = {
        "requests": n,
        "clients": args.clients,
        "workers": args.workers,
        "af": args.af,
        "startup_s": round(startup, 2),
        "requests_per_s": round(n / elapsed, 1),
        **_ms(lat),
        "one_client": _ms(lat1),
        "errors": len(errors),
        "server_cpu_ms_per_request": round((cpu1[0] - cpu0[0]) / n * 1e3, 3),
        "workers_cpu_ms_per_request": round((cpu1[1] - cpu0[1]) / n * 1e3, 3),
        "baseline_healthz_requests_per_s": round(n / hz_s, 1),
        "baseline_healthz_server_cpu_ms_per_request": round((cpu0[0] - cpu_h[0]) / n * 1e3, 3),
        "baseline_healthz": _ms(hz),
        "baseline_engine_median_ms": round(engine * 1e3, 3),
        "access_log_lines": log_lines,
    }
    one = figures["one_client"]
    print(
        f"{n} POST /v1/tune, {args.clients} clients, {args.workers} workers"
        f"{'' if args.af is None else f', af = {args.af:g} (every request a new case)'}: "
        f"{figures['requests_per_s']} req/s, median {figures['median_ms']} ms, "
        f"p95 {figures['p95_ms']} ms, {figures['errors']} errors (startup {startup:.1f} s)"
    )
    print(f"  1 client: median {one['median_ms']} ms, p95 {one['p95_ms']} ms ({n1} requests)")
    print(
        f"  server process CPU {figures['server_cpu_ms_per_request']} ms/request, workers "
        f"{figures['workers_cpu_ms_per_request']} ms/request; access log: {log_lines} lines"
    )
    print(
        f"  baselines in this run: GET /healthz {figures['baseline_healthz_requests_per_s']} "
        f"req/s ({args.clients} clients, median {figures['baseline_healthz']['median_ms']} ms, "
        f"server CPU {figures['baseline_healthz_server_cpu_ms_per_request']} ms/request); "
        f"the engine alone (solver.tune, same kind of cases): median "
        f"{figures['baseline_engine_median_ms']} ms"
    )
    for e in errors[:10]:
        print("  error:", e)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    rps, med1 = figures["requests_per_s"], one["median_ms"]
    checks = [
        ("errors", len(errors), "", "=", 0, not errors),
        ("throughput", rps, " req/s", "≥", TARGET_RPS, rps >= TARGET_RPS),
        ("1-client median", med1, " ms", "≤", TARGET_MEDIAN_1_MS,
         med1 is not None and med1 <= TARGET_MEDIAN_1_MS),
    ]  # fmt: skip
    for name, value, unit, rel, target, ok in checks:
        print(f"  {name}: {value}{unit} (target {rel} {target:g}) {'ok' if ok else 'MISS'}")
    if errors:
        return 1
    return 1 if args.strict and not all(c[-1] for c in checks) else 0


if __name__ == "__main__":
    raise SystemExit(main())
