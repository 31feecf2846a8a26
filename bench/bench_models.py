"""Benchmark of models/: llewellyn on 400 frequencies and first_failure on the paper's gains."""

from __future__ import annotations

import numpy as np

from bench._timing import median_s, verdict
from bilatune import models


def main() -> None:
    """Print medians with their targets (issue: llewellyn ≤ 50 µs, first_failure ≤ 5 ms)."""
    w = np.geomspace(0.01, 35.0, 400)
    af, ad, kfp, bfp, gn = 6e6, 5e4, 100.0, 2.0, 48.0
    t_l = median_s(lambda: models.llewellyn(af, ad, kfp, bfp, gn, w), repeat=2000)
    t_f = median_s(lambda: models.first_failure(af, ad, kfp, bfp, gn), repeat=300)
    # Baseline in the same process: one complex numpy multiply on 400 points, for noise scale.
    z = np.exp(1j * w)
    t_0 = median_s(lambda: z * z, repeat=2000)
    print("models.llewellyn, 400 frequencies:", verdict(t_l * 1e6, 50, "us"))
    print("models.first_failure, paper gains:", verdict(t_f * 1e3, 5, "ms"))
    print(
        f"  (one 400-point complex multiply here: {t_0 * 1e6:.2f} us; llewellyn = "
        f"{t_l / t_0:.0f}x that)"
    )


if __name__ == "__main__":
    main()
