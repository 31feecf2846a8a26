"""Load test of the REST service: ``bilatune serve`` on loopback, concurrent clients, /v1/tune.

usage: python bench/load.py [--requests 2000] [--clients 16] [--workers 2] [--af 6e6]
                            [--json FILE]

Starts ``python -m bilatune serve`` on 127.0.0.1 with a free port (access log on, to a
file), waits for /readyz, then runs ``--clients`` concurrent clients (lean keep-alive
HTTP/1.1 connections, one each, on asyncio protocols and uvloop: the load generator runs on
the same machine, in this process, and its own CPU per request is measured and printed) that
send ``--requests`` POST /v1/tune in total, kc varied log-uniformly in 0.01..50 N/m (with
``--af`` every request is a new case), then one client alone. In the same run, as
baselines: the same clients on GET /healthz (the HTTP ceiling: no solver), and the engine
alone in this process on the same cases (``solver.tune``, no HTTP). The server's share is
the server process's CPU time per request (psutil), beside the workers' and the
generator's. Prints medians, p95, p99, throughput, errors and the targets (zero errors,
>= 2,500 requests/s with 16 clients, 1-client median <= 1.0 ms, p99 under load <= 30 ms: ok
or MISS). Only loopback, bounded in count and time. Exit status 1 on an error (a request
that failed), or with --strict on a MISS too.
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
from typing import Any

import httpx
import psutil

ROOT = Path(__file__).resolve().parent.parent
#: The targets: 16 clients, every request a new case, on 2 cores.
TARGET_RPS = 2500.0
TARGET_MEDIAN_1_MS = 1.0
TARGET_P99_MS = 30.0


def _run(coro: Any) -> Any:
    """``asyncio.run`` on uvloop where it is installed (the generator's loop is cheaper)."""
    try:
        import uvloop
    except ImportError:  # pragma: no cover - the service's own dependency
        return asyncio.run(coro)
    with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
        return runner.run(coro)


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


def stop_server(server: subprocess.Popen[bytes]) -> None:
    """SIGINT (a graceful stop), then SIGKILL after 30 s."""
    server.send_signal(signal.SIGINT)
    try:
        server.wait(30)
    except subprocess.TimeoutExpired:
        server.kill()
        server.wait()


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


class _Client(asyncio.Protocol):
    """One keep-alive HTTP/1.1 connection that sends its requests one after another, as wrk
    would: the requests are encoded before the clock starts, a response is cut out of the
    stream by its Content-Length, and checked by its status line and its JSON ``status``
    (a byte search: no parse), so the generator's own CPU per request stays small."""

    def __init__(self, todo: list[tuple[float, bytes]], out: dict[str, list], done: Any):
        self.todo = todo
        self.out = out
        self.done = done
        self.buf = bytearray()
        self.kc = 0.0
        self.t = 0.0
        self.transport: Any = None

    def connection_made(self, transport: Any) -> None:
        self.transport = transport
        self._next()

    def _next(self) -> None:
        if not self.todo:
            self.transport.close()
            return
        self.kc, data = self.todo.pop()
        self.t = time.perf_counter()
        self.transport.write(data)

    def data_received(self, data: bytes) -> None:
        buf = self.buf
        buf += data
        head = buf.find(b"\r\n\r\n")
        if head < 0:
            return
        at = buf.find(b"content-length:", 0, head)
        if at < 0:
            at = buf.lower().find(b"content-length:", 0, head)
        eol = buf.find(b"\r\n", at)
        length = int(buf[at + 15 : eol]) if at >= 0 else 0
        end = head + 4 + length
        if len(buf) < end:
            return
        self.out["lat"].append(time.perf_counter() - self.t)
        body = bytes(buf[head + 4 : end])
        ok = buf.startswith(b"HTTP/1.1 200") and any(s in body for s in _OK)
        if not ok:
            self.out["err"].append(f"kc={self.kc:.4g}: {bytes(buf[:12])!r} {body[:200]!r}")
        del buf[:end]
        self._next()

    def connection_lost(self, exc: Exception | None) -> None:
        if self.todo:
            self.out["err"].append(f"kc={self.kc:.4g}: connection lost ({exc})")
        if not self.done.done():
            self.done.set_result(None)


#: The JSON statuses of a good answer (the workers' compact JSON, and /healthz's).
_OK = (b'"status":"optimal"', b'"status":"infeasible"', b'"status":"ok"')


def requests(host: str, kcs: list[float], af: float | None, path: str) -> list[tuple[float, bytes]]:
    """The requests' bytes, encoded before any is timed."""
    out = []
    for kc in kcs:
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
        out.append((kc, head + body))
    return out


async def run_load(
    base: str,
    n_requests: int,
    n_clients: int,
    seed: int,
    limit: float,
    af: float | None = None,
    path: str = "/v1/tune",
) -> tuple[list[float], list[str], float, float]:
    """``n_requests`` over ``n_clients`` connections: latencies (s), errors, the elapsed
    time (s) and this process's CPU time (s) meanwhile (the generator's cost)."""
    host, port = base.removeprefix("http://").split(":")
    todo = requests(host, cases(n_requests, seed), af, path)
    todo.reverse()  # popped from the end: the cases in their order
    shares: list[list[tuple[float, bytes]]] = [todo[i::n_clients] for i in range(n_clients)]
    out: dict[str, list] = {"lat": [], "err": []}
    # warm the connections' code paths, not measured
    async with httpx.AsyncClient(base_url=base, timeout=30.0) as c:
        for kc in (0.05, 2.4, 48.0):
            await c.post("/v1/tune", json={"kc": kc})
    loop = asyncio.get_running_loop()
    cpu0, t0 = time.process_time(), time.perf_counter()
    dones = []
    for share in shares:
        done = loop.create_future()
        dones.append(done)
        await loop.create_connection(
            lambda share=share, done=done: _Client(share, out, done), host, int(port)
        )
    await asyncio.wait_for(asyncio.gather(*dones), limit)
    return out["lat"], out["err"], time.perf_counter() - t0, time.process_time() - cpu0


def _ms(lat: list[float]) -> dict[str, float | None]:
    ms = sorted(x * 1e3 for x in lat)
    if not ms:
        return {"median_ms": None, "p95_ms": None, "p99_ms": None}
    return {
        "median_ms": round(statistics.median(ms), 3),
        "p95_ms": round(ms[int(0.95 * (len(ms) - 1))], 3),
        "p99_ms": round(ms[int(0.99 * (len(ms) - 1))], 3),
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
        hz, hz_err, hz_s, _ = _run(
            run_load(base, args.requests, args.clients, args.seed, args.time_limit, path="/healthz")
        )
        cpu0 = _cpu(proc)
        lat, errors, elapsed, gen = _run(
            run_load(base, args.requests, args.clients, args.seed, args.time_limit, args.af)
        )
        cpu1 = _cpu(proc)
        lat1, errors1, _, _ = _run(run_load(base, n1, 1, args.seed + 7, args.time_limit, args.af))
    finally:
        stop_server(server)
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
        "generator_cpu_ms_per_request": round(gen / n * 1e3, 3),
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
        f"p95 {figures['p95_ms']} ms, p99 {figures['p99_ms']} ms, {figures['errors']} errors "
        f"(startup {startup:.1f} s)"
    )
    print(f"  1 client: median {one['median_ms']} ms, p95 {one['p95_ms']} ms ({n1} requests)")
    print(
        f"  CPU per request: server process {figures['server_cpu_ms_per_request']} ms, workers "
        f"{figures['workers_cpu_ms_per_request']} ms, the load generator (this process, same "
        f"machine) {figures['generator_cpu_ms_per_request']} ms; access log: {log_lines} lines"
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
    rps, med1, p99 = figures["requests_per_s"], one["median_ms"], figures["p99_ms"]
    checks = [
        ("errors", len(errors), "", "=", 0, not errors),
        ("throughput", rps, " req/s", "≥", TARGET_RPS, rps >= TARGET_RPS),
        ("1-client median", med1, " ms", "≤", TARGET_MEDIAN_1_MS,
         med1 is not None and med1 <= TARGET_MEDIAN_1_MS),
        ("p99 under load", p99, " ms", "≤", TARGET_P99_MS,
         p99 is not None and p99 <= TARGET_P99_MS),
    ]  # fmt: skip
    for name, value, unit, rel, target, ok in checks:
        print(f"  {name}: {value}{unit} (target {rel} {target:g}) {'ok' if ok else 'MISS'}")
    if errors:
        return 1
    return 1 if args.strict and not all(c[-1] for c in checks) else 0


if __name__ == "__main__":
    raise SystemExit(main())
