"""The job store under faults, on a real ``bilatune serve``: the figures of issue 18.

usage: python bench/faults.py [--quick] [--phases 12]

Starts ``python -m bilatune serve`` on loopback (2 workers), then:

1. a 10,000-kc job's results asked for by 100 clients that read nothing: the server's RSS
   before, at its peak and after they close, and new-case tunes beside them (median, p95,
   max) against the same tunes on the idle service (same run);
2. a second process holds the store's write lock (``BEGIN EXCLUSIVE``) for 12 s: the tunes
   sent one after another meanwhile (count, median, max), ``POST /v1/sweeps`` (its status,
   Retry-After and time: the busy timeout), a job's status read meanwhile, and a
   ``POST /v1/sweeps`` once the lock is gone; the baseline: the same tunes for as long
   before the lock.

Only loopback, bounded in count and time; each phase prints its figures and targets.
"""

from __future__ import annotations

import select
import socket
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

from bench.service import Phase, Service, _p, _tunes, _until, run_phases

BIG = {"kc": {"min": 0.01, "max": 50, "num": 10000}, "scaling": {"af": 6e6}}
LOCK_S = 12.0
#: A tune beside the faults takes at most this (s): its p99 is held to it (the 2 shared
#: cores give any run a few slow outliers, alone too: the max is printed beside).
TARGET = 0.05
_HOLD = """
import sqlite3, sys, time
db = sqlite3.connect(sys.argv[1], isolation_level=None)
db.execute("BEGIN EXCLUSIVE")
print("locked", flush=True)
time.sleep(float(sys.argv[2]))
db.execute("COMMIT")
"""


def _ms(values: list[float]) -> str:
    slow = sum(v > TARGET for v in values)
    return (
        f"median {statistics.median(values) * 1e3:.2f} ms, p99 {_p(values, 0.99) * 1e3:.2f} ms, "
        f"max {max(values) * 1e3:.2f} ms, {slow} of {len(values)} over {TARGET * 1e3:g} ms"
    )


def _for(svc: Service, seconds: float, seed: int) -> list[float]:
    """New-case tunes one after another for ``seconds``."""
    out: list[float] = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        times, _ = _tunes(svc, 10, seed=seed)
        out += times
        seed += 1
    return out


def _job_done(svc: Service, body: dict[str, Any]) -> str:
    job = svc.http.post("/v1/sweeps", json=body).json()
    _until(
        lambda: svc.http.get(f"/v1/sweeps/{job['id']}").json()["status"] == "done",
        600,
        "the job",
    )
    return str(job["id"])


def phase_unread(svc: Service, n: int) -> None:
    job = _job_done(svc, BIG)
    size = len(svc.http.get(f"/v1/sweeps/{job}/results").content) / 2**20
    alone, _ = _tunes(svc, 200, seed=1)
    before = svc.rss_mb()
    request = f"GET /v1/sweeps/{job}/results HTTP/1.1\r\nHost: x\r\n\r\n".encode()
    socks = []
    for _ in range(n):
        k = socket.socket()
        k.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        k.connect(("127.0.0.1", svc.port))
        k.sendall(request)
        socks.append(k)
    waiting = list(socks)
    while waiting:  # every response has started
        ready, _, _ = select.select(waiting, [], [], 5.0)
        waiting = [k for k in waiting if k not in ready]
    peak = svc.rss_mb()
    beside: list[float] = []
    for seed in range(2, 12):
        times, _ = _tunes(svc, 20, seed=seed)
        beside += times
        peak = max(peak, svc.rss_mb())
    for k in socks:
        k.close()
    _until(lambda: svc.http.get("/healthz").status_code == 200, 10, "the server")
    after = svc.rss_mb()
    rise = peak - before
    worst = _p(beside, 0.99)
    print(
        f"1. {n} unread downloads of a 10,000-kc job's results ({size:.1f} MB each): server "
        f"RSS {before:.0f} -> {peak:.0f} MB at the peak (+{rise:.0f}; target <= 100: "
        f"{'ok' if rise <= 100 else 'MISS'}), {after:.0f} MB once they closed; tunes beside "
        f"them: {_ms(beside)} (target p99 <= 50 ms: {'ok' if worst <= TARGET else 'MISS'}); "
        f"alone: {_ms(alone)}"
    )


def phase_lock(svc: Service, hold: float) -> None:
    before = _job_done(svc, {"kc": [2.4]})
    alone = _for(svc, hold, seed=1000)
    db = svc.data_dir / "jobs.sqlite3"
    locker = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(db), str(hold)], stdout=subprocess.PIPE, text=True
    )
    assert locker.stdout is not None and locker.stdout.readline().strip() == "locked"
    t_lock = time.monotonic()
    out: dict[str, Any] = {}

    def post() -> None:
        t = time.perf_counter()
        r = svc.http.post("/v1/sweeps", json={"kc": [2.4]})
        out.update(status=r.status_code, retry=r.headers.get("retry-after"))
        out["s"] = time.perf_counter() - t

    thread = threading.Thread(target=post)
    thread.start()
    status = svc.http.get(f"/v1/sweeps/{before}").status_code
    during: list[float] = []
    seed = 5000
    while locker.poll() is None:
        times, _ = _tunes(svc, 10, seed=seed)
        during += times
        seed += 1
    held = time.monotonic() - t_lock
    thread.join(60)
    after = svc.http.post("/v1/sweeps", json={"kc": [2.4]}).status_code
    ok = out.get("status") == 503 and _p(during, 0.99) <= TARGET
    print(
        f"2. the store's write lock held {held:.1f} s by another process: {len(during)} tunes "
        f"meanwhile, {_ms(during)} (alone: {_ms(alone)}); POST /v1/sweeps: {out.get('status')} "
        f"with Retry-After {out.get('retry')} s after {out.get('s', 0):.2f} s; a job's status "
        f"meanwhile: {status}; POST /v1/sweeps after the lock: {after} (target: tunes p99 "
        f"<= 50 ms and a 503: {'ok' if ok else 'MISS'})"
    )


def main(argv: list[str] | None = None) -> int:
    phases: dict[str, Phase] = {
        "1": lambda svc, quick: phase_unread(svc, 20 if quick else 100),
        "2": lambda svc, quick: phase_lock(svc, 3.0 if quick else LOCK_S),
    }
    run_phases(__doc__ or "", "faults", phases, argv, BILATUNE_WRITE_TIMEOUT="120")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
