"""Destabilizing terminations: the pair built where Llewellyn fails makes the simulation grow
at the reported pole's rate; the loop's poles are python-control's."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, sim, solver
from bilatune.sim.destabilize import Termination, destabilizing_pair, loop_poles, pair_experiment

PAPER_GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
PAPER_SCALING = {"af": 6e6, "ad": 5e4}
KC = 2.4
#: The paper's w_c for these gains (rad/s).
W_C_PAPER = 34.83
#: Agreement of the simulated growth with the reported pole's (relative).
RTOL_GROWTH = 1e-3


def _envelope_rate(y: np.ndarray, te: float, first: int) -> float:
    """Growth rate (1/s) of the envelope of the oscillation of ``y`` from sample ``first`` on.

    The second difference removes the static part. For a sampled sinusoid
    d(k) = A·r^k·cos(θk + φ), d(k)² − d(k−1)·d(k+1) = A²·r^(2k)·sin²θ: its square root is the
    envelope A·r^k (up to the constant sin θ) at every sample, not only at the peaks. The
    slope of its logarithm, fitted by least squares over the window, is the growth rate.
    """
    d = y[2:] - 2.0 * y[1:-1] + y[:-2]
    seg = d[first:] / np.max(np.abs(d[first:]))
    energy = seg[1:-1] ** 2 - seg[:-2] * seg[2:]
    assert np.all(energy > 0.0)
    t = np.arange(energy.size) * te
    slope, _ = np.polyfit(t, 0.5 * np.log(energy), 1)
    return float(slope)


@pytest.fixture(scope="module")
def paper_analysis() -> dict[str, Any]:
    return solver.analyze(KC, gains=PAPER_GAINS, scaling=PAPER_SCALING).to_dict()


def test_paper_gains_come_with_a_destabilizing_pair(paper_analysis: dict[str, Any]) -> None:
    st = paper_analysis["stability"]
    assert not st["certified"] and abs(st["w_c"] - W_C_PAPER) < 0.01
    d = st["destabilizing"]
    assert d["found"], d["reason"]
    for part in ("hand", "environment"):
        assert all(v >= 0.0 for v in d[part].values()), d[part]
    assert d["pole"]["modulus"] > 1.0
    assert d["w"] > st["w_c"]
    assert_allclose(d["pole"]["growth_rate"], math.log(d["pole"]["modulus"]) / 0.005)
    p = models.PAPER_PLANT
    assert d["plant"] == {
        "mv": p.mv,
        "bv": p.bv,
        "tau1": p.tau1,
        "tau2": p.tau2,
        "te": p.te,
        "delay": 0,
    }


def test_the_simulator_grows_at_the_reported_rate() -> None:
    a = solver.analyze(KC, gains=PAPER_GAINS, scaling=PAPER_SCALING)
    d = a.stability.destabilizing
    assert d is not None and d.pole is not None
    exp = d.experiment(duration=2.0)
    r = solver.simulate(KC, gains=PAPER_GAINS, scaling=PAPER_SCALING, experiment=exp)
    assert not r.verdict.bounded and r.verdict.diverged_at is not None
    y = np.asarray(r.series.fm_command, dtype=float)
    periods = (y.size * 0.005) * d.pole.frequency
    assert periods > 15  # the fit spans many periods
    rate = _envelope_rate(y, 0.005, y.size // 3)
    assert_allclose(rate, d.pole.growth_rate, rtol=RTOL_GROWTH)


def test_certified_gains_have_no_destabilizing_section() -> None:
    d = solver.tune(KC, scaling={"af": 6e6}).to_dict()
    a = solver.analyze(KC, gains=d["gains"], scaling=d["scaling"]).to_dict()
    assert a["stability"]["certified"] and "destabilizing" not in a["stability"]


def test_a_shallow_failure_is_marginal() -> None:
    # Just above w_c the failure is too shallow for a hand acting through the hold.
    c = sim.FPController(100.0, 2.0, 48.0, 6e6, 5e4, 0.005)
    d = destabilizing_pair(c, KC, models.PAPER_PLANT, 34.84, 60.0)
    assert not d.found and "marginal" in d.reason
    assert d.to_dict() == {"found": False, "reason": d.reason}


@pytest.mark.parametrize(
    ("hand", "ks", "bs"),
    [((0.2, 1.0, 100.0), None, 0.0), ((0.0, 0.5, 2e4), 5.0, 1e-3), ((1.0, 3.0, 0.0), 0.3, 0.1)],
)
def test_loop_poles_are_python_control_s(
    hand: tuple[float, float, float], ks: float | None, bs: float
) -> None:
    p = models.PAPER_PLANT
    c = sim.FPController(100.0, 2.0, 48.0, 6e6, 5e4, p.te)
    h = sim.Hand(mass=hand[0], damping=hand[1], stiffness=hand[2])
    loop = sim.linear_loop(c, KC, p, hand=h, sample_stiffness=ks, sample_damping=bs)
    ref = np.sort_complex(np.linalg.eigvals(loop.A))
    sample = None if ks is None else Termination(0.0, bs, ks)
    got = np.sort_complex(loop_poles(c, KC, p, Termination(*hand), sample))
    assert_allclose(got, ref, atol=1e-9)


def test_a_sample_mass_is_integrated_exactly() -> None:
    # A massive sample: the pole of the loop matrix is the simulated growth (no pair needed).
    p = models.PAPER_PLANT
    c = sim.FPController(100.0, 2.0, 48.0, 6e6, 5e4, p.te)
    hand, sample = Termination(0.0, 0.5, 2.3e4), Termination(6e-5, 0.0, 0.034)
    z = loop_poles(c, KC, p, hand, sample)[0]
    assert abs(z) > 1.0
    exp = {
        "duration": 1.5,
        "gap": 0.0,
        "saturation": None,
        "hand": hand.to_dict(),
        "operator": {"mode": "force", "push_force": 1e-3},
        "interaction": {
            "law": "linear",
            "sample_mass": 6e-5,
            "sample_damping": 0.0,
            "sample_stiffness": 0.034,
        },
    }
    r = sim.approach_retract(c, KC, experiment=exp)
    rate = _envelope_rate(r.series["fm_command"], p.te, r.series["t"].size // 3)
    assert_allclose(rate, math.log(abs(z)) / p.te, rtol=RTOL_GROWTH)


def test_sample_mass_needs_a_spring() -> None:
    with pytest.raises(models.ValidationError, match="sample_mass"):
        sim.Interaction(law="linear", sample_mass=1e-3)


# -- time-domain evidence: delay and operator damping ---------------------------------------
#: Random passive environments per case.
N_RANDOM = 100


#: Highest resonance of a random sample (rad/s): half the Nyquist frequency of Te = 5 ms.
#: Above it a sample's mode aliases into the band, which the certificate does not cover
#: (test_a_sample_resonating_at_the_sampling_rate_grows_inside_the_band).
SAMPLE_MODE_MAX = 0.5 * math.pi / 0.005


def _random_hand_and_sample(rng: np.random.Generator, kc: float, b_min: float) -> tuple:
    """A hand (damping >= b_min, some just above it) and a passive sample behind kc."""
    hand = {
        "mass": rng.uniform(0.05, 1.0),
        "damping": b_min + 10 ** rng.uniform(-3, 1),
        "stiffness": 10 ** rng.uniform(1.5, 3),
    }
    ks = kc * 10 ** rng.uniform(-2, 3)
    ms = 0.0 if rng.uniform() < 0.5 else 10 ** rng.uniform(-6, -1)
    if ms and math.sqrt((kc + ks) / ms) > SAMPLE_MODE_MAX:
        ms = (kc + ks) / SAMPLE_MODE_MAX**2 * 10 ** rng.uniform(0, 1)
    env = {
        "law": "linear",
        "sample_stiffness": ks,
        "sample_damping": 10 ** rng.uniform(-9, -1),
        "sample_mass": ms,
    }
    return hand, env


def _inside_the_band(
    gains: dict[str, float],
    scaling: dict[str, float],
    plant: models.Plant,
    w_c: float,
    b_min: float,
    n: int,
    simulated: int,
    *,
    above_only: bool = True,
) -> int:
    """Random passive hands (damping >= b_min) and samples: poles and verdicts agree.

    Llewellyn's certificate holds on the band, up to its first failure w_c (rad/s); above
    it passive terminations may make the loop grow, below it none may. Each pole is the
    sampled loop's (``loop_poles``); the first ``simulated`` cases are also run, and the
    verdict is bounded exactly when no pole is outside the unit circle. Returns the number
    of cases that grow. ``above_only``: also require every growing pole above w_c. That is
    an observation, not a theorem: a band-limited certificate excludes poles *on* the unit
    circle below w_c, but a pole born above w_c (where the conditions fail) may move, outside
    the circle, to a lower frequency; with a delay the failure above the band is deep and
    this happens (the delayed tunings below).
    """
    rng = np.random.default_rng(16)
    c = sim.FPController(
        gains["kfp"], gains["bfp"], gains["gn"], scaling["af"], scaling["ad"], 0.005, plant.delay
    )
    growing = 0
    for i in range(n):
        hand, env = _random_hand_and_sample(rng, KC, b_min)
        sample = Termination(env["sample_mass"], env["sample_damping"], env["sample_stiffness"])
        z = loop_poles(c, KC, plant, Termination(**hand), sample)
        out = z[np.abs(z) > 1.0 + 1e-9]
        w_out = np.abs(np.angle(out)) / 0.005
        if above_only:
            assert np.all(w_out > w_c), (hand, env, out, w_out)
        growing += bool(out.size)
        if i < simulated:
            exp = {
                "duration": 8.0,
                "gap": 0.0,
                "saturation": None,
                "hand": hand,
                "interaction": env,
                "operator": {"mode": "force", "push_force": 0.05},
            }
            run = sim.approach_retract(c, KC, plant=plant, experiment=exp)
            # A pole of modulus 1 + 1e-4 grows by e^1.6 in 8 s: the verdict sees it.
            slow = out.size and float(np.max(np.abs(out))) < 1.0 + 1e-3
            if not slow:
                assert run.verdict.bounded == (out.size == 0), (hand, env, out, run.verdict)
    return growing


def _grows_as_reported(d: dict[str, Any], **request: Any) -> None:
    assert d["found"], d["reason"]
    exp = pair_experiment(d["hand"], d["environment"], duration=3.0)
    r = solver.simulate(KC, experiment=exp, **request)
    assert not r.verdict.bounded
    y = np.asarray(r.series.fm_command, dtype=float)
    assert y.size * 0.005 * d["pole"]["frequency"] > 15
    rate = _envelope_rate(y, 0.005, y.size // 3)
    assert_allclose(rate, d["pole"]["growth_rate"], rtol=RTOL_GROWTH)


@pytest.mark.parametrize("delay", [1, 2])
def test_delay_no_growth_inside_the_certified_band(delay: int) -> None:
    t = solver.tune(KC, scaling={"af": 6e6}, plant={"delay": delay}).to_dict()
    st = t["stability"]
    assert t["status"] == "optimal" and st["certified"]
    plant = models.Plant(delay=delay)
    growing = _inside_the_band(
        t["gains"], t["scaling"], plant, st["w_c"], 0.0, N_RANDOM, 20, above_only=False
    )
    # With the delay the failure above the band is deep: ordinary hands and samples (and a
    # rigid contact without a hand) grow, as a band-limited certificate allows; some of those
    # poles reach frequencies below w_c (see _inside_the_band).
    assert growing > 0
    c = sim.FPController(**t["gains"], **t["scaling"], te=0.005, delay=delay)
    z = loop_poles(c, KC, plant)[0]
    assert abs(z) > 1.0 and abs(np.angle(z)) / 0.005 > st["w_c"]


def test_no_growth_inside_the_band_without_delay() -> None:
    # Without a sample mass none of these grows at all (test_sim_linear); a resonant sample
    # above the band can, but only above w_c.
    t = solver.tune(KC, scaling={"af": 6e6}).to_dict()
    _inside_the_band(
        t["gains"], t["scaling"], models.PAPER_PLANT, t["stability"]["w_c"], 0.0, N_RANDOM, 20
    )


@pytest.mark.parametrize("delay", [1, 2])
def test_delay_grows_with_the_constructed_terminations(delay: int) -> None:
    # The paper's gains on a band to 100 rad/s fail at this delay; the pair is built on the
    # delayed loop (FPController(delay=d), the delayed two-port) and the simulation, which
    # carries plant.delay, grows at its pole's rate.
    request = {
        "gains": PAPER_GAINS,
        "scaling": PAPER_SCALING,
        "plant": {"delay": delay},
        "band": {"w_max": 100.0},
    }
    a = solver.analyze(KC, **request).to_dict()
    st = a["stability"]
    assert not st["llewellyn_on_band"]
    assert st["destabilizing"]["plant"]["delay"] == delay
    _grows_as_reported(st["destabilizing"], **request)


#: An operator damping at which the paper's gains are certified on its band, and not at 0.
B_OPERATOR = 0.5


def test_operator_damping_no_growth_inside_the_band_with_hands_at_least_b() -> None:
    at_b = solver.analyze(KC, gains=PAPER_GAINS, scaling=PAPER_SCALING, operator_damping=B_OPERATOR)
    assert at_b.stability.certified and at_b.stability.w_c is not None
    _inside_the_band(
        PAPER_GAINS, PAPER_SCALING, models.PAPER_PLANT, at_b.stability.w_c, B_OPERATOR, N_RANDOM, 20
    )


def test_operator_damping_below_b_a_destabilizing_pair_exists() -> None:
    below = solver.analyze(KC, gains=PAPER_GAINS, scaling=PAPER_SCALING, operator_damping=0.0)
    assert not below.stability.certified
    _grows_as_reported(
        below.to_dict()["stability"]["destabilizing"], gains=PAPER_GAINS, scaling=PAPER_SCALING
    )


def test_pair_inside_the_band_when_the_failure_there_is_deep() -> None:
    # On the paper's band (to 35 rad/s) the failure from 34.83 is too shallow for a hand
    # acting through the hold: the pair is built above it. On a band to 300 rad/s it is
    # built inside.
    narrow = solver.analyze(KC, gains=PAPER_GAINS, scaling=PAPER_SCALING).to_dict()
    assert narrow["stability"]["destabilizing"]["in_band"] is False
    assert "above the band" in narrow["stability"]["destabilizing"]["reason"]
    wide = solver.analyze(KC, gains=PAPER_GAINS, scaling=PAPER_SCALING, band={"w_max": 300.0})
    d = wide.to_dict()["stability"]["destabilizing"]
    assert d["found"] and d["in_band"] is True and d["w"] <= 300.0


def test_robust_counterexample_gives_the_pair_on_its_plant() -> None:
    t = solver.tune(KC, scaling={"af": 6e6}).to_dict()
    p = models.PAPER_PLANT
    box = {n: [0.8 * getattr(p, n), 1.2 * getattr(p, n)] for n in ("mv", "bv", "tau1", "tau2")}
    box["te"] = [0.98 * p.te, 1.02 * p.te]
    a = solver.analyze(KC, gains=t["gains"], scaling=t["scaling"], uncertainty=box).to_dict()
    st = a["stability"]
    assert st["certified"] and st["robust"]["certified"] is False
    ce, d = st["robust"]["counterexample"], st["destabilizing"]
    assert d["found"], d["reason"]
    assert (d["plant"]["mv"], d["plant"]["bv"], d["plant"]["te"]) == (ce["mv"], ce["bv"], ce["te"])
    plant = models.Plant(mv=ce["mv"], bv=ce["bv"], te=ce["te"])
    c = sim.FPController(**t["gains"], **t["scaling"], te=ce["te"])
    z = loop_poles(c, KC, plant, Termination(**d["hand"]), Termination(**d["environment"]))[0]
    assert_allclose(abs(z), d["pole"]["modulus"], rtol=1e-12)
    assert abs(z) > 1.0


def test_a_sample_resonating_at_the_sampling_rate_grows_inside_the_band() -> None:
    # Llewellyn's certificate is exact for terminations passive as sampled impedances. A
    # physical sample is passive in continuous time; one whose resonance sits at the
    # sampling rate (2.9 µg on 1.93 N/m behind kc: 1223 rad/s, 2π/Te = 1257 rad/s) aliases
    # to the band and makes certified gains grow at 33 rad/s, below their w_c, with the
    # default hand or none. Pinned: the certificate does not cover such a sample.
    t = solver.tune(KC, scaling={"af": 6e6}).to_dict()
    st = t["stability"]
    assert st["certified"] and st["w_c"] >= 35.0 - 1e-6
    c = sim.FPController(**t["gains"], **t["scaling"], te=0.005)
    hand, sample = Termination(0.2, 1.0, 100.0), Termination(2.9e-6, 0.0, 1.93)
    assert math.sqrt((KC + sample.stiffness) / sample.mass) > 0.95 * 2 * math.pi / 0.005
    z = loop_poles(c, KC, models.PAPER_PLANT, hand, sample)[0]
    w = abs(np.angle(z)) / 0.005
    assert abs(z) > 1.0 and w < st["w_c"]
    exp = pair_experiment(hand.to_dict(), sample.to_dict(), duration=8.0)
    r = solver.simulate(KC, gains=t["gains"], scaling=t["scaling"], experiment=exp)
    assert not r.verdict.bounded
    y = np.asarray(r.series.fm_command, dtype=float)
    assert_allclose(
        _envelope_rate(y, 0.005, y.size // 3), math.log(abs(z)) / 0.005, rtol=RTOL_GROWTH
    )
    # The handle free (no hand at all), the sample alone grows too, inside the band.
    z_free = loop_poles(c, KC, models.PAPER_PLANT, None, sample)[0]
    assert abs(z_free) > 1.0 and abs(np.angle(z_free)) / 0.005 < st["w_c"]
    # A rigid sample, or the same one damped (1e-3 N·s/m), does not.
    assert abs(loop_poles(c, KC, models.PAPER_PLANT, hand, None)[0]) <= 1.0 + 1e-12
    damped = Termination(sample.mass, 1e-3, sample.stiffness)
    assert abs(loop_poles(c, KC, models.PAPER_PLANT, hand, damped)[0]) <= 1.0 + 1e-12


def test_port_2_active_the_sample_alone_closes_the_loop() -> None:
    # Gains whose C2 < 0 where the port-1 construction does not verify: the sample alone
    # (no hand), matched on the simulated loop, grows.
    c = sim.FPController(5e4, 0.5, 5000.0, 6e6, 5e4, 0.005)
    d = destabilizing_pair(c, KC, models.PAPER_PLANT, 10.0)
    assert d.found and d.condition == "c2" and d.hand is None, d.reason
    assert d.environment is not None and d.pole is not None
    assert min(d.environment.to_dict().values()) >= 0.0 and d.environment.damping > 0.0
    z = loop_poles(c, KC, models.PAPER_PLANT, None, d.environment)[0]
    assert_allclose(abs(z), d.pole.modulus, rtol=1e-12)
    assert abs(z) > 1.0
    r = sim.approach_retract(c, KC, experiment=d.experiment(duration=1.0))
    assert not r.verdict.bounded and r.verdict.diverged_at is not None
