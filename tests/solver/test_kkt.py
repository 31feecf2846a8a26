"""The Newton/KKT machinery: generated derivatives, batches with the scalar bits, canonical ends."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models
from bilatune.models import llewellyn_coefficients
from bilatune.solver import fp, kkt
from bilatune.solver._llewellyn_jets import JETS
from bilatune.solver.options import Band, Requirements, Weights

CTX = fp.Context(models.PAPER_PLANT, Band(), 0.9, Weights(), Requirements())


def _casadi_jet(i: int) -> ca.Function:
    """ψ_i and its first and second derivatives by CasADi's AD of the same formulas."""
    a0, r, b, h, g, u, eps = (ca.SX.sym(n) for n in ("a0", "r", "b", "h", "g", "u", "eps"))
    co = llewellyn_coefficients(a0, r, b, h, g)
    name = ("q1", "q2", "r3")[i]

    def horner(c: list) -> ca.SX:
        acc = c[-1]
        for ck in c[-2::-1]:
            acc = acc * u + ck
        return acc

    psi = horner(co[name]) - eps * horner(co[name + "_abs"])
    x = ca.vertcat(b, h, g, u)
    hess, grad = ca.hessian(psi, x)
    return ca.Function("jet", [a0, r, b, h, g, u, eps], [psi, grad, hess])


@pytest.mark.parametrize("i", [0, 1, 2])
def test_generated_jets_equal_casadi_automatic_differentiation(i: int) -> None:
    f = _casadi_jet(i)
    rng = np.random.default_rng(i)
    for _ in range(20):
        a0, r = 10 ** rng.uniform(-5, -1), 10 ** rng.uniform(-1, 2)
        b, h, g = 10 ** rng.uniform(-2, 2), 10 ** rng.uniform(-3, 2), 10 ** rng.uniform(-4, 2)
        u, eps = 10 ** rng.uniform(-8, 0), 1e-9
        o = JETS[i](a0, r, b, h, g, u, eps)
        v, grad, hess = (np.asarray(x, dtype=float) for x in f(a0, r, b, h, g, u, eps))
        assert_allclose(o[0], v.item(), rtol=1e-10)
        assert_allclose(o[1:5], grad.ravel(), rtol=1e-8, atol=1e-10 * np.max(np.abs(grad)))
        upper = [hess[p, q] for p in range(4) for q in range(p, 4)]
        assert_allclose(o[5:], upper, rtol=1e-8, atol=1e-10 * np.max(np.abs(hess)))


def _case(s: float) -> tuple[fp.FPSolution, kkt.CaseData]:
    fp.clear_cache()
    sol = fp.solve_case(CTX, s)
    rr = fp.relax_case(CTX, s)
    return sol, fp.case_data(CTX, s, rr.value)


def test_the_kkt_residual_vanishes_at_a_solution() -> None:
    sol, d = _case(120.0)
    c = CTX.consts()
    assert sol.kinds == (kkt.GN_LIMIT, kkt.TOP[2])
    f, _ = kkt._system(list(sol.z), sol.kinds, kkt._pieces(list(sol.z), sol.kinds, c, d))
    # Stationarity (scaled J), Gn_lim, and the margin relative to its terms' size.
    assert max(abs(x) for x in f[:3]) < 1e-13
    assert abs(f[3]) < 1e-15
    pa = llewellyn_coefficients(c.a0, c.r, sol.z[1], 0.5 * c.te * sol.z[0], sol.z[2])["r3_abs"]
    assert abs(f[4]) < 1e-13 * sum(x * c.u_hi**k for k, x in enumerate(pa))


def test_canonical_end_does_not_depend_on_the_start() -> None:
    sol, d = _case(300.0)
    c = CTX.consts()
    rng = np.random.default_rng(0)
    ends = set()
    for _ in range(20):
        z0 = [x * (1 + 1e-3 * rng.standard_normal()) for x in sol.z]
        z, ok = kkt.newton(z0, sol.kinds, c, d)
        assert ok
        zc, ok2 = kkt.canonical(z, sol.kinds, c, d)
        assert ok2
        ends.add(tuple(zc))
    assert ends == {tuple(kkt.canonical(list(sol.z), sol.kinds, c, d)[0])}


def test_a_batch_takes_the_scalar_steps_bit_for_bit() -> None:
    c = CTX.consts()
    ss = np.geomspace(1.0, 5000.0, 64)
    sols = [fp.solve_case(CTX, float(s)) for s in ss]
    kinds = sols[0].kinds
    keep = [i for i, x in enumerate(sols) if x.kinds == kinds]
    rrs = [fp.relax_case(CTX, float(ss[i])) for i in keep]
    d = kkt.CaseData(
        cs=ss[keep],
        wn=1 / CTX.plant.bv,
        wb=0.0,
        j0=np.array([r.value for r in rrs]),
        k_lo=np.full(len(keep), fp.KFP_FLOOR),
        b_lo=fp.BFP_FLOOR,
        g_lo=fp.G_FLOOR,
        g_hi=fp.G_CEIL,
    )
    rng = np.random.default_rng(1)
    z0 = np.array([sols[i].z for i in keep]) * (1 + 1e-4 * rng.standard_normal((len(keep), 5)))
    zb, okb = kkt.newton([z0[:, j] for j in range(5)], kinds, c, d)
    cb, _ = kkt.canonical(zb, kinds, c, d)
    assert np.all(okb)
    for n, i in enumerate(keep):
        dn = fp.case_data(CTX, float(ss[i]), rrs[n].value)
        zs, oks = kkt.newton(list(z0[n]), kinds, c, dn)
        assert oks
        assert zs == [float(x[n]) for x in zb]  # every step, the same bits
        cs, _ = kkt.canonical(zs, kinds, c, dn)
        assert cs == [float(x[n]) for x in cb]


@pytest.mark.parametrize("w_max", [35.0, 600.0])
def test_the_fused_scalar_system_equals_the_generic_one_bit_for_bit(w_max: float) -> None:
    req = Requirements(contact_stiffness_ratio=0.2, free_motion_damping=5.0)
    ctx = fp.Context(models.PAPER_PLANT, Band(w_max=w_max), 0.9, Weights(), req)
    c = ctx.consts()
    rng = np.random.default_rng(5)
    for trial in range(300):
        d = fp.case_data(ctx, float(rng.uniform(0.1, 100.0)), float(rng.uniform(0.1, 10.0)))
        kinds = tuple(int(k) for k in rng.choice(17, size=int(rng.integers(0, 5)), replace=False))
        tang = sum(1 for k in kinds if k in kkt.TANGENT)
        z = [float(rng.uniform(1.0, 200.0)), float(rng.uniform(1e-3, 3.0))]
        z += [float(rng.uniform(0.01, 20.0)), *rng.uniform(-2.0, 2.0, len(kinds)).tolist()]
        z += rng.uniform(c.u_lo, c.u_hi, tang).tolist()
        if trial % 30 == 0:  # a NaN spreads as in the generic code
            z[int(rng.integers(len(z)))] = float("nan")
        generic = kkt._system(z, kinds, kkt._pieces(z, kinds, c, d))
        # repr: the same bits, NaN and the sign of zero included.
        assert repr(kkt._system_scalar(z, kinds, c, d)) == repr(generic)


def test_the_scalar_solve_is_the_batch_routine() -> None:
    rng = np.random.default_rng(2)
    for n in (3, 4, 5, 7):
        jac = (rng.standard_normal((n, n)) * 10.0 ** rng.integers(-6, 6, (n, 1))).tolist()
        f = rng.standard_normal(n).tolist()
        batch = kkt._solve_batch(
            [np.array([x]) for x in f], [[np.array([x]) for x in r] for r in jac], 1
        )
        assert kkt._solve_scalar(f, jac) == batch[0].tolist()
    assert kkt._solve_scalar([1.0, 1.0], [[1.0, 2.0], [2.0, 4.0]]) is None  # singular


def test_newton_reports_where_a_looser_tolerance_would_have_stopped() -> None:
    c = CTX.consts()
    for s in (30.0, 300.0, 3000.0):
        sol, d = _case(s)
        z0 = [x * (1.0 + 1e-3 * (-1) ** i) for i, x in enumerate(sol.z)]
        seen: list = []
        kkt.newton(z0, sol.kinds, c, d, damp=0.5, count=True, seen=(1e-6, seen))
        assert kkt.newton(z0, sol.kinds, c, d, damp=0.5, count=True, tol=1e-6) == (
            seen[0][0],
            True,
            seen[0][1],
        )


def test_the_stall_retry_replayed_equals_the_retry_run_again() -> None:
    # 0.01-450 rad/s at Te = 5 ms: the strict run stalls, the STALL_TOL retry answers.
    ctx = fp.Context(
        models.PAPER_PLANT, Band(w_min=0.01, w_max=450.0), 0.9, Weights(), Requirements()
    )
    c = ctx.consts()
    replayed = 0
    for s in np.geomspace(0.5, 3000.0, 12):
        rr = fp.relax_case(ctx, float(s))
        d = fp.case_data(ctx, float(s), max(float(rr.value), 1e-300))
        k0 = float(rr.kfp)
        record: list = []
        strict = fp._damped_newton(c, d, k0, record=record)
        again = fp._damped_newton(c, d, k0, tol=fp.STALL_TOL)
        replay = fp._damped_newton(c, d, k0, tol=fp.STALL_TOL, replay=record)
        assert again == replay
        replayed += strict is None and again is not None
    assert replayed > 0


def _solve3_reference(a: tuple) -> tuple | None:
    """Elimination with partial pivoting, loops as written first (``fp._solve3`` unrolls it)."""
    rows = [list(r) for r in a]
    for col in range(3):
        p = max(range(col, 3), key=lambda r: abs(rows[r][col]))
        if rows[p][col] == 0.0:
            return None
        rows[col], rows[p] = rows[p], rows[col]
        piv = rows[col]
        for r in range(col + 1, 3):
            f = rows[r][col] / piv[col]
            for j in range(col, 4):
                rows[r][j] -= f * piv[j]
    x3 = rows[2][3] / rows[2][2]
    x2 = (rows[1][3] - rows[1][2] * x3) / rows[1][1]
    return (rows[0][3] - rows[0][1] * x2 - rows[0][2] * x3) / rows[0][0], x2, x3


def test_the_unrolled_3x3_solve_takes_the_loops_steps() -> None:
    rng = np.random.default_rng(4)
    special = [0.0, -0.0, 1.0, -2.0, float("nan"), float("inf")]
    for t in range(20_000):
        m = rng.uniform(-1.0, 1.0, (3, 4)) * 10.0 ** rng.integers(-8, 9, (3, 4))
        a = tuple(tuple(float(x) for x in row) for row in m)
        if t % 3 == 0:  # ties, zeros and non-finite entries
            a = tuple(
                tuple(special[int(rng.integers(6))] if rng.random() < 0.3 else x for x in row)
                for row in a
            )
        assert repr(fp._solve3(a)) == repr(_solve3_reference(a))


@pytest.mark.parametrize("w_max", [35.0, 600.0])
def test_the_gradient_of_a_constraint_is_the_full_constraints(w_max: float) -> None:
    ctx = fp.Context(models.PAPER_PLANT, Band(w_max=w_max), 0.9, Weights(), Requirements())
    c = ctx.consts()
    rng = np.random.default_rng(6)
    for trial in range(600):
        d = fp.case_data(ctx, float(rng.uniform(0.1, 100.0)), float(rng.uniform(0.1, 10.0)))
        kind = trial % 17
        k, b = float(rng.uniform(1.0, 2000.0)), float(rng.uniform(1e-3, 3.0))
        g, v = float(rng.uniform(1e-3, 20.0)), float(rng.uniform(c.u_lo, c.u_hi))
        want = kkt.constraint(kind, k, b, g, v, c, d)[1]
        assert repr(kkt.constraint_gradient(kind, k, b, g, v, c, d)) == repr(want)
