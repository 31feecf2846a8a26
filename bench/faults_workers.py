"""Faults the service must ride out, with their figures.

usage: python bench/faults_workers.py

1. A hung worker: one of two workers is stopped (SIGSTOP) under a stream of new-case tunes,
   with the default heartbeat (1 s) and its timeout (5 s), and the default 10 s time limit.
   Printed: when /readyz turns 503 and 200 again, the tunes' median and worst latency and
   their statuses, against the same tunes on the idle service before (the baseline).
2. Deep JSON: the CPU of the nesting check on 1 MiB bodies made to be slow for it, against
   the strict parse of a 1 MiB body that passes it (a kc list), in this process.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import statistics
import tempfile
import time
from typing import Any

from bench._timing import median_s


def _tunes(c: Any, n: int, kc0: float) -> tuple[list[float], list[int]]:
    lat, codes = [], []
    for i in range(n):
        t = time.perf_counter()
        r = c.post("/v1/tune", json={"kc": kc0 + 1e-3 * i, "scaling": {"af": 6e6}})
        lat.append(time.perf_counter() - t)
        codes.append(r.status_code)
    return lat, codes


def hung_worker() -> None:
    from fastapi.testclient import TestClient

    from bilatune.app.main import create_app
    from bilatune.app.settings import Settings

    app = create_app(Settings(workers=2, access_log=False, data_dir=tempfile.mkdtemp()))
    with TestClient(app, raise_server_exceptions=False) as c:
        while c.get("/readyz").status_code != 200:
            time.sleep(0.05)
        base, _ = _tunes(c, 200, 0.1)
        pool = app.state.pool
        pid = pool.pids()[0]
        t0 = time.monotonic()
        os.kill(pid, signal.SIGSTOP)
        t503 = t200 = None
        lat: list[float] = []
        codes: list[int] = []
        kc = 1.0
        while t200 is None and time.monotonic() - t0 < 120:
            status = c.get("/readyz").status_code
            now = time.monotonic() - t0
            if status == 503 and t503 is None:
                t503 = now
            elif status == 200 and t503 is not None:
                t200 = now
            more, got = _tunes(c, 1, kc)
            kc += 1e-3
            lat += more
            codes += got
        with contextlib.suppress(ProcessLookupError):  # replaced: killed, so gone
            os.kill(pid, signal.SIGCONT)
    print("a worker of two stopped (SIGSTOP), heartbeat 1 s, timeout 5 s, time limit 10 s:")
    print(f"  /readyz 503 at {t503:.2f} s, 200 again at {t200:.2f} s (replacement warm)")
    print(
        f"  {len(lat)} tunes meanwhile: median {statistics.median(lat) * 1e3:.2f} ms, worst "
        f"{max(lat) * 1e3:.0f} ms, statuses {sorted(set(codes))}, restarts {pool.restarts}"
    )
    print(f"  baseline (idle, before): median {statistics.median(base) * 1e3:.2f} ms")


def deep_json() -> None:
    from bilatune.app.routes.common import json_depth, parse_json

    legit = json.dumps({"kc": [2.4 + i * 1e-6 for i in range(60_000)]}).encode()[: 1 << 20]
    legit = legit[: legit.rindex(b",")] + b"]}"
    bodies = {
        "1 MiB of '['": b"[" * (1 << 20),
        "1 MiB of '[],'": b"[" + b"[]," * 349_525 + b"[]]",
        '1 MiB unclosed string of \\"': b"[" * 40 + b'"' + b'\\"' * (1 << 19),
    }

    def cpu(fn: Any, n: int = 15) -> float:
        return median_s(fn, repeat=n, warmup=0, clock=time.process_time)

    reference = cpu(lambda: parse_json(legit, 32))
    print("nesting check before the parse (CPU, medians, this process):")
    print(f"  strict parse of a 1 MiB kc list (the baseline)  {reference * 1e3:7.2f} ms")
    for name, body in bodies.items():
        t = cpu(lambda body=body: json_depth(body, 32))
        print(f"  check of {name:32s}  {t * 1e3:7.2f} ms  ({t / reference:.2f}x)")


def main() -> int:
    deep_json()
    hung_worker()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
