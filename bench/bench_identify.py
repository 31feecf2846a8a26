"""Identification of 1e6-sample records: bilatune.identify against scipy's curve_fit.

A free-motion record of the paper's haptic master (the simulator's exact ZOH block, a 1 µm
encoder with white and 1/f noise, 2 % clipped), 1e6 samples at 5 ms, and a step record of
its nanotranslator (1 nm sensor, white noise), 1e6 samples at 0.1 ms. ``identify.master``
and ``identify.stage`` (output-error start, then the noise-weighted fit on the record's DFT
with its intervals) are timed against the generic baseline in the same process:
``scipy.optimize.curve_fit`` of the same ZOH model on the same record, from the same
starting point as in the previous version of this bench (a fair, nearby start). Prints the
medians (wall and this process's CPU), their ratio, and the peak memory of one
identification: tracemalloc (numpy's allocations) and the peak RSS of a fresh process that
loads the record and identifies it (with the RSS it had before the fit). Targets: ≤ 1 s
and ≤ 200 MB. The cantilever is timed on a 1e6-sample thermal record too.
"""

from __future__ import annotations

import os

# One BLAS thread, as the service's workers run (set before numpy is imported): on a shared
# machine a second thread only contends, and the CPU time is then the fit's own.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json
import math
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize, signal

from bench._timing import median_s, verdict
from bilatune import identify
from bilatune.models import Plant
from bilatune.sim.records import Sensor, master_records, stage_records, thermal_records

N = 1_000_000
PAPER = Plant()
STAGE = Plant(te=1e-4)
ROOT = Path(__file__).resolve().parents[1]


def _zoh_position(
    force: np.ndarray, te: float, mv: float, bv: float, x0: float, v0: float
) -> np.ndarray:
    lam = bv / mv
    p = math.exp(-lam * te)
    a = -math.expm1(-lam * te) / lam
    b = (te - a) / lam
    g = signal.lfilter([0.0, a / mv], [1.0, -p], force)
    k = np.arange(force.size)
    x = np.empty(force.size)
    x[0] = 0.0
    np.cumsum(a * g[:-1] + b / mv * force[:-1], out=x[1:])
    return x0 + v0 * (-np.expm1(-lam * te * k)) / lam + x


def _zoh_stage(reference: np.ndarray, te: float, tau1: float, tau2: float) -> np.ndarray:
    p1, p2 = math.exp(-te / tau1), math.exp(-te / tau2)
    s1 = 1.0 - (tau1 * p1 - tau2 * p2) / (tau1 - tau2)
    b2 = (1.0 - p1) * (1.0 - p2) - s1
    return np.asarray(signal.lfilter([0.0, s1, b2], [1.0, -(p1 + p2), p1 * p2], reference))


def _rss_of_a_fresh_process(
    kind: str, arrays: dict[str, np.ndarray], **env: str
) -> tuple[float, float]:
    """(peak RSS, RSS before the fit) in MB of a new interpreter identifying the record
    (after a fit of its first 20,000 samples, which imports what the fit uses), with
    these environment variables."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "record.npz"
        np.savez(path, **arrays)
        code = (
            "import json, sys, numpy as np\n"
            "from bilatune import identify\n"
            "d = dict(np.load(sys.argv[1]))\n"
            # a short fit first: the modules it imports on first use are not the fit's
            f"identify.identify({kind!r}, {{k: v[:20000] for k, v in d.items()}})\n"
            "before = int(open('/proc/self/statm').read().split()[1]) * 4096 / 2**20\n"
            f"identify.identify({kind!r}, d)\n"
            # VmHWM: this process's own peak (ru_maxrss keeps the parent's across exec)
            "status = open('/proc/self/status').read().split('VmHWM:')[1]\n"
            "peak = int(status.split()[0]) / 1024\n"
            "print(json.dumps([peak, before]))\n"
        )
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", **env}
        out = subprocess.run(
            [sys.executable, "-c", code, str(path)],
            capture_output=True,
            text=True,
            check=True,
            env=env,
            cwd=ROOT,
        )
    peak, before = json.loads(out.stdout)
    return float(peak), float(before)


def _compare(
    name: str,
    ours: Callable[[], Any],
    baseline: Callable[[], Any],
    kind: str,
    arrays: dict[str, np.ndarray],
    repeat: int,
) -> None:
    ours_s = median_s(ours, repeat=repeat, warmup=1)
    base_s = median_s(baseline, repeat=repeat, warmup=1)
    ours_cpu = median_s(ours, repeat=repeat, warmup=0, clock=time.process_time)
    base_cpu = median_s(baseline, repeat=repeat, warmup=0, clock=time.process_time)
    tracemalloc.start()
    ours()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss, before = _rss_of_a_fresh_process(kind, arrays)
    # glibc raises its mmap threshold to the largest block freed (up to 32 MB), so the
    # fit's 8-40 MB temporaries then come from the heap, which keeps what was freed: with
    # the threshold fixed they are mapped and unmapped, and the RSS is the live memory.
    rss_m, before_m = _rss_of_a_fresh_process(kind, arrays, MALLOC_MMAP_THRESHOLD_="131072")
    print(f"median identify.{name}, 1e6 samples (wall, {repeat} runs): {verdict(ours_s, 1.0, 's')}")
    print(
        f"median curve_fit (baseline), same record: {base_s:.4g} s; "
        f"ratio curve_fit/ours {base_s / ours_s:.2f}x"
    )
    print(
        f"median CPU of this process: ours {ours_cpu:.4g} s, curve_fit {base_cpu:.4g} s; "
        f"ratio {base_cpu / ours_cpu:.2f}x"
    )
    print(f"peak memory of one identification (tracemalloc): {verdict(peak / 2**20, 200.0, 'MB')}")
    print(
        f"peak RSS of a fresh process identifying it: {rss:.4g} MB, of which {before:.4g} MB "
        f"before the fit; the fit's own: {verdict(rss - before, 200.0, 'MB')}"
    )
    print(
        f"the same with MALLOC_MMAP_THRESHOLD_=131072: {rss_m:.4g} MB, {before_m:.4g} MB "
        f"before; the fit's own: {verdict(rss_m - before_m, 200.0, 'MB')}"
    )


def main() -> None:
    print(f"load average (1 min) at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    sensor = Sensor(white=2e-6, pink=5e-6, quantum=1e-6, clip=0.02)
    t, f, y = master_records(PAPER, N, 1, rng, force=0.002, hold=(20, 120), sensor=sensor)
    t, f, y = t, f[0], y[0]
    print(f"master record: {N} samples made in {time.perf_counter() - t0:.1f} s")

    def ours() -> identify.MasterResult:
        return identify.master(t, f, position=y)

    r = ours()
    print(
        f"identify.master: mv {r.estimates.mv.value:.6g} [{r.estimates.mv.low:.6g}, "
        f"{r.estimates.mv.high:.6g}] kg, bv {r.estimates.bv.value:.6g} "
        f"[{r.estimates.bv.low:.6g}, {r.estimates.bv.high:.6g}] N·s/m"
    )
    use = y < y.max()

    def baseline() -> np.ndarray:
        def model(_: np.ndarray, mv: float, bv: float, x0: float, v0: float) -> np.ndarray:
            return _zoh_position(f, PAPER.te, mv, bv, x0, v0)[use]

        popt, _ = optimize.curve_fit(model, t[use], y[use], p0=[0.3, 0.2, 0.0, 0.0])
        return np.asarray(popt)

    popt = baseline()
    print(
        f"curve_fit: mv {popt[0]:.6g} kg, bv {popt[1]:.6g} N·s/m (no interval of its own "
        "that holds under 1/f noise)"
    )
    _compare("master", ours, baseline, "master", {"t": t, "force": f, "position": y}, 5)

    ts, rs, ys = stage_records(
        STAGE, N, 1, rng, hold=(400, 1600), sensor=Sensor(white=2e-9, quantum=1e-9)
    )
    ts, rs, ys = ts, rs[0], ys[0]

    def ours_stage() -> identify.StageResult:
        return identify.stage(ts, rs, ys)

    s = ours_stage().estimates
    print(
        f"identify.stage: tau1 {s.tau1.value:.6g} [{s.tau1.low:.6g}, {s.tau1.high:.6g}] s, "
        f"tau2 {s.tau2.value:.6g} [{s.tau2.low:.6g}, {s.tau2.high:.6g}] s"
    )

    def baseline_stage() -> np.ndarray:
        def model(_: np.ndarray, tau1: float, tau2: float, k: float, c: float) -> np.ndarray:
            return k * _zoh_stage(rs, STAGE.te, tau1, tau2) + c

        popt, _ = optimize.curve_fit(model, ts, ys, p0=[2e-3, 4e-4, 1.0, 0.0])
        return np.asarray(popt)

    sp = baseline_stage()
    print(f"curve_fit: tau1 {sp[0]:.6g} s, tau2 {sp[1]:.6g} s")
    _compare(
        "stage",
        ours_stage,
        baseline_stage,
        "stage",
        {"t": ts, "reference": rs, "position": ys},
        5,
    )

    tc, zc = thermal_records(2.4, 70e3, 100.0, 280e3, N, 1, rng, background=1e-28)
    ct = median_s(lambda: identify.cantilever(tc, zc[0]), repeat=3, warmup=1)
    print(f"median identify.cantilever, 1e6 samples: {verdict(ct, 1.0, 's')}")


if __name__ == "__main__":
    main()
