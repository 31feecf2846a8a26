"""The verdict's oscillation estimate on signals whose modes are known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import sim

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
