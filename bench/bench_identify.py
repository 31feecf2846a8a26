"""Identification of a 1e6-sample record: bilatune.identify against scipy's curve_fit.

A free-motion record of the paper's haptic master (the simulator's exact ZOH block, a 1 µm
encoder with white and 1/f noise, 2 % clipped), 1e6 samples at 5 ms. ``identify.master``
(output-error variable projection, then the noise-weighted fit with its intervals) is timed
against the generic baseline: ``scipy.optimize.curve_fit`` of the same ZOH model (Mv, Bv, x0,
v0) on the same record, from the same starting point. Prints medians, their ratio and the
peak memory (tracemalloc) of one identification; targets: ≤ 1 s and ≤ 200 MB. The stage and
the cantilever are timed on 1e6-sample records too.
"""

from __future__ import annotations

import math
import os
import time
import tracemalloc

import numpy as np
from scipy import optimize, signal

from bench._timing import median_s, verdict
from bilatune import identify
from bilatune.models import Plant
from bilatune.sim.records import Sensor, master_records, stage_records, thermal_records

N = 1_000_000
PAPER = Plant()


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


def main() -> None:
    print(f"load average (1 min) at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    sensor = Sensor(white=2e-6, pink=5e-6, quantum=1e-6, clip=0.02)
    t, f, y = master_records(PAPER, N, 1, rng, force=0.002, hold=(20, 120), sensor=sensor)
    t, f, y = t, f[0], y[0]
    print(f"record: {N} samples made in {time.perf_counter() - t0:.1f} s")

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
    ours_s = median_s(ours, repeat=5, warmup=1)
    base_s = median_s(baseline, repeat=5, warmup=1)
    tracemalloc.start()
    ours()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"median identify.master, 1e6 samples: {verdict(ours_s, 1.0, 's')}")
    print(f"median curve_fit (baseline), same record: {base_s:.4g} s; ratio {base_s / ours_s:.2f}x")
    print(f"peak memory of one identification (tracemalloc): {verdict(peak / 2**20, 200.0, 'MB')}")

    ts, rs, ys = stage_records(
        Plant(te=1e-4), N, 1, rng, hold=(400, 1600), sensor=Sensor(white=2e-9, quantum=1e-9)
    )
    st = median_s(lambda: identify.stage(ts, rs[0], ys[0]), repeat=3, warmup=1)
    print(f"median identify.stage, 1e6 samples: {verdict(st, 1.0, 's')}")
    tc, zc = thermal_records(2.4, 70e3, 100.0, 280e3, N, 1, rng, background=1e-28)
    ct = median_s(lambda: identify.cantilever(tc, zc[0]), repeat=3, warmup=1)
    print(f"median identify.cantilever, 1e6 samples: {verdict(ct, 1.0, 's')}")


if __name__ == "__main__":
    main()
