"""The tuned optimum against independent searches: brute force, scipy SLSQP, the relaxation.

The engine solves the KKT conditions with Newton's method from a predicted active set; these
searches know nothing of it: a grid over the gains, SLSQP from three starts on the band's
grid, cvxpy/Clarabel for the relaxation, CasADi's IPOPT on the engine's own NLP.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, solver
from bilatune.solver.fp import BFP_FLOOR, G_CEIL, Context, relax_case, solve_case
from bilatune.solver.grids import band_grid, certificate_grid, margins, slsqp, slsqp_constraints
from bilatune.solver.options import Band, Requirements, Weights
from bilatune.solver.relaxation import relax, relax_cvxpy

PLANT = models.PAPER_PLANT
TE, BV = PLANT.te, PLANT.bv
CTX = Context(PLANT, Band(), 0.9, Weights(), Requirements())


def _objective(s: float, kfp: float, bfp: float, g: float) -> float:
    return s / kfp + 1.0 / (g * BV)


def _feasible(kfp: float, bfp: float, g: float, w: np.ndarray) -> bool:
    """Every constraint of the contract, the Llewellyn ones by models/ (af = ad = 1, gn = g)."""
    if not (g <= 0.9 / (kfp * TE / 2 + bfp) and bfp >= kfp * TE / 2 - BV):
        return False
    b = models.fp_bounds(kfp)
    if not (bfp <= b.bfp_max and kfp <= b.kfp_max):
        return False
    c1, c2, c3 = models.llewellyn(1.0, 1.0, kfp, bfp, g, w)
    return bool(np.all(c1 >= 0) and np.all(c2 >= 0) and np.all(c3 >= 0))


@pytest.mark.parametrize("s", [1.2, 120.0, 2000.0])
def test_no_brute_force_point_beats_the_tuned_optimum(s: float) -> None:
    sol = solve_case(CTX, s)
    assert sol.status == "optimal"
    w = np.geomspace(0.01, 35.0, 2000)
    best = math.inf
    # Coarse log grid around the relevant region; g up to the Gn_lim at each (kfp, bfp).
    for kfp in np.geomspace(1.0, 3000.0, 24):
        for bfp in np.geomspace(0.5, 20.0, 24):
            gmax = 0.9 / (kfp * TE / 2 + bfp)
            for g in gmax * np.geomspace(0.2, 1.0, 12):
                f = _objective(s, kfp, bfp, g)
                if f < best and _feasible(kfp, bfp, g, w):
                    best = f
    assert math.isfinite(best)
    assert sol.objective <= best * (1 + 1e-9)
    # ... and the brute force gets close, so the optimum is not an artefact.
    assert best <= sol.objective * 1.15


def _slsqp(s: float, x0: np.ndarray) -> tuple[np.ndarray, float]:
    cons = slsqp_constraints(band_grid(PLANT, CTX.band, 1), PLANT, CTX.margin)

    bounds = [
        (math.log(1e-3), math.log(CTX.kfp_max)),
        (math.log(1e-4), math.log(CTX.bfp_max)),
        (math.log(1e-6), math.log(1e3)),
    ]
    return slsqp(lambda y: _objective(s, *np.exp(y)), x0, cons, bounds, maxiter=300, ftol=1e-12)


def _nearly_feasible(kfp: float, bfp: float, g: float) -> bool:
    """SLSQP stops on the boundary, infeasible by rounding: accept scaled violations <= 1e-7."""
    grid = certificate_grid(PLANT, CTX.band)
    a, b, c3n, q2 = margins(grid, kfp, bfp, g, TE)
    worst = min(np.min(a / q2), np.min(b / q2), np.min(c3n / (q2 * q2 * grid.wt2)))
    alg = g * (kfp * TE / 2 + bfp) / 0.9 - 1.0
    return bool(worst >= -1e-7 and alg <= 1e-7 and bfp >= kfp * TE / 2 - BV - 1e-7)


@pytest.mark.parametrize("s", [1.2, 120.0, 6000.0])
def test_scipy_slsqp_from_several_starts_does_not_beat_it(s: float) -> None:
    sol = solve_case(CTX, s)
    compared = 0
    for x0 in (np.log([100.0, 2.0, 0.3]), np.log([10.0, 5.0, 0.1]), np.log([1000.0, 3.0, 0.2])):
        x, f = _slsqp(s, x0)
        if _nearly_feasible(*x):
            compared += 1
            # SLSQP's point may sit ~1e-7 outside the set: allow the matching slack.
            assert sol.objective <= f * (1 + 1e-6)
    assert compared >= 1, "no SLSQP run ended (nearly) feasible: the comparison did not run"


def test_relaxed_bound_is_a_lower_bound_and_tight_without_llewellyn() -> None:
    for s in (1.2, 120.0, 6000.0):
        sol = solve_case(CTX, s)
        assert sol.relaxed_bound <= sol.objective
        # The relaxation's minimizer satisfies the algebraic constraints and attains the bound.
        rr = relax_case(CTX, s)
        k, b, g = rr.kfp, rr.bfp, rr.g
        assert g <= 0.9 / (k * TE / 2 + b) * (1 + 1e-12)
        assert b >= k * TE / 2 - BV - 1e-12
        assert_allclose(_objective(s, k, b, g), sol.relaxed_bound, rtol=1e-12)


def _relax_kwargs(rng: np.random.Generator) -> dict[str, float]:
    te = 10 ** rng.uniform(-3, -2)
    bv = 10 ** rng.uniform(-2, 0)
    mv = 10 ** rng.uniform(-1, 0.5)
    p = models.Plant(mv=mv, bv=bv, te=te)
    return {
        "cs": 10 ** rng.uniform(-2, 6),
        "wn": 10 ** rng.uniform(-1, 2),
        "wb": float(rng.choice([0.0, 10 ** rng.uniform(-2, 1)])),
        "margin": rng.uniform(0.2, 0.99),
        "te": te,
        "bv": bv,
        "kfp_max": models.kfp_max(p),
        "bfp_max": models.bfp_max(p),
        "k_lo": float(rng.choice([1e-6, 10 ** rng.uniform(-1, 3)])),
        "b_lo": BFP_FLOOR,
        "g_lo": float(rng.choice([1e-12, 10 ** rng.uniform(-2, 1)])),
        "g_hi": G_CEIL,
    }


def test_relaxation_closed_form_equals_cvxpy_clarabel() -> None:
    # The closed form against the same problem modelled in cvxpy (an independent solver).
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(40):
        kw = _relax_kwargs(rng)
        a = relax(**kw)
        status, value, kfp, _, _ = relax_cvxpy(**kw)
        if status == "infeasible":
            assert a.status == "infeasible"
        if status == "optimal":
            assert a.status == "optimal"
            compared += 1
            # Other statuses are Clarabel's numerical trouble (the problem is bounded below).
            # Clarabel's tolerance, and its point may sit ~1e-8 outside the constraints.
            assert_allclose(a.value, value, rtol=2e-6)
            assert a.value <= value * (1 + 1e-7)
            assert_allclose(a.kfp, kfp, rtol=2e-3)
    assert compared >= 25


def test_ipopt_on_the_nlp_agrees_with_the_newton_answer() -> None:
    from bilatune.solver import nlp

    s = 200.0
    sol = solve_case(CTX, s)
    c = CTX.consts()
    slots = [c.u_hi, c.u_lo, c.u_hi, c.u_hi]
    k = nlp.slot_size(len(slots))
    rr = relax_case(CTX, s)
    args = {
        "p": [s, 1 / BV, 0.0, rr.value, 0.9, TE, BV, c.a0, c.r, c.eps, *slots],
        "lbx": np.log([1e-6, 1e-6, 1e-12]).tolist(),
        "ubx": np.log([CTX.kfp_max, CTX.bfp_max, 1e6]).tolist(),
        "lbg": [-np.inf, -np.inf] + [0.0] * (3 * k),
        "ubg": [0.0, 0.0] + [np.inf] * (3 * k),
    }
    ip = nlp.solvers(k).ipopt
    r = ip(x0=np.log([100.0, 2.0, 0.3]), **args)
    assert ip.stats()["success"]
    assert_allclose(np.exp(np.asarray(r["x"]).ravel()), [sol.kfp, sol.bfp, sol.g], rtol=1e-6)


def test_tune_objective_is_monotone_in_the_band() -> None:
    # A wider band only adds constraints: the optimum cannot improve.
    prev = 0.0
    for w_max in (20.0, 35.0, 50.0):
        d = solver.tune(2.4, band={"w_max": w_max}).to_dict()
        assert d["transparency"]["objective"] >= prev * (1 - 1e-9)
        prev = d["transparency"]["objective"]


def test_the_sqp_fallback_finds_the_newton_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    # When the Newton path cannot start (here: forced), CasADi's SQP with exact cutting planes
    # finds the active set, and the same canonical end gives the same answer.
    from bilatune.solver import fp

    s = 350.0
    fp.clear_cache()
    ref = solve_case(CTX, s)
    assert ref.nlp == "newton"
    monkeypatch.setattr(fp, "_reduced_newton", lambda *a, **k: None)
    monkeypatch.setattr(fp, "predicted", lambda rr, ctx, c, d: ((1.0, 1.0, 1.0), (), {}, False))
    real = fp.active_set_newton
    calls = []

    def first_fails(*args: object, **kwargs: object) -> object:
        calls.append(1)
        return None if len(calls) == 1 else real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(fp, "active_set_newton", first_fails)
    fp.clear_cache()
    sol = solve_case(CTX, s)
    assert sol.nlp in ("sqpmethod", "ipopt")
    assert (sol.kfp, sol.bfp, sol.g, sol.w_c) == (ref.kfp, ref.bfp, ref.g, ref.w_c)


@pytest.mark.parametrize(
    ("requirements", "nlp"),
    [({"free_motion_damping": 0.5}, "proof"), ({"free_motion_damping": 2.0}, "ipopt")],
)
def test_an_infeasible_answer_s_bound_is_the_relaxation_s_true_objective(
    requirements: dict[str, float], nlp: str
) -> None:
    # With no free-motion weight the relaxation carries a tie-break weight; every answer's
    # relaxed_bound is its optimum with the true weights (the optimal and "certification"
    # paths said so already; "proof" and "nlp" gave the value with the tie-break).
    from bilatune.solver import fp
    from bilatune.solver.tune import context

    kw: dict[str, Any] = {
        "scaling": {"af": 6e6},
        "requirements": requirements,
        "weights": {"free_motion": 0.0},
    }
    r = solver.tune(2.4, **kw)
    assert r.status == "infeasible" and r.solver.nlp == nlp
    ctx = context(solver.TuneOptions.build(**kw))
    s = r.scaling.af * r.keq / r.scaling.ad
    rr = fp.relax_case(ctx, s)
    assert r.transparency.relaxed_bound == fp.objective(ctx, s, rr.kfp, rr.bfp, rr.g)
    assert r.transparency.relaxed_bound < float(rr.value)  # the tie-break's value is above
