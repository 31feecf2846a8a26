"""Bands within a few rad/s of Nyquist (0.01-625 rad/s and beyond at Te = 5 ms): gains exist.

The engine answered "infeasible" (every attempt and IPOPT failing) from w_max ≈ 624.53 rad/s
on. That edge is its own margin's, not Llewellyn's: at Kfp, g → 0 and Bfp → Bfp_max, C3's
relative margin r3/r3_abs at u tends to ρ(u) = 1/(1 + 3·a1·u + a1³·u²), no gains of the
engine's domain exceed it, and ρ(u_hi) = 1e-9 (``fp.LLEWELLYN_EPS``) at 624.53 rad/s; the
conditions themselves hold there. ``infeasible.band_margin`` lowers the margin on such bands.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from typing import Any

import mpmath as mp
import numpy as np
import pytest

from bilatune import models, solver
from bilatune.models.llewellyn_poly import (
    DECIDE_KAPPA,
    llewellyn_certificate,
    llewellyn_coefficients,
)
from bilatune.solver import fp, infeasible
from bilatune.solver.options import Band, Requirements, Weights
from tests.mp_reference import mp_conditions
from tests.solver.reference import certified_by_models
from tests.solver.test_infeasible_proof import _Q

PLANT = models.PAPER_PLANT
SCALING = {"af": 6e6}
#: Where ρ(u_hi) = LLEWELLYN_EPS at Te = 5 ms (rad/s): the old edge of reach.
OLD_EDGE = 624.53
#: Where ρ(u_hi) = MARGIN_FRACTION·LLEWELLYN_EPS at Te = 5 ms (rad/s): below, ε is unchanged.
MARGIN_EDGE = 621.59


def _ctx(w_max: float, plant: models.Plant = PLANT) -> fp.Context:
    return fp.Context(plant, Band(w_min=0.01, w_max=w_max), 0.9, Weights(), Requirements())


def _ev(c: Sequence[Any], u: Any) -> Any:
    """Horner's value of ascending coefficients (floats or exact ``_Q``)."""
    v = c[-1]
    for ci in reversed(c[:-1]):
        v = v * u + ci
    return v


def test_the_corner_s_polynomials_are_exact() -> None:
    # In rationals, at Kfp = g = 0 and Bfp = Bfp_max = (2 − a0)/(a0·r): K = 0 and a0·L = 2, so
    # r3 = 8·a0·r·u, r3_abs = r3·(1 + 3·a1·u + a1³·u²), q1 = 2·a0·r·u, q2 = den = 4·u.
    rng = random.Random(5)
    for _ in range(200):
        a0, r, u = (_Q(10 ** rng.uniform(lo, hi)) for lo, hi in ((-6, -0.01), (-2, 2), (-4, 8)))
        a1 = 2 - a0
        b = a1 * _Q(1 / (a0 * r).x)
        co = llewellyn_coefficients(a0, r, b, _Q(0), _Q(0))
        r3 = 8 * a0 * r * u
        assert _ev(co["r3"], u).x == r3.x
        assert _ev(co["r3_abs"], u).x == (r3 * (1 + 3 * a1 * u + a1 * a1 * a1 * u * u)).x
        assert _ev(co["q1"], u).x == (2 * a0 * r * u).x
        assert _ev(co["q2"], u).x == (4 * u).x
        assert _ev(co["den"], u).x == (4 * u).x


@pytest.mark.parametrize(
    ("mv", "bv", "te", "frac"),
    [(0.4, 0.1, 0.005, 0.99472), (0.4, 0.1, 0.005, 0.9), (1.0, 0.5, 0.002, 0.95),
     (0.05, 2.0, 0.001, 0.99), (0.2, 0.05, 0.005, 0.3)],
)  # fmt: skip
def test_no_gains_of_the_engine_s_domain_exceed_the_corner_s_margin(
    mv: float, bv: float, te: float, frac: float
) -> None:
    # Dense and random gains with Bfp ≥ Kfp·Te/2 − Bv (Eq. 42) and Bfp ≤ Bfp_max: C3's relative
    # margin at u never exceeds ρ(u), and comes within 1e-6 of it near the corner.
    plant = models.Plant(mv=mv, bv=bv, te=te)
    c = _ctx(frac * math.pi / te, plant).consts()
    rho = infeasible.c3_corner_ratio(c.a0, c.u_hi)
    rng = np.random.default_rng(int(1e3 * frac))
    b = c.bfp_max * (1.0 - 10 ** rng.uniform(-14, 0, 20_000))
    h = (b + c.bv) * 10 ** rng.uniform(-12, 0, 20_000)
    g = 10 ** rng.uniform(-14, 3, 20_000)
    co = llewellyn_coefficients(c.a0, c.r, b, h, g)
    ratio = np.polyval(co["r3"][::-1], c.u_hi) / np.polyval(co["r3_abs"][::-1], c.u_hi)
    assert ratio.max() <= rho * (1.0 + 1e-12)
    near = llewellyn_coefficients(c.a0, c.r, c.bfp_max * (1 - 1e-15), 1e-12, 1e-16)
    assert _ev(near["r3"], c.u_hi) / _ev(near["r3_abs"], c.u_hi) > rho * (1.0 - 1e-6)


@pytest.mark.parametrize(("w_max", "g"), [(625.0, 1e-7), (626.0, 1e-7), (628.0, 1e-9)])
def test_gains_beyond_the_old_edge_are_certified(w_max: float, g: float) -> None:
    kfp, bfp = 0.1, models.bfp_max(PLANT) * (1.0 - 1e-12)
    cert = llewellyn_certificate(kfp, bfp, g, PLANT, w_min=0.01, w_max=w_max, w_limit=w_max)
    assert cert.certified and cert.method == "exact"
    assert bfp >= kfp * PLANT.te / 2 - PLANT.bv and g * (kfp * PLANT.te / 2 + bfp) < 0.9
    # Independently: the complex formulas on a dense grid (af = ad = 1, so gn = g), and at 40
    # digits on the band's last rad/s, where C3's margin is smallest.
    assert certified_by_models(1.0, 1.0, kfp, bfp, g, 0.01, w_max, n=200_000)
    with mp.workdps(40):
        for w in np.linspace(w_max - 1.0, w_max, 41):
            assert min(mp_conditions(mp.mpf(w), 1.0, 1.0, kfp, bfp, g, PLANT)) > 0
    # What refused them: ψ_3 = r3 − 1e-9·r3_abs < 0 at the band's top, for these gains and
    # for every gain (ρ(u_hi) < 1e-9), while the certificate decides them (ratio ≫ κ·2⁻⁵²).
    c = _ctx(w_max).consts()
    co = llewellyn_coefficients(c.a0, c.r, bfp, kfp * PLANT.te / 2, g)
    ratio = _ev(co["r3"], c.u_hi) / _ev(co["r3_abs"], c.u_hi)
    assert DECIDE_KAPPA * 2.0**-52 < ratio < infeasible.c3_corner_ratio(c.a0, c.u_hi) < 1e-9


def test_the_margin_changes_only_where_the_corner_ratio_nears_it() -> None:
    # ρ(u_hi) = MARGIN_FRACTION·LLEWELLYN_EPS at 621.59 rad/s (Te = 5 ms): ~1 % of Nyquist.
    for w in (35.0, 300.0, 600.0, 620.0, MARGIN_EDGE - 0.01):
        assert _ctx(w).consts().eps == fp.LLEWELLYN_EPS
    for w in (MARGIN_EDGE + 0.01, 623.0, 624.0, OLD_EDGE + 0.01, 625.0, 626.0, 628.0):
        c = _ctx(w).consts()
        rho = infeasible.c3_corner_ratio(c.a0, c.u_hi)
        assert rho < infeasible.MARGIN_FRACTION * fp.LLEWELLYN_EPS
        assert c.eps == max(rho / infeasible.MARGIN_FRACTION, infeasible.EPS_FLOOR)
        assert c.eps < fp.LLEWELLYN_EPS
        assert c.eps < rho or w == 628.0  # there ρ(u_hi) ≈ 5e-14, below the floor


def test_a_wider_band_near_nyquist_never_gets_a_better_objective() -> None:
    # A margin that jumped from 1e-9 to ρ/10 at ρ(u_hi) = 1e-9 gave 0.01–624.5 rad/s an
    # objective 22 times that of 0.01–624.6 (kc 0.8 N/m): the wider band looked better.
    ws = [620.0, 621.0, MARGIN_EDGE, 622.0, 623.0, 624.0, 624.5, OLD_EDGE, 624.6, 625.0]
    js = []
    for w in ws:
        r = solver.tune(0.8, scaling={"af": 6e6}, band={"w_min": 0.01, "w_max": w})
        assert r.status == "optimal", w
        assert r.transparency is not None
        js.append(r.transparency.objective)
    for w, a, b in zip(ws[1:], js, js[1:], strict=False):
        assert a <= b, (w, a, b)

    assert infeasible.EPS_FLOOR > 10 * DECIDE_KAPPA * 2.0**-52


@pytest.mark.parametrize("w_max", [625.0])
@pytest.mark.parametrize("kc", [0.05, 0.8, 20.0])
def test_a_tune_beyond_the_old_edge_is_certified(w_max: float, kc: float) -> None:
    fp.clear_cache()
    r = solver.tune(kc, scaling=SCALING, band={"w_min": 0.01, "w_max": w_max})
    assert r.status == "optimal", r.diagnosis
    assert r.stability is not None and r.stability.certified
    g, sc = r.gains, r.scaling
    assert g is not None and r.limits is not None and r.limits.gn_lim is not None
    assert g.gn <= 0.9 * r.limits.gn_lim and g.bfp <= models.bfp_max(PLANT)
    assert certified_by_models(sc.af, sc.ad, g.kfp, g.bfp, g.gn, 0.01, w_max, n=100_000)
    with mp.workdps(40):
        for w in np.linspace(w_max - 1.0, w_max, 21):
            assert min(mp_conditions(mp.mpf(w), sc.af, sc.ad, g.kfp, g.bfp, g.gn, PLANT)) > 0
    cert = llewellyn_certificate(
        g.kfp, g.bfp, g.gn * sc.ad / sc.af, PLANT, w_min=0.01, w_max=w_max, w_limit=w_max
    )
    assert cert.certified and cert.method == "exact"


@pytest.mark.parametrize(
    ("plant", "frac"),
    [({"mv": 0.2, "bv": 0.05, "te": 0.005}, 0.995)],
)  # fmt: skip
def test_other_plants_beyond_their_old_edge_are_tuned(plant: dict[str, float], frac: float) -> None:
    # The same mechanism for other plants and Te (ρ(u_hi) < 1e-9 < ρ's value at u = 1e4):
    # answered infeasible before, certified now.
    w_max = frac * math.pi / plant["te"]
    p = models.Plant(**plant)
    assert _ctx(w_max, p).consts().eps < fp.LLEWELLYN_EPS
    for kc in (0.1, 5.0):
        r = solver.tune(kc, scaling=SCALING, plant=plant, band={"w_min": 0.01, "w_max": w_max})
        assert r.status == "optimal", r.diagnosis
        g, sc = r.gains, r.scaling
        assert g is not None
        assert certified_by_models(sc.af, sc.ad, g.kfp, g.bfp, g.gn, 0.01, w_max, 100_000, p)
        cert = llewellyn_certificate(
            g.kfp, g.bfp, g.gn * sc.ad / sc.af, p, w_min=0.01, w_max=w_max, w_limit=w_max
        )
        assert cert.certified and cert.method == "exact"


def test_every_sweep_item_beyond_the_old_edge_is_its_single_tune() -> None:
    band = {"w_min": 0.01, "w_max": 625.0}
    kcs = [float(k) for k in np.geomspace(0.02, 40.0, 24)]
    swept = solver.sweep(kcs, scaling=SCALING, band=band)
    assert all(a.status == "optimal" for a in swept)
    for kc, a in zip(kcs, swept, strict=True):
        solver.clear_cache()
        b = solver.tune(kc, scaling=SCALING, band=band)
        da, db = a.to_dict(), b.to_dict()
        da.pop("solver")
        db.pop("solver")
        assert da == db


@pytest.mark.parametrize("kc", [0.05, 0.8])
def test_nearer_nyquist_only_the_exact_certificate_certifies(kc: float) -> None:
    # On 0.01-626 rad/s the engine's points have C3's root within rounding of the band's top:
    # the polynomials cannot decide and the dense grid, which samples, said "certified" (true
    # here, but the grid also passed gains whose conditions fail just below w_max: the next
    # test). Such an answer is now infeasible ("certification"), never grid-certified.
    fp.clear_cache()
    r = solver.tune(kc, scaling=SCALING, band={"w_min": 0.01, "w_max": 626.0})
    assert r.status == "infeasible"
    assert r.diagnosis is not None and r.diagnosis.reason == "certification"


def test_the_grid_fallback_never_certifies() -> None:
    # Gains whose C1 fails 2.5e-10 rad/s below w_max (at 40 digits: the float formulas' first
    # root near Nyquist is off by ~4e-9 relative): the grid's samples all passed, and analyze
    # said certified. (The reviewer's case: plant 2.27 kg, 0.0375 N·s/m, Te 5.0068 ms.)
    mv, bv, te = 2.2699300372181934, 0.03754288576056444, 0.0050068290452095834
    k, b, g = 0.002192389068305934, 906.7334393111387, 3.222620909546364e-11
    w_max = 627.2847285522358
    plant = models.Plant(mv=mv, bv=bv, te=te)
    with mp.workdps(40):
        assert mp_conditions(mp.mpf(w_max), 1.0, 1.0, k, b, g, plant)[0] < 0
    cert = llewellyn_certificate(k, b, g, plant, w_min=0.01, w_max=w_max)
    assert cert.method == "grid" and cert.certified is False
    r = solver.analyze(
        1.0,
        scheme="fp",
        gains={"kfp": k, "bfp": b, "gn": g},
        scaling={"af": 1.0, "ad": 1.0},
        plant={"mv": mv, "bv": bv, "te": te},
        band={"w_min": 0.01, "w_max": w_max},
    )
    assert r.stability is not None and r.stability.certified is False
