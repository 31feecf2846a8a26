"""The closed-form proof of infeasibility (``solver.infeasible``): exact, sound, sharp, used."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest
from flint import ctx as flint_ctx

from bilatune import models, solver
from bilatune.models._precision import ball_precision
from bilatune.models.llewellyn_poly import (
    a0_enclosure,
    llewellyn_certificate,
    llewellyn_certificates,
    llewellyn_coefficients,
)
from bilatune.solver import fp, infeasible
from bilatune.solver.options import Band, Requirements, Weights
from tests.helpers import while_the_ball_lock_is_held

PLANT = models.PAPER_PLANT
SCALING = {"af": 6e6}


def _ctx(w_max: float, d: float | None, plant: models.Plant = PLANT, w_min: float = 0.01):
    return fp.Context(
        plant, Band(w_min=w_min, w_max=w_max), 0.9, Weights(), Requirements(free_motion_damping=d)
    )


def _d1(w_max: float, plant: models.Plant = PLANT) -> float:
    return infeasible.c1_damping_bound(w_max, plant.mv, plant.bv, plant.te)


class _Q:
    """An exact rational that takes the coefficient formulas' float literals exactly."""

    def __init__(self, x: Fraction | float | int) -> None:
        self.x = Fraction(x)

    def __add__(self, o: object) -> _Q:
        return _Q(self.x + _Q._of(o))

    def __sub__(self, o: object) -> _Q:
        return _Q(self.x - _Q._of(o))

    def __mul__(self, o: object) -> _Q:
        return _Q(self.x * _Q._of(o))

    def __rsub__(self, o: object) -> _Q:
        return _Q(_Q._of(o) - self.x)

    __radd__ = __add__
    __rmul__ = __mul__

    @staticmethod
    def _of(o: object) -> Fraction:
        return o.x if isinstance(o, _Q) else Fraction(o)  # type: ignore[arg-type]


def test_the_regrouped_q1_is_the_certificates_q1_exactly() -> None:
    # In rationals, the identity the proof rests on: q1/(a0·r) = (β − α·g)(g·h² + b·u·(1 + b·g))
    # − α·u·(1 + b·g), for the very coefficients the certificate evaluates.
    rng = random.Random(3)
    for _ in range(300):
        a0, r, b, h, g, u = (_Q(10 ** rng.uniform(-4, 2)) for _ in range(6))
        q1 = llewellyn_coefficients(a0, r, b, h, g)["q1"]
        value = q1[0] + q1[1] * u + q1[2] * u * u
        alpha = 2 * u - a0 * (1 + u)
        beta = a0 * r * (1 + u)
        bg1 = 1 + b * g
        want = a0 * r * ((beta - alpha * g) * (g * h * h + b * u * bg1) - alpha * u * bg1)
        assert value.x == want.x


@pytest.mark.parametrize("w_max", [35.0, 100.0, 300.0, 600.0, 620.0])
def test_c1_fails_at_the_top_for_every_gain_below_the_bound(w_max: float) -> None:
    # Against the complex formulas (models.fp, not the polynomials): random gains of every size
    # whose free-motion damping 1/g + Bv is at most D1(w_max) have C1 < 0 at w_max.
    rng = np.random.default_rng(int(w_max))
    g_star = 1.0 / (_d1(w_max) - PLANT.bv)
    for _ in range(400):
        kfp = 10 ** rng.uniform(-6, 6)
        bfp = 10 ** rng.uniform(-6, 3)
        g = g_star * 10 ** rng.uniform(0, 6)
        c1, _, _ = models.llewellyn_normalized(kfp, bfp, g, [w_max], PLANT)
        assert c1[0] < 0.0, (kfp, bfp, g)


@pytest.mark.parametrize("w_max", [35.0, 300.0, 620.0])
def test_the_bound_is_sharp_for_c1(w_max: float) -> None:
    # Just above D1 some gains meet C1 at w_max: a proof from C1 there would be false.
    g = 1.0 / (_d1(w_max) * (1.0 + 1e-3) - PLANT.bv)
    c = _ctx(w_max, None).consts()
    u, a0 = c.u_hi, c.a0
    alpha, beta = 2.0 * u - a0 * (1.0 + u), a0 * c.r * (1.0 + u)
    # h with g·h²·(β − α·g) = 4·α·u: that term beats −α·u·(1 + b·g) for a small Bfp.
    h = 2.0 * math.sqrt(alpha * u / (g * (beta - alpha * g)))
    c1, _, _ = models.llewellyn_normalized(2.0 * h / PLANT.te, 1e-6, g, [w_max], PLANT)
    assert c1[0] > 0.0
    assert infeasible.prove_c1(_ctx(w_max, _d1(w_max) * (1.0 + 1e-3))) is None


def test_what_it_proves_and_what_not() -> None:
    d1 = _d1(35.0)
    assert d1 == pytest.approx(1.2226407, rel=1e-6)
    p = infeasible.prove_c1(_ctx(35.0, 0.5))
    assert p is not None and p.w == 35.0 and p.required == 0.5 and p.bound == d1
    assert "proved" in p.message() and "35 rad/s" in p.message()
    assert infeasible.prove_c1(_ctx(35.0, d1 * (1.0 - 1e-5))) is not None
    # Within the slack of the bound, and above it: the engine decides.
    assert infeasible.prove_c1(_ctx(35.0, d1 * (1.0 - 1e-7))) is None
    assert infeasible.prove_c1(_ctx(35.0, d1 * (1.0 + 1e-7))) is None
    assert infeasible.prove_c1(_ctx(35.0, 3.0)) is None
    # No damping requirement: nothing to prove, whatever the band (0.01-620 rad/s has gains).
    for w in (35.0, 600.0, 620.0):
        assert infeasible.prove_c1(_ctx(w, None)) is None


def test_the_620_band_has_certified_gains() -> None:
    # Why no proof can say "infeasible" on 0.01-620 rad/s at Te = 5 ms: gains exist there
    # (Bfp just below Bfp_max, g small), certified exactly, with the engine's margins.
    kfp, bfp, g = 6.54818216954705, 159.9583289482837, 3.4051004996477163e-07
    cert = llewellyn_certificate(kfp, bfp, g, PLANT, w_min=0.01, w_max=620.0)
    assert cert.certified and cert.method == "exact"
    assert bfp < models.bfp_max(PLANT) and g * (kfp * PLANT.te / 2 + bfp) < 0.9
    c = _ctx(620.0, None).consts()
    co = llewellyn_coefficients(c.a0, c.r, bfp, kfp * PLANT.te / 2, g)
    for name in ("q1", "q2", "r3"):
        u = np.geomspace(c.u_lo, c.u_hi, 20001)
        psi = np.polyval(co[name][::-1], u) - fp.LLEWELLYN_EPS * np.polyval(
            co[name + "_abs"][::-1], u
        )
        assert psi.min() > 0.0, name


def _no_proof(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fp, "prove_c1", lambda ctx: None)


def test_the_engine_finds_no_gains_where_it_proves(monkeypatch: pytest.MonkeyPatch) -> None:
    # The search without the proof, on cases the proof decides: never optimal.
    cases = [(35.0, 0.5), (35.0, 1.2), (100.0, _d1(100.0) * 0.99), (300.0, 3.0), (600.0, 100.0)]
    assert all(infeasible.prove_c1(_ctx(w, d)) is not None for w, d in cases)
    _no_proof(monkeypatch)
    for w, d in cases:
        for kc in (0.03, 0.8, 20.0):
            fp.clear_cache()
            r = solver.tune(
                kc, scaling=SCALING, band={"w_min": 0.01, "w_max": w},
                requirements={"free_motion_damping": d},
            )  # fmt: skip
            assert r.status == "infeasible", (w, d, kc)


@pytest.mark.parametrize("w_max", [35.0, 620.0])
def test_no_gain_of_a_dense_grid_is_certified_where_it_proves(w_max: float) -> None:
    d = _d1(w_max) * 0.999
    ctx = _ctx(w_max, d)
    assert infeasible.prove_c1(ctx) is not None
    g_lo = ctx.g_lo()
    k, b, g = np.meshgrid(
        np.geomspace(1e-4, ctx.kfp_max, 25),
        np.geomspace(1e-5, ctx.bfp_max, 25),
        g_lo * np.geomspace(1.0, 1e4, 8),
        indexing="ij",
    )
    certs = llewellyn_certificates(k.ravel(), b.ravel(), g.ravel(), PLANT, 0.01, w_max)
    assert not np.any(certs.certified)


def test_random_plants_the_proof_agrees_with_the_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    # Random plants and bands, the requirement about the bound: where the proof holds the
    # search finds nothing; an optimal case is never proved.
    rng = random.Random(11)
    proved = optimal = 0
    cases = []
    for _ in range(60):
        plant = models.Plant(
            mv=10 ** rng.uniform(-1.5, 0.5),
            bv=10 ** rng.uniform(-2, 0.5),
            te=rng.choice([1e-3, 2e-3, 5e-3]),
        )
        w_max = plant.nyquist * rng.uniform(0.01, 0.98)
        d = max(_d1(w_max, plant) * 10 ** rng.uniform(-0.3, 1.2), plant.bv * 1.01)
        cases.append((plant, w_max, d, infeasible.prove_c1(_ctx(w_max, d, plant, w_max * 1e-3))))
    _no_proof(monkeypatch)
    for plant, w_max, d, proof in cases:
        fp.clear_cache()
        r = solver.tune(
            1.0, scaling=SCALING, band={"w_min": w_max * 1e-3, "w_max": w_max},
            plant={"mv": plant.mv, "bv": plant.bv, "te": plant.te},
            requirements={"free_motion_damping": d},
        )  # fmt: skip
        proved += proof is not None
        optimal += r.status == "optimal"
        assert not (proof is not None and r.status == "optimal"), (plant, w_max, d)
    assert proved >= 10 and optimal >= 5  # both sides are exercised


def test_a_proved_tune_answers_as_the_search_did(monkeypatch: pytest.MonkeyPatch) -> None:
    opts = {"scaling": SCALING, "requirements": {"free_motion_damping": 0.5}}
    fp.clear_cache()
    r = solver.tune(0.8, **opts)
    assert r.status == "infeasible" and r.solver.nlp == "proof" and r.solver.iterations == 0
    _no_proof(monkeypatch)
    fp.clear_cache()
    s = solver.tune(0.8, **opts)
    assert s.solver.nlp != "proof"
    a, b = r.to_dict(), s.to_dict()
    a.pop("solver")
    b.pop("solver")
    # The same answer; the message says what is proved, after the search's advice.
    ma, mb = a["diagnosis"].pop("message"), b["diagnosis"].pop("message")
    assert a == b
    proof = infeasible.prove_c1(_ctx(35.0, 0.5))
    assert proof is not None and ma == mb + "; " + proof.message()


def test_sweep_items_equal_their_single_tunes_where_it_proves() -> None:
    kcs = list(np.geomspace(0.02, 40.0, 24))
    opts = {"scaling": SCALING, "requirements": {"free_motion_damping": 1.0}}
    fp.clear_cache()
    items = solver.sweep(kcs, **opts)
    for kc, item in zip(kcs, items, strict=True):
        fp.clear_cache()
        one = solver.tune(kc, **opts).to_dict()
        got = item.to_dict()
        for x in (one, got):
            x["solver"].pop("time_ms")
            x["solver"].pop("cached", None)
        assert got == one and one["solver"]["nlp"] == "proof"


def test_the_answer_does_not_depend_on_the_ball_precision() -> None:
    cases = [(35.0, 0.5), (35.0, _d1(35.0) * (1 - 2e-6)), (35.0, _d1(35.0) * (1 - 5e-7))]
    base = [infeasible.prove_c1(_ctx(w, d)) for w, d in cases]
    assert base[0] is not None and base[1] is not None and base[2] is None
    old = flint_ctx.prec
    try:
        for prec in (53, 106, 424):
            flint_ctx.prec = prec
            assert [infeasible.prove_c1(_ctx(w, d)) for w, d in cases] == base
    finally:
        flint_ctx.prec = old


def test_the_gate_costs_nothing_without_the_requirement() -> None:
    # No damping requirement: the proof reads one attribute and returns (no consts, no arb).
    ctx = _ctx(35.0, None)
    assert "_consts" not in ctx.__dict__
    assert infeasible.prove_c1(ctx) is None
    assert "_consts" not in ctx.__dict__
    assert math.isfinite(_d1(35.0))


def test_the_message_says_proved_where_the_engine_finds_nothing_without_it() -> None:
    # 0.01-627.5 rad/s (within 0.13 % of Nyquist, where the loop's pole test makes no claim):
    # the requirement-free tune fails too (no gains found); the proof still says what holds.
    w = 627.5
    d = _d1(w) * 0.5
    fp.clear_cache()
    r = solver.tune(
        0.8, scaling=SCALING, band={"w_min": 0.01, "w_max": w},
        requirements={"free_motion_damping": d},
    )  # fmt: skip
    assert solver.tune(0.8, scaling=SCALING, band={"w_min": 0.01, "w_max": w}).status == (
        "infeasible"
    )
    proof = infeasible.prove_c1(_ctx(w, d))
    assert proof is not None
    assert r.to_dict()["diagnosis"] == proof.diagnosis()


def test_the_proof_holds_over_a_box_of_the_slave_s_time_constants() -> None:
    # tau1, tau2 do not enter the FP two-port: the nominal proof is the box's, and says so.
    tau = PLANT.tau1
    r = solver.tune(
        0.8, scaling=SCALING, requirements={"free_motion_damping": 0.5},
        uncertainty={"tau1": [0.9 * tau, 1.1 * tau]},
    )  # fmt: skip
    proof = infeasible.prove_c1(_ctx(35.0, 0.5))
    assert r.status == "infeasible" and proof is not None
    assert r.to_dict()["diagnosis"] == proof.diagnosis()


def test_a_context_s_proof_is_decided_once_for_the_search_and_the_diagnosis(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The proof depends on the context alone: the search's and the diagnosis's ask share it
    # (the balls' 12 µs once), and a pickled context carries no cached answer.
    import pickle

    calls: list[object] = []
    real = fp.prove_c1

    def counted(ctx: fp.Context) -> object:
        calls.append(ctx)
        return real(ctx)

    monkeypatch.setattr(fp, "prove_c1", counted)
    fp.clear_cache()
    r = solver.tune(0.8, scaling=SCALING, requirements={"free_motion_damping": 0.5})
    assert r.status == "infeasible" and r.solver.nlp == "proof"
    assert "proved" in (r.diagnosis.message if r.diagnosis else "")
    assert len(calls) == 1
    ctx = _ctx(35.0, 0.5)
    assert ctx.c1_proof() is not None and "_c1_proof" in ctx.__dict__
    assert "_c1_proof" not in pickle.loads(pickle.dumps(ctx)).__dict__
    assert _ctx(35.0, None).c1_proof() is None


def test_a0_s_enclosure_holds_the_real_a0() -> None:
    # Against 400-bit arb balls (independent of mpmath's libmp), x = Bv·Te/Mv from 1e-30 to 1e3.
    from flint import arb, fmpq

    rng = random.Random(5)
    for _ in range(300):
        bv, te, mv = (10 ** rng.uniform(-10, 1) for _ in range(3))
        lo, hi = a0_enclosure(bv, te, mv)
        with ball_precision(400):
            real = -(-(arb(bv) * arb(te) / arb(mv))).expm1()
            assert arb(fmpq(lo.numerator, lo.denominator)) < real
            assert real < arb(fmpq(hi.numerator, hi.denominator))
        assert hi - lo <= Fraction(1, 2**90) * hi


@pytest.mark.parametrize(
    ("bv", "te", "mv"),
    [(math.nan, 5e-3, 0.4), (0.1, 5e-3, 0.0), (-0.1, 5e-3, 0.4), (0.1, math.inf, 0.4)],
)
def test_a0_s_enclosure_refuses_what_is_no_plant(bv: float, te: float, mv: float) -> None:
    with pytest.raises(ValueError, match="must be"):
        a0_enclosure(bv, te, mv)


def test_a_proved_tune_does_not_wait_for_the_ball_precision_lock() -> None:
    # Another thread's robust certificate holds flint's precision lock for seconds: a tune
    # that the C1 proof answers must not wait behind it (it computes in exact rationals).
    r = while_the_ball_lock_is_held(
        solver.tune, 2.4, scaling={"af": 6e6}, requirements={"free_motion_damping": 0.5}
    )
    assert r.status == "infeasible" and r.solver.nlp == "proof"
