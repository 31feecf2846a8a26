"""Benchmark of models/: the exact Llewellyn certificate, its accuracy and its speed.

Printed:

- w_c of the paper's gains (Af 6e6, Ad 5e4, Kfp 100, Bfp 2, Gn 48) and of Fig. 16's two
  other cantilevers, against an independent 60-digit root of the complex admittance
  formulas (mpmath, bisection): the relative errors (target ≤ 1e-10);
- agreement of the certificate with a dense grid (4,000 points) on 1,000 random plants;
- medians: models.llewellyn on 400 frequencies, first_failure, one certificate, and a batch
  of 1,000 certificates (per case), with a 400-point complex multiply as the noise scale.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np

from bench._timing import median_s, verdict
from bilatune import models
from tests.mp_reference import mp_root

AD = 5e4
PAPER = [
    ("kc 2.4 (Af 6e6, Kfp 100, Bfp 2, Gn 48)", 6e6, 100.0, 2.0, 48.0),
    ("kc 0.05 (Af 200e6, Kfp 100, Bfp 1.2, Gn 2329)", 200e6, 100.0, 1.2, 2329.0),
    ("kc 48 (Af 0.2e6, Kfp 100, Bfp 1.5, Gn 1.98)", 0.2e6, 100.0, 1.5, 1.98),
]


def accuracy() -> None:
    p = models.PAPER_PLANT
    for label, af, kfp, bfp, gn in PAPER:
        wc = models.first_failure(af, AD, kfp, bfp, gn, w_min=0.01)
        assert wc is not None
        with mp.workdps(60):
            ref = mp_root(af, AD, kfp, bfp, gn, p, wc, 3, steps=90)
            err = float(abs(mp.mpf(wc) - ref) / ref)
        print(
            f"w_c {label}: {wc!r} rad/s, 60-digit root {mp.nstr(ref, 17)}:",
            verdict(err, 1e-10, "relative error"),
        )
    rng = np.random.default_rng(8)
    agree = thinner = 0
    for _ in range(1000):
        pl = models.Plant(
            mv=10 ** rng.uniform(-1.5, 0.5),
            bv=10 ** rng.uniform(-2, 0.5),
            te=10 ** rng.uniform(-4, -2),
        )
        kfp, bfp, g = 10 ** rng.uniform(0, 4), 10 ** rng.uniform(-2, 2), 10 ** rng.uniform(-4, 2)
        w_max = pl.nyquist * rng.uniform(0.05, 0.95)
        cert = models.llewellyn_certificate(kfp, bfp, g, pl, w_min=0.01, w_max=w_max)
        w = np.geomspace(0.01, w_max, 4000)
        grid_ok = bool(
            np.all(np.minimum.reduce(models.llewellyn_normalized(kfp, bfp, g, w, pl)) >= 0)
        )
        if grid_ok == cert.certified:
            agree += 1
        elif grid_ok and not cert.certified:
            thinner += 1  # a failure between two grid points: the grid misses it
    print(
        f"certificate vs a 4,000-point grid on 1,000 random plants: {agree} agree, "
        f"{thinner} failures thinner than the grid's spacing, {1000 - agree - thinner} other"
    )


def speed() -> None:
    w = np.geomspace(0.01, 35.0, 400)
    af, kfp, bfp, gn = 6e6, 100.0, 2.0, 48.0
    g = gn * AD / af
    t_l = median_s(lambda: models.llewellyn(af, AD, kfp, bfp, gn, w), repeat=2000)
    t_f = median_s(lambda: models.first_failure(af, AD, kfp, bfp, gn), repeat=2000)
    t_c = median_s(
        lambda: models.llewellyn_certificate(kfp, bfp, g, w_min=0.01, w_max=35.0), repeat=2000
    )
    rng = np.random.default_rng(0)
    k, b, gg = (
        10 ** rng.uniform(0, 4, 1000),
        10 ** rng.uniform(-1, 1, 1000),
        10 ** rng.uniform(-3, 1, 1000),
    )
    t_b = median_s(
        lambda: models.llewellyn_certificates(k, b, gg, w_min=0.01, w_max=35.0), repeat=20
    )
    z = np.exp(1j * w)
    t_0 = median_s(lambda: z * z, repeat=2000)
    print("models.llewellyn, 400 frequencies:", verdict(t_l * 1e6, 50, "us"))
    print("models.first_failure, paper gains (exact, up to pi/Te):", verdict(t_f * 1e6, 100, "us"))
    print(f"models.llewellyn_certificate, one case: {t_c * 1e6:.3g} us")
    print(f"models.llewellyn_certificates, 1,000 cases: {t_b * 1e6 / 1000:.3g} us per case")
    print(f"  (one 400-point complex multiply here: {t_0 * 1e6:.2f} us)")


def main() -> None:
    """Accuracy first (the certificate's figures), then speed."""
    accuracy()
    speed()


if __name__ == "__main__":
    main()
