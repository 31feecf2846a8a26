"""DFF: the paper's three cases, the two ways out and their price, and scheme="auto"."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, solver


@pytest.mark.parametrize(
    ("kc", "ad", "af", "stable", "r"),
    [
        (2.4, 0.05e6, 0.12e6, True, 2.4),
        (2.4, 0.05e6, 6e6, False, 120.0),
        (0.05, 50e6, 6700e6, True, 134.0),
    ],
)
def test_paper_dff_cases(kc: float, ad: float, af: float, stable: bool, r: float) -> None:
    d = solver.tune(kc, scheme="dff", scaling={"af": af, "ad": ad}).to_dict()
    dff = d["dff"]
    assert_allclose(dff["r"], r, rtol=1e-12)
    assert_allclose(dff["r_max"], models.dff_r_max(kc), rtol=1e-12)
    assert dff["stable"] is stable
    assert (d["status"] == "optimal") is stable
    poles = models.dff_poles(af, ad, kc)
    assert bool(np.max(poles.real) < 0) is stable


def test_ways_out_are_stable_and_priced() -> None:
    kc, ad, af = 2.4, 0.05e6, 6e6
    d = solver.tune(kc, scheme="dff", scaling={"af": af, "ad": ad}).to_dict()
    ways = d["dff"]["ways_out"]
    r_allowed = 0.9 * models.dff_r_max(kc)
    ad2 = ways["raise_ad"]["ad"]
    af2 = ways["lower_af"]["af"]
    assert_allclose(ad2, af / r_allowed, rtol=1e-12)
    assert_allclose(af2, r_allowed * ad, rtol=1e-12)
    for a_f, a_d in ((af, ad2), (af2, ad)):
        assert np.max(models.dff_poles(a_f, a_d, kc).real) < 0
    assert_allclose(ways["raise_ad"]["factor"], ad2 / ad, rtol=1e-12)
    # Crossing the 5 um slave range at 1 cm/s of hand speed: 5e-6 * ad2 / 0.01 seconds.
    assert_allclose(ways["raise_ad"]["time_to_cross_slave_range"], 5e-6 * ad2 / 0.01, rtol=1e-12)
    assert_allclose(ways["lower_af"]["factor"], af2 / af, rtol=1e-12)
    assert d["diagnosis"]["relax"]


def test_auto_picks_dff_when_stable_else_fp() -> None:
    a = solver.tune(2.4, scheme="auto", scaling={"af": 0.12e6, "ad": 0.05e6}).to_dict()
    assert a["scheme"] == "dff" and a["choice"]["scheme"] == "dff"
    b = solver.tune(2.4, scheme="auto", scaling={"af": 6e6, "ad": 0.05e6}).to_dict()
    assert b["scheme"] == "fp" and b["status"] == "optimal"
    assert "unstable" in b["choice"]["reason"]
    assert b["dff"]["stable"] is False
