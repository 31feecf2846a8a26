"""Tuning with delay, operator damping and uncertainty: the finite-plant engine and its pieces."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, solver
from bilatune.solver import sip
from bilatune.solver.fp import BFP_FLOOR, G_CEIL
from bilatune.solver.options import TuneOptions
from bilatune.solver.robust_tune import (
    algebraic_bounds,
    box_corners,
    worst_corner,
)
from bilatune.solver.tune import context
from tests.helpers import random_plant

PAPER = models.Plant()


def _reference_conditions(
    kfp: float, bfp: float, g: float, plant: models.Plant, w: np.ndarray, d: int, b: float
) -> np.ndarray:
    """The normalized conditions from models.admittance (af = ad = 1, gn = g)."""
    p11, p12, p21, p22 = models.admittance(
        1.0, 1.0, kfp, bfp, g, w, plant, delay=d, operator_damping=b
    )
    w12 = p12 * p21
    c3 = 2.0 * p11.real * p22.real - np.abs(w12) - w12.real
    u = np.tan(0.5 * w * plant.te) ** 2
    return np.array(
        [
            p11.real / np.abs(p11),
            p22.real / np.abs(p22),
            c3 / (2.0 * np.abs(p11) * np.abs(p22) + 2.0 * np.abs(w12)) * (1.0 + u) / u,
        ]
    )


@pytest.mark.parametrize("seed", range(6))
def test_normalized_conditions_are_the_two_port_of_models(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plant = random_plant(rng)
    kfp, bfp = float(10 ** rng.uniform(0, 3)), float(10 ** rng.uniform(-1, 1))
    g = float(10 ** rng.uniform(-3, 0))
    d, b = int(rng.integers(0, 4)), float(rng.choice([0.0, 0.5, 2.0]))
    w = np.geomspace(0.1, 0.9 * plant.nyquist, 200)
    n = w.shape[0]
    mine = sip.normalized_conditions(
        kfp, bfp, g, np.full(n, plant.mv), np.full(n, plant.bv), np.full(n, plant.te), w, d, b
    )
    ref = _reference_conditions(kfp, bfp, g, plant, w, d, b)
    assert_allclose(mine, ref, rtol=1e-9, atol=1e-9)
    # The signs are those of models.llewellyn_normalized's conditions.
    c = models.llewellyn_normalized(kfp, bfp, g, w, plant, delay=d, operator_damping=b)
    for i in range(3):
        decided = np.abs(ref[i]) > 1e-9
        assert np.array_equal(np.sign(mine[i][decided]), np.sign(c[i][decided]))


@pytest.mark.parametrize("seed", range(6))
def test_normalized_conditions_of_stacked_gains_are_bit_equal_to_one_call_each(
    seed: int,
) -> None:
    # The SIP's constraint Jacobian stacks its 6 perturbed gain triples in one call: the
    # numbers must be those of 6 calls, bit for bit (else the tuned gains move).
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    mv, bv = 10 ** rng.uniform(-4, -2, n), 10 ** rng.uniform(-3, -1, n)
    te = 10 ** rng.uniform(-3.5, -2.5, n)
    w = rng.uniform(0.01, 0.99, n) * np.pi / te
    d, b = int(rng.integers(0, 4)), float(rng.choice([0.0, 0.5, 2.0]))
    gains = np.exp(np.log([1e2, 0.3, 0.05]) + rng.uniform(-3, 3, (6, 3)))
    one = [sip.normalized_conditions(*row, mv, bv, te, w, d, b) for row in gains]
    stacked = sip.normalized_conditions(*gains.T[:, :, None], mv, bv, te, w, d, b)
    assert stacked.shape == (3, 6, n)
    for i, c in enumerate(one):
        assert np.array_equal(stacked[:, i].view(np.uint64), c.view(np.uint64))


def test_normalized_conditions_that_overflow_count_as_failed_without_warnings() -> None:
    # Gains and a damping far beyond any device (an extreme generated request): the
    # two-port's arithmetic overflows (inf/inf); the SIP must read a failed point, not NaN.
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(3000):
        kfp, bfp, g = 10 ** rng.uniform(-200, 200, 3)
        mv, bv = 10 ** rng.uniform(-3, 3, 1), 10 ** rng.uniform(-4, 3, 1)
        te = 10 ** rng.uniform(-5, -1, 1)
        w = np.pi / te * rng.uniform(1e-6, 0.999, 1)
        b = float(10 ** rng.uniform(-6, 300)) if rng.uniform() < 0.7 else 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            c = sip.normalized_conditions(kfp, bfp, g, mv, bv, te, w, int(rng.integers(0, 3)), b)
        assert not np.isnan(c).any()
        seen += int((c == -1.0).any())  # a failed point (where the arithmetic overflowed)
    assert seen > 100  # the overflowing points were reached
    # One where w12/den² overflowed: a damping of 2e159 on tiny gains.
    c = sip.normalized_conditions(
        8e-55,
        1.3e-158,
        4.9e-96,
        np.array([4.9]),
        np.array([0.023]),
        np.array([5.6e-5]),
        np.array([43271.6]),
        0,
        2.08e159,
    )
    assert not np.isnan(c).any() and (c >= -1.0).all()


def _limits(p: models.Plant, kfp: float, bfp: float) -> tuple[float, ...]:
    """(Gn_lim·Ad/Af, −Bfp_min, Kfp_max, Bfp_max): each larger is looser."""
    return (
        models.gn_limit_normalized(kfp, bfp, p),
        -models.bfp_min(kfp, p),
        models.kfp_max(p),
        models.bfp_max(p),
    )


@pytest.mark.parametrize("seed", range(20))
def test_the_worst_corner_is_the_worst_plant_of_every_algebraic_limit(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    p = models.Plant(
        mv=float(rng.uniform(0.05, 2.0)),
        bv=float(rng.uniform(0.01, 2.0)),
        te=float(rng.uniform(1e-4, 2e-2)),
    )
    rel = rng.uniform(0.0, 0.5, size=3)
    box = tuple(
        (n, getattr(p, n) * (1 - r), getattr(p, n) * (1 + r))
        for n, r in zip(("mv", "bv", "te"), rel, strict=True)
    )
    wc = worst_corner(p, box)
    kfp, bfp = float(10 ** rng.uniform(0, 4)), float(10 ** rng.uniform(-1, 1))
    worst = _limits(wc, kfp, bfp)
    ab = algebraic_bounds(p, box)
    assert (ab.kfp_max, ab.bfp_max) == (worst[2], worst[3])
    pts = [*box_corners(p, box)]
    for _ in range(50):
        pts.append(replace(p, **{n: float(rng.uniform(lo, hi)) for n, lo, hi in box}))
    for q in pts:
        lim = _limits(q, kfp, bfp)
        for a, w in zip(lim, worst, strict=True):
            assert a >= w * (1 - 1e-14) - 1e-14 * abs(w)


def test_box_corners_are_the_eight_corners_worst_first() -> None:
    box = (("mv", 0.32, 0.48), ("bv", 0.08, 0.12), ("te", 0.0049, 0.0051))
    cs = box_corners(PAPER, box)
    assert len(cs) == 8
    assert (cs[0].mv, cs[0].bv, cs[0].te) == (0.32, 0.08, 0.0051)
    assert len({(c.mv, c.bv, c.te) for c in cs}) == 8


def _problem(s: float, af: float = 6e6) -> tuple[sip.SipProblem, object]:
    opts = TuneOptions.build(scaling={"af": af, "ad": 5e4})
    ctx = context(opts)
    wc, wn, wb = ctx.solve_weights()
    p = ctx.plant
    pb = sip.SipProblem(
        s,
        wc,
        wn / p.bv,
        wb / p.bv,
        ctx.margin,
        ctx.band.w_min,
        ctx.band.w_max,
        sip.AlgebraicBounds(p.te, p.bv, ctx.kfp_max, ctx.bfp_max),
        ctx.k_lo(s),
        BFP_FLOOR,
        ctx.g_lo(),
        G_CEIL,
    )
    return pb, ctx


def _exact_oracle(pb: sip.SipProblem):  # type: ignore[no-untyped-def]
    def oracle(k: float, b: float, g: float, pl: models.Plant) -> list[float]:
        c = models.llewellyn_certificate(k, b, g, pl, w_min=pb.w_min, w_max=pb.w_max)
        if c.certified:
            return []
        return [c.w_c if c.w_c is not None and c.w_c <= pb.w_max else pb.w_max]

    return oracle


@pytest.mark.parametrize("kc", [0.05, 0.7, 2.4, 11.0, 48.0])
def test_the_finite_plant_engine_finds_the_exact_engines_optimum(kc: float) -> None:
    """On the nominal plant without delay both engines solve one problem: same optimum."""
    r = solver.tune(kc, scaling={"af": 6e6, "ad": 5e4})
    assert r.status == "optimal"
    s = 6e6 * kc / 5e4
    pb, _ = _problem(s)
    res = sip.solve_sip(pb, [PAPER], _exact_oracle(pb), (100.0, 2.0, 1e-3))
    assert res.ok
    assert r.transparency.objective is not None
    j = res.objective
    # The cuts' relative margin (1e-7) and the exact engine's (1e-9) differ: J by ~1e-8.
    assert abs(j / r.transparency.objective - 1.0) < 1e-6
    assert r.gains is not None
    assert_allclose(res.x[0], r.gains.kfp, rtol=1e-5)
    assert_allclose(res.x[1], r.gains.bfp, rtol=1e-5)
    assert math.isfinite(j)


def test_the_llewellyn_plot_draws_each_conditions_envelope_over_the_box() -> None:
    from bilatune.solver.plotdata import llewellyn_data

    unc = {"mv": [0.32, 0.48], "bv": [0.08, 0.12], "te": [0.0049, 0.0051]}
    kw = {"gains": {"kfp": 100, "bfp": 2, "gn": 48}, "scaling": {"af": 6e6, "ad": 5e4}}
    d = llewellyn_data(2.4, uncertainty=unc, **kw)
    assert "envelope" not in llewellyn_data(2.4, **kw)
    env = d["envelope"]
    assert env["plants"] == 125
    w = np.asarray(d["w"])
    corner = models.Plant(mv=0.32, bv=0.12, te=0.0051)
    cc = models.llewellyn(6e6, 5e4, 100, 2, 48, w, corner)
    for i, name in enumerate(("c1", "c2", "c3")):
        lo = np.array([np.nan if v is None else v for v in env[name]["min"]])
        hi = np.array([np.nan if v is None else v for v in env[name]["max"]])
        nominal = np.asarray(d[name])
        ok = np.isfinite(lo)
        assert ok.sum() > 0.9 * w.size
        # The symmetric box's grid holds the nominal plant and this corner.
        assert np.all(lo[ok] <= nominal[ok]) and np.all(nominal[ok] <= hi[ok])
        assert np.all(lo[ok] <= cc[i][ok]) and np.all(cc[i][ok] <= hi[ok])
        assert np.any(hi[ok] - lo[ok] > 1e-3 * np.abs(nominal[ok]).max())


# -- the engine's answers -------------------------------------------------------------------
SCALING = {"af": 6e6, "ad": 5e4}
PAPER_BOX = {
    "mv": [0.32, 0.48],
    "bv": [0.08, 0.12],
    "tau1": [0.8 * PAPER.tau1, 1.2 * PAPER.tau1],
    "tau2": [0.8 * PAPER.tau2, 1.2 * PAPER.tau2],
    "te": [0.98 * PAPER.te, 1.02 * PAPER.te],
}


def _g(r: solver.TuneResult) -> float:
    assert r.gains is not None
    return r.gains.gn * r.scaling.ad / r.scaling.af


def test_robustness_matters_on_the_paper_box() -> None:
    from tests.models.test_robust import _nominal_ok, _plants

    nominal = solver.tune(2.4, scaling=SCALING, uncertainty=PAPER_BOX)
    # tune with uncertainty robust-tunes; the nominal tuning's gains, certified on the box:
    plain = solver.tune(2.4, scaling=SCALING)
    assert plain.gains is not None
    an = solver.analyze(
        2.4, gains=plain.gains.to_dict(), scaling=SCALING, uncertainty=PAPER_BOX
    ).to_dict()["stability"]["robust"]
    assert an["certified"] is False
    ce = an["counterexample"]
    assert ce["value"] < 0.0 and 0.01 <= ce["w"] <= 35.0
    p = models.Plant(mv=ce["mv"], bv=ce["bv"], te=ce["te"])
    for n in ("mv", "bv", "te"):
        assert PAPER_BOX[n][0] <= ce[n] <= PAPER_BOX[n][1]
    assert not models.llewellyn_certificate(
        plain.gains.kfp, plain.gains.bfp, _g(plain), p, 0.01, 35.0
    ).certified
    # The robust tuning's gains: certified on the box, and at 10,000 of its plants.
    r = nominal
    assert r.status == "optimal" and r.gains is not None and r.stability is not None
    assert r.stability.certified is True and r.stability.method == "exact"
    rob = r.stability.robust
    assert rob is not None and rob.certified is True and rob.counterexample is None
    box = {n: (PAPER_BOX[n][0], PAPER_BOX[n][1]) for n in ("mv", "bv", "te")}
    ok = _nominal_ok(
        r.gains.kfp, r.gains.bfp, _g(r), _plants(box, 10_000, np.random.default_rng(7)), 0.01, 35.0
    )
    assert ok.all()
    tr = r.transparency
    assert tr is not None and tr.objective is not None and plain.transparency is not None
    assert tr.robustness_cost == pytest.approx(tr.objective / plain.transparency.objective)
    assert tr.robustness_cost > 1.0
    assert tr.robustness_driver in ("mv", "bv", "te")
    assert tr.robustness_intervals is not None
    assert set(tr.robustness_intervals) == {"mv", "bv", "te"}
    assert all(v >= 1.0 - 1e-6 for v in tr.robustness_intervals.values())
    # The algebraic limits hold at their worst corner of the box.
    worst = models.Plant(mv=0.32, bv=0.08, te=PAPER_BOX["te"][1])
    assert r.gains.kfp < models.kfp_max(worst)
    assert models.bfp_min(r.gains.kfp, worst) < r.gains.bfp < models.bfp_max(worst)
    assert _g(r) <= 0.9 * models.gn_limit_normalized(r.gains.kfp, r.gains.bfp, worst)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_delay_tuning_is_certified_by_the_exact_certificate_with_that_delay(d: int) -> None:
    from bilatune.models.robust import general_certificate

    r = solver.tune(2.4, scaling=SCALING, plant={"delay": d})
    assert r.status == "optimal" and r.gains is not None and r.stability is not None
    assert r.stability.certified is True and r.stability.method == "exact"
    k, b, g = r.gains.kfp, r.gains.bfp, _g(r)
    p = models.Plant(delay=d)
    assert general_certificate(k, b, g, p, 0.01, 35.0, delay=d).certified
    w = np.geomspace(0.01, 35.0, 20_000)
    c = models.llewellyn_normalized(k, b, g, w, p, delay=d)
    assert min(float(np.min(x)) for x in c) >= 0.0
    assert "llewellyn" in r.active  # the delay's conditions bind: the tuning used them


def test_operator_damping_gains_transparency() -> None:
    from bilatune.models.robust import general_certificate

    objectives = {}
    for b in (0.0, 0.5, 1.0, 2.0):
        r = solver.tune(2.4, scaling=SCALING, operator_damping=b)
        assert r.status == "optimal" and r.stability is not None and r.gains is not None
        assert r.stability.certified is True
        assert general_certificate(
            r.gains.kfp, r.gains.bfp, _g(r), PAPER, 0.01, 35.0, operator_damping=b
        ).certified
        assert r.transparency is not None and r.transparency.objective is not None
        objectives[b] = r.transparency.objective
        if b >= 1.0:
            # Certified for hands with damping >= b, not for every passive operator.
            c0 = general_certificate(r.gains.kfp, r.gains.bfp, _g(r), PAPER, 0.01, 35.0)
            assert c0.certified is False
    assert objectives[0.5] < objectives[0.0]
    assert objectives[1.0] < objectives[0.5]
    assert objectives[2.0] < objectives[1.0]


def test_sweep_items_equal_their_single_tunes() -> None:
    from bilatune.solver import fp, robust_tune

    kcs = [0.3, 2.4, 17.0, 2.4, 0.05]
    for extra in (
        {"plant": {"delay": 1}},
        {"operator_damping": 0.7},
        {"uncertainty": {"mv": [0.36, 0.44], "bv": [0.09, 0.11]}},
        # the paper's ±20 % box: cases of a chunk certified side by side, a repeated kc
        {"uncertainty": {"mv": [0.32, 0.48], "bv": [0.08, 0.12], "te": [0.0049, 0.0051]}},
    ):
        fp.clear_cache()
        robust_tune.clear_cache()
        items = solver.sweep(kcs, scaling=SCALING, chunksize=4, **extra)
        for kc, item in zip(kcs, items, strict=True):
            fp.clear_cache()
            robust_tune.clear_cache()
            one = solver.tune(kc, scaling=SCALING, **extra)
            a, b = one.to_dict(), item.to_dict()
            a.pop("solver")
            b.pop("solver")
            assert a == b, (kc, extra)
            assert one.status == "optimal"


def test_pareto_points_with_delay_are_certified_with_that_delay() -> None:
    """The front with plant.delay 1: each point proven on the delayed two-port (the paper's
    front fails there at its stiff end, so the delay must be solved for, not ignored)."""
    from bilatune.models.robust import general_certificate

    r = solver.pareto(2.4, points=6, scaling=SCALING, plant={"delay": 1})
    assert r.status == "optimal" and len(r.points) == 6
    p1 = models.Plant(delay=1)
    for pt in r.points:
        g = pt.gains.gn * SCALING["ad"] / SCALING["af"]
        assert pt.certified is True
        assert general_certificate(pt.gains.kfp, pt.gains.bfp, g, p1, 0.01, 35.0).certified
    plain = solver.pareto(2.4, points=6, scaling=SCALING)
    assert not all(
        general_certificate(
            pt.gains.kfp, pt.gains.bfp, pt.gains.gn * 5e4 / 6e6, p1, 0.01, 35.0
        ).certified
        for pt in plain.points
    )


@pytest.mark.parametrize("seed", range(4))
def test_robust_tunings_on_random_boxes_hold_at_10000_plants(seed: int) -> None:
    """No false certificate: a robust tuning's gains pass the exact nominal certificate at
    10,000 random plants of their box (corners included), and the two-port is stable there."""
    from bilatune.solver.sip import spectral_radius
    from tests.models.test_robust import _nominal_ok, _plants

    rng = np.random.default_rng(1600 + seed)
    kc = float(np.exp(rng.uniform(np.log(0.05), np.log(40.0))))
    rel = rng.uniform(0.02, 0.2, size=3)
    box = {
        "mv": (0.4 * (1 - rel[0]), 0.4 * (1 + rel[0])),
        "bv": (0.1 * (1 - rel[1]), 0.1 * (1 + rel[1])),
        "te": (0.005 * (1 - rel[2] / 10), 0.005 * (1 + rel[2] / 10)),
    }
    w_max = float(rng.uniform(15.0, 34.0))
    r = solver.tune(
        kc,
        scaling=SCALING,
        band={"w_max": w_max},
        uncertainty={k: list(v) for k, v in box.items()},
    )
    assert r.status == "optimal", r.diagnosis
    assert r.stability is not None and r.stability.robust is not None
    assert r.stability.robust.certified is True
    k, b, g = r.gains.kfp, r.gains.bfp, _g(r)  # type: ignore[union-attr]
    plants = _plants(box, 10_000, rng)
    assert _nominal_ok(k, b, g, plants, 0.01, w_max).all()
    for mv, bv, te in plants[:200]:
        assert spectral_radius(k, b, g, models.Plant(mv=mv, bv=bv, te=te), 0, 0.0) < 1.0


def test_an_undecided_box_is_infeasible_with_a_diagnosis_never_certified(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With a budget too small for the certificate to decide, no gains are returned."""
    from bilatune.solver import fp, robust_tune

    monkeypatch.setattr(robust_tune, "MAX_BOXES", 1)
    monkeypatch.setattr(robust_tune, "INFLATIONS", (1.5,))
    fp.clear_cache()
    robust_tune.clear_cache()
    try:
        r = solver.tune(2.4, scaling=SCALING, uncertainty=PAPER_BOX)
    finally:
        robust_tune.clear_cache()
    assert r.status == "infeasible" and r.gains is None
    assert r.stability is not None and r.stability.certified is False
    assert r.stability.robust is not None and r.stability.robust.certified is None
    assert r.diagnosis is not None and r.diagnosis.reason == "robust_undecided"
    assert "uncertainty" in r.diagnosis.conflicts
    assert any("narrow the uncertainty" in s for s in r.diagnosis.relax)


def test_without_delay_damping_or_uncertainty_the_exact_engine_answers() -> None:
    from bilatune.solver.tune import general_case

    opts = TuneOptions.build(scaling=SCALING, plant={"delay": 0}, operator_damping=0.0)
    assert general_case(opts, context(opts)) is None
    a = solver.tune(2.4, scaling=SCALING).to_dict()
    b = solver.tune(2.4, scaling=SCALING, plant={"delay": 0}, operator_damping=0.0).to_dict()
    a.pop("solver")
    b.pop("solver")
    assert a == b
    assert "robustness_cost" not in a["transparency"] and "robust" not in a["stability"]


def test_robust_tuning_with_operator_damping_reports_its_cost() -> None:
    """The nominal tuning of the cost is proven on the nominal plant, not on the box."""
    box = {"mv": [0.32, 0.48], "bv": [0.08, 0.12], "te": [0.0049, 0.0051]}
    r = solver.tune(2.4, scaling=SCALING, uncertainty=box, operator_damping=0.5)
    nominal = solver.tune(2.4, scaling=SCALING, operator_damping=0.5)
    assert r.status == "optimal" and r.stability is not None and r.stability.robust is not None
    assert r.stability.robust.certified is True
    tr, tn = r.transparency, nominal.transparency
    assert tr is not None and tn is not None and tr.robustness_cost is not None
    assert tr.robustness_cost == pytest.approx(tr.objective / tn.objective)
    assert tr.robustness_cost > 1.0


def test_robust_tuning_with_delay_holds_at_random_plants_of_the_box() -> None:
    """Delay 1 on a ±20 % box: certified on the box, exact with that delay at 300 random
    plants and the corners, the two-port stable there."""
    from bilatune.models.robust import general_certificate
    from bilatune.solver.sip import spectral_radius
    from tests.models.test_robust import _plants

    box = {"mv": (0.32, 0.48), "bv": (0.08, 0.12), "te": (0.0049, 0.0051)}
    r = solver.tune(
        2.4, scaling=SCALING, plant={"delay": 1}, uncertainty={k: list(v) for k, v in box.items()}
    )
    assert r.status == "optimal" and r.gains is not None and r.stability is not None
    assert r.stability.robust is not None and r.stability.robust.certified is True
    k, b, g = r.gains.kfp, r.gains.bfp, _g(r)
    for mv, bv, te in _plants(box, 300, np.random.default_rng(11)):
        p = models.Plant(mv=mv, bv=bv, te=te, delay=1)
        assert general_certificate(k, b, g, p, 0.01, 35.0).certified
        assert spectral_radius(k, b, g, p, 1, 0.0) < 1.0


def test_an_infeasible_robust_tuning_reports_no_point_without_a_value() -> None:
    """No gains, so C2 and C3 have no Gn: the robust section's points are null, never a
    point whose value is NaN (found by schemathesis: the response broke its schema)."""
    r = solver.tune(
        2.4,
        scaling={"af": 6e6, "ad": 5e4},
        band={"w_max": 2.827433388230814},
        requirements={"contact_stiffness_ratio": 0.3, "free_motion_damping": 3},
        uncertainty={"bv": [0.05, 0.1], "mv": [0.2, 0.4], "te": [0.0025, 0.005]},
    ).to_dict()
    assert r["status"] == "infeasible"
    rob = r["stability"]["robust"]
    for key in ("worst", "counterexample"):
        assert rob[key] is None or math.isfinite(rob[key]["value"])


def test_spectral_radius_of_overflowing_gains_is_inf_not_an_error() -> None:
    """Gains whose two-port polynomial overflows floats: the float model says inf (reported
    as null in checks.twoport), where numpy's eigvals raised 'Array must not contain infs or
    NaNs' (a 422 naming the body for a valid request)."""
    from bilatune.solver import sip

    assert sip.spectral_radius(1e308, 1e308, 1e308, models.Plant(), 3, 1e300) == math.inf
    assert sip.spectral_radius(100.0, 2.0, 0.4, models.Plant(), 1, 0.0) < 1.0


_MV_BV_TE_BOX = {"mv": [0.32, 0.48], "bv": [0.08, 0.12], "te": [0.0049, 0.0051]}


@pytest.mark.parametrize("w_min", [1e-4, 1e-6, 1e-9])
def test_a_band_reaching_far_below_the_corners_finds_the_robust_gains_of_a_shorter_one(
    w_min: float,
) -> None:
    # C3 touches 0 like u = tan²(ωTe/2) and its float value is noise where u ~ eps: the
    # search's grids and cuts reached down to w_min, and its answers wandered (an objective of
    # 39.7 at 1e-4 rad/s, none at 1e-6 and 1e-9) where gains certified on the whole wider band
    # exist (those found from 0.01 rad/s, objective 37.3).
    def tune(w: float) -> solver.TuneResult:
        return solver.tune(2.4, scaling={"af": 6e6}, band={"w_min": w}, uncertainty=_MV_BV_TE_BOX)

    low, short = tune(w_min), tune(0.01)
    assert low.status == "optimal" and short.status == "optimal"
    assert low.stability.robust is not None and low.stability.robust.certified is True
    assert low.gains == tune(1e-3).gains  # below where u reaches U_GUIDE (4e-3 rad/s): one search
    assert low.transparency.objective == pytest.approx(short.transparency.objective, rel=1e-9)
