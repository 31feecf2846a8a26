"""The devices between samples: exact zero-order hold, against scipy and python-control."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from bilatune import models, sim


def test_expm_is_scipys() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 7))
        m = rng.standard_normal((n, n)) * 10 ** rng.uniform(-4, 1.5)
        e = scipy.linalg.expm(m)
        assert_allclose(sim.devices.expm(m), e, rtol=0, atol=1e-10 * np.max(np.abs(e)))
    # The devices' own augmented matrices (stiff, non-normal: entries up to ~1e4), for random
    # plants. Both algorithms lose ~1e-12 of the norm here: [1, 0, 1] is in A's null space,
    # so exp(A) must leave it unchanged, and scipy's misses that by 1.2e-12 of the norm.
    for _ in range(100):
        t1, t2, te = 10 ** rng.uniform(-4, -2, size=3)
        a = np.array(
            [[0.0, 1.0, 0.0], [-1 / (t1 * t2), -(t1 + t2) / (t1 * t2), 1 / (t1 * t2)], [0, 0, 0]]
        )
        e = scipy.linalg.expm(a * te)
        mine = sim.devices.expm(a * te)
        scale = float(np.max(np.abs(e)))
        assert_allclose(mine, e, rtol=0, atol=1e-11 * scale)
        v = np.array([1.0, 0.0, 1.0])
        assert_allclose(mine @ v, v, rtol=0, atol=1e-11 * scale)
    # Defective (the augmented matrices of a ZOH are): a Jordan block.
    j = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    assert_allclose(sim.devices.expm(j), [[1, 1, 0.5], [0, 1, 1], [0, 0, 1]], rtol=1e-15)


@pytest.mark.parametrize("plant", [models.PAPER_PLANT, models.Plant(tau1=1e-3, tau2=1e-3)])
def test_blocks_are_python_controls_c2d(plant: models.Plant) -> None:
    stage = sim.stage_block(plant)
    d = control.c2d(control.ss(plant.slave_tf()), plant.te, "zoh")
    # Same input-output map: compare the step responses over 20 samples.
    x = np.zeros(2)
    ys = []
    for _ in range(20):
        x = np.array(stage.phi) @ x + np.array(stage.gamma)[:, 0]
        ys.append(x[0])
    t = np.arange(21) * plant.te
    ref = control.step_response(d, T=t).outputs[1:]
    assert_allclose(ys, ref, rtol=1e-13, atol=1e-15)
    master = sim.master_block(plant, 0.0, 0.0, 0.0)
    vz = plant.master_tf_z()
    num, _ = control.tfdata(vz)
    # V_zoh(z) = b/(z − δ): the velocity row of the master block.
    assert_allclose(np.array(master.phi)[1, 1], plant.delta, rtol=1e-14)
    assert_allclose(np.array(master.gamma)[1, 0], num[0][0][-1], rtol=1e-12)


def test_relaxing_sample_block() -> None:
    p = models.PAPER_PLANT
    assert sim.sample_block(p, 2.4, 10.0, 0.0, 0.0) is None  # no damper: static
    assert sim.sample_block(p, 2.4, 10.0, 1e-20, 0.0) is None  # relaxes within 1e-9 of Te
    b = sim.sample_block(p, 2.4, 10.0, 1e-2, 1e-7)
    assert b is not None and b.states == ("xs", "vs", "u")
    # At rest with the stage at 0, the sample settles at kc·gap/(kc + ks).
    x = np.zeros(3)
    for _ in range(2000):
        x = np.array(b.phi) @ x + np.array(b.gamma) @ np.array([0.0, 1.0])
    assert_allclose(x[2], 2.4 * 1e-7 / 12.4, rtol=1e-9)
