"""The Llewellyn-constrained FP problem in CasADi: the fallback of the engine's Newton path.

Variables are logarithms, y = (ln Kfp, ln Bfp, ln g) with g = Gn·Ad/Af (the gains span decades).
Llewellyn's conditions enter as their polynomial margins (``models.llewellyn_poly``) at K slot
values of u = tan²(ωTe/2), parameters chosen by the caller (the band's ends and the points
where the exact check finds a violation: cutting planes), each scaled as p/p_abs − ε ≥ 0, a
number in [−1, 1]. The coefficients are the certificate's own formulas
(``llewellyn_coefficients`` on CasADi expressions). Built once per thread and slot count,
parametric in everything else.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import casadi as ca

from ..models import llewellyn_coefficients

__all__ = ["N_ALGEBRAIC", "N_FIXED", "SLOT_SIZES", "NLPSolvers", "slot_size", "solvers"]

#: Slot counts an NLP is built for; a request uses the smallest that holds its slots.
SLOT_SIZES = (4, 8, 16)
#: Parameters before the slots: cs, wn, wb, J0, margin, Te, Bv, a0, 1/Bv, ε.
N_FIXED = 10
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
    "max_iter": 80,
    "max_iter_ls": 8,
    "tol_pr": 1e-10,
    "tol_du": 1e-7,
    # BFGS: λ·∇²ψ makes the exact Lagrangian Hessian indefinite far from the solution.
    "hessian_approximation": "limited-memory",
    "error_on_fail": False,
}

IPOPT_OPTIONS: dict[str, Any] = {
    "show_eval_warnings": False,
    "print_time": False,
    "error_on_fail": False,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.max_iter": 300,
    "ipopt.mu_strategy": "adaptive",
    # A safety net only, far above what max_iter takes: at 2 s a loaded machine stopped IPOPT
    # by the clock (234 iterations, "Maximum_WallTime_Exceeded") where a quiet one ran to
    # max_iter (326): the answer's solver section depended on the machine's speed.
    "ipopt.max_wall_time": 60.0,
    "ipopt.tol": 1e-10,
    "ipopt.constr_viol_tol": 1e-12,
}


def _horner(c: list[Any], u: Any) -> Any:
    acc = c[-1]
    for ck in c[-2::-1]:
        acc = acc * u + ck
    return acc


def _problem(k: int) -> dict[str, Any]:
    y = ca.SX.sym("y", 3)
    p = ca.SX.sym("p", N_FIXED + k)
    cs, wn, wb, j0, margin, te, bv, a0, r, eps = (p[i] for i in range(N_FIXED))
    us = p[N_FIXED : N_FIXED + k]
    kfp, bfp, g = ca.exp(y[0]), ca.exp(y[1]), ca.exp(y[2])
    h = 0.5 * kfp * te
    co = llewellyn_coefficients(a0, r, bfp, h, g)
    cons = []
    for name in ("q1", "q2", "r3"):
        for j in range(k):
            u = us[j]
            cons.append(_horner(co[name], u) / _horner(co[name + "_abs"], u) - eps)
    f = (cs * ca.exp(-y[0]) + wn * ca.exp(-y[2]) + wb * ca.exp(y[1])) / j0
    gl = y[2] + ca.log(h + bfp) - ca.log(margin)  # ≤ 0: Gn ≤ margin·Gn_lim (Eq. 36)
    bm = ca.log(h) - ca.log(bfp + bv)  # ≤ 0: Bfp ≥ Kfp·Te/2 − Bv (Eq. 42)
    return {"x": y, "p": p, "f": f, "g": ca.vertcat(gl, bm, *cons)}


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
