"""Many cases of one context at once: the solution path in s, vectorized.

A sweep over kc with the scaling fixed is a one-parameter family of cases s = Af·keq/Ad of
one ``Context``. ``solve_batch`` solves it as one:

1. the relaxation of every case (closed form); where its minimizer meets Llewellyn's
   conditions (checked on the whole band, vectorized) it is polished on its active set by one
   batched Newton solve;
2. along the remaining cases, sorted by s, anchors (every ``ANCHOR_STEP``-th case, and the
   ends) are solved by the single-case engine (``fp.solve_case``); between two anchors with
   the same active set every case starts from the linear interpolation in ln s of their KKT
   points, and one batched Newton solve converges them all; anchors with different active
   sets are bisected (the middle case solved singly) until the intervals agree;
3. every converged point is checked as the single path checks it (multipliers' signs, every
   constraint on the whole band); a case that fails takes the single path, and so does one
   whose point lies within ``ROUND_GUARD`` of a boundary of the canonical rounding (there the
   single tune's point, converged from another start, could round to the other side);
4. all take the single path's last stage: the canonical Newton step, the move inside the
   algebraic bounds, the exact certificate, w_c and minima — the batched versions of the same
   operations, so a sweep item has the bits of the single tuning of its case. A case whose
   point fails the certificate is infeasible ("certification") as alone, and such anchors
   bound the path like feasible ones (a band beyond reach is swept as fast as one within).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Hashable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import models
from ..models.llewellyn_poly import (
    llewellyn_coefficients,
    polynomial_min_ratio_batch,
)
from . import fp, kkt
from .fp import CHECK_TOL, Context, FPSolution

__all__ = ["ANCHOR_SPAN", "ANCHOR_STEP", "solve_batch", "solve_family"]

FloatArray = NDArray[np.float64]

#: Cases between two anchors of the path at most (each anchor is a single-case solve)...
ANCHOR_STEP = 512
#: ... and their distance in the path's coordinate (ln s in a sweep) at most: Newton from
#: the interpolation between anchors further apart fails more often.
ANCHOR_SPAN = 1.0
#: The single path's first methods. Between two anchors solved by them the cases are too
#: (the same KKT point, hence the same bits after the canonical step); where an anchor needed
#: the SQP or IPOPT fallback the region is hard, and the path could reach certified gains that
#: the single tuning of a case does not find: there the interval is bisected down to single
#: solves, so that a sweep item is always its single tuning (tests/solver/test_determinism.py).
_PRIMARY = frozenset({"newton", "relaxation"})


def _case_arrays(ctxs: list[Context], s: FloatArray, j0: FloatArray) -> kkt.CaseData:
    """``fp.case_data`` of many cases (arrays where the cases differ)."""
    ctx = ctxs[0]
    bv = ctx.plant.bv
    wc: Any
    wn: Any
    wb: Any
    if all(x is ctx for x in ctxs):  # a sweep: one context, its weights and g_lo shared
        wc, wn, wb = ctx.solve_weights()
        g_lo: Any = ctx.g_lo()
    else:
        wc, wn, wb = np.array([c.solve_weights() for c in ctxs]).T
        g_lo = np.array([c.g_lo() for c in ctxs])
    return kkt.CaseData(
        cs=wc * s,
        wn=wn / bv,
        wb=wb / bv,
        j0=j0,
        k_lo=np.array([c.k_lo(x) for c, x in zip(ctxs, s.tolist(), strict=True)]),
        b_lo=fp.BFP_FLOOR,
        g_lo=g_lo,
        g_hi=fp.G_CEIL,
    )


def _psi_min(c: kkt.Consts, k: FloatArray, b: FloatArray, g: FloatArray) -> FloatArray:
    """The smallest ψ_i/p_i,abs on the band over the three conditions, per case."""
    co = llewellyn_coefficients(c.a0, c.r, b, 0.5 * c.te * k, g)
    worst = np.full(k.size, np.inf)
    for name in ("q1", "q2", "r3"):
        pa = np.stack(co[name + "_abs"], axis=1)
        psi = np.stack(co[name], axis=1) - c.eps * pa
        r, _ = polynomial_min_ratio_batch(psi, pa, c.u_lo, c.u_hi)
        worst = np.minimum(worst, r)
    return worst


def _algebraic_min(
    c: kkt.Consts, d: kkt.CaseData, k: FloatArray, b: FloatArray, g: FloatArray
) -> FloatArray:
    vals = fp.algebraic_margins(c, d, k, b, g)
    return np.asarray(np.min(np.stack(vals), axis=0), dtype=np.float64)


def _multipliers_ok(
    z: list[FloatArray], kinds: tuple[int, ...], c: kkt.Consts, d: kkt.CaseData
) -> NDArray[np.bool_]:
    k, b, g = z[0], z[1], z[2]
    gj = (d.cs / (k * k) / d.j0 * k, d.wb / d.j0 * b + 0.0 * k, d.wn / (g * g) / d.j0 * g)
    nj = np.sqrt(gj[0] ** 2 + gj[1] ** 2 + gj[2] ** 2)
    nj = np.where(nj > 0.0, nj, 1.0)
    tang = [j for j, kind in enumerate(kinds) if kind in kkt.TANGENT]
    pos = {j: 3 + len(kinds) + i for i, j in enumerate(tang)}
    ok = np.ones(k.size, dtype=bool)
    for j, kind in enumerate(kinds):
        v = z[pos[j]] if j in pos else 0.0 * k
        grad = kkt.constraint(kind, k, b, g, v, c, d)[1]
        ng = np.sqrt((grad[0] * k) ** 2 + (grad[1] * b) ** 2 + (grad[2] * g) ** 2)
        ok &= z[3 + j] * ng / nj >= -CHECK_TOL
    return ok


def _accept(
    z: list[FloatArray], kinds: tuple[int, ...], c: kkt.Consts, d: kkt.CaseData
) -> NDArray[np.bool_]:
    """The single path's acceptance of a Newton point, per case."""
    k, b, g = z[0], z[1], z[2]
    pos = np.all(np.stack([np.isfinite(x) for x in z]), axis=0) & (k > 0) & (b > 0) & (g > 0)
    with np.errstate(all="ignore"):
        kk, bb, gg = (np.where(pos, x, 1.0) for x in (k, b, g))
        ok = pos & _multipliers_ok([kk, bb, gg, *z[3:]], kinds, c, d)
        ok &= _algebraic_min(c, d, kk, bb, gg) >= -CHECK_TOL
        ok &= _psi_min(c, kk, bb, gg) >= -CHECK_TOL
    return np.asarray(ok, dtype=bool)


def _take(d: kkt.CaseData, idx: NDArray[np.intp]) -> kkt.CaseData:
    def pick(v: Any) -> Any:
        return v[idx] if isinstance(v, np.ndarray) else v

    return kkt.CaseData(*(pick(getattr(d, f)) for f in kkt.CaseData.__dataclass_fields__))


def _inside(x: FloatArray, lo: Any, hi: Any, pad_lo: Any, pad_hi: Any) -> FloatArray:
    """``fp._inside`` of each element."""
    a, b = lo + pad_lo, hi - pad_hi
    swap = a > b
    a, b = np.where(swap, lo, a), np.where(swap, hi, b)
    return np.asarray(np.minimum(np.maximum(x, a), b), dtype=np.float64)


def _project(
    c: kkt.Consts, d: kkt.CaseData, kfp: FloatArray, bfp: FloatArray, g: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``fp.project`` of each case (the same operations, element by element)."""
    ins = fp._INSIDE
    kfp = _inside(kfp, d.k_lo, c.kfp_max, ins * d.k_lo, ins * c.kfp_max)
    g_max = c.margin / (0.5 * c.te * kfp + bfp)
    live = np.ones(kfp.size, dtype=bool)
    for _ in range(4):
        h = kfp * c.te / 2.0
        b_min = h - c.bv
        lo = np.maximum(b_min, d.b_lo)
        nb = _inside(bfp, lo, c.bfp_max, ins * (np.abs(lo) + c.bv), ins * c.bfp_max)
        bfp = np.where(live, nb, bfp)
        gm = np.minimum(c.margin / (h + bfp), d.g_hi)
        g_max = np.where(live, gm, g_max)
        stop = (d.g_lo <= g_max) | (kfp <= d.k_lo)
        live &= ~stop
        if not live.any():
            break
        kfp = np.where(live, np.maximum(d.k_lo, kfp * (1.0 - 100.0 * ins)), kfp)
    g = _inside(g, d.g_lo, g_max, ins * d.g_lo, ins * g_max)
    return kfp, bfp, g


def _pole_free(c: kkt.Consts, kfp: FloatArray, bfp: FloatArray, g: FloatArray) -> Any:
    """``fp.pole_free`` of each case (the same operations, element by element)."""
    tol, e, k, ka, ahg, den_abs = fp.den_terms(c, kfp, bfp, g)
    v0, b0 = ahg + k * c.u_lo, tol * (ahg + ka * c.u_lo)
    v1, b1 = ahg + k * c.u_hi, tol * (ahg + ka * c.u_hi)
    same = ((v0 > b0) & (v1 > b1)) | ((v0 < -b0) & (v1 < -b1))
    cross = ~same & (ahg > 0.0) & (k < 0.0)
    with np.errstate(all="ignore"):
        low = np.where(
            same,
            np.minimum(v0 * v0, v1 * v1),
            np.minimum(0.25 * ahg * ahg, 0.5 * (-ahg / k) * e * e),
        )
    ok = (same | cross) & (low > 4.0 * tol * den_abs)
    for j in np.flatnonzero(~ok).tolist():  # where the float bound is too crude: as fp's
        ok[j] = fp.den_clear(c, float(kfp[j]), float(bfp[j]), float(g[j]))
    return ok


#: How close, in steps of the canonical rounding (``kkt.ROUND_BITS``), an unknown of a
#: path's converged point may come to a rounding boundary. The single path converges to the
#: same point from another start, within ~2e-4 of a step on the bands measured: nearer a
#: boundary the two may round apart (and end an ulp apart), so the case takes the single path.
ROUND_GUARD = 2.0**-10


def _clear_of_rounding(z: list[FloatArray], kinds: tuple[int, ...]) -> NDArray[np.bool_]:
    """Per case: every unknown more than ``ROUND_GUARD`` steps from a rounding boundary."""
    ok = np.ones(z[0].size, dtype=bool)
    scale = 2.0 ** kkt.rounding(kinds)[0]
    with np.errstate(invalid="ignore"):
        for x in z:
            t = np.abs(np.frexp(x)[0]) * scale
            ok &= np.abs(t - np.floor(t) - 0.5) > ROUND_GUARD
    return ok


def _finish(
    ctxs: list[Context],
    s: FloatArray,
    z: list[FloatArray],
    kinds: tuple[int, ...],
    d: kkt.CaseData,
    relaxed: FloatArray,
    engine: str,
) -> list[FPSolution | None]:
    """``fp.finish`` of cases sharing an active set: optimal, or infeasible where the
    certificate (or the bounds, or the pole test) fails at the canonical point, as in
    ``fp.certify``; None for a case the single path decides (near a rounding boundary)."""
    ctx = ctxs[0]
    c = ctx.consts()
    zc, ok = kkt.canonical(z, kinds, c, d)
    out: list[FPSolution | None] = [None] * s.size
    good = np.flatnonzero(ok & _clear_of_rounding(z, kinds))
    if not good.size:
        return out
    zc = [x[good] for x in zc]
    d, s, relaxed = _take(d, good), s[good], relaxed[good]
    ctxs = [ctxs[i] for i in good]
    kfp, bfp, g = _project(c, d, zc[0], zc[1], zc[2])
    p, band = ctx.plant, ctx.band
    h = kfp * c.te / 2.0
    fine = (
        (d.k_lo <= kfp)
        & (kfp <= c.kfp_max)
        & (np.maximum(h - c.bv, d.b_lo) <= bfp)
        & (bfp <= c.bfp_max)
        & (d.g_lo <= g)
        & (g <= np.minimum(c.margin / (h + bfp), d.g_hi))
    )
    # The single path rejects a case whose loop has a pole on the band.
    fine &= _pole_free(c, kfp, bfp, g)
    cert = models.llewellyn_certificates(
        kfp, bfp, g, p, w_min=band.w_min, w_max=band.w_max, w_limit=None
    )
    fine &= np.asarray(cert.certified, dtype=bool)
    for j in np.flatnonzero(~fine).tolist():
        out[int(good[j])] = FPSolution(
            status="infeasible",
            relaxed_bound=float(relaxed[j]),
            reason="certification",
            kinds=kinds,
            z=tuple(float(x[j]) for x in zc),
            rounds=1,
            nlp=engine,
            return_status="batch",
            method=cert.method(j),
        )
    if not fine.any():
        return out
    mins = models.llewellyn_minima_batch(kfp, bfp, g, p, w_min=band.w_min, w_max=band.w_max)
    bv = p.bv
    wt = np.array([(x.weights.contact, x.weights.free_motion, x.weights.damping) for x in ctxs])
    obj = wt[:, 0] * s / kfp + wt[:, 1] / (g * bv) + wt[:, 2] * bfp / bv
    sel = np.flatnonzero(fine)
    cols = [x[sel].tolist() for x in (kfp, bfp, g, obj, relaxed, cert.w_c)]
    rows = (
        sel.tolist(),
        good[sel].tolist(),
        *cols,
        [tuple(m) for m in mins[:, sel].T.tolist()],
        [tuple(z) for z in np.stack(zc, axis=1)[sel].tolist()],
    )
    active: dict[int, list[str]] = {}  # by context (a sweep's cases share one)
    for j, at, k, b, gj, o, rb, wc, mj, zj in zip(*rows, strict=True):
        x = ctxs[j]
        names = active.get(id(x))
        if names is None:
            names = active[id(x)] = fp.contract_active(x, kinds)
        # Not factored: the batched twin of fp.finish's optimal FPSolution (the same fields,
        # each from its column); a helper would take the 16 fields as 16 arguments again.
        out[at] = FPSolution(
            status="optimal",
            kfp=k,
            bfp=b,
            g=gj,
            objective=o,
            relaxed_bound=min(rb, o) if math.isfinite(rb) else math.nan,
            certified=True,
            w_c=None if math.isnan(wc) else wc,
            minima=mj,
            method=cert.method(j),
            active=names,  # read only (results copy it), as a memo hit shares it
            kinds=kinds,
            z=zj,
            iterations=0,
            rounds=1,
            nlp=engine,
            return_status="batch",
        )
    return out


def solve_batch(ctx: Context, s_values: Any) -> list[FPSolution]:
    """Solve every case s of ``s_values`` (N/m) of one context; equal to ``fp.solve_case``.

    Parameters
    ----------
    ctx : Context
    s_values : sequence of float
        Af·keq/Ad of each case (N/m).

    Returns
    -------
    list of FPSolution
        In the order of ``s_values``. Each is remembered in this thread's memo (for single
        tunes), and the batch as a whole.
    """
    ss = [float(x) for x in s_values]
    cases = [(ctx, s) for s in ss]
    # One context: the family's key and its distinct cases from the floats alone (hashing
    # the contexts, a Python __hash__ each, showed in the profile).
    distinct = len(set(ss)) == len(ss)
    return _family((ctx, tuple(ss)), cases, [math.log(s) for s in ss], distinct)


def solve_family(cases: list[tuple[Context, float]], path: list[float]) -> list[FPSolution]:
    """Solve cases (context, s) that differ smoothly along a parameter; each as ``solve_case``.

    The contexts must share plant, band and margin (weights and requirements may differ: the
    Pareto front is a family in the contact requirement at one s). ``path`` orders the cases
    and is the coordinate the path interpolates in (ln s for a sweep).

    Parameters
    ----------
    cases : list of (Context, float)
    path : list of float
        One coordinate per case.

    Returns
    -------
    list of FPSolution
        In the order of ``cases``.
    """
    if not cases:
        return []
    base = cases[0][0]
    key0 = (base.plant, base.band, base.margin)
    if any((c.plant, c.band, c.margin) != key0 for c, _ in cases):
        raise ValueError("cases: a family shares plant, band and margin")
    return _family((tuple(cases), tuple(path)), cases, path, False)


def _family(
    family: Hashable, cases: list[tuple[Context, float]], path: list[float], distinct: bool
) -> list[FPSolution]:
    """``solve_family`` under the memo's key ``family``; ``distinct``: no case is repeated."""
    if not cases:
        return []
    # The path's anchors depend on which cases it solves: cases solved before (the memo) would
    # change them, and so how the others are reached (`solver`). A family is answered from
    # the memo whole, or solved whole; its cases then serve later single tunes.
    families = fp._families()
    hit = families.get(family)
    if hit is not None:
        families.move_to_end(family)
        return list(hit)
    if distinct:
        keys, coord = cases, path
    else:
        todo: dict[tuple[Context, float], float] = {}
        for key, t in zip(cases, path, strict=True):
            todo.setdefault(key, t)
        keys, coord = list(todo), list(todo.values())
    sols = _solve_many(keys, coord)
    _remember(keys, sols)
    if len(keys) == len(cases):
        out = sols
    else:
        at = dict(zip(keys, sols, strict=True))
        out = [at[key] for key in cases]
    fp.remember_family(family, tuple(out))
    return out


def _remember(keys: list[tuple[Context, float]], sols: list[FPSolution]) -> None:
    """``fp.remember`` of each case, in order: of the optimal ones only the last
    ``fp.MEMO_SIZE`` would stay in the memo, so only those are put in."""
    last: list[int] = []
    for i in range(len(sols) - 1, -1, -1):
        if len(last) >= fp.MEMO_SIZE:
            break
        if sols[i].status == "optimal":
            last.append(i)
    for i in reversed(last):
        fp.remember(keys[i][0], keys[i][1], sols[i])


Key = tuple[Context, float]


def _solve_many(keys: list[Key], coord: list[float]) -> list[FPSolution]:
    """Solve distinct cases (``coord``: their path coordinates); by index from here on."""
    n = len(keys)
    c = keys[0][0].consts()
    sol: list[FPSolution | None] = [None] * n
    single: list[int] = []
    path: list[int] = []
    relaxed_ok: dict[tuple[int, ...], list[int]] = defaultdict(list)
    ok: list[int] = []
    bounds: dict[int, tuple[bool, float]] = {}  # by context: g_lo within reach, kfp_max
    for i, (ctx, s) in enumerate(keys):
        at = bounds.get(id(ctx))
        if at is None:
            g_lo = ctx.g_lo()
            at = bounds[id(ctx)] = (math.isfinite(g_lo) and g_lo < fp.G_CEIL, ctx.kfp_max)
        if not at[0] or ctx.k_lo(s) >= at[1]:
            single.append(i)
        else:
            ok.append(i)
    rrs: list[Any] = [None] * n
    cand: list[int] = []
    if ok:
        rr_ok = fp.relax_cases([keys[i][0] for i in ok], [keys[i][1] for i in ok])
        for i, rr in zip(ok, rr_ok, strict=True):
            rrs[i] = rr
            (cand if rr.status == "optimal" else single).append(i)
    if cand:
        k = np.array([rrs[i].kfp for i in cand])
        b = np.array([rrs[i].bfp for i in cand])
        g = np.array([rrs[i].g for i in cand])
        psi = _psi_min(c, k, b, g).tolist()
        for j, i in enumerate(cand):
            if psi[j] >= 0.0:
                relaxed_ok[fp.relaxation_kinds(rrs[i], keys[i][0])].append(i)
            else:
                path.append(i)
    # 1. The relaxation's minimizers that meet Llewellyn: polish on their active sets.
    for kinds, group in relaxed_ok.items():
        single += _batch_newton(group, kinds, keys, rrs, sol, None, "relaxation")
    # 2. The path through the others.
    if path:
        single += _path(sorted(path, key=lambda i: coord[i]), coord, keys, rrs, sol)
    for i in single:
        sol[i] = fp._solve_case(*keys[i])
    assert all(x is not None for x in sol)
    return [x for x in sol if x is not None]


def _batch_newton(
    group: list[int],
    kinds: tuple[int, ...],
    keys: list[Key],
    rrs: list[Any],
    sol: list[FPSolution | None],
    z0: list[FloatArray] | None,
    engine: str,
) -> list[int]:
    """Newton on a shared active set from z0 (or the relaxation's gains); the failures."""
    ctxs = [keys[i][0] for i in group]
    c = ctxs[0].consts()
    s = np.array([keys[i][1] for i in group])
    rr = [rrs[i] for i in group]
    relaxed = np.array(
        [fp._relaxed_value(x, v, r) for x, v, r in zip(ctxs, s.tolist(), rr, strict=True)]
    )
    j0 = np.maximum(np.array([float(r.value) for r in rr]), 1e-300)
    d = _case_arrays(ctxs, s, j0)
    ls = z0 is None
    if z0 is None:
        z0 = [
            np.array([r.kfp for r in rr]),
            np.array([r.bfp for r in rr]),
            np.array([r.g for r in rr]),
            *([np.zeros(s.size)] * len(kinds)),
        ]
    # On a flat set the single path accepts Newton's stall (fp.STALL_TOL), and so does this.
    tol = fp.STALL_TOL if kkt.flat(kinds) else 1e-12
    z, ok = kkt.newton(z0, kinds, c, d, iterations=30, ls_mu=ls, tol=tol)
    ok &= _accept(z, kinds, c, d)
    good = np.flatnonzero(ok)
    failed = [group[i] for i in np.flatnonzero(~ok)]
    if good.size:
        zg = [x[good] for x in z]
        gctx = [ctxs[i] for i in good]
        res = _finish(gctx, s[good], zg, kinds, _take(d, good), relaxed[good], engine)
        for i, r in zip(good.tolist(), res, strict=True):
            if r is None:
                failed.append(group[i])
            else:
                sol[group[i]] = r
    return failed


def _anchors(ts: FloatArray) -> list[int]:
    """The anchors of a path through the sorted coordinates ``ts``: its ends, and a case
    wherever the last anchor is ``ANCHOR_STEP`` cases or ``ANCHOR_SPAN`` behind."""
    t = ts.tolist()
    n = len(t)
    out = [0]
    for j in range(1, n):
        if j - out[-1] >= ANCHOR_STEP or t[j] - t[out[-1]] > ANCHOR_SPAN:
            out.append(j)
    if out[-1] != n - 1:
        out.append(n - 1)
    return out


def _on_path(r: FPSolution) -> bool:
    """Whether a solved case ends at a KKT point (optimal, or failing only its certificate)."""
    return r.status == "optimal" or (r.status == "infeasible" and r.reason == "certification")


def _path(
    order: list[int],
    coord: list[float],
    keys: list[Key],
    rrs: list[Any],
    sol: list[FPSolution | None],
) -> list[int]:
    """Anchors solved singly, the cases between them by interpolation and one Newton solve."""
    n = len(order)
    ts = np.array([coord[i] for i in order])
    anchors = _anchors(ts)
    solved: dict[int, FPSolution] = {}

    def anchor(j: int) -> FPSolution:
        r = solved.get(j)
        if r is None:
            r = solved[j] = fp._solve_case(*keys[order[j]])
            sol[order[j]] = r
        return r

    groups: dict[tuple[int, ...], list[tuple[int, int, int]]] = defaultdict(list)
    stack = [(anchors[j], anchors[j + 1]) for j in range(len(anchors) - 1)]
    if n == 1:
        anchor(0)
    while stack:
        i0, i1 = stack.pop()
        a, b = anchor(i0), anchor(i1)
        if i1 - i0 < 2:
            continue
        if (
            _on_path(a)
            and _on_path(b)
            and a.nlp in _PRIMARY
            and b.nlp in _PRIMARY
            and a.kinds == b.kinds
            and len(a.z) == len(b.z)
            and ts[i1] > ts[i0]
        ):
            for i in range(i0 + 1, i1):
                groups[a.kinds].append((i, i0, i1))
        else:
            mid = (i0 + i1) // 2
            stack += [(i0, mid), (mid, i1)]
    failed: list[int] = []
    for kinds, items in groups.items():
        # Every REFINE-th case from the anchors first; the others start from the cubic
        # through the points nearest them (anchors and those cases): closer starts, fewer
        # Newton steps. The start changes no bits: each point is converged, then rounded.
        first = [x for x in items if (x[0] - x[1]) % REFINE == 0]
        rest = [x for x in items if (x[0] - x[1]) % REFINE != 0]
        for part in (first, rest):
            if not part:
                continue
            nodes = _nodes(part, kinds, order, solved, sol)
            idx = [i for i, _, _ in part]
            z0 = _starts(ts, idx, [nodes[(i0, i1)] for _, i0, i1 in part])
            failed += _batch_newton([order[i] for i in idx], kinds, keys, rrs, sol, z0, "path")
    return failed


#: Cases between two starts of the path's second stage (``_path``).
REFINE = 16


def _nodes(
    part: list[tuple[int, int, int]],
    kinds: tuple[int, ...],
    order: list[int],
    solved: dict[int, FPSolution],
    sol: list[FPSolution | None],
) -> dict[tuple[int, int], tuple[list[int], FloatArray]]:
    """Per interval of anchors (i0, i1): the positions and KKT points of its cases solved so
    far on the path with ``kinds`` (the anchors, and the cases of a first stage)."""
    out: dict[tuple[int, int], tuple[list[int], FloatArray]] = {}
    for _, i0, i1 in part:
        if (i0, i1) in out:
            continue
        pos, zs = [i0], [solved[i0].z]
        for i in range(i0 + REFINE, i1, REFINE):
            r = sol[order[i]]
            if r is not None and _on_path(r) and r.kinds == kinds and len(r.z) == len(zs[0]):
                pos.append(i)
                zs.append(r.z)
        pos.append(i1)
        zs.append(solved[i1].z)
        out[(i0, i1)] = (pos, np.array(zs))
    return out


def _starts(
    ts: FloatArray, idx: list[int], nodes: list[tuple[list[int], FloatArray]]
) -> list[FloatArray]:
    """Newton's start of each case ``idx``: the polynomial in ts through the (at most four)
    nodes of its interval nearest it."""
    z0 = np.empty((len(idx), nodes[0][1].shape[1]))
    rows: dict[int, list[int]] = defaultdict(list)  # by interval (its nodes' identity)
    for row, nd in enumerate(nodes):
        rows[id(nd)].append(row)
    where = np.array(idx)
    for members in rows.values():
        pos, zs = nodes[members[0]]
        r = np.array(members)
        q = ts[where[r]]
        m = min(4, len(pos))
        # The m consecutive nodes around each case (pos[k-1] < case < pos[k]).
        k = np.searchsorted(np.array(pos), where[r])
        lo = np.clip(k - m // 2, 0, len(pos) - m)
        sel = lo[:, None] + np.arange(m)
        t = ts[np.array(pos)][sel]
        w = np.ones((r.size, m))
        with np.errstate(divide="ignore", invalid="ignore"):
            for a in range(m):
                for b in range(m):
                    if a != b:
                        w[:, a] *= (q - t[:, b]) / (t[:, a] - t[:, b])
            start = np.einsum("ij,ijk->ik", w, zs[sel])
        # Nodes at one coordinate (kc a few ulps apart) have no polynomial through them:
        # such a case starts from the node next to it (a start changes no bits: the point is
        # converged, then rounded; one that does not converge goes to the single path).
        bad = ~np.isfinite(start).all(axis=1)
        if bad.any():
            start[bad] = zs[sel[bad, m // 2]]
        z0[r] = start
    return [z0[:, j] for j in range(z0.shape[1])]
