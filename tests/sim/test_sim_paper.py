"""The paper's approach-retract experiments in time (Figs. 8, 9, 10, 15, 16).

Each figure's case is run with the paper's scaling, gains and stiffness; the numbers the
paper prints are the named constants below, and the README's "Approach-retract bench"
section states what the simulation gives for each.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, sim, solver

TE = models.PAPER_PLANT.te
SATURATION = 5.0  # N, Fig. 10
AD = 0.05e6  # Figs. 8, 9, 15, 16
# Fig. 8: DFF, kc 2.4, R = 2.4 < Rmax; presses to 0.30 N, pull-off felt -0.13 N.
KC_8, AF_8 = 2.4, 0.12e6
PULL_OFF_8 = 1.08e-6  # N: the paper's -0.13 N felt / Af
PRESS_8 = 0.30
FELT_PULL_OFF_8 = -0.13
# Fig. 9: DFF, Af 6e6: R = 120 > Rmax = 21.7 (> the sampled 5.4).
AF_9 = 6e6
R_9, RMAX_9 = 120.0, 21.7
# Fig. 10: DFF, kc 0.05, Ad 50e6, Af 6700e6: R = 134 < Rmax = 1040 (< the sampled 259);
# pull-in felt (about 2 N in the paper), Fm saturated at 5 N; pull-off 10 nN (Fig. 16).
KC_10, AD_10, AF_10 = 0.05, 50e6, 6700e6
R_10, RMAX_10 = 134.0, 1040.0
PULL_OFF_10 = 10e-9
# Fig. 15: FP, kc 2.4, Af 6e6; the paper's gains (fail Llewellyn at 34.8 rad/s) and ours.
AF_15 = 6e6
PAPER_GAINS_15 = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
W_C_PAPER = 34.8
FELT_PULL_OFF_15 = -1.0  # N: "a peak of amplitude 1 N"
# Fig. 16: FP for three cantilevers with the paper's gains and scalings.
FIG16 = [
    (0.05, 200e6, {"kfp": 100.0, "bfp": 1.2, "gn": 2329.0}),
    (2.4, 6e6, {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}),
    (48.0, 0.2e6, {"kfp": 100.0, "bfp": 1.5, "gn": 1.98}),
]


def _kinds(r: sim.SimulationResult) -> list[str]:
    return [e["kind"] for e in r.events]


def _stage_step(r: sim.SimulationResult) -> float:
    """Largest motion of the stage over one sample (m)."""
    return float(np.max(np.abs(np.diff(r.series["xs"]))))


@pytest.fixture(scope="module")
def fig8() -> sim.SimulationResult:
    c = sim.DFFController(AF_8, AD, TE)
    return sim.approach_retract(c, KC_8, experiment={"interaction": {"pull_off": PULL_OFF_8}})


def test_fig8_dff_stable_contact_and_pull_off(fig8: sim.SimulationResult) -> None:
    assert AF_8 / AD < models.dff_r_max_sampled(KC_8) < models.dff_r_max(KC_8)
    assert fig8.verdict.bounded, fig8.verdict.reason
    assert _kinds(fig8) == ["pull_in", "contact", "pull_off"]
    off = fig8.event("pull_off")
    assert off is not None
    # The tip held up to the pull-off force, within one sample of stage motion.
    assert abs(off["force_tip"] + PULL_OFF_8) <= KC_8 * _stage_step(fig8)
    # DFF feeds Af*Fe back: the felt pull-off is Af times the pull-off force (below 5 N).
    assert_allclose(off["force_felt"], AF_8 * off["force_tip"], rtol=1e-12)
    assert_allclose(off["force_felt"], FELT_PULL_OFF_8, atol=0.005)
    # The operator pressed to 0.30 N (reversing at the first sample past it).
    assert PRESS_8 <= float(np.max(fig8.series["fm"])) <= PRESS_8 + 0.01
    assert_allclose(fig8.series["fm"], fig8.series["af_fe"], rtol=1e-12, atol=0)


def test_fig9_dff_unstable_oscillates_on_contact() -> None:
    assert_allclose(AF_9 / AD, R_9, rtol=1e-12)
    assert AF_9 / AD > models.dff_r_max(KC_8) > models.dff_r_max_sampled(KC_8)
    assert_allclose(models.dff_r_max(KC_8), RMAX_9, atol=0.05)
    c = sim.DFFController(AF_9, AD, TE)
    r = sim.approach_retract(c, KC_8, experiment={"interaction": {"pull_off": PULL_OFF_8}})
    assert not r.verdict.bounded
    osc = r.verdict.oscillation
    assert osc is not None and osc.growth_rate > 0.0  # it does not decay
    assert osc.frequency > 0.0 and osc.amplitude > 0.0
    assert r.verdict.saturated  # the force felt hits the 5 N saturation


def test_fig10_dff_pull_in_felt_and_saturated() -> None:
    assert_allclose(AF_10 / AD_10, R_10, rtol=1e-12)
    assert_allclose(models.dff_r_max(KC_10), RMAX_10, rtol=2e-3)
    assert models.dff_r_max_sampled(KC_10) > AF_10 / AD_10
    c = sim.DFFController(AF_10, AD_10, TE)
    # Close to the sample, faster hand motion (the paper: 1.5 min, "initially set very close
    # to the contact point"), pressing to 2 N felt, pull-off 10 nN.
    exp: dict[str, Any] = {
        "duration": 150.0,
        "gap": 5e-9,
        "operator": {"speed": 0.1, "press_force": 2.0},
        "interaction": {"pull_off": PULL_OFF_10},
    }
    r = sim.approach_retract(c, KC_10, experiment=exp)
    assert r.verdict.bounded, r.verdict.reason
    assert _kinds(r) == ["pull_in", "contact", "pull_off"]
    pin = r.event("pull_in")
    assert pin is not None
    k = round(pin["t"] / TE)
    after = slice(k, k + round(1.0 / TE))
    felt = float(np.min(r.series["fm"][after]))
    assert felt < -0.5  # the pull-in is felt (about 2 N in the paper)
    assert_allclose(felt, AF_10 * float(np.min(r.series["fe"][after])), rtol=1e-12)
    # The pull-off would send Af*10 nN = 67 N: the operator feels the 5 N saturation.
    off = r.event("pull_off")
    assert off is not None
    assert r.verdict.saturated
    assert off["force_felt"] == -SATURATION
    assert float(np.min(r.series["af_fe"])) < -60.0
    assert float(np.min(r.series["fm"])) == -SATURATION


@pytest.fixture(scope="module")
def tuned_15() -> dict[str, float]:
    res = solver.tune(KC_8, scaling={"af": AF_15, "ad": AD}).to_dict()
    assert res["status"] == "optimal"
    return dict(res["gains"])


@pytest.mark.parametrize("which", ["tuned", "paper"])
def test_fig15_fp_bounded_in_contact_pull_off_felt(which: str, tuned_15: dict) -> None:
    gains = tuned_15 if which == "tuned" else PAPER_GAINS_15
    if which == "paper":  # the paper's hand-tuned gains lose Llewellyn inside the band
        w_c = models.first_failure(AF_15, AD, gains["kfp"], gains["bfp"], gains["gn"])
        assert_allclose(w_c, W_C_PAPER, atol=0.05)
    c = sim.FPController(gains["kfp"], gains["bfp"], gains["gn"], AF_15, AD, TE)
    pull_off = -FELT_PULL_OFF_15 / AF_15  # the paper's 1 N peak
    r = sim.approach_retract(c, KC_8, experiment={"interaction": {"pull_off": pull_off}})
    assert r.verdict.bounded, r.verdict.reason
    assert _kinds(r) == ["pull_in", "contact", "pull_off"]
    off = r.event("pull_off")
    assert off is not None
    # FP renders the force through the coupling: in slow contact Fm ≈ Af·Fe.
    assert_allclose(off["force_felt"], FELT_PULL_OFF_15, rtol=0.05)
    osc = r.verdict.oscillation
    assert osc is None or osc.growth_rate < 0.0


@pytest.mark.parametrize(("kc", "af", "gains"), FIG16)
def test_fig16_fp_bounded_for_three_cantilevers(kc: float, af: float, gains: dict) -> None:
    c = sim.FPController(gains["kfp"], gains["bfp"], gains["gn"], af, AD, TE)
    r = sim.approach_retract(c, kc, experiment={"interaction": {"pull_off": PULL_OFF_10}})
    assert r.verdict.bounded, r.verdict.reason
    assert _kinds(r) == ["pull_in", "contact", "pull_off"]
    # And with the gains tune returns for the same scaling.
    t = solver.tune(kc, scaling={"af": af, "ad": AD}).to_dict()
    assert t["status"] == "optimal"
    tg = t["gains"]
    ct = sim.FPController(tg["kfp"], tg["bfp"], tg["gn"], af, AD, TE)
    rt = sim.approach_retract(ct, kc, experiment={"interaction": {"pull_off": PULL_OFF_10}})
    assert rt.verdict.bounded, rt.verdict.reason


def test_fig16_soft_cantilever_feels_10_nn() -> None:
    kc, af, g = FIG16[0]
    c = sim.FPController(g["kfp"], g["bfp"], g["gn"], af, AD, TE)
    r = sim.approach_retract(c, kc, experiment={"interaction": {"pull_off": PULL_OFF_10}})
    off = r.event("pull_off")
    assert off is not None
    assert_allclose(off["force_felt"], -af * PULL_OFF_10, rtol=0.05)  # 2 N for 10 nN


def test_fp_free_motion_feels_the_coupling_viscosity(tuned_15: dict) -> None:
    # Eq. 30: in free motion FP adds the viscosity Af/(Ad·Gn) to the device's own; at the
    # paper's 1 cm/s the coupling's force on the handle is that times the speed.
    g = tuned_15
    c = sim.FPController(g["kfp"], g["bfp"], g["gn"], AF_15, AD, TE)
    r = sim.approach_retract(c, KC_8, experiment={"gap": 2e-6, "duration": 9.0})
    s = r.series
    late = s["t"] > 6.0  # the hand's transient has died out
    speed = -float(np.mean(s["vm"][late]))
    assert_allclose(np.mean(s["fm"][late]), AF_15 / (AD * g["gn"]) * speed, rtol=1e-3)
