"""Benchmark of sim/: a 20 s approach-retract at Te = 5 ms (target <= 50 ms).

Timed end to end (``sim.approach_retract``: the loop, the interaction, the controller, the
verdict) for FP with the gains tune returns and for DFF, both on the paper's default
experiment. The baseline, in this process: python-control's ``forced_response`` of the linear
loop (``sim.linear_loop``: the same devices, controller and environment, no pull-in, no
adhesion, no operator logic, no verdict) over the same 4,001 samples.
"""

from __future__ import annotations

import control
import numpy as np

from bench._timing import median_s, verdict
from bilatune import sim, solver
from bilatune.models import PAPER_PLANT

DURATION = 20.0  # s
TARGET_MS = 50.0


def main() -> None:
    """Print the medians, the target and the ratio to python-control's linear simulation."""
    te = PAPER_PLANT.te
    d = solver.tune(2.4).to_dict()
    g, s = d["gains"], d["scaling"]
    fp = sim.FPController(g["kfp"], g["bfp"], g["gn"], s["af"], s["ad"], te)
    dff = sim.DFFController(0.12e6, 0.05e6, te)
    exp = {"duration": DURATION}
    t_fp = median_s(lambda: sim.approach_retract(fp, 2.4, experiment=exp), repeat=30, warmup=2)
    t_dff = median_s(lambda: sim.approach_retract(dff, 2.4, experiment=exp), repeat=30, warmup=2)
    loop = sim.linear_loop(fp, 2.4, PAPER_PLANT)
    t = np.arange(round(DURATION / te) + 1) * te
    u = np.full(t.size, -0.1)
    t_pc = median_s(lambda: control.forced_response(loop, T=t, U=u), repeat=30, warmup=2)
    n = t.size
    print(
        f"sim.approach_retract, FP, {DURATION:g} s at te = {te * 1e3:g} ms ({n} samples):",
        verdict(t_fp * 1e3, TARGET_MS, "ms"),
    )
    print("sim.approach_retract, DFF, same:", verdict(t_dff * 1e3, TARGET_MS, "ms"))
    print(
        f"  (python-control forced_response of the linear loop, same samples: "
        f"{t_pc * 1e3:.1f} ms; approach_retract FP = {t_fp / t_pc:.2f}x that, "
        f"{t_fp / n * 1e6:.2f} us per sample)"
    )


if __name__ == "__main__":
    main()
