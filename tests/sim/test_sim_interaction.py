"""The tip-sample interaction: vdW pull-in where its gradient reaches kc, DMT contact with the
contact's Hertz stiffness, the pull-off at the adhesion force, and the hysteresis between."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, sim

H, R, A0 = 1e-19, 10e-9, 0.165e-9  # J, m, m: the defaults


def test_defaults_are_the_paper_tip_on_glass() -> None:
    i = sim.Interaction()
    assert i.contact() == models.PAPER_CONTACT
    assert (i.law, i.hamaker, i.intermolecular_distance, i.pull_off) == ("dmt", H, A0, None)
    # DMT's adhesion from the same van der Waals law: F(a0) ≈ HR/(6 a0²) = 4πRγ.
    assert_allclose(i.adhesion(), -sim.vdw_force(A0, H, R), rtol=1e-15)
    assert_allclose(i.adhesion(), H * R / (6 * A0**2), rtol=2 * A0 / R)


def test_vdw_force_and_gradient() -> None:
    h = np.geomspace(0.2e-9, 1e-6, 50)
    f = np.array([sim.vdw_force(x, H, R) for x in h])
    g = np.array([sim.vdw_gradient(x, H, R) for x in h])
    eps = 1e-6 * h
    fd = np.array(
        [
            (sim.vdw_force(x + e, H, R) - sim.vdw_force(x - e, H, R)) / (2 * e)
            for x, e in zip(h, eps, strict=True)
        ]
    )
    assert_allclose(g, fd, rtol=1e-6)
    assert np.all(f < 0) and np.all(g > 0)
    # Near the surface: Derjaguin's −HR/(6h²); far away: −(2/3)HR³/h⁴·... (decays as h⁻⁴).
    assert_allclose(sim.vdw_force(1e-11, H, R), -H * R / (6 * 1e-22), rtol=1e-3)


@pytest.mark.parametrize("kc", [0.05, 2.4, 48.0])
def test_pull_in_where_the_gradient_reaches_kc(kc: float) -> None:
    ts = sim.TipSample(sim.Interaction(), kc, 1e-6)
    assert_allclose(sim.vdw_gradient(ts.h_star, H, R), kc, rtol=1e-9)
    assert ts.h_star > A0 and not ts.contact
    # Just above the snap point the tip still hangs; just below it jumps in.
    assert ts.update(ts.zb_snap * (1 + 1e-9)) is None and not ts.contact
    assert_allclose(ts.force, kc * ts.deflection, rtol=1e-12)
    assert_allclose(ts.deflection, sim.vdw_force(ts.h_star, H, R) / kc, rtol=1e-3)
    assert ts.update(ts.zb_snap * (1 - 1e-9)) == "pull_in" and ts.contact


def test_stiff_cantilever_meets_the_surface() -> None:
    kmax = sim.vdw_gradient(A0, H, R)  # 74 N/m: stiffer levers never snap
    ts = sim.TipSample(sim.Interaction(), 2 * kmax, 1e-6)
    assert ts.h_star == A0
    assert_allclose(ts.zb_snap, A0 - sim.vdw_force(A0, H, R) / (2 * kmax), rtol=1e-15)


@pytest.mark.parametrize(("kc", "pull_off"), [(0.05, 10e-9), (2.4, 1.08e-6), (2.4, None)])
def test_contact_is_dmt_and_releases_at_the_pull_off(kc: float, pull_off: float | None) -> None:
    inter = sim.Interaction(pull_off=pull_off)
    f_ad = inter.adhesion()
    ts = sim.TipSample(inter, kc, 0.0)  # starts in contact
    assert ts.contact
    c = inter.contact()
    k = c.reduced_modulus * np.sqrt(c.tip_radius)
    for zb in np.linspace(-2e-7, ts.zb_release * (1 - 1e-9), 40):
        assert ts.update(float(zb)) is None
        delta = A0 - ts.deflection - zb
        assert delta >= 0
        assert_allclose(ts.force, k * delta**1.5 - f_ad, rtol=1e-9, atol=1e-12 * f_ad)
        assert_allclose(ts.force, kc * ts.deflection, rtol=1e-12)
        if delta > 1e-13:
            # The contact's local stiffness is models' Hertz stiffness at its Hertz load.
            dfdd = 1.5 * k * delta**0.5
            assert_allclose(dfdd, models.hertz_stiffness(ts.force + f_ad, c), rtol=1e-9)
    # At the release point the cantilever pulls with the adhesion force.
    assert_allclose(ts.force, -f_ad, rtol=1e-6)
    assert ts.update(ts.zb_release * (1 + 1e-9)) == "pull_off" and not ts.contact
    assert ts.force > -f_ad / 10  # back on the far branch


def test_hysteresis() -> None:
    ts = sim.TipSample(sim.Interaction(pull_off=1e-7), 2.4, 1e-7)
    assert ts.zb_snap < ts.zb_release
    mid = 0.5 * (ts.zb_snap + ts.zb_release)
    ts.update(mid)
    assert not ts.contact  # approaching: still free between the two thresholds
    ts.update(ts.zb_snap * 0.5)
    ts.update(mid)
    assert ts.contact  # retracting: still held between them


def test_pull_off_too_small_for_the_contact_is_an_error() -> None:
    with pytest.raises(models.ValidationError) as e:
        sim.TipSample(sim.Interaction(pull_off=1e-12), 2.4, 1e-7)
    assert e.value.field == "pull_off"
    with pytest.raises(models.ValidationError) as e:
        sim.approach_retract(
            sim.DFFController(1e5, 5e4, 0.005), 2.4, experiment={"interaction": {"pull_off": 1e-12}}
        )
    assert e.value.field == "experiment.interaction.pull_off"


def test_interaction_validation() -> None:
    with pytest.raises(models.ValidationError) as e:
        sim.Interaction(intermolecular_distance=20e-9)
    assert e.value.field == "intermolecular_distance"
    with pytest.raises(models.ValidationError) as e:
        sim.Interaction(law="lennard-jones")
    assert e.value.field == "law"
    with pytest.raises(models.ValidationError) as e:
        sim.Interaction(hamaker=-1.0)
    assert e.value.field == "hamaker"
