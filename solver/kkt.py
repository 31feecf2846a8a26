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
numpy arrays (the same operations in the same order: the same bits), and the linear systems
go through one ``numpy.linalg.solve`` call of a (batch, N, N) stack either way.

``canonical`` makes the answer a function of the problem alone: from a converged z it rounds
every unknown to 36 significant bits and takes two more Newton steps, so two starting points
that converged to the same solution (to ~1e-15) end on the same bits, unless the rounding falls
between them (a chance of ~1e-5 per unknown, and then they differ by an ulp).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._llewellyn_jets import JETS

__all__ = [
    "ALGEBRAIC",
    "BOTTOM",
    "KIND_NAMES",
    "TANGENT",
    "TOP",
    "Consts",
    "canonical",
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
#: Bits kept by the canonical rounding (then two Newton steps restore full precision).
ROUND_BITS = 36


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


def constraint_value(kind: int, k: Any, b: Any, g: Any, v: Any, c: Consts, d: CaseData) -> Any:
    """c(x, v) alone (see ``constraint``)."""
    return constraint(kind, k, b, g, v, c, d)[0]


def _system(
    z: list[Any], active: tuple[int, ...], c: Consts, d: CaseData
) -> tuple[list[Any], list[list[Any]]]:
    """Residual F and Jacobian of the KKT system at z = (k, b, g, μ..., v...) (nested lists)."""
    k, b, g = z[0], z[1], z[2]
    m = len(active)
    tangents = [j for j, kind in enumerate(active) if kind in TANGENT]
    n = 3 + m + len(tangents)
    zero = _zero_like(k)
    inv = 1.0 / d.j0
    # ∇J and ∇²J of J/j0
    gk = -(d.cs / (k * k)) * inv
    gb = d.wb * inv + zero
    gg = -(d.wn / (g * g)) * inv
    hkk = 2.0 * d.cs / (k * k * k) * inv
    hgg = 2.0 * d.wn / (g * g * g) * inv
    stat = [gk, gb, gg]
    hl = [[hkk, zero, zero], [zero, zero, zero], [zero, zero, hgg]]
    jac = [[zero] * n for _ in range(n)]
    rows_c: list[Any] = []
    rows_t: list[Any] = []
    pos = {j: 3 + m + i for i, j in enumerate(tangents)}
    for j, kind in enumerate(active):
        mu = z[3 + j]
        v = z[pos[j]] if j in pos else zero
        val, grad, hess, du, dxu, duu = constraint(kind, k, b, g, v, c, d)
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


def _pow2_inverse(x: FloatArray) -> FloatArray:
    """2^−e with x = m·2^e (m in [0.5, 1)); 1 where x is 0 or not finite."""
    _, e = np.frexp(np.where(np.isfinite(x) & (x > 0.0), x, 1.0))
    return np.asarray(np.ldexp(1.0, -e), dtype=np.float64)


def _solve(f: list[Any], jac: list[list[Any]], batch: bool) -> FloatArray:
    """Newton step −J⁻¹F, equilibrated, as (batch, N) (one gufunc call either way)."""
    n = len(f)
    if batch:
        a = np.stack([np.stack([np.asarray(x, dtype=np.float64) for x in row], -1) for row in jac], -2)
        rhs = np.stack([np.asarray(x, dtype=np.float64) for x in f], -1)
    else:
        a = np.array([jac], dtype=np.float64)
        rhs = np.array([f], dtype=np.float64)
    # Row and column equilibration by powers of two (frexp: exact, and no rounding added).
    rs = _pow2_inverse(np.max(np.abs(a), axis=2))
    a = a * rs[:, :, None]
    cs = _pow2_inverse(np.max(np.abs(a), axis=1))
    a = a * cs[:, None, :]
    rhs = -(rhs * rs)
    with np.errstate(all="ignore"):
        try:
            step = np.linalg.solve(a, rhs[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            step = np.full((a.shape[0], n), np.nan)
    return np.asarray(step * cs, dtype=np.float64)


def newton(
    z: list[Any],
    active: tuple[int, ...],
    c: Consts,
    d: CaseData,
    *,
    iterations: int = 30,
    tol: float = 4e-16,
    fixed: bool = False,
) -> tuple[list[Any], Any]:
    """Newton's method on the KKT system from z; returns (z, converged).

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
        Converged when no unknown moves by more than ``tol`` relative (or absolute at 0).
    fixed : bool
        Take exactly ``iterations`` steps (the canonical step), no convergence test.

    Returns
    -------
    z, converged : list, bool or numpy.ndarray of bool
    """
    batch = isinstance(z[0], np.ndarray)
    nb = z[0].size if batch else 1
    zz = np.stack([np.asarray(x, dtype=np.float64).reshape(nb) for x in z], -1)
    done = np.zeros(nb, dtype=bool)
    ok = np.zeros(nb, dtype=bool)
    for _ in range(iterations):
        cols = [zz[:, i] for i in range(zz.shape[1])] if batch else [float(x) for x in zz[0]]
        f, jac = _system(cols, active, c, d)
        step = _solve(f, jac, batch)
        bad = ~np.all(np.isfinite(step), axis=1)
        new = zz + step
        if fixed:
            zz = np.where(bad[:, None], zz, new)
            ok = ~bad
            continue
        small = np.all(np.abs(step) <= tol * np.maximum(np.abs(new), 1e-300), axis=1)
        upd = ~done & ~bad
        zz = np.where(upd[:, None], new, zz)
        ok = ok | (upd & small)
        done = done | bad | small
        if np.all(done):
            break
    if fixed:
        ok = ok & np.all(np.isfinite(zz), axis=1)
    out: list[Any] = [zz[:, i].copy() for i in range(zz.shape[1])] if batch else list(zz[0])
    if not batch:
        out = [float(x) for x in out]
        return out, bool(ok[0])
    return out, ok


def round_bits(x: Any, bits: int = ROUND_BITS) -> Any:
    """``x`` rounded to ``bits`` significant bits (exact operations: frexp, rint, ldexp)."""
    m, e = np.frexp(np.asarray(x, dtype=np.float64))
    scale = float(2**bits)
    r = np.ldexp(np.rint(m * scale) / scale, e)
    return float(r) if np.ndim(r) == 0 else r


def canonical(
    z: list[Any], active: tuple[int, ...], c: Consts, d: CaseData
) -> tuple[list[Any], Any]:
    """The canonical end of a solve: round every unknown to 36 bits, then two Newton steps."""
    zc = [round_bits(x) for x in z]
    return newton(zc, active, c, d, iterations=2, fixed=True)
