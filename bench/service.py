"""The service as a lab shares it: the README's figures, on a real ``bilatune serve``.

usage: python bench/service.py [--quick]

Starts ``python -m bilatune serve`` on loopback (2 workers, access log to a file), then:

1. a 10,000-kc sweep job of a wide band (new cases) while one client sends new-case
   /v1/tune one after another: the tunes' p95 and 503s, against the same tunes on the idle
   service (the baseline, same run); the job's time, and its results against the synchronous
   sweep of the same request (largest relative difference of the gains);
2. DELETE of a running job, then a tune: the time from the DELETE to the tune's answer;
   four synchronous sweeps abandoned by their clients, then a tune: its time;
3. 150 connections that send a sweep and never read: the server process's RSS at start,
   at its peak, and once they are closed;
4. a body that stops after 11 of 100 bytes: the time to its 408 (body timeout 2 s); 200
   connections that send half their headers: a tune's median beside them, against the
   median without them (same run).

Only loopback, bounded in count and time; each phase prints its figures and targets.
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import socket
import statistics
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import psutil

from tests.live import LiveServer

ROOT = Path(__file__).resolve().parent.parent
BAND = {"w_min": 0.001, "w_max": 300.0, "points": 400}  # a wide band: each case costs more
BODY_TIMEOUT = 2.0
WRITE_TIMEOUT = 5.0


class Service(LiveServer):
    """``bilatune serve`` on a free loopback port (2 workers, its log in ``tmp``); ``env``
    overrides its settings."""

    def __init__(self, tmp: Path, **env: str) -> None:
        self.data_dir = tmp / "data"
        self.log = open(tmp / "server.log", "wb")  # noqa: SIM115 - closed in stop()
        settings = {
            "BILATUNE_SYNC_SWEEP_MAX": "10000",
            "BILATUNE_SWEEP_TIME_LIMIT": "600",
            "BILATUNE_BODY_TIMEOUT": str(BODY_TIMEOUT),
            "BILATUNE_WRITE_TIMEOUT": str(WRITE_TIMEOUT),
            **env,
        }
        super().__init__(data=self.data_dir, stderr=self.log, ready_timeout=300, **settings)
        self.ps = psutil.Process(self.proc.pid)
        self.http = httpx.Client(base_url=self.base, timeout=60)

    def rss_mb(self) -> float:
        return float(self.ps.memory_info().rss) / 2**20

    def busy_bulk(self) -> float:
        for line in self.http.get("/metrics").text.splitlines():
            if line.startswith('bilatune_workers{state="busy_bulk"}'):
                return float(line.split()[-1])
        return 0.0

    def stop(self, sig: int = signal.SIGINT, grace: float = 60.0) -> None:
        self.http.close()
        super().stop(sig, grace)
        self.log.close()


def _until(cond: Any, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise RuntimeError(f"{what}: not within {timeout:g} s")
        time.sleep(0.01)


def _tunes(svc: Service, n: int, seed: int) -> tuple[list[float], int]:
    rng = random.Random(seed)
    times, busy = [], 0
    for _ in range(n):
        kc = 10 ** rng.uniform(-2, 1.69897)
        t = time.perf_counter()
        r = svc.http.post("/v1/tune", json={"kc": kc, "scaling": {"af": 6e6}})
        times.append(time.perf_counter() - t)
        busy += r.status_code == 503
        assert r.status_code in (200, 503), r.text[:200]
    return times, busy


def _p(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[int(q * (len(s) - 1))]


def _raw_post(
    port: int, path: str, body: dict[str, Any], rcvbuf: int | None = None
) -> socket.socket:
    sock = socket.socket()
    if rcvbuf:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    sock.connect(("127.0.0.1", port))
    data = json.dumps(body).encode()
    sock.sendall(
        f"POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(data)}\r\n\r\n".encode()
        + data
    )
    return sock


def _timeless(item: dict[str, Any]) -> dict[str, Any]:
    """An item without its time (how long a solve took is never the same twice)."""
    solver = {k: v for k, v in (item.get("solver") or {}).items() if k != "time_ms"}
    return {**item, "solver": solver}


def phase_job(svc: Service, quick: bool) -> None:
    n = 2000 if quick else 10_000
    request = {"kc": {"min": 0.01, "max": 50, "num": n}, "scaling": {"af": 6e6}, "band": BAND}
    base, _ = _tunes(svc, 200, 1)
    t0 = time.monotonic()
    job = svc.http.post("/v1/sweeps", json=request).json()
    times, busy = [], 0
    while svc.http.get(f"/v1/sweeps/{job['id']}").json()["status"] != "done":
        t, b = _tunes(svc, 20, len(times) + 2)
        times += t
        busy += b
    job_s = time.monotonic() - t0
    items = [
        json.loads(x)
        for x in svc.http.get(f"/v1/sweeps/{job['id']}/results").text.splitlines()
        if x.strip()
    ]
    sync = svc.http.post("/v1/sweep", json=request, timeout=600).json()["results"]
    worst, same, whole = 0.0, 0, 0
    for a, b in zip(items, sync, strict=True):
        assert a["kc"] == b["kc"] and a["status"] == b["status"]
        same += {k: v for k, v in a.items() if k != "solver"} == {
            k: v for k, v in b.items() if k != "solver"
        }
        whole += _timeless(a) == _timeless(b)
        for k, v in (a.get("gains") or {}).items():
            ref = (b.get("gains") or {})[k]
            if ref:
                worst = max(worst, abs(v - ref) / abs(ref))
    print(
        f"1. job of {n} kc (wide band, new cases): {job_s:.1f} s; {len(times)} tunes during "
        f"it: median {statistics.median(times) * 1e3:.2f} ms, p95 {_p(times, 0.95) * 1e3:.2f} ms, "
        f"{busy} x 503 (target p95 <= 100 ms, no 503: "
        f"{'ok' if _p(times, 0.95) <= 0.1 and not busy else 'MISS'}); idle baseline: "
        f"median {statistics.median(base) * 1e3:.2f} ms, p95 {_p(base, 0.95) * 1e3:.2f} ms"
    )
    print(
        f"   results against the synchronous sweep: {len(items)} items, {same} identical "
        f"but for `solver`, {whole} with `solver` too (its time aside; target all), largest "
        f"relative difference of the gains {worst:.2g}"
    )


def phase_cancel(svc: Service) -> None:
    long = {"kc": {"min": 0.01, "max": 50, "num": 10000}, "scaling": {"af": 5e6}, "band": BAND}
    job = svc.http.post("/v1/sweeps", json=long).json()
    _until(
        lambda: svc.http.get(f"/v1/sweeps/{job['id']}").json()["progress"]["done"] > 0, 60, "job"
    )
    t0 = time.perf_counter()
    svc.http.delete(f"/v1/sweeps/{job['id']}")
    r = svc.http.post("/v1/tune", json={"kc": 3.3, "scaling": {"af": 5e6}})
    cancel = time.perf_counter() - t0
    assert r.status_code == 200
    socks = []
    for i in range(4):
        body = {"kc": {"min": 0.01, "max": 50, "num": 2000}, "scaling": {"af": 4e6 + i}}
        socks.append(_raw_post(svc.port, "/v1/sweep", body))
    _until(lambda: svc.busy_bulk() >= 1, 30, "the sweeps")
    for s in socks:
        s.close()
    t0 = time.perf_counter()
    r = svc.http.post("/v1/tune", json={"kc": 4.4, "scaling": {"af": 5e6}})
    abandoned = time.perf_counter() - t0
    assert r.status_code == 200
    _until(lambda: svc.busy_bulk() == 0, 30, "the abandoned sweeps' stop")
    print(
        f"2. DELETE of a running job, then a tune: {cancel * 1e3:.1f} ms; four abandoned "
        f"synchronous sweeps, then a tune: {abandoned * 1e3:.1f} ms (target <= 1 s: "
        f"{'ok' if cancel <= 1 and abandoned <= 1 else 'MISS'})"
    )


def phase_memory(svc: Service, quick: bool) -> None:
    n = 30 if quick else 150
    start = svc.rss_mb()
    body = {"kc": {"min": 0.01, "max": 50, "num": 10000}}  # the paper's scaling: fast, ~10 MB
    socks = [_raw_post(svc.port, "/v1/sweep", body, rcvbuf=4096) for _ in range(n)]
    peak = start
    t0 = time.monotonic()
    while time.monotonic() - t0 < WRITE_TIMEOUT + 20:
        peak = max(peak, svc.rss_mb())
        if svc.busy_bulk() == 0 and time.monotonic() - t0 > WRITE_TIMEOUT + 2:
            break
        time.sleep(0.2)
    for s in socks:
        s.close()
    _until(lambda: svc.busy_bulk() == 0, 60, "the stalled sweeps' end")
    t_closed = time.monotonic()
    end = svc.rss_mb()
    while end - start > 50 and time.monotonic() - t_closed < 15:  # the server trims every 2 s
        time.sleep(0.2)
        end = svc.rss_mb()
    print(
        f"3. {n} connections that send a 10,000-kc sweep and never read: server RSS "
        f"{start:.0f} MB at start, {peak:.0f} MB at peak (+{peak - start:.0f}), {end:.0f} MB "
        f"{time.monotonic() - t_closed:.1f} s after they closed (+{end - start:.0f}) "
        f"(targets +150, +50: "
        f"{'ok' if peak - start <= 150 and end - start <= 50 else 'MISS'})"
    )


def phase_timeouts(svc: Service) -> None:
    sock = socket.create_connection(("127.0.0.1", svc.port))
    t0 = time.perf_counter()
    sock.sendall(
        b"POST /v1/tune HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Content-Length: 100\r\n\r\n" + b'{"kc": 2.4,'
    )
    head = sock.recv(4096)
    t408 = time.perf_counter() - t0
    sock.close()
    status = int(head.split()[1]) if head else 0

    def medians() -> float:
        times = []
        for i in range(100):
            t = time.perf_counter()
            svc.http.post("/v1/tune", json={"kc": 2.4 + i % 7})
            times.append(time.perf_counter() - t)
        return statistics.median(times)

    alone = medians()
    slow = []
    for _ in range(200):
        s = socket.create_connection(("127.0.0.1", svc.port))
        s.sendall(b"POST /v1/tune HTTP/1.1\r\nHost: x\r\n")
        slow.append(s)
    beside = medians()
    for s in slow:
        s.close()
    print(
        f"4. truncated body: {status} after {t408:.2f} s (body timeout {BODY_TIMEOUT:g} s); a "
        f"tune's median beside 200 slow-header connections {beside * 1e3:.2f} ms, alone "
        f"{alone * 1e3:.2f} ms: +{(beside - alone) * 1e3:.2f} ms (target <= 50 ms: "
        f"{'ok' if status == 408 and beside - alone <= 0.05 else 'MISS'})"
    )


#: A phase of a bench: it runs on the service, ``quick`` or not.
Phase = Callable[[Service, bool], None]


def run_phases(
    doc: str, name: str, phases: dict[str, Phase], argv: list[str] | None, **env: str
) -> Path:
    """Parse ``--quick`` and ``--phases``, start a ``Service`` (``env``: its settings), run the
    phases chosen (keyed "1", "2", ...) and stop it; the temporary directory it used."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="a smaller load, shorter phases")
    p.add_argument("--phases", default="".join(phases), help="which phases to run (default: all)")
    args = p.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix=f"bilatune-{name}-"))
    svc = Service(tmp, **env)
    try:
        for key, phase in phases.items():
            if key in args.phases:
                phase(svc, args.quick)
    finally:
        svc.stop()
    return tmp


def main(argv: list[str] | None = None) -> int:
    phases: dict[str, Phase] = {
        "1": phase_job,
        "2": lambda svc, quick: phase_cancel(svc),
        "3": phase_memory,
        "4": lambda svc, quick: phase_timeouts(svc),
    }
    tmp = run_phases(__doc__ or "", "service", phases, argv)
    casadi = sum(b"CasADi" in line for line in (tmp / "server.log").open("rb"))
    print(f"   server log: {casadi} CasADi lines (target 0)")
    return 0


if __name__ == "__main__":
    threading.excepthook = lambda a: None
    raise SystemExit(main())
