"""DFF: the paper's three cases, the sampled bound that decides, the two ways out, "auto"."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, solver

#: The paper's continuous bound at kc = 2.4 N/m (Eq. 14) and the sampled loop's (Te = 5 ms).
RMAX_PAPER_2_4 = 21.7
RMAX_SAMPLED_2_4 = 5.40
RMAX_SAMPLED_0_05 = 259.2


@pytest.mark.parametrize(
    ("kc", "ad", "af", "stable", "r"),
    [
        (2.4, 0.05e6, 0.12e6, True, 2.4),  # Fig. 8: 2.4 < 5.4 (and < 21.7)
        (2.4, 0.05e6, 6e6, False, 120.0),  # Fig. 9: 120 > 21.7 > 5.4
        (0.05, 50e6, 6700e6, True, 134.0),  # Fig. 10: 134 < 259 (and < 1040)
    ],
)
def test_paper_dff_cases(kc: float, ad: float, af: float, stable: bool, r: float) -> None:
    d = solver.tune(kc, scheme="dff", scaling={"af": af, "ad": ad}).to_dict()
    dff = d["dff"]
    assert_allclose(dff["r"], r, rtol=1e-12)
    assert_allclose(dff["r_max"], models.dff_r_max(kc), rtol=1e-12)
    assert_allclose(dff["r_max_sampled"], models.dff_r_max_sampled(kc), rtol=1e-12)
    assert dff["stable"] is stable
    assert dff["stable_continuous"] is stable  # the paper's verdicts hold with either bound
    assert (d["status"] == "optimal") is stable
    poles_z = models.dff_poles_sampled(af, ad, kc)
    assert bool(np.max(np.abs(poles_z)) < 1.0) is stable
    assert_allclose(dff["max_pole_modulus"], np.max(np.abs(poles_z)), rtol=1e-12)
    assert "Tustin" in dff["loop"]["structure"] and dff["loop"]["delay"] == 0


def test_sampled_bounds_of_the_paper_cases() -> None:
    assert_allclose(models.dff_r_max(2.4), RMAX_PAPER_2_4, atol=0.05)
    assert_allclose(models.dff_r_max_sampled(2.4), RMAX_SAMPLED_2_4, atol=0.005)
    assert_allclose(models.dff_r_max_sampled(0.05), RMAX_SAMPLED_0_05, atol=0.05)


def test_continuous_stable_but_sampled_unstable_is_unstable() -> None:
    # R = 10: below the paper's 21.7 (continuous Routh-Hurwitz) but above the sampled 5.4.
    d = solver.tune(2.4, scheme="dff", scaling={"af": 0.5e6, "ad": 0.05e6}).to_dict()
    dff = d["dff"]
    assert dff["stable_continuous"] is True
    assert dff["stable_nominal"] is False and dff["stable"] is False
    assert d["status"] == "infeasible"
    assert np.max(np.abs(models.dff_poles_sampled(0.5e6, 0.05e6, 2.4))) > 1.0
    assert "sampled" in d["diagnosis"]["message"]


def test_ways_out_are_stable_and_priced() -> None:
    kc, ad, af = 2.4, 0.05e6, 6e6
    d = solver.tune(kc, scheme="dff", scaling={"af": af, "ad": ad}).to_dict()
    ways = d["dff"]["ways_out"]
    r_allowed = 0.9 * models.dff_r_max_sampled(kc)
    assert_allclose(d["dff"]["r_allowed"], r_allowed, rtol=1e-12)
    ad2 = ways["raise_ad"]["ad"]
    af2 = ways["lower_af"]["af"]
    assert_allclose(ad2, af / r_allowed, rtol=1e-12)
    assert_allclose(af2, r_allowed * ad, rtol=1e-12)
    for a_f, a_d in ((af, ad2), (af2, ad)):
        assert np.max(np.abs(models.dff_poles_sampled(a_f, a_d, kc))) < 1.0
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
    # Continuously stable, sampled unstable: auto goes to FP.
    c = solver.tune(2.4, scheme="auto", scaling={"af": 0.5e6, "ad": 0.05e6}).to_dict()
    assert c["scheme"] == "fp" and c["dff"]["stable_continuous"] is True
