"""The Llewellyn-constrained FP problem in CasADi, built once per process and slot count.

Variables are logarithms, y = (ln Kfp, ln Bfp, ln g) with g = Gn·Ad/Af: the gains span five
decades over the stiffnesses a lab uses. Everything that changes between tunings is a
parameter, so one ``nlpsol`` serves every plant, stiffness and weighting.

Llewellyn's conditions are imposed at K "slot" frequencies, chosen by the caller from the band's
grid (a cutting-plane loop: the certificate adds the frequencies that fail). Real and imaginary
parts are written by hand, CasADi has no complex type. Each condition is scaled to O(1):
a/(|A||Q|) and b/(|B||Q|) are cosines, and (a·b − g·x²)/(|A||B||Q|²) vanishes as (ωTe)² at low
frequency, so it is divided by (ωTe)². In logs the objective and Gn ≤ margin·Gn_lim are convex;
Bfp ≥ Kfp·Te/2 − Bv and Llewellyn's conditions are not.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

__all__ = ["N_FIXED", "SLOT_SIZES", "NLPSolvers", "solvers"]

FloatArray = NDArray[np.float64]

#: Slot counts an NLP is built for; a request uses the smallest that holds its slots.
SLOT_SIZES = (6, 12, 24, 48)
#: Parameters before the per-slot data: s·w_c, w_n/Bv, w_b/Bv, J0, margin, Te, Bv.
N_FIXED = 7
#: Constraints before the Llewellyn slots: Gn ≤ margin·Gn_lim, Bfp ≥ Kfp·Te/2 − Bv.
N_ALGEBRAIC = 2

SQP_OPTIONS: dict[str, Any] = {
    # A NaN/Inf met along a line search is handled by the solver; CasADi would log each one.
    "show_eval_warnings": False,
    "qpsol": "qrqp",
    "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
    "print_time": False,
    "print_header": False,
    "print_iteration": False,
    "print_status": False,
    "max_iter": 60,
    "max_iter_ls": 8,
    "tol_pr": 1e-10,
    # The objective is scaled to O(1): a dual residual of 1e-6 moves it by ~1e-12.
    "tol_du": 1e-6,
    # BFGS, not the exact Hessian: λ·∇²C3 makes the Lagrangian indefinite, and clipping its
    # eigenvalues cost superlinear convergence (60 iterations at s ≈ 5000 against 9 here).
    "hessian_approximation": "limited-memory",
    "error_on_fail": False,
}

IPOPT_OPTIONS: dict[str, Any] = {
    "show_eval_warnings": False,
    "print_time": False,
    "error_on_fail": False,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.max_iter": 200,
    # Adaptive barrier updates: 8-10 iterations from the generic start (40 with monotone).
    "ipopt.mu_strategy": "adaptive",
    "ipopt.max_wall_time": 2.0,
    "ipopt.tol": 1e-10,
    "ipopt.constr_viol_tol": 1e-12,
}


def _problem(k: int) -> dict[str, Any]:
    y = ca.SX.sym("y", 3)
    p = ca.SX.sym("p", N_FIXED + 4 * k)
    cs, wn, wb, j0, margin, te, bv = (p[i] for i in range(N_FIXED))
    vr = p[N_FIXED : N_FIXED + k]
    vi = p[N_FIXED + k : N_FIXED + 2 * k]
    t = p[N_FIXED + 2 * k : N_FIXED + 3 * k]
    wt2 = p[N_FIXED + 3 * k : N_FIXED + 4 * k]
    kfp, bfp, g = ca.exp(y[0]), ca.exp(y[1]), ca.exp(y[2])
    h = 0.5 * kfp * te
    ci = h * t
    xr = bfp * vr - ci * vi
    xi = bfp * vi + ci * vr
    qr = 1 + g * bfp + xr
    qi = g * ci + xi
    gr = 1 + g * bfp
    gi = g * ci
    ar = vr * gr - vi * gi
    ai = vr * gi + vi * gr
    br = 1 + xr
    a = ar * qr + ai * qi
    b = br * qr + xi * qi
    x = xr * qr + xi * qi
    na = ca.sqrt(ar * ar + ai * ai)
    nb = ca.sqrt(br * br + xi * xi)
    nq2 = qr * qr + qi * qi
    nq = ca.sqrt(nq2)
    c1 = a / (na * nq)
    c2 = b / (nb * nq)
    u = vr * qr + vi * qi
    # a·b − g·x² without the cancelling g·x² terms (see grids.signs).
    c3 = (u * qr + x * (u + g * qr)) / (na * nb * nq2 * wt2)
    f = (cs * ca.exp(-y[0]) + wn * ca.exp(-y[2]) + wb * ca.exp(y[1])) / j0
    gl = y[2] + ca.log(h + bfp) - ca.log(margin)  # ≤ 0: Gn ≤ margin·Gn_lim (Eq. 36)
    bm = ca.log(h) - ca.log(bfp + bv)  # ≤ 0: Bfp ≥ Kfp·Te/2 − Bv (Eq. 42)
    return {"x": y, "p": p, "f": f, "g": ca.vertcat(gl, bm, c1, c2, c3)}


@dataclass
class NLPSolvers:
    """The SQP and IPOPT solvers of one slot count (IPOPT is built on first use)."""

    k: int
    sqp: Any
    _problem: dict[str, Any]
    _ipopt: Any = None

    @property
    def ipopt(self) -> Any:
        """IPOPT on the same NLP, the fallback when SQP does not converge."""
        if self._ipopt is None:
            self._ipopt = ca.nlpsol(f"fp_ipopt_{self.k}", "ipopt", self._problem, IPOPT_OPTIONS)
        return self._ipopt


_local = threading.local()


def solvers(k: int) -> NLPSolvers:
    """This thread's solvers for ``k`` slots (CasADi objects are not shared across threads)."""
    cache: dict[int, NLPSolvers] | None = getattr(_local, "cache", None)
    if cache is None:
        cache = {}
        _local.cache = cache
    s = cache.get(k)
    if s is None:
        prob = _problem(k)
        s = NLPSolvers(
            k=k, sqp=ca.nlpsol(f"fp_sqp_{k}", "sqpmethod", prob, SQP_OPTIONS), _problem=prob
        )
        cache[k] = s
    return s


def slot_size(n: int) -> int:
    """Smallest built slot count that holds ``n`` slots."""
    for k in SLOT_SIZES:
        if n <= k:
            return k
    return SLOT_SIZES[-1]
