"""The simulated loop is the analysed one: python-control's loop, the sampled DFF bound, and
FP with certified gains against random passive environments."""

from __future__ import annotations

from typing import Any

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, sim, solver

#: Agreement of the simulation with python-control's simulation of the same loop.
RTOL_LINEAR = 1e-9
#: The sampled bound is checked at these fractions of it: bounded below, growing above.
BELOW, ABOVE = 0.8, 1.25
#: Random cases.
N_PLANTS = 5
N_ENVIRONMENTS = 100


def _linear_experiment(**over: Any) -> dict[str, Any]:
    """Contact from the start, no saturation, the operator's force prescribed."""
    exp: dict[str, Any] = {
        "duration": 5.0,
        "gap": 0.0,
        "saturation": None,
        "hand": {"held": False},
        "operator": {
            "mode": "force",
            "push_force": 0.2,
            "release_time": 2.0,
            "pull_force": 0.1,
            "ramp_time": 0.3,
        },
        "interaction": {"law": "linear"},
    }
    exp.update(over)
    return exp


CASES = [
    ("dff", None, None, 0.0, 0, 0.0),
    ("dff", "hand", 5.0, 0.0, 2, 0.0),
    ("fp", None, None, 0.0, 0, 0.0),
    ("fp", "hand", 5.0, 1e-3, 0, 0.0),
    ("fp", "hand", 1.0, 1e-1, 0, 0.0),
    ("fp", "hand", 5.0, 1e-3, 0, 1e-3),
    ("fp", None, 0.5, 0.0, 0, 1e-4),
    ("dff", "hand", 3.0, 1e-2, 1, 1e-2),
]


@pytest.mark.parametrize(("scheme", "hand", "ks", "bs", "delay", "ms"), CASES)
def test_linear_regime_equals_python_control(
    scheme: str, hand: str | None, ks: float | None, bs: float, delay: int, ms: float
) -> None:
    plant = models.PAPER_PLANT
    kc = 2.4
    ctrl: sim.DFFController | sim.FPController
    if scheme == "dff":
        ctrl = sim.DFFController(0.12e6, 0.05e6, plant.te, delay=delay)
    else:
        ctrl = sim.FPController(100.0, 2.0, 48.0, 6e6, 0.05e6, plant.te)
    h = sim.Hand(held=bool(hand))
    inter = {"law": "linear", "sample_stiffness": ks, "sample_damping": bs, "sample_mass": ms}
    exp = _linear_experiment(hand=h, interaction=inter)
    r = sim.approach_retract(ctrl, kc, experiment=exp)
    loop = sim.linear_loop(
        ctrl, kc, plant, hand=h, sample_stiffness=ks, sample_damping=bs, sample_mass=ms
    )
    t = r.series["t"]
    model = sim.OperatorModel(sim.Experiment(**exp).operator, plant.te)
    fop = np.array([model.decide(tk, 0.0, 0.0, False)[0] for tk in t])
    out = control.forced_response(loop, T=t, U=fop)
    for i, name in enumerate(loop.output_labels):
        got, expected = r.series[name], out.outputs[i]
        scale = float(np.max(np.abs(expected)))
        assert scale > 0.0
        assert_allclose(got, expected, rtol=0, atol=RTOL_LINEAR * scale, err_msg=name)


def _random_plants(n: int, seed: int) -> list[models.Plant]:
    rng = np.random.default_rng(seed)
    return [
        models.Plant(
            mv=10 ** rng.uniform(-1, 0.5),
            bv=10 ** rng.uniform(-1.5, 0.5),
            tau1=10 ** rng.uniform(-3.5, -2.5),
            tau2=10 ** rng.uniform(-3.5, -2.5),
            te=10 ** rng.uniform(-3, -2),
        )
        for _ in range(n)
    ]


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("plant", _random_plants(N_PLANTS, 11), ids=lambda p: f"te{p.te:.4f}")
def test_sampled_dff_bound_in_time(plant: models.Plant, delay: int) -> None:
    kc, ad = 1.0, 5e4
    gamma = models.dff_gamma_sampled(plant, delay)
    for fraction in (BELOW, ABOVE):
        af = fraction * gamma / kc * ad
        c = sim.DFFController(af, ad, plant.te, delay=delay)
        exp = _linear_experiment(duration=10.0, operator={"mode": "force", "push_force": 0.1})
        r = sim.approach_retract(c, kc, plant=plant, experiment=exp)
        osc = r.verdict.oscillation
        assert osc is not None
        assert r.verdict.bounded is (fraction < 1.0), (fraction, r.verdict.reason)
        # The oscillation is the sampled loop's dominant pole pair.
        z = models.dff_poles_sampled(af, ad, kc, plant, delay)
        zd = z[np.argmax(np.abs(z))]
        assert_allclose(osc.growth_rate, np.log(abs(zd)) / plant.te, rtol=1e-3)
        assert_allclose(osc.frequency, abs(np.angle(zd)) / (2 * np.pi * plant.te), rtol=1e-4)


def test_continuous_bound_is_not_the_rig_s() -> None:
    # Halfway between the sampled bound (5.4) and the paper's continuous one (21.7) at
    # kc = 2.4: Routh-Hurwitz says stable, the sampled loop grows.
    kc, ad = 2.4, 5e4
    r_mid = 0.5 * (models.dff_r_max_sampled(kc) + models.dff_r_max(kc))
    c = sim.DFFController(r_mid * ad, ad, models.PAPER_PLANT.te)
    r = sim.approach_retract(c, kc, experiment=_linear_experiment(duration=10.0))
    assert not r.verdict.bounded
    assert r.verdict.oscillation is not None and r.verdict.oscillation.growth_rate > 0


@pytest.fixture(scope="module")
def certified() -> dict[float, dict[str, Any]]:
    out = {}
    for kc, af in ((0.05, None), (2.4, 6e6), (48.0, None)):
        d = solver.tune(kc, scaling=None if af is None else {"af": af}).to_dict()
        assert d["status"] == "optimal" and d["stability"]["certified"]
        out[kc] = d
    return out


def test_fp_certified_gains_bounded_against_random_passive_environments(
    certified: dict[float, dict[str, Any]],
) -> None:
    # The sample: a Kelvin-Voigt spring-damper (stiffness and damping log-uniform over
    # decades) behind the cantilever; the operator's hand: a random mass-spring-damper,
    # pressing and retracting. All passive.
    rng = np.random.default_rng(2024)
    te = models.PAPER_PLANT.te
    kcs = sorted(certified)
    for i in range(N_ENVIRONMENTS):
        kc = kcs[i % len(kcs)]
        d = certified[kc]
        g, s = d["gains"], d["scaling"]
        env = {
            "law": "linear",
            "sample_stiffness": kc * 10 ** rng.uniform(-2, 3),
            "sample_damping": 10 ** rng.uniform(-9, -1),
        }
        hand = {
            "mass": rng.uniform(0.05, 1.0),
            "damping": 10 ** rng.uniform(-0.5, 1),
            "stiffness": 10 ** rng.uniform(1.5, 3),
        }
        exp = {
            "duration": 8.0,
            "gap": 0.05e-6,
            "hand": hand,
            "interaction": env,
            "operator": {"press_force": 0.5},
        }
        c = sim.FPController(g["kfp"], g["bfp"], g["gn"], s["af"], s["ad"], te)
        r = sim.approach_retract(c, kc, experiment=exp)
        assert r.verdict.bounded, (kc, env, hand, r.verdict.reason)
        assert r.event("contact") is not None


def test_the_random_environments_catch_a_gain_above_the_limit(
    certified: dict[float, dict[str, Any]],
) -> None:
    # The same test with Gn 1.2x the tuned one (1.08 Gn_lim) fails: it can fail.
    rng = np.random.default_rng(1)
    d = certified[2.4]
    g, s = d["gains"], d["scaling"]
    c = sim.FPController(g["kfp"], g["bfp"], 1.2 * g["gn"], s["af"], s["ad"], 0.005)
    unbounded = 0
    for _ in range(10):
        env = {
            "law": "linear",
            "sample_stiffness": 2.4 * 10 ** rng.uniform(-2, 3),
            "sample_damping": 10 ** rng.uniform(-9, -1),
        }
        exp = {
            "duration": 8.0,
            "gap": 0.05e-6,
            "interaction": env,
            "operator": {"press_force": 0.5},
        }
        unbounded += not sim.approach_retract(c, 2.4, experiment=exp).verdict.bounded
    assert unbounded >= 5


def test_fp_stiffness_margin_beyond_the_cantilever(certified: dict[float, dict[str, Any]]) -> None:
    # Llewellyn's certificate takes the slave as ideal; with N(s) and the update laws' delay
    # the tuned loop tolerates a little more than kc acting on the stage, not much more.
    d = certified[2.4]
    g, s = d["gains"], d["scaling"]
    c = sim.FPController(g["kfp"], g["bfp"], g["gn"], s["af"], s["ad"], 0.005)
    exp = _linear_experiment(duration=10.0, operator={"mode": "force", "push_force": 0.1})
    assert sim.approach_retract(c, 1.1 * 2.4, experiment=exp).verdict.bounded
    assert not sim.approach_retract(c, 2.0 * 2.4, experiment=exp).verdict.bounded
