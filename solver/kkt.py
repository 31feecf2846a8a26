"""Newton's method on the KKT conditions of the scale-free FP problem, on a given active set.

The problem (``solver.fp``): minimize J = cs/Kfp + wn/g + wb·Bfp over x = (Kfp, Bfp, g) under
algebraic constraints (Gn ≤ margin·Gn_lim, Table 2's bounds, the requirements, the floors) and
Llewellyn's, written as the margins ψ_i(u) = p_i(u) − ε·p_i,abs(u) ≥ 0 for every u =
tan²(ωTe/2) of the band (``models.llewellyn_poly``; ψ_i ≥ 0 proves C_i > 0 with a relative
margin ε). Every constraint is c(x) ≥ 0; a Llewellyn constraint is active at the band's top,
at its bottom, or at an interior tangency point v (ψ_i(v) = 0 and ∂ψ_i/∂u(v) = 0, v unknown).

On an active set A the KKT conditions are the square system

    ∇J(x) − Σ_j μ_j ∇c_j(x, v_j) = 0,   c_j(x, v_j) = 0 (j ∈ A),   ∂ψ/∂u(x, v_l) = 0 (tangencies)

in z = (x, μ, v), solved here by Newton's method with exact derivatives (``_llewellyn_jets``).
Everything is written with + − × / on floats or, for a batch of cases sharing an active set, on
numpy arrays: the same operations in the same order, so a case gets the same bits alone or in
a batch (the linear systems too: the same power-of-2 equilibration, then LAPACK's LU, which
numpy's gufunc applies to each matrix of a stack as to a single one).

``canonical`` makes the answer a function of the problem alone: from a converged z it rounds
every unknown to 36 significant bits and takes one more Newton step, so two starting points
that converged to the same solution (to ~1e-15) end on the same bits, unless the rounding falls
between them (a chance of ~1e-5 per unknown, and then they differ by an ulp: a sweep leaves
such a case to the single path, ``batch.ROUND_GUARD``). Where the KKT point fixes Kfp only
to ~1e-12..1e-9 (``flat``), it rounds to 16 bits and takes two steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._llewellyn_jets_lean import JETS, JETS_1, JETS_X

__all__ = [
    "ALGEBRAIC",
    "BOTTOM",
    "KIND_NAMES",
    "TANGENT",
    "TOP",
    "Consts",
    "canonical",
    "constraint_gradient",
    "constraint_value",
    "newton",
    "round_bits",
]

FloatArray = NDArray[np.float64]

# Constraint kinds (c(x) ≥ 0 each).
GN_LIMIT, BFP_MIN, KFP_MAX, KFP_LO, BFP_MAX, BFP_LO, G_LO, G_HI = range(8)
ALGEBRAIC = (GN_LIMIT, BFP_MIN, KFP_MAX, KFP_LO, BFP_MAX, BFP_LO, G_LO, G_HI)
TOP = (8, 9, 10)  # ψ_1, ψ_2, ψ_3 at the band's top
BOTTOM = (11, 12, 13)  # ... at its bottom
TANGENT = (14, 15, 16)  # ... at an interior tangency point (an unknown v)
KIND_NAMES = (
    "gn_limit",
    "bfp_min",
    "kfp_max",
    "kfp_lo",
    "bfp_max",
    "bfp_lo",
    "g_lo",
    "g_hi",
    "c1_top",
    "c2_top",
    "c3_top",
    "c1_bottom",
    "c2_bottom",
    "c3_bottom",
    "c1_tangent",
    "c2_tangent",
    "c3_tangent",
)
#: Bits kept by the canonical rounding (then one Newton step restores full precision).
ROUND_BITS = 36
#: Bits kept, and Newton steps taken after, where the KKT point fixes Kfp only to far more
#: than an ulp (``flat``): Newton's points scatter by ~5e-13 (0.01-600 rad/s at Te = 5 ms)
#: to ~1e-9 (0.01-450 rad/s) relative there, so 36-bit roundings of two of them often differ;
#: 2⁻¹⁶ ≈ 1.5e-5 is 15,000 times that scatter.
FLAT_BITS, FLAT_STEPS = 16, 2


@dataclass(frozen=True)
class Consts:
    """Everything the constraints need that a sweep's cases share.

    Attributes
    ----------
    a0, r, te, bv : float
        1 − δ, 1/Bv (m/(N·s)), Te (s), Bv (N·s/m).
    margin : float
        Gn ≤ margin·Gn_lim.
    kfp_max, bfp_max : float
        Table 2's bounds (N/m, N·s/m).
    u_lo, u_hi : float
        tan²(ωTe/2) at the band's ends.
    eps : float
        Relative Llewellyn margin ε.
    """

    a0: float
    r: float
    te: float
    bv: float
    margin: float
    kfp_max: float
    bfp_max: float
    u_lo: float
    u_hi: float
    eps: float


@dataclass(frozen=True)
class CaseData:
    """What differs between cases: the objective's weights and the per-case bounds.

    Each field is a float (one case) or an array (a batch).

    Attributes
    ----------
    cs, wn, wb : float or array
        J = cs/Kfp + wn/g + wb·Bfp (N/m, N·s/m, m/(N·s) as the terms need).
    j0 : float or array
        Scale of J (its value near the optimum), so that multipliers are O(1).
    k_lo, b_lo, g_lo, g_hi : float or array
        Lower bounds of Kfp, Bfp, g and upper bound of g.
    """

    cs: Any
    wn: Any
    wb: Any
    j0: Any
    k_lo: Any
    b_lo: Any
    g_lo: Any
    g_hi: Any


def _zero_like(x: Any) -> Any:
    return x * 0.0


def constraint(
    kind: int, k: Any, b: Any, g: Any, v: Any, c: Consts, d: CaseData
) -> tuple[Any, tuple[Any, ...], tuple[Any, ...], Any, tuple[Any, ...], Any]:
    """c(x, v), ∇_x c (3), ∇²_x c (kk, kb, kg, bb, bg, gg), ∂c/∂v, ∇_x ∂c/∂v (3), ∂²c/∂v².

    The v-derivatives are zero except for tangencies. Generic over floats and arrays.
    """
    z = _zero_like(k)
    h2 = 0.5 * c.te
    if kind >= TOP[0]:
        i = (kind - TOP[0]) % 3
        if kind in TOP:
            u = c.u_hi + z
        elif kind in BOTTOM:
            u = c.u_lo + z
        else:
            u = v
        o = JETS[i](c.a0, c.r, b, h2 * k, g, u, c.eps)
        val = o[0]
        grad = (h2 * o[2], o[1], o[3])
        hess = (h2 * h2 * o[9], h2 * o[6], h2 * o[10], o[5], o[7], o[12])
        if kind in TANGENT:
            return val, grad, hess, o[4], (h2 * o[11], o[8], o[13]), o[14]
        return val, grad, hess, z, (z, z, z), z
    zz3 = (z, z, z)
    zz6 = (z, z, z, z, z, z)
    if kind == GN_LIMIT:  # margin − g·(h + b) ≥ 0
        hk = h2 * k
        return (
            c.margin - g * (hk + b),
            (-(g * h2), -g, -(hk + b)),
            (z, z, z - h2, z, z - 1.0, z),
            z,
            zz3,
            z,
        )
    if kind == BFP_MIN:  # b + Bv − h ≥ 0
        return b + c.bv - h2 * k, (z - h2, z + 1.0, z), zz6, z, zz3, z
    if kind == KFP_MAX:
        return c.kfp_max - k, (z - 1.0, z, z), zz6, z, zz3, z
    if kind == KFP_LO:
        return k - d.k_lo, (z + 1.0, z, z), zz6, z, zz3, z
    if kind == BFP_MAX:
        return c.bfp_max - b, (z, z - 1.0, z), zz6, z, zz3, z
    if kind == BFP_LO:
        return b - d.b_lo, (z, z + 1.0, z), zz6, z, zz3, z
    if kind == G_LO:
        return g - d.g_lo, (z, z, z + 1.0), zz6, z, zz3, z
    if kind == G_HI:
        return d.g_hi - g, (z, z, z - 1.0), zz6, z, zz3, z
    raise ValueError(f"unknown constraint kind {kind}")


def constraint_gradient(
    kind: int, k: float, b: float, g: float, v: float, c: Consts, d: CaseData
) -> tuple[float, float, float]:
    """∇_x c of one case (``constraint``'s second output, the same bits), from the gradient jet.

    ``constraint`` evaluates the full jet (Hessian and u-derivatives too); the multipliers'
    checks need the gradient alone.
    """
    if kind < TOP[0]:
        grad: tuple[float, float, float] = constraint(kind, k, b, g, v, c, d)[1]
        return grad
    z = k * 0.0
    h2 = 0.5 * c.te
    u = c.u_hi + z if kind in TOP else (c.u_lo + z if kind in BOTTOM else v)
    o = JETS_1[(kind - TOP[0]) % 3](c.a0, c.r, b, h2 * k, g, u, c.eps)
    return (h2 * o[2], o[1], o[3])


def constraint_value(kind: int, k: Any, b: Any, g: Any, v: Any, c: Consts, d: CaseData) -> Any:
    """c(x, v) alone (see ``constraint``)."""
    return constraint(kind, k, b, g, v, c, d)[0]


def _pieces(
    z: list[Any], active: tuple[int, ...], c: Consts, d: CaseData
) -> tuple[list[Any], list[Any], list[tuple[Any, ...]]]:
    """∇J, (∂²J/∂k², ∂²J/∂g²) of J/j0, and each active constraint's value and derivatives."""
    k, b, g = z[0], z[1], z[2]
    m = len(active)
    zero = _zero_like(k)
    inv = 1.0 / d.j0
    grad_j = [-(d.cs / (k * k)) * inv, d.wb * inv + zero, -(d.wn / (g * g)) * inv]
    hess_j = [2.0 * d.cs / (k * k * k) * inv, 2.0 * d.wn / (g * g * g) * inv]
    tangents = [j for j, kind in enumerate(active) if kind in TANGENT]
    pos = {j: 3 + m + i for i, j in enumerate(tangents)}
    cons = []
    for j, kind in enumerate(active):
        v = z[pos[j]] if j in pos else zero
        cons.append(constraint(kind, k, b, g, v, c, d))
    return grad_j, hess_j, cons


def _system(
    z: list[Any],
    active: tuple[int, ...],
    pieces: tuple[list[Any], list[Any], list[tuple[Any, ...]]],
) -> tuple[list[Any], list[list[Any]]]:
    """Residual F and Jacobian of the KKT system at z = (k, b, g, μ..., v...) (nested lists)."""
    grad_j, hess_j, cons = pieces
    m = len(active)
    tangents = [j for j, kind in enumerate(active) if kind in TANGENT]
    n = 3 + m + len(tangents)
    zero = _zero_like(z[0])
    stat = list(grad_j)
    hl = [[hess_j[0], zero, zero], [zero, zero, zero], [zero, zero, hess_j[1]]]
    jac = [[zero] * n for _ in range(n)]
    rows_c: list[Any] = []
    rows_t: list[Any] = []
    pos = {j: 3 + m + i for i, j in enumerate(tangents)}
    for j in range(m):
        mu = z[3 + j]
        val, grad, hess, du, dxu, duu = cons[j]
        for a in range(3):
            stat[a] = stat[a] - mu * grad[a]
            jac[a][3 + j] = zero - grad[a]
            jac[3 + j][a] = grad[a]
        hk, hkb, hkg, hb, hbg, hg = hess
        full = ((hk, hkb, hkg), (hkb, hb, hbg), (hkg, hbg, hg))
        for a in range(3):
            for e in range(3):
                hl[a][e] = hl[a][e] - mu * full[a][e]
        rows_c.append(val)
        if j in pos:
            col = pos[j]
            for a in range(3):
                jac[a][col] = zero - mu * dxu[a]
                jac[col][a] = dxu[a]
            jac[3 + j][col] = du
            jac[col][col] = duu
            rows_t.append(du)
    for a in range(3):
        for e in range(3):
            jac[a][e] = hl[a][e]
    return stat + rows_c + rows_t, jac


def _system_scalar(
    z: list[float], active: tuple[int, ...], c: Consts, d: CaseData
) -> tuple[list[float], list[list[float]]]:
    """``_system(z, active, _pieces(z, active, c, d))`` of one case, fused.

    The same floating-point operations in the same order (zeros included: ``k·0``, so a NaN
    gain spreads as there), without the generic code's tuples and loops over zero blocks:
    the searches take tens of Newton steps per case. tests/solver/test_kkt.py compares the
    two bit for bit.
    """
    k, b, g = z[0], z[1], z[2]
    m = len(active)
    zero = k * 0.0
    inv = 1.0 / d.j0
    h2 = 0.5 * c.te
    stat = [-(d.cs / (k * k)) * inv, d.wb * inv + zero, -(d.wn / (g * g)) * inv]
    hl = [2.0 * d.cs / (k * k * k) * inv, zero, zero, zero, zero, zero, zero, zero, 0.0]
    hl[8] = 2.0 * d.wn / (g * g * g) * inv
    n = 3 + m + sum(1 for kind in active if kind in TANGENT)
    jac = [[zero] * n for _ in range(n)]
    rows_c: list[float] = []
    rows_t: list[float] = []
    col = 3 + m
    for j, kind in enumerate(active):
        mu = z[3 + j]
        if kind >= TOP[0]:
            tangent = kind in TANGENT
            if tangent:
                u = z[col]
            elif kind in TOP:
                u = c.u_hi + zero
            else:
                u = c.u_lo + zero
            # The lean jet at an end of the band (its u-derivatives are not used there).
            jets = JETS if tangent else JETS_X
            o = jets[(kind - TOP[0]) % 3](c.a0, c.r, b, h2 * k, g, u, c.eps)
            val = o[0]
            g0, g1, g2 = h2 * o[2], o[1], o[3]
            hk, hkb, hkg = h2 * h2 * o[9], h2 * o[6], h2 * o[10]
            hb, hbg, hg = o[5], o[7], o[12]
            if tangent:
                du, dxu, duu = o[4], (h2 * o[11], o[8], o[13]), o[14]
        elif kind == GN_LIMIT:  # ``constraint``'s expressions, written out (the common kinds)
            tangent = False
            hk_ = h2 * k
            val = c.margin - g * (hk_ + b)
            g0, g1, g2 = -(g * h2), -g, -(hk_ + b)
            hk, hkb, hkg, hb, hbg, hg = zero, zero, zero - h2, zero, zero - 1.0, zero
        elif kind == BFP_MAX:
            tangent = False
            val = c.bfp_max - b
            g0, g1, g2 = zero, zero - 1.0, zero
            hk = hkb = hkg = hb = hbg = hg = zero
        else:
            tangent = False
            val, grad, hess = constraint(kind, k, b, g, zero, c, d)[:3]
            g0, g1, g2 = grad
            hk, hkb, hkg, hb, hbg, hg = hess
        stat[0] = stat[0] - mu * g0
        stat[1] = stat[1] - mu * g1
        stat[2] = stat[2] - mu * g2
        r = jac[3 + j]
        jac[0][3 + j] = zero - g0
        jac[1][3 + j] = zero - g1
        jac[2][3 + j] = zero - g2
        r[0], r[1], r[2] = g0, g1, g2
        hl[0] = hl[0] - mu * hk
        hl[1] = hl[1] - mu * hkb
        hl[2] = hl[2] - mu * hkg
        hl[3] = hl[3] - mu * hkb
        hl[4] = hl[4] - mu * hb
        hl[5] = hl[5] - mu * hbg
        hl[6] = hl[6] - mu * hkg
        hl[7] = hl[7] - mu * hbg
        hl[8] = hl[8] - mu * hg
        rows_c.append(val)
        if tangent:
            for a in range(3):
                jac[a][col] = zero - mu * dxu[a]
                jac[col][a] = dxu[a]
            r[col] = du
            jac[col][col] = duu
            rows_t.append(du)
            col += 1
    jac[0][0], jac[0][1], jac[0][2] = hl[0], hl[1], hl[2]
    jac[1][0], jac[1][1], jac[1][2] = hl[3], hl[4], hl[5]
    jac[2][0], jac[2][1], jac[2][2] = hl[6], hl[7], hl[8]
    return stat + rows_c + rows_t, jac


def _ls_multipliers(z: list[float], pieces: Any) -> list[float]:
    """Least-squares multipliers: min ‖∇J − Σ μ_j ∇c_j‖ in variables scaled by the gains."""
    grad_j, _, cons = pieces
    x = (z[0], z[1], z[2])
    if not cons:
        return []
    gj = [grad_j[a] * x[a] for a in range(3)]
    cols = []
    norms = []
    for piece in cons:
        col = [piece[1][a] * x[a] for a in range(3)]
        nrm = math.sqrt(col[0] * col[0] + col[1] * col[1] + col[2] * col[2]) or 1.0
        norms.append(nrm)
        cols.append([v / nrm for v in col])
    gram = [[sum(p * q for p, q in zip(ci, cj, strict=True)) for cj in cols] for ci in cols]
    rhs = [sum(p * q for p, q in zip(ci, gj, strict=True)) for ci in cols]
    try:
        mu = np.linalg.solve(np.array(gram), np.array(rhs)).tolist()
    except np.linalg.LinAlgError:
        return [0.0] * len(cons)
    return [v / n for v, n in zip(mu, norms, strict=True)]


def _ls_multipliers_batch(z: list[Any], pieces: Any) -> list[FloatArray]:
    """``_ls_multipliers`` of a batch (a start only: its bits need not match the scalar's)."""
    grad_j, _, cons = pieces
    m = len(cons)
    if m == 0:
        return []
    x = np.stack([np.asarray(v, dtype=np.float64) for v in z[:3]], -1)
    gj = np.stack([np.asarray(v, dtype=np.float64) for v in grad_j], -1) * x
    cols = np.stack(
        [np.stack([np.asarray(v, dtype=np.float64) for v in piece[1]], -1) * x for piece in cons],
        -1,
    )  # (n, 3, m)
    norms = np.linalg.norm(cols, axis=1)
    norms = np.where(norms > 0.0, norms, 1.0)
    cols = cols / norms[:, None, :]
    gram = np.einsum("nim,nik->nmk", cols, cols)
    rhs = np.einsum("nim,ni->nm", cols, gj)
    with np.errstate(all="ignore"):
        try:
            mu = np.linalg.solve(gram, rhs[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            mu = np.zeros_like(rhs)
    mu = np.where(np.isfinite(mu), mu, 0.0) / norms
    return [mu[:, j] for j in range(m)]


def _pow2_inv(x: float) -> float:
    """2^−e with x = m·2^e, m in [0.5, 1) (exact); 1 where x is 0 or not finite."""
    if not (x > 0.0 and math.isfinite(x)):
        return 1.0
    return math.ldexp(1.0, -math.frexp(x)[1])


def _solve_scalar(f: list[float], jac: list[list[float]]) -> list[float] | None:
    """−J⁻¹F, rows equilibrated by powers of 2 (exact), by LAPACK's LU with partial pivoting.

    ``_solve_batch`` scales by the same powers of 2 and calls the same LAPACK routine on a
    stack: numpy's gufunc solves each matrix of a stack as it solves a single one, so a case
    gets the same bits alone or in a batch (tests/solver/test_kkt.py checks it).
    """
    n = len(f)
    rows: list[float] = []  # [A | b], row after row, in one array
    for row, fi in zip(jac, f, strict=True):
        mx = max(map(abs, row))
        r = math.ldexp(1.0, -math.frexp(mx)[1]) if 0.0 < mx < math.inf else 1.0  # _pow2_inv
        rows += map(r.__mul__, row)  # r·x = x·r (a power of 2 times each entry)
        rows.append(-fi * r)
    ab = np.array(rows).reshape(1, n, n + 1)
    try:
        x = np.linalg.solve(ab[:, :, :n], ab[:, :, n:])
    except np.linalg.LinAlgError:
        return None
    out: list[float] = x.ravel().tolist()
    for v in out:
        if not -math.inf < v < math.inf:
            return None
    return out


def _pow2_inv_arr(x: FloatArray) -> FloatArray:
    ok = np.isfinite(x) & (x > 0.0)
    _, e = np.frexp(np.where(ok, x, 1.0))
    return np.where(ok, np.ldexp(1.0, -e), 1.0)


def _solve_batch(f: list[Any], jac: list[list[Any]], nb: int) -> FloatArray:
    """``_solve_scalar`` on a batch: (nb, N) steps, NaN rows where a system is singular."""
    n = len(f)
    a = np.empty((nb, n, n))
    for i in range(n):
        for j in range(n):
            a[:, i, j] = jac[i][j]
    b = np.empty((nb, n))
    for i in range(n):
        b[:, i] = -np.asarray(f[i], dtype=np.float64)
    r = _pow2_inv_arr(np.max(np.abs(a), axis=2))
    a = a * r[:, :, None]
    b = b * r
    out = np.full((nb, n), np.nan)
    with np.errstate(all="ignore"):
        good = np.all(np.isfinite(a), axis=(1, 2)) & np.all(np.isfinite(b), axis=1)
        try:
            out[good] = np.linalg.solve(a[good], b[good][:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            # A singular system in the stack: solve them one by one (the same routine).
            for q in np.flatnonzero(good):
                try:
                    out[q] = np.linalg.solve(a[q : q + 1], b[q : q + 1, :, None])[0, :, 0]
                except np.linalg.LinAlgError:
                    out[q] = np.nan
    out[~np.all(np.isfinite(out), axis=1)] = np.nan
    return out


#: Repeats of a collapsing step (``_collapse``: one gain, below its floor, driven through zero,
#: with the same Newton step within COLLAPSE_SAME as the step before) after which the scalar
#: ``newton`` gives up, not converged: it stops at the (COLLAPSE_STEPS + 1)-th in a row. A
#: heuristic, measured: a run frozen so towards a point below the gain's floor converged in
#: none of the random requests sampled (the predicted set on 0.01-600 rad/s at Te = 5 ms: Bfp
#: 0.55 → 5e-13 N·s/m in 40 steps); above the floor a frozen run may still converge (a
#: reviewer's: Kfp 6e8 → 0.88 N/m in 36 steps), and is left to run, and so is a run given
#: ``seen`` (its record is what the STALL_TOL retry accepts: reviewers' requests changed
#: answer when it was cut).
COLLAPSE_STEPS = 4
#: The Newton step of the collapsing gain counts as unchanged within this relative change.
COLLAPSE_SAME = 1e-3


def _damped(step: list[float], z: list[float], m: int, damp: float) -> tuple[list[float], int]:
    """The step shortened so that no gain (nor tangency point) moves by more than ``damp`` of
    itself, and the index of the unknown that limits it (-1: the step is taken whole)."""
    worst, wi = 0.0, -1
    for i in (0, 1, 2) if len(z) == 3 + m else (0, 1, 2, *range(3 + m, len(z))):
        r = abs(step[i]) / abs(z[i])
        if r > worst and r < math.inf:  # NaN and ∞ skipped (math.isfinite)
            worst, wi = r, i
    if worst > damp:
        alpha = damp / worst
        return [s * alpha for s in step], wi
    return step, -1


def _collapse(raw: list[float], z: list[float], wi: int, floors: tuple[float, ...]) -> bool:
    """Whether a damped step, limited by unknown ``wi``, collapses a gain: ``wi`` is a gain,
    already below its floor, and Newton's step would take it through zero (s_i < -z_i).
    Several in a row with an unchanged s_i mean the point has frozen there: the damping
    halves z_i and shrinks every other move by as much."""
    return 0 <= wi < 3 and raw[wi] < -z[wi] and z[wi] < floors[wi]


class Frozen:
    """A damped run's count of collapsing steps repeated in a row (``COLLAPSE_STEPS``)."""

    __slots__ = ("i", "s", "stuck")

    def __init__(self) -> None:
        self.stuck, self.i, self.s = 0, -1, 0.0

    def step(self, collapsing: bool, i: int = -1, s_i: float = 0.0) -> bool:
        """Whether the run has frozen, after a step that collapses unknown ``i`` (Newton's
        step for it ``s_i``) or not: a repeat has the same i and s_i within COLLAPSE_SAME."""
        if not collapsing:
            self.stuck, self.i = 0, -1
            return False
        same = i == self.i and abs(s_i - self.s) <= COLLAPSE_SAME * abs(self.s)
        self.stuck = self.stuck + 1 if same else 0
        self.i, self.s = i, s_i
        return self.stuck >= COLLAPSE_STEPS


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
def newton(
    z: list[Any],
    active: tuple[int, ...],
    c: Consts,
    d: CaseData,
    *,
    iterations: int = 30,
    tol: float = 1e-12,
    fixed: bool = False,
    damp: float = 0.0,
    count: bool = False,
    ls_mu: bool = False,
    seen: tuple[float, list[Any]] | None = None,
) -> Any:
    """Newton's method on the KKT system from z; returns (z, converged[, steps]).

    Parameters
    ----------
    z : list
        (Kfp, Bfp, g, μ_1..μ_m, v_1..v_t): floats, or arrays of a batch sharing ``active``.
    active : tuple of int
        Constraint kinds of the active set (tangencies carry their v at the end of z).
    c, d : Consts, CaseData
    iterations : int
        Newton steps at most.
    tol : float
        Converged when no unknown moves by more than ``tol`` relative: Newton converges
        quadratically, so the point after that step is accurate to the rounding (~1e-16).
    fixed : bool
        Take exactly ``iterations`` steps (the canonical step), no convergence test.
    damp : float
        If > 0, shorten a step so that no gain (and no tangency point) changes by more than
        this fraction of itself: Newton far from the solution stays where the gains are > 0.
        A run damped this way that has frozen while a gain below its floor collapses to zero
        stops there, not converged (``COLLAPSE_STEPS``; ``steps`` counts the systems solved),
        unless it is given ``seen``.
    count : bool
        Also return the number of steps taken.
    ls_mu : bool
        Replace the multipliers of z by least-squares estimates at its gains first (one case).
    seen : (float, list), optional
        (loose, out), one case: the first point whose step is within ``loose`` relative is
        appended to ``out`` as (z, steps), what the same call with ``tol=loose`` returns
        when converged, so that a search retried at that tolerance need not run again.

    Returns
    -------
    z, converged[, steps] : list, bool or numpy.ndarray of bool[, int]
    """
    if isinstance(z[0], np.ndarray):
        return _newton_batch(z, active, c, d, iterations, tol, fixed, damp, count, ls_mu)
    m = len(active)
    zz = [float(x) for x in z]
    ok = False
    steps = 0
    # a collapse is watched in damped runs not replayed by a retry (``seen``)
    frozen = Frozen() if damp > 0.0 and not fixed and seen is None else None
    floors = (d.k_lo, d.b_lo, d.g_lo) if frozen is not None else ()
    for it in range(iterations):
        steps += 1
        if ls_mu and it == 0:
            pieces = _pieces(zz, active, c, d)
            zz[3 : 3 + m] = _ls_multipliers(zz, pieces)
            f, jac = _system(zz, active, pieces)
        else:
            f, jac = _system_scalar(zz, active, c, d)
        step = _solve_scalar(f, jac)
        if step is None:
            ok = False
            break
        if damp > 0.0:
            raw = step
            step, wi = _damped(step, zz, m, damp)
            if frozen is not None and frozen.step(
                _collapse(raw, zz, wi, floors), wi, raw[wi] if wi >= 0 else 0.0
            ):
                break  # frozen below the floor (``COLLAPSE_STEPS``): not converged
        new = [a + b for a, b in zip(zz, step, strict=True)]
        zz = new
        if fixed:
            ok = True
            continue
        if seen is not None and not seen[1]:
            loose = seen[0]
            if all(abs(s) <= loose * max(abs(x), 1e-300) for s, x in zip(step, new, strict=True)):
                seen[1].append((list(new), steps))
        for s, x in zip(step, new, strict=True):
            if not abs(s) <= tol * max(abs(x), 1e-300):
                break
        else:  # every unknown within tol
            ok = True
            break
    ok = ok and all(map(math.isfinite, zz))
    return (zz, ok, steps) if count else (zz, ok)


def _newton_batch(
    z: list[Any],
    active: tuple[int, ...],
    c: Consts,
    d: CaseData,
    iterations: int,
    tol: float,
    fixed: bool,
    damp: float,
    count: bool,
    ls_mu: bool = False,
) -> Any:
    """``newton`` on a batch: each case takes the scalar path's steps, then is frozen
    (undamped: the scalar path's stop of a collapsing damped run is not mirrored here, so a
    damped batch is refused)."""
    if damp > 0.0:
        # a caller's mistake, not the request's: no ValueError (that reads as bad input)
        raise NotImplementedError("the batched Newton takes no damping (the scalar one does)")
    nb = int(np.asarray(z[0]).size)
    zz = np.stack([np.asarray(x, dtype=np.float64).reshape(nb) for x in z], -1)
    done = np.zeros(nb, dtype=bool)
    ok = np.zeros(nb, dtype=bool)
    steps = 0
    for it in range(iterations):
        steps += 1
        live = np.flatnonzero(~done)
        sub = zz[live]
        dsub = _take(d, live, nb)
        cols = [sub[:, i] for i in range(sub.shape[1])]
        pieces = _pieces(cols, active, c, dsub)
        if ls_mu and it == 0:
            for j, mu in enumerate(_ls_multipliers_batch(cols, pieces)):
                cols[3 + j] = mu
                sub[:, 3 + j] = mu
        f, jac = _system(cols, active, pieces)
        step = _solve_batch(f, jac, live.size)
        bad = ~np.all(np.isfinite(step), axis=1)
        new = sub + step
        if fixed:
            zz[live] = np.where(bad[:, None], sub, new)
            ok[live] = ~bad
            continue
        with np.errstate(all="ignore"):
            small = np.all(np.abs(step) <= tol * np.maximum(np.abs(new), 1e-300), axis=1)
        zz[live] = np.where(bad[:, None], sub, new)
        ok[live] = ~bad & small
        done[live] = bad | small
        if np.all(done):
            break
    ok = ok & np.all(np.isfinite(zz), axis=1)
    out = [zz[:, i].copy() for i in range(zz.shape[1])]
    return (out, ok, steps) if count else (out, ok)


def _take(d: CaseData, idx: NDArray[np.intp], nb: int) -> CaseData:
    """The cases ``idx`` of a batch's data (scalars stay scalars)."""

    def pick(v: Any) -> Any:
        return v[idx] if isinstance(v, np.ndarray) and v.shape == (nb,) else v

    return CaseData(*(pick(getattr(d, f)) for f in CaseData.__dataclass_fields__))


def round_bits(x: Any, bits: int = ROUND_BITS) -> Any:
    """``x`` rounded to ``bits`` significant bits (exact operations: frexp, rint, ldexp).

    Floats take math's frexp/round/ldexp, arrays numpy's: both round half to even, exactly.
    """
    scale = float(2**bits)
    if isinstance(x, np.ndarray):
        m, e = np.frexp(x)
        return np.ldexp(np.rint(m * scale) / scale, e)
    mf, ef = math.frexp(x)
    return math.ldexp(round(mf * scale) / scale, ef)


def flat(active: tuple[int, ...]) -> bool:
    """Whether an active set leaves J flat in Kfp: Bfp at Bfp_max and a condition at the top
    (bands close to Nyquist), so that Newton fixes Kfp only to its evaluation's rounding."""
    return BFP_MAX in active and any(k in TOP for k in active)


def rounding(active: tuple[int, ...]) -> tuple[int, int]:
    """(bits, Newton steps) of the canonical end on an active set."""
    return (FLAT_BITS, FLAT_STEPS) if flat(active) else (ROUND_BITS, 1)


def canonical(
    z: list[Any], active: tuple[int, ...], c: Consts, d: CaseData
) -> tuple[list[Any], Any]:
    """The canonical end of a solve: round every unknown to 36 bits, then one Newton step.

    From within 2⁻³⁶ ≈ 1.5e-11 of the solution one step lands within ~1e-16 of it, and the
    step is a function of the rounded point only. On a ``flat`` active set, 16 bits and two
    steps (far above where its Newton points scatter).
    """
    bits, steps = rounding(active)
    if isinstance(z[0], np.ndarray):
        zc = [round_bits(x, bits) for x in z]
    else:  # ``round_bits`` of each float, without its per-call type test and scale
        scale = float(2**bits)
        zc = []
        for x in z:
            mf, ef = math.frexp(x)
            zc.append(math.ldexp(round(mf * scale) / scale, ef))
    z1, ok = newton(zc, active, c, d, iterations=steps, fixed=True)
    return z1, ok
