"""What the cyclic garbage collector costs a sweep chunk (``solver.sweep.run_chunk``).

The library leaves the collector as the caller set it; this measures, in one process, a
chunk with the collector on, paused around the call (what the library used to do for the
whole process), and on after ``gc.freeze()`` (what the service's workers do once warm).
Each repeat clears the memo and solves distinct cases (af fixed, so every kc is a new s).
"""

from __future__ import annotations

import gc
import statistics
import sys
import time

import numpy as np

from bilatune import solver
from bilatune.solver.options import TuneOptions
from bilatune.solver.sweep import run_chunk

#: The service's chunk between two looks for a cancel (app/workers.py CANCEL_STEP).
CHUNK = 192
REPEAT = 15


def _one(kcs: list[float], opts: TuneOptions, *, paused: bool) -> float:
    solver.clear_cache()
    was = gc.isenabled()
    if paused:
        gc.disable()
    try:
        t0 = time.perf_counter()
        run_chunk(kcs, opts)
        return time.perf_counter() - t0
    finally:
        if was:
            gc.enable()


def main() -> int:
    opts = TuneOptions.build(scaling={"af": 6e6})
    kcs = [float(k) for k in np.geomspace(0.01, 50.0, CHUNK)]
    solver.warmup()
    _one(kcs, opts, paused=False)  # first-call costs out of the way
    modes = {"gc on": {"paused": False}, "gc paused": {"paused": True}}
    times: dict[str, list[float]] = {m: [] for m in modes}
    for _ in range(REPEAT):  # interleaved, so drift of the machine hits both alike
        for m, kw in modes.items():
            times[m].append(_one(kcs, opts, **kw))
    gc.freeze()  # the service worker's choice after its warm-up
    frozen = [_one(kcs, opts, paused=False) for _ in range(REPEAT)]
    gc.unfreeze()
    base = statistics.median(times["gc paused"])
    print(f"run_chunk of {CHUNK} distinct FP cases, median of {REPEAT}:")
    for m, ts in [*times.items(), ("gc on, after gc.freeze()", frozen)]:
        med = statistics.median(ts)
        print(
            f"  {m:26s} {med * 1e3:8.2f} ms  ({med / CHUNK * 1e3:.3f} ms a case)"
            f"  x{med / base:.3f} of paused"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
