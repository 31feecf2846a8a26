"""The operator: the paper's speeds, the press and the retraction until the release."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from bilatune import sim

TE = 0.005
AD = 0.05e6
SLAVE_SPEED = 0.2e-6  # m/s: 1 cm/s at the handle with Ad = 0.05e6


def test_approach_at_the_paper_speed() -> None:
    c = sim.DFFController(0.12e6, AD, TE)
    # Far from the sample, once the hand's own transient (about 1 s) has died out.
    r = sim.approach_retract(c, 2.4, experiment={"gap": 2e-6, "duration": 9.0})
    s = r.series
    free = s["t"] > 6.0
    v_slave = np.polyfit(s["t"][free], s["xs"][free], 1)[0]
    assert_allclose(v_slave, -SLAVE_SPEED, rtol=1e-4)  # approaching: toward the sample
    assert r.events == []


def test_press_and_retract_until_released() -> None:
    c = sim.DFFController(0.12e6, AD, TE)
    r = sim.approach_retract(c, 2.4, experiment={"interaction": {"pull_off": 1e-7}})
    s = r.series
    # The operator reverses once the force felt reaches the press force, then retracts
    # beyond the start until the tip is released, and holds.
    rev = r.reversed_at
    k = round(rev / TE)
    assert s["fm"][k] >= 0.3 > s["fm"][k - 1]
    off = r.event("pull_off")
    assert off is not None and off["t"] > rev
    # The hand holds the handle at the start (within its own decaying ringing: 0.1 mm).
    assert abs(s["xm"][-1]) < 1e-4


def test_force_profile() -> None:
    op = sim.Operator(mode="force", push_force=1.0, pull_force=0.5, release_time=2.0, ramp_time=1.0)
    m = sim.OperatorModel(op, TE)
    assert m.decide(0.5, 0.0, 0.0, True) == (-0.5, 0.0)
    assert m.decide(1.5, 0.0, 0.0, True) == (-1.0, 0.0)
    assert_allclose(m.decide(2.5, 0.0, 0.0, True)[0], -0.25, rtol=1e-12)
    assert m.decide(3.5, 0.0, 0.0, True) == (0.5, 0.0)


def test_rigid_motion_without_a_hand() -> None:
    c = sim.FPController(100.0, 2.0, 48.0, 6e6, AD, TE)
    r = sim.approach_retract(c, 2.4, experiment={"hand": {"held": False}, "duration": 2.0})
    s = r.series
    assert_allclose(s["vm"][1:200], -0.01, rtol=1e-12)  # the handle follows the intention
    assert r.verdict.bounded
