"""Reference numbers of the paper and an independent certificate built on models/ only."""

from __future__ import annotations

import numpy as np

from bilatune import models

#: The paper's FP case (Section 4.5): kc = 2.4 N/m, Ad = 0.05e6, Af = 6e6.
KC_PAPER = 2.4
AF_PAPER = 6e6
AD_PAPER = 0.05e6
KFP_PAPER, BFP_PAPER, GN_PAPER = 100.0, 2.0, 48.0
#: Llewellyn fails first just below 35 rad/s for the paper's hand-tuned gains (Fig. 14).
WC_PAPER = 34.834


def certified_by_models(
    af: float,
    ad: float,
    kfp: float,
    bfp: float,
    gn: float,
    w_min: float,
    w_max: float,
    n: int = 12_000,
    plant: models.Plant | None = None,
) -> bool:
    """Llewellyn C1, C2, C3 >= 0 on a dense log grid, computed by models.llewellyn."""
    w = np.geomspace(w_min, w_max, n)
    c1, c2, c3 = models.llewellyn(af, ad, kfp, bfp, gn, w, plant)
    return bool(np.all(c1 >= 0) and np.all(c2 >= 0) and np.all(c3 >= 0))
