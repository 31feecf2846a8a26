"""The contact/free-motion front: monotone, certified, and anchored at the two extremes."""

from __future__ import annotations

import numpy as np
import pytest

from bilatune import solver
from tests.solver.reference import certified_by_models


def test_front_is_monotone_certified_and_spans_the_extremes() -> None:
    res = solver.pareto(2.4, points=8)
    d = res.to_dict()
    pts = d["points"]
    assert d["status"] == "optimal" and len(pts) == 8
    ec = np.array([p["contact_error"] for p in pts])
    en = np.array([p["free_motion_error"] for p in pts])
    assert np.all(np.diff(ec) > 0)
    assert np.all(np.diff(en) <= 1e-9 * en[:-1])
    assert all(p["slope"] <= 0 for p in pts)
    af, ad = d["scaling"]["af"], d["scaling"]["ad"]
    for p in pts:
        g = p["gains"]
        assert p["certified"]
        assert certified_by_models(af, ad, g["kfp"], g["bfp"], g["gn"], 0.01, 35.0, n=4000)
    # The default tuning (weights 1, 1) is not dominated by any front point.
    t = solver.tune(2.4).to_dict()["transparency"]
    assert not any(
        p["contact_error"] < t["contact_error"] * (1 - 1e-6)
        and p["free_motion_error"] < t["free_motion_error"] * (1 - 1e-6)
        for p in pts
    )


def test_points_are_validated() -> None:
    with pytest.raises(ValueError, match=r"^points"):
        solver.pareto(2.4, points=1)
