"""The delayed, damped two-port, its certificate, and the robust certificate over a box."""

from __future__ import annotations

import math
from typing import Any

import mpmath as mp
import numpy as np
import pytest
from flint import arb

from bilatune import models
from bilatune.models import robust
from bilatune.models.llewellyn_poly import DECIDE_KAPPA, polynomial_min_ratio_batch
from tests.helpers import PAPER_BOX

PLANT = models.Plant()
AF, AD = 6e6, 5e4
PAPER_GAINS = (100.0, 2.0, 48.0)


def _g(gn: float, af: float = AF, ad: float = AD) -> float:
    return gn * ad / af


# -- the two-port, against an independent solve of the loop's equations -----------------------
def _twoport_by_solve(
    k: float, b: float, gn: float, w: np.ndarray, d: int, bo: float
) -> np.ndarray:
    """P(z) from python-control's V(z), C(z) and the loop's equations solved numerically.

    Unknowns x = (Vm, Vc, Fm, Fop′-driven Fop): Vm = V·(Fop + Fm), Fm = C·(Ad·λ·Vc − Vm),
    Vc = Gn·(Fe − λ·Fm/Af), Fop = Fop′ − bo·Vm, λ = z^-d; columns for Fop′ = 1 and Fe = 1.
    """
    import control

    te = PLANT.te
    z = np.exp(1j * w * te)
    v = np.array([complex(PLANT.master_tf_z()(zz)) for zz in z])
    c = np.array([complex(models.pi_controller_z(k, b, te)(zz)) for zz in z])
    lam = np.array([complex(control.tf([1.0], [1.0] + [0.0] * d, te)(zz)) for zz in z])
    out = np.empty((len(w), 2, 2), dtype=complex)
    for i in range(len(w)):
        # rows: equations; columns: Vm, Vc, Fm, Fop
        a = np.array(
            [
                [1.0, 0.0, -v[i], -v[i]],
                [c[i], -c[i] * AD * lam[i], 1.0, 0.0],
                [0.0, 1.0, gn * lam[i] / AF, 0.0],
                [bo, 0.0, 0.0, 1.0],
            ]
        )
        rhs = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, gn], [1.0, 0.0]])
        x = np.linalg.solve(a, rhs)
        out[i] = x[:2, :]
    return out


@pytest.mark.parametrize(("d", "bo"), [(0, 0.0), (1, 0.0), (2, 0.0), (0, 0.7), (3, 1.5)])
def test_admittance_equals_the_solved_loop(d: int, bo: float) -> None:
    k, b, gn = PAPER_GAINS
    w = np.array([0.05, 1.0, 17.0, 35.0, 200.0, 600.0])
    p = models.admittance(AF, AD, k, b, gn, w, PLANT, delay=d, operator_damping=bo)
    ref = _twoport_by_solve(k, b, gn, w, d, bo)
    for i, j, pij in ((0, 0, p[0]), (0, 1, p[1]), (1, 0, p[2]), (1, 1, p[3])):
        np.testing.assert_allclose(pij, ref[:, i, j], rtol=1e-9)


def test_default_arguments_are_the_paper_two_port() -> None:
    k, b, gn = PAPER_GAINS
    w = np.geomspace(0.01, 600.0, 50)
    assert all(
        np.array_equal(x, y)
        for x, y in zip(
            models.llewellyn(AF, AD, k, b, gn, w, PLANT),
            models.llewellyn(AF, AD, k, b, gn, w, PLANT, delay=0, operator_damping=0.0),
            strict=True,
        )
    )


def test_damped_conditions_are_the_absorbed_two_port() -> None:
    k, b, gn = PAPER_GAINS
    w = np.geomspace(0.01, 600.0, 200)
    bo = 0.8
    p11, p12, p21, p22 = models.admittance(AF, AD, k, b, gn, w, PLANT)
    q = 1.0 + bo * p11
    a11, a22, pp = p11 / q, p22 - bo * p12 * p21 / q, p12 * p21 / q**2
    c3 = 2 * a11.real * a22.real - np.abs(pp) - pp.real
    got = models.llewellyn(AF, AD, k, b, gn, w, PLANT, operator_damping=bo)
    np.testing.assert_allclose(got[0], a11.real, rtol=1e-12)
    np.testing.assert_allclose(got[1], a22.real, rtol=1e-12)
    np.testing.assert_allclose(got[2], c3, rtol=1e-6, atol=1e-12 * np.max(np.abs(c3)))


# -- the certificate with delay and damping, against a dense grid and mpmath ---------------------
def _grid_first_failure(
    k: float, b: float, g: float, d: int, bo: float, top: float
) -> float | None:
    w = np.geomspace(1e-2, top, 400_001)
    c = np.stack(models.llewellyn_normalized(k, b, g, w, PLANT, delay=d, operator_damping=bo))
    bad = np.flatnonzero((c < 0.0).any(axis=0))
    return None if bad.size == 0 else float(w[bad[0]])


_CASES = [
    (100.0, 2.0, 0.4),
    (110.5, 2.01, 0.39),
    (20.0, 1.0, 0.05),
    (300.0, 1.5, 0.8),
    (5.0, 0.3, 2.0),
]


@pytest.mark.parametrize("d", [1, 2])
@pytest.mark.parametrize(("k", "b", "g"), _CASES)
def test_delayed_certificate_equals_the_dense_grid(d: int, k: float, b: float, g: float) -> None:
    top = 0.999 * PLANT.nyquist
    cert = robust.general_certificate(k, b, g, PLANT, 1e-2, 35.0, top, delay=d)
    assert cert.method == "exact"
    grid = _grid_first_failure(k, b, g, d, 0.0, top)
    if grid is None:
        assert cert.w_c is None
    else:
        assert cert.w_c is not None
        # the grid's spacing is 2e-5 relative: the first failing point is just above w_c
        assert cert.w_c <= grid <= cert.w_c * (1 + 5e-5)
    assert cert.certified == (grid is None or grid > 35.0)


def _mp_conditions(k: float, b: float, g: float, w: mp.mpf, d: int, bo: float) -> list[mp.mpf]:
    te = mp.mpf(PLANT.te)
    z = mp.exp(1j * w * te)
    delta = mp.exp(-mp.mpf(PLANT.bv) * te / mp.mpf(PLANT.mv))
    v = (1 - delta) / mp.mpf(PLANT.bv) / (z - delta)
    c = b + k * te * (z + 1) / (2 * (z - 1))
    lam = z ** (-d)
    q = 1 + g * c * lam**2 + c * v
    p11 = v * (1 + g * c * lam**2) / q
    p22 = (1 + c * v) / q
    ww = c * v * lam / q
    qq = 1 + bo * p11
    p22 = p22 - bo * g * ww**2 / qq
    p11, ww = p11 / qq, ww / qq
    pp = g * ww**2
    return [mp.re(p11), mp.re(p22), 2 * mp.re(p11) * mp.re(p22) - abs(pp) - mp.re(pp)]


@pytest.mark.parametrize(("d", "bo"), [(1, 0.0), (2, 0.0), (0, 0.5), (1, 1.0)])
def test_w_c_against_mpmath(d: int, bo: float) -> None:
    k, b, g = 20.0, 1.0, 0.05
    cert = robust.general_certificate(k, b, g, PLANT, 1e-2, 35.0, delay=d, operator_damping=bo)
    assert cert.w_c is not None and cert.condition is not None
    i = cert.condition - 1
    with mp.workdps(40):
        root = mp.findroot(
            lambda x: _mp_conditions(k, b, g, x, d, bo)[i], mp.mpf(cert.w_c), tol=mp.mpf(10) ** -30
        )
        before = _mp_conditions(k, b, g, root * (1 - mp.mpf(10) ** -8), d, bo)
    assert abs(float(root) - cert.w_c) <= 1e-10 * cert.w_c
    assert all(x > 0 for x in before)  # the first failure: all conditions hold just below


def test_operator_damping_certifies_more() -> None:
    """Gains that fail Llewellyn (any passive operator) are certified for Re Zh ≥ 0.5 N·s/m."""
    k, b, g = 20.0, 1.0, 0.05
    plain = robust.general_certificate(k, b, g, PLANT, 1e-2, 35.0)
    damped = robust.general_certificate(k, b, g, PLANT, 1e-2, 35.0, operator_damping=0.5)
    assert plain.certified is False and damped.certified is True
    assert _grid_first_failure(k, b, g, 0, 0.5, 35.0) is None
    assert damped.w_c is not None and plain.w_c is not None and damped.w_c > plain.w_c


def test_without_delay_and_damping_it_is_the_closed_form() -> None:
    k, b, g = 100.0, 2.0, 0.4
    assert robust.general_certificate(k, b, g, PLANT, 1e-2, 35.0) == models.llewellyn_certificate(
        k, b, g, PLANT, 1e-2, 35.0
    )


def test_ball_polynomials_enclose_the_conditions() -> None:
    """At a point plant the ball polynomials give the conditions (C3 with the |N|² identity)."""
    k, b, g = 100.0, 2.0, 0.4
    w = np.geomspace(0.01, 600.0, 9)
    u = np.tan(0.5 * w * PLANT.te) ** 2
    for d, bo in ((1, 0.0), (2, 0.3), (0, 1.0)):
        signs, den = robust.ball_sign_polynomials(
            k, b, g, arb(PLANT.mv), arb(PLANT.bv), arb(PLANT.te), d, bo
        )

        def pv(c: list[arb]) -> np.ndarray:
            return np.polynomial.polynomial.polyval(u, [float(x.mid()) for x in c])

        ref = models.llewellyn_normalized(k, b, g, w, PLANT, delay=d, operator_damping=bo)
        np.testing.assert_allclose(pv(signs[0]) / pv(den), ref[0], rtol=1e-11)
        np.testing.assert_allclose(pv(signs[1]) / pv(den), ref[1], rtol=1e-11)
        np.testing.assert_allclose(u * pv(signs[2]) / pv(den), ref[2], rtol=1e-6)


# -- the robust certificate ------------------------------------------------------------------
def _nominal_ok(
    k: float, b: float, g: float, plants: np.ndarray, w_min: float, w_max: float
) -> np.ndarray:
    """The exact nominal certificate of one gain at many plants (columns mv, bv, te), batched.

    Each plant's sign polynomials (``llewellyn_coefficients`` on arrays) are scaled to
    u = u_hi·x and checked on x ∈ [0, 1] by ``polynomial_min_ratio_batch``: a ratio above the
    rounding bound proves > 0 ([0, u_lo) is checked too, which can only be stricter); the
    few within rounding take the scalar certificate.
    """
    mv, bv, te = plants[:, 0], plants[:, 1], plants[:, 2]
    a0 = -np.expm1(-bv * te / mv)
    co = models.llewellyn_coefficients(a0, 1.0 / bv, b, 0.5 * k * te, g)
    u_hi = np.tan(0.5 * w_max * te) ** 2
    ok = np.ones(len(plants), dtype=bool)
    undecided = np.zeros(len(plants), dtype=bool)
    tol = DECIDE_KAPPA * 2.0**-52
    for name in ("q1", "q2", "r3"):
        c = np.stack([np.broadcast_to(x, mv.shape) for x in co[name]], axis=1)
        ca = np.stack([np.broadcast_to(x, mv.shape) for x in co[name + "_abs"]], axis=1)
        scale = u_hi[:, None] ** np.arange(c.shape[1])
        ratio, _ = polynomial_min_ratio_batch(c * scale, ca * scale, 0.0, 1.0)
        ok &= ratio > -tol
        undecided |= np.abs(ratio) <= tol
    for i in np.flatnonzero(undecided):
        p = models.Plant(mv=plants[i, 0], bv=plants[i, 1], te=plants[i, 2])
        ok[i] = models.llewellyn_certificate(k, b, g, p, w_min, w_max).certified
    return ok


def _plants(box: dict[str, tuple[float, float]], n: int, rng: np.random.Generator) -> np.ndarray:
    lo = np.array([box[x][0] for x in ("mv", "bv", "te")])
    hi = np.array([box[x][1] for x in ("mv", "bv", "te")])
    corners = np.array([[(lo, hi)[(i >> j) & 1][j] for j in range(3)] for i in range(8)])
    return np.vstack([corners, lo + (hi - lo) * rng.random((n - 8, 3))])


def _random_gains(rng: np.random.Generator, k_max: float, g_max: float) -> tuple[float, ...]:
    """Kfp log-uniform in [20, k_max] N/m, Bfp uniform in [0.8, 3] N·s/m, g log-uniform in
    [0.05, g_max] m/(N·s), drawn in that order."""
    k = float(np.exp(rng.uniform(np.log(20.0), np.log(k_max))))
    b = float(rng.uniform(0.8, 3.0))
    g = float(np.exp(rng.uniform(np.log(0.05), np.log(g_max))))
    return k, b, g


def _box(rel: Any) -> dict[str, tuple[float, float]]:
    """The box of relative half-widths ``rel`` on mv, bv and (a tenth of it) te."""
    return {
        "mv": (0.4 * (1 - rel[0]), 0.4 * (1 + rel[0])),
        "bv": (0.1 * (1 - rel[1]), 0.1 * (1 + rel[1])),
        "te": (0.005 * (1 - rel[2] / 10), 0.005 * (1 + rel[2] / 10)),
    }


def test_no_false_robust_certificate() -> None:
    rng = np.random.default_rng(16)
    certified = 0
    for _ in range(50):
        k, b, g = _random_gains(rng, 300.0, 0.8)
        w_max = float(rng.uniform(15.0, 34.0))
        rel = rng.uniform(0.01, 0.25, size=3)
        box = _box(rel)
        rc = robust.robust_certificate(k, b, g, PLANT, box, 0.01, w_max, max_boxes=300)
        if rc.certified is not True:
            if rc.certified is False:
                ce = rc.counterexample
                assert ce is not None and ce["value"] < 0.0
            continue
        certified += 1
        ok = _nominal_ok(k, b, g, _plants(box, 10_000, rng), 0.01, w_max)
        assert ok.all(), (k, b, g, w_max, box)
    assert certified >= 10  # the check is not vacuous


def test_nominal_tuning_is_not_robust_on_the_paper_box() -> None:
    from bilatune import solver

    r = solver.tune(2.4).to_dict()
    gains, sc = r["gains"], r["scaling"]
    g = gains["gn"] * sc["ad"] / sc["af"]
    rc = robust.robust_certificate(
        gains["kfp"], gains["bfp"], g, PLANT, PAPER_BOX, 0.01, 35.0, gn=gains["gn"]
    )
    assert rc.certified is False
    ce = rc.counterexample
    assert ce is not None and ce["value"] < 0.0 and 0.01 <= ce["w"] <= 35.0
    for name, (lo, hi) in PAPER_BOX.items():
        assert lo <= ce[name] <= hi
    p = models.Plant(mv=ce["mv"], bv=ce["bv"], tau1=ce["tau1"], tau2=ce["tau2"], te=ce["te"])
    # confirmed by that plant's exact certificate and by the two-port itself
    assert (
        models.llewellyn_certificate(gains["kfp"], gains["bfp"], g, p, 0.01, 35.0).certified
        is False
    )
    c = models.llewellyn(sc["af"], sc["ad"], gains["kfp"], gains["bfp"], gains["gn"], [ce["w"]], p)
    assert c[ce["condition"] - 1][0] == pytest.approx(ce["value"], rel=1e-9)
    assert ce["tau1"] == PLANT.tau1 and ce["tau2"] == PLANT.tau2  # not in the FP two-port


def test_robust_certified_box_and_its_worst_point() -> None:
    k, b, g = 100.0, 2.0, _g(48.0)
    box = {"mv": (0.36, 0.44), "bv": (0.09, 0.11), "te": (0.00495, 0.00505)}
    rc = robust.robust_certificate(k, b, g, PLANT, box, 0.01, 25.0, gn=48.0)
    assert rc.certified is True and rc.counterexample is None and rc.boxes >= 1
    assert rc.worst is not None and rc.worst["value"] > 0.0


def test_budget_exhausted_is_undecided_not_certified() -> None:
    k, b, g = 100.0, 2.0, _g(48.0)
    rc = robust.robust_certificate(k, b, g, PLANT, PAPER_BOX, 0.01, 30.0, max_boxes=3)
    assert rc.certified is None and rc.boxes == 3


def test_tau_intervals_do_not_change_the_fp_verdict() -> None:
    k, b, g = 100.0, 2.0, _g(48.0)
    box = {"mv": (0.38, 0.42)}
    wide = {**box, "tau1": (1e-4, 1e-2), "tau2": (1e-4, 1e-2)}
    a = robust.robust_certificate(k, b, g, PLANT, box, 0.01, 25.0)
    c = robust.robust_certificate(k, b, g, PLANT, wide, 0.01, 25.0)
    assert (a.certified, a.boxes) == (c.certified, c.boxes)
    assert math.isfinite(a.worst["value"])


def test_batched_nominal_check_agrees_with_the_scalar_certificate() -> None:
    """The batch check of ``test_no_false_robust_certificate`` can fail: on a box the nominal
    tuning does not hold on, it flags the same plants as the scalar certificate."""
    rng = np.random.default_rng(3)
    k, b, g = 110.49562000960867, 2.01098956916433, 0.3934893051130477
    plants = _plants(PAPER_BOX, 300, rng)
    ok = _nominal_ok(k, b, g, plants, 0.01, 35.0)
    ref = np.array(
        [
            models.llewellyn_certificate(
                k, b, g, models.Plant(mv=p[0], bv=p[1], te=p[2]), 0.01, 35.0
            ).certified
            for p in plants
        ]
    )
    assert 0 < ok.sum() < len(ok)  # a mix: the check decides both ways
    np.testing.assert_array_equal(ok, ref)


def test_ball_enclosures_contain_every_plant_of_the_box() -> None:
    """Naive and mean-value enclosures of the sign polynomials' values hold every point plant."""
    rng = np.random.default_rng(5)
    k, b, g = 100.0, 2.0, 0.4
    box = {"mv": (0.32, 0.48), "bv": (0.08, 0.12), "te": (0.0049, 0.0051)}
    balls = {n: robust._ball(*box[n]) for n in box}
    mean = robust.fp_ball_polynomials(k, b, g, balls["mv"], balls["bv"], balls["te"])
    naive, _ = robust.ball_sign_polynomials(k, b, g, balls["mv"], balls["bv"], balls["te"])
    for _ in range(200):
        mv, bv, te = (float(rng.uniform(*box[n])) for n in ("mv", "bv", "te"))
        u = float(rng.uniform(0.0, 0.02))
        pt, _ = robust.ball_sign_polynomials(k, b, g, arb(mv), arb(bv), arb(te))
        for i in range(3):
            value = sum(float(c.mid()) * u**j for j, c in enumerate(pt[i]))
            for poly in (mean[i], robust.BallPolynomial(naive[i])):
                enc = poly.linear([arb(u) ** j for j in range(len(poly.coeffs))])
                slack = 1e-12 * abs(value)  # the point value is itself a float of a ball
                assert float(enc.lower()) <= value + slack
                assert value - slack <= float(enc.upper())


def test_damper_absorbed_like_python_controls_feedback() -> None:
    """p11 with the damper is python-control's feedback(p11, b) (negative feedback of the
    handle's velocity through b): the sign of the absorption, on the frequency response."""
    import control

    k, b, gn = PAPER_GAINS
    bo = 0.8
    w = np.array([0.3, 5.0, 30.0, 150.0])
    for d in (0, 1, 2):
        p11 = models.admittance(AF, AD, k, b, gn, w, PLANT, delay=d)[0]
        closed = control.feedback(control.frd(p11, w), bo)
        ref = np.array([complex(closed.eval(x)) for x in w])
        got = models.admittance(AF, AD, k, b, gn, w, PLANT, delay=d, operator_damping=bo)[0]
        np.testing.assert_allclose(got, ref, rtol=1e-12)


def test_robust_certificate_rejects_bad_boxes() -> None:
    with pytest.raises(models.ValidationError) as e:
        robust.robust_certificate(100.0, 2.0, 0.4, PLANT, {"mv": (0.5, 0.3)}, 0.01, 25.0)
    assert e.value.field == "mv"
    with pytest.raises(models.ValidationError) as e:
        robust.robust_certificate(100.0, 2.0, 0.4, PLANT, {"te": (0.004, 0.2)}, 0.01, 25.0)
    assert e.value.field == "te"


def test_general_enclosures_contain_every_plant_of_the_box() -> None:
    """With delay and damping too, the naive and mean-value enclosures hold every plant."""
    rng = np.random.default_rng(9)
    k, b, g = 100.0, 2.0, 0.4
    box = {"mv": (0.32, 0.48), "bv": (0.08, 0.12), "te": (0.0049, 0.0051)}
    balls = {n: robust._ball(*box[n]) for n in box}
    for d, bo in ((1, 0.0), (2, 0.5)):
        mean = robust.general_ball_polynomials(
            k, b, g, balls["mv"], balls["bv"], balls["te"], d, bo
        )
        naive, _ = robust.ball_sign_polynomials(
            k, b, g, balls["mv"], balls["bv"], balls["te"], d, bo
        )
        for _ in range(100):
            mv, bv, te = (float(rng.uniform(*box[n])) for n in ("mv", "bv", "te"))
            u = float(rng.uniform(0.0, 0.02))
            pt, _ = robust.ball_sign_polynomials(k, b, g, arb(mv), arb(bv), arb(te), d, bo)
            for i in range(3):
                value = sum(float(c.mid()) * u**j for j, c in enumerate(pt[i]))
                slack = 1e-12 * abs(value)
                for poly in (mean[i], robust.BallPolynomial(naive[i])):
                    enc = poly.linear([arb(u) ** j for j in range(len(poly.coeffs))])
                    assert float(enc.lower()) <= value + slack
                    assert value - slack <= float(enc.upper())


def test_no_false_robust_certificate_with_delay_and_damping() -> None:
    rng = np.random.default_rng(17)
    certified = 0
    for _ in range(8):
        k, b, g = _random_gains(rng, 200.0, 0.6)
        d, bo = int(rng.integers(0, 3)), float(rng.choice([0.0, 0.5]))
        if d == 0 and bo == 0.0:
            d = 1
        w_max = float(rng.uniform(15.0, 30.0))
        rel = rng.uniform(0.02, 0.2, size=3)
        box = _box(rel)
        rc = robust.robust_certificate(
            k, b, g, PLANT, box, 0.01, w_max, delay=d, operator_damping=bo, max_boxes=400
        )
        if rc.certified is not True:
            continue
        certified += 1
        for mv, bv, te in _plants(box, 300, rng):
            p = models.Plant(mv=mv, bv=bv, te=te)
            cert = robust.general_certificate(k, b, g, p, 0.01, w_max, delay=d, operator_damping=bo)
            assert cert.certified, (k, b, g, d, bo, w_max, box, mv, bv, te)
    assert certified >= 3


# Gains on the edge of the robust certificate (g scaled up until 53 bits no longer decide): at
# more bits the balls are narrower and decide it. flint's precision is process-wide, so a
# caller's (or another thread's) setting changed the answer. (kc 5 / 9 N/m, af 6e6, the robust
# tunes' gains; operator damping 0.5 N·s/m, delay 0 / 1 sample.)
_EDGE_BOX = {"mv": (0.32, 0.48), "bv": (0.08, 0.12), "te": (0.0049, 0.0051)}
_EDGE_CASES = [
    (182.47197333806824, 1.8317564954466248, 0.3918051723684361 * 1.389421108547026, 0),
    (266.75697447878383, 1.5435235409152122, 0.40472105749417125 * 1.6775589715130437, 1),
]


@pytest.mark.parametrize(("kfp", "bfp", "g", "delay"), _EDGE_CASES)
def test_the_robust_answer_does_not_depend_on_the_callers_flint_precision(
    kfp: float, bfp: float, g: float, delay: int
) -> None:
    from flint import ctx

    def cert() -> Any:
        c = robust.robust_certificate(
            kfp,
            bfp,
            g,
            models.Plant(delay=delay),
            _EDGE_BOX,
            0.01,
            35.0,
            delay=delay,
            operator_damping=0.5,
        )
        return c.certified, c.method

    saved = ctx.prec
    try:
        ctx.prec = 53
        at53 = cert()
        for prec in (106, 424):
            ctx.prec = prec
            assert cert() == at53
            assert ctx.prec == prec  # the caller's setting is given back
    finally:
        ctx.prec = saved
    assert at53[0] is None  # the edge: undecided at double precision


def test_the_bernstein_ratio_matrices_do_not_keep_an_earlier_precision() -> None:
    # The cache of R (b = R·q) kept the balls of its first use: after a 424-bit call every
    # later 53-bit certificate computed with 424-bit matrices (an answer of the history).
    from bilatune.models._precision import ball_precision

    n = 7
    robust._RATIO_MATS.clear()
    with ball_precision():
        fresh = [str(robust._ratio_mat(n)[i, k]) for i in range(n + 1) for k in range(n + 1)]
    robust._RATIO_MATS.clear()
    with ball_precision(424):
        robust._ratio_mat(n)
    with ball_precision():
        after = [str(robust._ratio_mat(n)[i, k]) for i in range(n + 1) for k in range(n + 1)]
    assert after == fresh
