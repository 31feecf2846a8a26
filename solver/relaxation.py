"""The convex relaxation of the FP problem (no Llewellyn conditions), solved exactly.

In (Kfp, Bfp, η = 1/g) with g = Gn·Ad/Af the problem is convex: minimize
cs/Kfp + wn·η + wb·Bfp subject to Kfp·Te/2 + Bfp ≤ margin·η (Gn ≤ margin·Gn_lim), Bfp ≥
Kfp·Te/2 − Bv, the bounds k_lo ≤ Kfp ≤ kfp_max, b_lo ≤ Bfp ≤ bfp_max and g_lo ≤ g ≤ g_hi. Its
optimum is a lower bound on the full problem's objective and, when its minimizer meets
Llewellyn's conditions, the full problem's solution.

It is solved in closed form. The objective grows with η and with Bfp, so at the optimum
η = max((h + Bfp)/margin, 1/g_hi) and Bfp = max(b_lo, h − Bv) (h = Kfp·Te/2), which leaves
φ(Kfp) = cs/Kfp + wn·η(Kfp) + wb·Bfp(Kfp): convex and, between the breakpoints where a max
switches, cs/Kfp + α·Kfp + const, minimized at √(cs/α) clamped to the piece. The feasible
Kfp are k_lo ≤ Kfp ≤ min(kfp_max, 2(bfp_max + Bv)/Te, the η ≤ 1/g_lo limit).

``relax`` takes one case; a sweep calls it per case (a few dozen float operations), so a
sweep's relaxed bound has the bits of the single tuning's. ``relax_cvxpy`` states the same
problem in cvxpy (public API only, solved by Clarabel): the independent cross-check of the
closed form in the tests. (A conic solve per case would make the relaxation a sizeable part
of a sweep, and keeping it fast meant cvxpy's private compiled state: the closed form needs
neither.)
"""

from __future__ import annotations

import inspect
import itertools
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["RelaxationResult", "relax", "relax_batch", "relax_cvxpy"]

FloatArray = NDArray[np.float64]


@dataclass
class RelaxationResult:
    """The relaxation's optimum of one case.

    Attributes
    ----------
    status : str
        "optimal" or "infeasible".
    value : float
        The optimal objective (dimensionless); inf where infeasible.
    kfp, bfp, g : float
        The minimizer (N/m, N·s/m, m/(N·s)); NaN where infeasible.
    bfp_at : str
        Which bound fixes Bfp: "floor" (b_lo), "bfp_min" (h − Bv), or "both" (at the Kfp
        where they meet).
    g_at : str
        Which bound fixes g: "gn_limit", "g_hi" or "both".
    kfp_at : str
        "free", "k_lo" or "k_hi".
    """

    status: Any
    value: Any
    kfp: Any
    bfp: Any
    g: Any
    bfp_at: Any
    g_at: Any
    kfp_at: Any


def _phi(
    k: float,
    cs: float,
    wn: float,
    wb: float,
    m: float,
    h2: float,
    bv: float,
    b_lo: float,
    ih: float,
) -> tuple[float, float, float]:
    """(φ(k), Bfp(k), η(k)) at the optimum over Bfp and η for a given Kfp."""
    h = h2 * k
    b = max(b_lo, h - bv)
    eta = max((h + b) / m, ih)
    return cs / k + wn * eta + wb * b, b, eta


def relax(
    cs: float,
    wn: float,
    wb: float,
    margin: float,
    te: float,
    bv: float,
    kfp_max: float,
    bfp_max: float,
    k_lo: float,
    b_lo: float,
    g_lo: float,
    g_hi: float,
) -> RelaxationResult:
    """The relaxation's exact optimum for one case.

    Parameters
    ----------
    cs : float
        w_contact·s, s = Af·keq/Ad (N/m).
    wn, wb : float
        w_free_motion/Bv and w_damping/Bv (m/(N·s)... per unit of the terms).
    margin : float
        Gn ≤ margin·Gn_lim.
    te, bv : float
        Sampling period (s) and master viscosity (N·s/m).
    kfp_max, bfp_max : float
        Table 2's bounds (N/m, N·s/m).
    k_lo, b_lo, g_lo, g_hi : float
        Lower bounds of Kfp (N/m), Bfp (N·s/m), g and upper bound of g (m/(N·s)).

    Returns
    -------
    RelaxationResult
    """
    h2 = 0.5 * te
    ih = 1.0 / g_hi
    k1 = (b_lo + bv) / h2  # Bfp = b_lo below, h − Bv above
    k_hi = min(kfp_max, (bfp_max + bv) / h2)
    if g_lo > 0.0:
        # (h + Bfp)/margin ≤ 1/g_lo: below k1 h + b_lo, above it 2h − Bv.
        lim = margin / g_lo
        k_eta = (lim - b_lo) / h2 if (lim - b_lo) / h2 <= k1 else (lim + bv) / (2.0 * h2)
        k_hi = min(k_hi, k_eta)
    if not (k_lo <= k_hi) or b_lo > bfp_max:
        nan = math.nan
        return RelaxationResult("infeasible", math.inf, nan, nan, nan, "", "", "")
    # Breakpoints: Bfp switches at k1; η = 1/g_hi below (h + Bfp)/margin = 1/g_hi.
    k2a = (margin * ih - b_lo) / h2
    k2b = (margin * ih + bv) / (2.0 * h2)
    k2 = k2a if k2a <= k1 else k2b
    pts = [k_lo]
    for x in sorted((k1, k2)):
        if k_lo < x < k_hi:
            pts.append(x)
    pts.append(k_hi)
    best = (math.inf, k_lo)
    for a, b in itertools.pairwise(pts):
        mid = 0.5 * (a + b)
        h = h2 * mid
        capped = (h + max(b_lo, h - bv)) / margin < ih
        alpha = 0.0 if capped else wn * h2 / margin
        if mid > k1:
            alpha += wb * h2 + (0.0 if capped else wn * h2 / margin)
        if alpha > 0.0 and cs > 0.0:
            cand = min(max(math.sqrt(cs / alpha), a), b)
        else:
            cand = b if cs > 0.0 else a
        for x in (a, cand, b):
            f = _phi(x, cs, wn, wb, margin, h2, bv, b_lo, ih)[0]
            if f < best[0]:
                best = (f, x)
    f, k = best
    _, b, eta = _phi(k, cs, wn, wb, margin, h2, bv, b_lo, ih)
    h = h2 * k
    # At a breakpoint both bounds of it are active (the optimum sits on the kink).
    bfp_at = "both" if k == k1 else ("floor" if b_lo >= h - bv else "bfp_min")
    g_at = "both" if k == k2 else ("g_hi" if ih > (h + b) / margin else "gn_limit")
    return RelaxationResult(
        "optimal",
        f,
        k,
        b,
        1.0 / eta,
        bfp_at,
        g_at,
        "k_lo" if k == k_lo else ("k_hi" if k == k_hi else "free"),
    )


def relax_batch(
    cs: FloatArray | float,
    wn: FloatArray | float,
    wb: FloatArray | float,
    margin: float,
    te: float,
    bv: float,
    kfp_max: float,
    bfp_max: float,
    k_lo: FloatArray | float,
    b_lo: float,
    g_lo: FloatArray | float,
    g_hi: float,
) -> RelaxationResult:
    """``relax`` of many cases at once, element by element the same operations (same bits).

    ``cs``, ``wn``, ``wb``, ``k_lo`` and ``g_lo`` are arrays of the cases (or scalars they
    share), the rest is shared. The result's fields are arrays; ``status``, ``bfp_at``,
    ``g_at`` and ``kfp_at`` are lists of str. (A twin of ``relax`` rather than one body for
    floats and arrays: numpy on single floats would cost a single tune several times the
    relaxation's few dozen float operations.)
    """
    n = max(np.size(x) for x in (cs, wn, wb, k_lo, g_lo))
    cs, wn, wb, k_lo, g_lo = (
        np.broadcast_to(np.asarray(x, dtype=np.float64), (n,)) for x in (cs, wn, wb, k_lo, g_lo)
    )
    h2 = 0.5 * te
    ih = 1.0 / g_hi
    k1 = (b_lo + bv) / h2
    k_hi = np.full(n, min(kfp_max, (bfp_max + bv) / h2))
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = margin / g_lo
        t = (lim - b_lo) / h2
        k_eta = np.where(t <= k1, t, (lim + bv) / (2.0 * h2))
    k_hi = np.where(g_lo > 0.0, np.minimum(k_hi, k_eta), k_hi)
    feasible = (k_lo <= k_hi) & (b_lo <= bfp_max)
    k2a = (margin * ih - b_lo) / h2
    k2b = (margin * ih + bv) / (2.0 * h2)
    k2 = k2a if k2a <= k1 else k2b
    x1, x2 = sorted((k1, k2))
    v1 = (k_lo < x1) & (x1 < k_hi)
    v2 = (k_lo < x2) & (x2 < k_hi)
    # The breakpoints kept, in order: k_lo, [x1], [x2], k_hi (3 pieces at most).
    q1 = np.where(v1, x1, np.where(v2, x2, k_hi))
    q2 = np.where(v1 & v2, x2, k_hi)
    pieces = ((k_lo, q1, np.ones(n, dtype=bool)), (q1, q2, v1 | v2), (q2, k_hi, v1 & v2))

    def phi(k: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        h = h2 * k
        b = np.maximum(b_lo, h - bv)
        eta = np.maximum((h + b) / margin, ih)
        return cs / k + wn * eta + wb * b, b, eta

    best_f = np.full(n, math.inf)
    best_k = k_lo.copy()
    with np.errstate(all="ignore"):
        for a, b, live in pieces:
            mid = 0.5 * (a + b)
            h = h2 * mid
            capped = (h + np.maximum(b_lo, h - bv)) / margin < ih
            free = np.where(capped, 0.0, wn * h2 / margin)
            alpha = np.where(mid > k1, free + (wb * h2 + free), free)
            cand = np.where(
                (alpha > 0.0) & (cs > 0.0),
                np.minimum(np.maximum(np.sqrt(cs / alpha), a), b),
                np.where(cs > 0.0, b, a),
            )
            for x in (a, cand, b):
                f = phi(x)[0]
                better = live & (f < best_f)
                best_f = np.where(better, f, best_f)
                best_k = np.where(better, x, best_k)
        _, bb, eta = phi(best_k)
        h = h2 * best_k
        kk = best_k
        bfp_at = np.where(kk == k1, "both", np.where(b_lo >= h - bv, "floor", "bfp_min"))
        g_at = np.where(kk == k2, "both", np.where(ih > (h + bb) / margin, "g_hi", "gn_limit"))
        kfp_at = np.where(kk == k_lo, "k_lo", np.where(kk == k_hi, "k_hi", "free"))
        nan = np.full(n, math.nan)
        return RelaxationResult(
            np.where(feasible, "optimal", "infeasible").tolist(),
            np.where(feasible, best_f, math.inf),
            np.where(feasible, kk, nan),
            np.where(feasible, bb, nan),
            np.where(feasible, 1.0 / eta, nan),
            np.where(feasible, bfp_at, "").tolist(),
            np.where(feasible, g_at, "").tolist(),
            np.where(feasible, kfp_at, "").tolist(),
        )


def relax_cvxpy(*args: float, **kwargs: float) -> tuple[str, float, float, float, float]:
    """The same relaxation modelled in cvxpy and solved by Clarabel (the tests' cross-check).

    It takes ``relax``'s arguments, bound by ``relax``'s own signature (one problem, stated
    once). Variables are scaled to O(1) (Kfp by its natural scale √(cs·margin/(wn·Te/2))) so
    that Clarabel meets its tolerances whatever s. Returns (status, value, Kfp, Bfp, g).
    """
    bound = inspect.signature(relax).bind(*args, **kwargs)
    cs, wn, wb, margin, te, bv, kfp_max, bfp_max, k_lo, b_lo, g_lo, g_hi = bound.args
    import cvxpy as cp

    h2 = 0.5 * te
    kr = math.sqrt(cs * margin / (wn * h2)) if cs > 0 and wn > 0 else kfp_max
    kr = min(max(kr, k_lo, 1e-9), kfp_max)
    br = h2 * kr + bv  # the size of Bfp near Kfp = kr
    er = (h2 * kr + br) / margin  # and of η
    k = cp.Variable(pos=True)
    b = cp.Variable()
    eta = cp.Variable()
    cpa: Any = cp
    obj = cs / kr * cpa.inv_pos(k) + wn * er * eta + wb * br * b
    cons = [
        h2 * kr * k + br * b <= margin * er * eta,
        br * b >= h2 * kr * k - bv,
        br * b >= b_lo,
        br * b <= bfp_max,
        k >= k_lo / kr,
        k <= kfp_max / kr,
        eta >= 1.0 / (g_hi * er),
    ]
    if g_lo > 0.0:
        cons.append(eta <= 1.0 / (g_lo * er))
    prob: Any = cp.Problem(cp.Minimize(obj), cons)  # cvxpy is untyped
    try:
        with warnings.catch_warnings():  # "inaccurate" is reported in the status
            warnings.simplefilter("ignore")
            prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        return "solver_error", math.inf, math.nan, math.nan, math.nan
    if prob.status != "optimal":
        return str(prob.status), math.inf, math.nan, math.nan, math.nan
    vals: list[Any] = [k.value, b.value, eta.value]
    kv, bv_, ev = float(vals[0]) * kr, float(vals[1]) * br, float(vals[2]) * er
    return "optimal", cs / kv + wn * ev + wb * bv_, kv, bv_, 1.0 / ev
