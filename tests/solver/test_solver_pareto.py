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


def test_the_front_as_one_family_equals_its_points_solved_one_by_one() -> None:
    # pareto solves its points as one family (the batched path along the contact
    # requirement at one s); each equals the single-case engine on its own request.
    import math

    from bilatune.solver import batch, fp
    from bilatune.solver.options import Requirements, Weights

    s = 6e6 * 2.4 / 5e4
    base = fp.Context(fp.models.PAPER_PLANT, solver.Band(), 0.9, Weights(), Requirements())
    ctxs = [
        base.with_weights(Weights(0.0, 1.0, 0.0), Requirements(contact_stiffness_ratio=r))
        for r in np.linspace(0.05, 0.95, 30)
    ]
    fp.clear_cache()
    fam = batch.solve_family([(c, s) for c in ctxs], [math.log(c.k_lo(s)) for c in ctxs])
    assert {x.nlp for x in fam} >= {"path"}
    fp.clear_cache()
    for c, x in zip(ctxs, fam, strict=True):
        one = fp.solve_case(c, s)
        assert (one.status, one.gains, one.w_c, one.minima) == (x.status, x.gains, x.w_c, x.minima)
