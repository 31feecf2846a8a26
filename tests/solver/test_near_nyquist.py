"""A band close to Nyquist (0.01-600 rad/s at Te = 5 ms) is tunable: certified gains exist.

The engine said "infeasible" there ("no FP gains are absolutely stable on the band, whatever
the objective") when its SQP fallback's active set (Bfp_max and ψ_1, ψ_2, ψ_3 at the top: four
constraints on three gains) did not converge under Newton. The witness below is certified by
the exact certificate and by the complex formulas on a dense grid, so that claim was false.
"""

from __future__ import annotations

import pytest

from bilatune import models, solver
from bilatune.solver import TuneResult
from tests.solver.reference import certified_by_models

BAND = {"w_min": 0.01, "w_max": 600.0}
SCALING = {"af": 6e6}


def _check_certified_and_better_than_witness(r: TuneResult, w_max: float) -> None:
    """Gains certified by the complex formulas on 0.01..w_max, within 0.9·Gn_lim, and at
    least as good as the witness gains of ``test_the_band_has_certified_gains``."""
    g, sc = r.gains, r.scaling
    assert g is not None and r.limits is not None and r.limits.gn_lim is not None
    assert certified_by_models(sc.af, sc.ad, g.kfp, g.bfp, g.gn, 0.01, w_max)
    assert g.gn <= 0.9 * r.limits.gn_lim
    s = sc.af * r.keq / sc.ad
    witness = s / 100.0 + 1.0 / (1e-6 * models.Plant().bv)
    assert r.transparency is not None and r.transparency.objective < witness


def test_the_band_has_certified_gains() -> None:
    p = models.Plant()
    kfp, bfp, g = 100.0, 0.999 * models.bfp_max(p), 1e-6
    cert = models.llewellyn_certificate(kfp, bfp, g, p, w_min=0.01, w_max=600.0, w_limit=None)
    assert cert.certified and cert.method == "exact"
    assert bfp >= kfp * p.te / 2 - p.bv and g <= 0.9 / (kfp * p.te / 2 + bfp)
    # Independently: C1, C2, C3 from the complex formulas (af = ad = 1, so gn = g).
    assert certified_by_models(1.0, 1.0, kfp, bfp, g, 0.01, 600.0)


@pytest.mark.parametrize("kc", [0.5, 2.4, 20.0])
def test_a_tune_on_the_band_finds_certified_gains(kc: float) -> None:
    r = solver.tune(kc, scaling=SCALING, band=BAND)
    assert r.status == "optimal", r.diagnosis
    assert r.stability is not None and r.stability.certified
    _check_certified_and_better_than_witness(r, 600.0)


def test_every_sweep_item_on_the_band_is_its_single_tune() -> None:
    kcs = [0.3, 0.9, 2.4, 7.0, 30.0]
    swept = solver.sweep(kcs, scaling=SCALING, band=BAND)
    solver.clear_cache()
    for kc, a in zip(kcs, swept, strict=True):
        b = solver.tune(kc, scaling=SCALING, band=BAND)
        da, db = a.to_dict(), b.to_dict()
        da.pop("solver")
        db.pop("solver")
        assert da == db


def test_a_sign_undecided_beyond_the_first_failure_leaves_the_certificate_exact() -> None:
    # The optimum at kc = 2.4: q2's u² coefficient is within rounding of 0, so its sign near
    # Nyquist is undecided, but C3 and C1 fail first, just above the band: the certificate is
    # decided by the polynomials (it fell back to the grid before), and its first failure
    # agrees with the grid's (which never certifies).
    from bilatune.models import llewellyn_poly as lp

    p = models.Plant()
    k, b, g = 300.48333792758893, 160.00002083317275, 3.144037187364752e-05
    exact = models.llewellyn_certificate(k, b, g, p, w_min=0.01, w_max=600.0, w_limit=None)
    grid = lp._certify_grid(k, b, g, p, 0.01, 600.0, p.nyquist)
    assert exact.method == "exact" and grid.method == "grid"
    assert exact.certified and not grid.certified
    assert exact.w_c is not None and grid.w_c is not None
    assert abs(exact.w_c - grid.w_c) <= 1e-9 * grid.w_c
    r = solver.tune(2.4, scaling=SCALING, band=BAND)
    assert r.stability is not None and r.stability.method == "exact"


@pytest.mark.parametrize("kc", [0.0123, 2.4, 47.0])
def test_the_band_up_to_450_is_tuned(kc: float) -> None:
    # On 0.01-450 rad/s the optimum has Bfp_max and ψ_3 at the top active, Kfp ~ 1e4 N/m:
    # J is flat in Kfp there, Newton's steps stall at ~1e-9 relative (the rounding of the
    # KKT system), above its 1e-12 test, and every attempt failed: "infeasible" (the witness
    # above is certified up to 600 rad/s). Newton on that set is now accepted where it stalls.
    band = {"w_min": 0.01, "w_max": 450.0}
    r = solver.tune(kc, scaling=SCALING, band=band)
    assert r.status == "optimal", r.diagnosis
    assert r.solver.nlp == "newton" and "bfp_max" in r.active and "llewellyn" in r.active
    assert r.stability is not None and r.stability.certified and r.stability.method == "exact"
    _check_certified_and_better_than_witness(r, 450.0)


def test_gains_with_a_loop_pole_next_to_the_band_are_not_certified() -> None:
    # On 0.001-300 rad/s the subsets' Newton reached Bfp = Kfp·Te/2 − Bv with g at its floor:
    # den = |NQ|² has a near double root 4e-9 (relative) above u_hi, its expanded value
    # rounds to 0 there, and the minima divided by it (ZeroDivisionError, an "internal
    # error" item in a sweep). Such gains are not decided: the case is not certified.
    from bilatune.solver import fp
    from bilatune.solver.tune import context

    ctx = context(solver.TuneOptions.build(scaling=SCALING, band={"w_min": 0.001, "w_max": 300.0}))
    assert not fp.pole_free(ctx.consts(), 29754.99873365828, 74.28749683422011, 1.000000000001e-12)
    paper = context(solver.TuneOptions.build()).consts()
    assert fp.pole_free(paper, 37.53, 1.164, 85.88 / 6e6)
    r = solver.tune(1.8960726123870408, scaling=SCALING, band={"w_min": 0.001, "w_max": 300.0})
    assert r.status in ("optimal", "infeasible")
    if r.status == "optimal":
        g, sc = r.gains, r.scaling
        assert g is not None
        assert certified_by_models(sc.af, sc.ad, g.kfp, g.bfp, g.gn, 0.001, 300.0)


@pytest.mark.parametrize("kc", [0.01, 1.0, 50.0])
def test_half_nyquist_band_is_tuned_by_newton_and_certified(kc: float) -> None:
    # 0.001-300 rad/s: the optimum has Gn_lim and ψ_3 at the top active with Bfp ~ 141 N·s/m;
    # it was reached by the SQP/IPOPT fallback (or not at all: "infeasible"), now by Newton
    # from the curve's high root.
    band = {"w_min": 0.001, "w_max": 300.0}
    r = solver.tune(kc, scaling=SCALING, band=band)
    assert r.status == "optimal" and r.solver.nlp == "newton"
    assert r.stability is not None and r.stability.certified and r.stability.method == "exact"
    g, sc = r.gains, r.scaling
    assert g is not None
    assert certified_by_models(sc.af, sc.ad, g.kfp, g.bfp, g.gn, 0.001, 300.0)


def test_the_batched_pole_test_is_the_single_one() -> None:
    import numpy as np

    from bilatune.solver import batch, fp
    from bilatune.solver.tune import context

    c = context(solver.TuneOptions.build(band={"w_min": 0.001, "w_max": 300.0})).consts()
    rng = np.random.default_rng(3)
    k = np.exp(rng.uniform(np.log(1e-3), np.log(6e4), 400))
    b = np.maximum(0.5 * c.te * k - c.bv, 1e-6) * np.exp(rng.uniform(0.0, 1e-8, 400))
    b[::2] = np.exp(rng.uniform(np.log(1e-3), np.log(c.bfp_max), 200))
    g = np.exp(rng.uniform(np.log(1e-12), np.log(1.0), 400))
    k[0], b[0], g[0] = 29754.99873365828, 74.28749683422011, 1.000000000001e-12
    got = batch._pole_free(c, k, b, g)
    want = [fp.pole_free(c, float(x), float(y), float(z)) for x, y, z in zip(k, b, g, strict=True)]
    assert got.tolist() == want and not want[0] and any(want)


# Not factored: the oracle restates fp.den_clear's terms in mpmath on purpose (an independent
# check of the ball arithmetic, at 60 digits).
def _den_margin_mp(c: object, kfp: float, bfp: float, g: float, u: object) -> object:
    """den(u) − 4·tol·den_abs(u) at 60 digits, from the same floats (the quadratic in u)."""
    import mpmath as mp

    from bilatune.models.llewellyn_poly import DECIDE_KAPPA

    te, r, a0 = mp.mpf(c.te), mp.mpf(c.r), mp.mpf(c.a0)  # type: ignore[attr-defined]
    k, b, gg = mp.mpf(kfp), mp.mpf(bfp), mp.mpf(g)
    h = k * te / 2
    big_g = gg + r
    ll = 1 + b * big_g
    e = a0 * ll - a0 * h * big_g + 2 * gg * h
    e_abs = a0 * ll + a0 * h * big_g + 2 * gg * h
    abr, a1bg = a0 * b * r, (2 - a0) * (1 + b * gg)
    kk, ka, ahg = abr - a1bg, abr + a1bg, a0 * h * big_g
    den = u * e * e + (ahg + kk * u) ** 2
    den_abs = ahg * ahg + (e_abs * e_abs + 2 * ahg * ka) * u + ka * ka * u * u
    return den - 4 * mp.mpf(DECIDE_KAPPA) * mp.mpf(2) ** -52 * den_abs


def test_a_loop_proven_pole_free_point_by_point_is_so_at_60_digits() -> None:
    """``fp.den_clear`` (the pointwise, ball-arithmetic test pole_free falls back to) never
    says clear where den comes within 4x its rounding bound somewhere on the band."""
    import mpmath as mp
    import numpy as np

    from bilatune.solver import fp
    from bilatune.solver.tune import context

    mp.mp.dps = 60
    rng = np.random.default_rng(11)
    clear = refused = 0
    for w_max in (35.0, 300.0, 600.0, 620.0, 627.0):
        c = context(solver.TuneOptions.build(band={"w_min": 0.01, "w_max": w_max})).consts()
        us = [
            mp.mpf(c.u_lo) * (mp.mpf(c.u_hi) / mp.mpf(c.u_lo)) ** (mp.mpf(i) / 400)
            for i in range(401)
        ]
        for _ in range(60):
            k = float(np.exp(rng.uniform(np.log(1e-3), np.log(c.kfp_max))))
            # Bfp near Kfp·Te/2 − Bv (E ≈ 0: den nearly vanishes), or at Bfp_max with g small
            # (K ≈ 0: den's u² term nearly vanishes), or anywhere.
            pick = rng.uniform()
            g = float(np.exp(rng.uniform(np.log(1e-12), np.log(1.0))))
            if pick < 0.4:
                b = max(0.5 * c.te * k - c.bv, 1e-6) * float(np.exp(rng.uniform(-1e-6, 1e-6)))
            elif pick < 0.7:
                b = c.bfp_max * float(np.exp(rng.uniform(-1e-9, 0.0)))
                g = float(np.exp(rng.uniform(np.log(1e-12), np.log(1e-5))))
            else:
                b = float(np.exp(rng.uniform(np.log(1e-3), np.log(c.bfp_max))))
            if fp.den_clear(c, k, b, g):
                clear += 1
                assert min(_den_margin_mp(c, k, b, g, u) for u in us) > 0, (w_max, k, b, g)
            else:
                refused += 1
    assert clear > 100 and refused > 10  # both answers were exercised


def test_the_620_band_s_engine_point_is_proven_pole_free_point_by_point_only() -> None:
    # 0.01-620 rad/s: den's smallest value near u = 0 against its rounding at the band's top
    # (pole_free's first bound) refuses the engine's point; den exceeds its rounding bound by
    # ~1e10 at every u, which den_clear proves. The engine then answers certified gains.
    from bilatune.solver import fp
    from bilatune.solver.tune import context

    band = {"w_min": 0.01, "w_max": 620.0}
    ctx = context(solver.TuneOptions.build(scaling=SCALING, band=band))
    c = ctx.consts()
    x = (4.225527823325494, 160.00002083317275, 2.590e-6)
    tol, _, _, _, ahg, den_abs = fp.den_terms(c, *x)
    assert 0.25 * ahg * ahg <= 4.0 * tol * den_abs  # the first bound alone would refuse it
    assert fp.den_clear(c, *x) and fp.pole_free(c, *x)
    r = solver.tune(0.8, scaling=SCALING, band=band)
    assert r.status == "optimal" and r.stability.certified and r.stability.method == "exact"
    g, sc = r.gains, r.scaling
    assert g is not None
    assert certified_by_models(sc.af, sc.ad, g.kfp, g.bfp, g.gn, 0.01, 620.0)


def test_the_pointwise_pole_test_does_not_depend_on_the_ball_precision() -> None:
    """flint's ctx.prec is process-wide (models.twoport_stability raises it while it decides,
    visible to every thread): den_clear must answer the same at any precision, even at gains
    where den's margin crosses 0 (found by bisection in Bfp)."""
    import math

    from flint import ctx as flint_ctx

    from bilatune.solver import fp
    from bilatune.solver.tune import context

    def margin(c: object, k: float, b: float, g: float) -> float:
        lo, hi = c.u_lo, c.u_hi  # type: ignore[attr-defined]
        c0, c1, c2, *_ = fp._den_quadratic(c, k, b, g, float)  # type: ignore[arg-type]
        us = [lo, hi] + ([-c1 / (2 * c2)] if c2 > 0 and lo < -c1 / (2 * c2) < hi else [])
        return min(c0 + (c1 + c2 * u) * u for u in us)

    edges = 0
    saved = flint_ctx.prec
    try:
        for w_max in (35.0, 300.0, 620.0):
            c = context(solver.TuneOptions.build(band={"w_min": 0.01, "w_max": w_max})).consts()
            for i in range(40):
                k = math.exp(math.log(1e-3) + i / 40 * (math.log(c.kfp_max) - math.log(1e-3)))
                b1 = max(0.5 * c.te * k - c.bv, 1e-9)
                b0, g = b1 * (1 - 1e-3), 1e-12 * 10.0 ** (i % 12)
                if (margin(c, k, b0, g) > 0) == (margin(c, k, b1, g) > 0):
                    continue
                for _ in range(80):  # to the edge, in Bfp
                    m = 0.5 * (b0 + b1)
                    if (margin(c, k, m, g) > 0) == (margin(c, k, b0, g) > 0):
                        b0 = m
                    else:
                        b1 = m
                edges += 1
                for b in (b0, b1, math.nextafter(b0, 0.0), math.nextafter(b1, math.inf)):
                    answers = set()
                    for prec in (53, 106, 424):
                        flint_ctx.prec = prec
                        answers.add(fp.den_clear(c, k, b, g))
                    assert len(answers) == 1, (w_max, k, b, g)
            # Bfp at Bfp_max: den's u² coefficient c2 changes sign with g (K ≈ 0).
            b = c.bfp_max * (1.0 - 1e-12)
            for k in (1.0, 30.0, 1e3):
                g0, g1 = 1e-12, 1e-3
                if (fp._den_quadratic(c, k, b, g0, float)[2] > 0) == (
                    fp._den_quadratic(c, k, b, g1, float)[2] > 0
                ):
                    continue
                for _ in range(120):
                    m = math.sqrt(g0 * g1)
                    c2m = fp._den_quadratic(c, k, b, m, float)[2]
                    c20 = fp._den_quadratic(c, k, b, g0, float)[2]
                    g0, g1 = (m, g1) if (c2m > 0) == (c20 > 0) else (g0, m)
                edges += 1
                for g in (g0, g1, math.nextafter(g0, 0.0), math.nextafter(g1, 1.0)):
                    answers = set()
                    for prec in (53, 106, 424):
                        flint_ctx.prec = prec
                        answers.add(fp.den_clear(c, k, b, g))
                    assert len(answers) == 1, (w_max, k, b, g)
    finally:
        flint_ctx.prec = saved
    assert edges >= 8


def test_the_pointwise_pole_test_makes_no_claim_within_rounding_of_nyquist() -> None:
    # tan²(w_max·Te/2) in floats is off by more than den_clear's 2⁻⁴⁰ widening once w_max is
    # within ~5e-5 of Nyquist: from u_hi > U_TRUSTED (~0.2 %) it answers False.
    import math

    from bilatune.solver import fp
    from bilatune.solver.tune import context

    nyquist = math.pi / 0.005
    x = (4.225527823325494, 160.00002083317275, 2.590e-6)
    near = context(solver.TuneOptions.build(band={"w_min": 0.01, "w_max": 0.99 * nyquist}))
    assert near.consts().u_hi <= fp.U_TRUSTED and fp.den_clear(near.consts(), *x)
    edge = context(solver.TuneOptions.build(band={"w_min": 0.01, "w_max": 0.9999 * nyquist}))
    assert edge.consts().u_hi > fp.U_TRUSTED and not fp.den_clear(edge.consts(), *x)


def test_the_pointwise_pole_test_does_not_wait_for_the_ball_precision_lock() -> None:
    # Another thread's robust certificate holds flint's precision lock for seconds: the
    # near-Nyquist pole test proves in exact rationals and must not wait behind it.
    from bilatune.solver import fp
    from bilatune.solver.tune import context
    from tests.helpers import while_the_ball_lock_is_held

    band = {"w_min": 0.01, "w_max": 620.0}
    r = solver.tune(2.4, scaling=SCALING, band=band)
    assert r.gains is not None
    g = r.gains.gn * r.scaling.ad / r.scaling.af
    c = context(solver.TuneOptions.build(scaling=SCALING, band=band)).consts()
    assert while_the_ball_lock_is_held(fp.den_clear, c, r.gains.kfp, r.gains.bfp, g) is True
