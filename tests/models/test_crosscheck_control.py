"""Closed forms of models.plant / models.fp against python-control, evaluated pointwise.

python-control is the reference for the zero-order-hold discretizations (``control.c2d``) and
for evaluating rational functions; every composition is done here with complex arithmetic on
evaluated frequency responses, never by composing transfer functions.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models

SEED = 20090401
N_POINTS = 64
#: Band of the random test frequencies (rad/s): above 0 (C(z) has a pole at z = 1) and below
#: the Nyquist frequency π/Te = 628 rad/s of the paper's Te.
W_LOW, W_HIGH = 0.5, 600.0
#: Closed form vs c2d: both are exact formulas evaluated in double precision.
RTOL_EXACT = 1e-10
#: Relative gaps |tau1 − tau2|/tau1 straddling the double-pole switch of Plant.n_z.
TAU_GAPS = [0.0, 1e-12, 1e-10, 5e-9, 2e-8, 1e-7, 1e-6, 1e-5, 1e-3, 1e-1]
#: N(z) must be accurate to this everywhere, including near the double pole.
RTOL_NEAR_DOUBLE_POLE = 1e-9

#: Random plants spanning a few decades (mv kg, bv N·s/m, tau1 s, tau2 s, te s).
PLANTS = [
    models.PAPER_PLANT,
    models.Plant(mv=0.05, bv=2.0, tau1=1e-2, tau2=1e-4, te=1e-3),
    models.Plant(mv=3.0, bv=0.01, tau1=2e-5, tau2=5e-3, te=2e-2),
    models.Plant(mv=0.4, bv=0.1, tau1=1e-3, tau2=1e-3, te=0.005),
]
#: (Af, Ad, Kfp N/m, Bfp N·s/m, Gn m/(N·s)).
FP_GAINS = [
    (6e6, 0.05e6, 100.0, 2.0, 48.0),
    (200e6, 0.05e6, 100.0, 1.2, 2329.0),
    (0.2e6, 0.05e6, 100.0, 1.5, 1.98),
    (1e5, 1e7, 5e3, 30.0, 0.3),
]


def _frequencies(plant: models.Plant, seed: int = SEED) -> np.ndarray:
    rng = np.random.default_rng(seed)
    hi = min(W_HIGH, 0.95 * np.pi / plant.te)
    return rng.uniform(W_LOW, hi, N_POINTS)


def _z(plant: models.Plant, w: np.ndarray) -> np.ndarray:
    return np.exp(1j * w * plant.te)


def _plant_id(p: models.Plant) -> str:
    return f"mv{p.mv}-bv{p.bv}-t{p.tau1}-{p.tau2}-te{p.te}"


# -- discrete master and slave ----------------------------------------------------------------
@pytest.mark.parametrize("plant", PLANTS, ids=_plant_id)
def test_v_z_against_c2d(plant: models.Plant) -> None:
    z = _z(plant, _frequencies(plant))
    ref = control.c2d(control.tf([1.0], [plant.mv, plant.bv]), plant.te, "zoh")
    assert_allclose(plant.v_z(z), ref(z), rtol=RTOL_EXACT)
    assert_allclose(
        plant.v_z(z), control.c2d(plant.master_tf(), plant.te, "zoh")(z), rtol=RTOL_EXACT
    )


@pytest.mark.parametrize("plant", PLANTS, ids=_plant_id)
def test_master_tf_z_against_c2d(plant: models.Plant) -> None:
    z = _z(plant, _frequencies(plant))
    ref = control.c2d(plant.master_tf(), plant.te, "zoh")
    sys = plant.master_tf_z()
    assert sys.dt == plant.te
    assert_allclose(sys(z), ref(z), rtol=RTOL_EXACT)


@pytest.mark.parametrize("plant", PLANTS, ids=_plant_id)
def test_n_z_against_c2d(plant: models.Plant) -> None:
    z = _z(plant, _frequencies(plant))
    ref = control.c2d(
        control.tf([1.0], [plant.tau1, 1.0]) * control.tf([1.0], [plant.tau2, 1.0]),
        plant.te,
        "zoh",
    )
    assert_allclose(plant.n_z(z), ref(z), rtol=RTOL_EXACT)


@pytest.mark.parametrize("plant", PLANTS, ids=_plant_id)
def test_slave_tf_z_against_c2d(plant: models.Plant) -> None:
    z = _z(plant, _frequencies(plant))
    sys = plant.slave_tf_z()
    assert sys.dt == plant.te
    assert_allclose(sys(z), plant.n_z(z), rtol=RTOL_EXACT)


def test_n_z_with_evalfr_pointwise() -> None:
    plant = models.PAPER_PLANT
    ref = control.c2d(plant.slave_tf(), plant.te, "zoh")
    for zk in _z(plant, _frequencies(plant))[:8]:
        assert_allclose(plant.n_z(zk), control.evalfr(ref, zk), rtol=RTOL_EXACT)


def test_n_z_double_pole_exact() -> None:
    plant = models.Plant(tau1=1.35e-3, tau2=1.35e-3)
    assert plant.tau_equal
    z = _z(plant, _frequencies(plant))
    ref = control.c2d(control.tf([1.0], [1.35e-3**2, 2 * 1.35e-3, 1.0]), plant.te, "zoh")
    assert_allclose(plant.n_z(z), ref(z), rtol=RTOL_EXACT)


def test_n_z_nearly_double_pole() -> None:
    tau = 1.35e-3
    plant = models.Plant(tau1=tau, tau2=tau * (1 + 1e-10))
    z = _z(plant, _frequencies(plant))
    ref = control.c2d(plant.slave_tf(), plant.te, "zoh")
    assert_allclose(plant.n_z(z), ref(z), rtol=RTOL_EXACT)
    # Order of the time constants does not matter.
    swapped = models.Plant(tau1=plant.tau2, tau2=plant.tau1)
    assert_allclose(swapped.n_z(z), plant.n_z(z), rtol=RTOL_EXACT)


@pytest.mark.parametrize("gap", TAU_GAPS)
def test_n_z_accurate_across_the_double_pole_switch(gap: float) -> None:
    # The distinct-pole form loses ~eps/gap to cancellation, the double-pole form (at the mean
    # τ) is off by O(gap²): whichever branch Plant.n_z picks, it must stay accurate.
    tau = 1.35e-3
    plant = models.Plant(tau1=tau, tau2=tau * (1 + gap))
    z = _z(plant, _frequencies(plant))
    ref = control.c2d(plant.slave_tf(), plant.te, "zoh")
    assert_allclose(plant.n_z(z), ref(z), rtol=RTOL_NEAR_DOUBLE_POLE)


@pytest.mark.parametrize("plant", PLANTS, ids=_plant_id)
def test_dc_gains(plant: models.Plant) -> None:
    # ZOH preserves the DC gain: V(1) = 1/Bv, N(1) = 1.
    assert_allclose(plant.v_z(1.0 + 0j), 1.0 / plant.bv, rtol=1e-12)
    assert_allclose(plant.n_z(1.0 + 0j), 1.0, rtol=1e-12)


# -- PI coupling ------------------------------------------------------------------------------
@pytest.mark.parametrize(("kfp", "bfp", "te"), [(100.0, 2.0, 0.005), (5e3, 0.3, 1e-3)])
def test_pi_controller_z_tustin(kfp: float, bfp: float, te: float) -> None:
    plant = models.Plant(te=te)
    z = _z(plant, _frequencies(plant))
    sys = models.pi_controller_z(kfp, bfp, te)
    assert sys.dt == te
    assert_allclose(sys(z), bfp + kfp * te * (z + 1) / (2 * (z - 1)), rtol=RTOL_EXACT)
    # Tustin of the continuous C(s) = Bfp + Kfp/s.
    tustin = control.c2d(control.tf([bfp, kfp], [1.0, 0.0]), te, "tustin")
    assert_allclose(sys(z), tustin(z), rtol=RTOL_EXACT)


# -- admittance matrix ------------------------------------------------------------------------
@pytest.mark.parametrize("plant", PLANTS, ids=_plant_id)
@pytest.mark.parametrize("gains", FP_GAINS)
def test_admittance_against_control(plant: models.Plant, gains: tuple[float, ...]) -> None:
    af, ad, kfp, bfp, gn = gains
    w = _frequencies(plant)
    z = _z(plant, w)
    v = control.c2d(control.tf([1.0], [plant.mv, plant.bv]), plant.te, "zoh")(z)
    c = models.pi_controller_z(kfp, bfp, plant.te)(z)
    d = af + ad * gn * c + af * v * c
    expected = (
        v * (af + ad * gn * c) / d,
        af * ad * gn * c * v / d,
        gn * v * c / d,
        af * gn * (1 + c * v) / d,
    )
    got = models.admittance(af, ad, kfp, bfp, gn, w, plant)
    for name, g, e in zip(("p11", "p12", "p21", "p22"), got, expected, strict=True):
        assert g.shape == w.shape, name
        assert_allclose(g, e, rtol=1e-9, err_msg=name)


def test_admittance_solves_the_loop_equations() -> None:
    # Independent of the closed forms: solve the coupling's equations at each frequency.
    #   Vm = V·(Fop + Fm),  Fm = C·(Ad·Vs − Vm),  Vs = Gn·(Fe − Fm/Af)
    # for (Vm, Fm, Vs) with (Fop, Fe) = (1, 0) and (0, 1).
    af, ad, kfp, bfp, gn = FP_GAINS[0]
    plant = models.PAPER_PLANT
    w = _frequencies(plant)[:16]
    z = _z(plant, w)
    v = control.c2d(plant.master_tf(), plant.te, "zoh")(z)
    c = models.pi_controller_z(kfp, bfp, plant.te)(z)
    p11, p12, p21, p22 = models.admittance(af, ad, kfp, bfp, gn, w)
    for k in range(w.size):
        a = np.array(
            [
                [1.0, -v[k], 0.0],
                [c[k], 1.0, -c[k] * ad],
                [0.0, gn / af, 1.0],
            ],
            dtype=complex,
        )
        sol_op = np.linalg.solve(a, np.array([v[k], 0.0, 0.0]))  # Fop = 1
        sol_e = np.linalg.solve(a, np.array([0.0, 0.0, gn]))  # Fe = 1
        assert_allclose([p11[k], p21[k]], [sol_op[0], sol_op[2]], rtol=1e-9)
        assert_allclose([p12[k], p22[k]], [sol_e[0], sol_e[2]], rtol=1e-9)


# -- continuous master and slave --------------------------------------------------------------
@pytest.mark.parametrize("plant", PLANTS, ids=_plant_id)
def test_continuous_v_s_n_s_against_control(plant: models.Plant) -> None:
    w = np.geomspace(1e-3, 1e5, N_POINTS)
    s = 1j * w
    v_ref = control.tf([1.0], [plant.mv, plant.bv])
    n_ref = control.tf([1.0], [plant.tau1, 1.0]) * control.tf([1.0], [plant.tau2, 1.0])
    assert_allclose(plant.v_s(s), v_ref(s), rtol=RTOL_EXACT)
    assert_allclose(plant.n_s(s), n_ref(s), rtol=RTOL_EXACT)
    assert_allclose(plant.master_tf()(s), v_ref(s), rtol=RTOL_EXACT)
    assert_allclose(plant.slave_tf()(s), n_ref(s), rtol=RTOL_EXACT)
    assert plant.master_tf().dt == 0
    assert plant.slave_tf().dt == 0
