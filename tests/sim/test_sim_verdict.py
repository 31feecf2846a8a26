"""The verdict's oscillation estimate on signals whose modes are known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, sim

TE = 0.005


@pytest.mark.parametrize(("sigma", "freq"), [(-0.7, 2.0), (0.4, 4.0), (-7.0, 40.0), (0.0, 1.0)])
def test_damped_sinusoid_on_a_ramp(sigma: float, freq: float) -> None:
    t = np.arange(1200) * TE
    amp = 0.3
    y = 0.1 + 0.5 * t + amp * np.exp(sigma * t) * np.cos(2 * math.pi * freq * t + 0.3)
    osc = sim.oscillation(y, TE, 0, t.size)
    assert osc is not None
    assert_allclose(osc.growth_rate, sigma, atol=1e-6)
    assert_allclose(osc.frequency, freq, rtol=1e-8)
    # The largest of the envelope over the window analysed (it starts past the first samples).
    envelope = amp * max(math.exp(sigma * osc.t_start), math.exp(sigma * osc.t_end))
    assert_allclose(osc.amplitude, envelope, rtol=1e-6)
    assert 0.0 < osc.t_start < 0.05 and osc.t_end == pytest.approx(t[-2], abs=TE)


def test_two_modes_reports_the_one_that_lasts() -> None:
    t = np.arange(1200) * TE
    y = 0.05 * np.exp(-7 * t) * np.cos(2 * math.pi * 40 * t) + 0.01 * np.exp(-0.7 * t) * np.sin(
        2 * math.pi * 2 * t
    )
    osc = sim.oscillation(y, TE, 0, t.size)
    assert osc is not None
    assert_allclose(osc.frequency, 2.0, rtol=1e-6)
    assert_allclose(osc.growth_rate, -0.7, atol=1e-6)


def test_no_oscillation() -> None:
    t = np.arange(1000) * TE
    assert sim.oscillation(2.0 + 3.0 * t, TE, 0, t.size) is None  # a ramp
    assert sim.oscillation(np.exp(-3 * t), TE, 0, t.size) is None  # no oscillation
    assert sim.oscillation(np.ones(20), TE, 0, 20) is None  # too short


def test_verdict_without_contact_and_divergence() -> None:
    c = sim.DFFController(1e5, 5e4, TE)
    r = sim.approach_retract(c, 2.4, experiment={"gap": 1e-3, "duration": 1.0})
    assert r.verdict.bounded and r.verdict.oscillation is None and r.events == []
    # A loop far beyond its bound, without saturation or hand: it diverges and stops.
    c = sim.DFFController(1e9, 5e4, TE)
    exp = {
        "gap": 0.0,
        "saturation": None,
        "hand": {"held": False},
        "operator": {"mode": "force", "push_force": 0.1},
        "interaction": {"law": "linear"},
    }
    r = sim.approach_retract(c, 2.4, experiment=exp)
    assert not r.verdict.bounded and r.verdict.diverged_at is not None
    n = r.series["t"].size
    assert n < sim.Experiment().samples(TE)
    assert all(v.size == n for v in r.series.values())


#: The sampled DFF bound is exceeded by this factor in the chatter case.
CHATTER_FACTOR = 1.25


def test_dff_beyond_its_sampled_bound_chatters_and_is_not_bounded() -> None:
    # DFF at 1.25x the sampled bound, the default DMT interaction, a force-driven handle
    # and no hand: the tip is shaken off the sample again and again (pull-in, contact,
    # pull-off cycles). Each contact's oscillation decays, yet this is no stable contact.
    kc, ad = 2.4, 5e4
    af = CHATTER_FACTOR * models.dff_gamma_sampled(models.PAPER_PLANT) / kc * ad
    c = sim.DFFController(af, ad, TE)
    exp = {"operator": {"mode": "force"}, "hand": {"held": False}}
    r = sim.approach_retract(c, kc, experiment=exp)
    losses = sum(e["kind"] == "pull_off" for e in r.events)
    regained = sum(e["kind"] == "pull_in" for e in r.events) - 1
    assert losses >= 10 and regained >= 10
    v = r.verdict
    assert not v.bounded
    assert v.chatter == losses
    assert v.limit_cycle
    assert "chatter" in v.reason and str(losses) in v.reason
    assert v.to_dict()["chatter"] == losses


def test_one_pull_off_at_the_retraction_is_no_chatter() -> None:
    c = sim.DFFController(0.12e6, 5e4, TE)
    r = sim.approach_retract(c, 2.4, experiment={"interaction": {"pull_off": 1.08e-6}})
    assert sum(e["kind"] == "pull_off" for e in r.events) == 1
    assert r.verdict.bounded and r.verdict.chatter is None and not r.verdict.limit_cycle
