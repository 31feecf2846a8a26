"""analyze: given gains, the checks, w_c and the curves agree with models/."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, solver
from tests.solver import reference as ref

GAINS = {"kfp": ref.KFP_PAPER, "bfp": ref.BFP_PAPER, "gn": ref.GN_PAPER}
SCALING = {"af": ref.AF_PAPER, "ad": ref.AD_PAPER}


def test_paper_gains_pass_the_necessary_bounds_but_not_llewellyn_on_35() -> None:
    d = solver.analyze(ref.KC_PAPER, gains=GAINS, scaling=SCALING, points=50)
    c = d["checks"]
    assert c["gn_limit"]["ok"] and c["gn_margin"]["ok"]
    assert_allclose(c["gn_limit"]["bound"], 53.33, rtol=1e-3)
    assert c["bfp_min"]["ok"] and c["bfp_max"]["ok"] and c["kfp_max"]["ok"]
    assert not c["llewellyn"]["ok"]
    assert d["stability"]["certified"] is False
    assert_allclose(d["stability"]["w_c"], ref.WC_PAPER, rtol=1e-4)
    # With the band the paper accepts (below w_c), everything holds.
    ok = solver.analyze(ref.KC_PAPER, gains=GAINS, scaling=SCALING, band={"w_max": 34.0}, points=50)
    assert ok["stability"]["certified"] is True


def test_curves_equal_models() -> None:
    d = solver.analyze(ref.KC_PAPER, gains=GAINS, scaling=SCALING, points=64)
    w = np.array(d["curves"]["w"])
    assert w.size == 64
    c1, c2, c3 = models.llewellyn(
        ref.AF_PAPER, ref.AD_PAPER, ref.KFP_PAPER, ref.BFP_PAPER, ref.GN_PAPER, w
    )
    assert_allclose(d["curves"]["c1"], c1, rtol=1e-12)
    assert_allclose(d["curves"]["c3"], c3, rtol=1e-12)
    assert_allclose(d["curves"]["c2"], c2, rtol=1e-12)
    z = models.zop_fp(
        ref.AF_PAPER, ref.AD_PAPER, ref.KFP_PAPER, ref.BFP_PAPER, ref.GN_PAPER, ref.KC_PAPER, w
    )
    assert_allclose(d["curves"]["zop_contact"]["mag"], np.abs(z), rtol=1e-12)
    ideal = models.z_ideal(ref.AF_PAPER, ref.AD_PAPER, ref.KC_PAPER, w)
    assert_allclose(d["curves"]["ideal"]["mag"], np.abs(ideal), rtol=1e-12)


def test_dff_analysis() -> None:
    d = solver.analyze(ref.KC_PAPER, scheme="dff", scaling=SCALING, points=20)
    assert d["checks"]["routh_hurwitz"]["ok"] is False
    w = np.array(d["curves"]["w"])
    z = models.zop_dff(ref.AF_PAPER, ref.AD_PAPER, ref.KC_PAPER, w)
    assert_allclose(d["curves"]["zop_contact"]["mag"], np.abs(z), rtol=1e-12)


@pytest.mark.parametrize(
    ("gains", "field"),
    [
        (None, "gains"),
        ({"kfp": 1.0, "bfp": 1.0}, "gains.gn"),
        ({"kfp": -1.0, "bfp": 1.0, "gn": 1.0}, "gains.kfp"),
        ({"kfp": 1.0, "bfp": 1.0, "gn": 1.0, "x": 1}, "gains.x"),
    ],
)
def test_bad_gains(gains: object, field: str) -> None:
    with pytest.raises(ValueError, match=f"^{field}"):
        solver.analyze(2.4, gains=gains)
