"""The sampled DFF bound over a box: proven below every plant's γs, attained at a plant."""

from __future__ import annotations

import numpy as np
import pytest

from bilatune import models, solver
from bilatune.models.dff_robust import dff_gamma_sampled_robust

PLANT = models.Plant()
NAMES = ("mv", "bv", "tau1", "tau2", "te")


def _box(rel: float, te_rel: float) -> dict[str, tuple[float, float]]:
    out = {n: (getattr(PLANT, n) * (1 - rel), getattr(PLANT, n) * (1 + rel)) for n in NAMES}
    out["te"] = (PLANT.te * (1 - te_rel), PLANT.te * (1 + te_rel))
    return out


@pytest.mark.parametrize("loop_delay", [0, 2])
@pytest.mark.parametrize(("rel", "te_rel"), [(0.0, 0.0), (0.05, 0.01), (0.2, 0.02)])
def test_lower_bound_is_below_every_plant_and_attained(
    loop_delay: int, rel: float, te_rel: float
) -> None:
    box = _box(rel, te_rel)
    r = dff_gamma_sampled_robust(PLANT, box, loop_delay)
    rng = np.random.default_rng(7)
    lo = np.array([box[n][0] for n in NAMES])
    hi = np.array([box[n][1] for n in NAMES])
    corners = [[(lo, hi)[(i >> j) & 1][j] for j in range(5)] for i in range(32)]
    pts = np.vstack([corners, lo + (hi - lo) * rng.random((100, 5))])
    gammas = [
        models.dff_gamma_sampled(models.Plant(**dict(zip(NAMES, p, strict=True))), loop_delay)
        for p in pts
    ]
    assert r.gamma_lower <= min(gammas) * (1 + 1e-12)
    assert r.gamma_lower <= r.gamma_attained
    p = models.Plant(**r.plant)
    assert models.dff_gamma_sampled(p, loop_delay) == r.gamma_attained
    assert all(box[n][0] <= r.plant[n] <= box[n][1] for n in NAMES)
    assert r.gamma_attained <= min(gammas) * (1 + 1e-12)  # the corners are visited
    gap = (r.gamma_attained - r.gamma_lower) / r.gamma_attained
    assert r.converged == (gap <= 0.02)
    if rel == 0.0:
        assert r.converged


def test_report_uses_the_loop_delay_of_both_directions() -> None:
    d = solver.analyze(2.4, scheme="dff", plant={"delay": 1}).to_dict()["dff"]
    assert d["loop"]["delay"] == 2
    assert d["gamma_sampled"] == models.dff_gamma_sampled(models.Plant(delay=1), 2)


def test_verdict_uses_the_robust_bound() -> None:
    """A scaling stable for the nominal plant, between the nominal and the robust bounds."""
    box = {"mv": [0.38, 0.42], "bv": [0.095, 0.105], "tau1": [1.3e-3, 1.4e-3]}
    base = solver.tune(2.4, scheme="dff", scaling={"af": 1.2e5, "ad": 5e4}).to_dict()
    rob = solver.tune(
        2.4, scheme="dff", scaling={"af": 1.2e5, "ad": 5e4}, uncertainty=box
    ).to_dict()
    lower = rob["dff"]["r_max_sampled_robust"]
    assert lower <= rob["dff"]["r_max_sampled_attained"] <= base["dff"]["r_max_sampled"]
    assert rob["dff"]["r_allowed"] == pytest.approx(0.9 * lower, rel=1e-15)
    assert "robust" not in base["stability"]
    assert rob["stability"]["robust"]["certified"] is True
    # af so that R sits between margin·lower and margin·nominal: nominal yes, robust not proven
    r = 0.9 * 0.5 * (lower + base["dff"]["r_max_sampled"])
    sc = {"af": r * 5e4, "ad": 5e4}
    assert solver.tune(2.4, scheme="dff", scaling=sc).to_dict()["dff"]["stable"] is True
    res = solver.tune(2.4, scheme="dff", scaling=sc, uncertainty=box).to_dict()
    assert res["dff"]["stable"] is False
    assert res["stability"]["robust"]["certified"] in (False, None)
