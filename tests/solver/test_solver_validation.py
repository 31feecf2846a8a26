"""Input that makes no sense raises ValueError naming the field; infeasible is not an error."""

from __future__ import annotations

import math
from typing import Any

import pytest

import solver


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


def test_band_just_below_nyquist_is_accepted() -> None:
    # pi/te = 628.3 rad/s; the band may go close to it (the result may be infeasible).
    r = solver.tune(2.4, band={"w_max": 600.0})
    assert r.status in ("optimal", "infeasible")
    if r.status == "infeasible":
        assert r.diagnosis and r.diagnosis["relax"]
