"""Input that makes no sense raises ValueError naming the field; infeasible is not an error."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from bilatune import solver
from tests.solver.reference import certified_by_models


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"kc": -1.0}, "kc"),
        ({"kc": 0.0}, "kc"),
        ({"kc": math.nan}, "kc"),
        ({"kc": math.inf}, "kc"),
        ({"kc": "2.4"}, "kc"),
        ({"margin": 0.0}, "margin"),
        ({"margin": 1.0}, "margin"),
        ({"margin": 1.5}, "margin"),
        ({"scheme": "pid"}, "scheme"),
        ({"band": {"w_max": 700.0}}, "band.w_max"),
        ({"band": {"w_max": 628.4}}, "band.w_max"),
        ({"band": {"w_min": 40.0}}, "band.w_min"),
        ({"band": {"points": 1}}, "band.points"),
        ({"band": {"points": 10.5}}, "band.points"),
        ({"band": {"points": 10**6}}, "band.points"),
        ({"plant": {"mv": -0.4}}, "plant.mv"),
        ({"plant": {"te": math.nan}}, "plant.te"),
        ({"plant": {"mass": 0.4}}, "plant.mass"),
        ({"scaling": {"af": -1.0}}, "scaling.af"),
        ({"scaling": {"kfp_max": 1.0}}, "scaling.kfp_max"),
        ({"weights": {"contact": -1.0}}, "weights.contact"),
        ({"weights": {"contact": 0.0, "free_motion": 0.0}}, "weights.contact"),
        ({"weights": {"contact": 0.0}}, "weights.contact"),
        (
            {"requirements": {"contact_stiffness_ratio": 1.0}},
            "requirements.contact_stiffness_ratio",
        ),
        ({"requirements": {"free_motion_damping": -1.0}}, "requirements.free_motion_damping"),
        ({"contact": {"force": 0.0}}, "contact.force"),
        ({"contact": {"tip_poisson": 0.6}}, "contact.tip_poisson"),
        ({"scaling": [1, 2]}, "scaling"),
    ],
)
def test_bad_input_names_the_field(kwargs: dict[str, Any], field: str) -> None:
    args = {"kc": 2.4, **kwargs}
    kc = args.pop("kc")
    with pytest.raises(ValueError) as e:
        solver.tune(kc, **args)
    assert str(e.value).startswith(field + ":") or str(e.value).startswith(field + "."), str(
        e.value
    )


def test_band_just_below_nyquist_is_certified_or_diagnosed() -> None:
    # pi/te = 628.3 rad/s; the band may go close to it.
    d = solver.tune(2.4, band={"w_max": 600.0}).to_dict()
    if d["status"] == "optimal":
        g, sc = d["gains"], d["scaling"]
        assert certified_by_models(sc["af"], sc["ad"], g["kfp"], g["bfp"], g["gn"], 0.01, 600.0)
    else:
        assert d["status"] == "infeasible" and d["diagnosis"]["relax"]


@pytest.mark.parametrize("points", [2, 3, 5, 6, 12, 5000])
def test_any_band_size_gives_the_same_certified_answer(points: int) -> None:
    # The certificate is exact on the band: the band's grid size no longer enters the answer.
    d = solver.tune(2.4, band={"points": points}).to_dict()
    ref = solver.tune(2.4).to_dict()
    assert d["status"] == "optimal"
    assert d["stability"]["method"] == "exact"
    assert d["gains"] == ref["gains"]
    g, sc = d["gains"], d["scaling"]
    assert certified_by_models(sc["af"], sc["ad"], g["kfp"], g["bfp"], g["gn"], 0.01, 35.0)


def test_numpy_integers_are_integers() -> None:
    assert solver.tune(2.4, band={"points": np.int64(400)}).ok


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scaling": {"af": 1e10, "ad": 1e4}},  # s = 5e7 N/m at kc = 50: the relaxation scaled
        {"margin": 1e-6},
        {"margin": 0.999},
        {"band": {"w_min": 1e-7}},  # C3 ~ w^2 there: no cancellation
        {"weights": {"contact": 1e3, "free_motion": 1e-3}},
    ],
)
def test_extreme_but_valid_requests_are_solved(kwargs: dict[str, Any]) -> None:
    d = solver.tune(50.0, **kwargs).to_dict()
    assert d["status"] == "optimal"
    t = d["transparency"]
    assert t["relaxed_bound"] is None or t["relaxed_bound"] <= t["objective"]
    g, sc = d["gains"], d["scaling"]
    lim = d["limits"]
    assert g["kfp"] <= lim["kfp_max"] and lim["bfp_min"] <= g["bfp"] <= lim["bfp_max"]
    margin = kwargs.get("margin", 0.9)
    assert g["gn"] <= margin * lim["gn_lim"]
    w_min = kwargs.get("band", {}).get("w_min", 0.01)
    assert certified_by_models(sc["af"], sc["ad"], g["kfp"], g["bfp"], g["gn"], w_min, 35.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"plant": {"te": 1e-300}}, "plant.te"),
        ({"scaling": {"felt_force": 1e300, "deflection": 1e-300}}, "scaling.felt_force"),
        ({"kc": 5e-324}, "kc"),
    ],
)
def test_degenerate_numbers_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    args = {"kc": 2.4, **kwargs}
    kc = args.pop("kc")
    with pytest.raises(ValueError, match=rf"^{field}"):
        solver.tune(kc, **args)
