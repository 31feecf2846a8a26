"""The tuned optimum against independent searches: brute force, scipy SLSQP, the relaxation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import minimize

from bilatune import models, solver
from bilatune.solver.fp import Context, solve_case
from bilatune.solver.grids import band_grid, margins
from bilatune.solver.options import Band, Requirements, Weights
from bilatune.solver.relaxation import _get, relax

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
    grid = band_grid(PLANT, CTX.band, 1)

    def cons(y: np.ndarray) -> np.ndarray:
        k, b, g = np.exp(y)
        a, bb, c3n, q2 = margins(grid, k, b, g, TE)
        alg = [
            math.log(0.9) - y[2] - math.log(k * TE / 2 + b),
            math.log(b + BV) - math.log(k * TE / 2),
        ]
        return np.concatenate([alg, a / q2, bb / q2, c3n / (q2 * q2 * grid.wt2)])

    bounds = [
        (math.log(1e-3), math.log(CTX.kfp_max)),
        (math.log(1e-4), math.log(CTX.bfp_max)),
        (math.log(1e-6), math.log(1e3)),
    ]
    r = minimize(
        lambda y: _objective(s, *np.exp(y)),
        x0,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": cons}],
        options={"maxiter": 300, "ftol": 1e-12},
    )
    return np.exp(r.x), float(r.fun)


def _nearly_feasible(kfp: float, bfp: float, g: float) -> bool:
    """SLSQP stops on the boundary, infeasible by rounding: accept scaled violations <= 1e-7."""
    grid = CTX.grid()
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
        rr = relax(
            np.array([s]),
            wn=1 / BV,
            wb=0.0,
            margin=0.9,
            te=TE,
            bv=BV,
            kfp_max=CTX.kfp_max,
            bfp_max=CTX.bfp_max,
            k_lo=np.array([1e-6]),
            h_hi=np.array([1e6]),
        )
        k, b, g = rr.kfp[0], rr.bfp[0], rr.g[0]
        assert g <= 0.9 / (k * TE / 2 + b) * (1 + 1e-6)
        assert_allclose(_objective(s, k, b, g), sol.relaxed_bound, rtol=1e-6)


def test_relaxation_fast_path_equals_cvxpy_solve() -> None:
    rng = np.random.default_rng(7)
    r = _get(1)
    fast = r.fast
    assert fast is not None
    try:
        for _ in range(20):
            kw = {
                "wn": rng.uniform(0.0, 20.0),
                "wb": rng.uniform(0.0, 5.0),
                "margin": rng.uniform(0.1, 0.99),
                "te": rng.uniform(1e-3, 1e-2),
                "bv": rng.uniform(0.01, 1.0),
                "kfp_max": 6.4e4,
                "bfp_max": 160.0,
                "k_lo": np.array([rng.uniform(0.0, 500.0)]),
                "h_hi": np.array([rng.uniform(5.0, 1e3)]),
            }
            cs = np.array([rng.uniform(0.1, 1e4)])
            r.fast = fast
            a = relax(cs, **kw)
            r.fast = None
            b = relax(cs, **kw)
            assert a.status == "optimal" and b.status == "optimal"
            assert_allclose(a.value, b.value, rtol=1e-6)
            assert_allclose(a.kfp, b.kfp, rtol=1e-4)
    finally:
        r.fast = fast


def test_ipopt_on_the_same_nlp_agrees_with_sqp() -> None:
    from bilatune.solver import nlp
    from bilatune.solver.fp import _dm, _lbg, _pad, _params, _ubg

    s = 200.0
    sol = solve_case(CTX, s)
    k = nlp.slot_size(sol.slots.size + 5)
    idx = _pad(sol.slots, k, CTX.band.points)
    args = {
        "p": _params(CTX, s, sol.objective, CTX.grid().take(idx)),
        "lbx": _dm(tuple(np.log([1e-6, 1e-6, 1e-6]).tolist())),
        "ubx": _dm(tuple(np.log([CTX.kfp_max, CTX.bfp_max, 1e6]).tolist())),
        "lbg": _lbg(k),
        "ubg": _ubg(k),
    }
    ip = nlp.solvers(k).ipopt
    r = ip(x0=np.log([100.0, 2.0, 0.3]), **args)
    assert ip.stats()["success"]
    assert_allclose(np.exp(np.asarray(r["x"]).ravel()), [sol.kfp, sol.bfp, sol.g], rtol=1e-5)


def test_tune_objective_is_monotone_in_the_band() -> None:
    # A wider band only adds constraints: the optimum cannot improve.
    prev = 0.0
    for w_max in (20.0, 35.0, 50.0):
        d = solver.tune(2.4, band={"w_max": w_max}).to_dict()
        assert d["transparency"]["objective"] >= prev * (1 - 1e-9)
        prev = d["transparency"]["objective"]
