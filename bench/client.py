"""bilatune.connect against a live local service, beside the library in the same process.

Starts ``python -m bilatune serve`` (2 solver workers) on a free loopback port and times, with
every request a new case (af fixed, kc varied), the library's ``tune`` and ``sweep`` against
the client's: a tune's round trip (median), a 1,000-kc sweep (median of 3, each on its own
grid), and the first result of a 10,000-kc job (the results are streamed as they are done).
The machine's 2 cores are shared with other work: absolute times drift, the ratios hold.
"""

from __future__ import annotations

import statistics
import sys
import time

import bilatune
from bilatune import solver
from tests.live import LiveServer

AF = 6e6


def _median_each(fn: object, args: list[float]) -> float:
    times = []
    for a in args:
        t0 = time.perf_counter()
        fn(a)  # type: ignore[operator]
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> int:
    server = LiveServer(BILATUNE_ACCESS_LOG="false")
    try:
        rig = bilatune.connect(server.url)
        bilatune.warmup()
        rig.tune(2.4)  # a first connection
        n = 100
        kcs = [0.05 * 1.05**i for i in range(2 * n)]  # new cases, none twice
        local = _median_each(lambda k: bilatune.tune(k, scaling={"af": AF}), kcs[0::2])
        remote = _median_each(lambda k: rig.tune(k, scaling={"af": AF}), kcs[1::2])
        print(
            f"tune, new case: library {local * 1e3:.2f} ms, connect {remote * 1e3:.2f} ms "
            f"(median of {n}; {remote / local:.2f}x)"
        )

        walls: dict[str, list[float]] = {"library": [], "connect": []}
        for i in range(3):
            grid = solver.KcRange(0.01 * (1 + 1e-3 * (2 * i)), 50.0, 1000)
            t0 = time.perf_counter()
            a = bilatune.sweep(solver.kc_values(grid), scaling={"af": AF})
            walls["library"].append(time.perf_counter() - t0)
            grid = solver.KcRange(0.01 * (1 + 1e-3 * (2 * i + 1)), 50.0, 1000)
            t0 = time.perf_counter()
            b = rig.sweep(grid, scaling={"af": AF})
            walls["connect"].append(time.perf_counter() - t0)
            assert len(a) == len(b) == 1000
        lib, con = (statistics.median(walls[k]) for k in ("library", "connect"))
        print(
            f"1,000-kc sweep (af 6e6): library serial {lib:.2f} s, connect job {con:.2f} s "
            f"(median of 3; {con / lib:.2f}x; the service's job runs on its sweep share, "
            "1 of its 2 workers)"
        )

        t0 = time.perf_counter()
        it = rig.iter_sweep({"min": 0.011, "max": 50.0, "num": 10000}, scaling={"af": AF})
        next(it)
        first = time.perf_counter() - t0
        it.close()  # cancels the job
        print(f"10,000-kc job: first result after {first:.2f} s (then cancelled)")
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
