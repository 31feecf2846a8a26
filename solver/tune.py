"""``tune``: a request in, certified gains (FP) or a Routh-Hurwitz verdict (DFF) out."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import models
from ..models.fp import bfp_min_of, g_limit_of, gn_limit_of
from .case import Case, resolve
from .dff import dff_report
from .fp import Context, FPSolution, figures, solve_case
from .options import Requirements, TuneOptions, Weights
from .requests import TUNE, takes
from .result import (
    AppliedScaling,
    Choice,
    DffReport,
    Diagnosis,
    Limits,
    RobustStability,
    SolverStats,
    Stability,
    Transparency,
    TuneResult,
    engine_gains,
    trusted_gains,
)
from .robust import (
    dff_robust_stability,
    is_general,
    nominal_certificate,
    robust_stability,
    twoport_check,
)
from .robust_tune import (
    GeneralCase,
    GeneralSolution,
    box_of,
    diagnose_general,
    robust_section,
    solve_general,
)

__all__ = ["LIGHT_CONTACT_WEIGHT", "context", "fp_result", "fp_results", "tune", "tune_with"]

#: Contact weight of the "lightest free motion" problems (diagnosis, Pareto's light end).
LIGHT_CONTACT_WEIGHT = 1e-6


def context(opts: TuneOptions) -> Context:
    """The part of the options that cases of a sweep share."""
    return Context(opts.plant, opts.band, opts.margin, opts.weights, opts.requirements)


@takes(TUNE)
def tune(kc: float, **options: Any) -> TuneResult:
    """Tune the bilateral coupling for a cantilever of stiffness ``kc``.

    %(Parameters: kc)s
    scheme : {"fp", "dff", "auto"}
        Force-Position, Direct Force Feedback, or DFF when the requested scaling is
        DFF-stable within the margin (it is the more transparent), else FP.
    plant : dict or models.Plant, optional
        ``mv`` (kg), ``bv`` (N·s/m), ``tau1``, ``tau2``, ``te`` (s); None: the paper's.
    contact : dict or ContactSpec, optional
        Hertz contact (``force`` in N, tip and sample materials); None: keq = kc.
    scaling : dict or Scaling, optional
        ``af``, ``ad`` (dimensionless) or the needs they derive from (``felt_force`` N,
        ``deflection`` m, ``master_range`` m, ``slave_range`` m).
    band : dict or Band, optional
        ``w_min``, ``w_max`` (rad/s) and ``points`` of the Llewellyn band.
    margin : float
        Gn ≤ margin·Gn_lim (FP) and R ≤ margin·Rmax_sampled (DFF); in (0, 1).
    weights : dict or Weights, optional
        ``contact``, ``free_motion``, ``damping`` weights of the objective (≥ 0).
    requirements : dict or Requirements, optional
        ``contact_stiffness_ratio`` (≥, dimensionless) and ``free_motion_damping``
        (≤, N·s/m).
    uncertainty : dict or models.Uncertainty, optional
        Intervals [min, max] of ``mv``, ``bv``, ``tau1``, ``tau2``, ``te`` (SI) holding the
        nominal plant; the result's ``stability.robust`` is proven on the whole box.
    operator_damping : float
        Lower bound on the operator's Re Zh (N·s/m, ≥ 0); 0: any passive operator.

    Returns
    -------
    TuneResult
        ``status`` "optimal" (certified gains) or "infeasible" (with a diagnosis).

    Raises
    ------
    ValidationError
        (a ValueError) For input that makes no sense; ``err.field`` names the field.
    """
    return tune_with(kc, TuneOptions.build(**options))


def _head(case: Case, scheme: str) -> dict[str, Any]:
    """The fields every tuning answer of ``case`` begins with: the scheme, kc, keq, scaling."""
    return {
        "scheme": scheme,
        "kc": case.kc,
        "keq": case.keq,
        "scaling": AppliedScaling(af=case.af, ad=case.ad),
    }


def tune_with(kc: float, opts: TuneOptions, ctx: Context | None = None) -> TuneResult:
    """``tune`` with validated options (the sweep's entry point)."""
    t0 = time.perf_counter()
    case = resolve(kc, opts)
    if opts.scheme in ("dff", "auto"):
        dff = dff_report(
            case.af,
            case.ad,
            case.keq,
            opts.margin,
            opts.plant,
            opts.scaling,
            case.kc,
            opts.uncertainty,
        )
        if opts.scheme == "dff" or dff["stable"]:
            res = _dff_result(case, dff, t0)
            if opts.scheme == "auto":
                res.choice = Choice(
                    scheme="dff",
                    reason=(
                        f"DFF is stable with the requested scaling: R = {dff['r']:.4g} <= "
                        f"margin*Rmax_sampled = {dff['r_allowed']:.4g}; it is the more transparent"
                    ),
                )
            return res
        reason = (
            f"DFF is unstable with the requested scaling: R = {dff['r']:.4g} > "
            f"margin*Rmax_sampled = {dff['r_allowed']:.4g}; FP keeps the scaling and stays stable"
        )
        res = _fp(case, ctx, t0)
        res.choice = Choice(scheme="fp", reason=reason)
        res.dff = DffReport.from_dict(dff)
        return res
    return _fp(case, ctx, t0)


def _fp(case: Case, ctx: Context | None, t0: float) -> TuneResult:
    c = context(case.opts) if ctx is None else ctx
    gc = general_case(case.opts, c)
    if gc is not None:
        return general_result(case, gc, solve_general(gc, case.s), t0)
    return fp_result(case, c, solve_case(c, case.s), t0)


def general_case(opts: TuneOptions, ctx: Context) -> GeneralCase | None:
    """The case's delay, operator damping and box; None when it has none (the exact engine)."""
    unc = opts.uncertainty
    if ctx.plant.delay == 0 and opts.operator_damping == 0.0 and unc is None:
        return None
    return GeneralCase(ctx, ctx.plant.delay, float(opts.operator_damping), box_of(unc))


def general_result(case: Case, gc: GeneralCase, gs: GeneralSolution, t0: float) -> TuneResult:
    """The contract's result of a case with delay, operator damping or uncertainty."""
    diag = None if gs.sol.status == "optimal" else diagnose_general(gc, case.s, gs)
    gn = _gn(gs.sol.g, case.af, case.ad)
    robust = None if gs.robust is None else robust_section(gs.robust, gn)
    res = fp_result(case, gc.ctx, gs.sol, t0, diagnosis=diag, robust=robust)
    if res.stability is not None and robust is not None and res.stability.robust is None:
        # Infeasible: the last robust certificate tried says why.
        res.stability = dataclasses.replace(res.stability, robust=robust)
    if gs.sol.status == "optimal" and gc.box:
        tr = res.transparency
        assert tr is not None
        res.transparency = dataclasses.replace(
            tr,
            robustness_cost=gs.robustness_cost,
            robustness_driver=gs.driver,
            robustness_intervals=dict(gs.driver_costs),
        )
    return res


def fp_result(
    case: Case,
    ctx: Context,
    sol: FPSolution,
    t0: float,
    diagnosis: dict[str, Any] | None = None,
    robust: RobustStability | None = None,
) -> TuneResult:
    """Assemble the contract's FP result of a case from its scale-free solution.

    ``diagnosis`` replaces the exact engine's of an infeasible case (delay, damping, box);
    ``robust``, the robust certificate the robust tuning already proved for these gains.
    """
    p = ctx.plant
    if sol.status != "optimal":
        diag = diagnose(ctx, case.s, sol) if diagnosis is None else diagnosis
        return _infeasible(case, ctx, sol, Diagnosis.from_dict(diag), _stats(sol, t0), None)
    kfp, bfp, g = sol.gains
    gn = _gn(g, case.af, case.ad)
    at = models.fp_bounds(kfp, p)
    certified, w_c, minima, method = sol.certified, sol.w_c, sol.minima, sol.method
    if is_general(case.opts):
        # The engine tunes the paper's two-port; with a delay or an operator damping its
        # gains are certified again on the two-port the request describes.
        cert, minima = nominal_certificate(case.opts, kfp, bfp, g)
        certified, w_c, method = cert.certified, cert.w_c, cert.method
        twoport = twoport_check(case.opts, kfp, bfp, g)
        unstable = twoport is not None and not twoport.ok
        if not certified or unstable:
            return _uncertified(case, ctx, sol, kfp, bfp, gn, w_c, unstable, _stats(sol, t0))
    fig = figures(case.s, kfp, bfp, g, p.bv)
    return _optimal(
        case,
        ctx,
        sol,
        AppliedScaling.trusted(af=case.af, ad=case.ad),
        gn,
        (models.gn_limit(case.af, case.ad, kfp, bfp, p), at.kfp_max, at.bfp_min, at.bfp_max),
        (certified, w_c, minima[0], gn * minima[1], gn * minima[2], method),
        robust_stability(case.opts, kfp, bfp, g, gn) if robust is None else robust,
        tuple(fig[name] for name in _FIGURES),
        _stats(sol, t0),
    )


def fp_results(
    cases: Sequence[Case],
    ctx: Context,
    sols: Sequence[FPSolution],
    share: float,
    *,
    defer: bool = True,
) -> list[TuneResult]:
    """``fp_result`` of many cases of one context (a sweep's chunk), each the same result.

    The closed forms (bounds, Gn_lim, the figures) of the optimal cases are computed for all
    of them at once, with the operations of the single path element by element (IEEE + − × /:
    the same bits); the others go through ``fp_result``. ``share`` (s) is each case's share
    of the batch's solving time. ``defer``: the optimal ones build their sections when
    first read (``TuneResult.deferred``); False builds them here.
    """
    opts = cases[0].opts if cases else None
    if opts is None or is_general(opts) or opts.uncertainty is not None:
        return [
            fp_result(c, ctx, x, time.perf_counter() - share)
            for c, x in zip(cases, sols, strict=True)
        ]
    p = ctx.plant
    te, bv = p.te, p.bv
    out: list[TuneResult | None] = [None] * len(cases)
    idx = [j for j, x in enumerate(sols) if x.status == "optimal"]
    bad = [j for j, x in enumerate(sols) if x.status != "optimal"]
    if bad:
        diags = diagnose_many(ctx, [cases[j].s for j in bad], [sols[j] for j in bad])
        for j, diag in zip(bad, diags, strict=True):
            out[j] = fp_result(cases[j], ctx, sols[j], time.perf_counter() - share, diag)
    if idx:
        k, b, g, m1, m2 = np.array(
            [(x.kfp, x.bfp, x.g, x.minima[1], x.minima[2]) for x in (sols[j] for j in idx)]
        ).T
        af, ad, s = np.array([(c.af, c.ad, c.s) for c in (cases[j] for j in idx)]).T
        kfp_max, bfp_max = models.kfp_max(p), models.bfp_max(p)
        # An extreme scaling may overflow Gn: that case's result is rejected below, as the
        # single path's Python floats reject it, without numpy's warnings.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            gn = _gn(g, af, ad)
            fig = figures(s, k, b, g, bv)
            cols = [
                x.tolist()
                for x in (
                    gn,
                    gn_limit_of(af, ad, g_limit_of(k, b, te)),
                    bfp_min_of(k, te, bv),
                    gn * m1,
                    gn * m2,
                    *(fig[name] for name in _FIGURES),
                )
            ]
        # Sections equal from case to case are one object (frozen, numbers and text only):
        # the scaling where it does not depend on kc, and the solver's figures (the time of
        # each case is its share of the batch).
        scalings: dict[tuple[float, float], AppliedScaling] = {}
        stats: dict[tuple[Any, ...], SolverStats] = {}
        chunk = _Chunk(ctx, (kfp_max, bfp_max), cols)
        build = chunk.build
        for n, j in enumerate(idx):
            x, c = sols[j], cases[j]
            sc = scalings.get((c.af, c.ad))
            if sc is None:
                sc = scalings[(c.af, c.ad)] = AppliedScaling.trusted(af=c.af, ad=c.ad)
            how = (x.iterations, x.rounds, x.nlp, x.return_status, x.cached)
            st = stats.get(how)
            if st is None:
                st = stats[how] = _stats(x, time.perf_counter() - share)
            chunk.cases.append(c)
            chunk.sols.append(x)
            chunk.scalings.append(sc)
            chunk.stats.append(st)
            # Its sections are built when first read, from the chunk's numbers (the call a
            # single tune makes): until then an item is one object for the cyclic collector,
            # not eight. Only gains engine_gains takes as they are: a deferred build must not
            # fail (others are built now, and a rejected one raises here, so the chunk goes
            # case by case, each such case an "error" item as its single tune is).
            if defer and trusted_gains(x.kfp, x.bfp, cols[0][n]):
                out[j] = TuneResult.deferred(
                    build, n, status="optimal", scheme="fp", kc=c.kc, keq=c.keq, diagnosis=None
                )
            else:
                out[j] = build(n)
    return [r for r in out if r is not None]


class _Chunk:
    """A chunk's optimal results by columns (``fp_results``), each built on first read."""

    __slots__ = ("bounds", "cases", "cols", "ctx", "scalings", "sols", "stats")

    def __init__(self, ctx: Context, bounds: tuple[float, float], cols: list[list[float]]) -> None:
        self.ctx, self.bounds, self.cols = ctx, bounds, cols
        self.cases: list[Case] = []
        self.sols: list[FPSolution] = []
        self.scalings: list[AppliedScaling] = []
        self.stats: list[SolverStats] = []

    def build(self, n: int) -> TuneResult:
        """The whole result of the chunk's ``n``-th optimal case: ``_optimal`` of its numbers."""
        gn, lim, bmin, c2, c3, *fv = (col[n] for col in self.cols)
        x = self.sols[n]
        kfp_max, bfp_max = self.bounds
        return _optimal(
            self.cases[n],
            self.ctx,
            x,
            self.scalings[n],
            gn,
            (lim, kfp_max, bmin, bfp_max),
            (x.certified, x.w_c, x.minima[0], c2, c3, x.method),
            None,
            fv,
            self.stats[n],
        )


#: ``fp.figures``'s names, in the order ``_optimal`` takes them.
_FIGURES = (
    "contact_error",
    "free_motion_error",
    "damping_error",
    "contact_stiffness_ratio",
    "free_motion_damping",
)


def _gn(g: Any, af: Any, ad: Any) -> Any:
    """Gn = g·Af/Ad (m/(N·s)), floats or arrays."""
    return g * af / ad


def _stats(sol: FPSolution, t0: float) -> SolverStats:
    return SolverStats.trusted(
        iterations=sol.iterations,
        rounds=sol.rounds,
        nlp=sol.nlp,
        return_status=sol.return_status,
        cached=sol.cached,
        time_ms=(time.perf_counter() - t0) * 1e3,
    )


def _optimal(
    case: Case,
    ctx: Context,
    sol: FPSolution,
    scaling: AppliedScaling,
    gn: float,
    limits: tuple[float, float, float, float],
    cert: tuple[bool, float | None, float, float, float, str],
    robust: RobustStability | None,
    fig: Sequence[float],
    stats: SolverStats,
) -> TuneResult:
    """The optimal FP result from its numbers: ``limits`` (Gn_lim, Kfp_max, Bfp_min,
    Bfp_max), ``cert`` (certified, w_c, the C1, C2 and C3 minima, method) and ``fig`` (the
    figures, in the order of ``_FIGURES``)."""
    gn_lim, kfp_max, bfp_min, bfp_max = limits
    certified, w_c, c1, c2, c3, method = cert
    e_c, e_f, e_d, ratio, damping = fig
    band = ctx.band
    # The engine's own numbers (Python floats, gains checked by engine_gains): its sections
    # are built without the per-field checks of a request's (a sweep builds tens of thousands).
    return TuneResult.trusted(
        status="optimal",
        scheme="fp",
        kc=case.kc,
        keq=case.keq,
        scaling=scaling,
        gains=engine_gains(sol.kfp, sol.bfp, gn),
        limits=Limits.trusted(gn_lim=gn_lim, kfp_max=kfp_max, bfp_min=bfp_min, bfp_max=bfp_max),
        stability=Stability.trusted(
            certified=certified,
            band=[band.w_min, band.w_max],
            w_c=w_c,
            c1_min=c1,
            c2_min=c2,
            c3_min=c3,
            # Proven on the whole band, not sampled: no grid (its size on the grid fallback).
            certified_points=None,
            method=method,
            robust=robust,
        ),
        transparency=Transparency.trusted(
            contact_error=e_c,
            free_motion_error=e_f,
            damping_error=e_d,
            objective=sol.objective,
            relaxed_bound=sol.relaxed_bound,
            contact_stiffness_ratio=ratio,
            free_motion_damping=damping,
        ),
        active=list(sol.active),
        diagnosis=None,
        solver=stats,
    )


def _infeasible(
    case: Case,
    ctx: Context,
    sol: FPSolution,
    diagnosis: Diagnosis,
    stats: SolverStats,
    w_c: float | None,
) -> TuneResult:
    """The infeasible FP answer: no gains, the limits that do not depend on them, why."""
    return TuneResult(
        status="infeasible",
        **_head(case, "fp"),
        gains=None,
        limits=Limits(kfp_max=ctx.kfp_max, bfp_max=ctx.bfp_max),
        stability=Stability(certified=False, band=[ctx.band.w_min, ctx.band.w_max], w_c=w_c),
        transparency=Transparency(relaxed_bound=sol.relaxed_bound),
        diagnosis=diagnosis,
        solver=stats,
    )


def _uncertified(
    case: Case,
    ctx: Context,
    sol: FPSolution,
    kfp: float,
    bfp: float,
    gn: float,
    w_c: float | None,
    unstable: bool,
    stats: SolverStats,
) -> TuneResult:
    """Infeasible: the tuning's gains fail Llewellyn, or leave the two-port itself unstable
    (``unstable``), with the request's delay or damping."""
    opts = case.opts
    where = "at the band's start" if w_c is None else f"from {w_c:.6g} rad/s"
    fails = (
        "leave the two-port itself unstable (a pole on or outside the unit circle)"
        if unstable
        else f"fail Llewellyn's conditions {where}"
    )
    diagnosis = Diagnosis(
        reason="certification",
        conflicts=["plant.delay", "twoport" if unstable else "llewellyn"],
        best={"kfp": kfp, "bfp": bfp, "gn": gn},
        relax=[
            f"lower band.w_max (now {ctx.band.w_max:g} rad/s) below the first failure",
            "a smaller plant.delay, or a larger operator_damping if the operator's hand "
            "is known to bring it",
        ],
        message=(
            f"the gains optimal for the paper's two-port {fails} with plant.delay = "
            f"{opts.plant.delay} samples and operator_damping = {opts.operator_damping:g} N·s/m"
        ),
    )
    return _infeasible(case, ctx, sol, diagnosis, stats, w_c)


def _dff_result(case: Case, dff: dict[str, Any], t0: float) -> TuneResult:
    bv = case.opts.plant.bv
    stable = bool(dff["stable"])
    diagnosis = None
    if not stable:
        ways = dff["ways_out"]
        diagnosis = Diagnosis(
            reason="routh_hurwitz",
            conflicts=["scaling", "routh_hurwitz"],
            message=(
                f"DFF oscillates on contact: R = af/ad = {dff['r']:.4g} exceeds "
                f"margin*Rmax_sampled = {dff['r_allowed']:.4g} (the sampled loop's bound "
                f"gamma_s/keq = {dff['r_max_sampled']:.4g}; the paper's continuous Rmax = "
                f"gamma/keq = {dff['r_max']:.4g})"
            ),
            relax=[ways["raise_ad"]["summary"], ways["lower_af"]["summary"]],
        )
    return TuneResult(
        status="optimal" if stable else "infeasible",
        **_head(case, "dff"),
        gains=None,
        # The contract's keys, null where they belong to FP, plus DFF's own bound.
        limits=Limits(
            r_max=dff["r_max"], r_max_sampled=dff["r_max_sampled"], r_allowed=dff["r_allowed"]
        ),
        stability=Stability(
            certified=stable, criterion="routh_hurwitz", robust=dff_robust_stability(dff)
        ),
        # DFF renders (af/ad)·Ze + Bv at low frequency: the ideal contact, the device's own
        # viscosity in free motion (Table 1).
        transparency=Transparency(
            contact_error=0.0,
            free_motion_error=0.0,
            damping_error=0.0,
            objective=0.0,
            contact_stiffness_ratio=1.0,
            free_motion_damping=bv,
        ),
        active=[] if stable else ["routh_hurwitz"],
        diagnosis=diagnosis,
        solver=SolverStats(iterations=0, time_ms=(time.perf_counter() - t0) * 1e3),
        dff=DffReport.from_dict(dff),
    )


# -- infeasibility ------------------------------------------------------------------------
#: The weights of the diagnosis's "best alone" problems: the stiffest contact, and the lightest
#: free motion (which alone drives Kfp to 0; a token weight on contact keeps the problem well
#: posed, and keeps Kfp off its floor: the damping it reports is reachable, and 5e-6 to 1.6e-3
#: (relative, growing with kc) above the least that gains reach, so it is advice, not a bound).
_RATIO_W = Weights(1.0, 0.0, 0.0)
_DAMP_W = Weights(LIGHT_CONTACT_WEIGHT, 1.0, 0.0)

#: The diagnosis's solver of a problem of the case: (weights, requirements) -> its solution.
Inner = Callable[[Weights, Requirements], FPSolution]


def _inner(ctx: Context, s: float) -> Inner:
    return lambda weights, req: solve_case(ctx.with_weights(weights, req), s)


def diagnose(ctx: Context, s: float, sol: FPSolution, inner: Inner | None = None) -> dict[str, Any]:
    """Explain an infeasible FP case: what conflicts, the best reachable values, what to relax.

    Parameters
    ----------
    ctx : Context
    s : float
        Af·keq/Ad (N/m).
    sol : FPSolution
        The infeasible outcome.
    inner : callable, optional
        Solves the case's problem with other weights and requirements (default: ``solve_case``
        of the case; a sweep passes the solutions it has batched, the same ones).

    Returns
    -------
    dict
        ``reason``, ``conflicts`` (names), ``best`` (reachable values), ``relax`` (advice),
        ``message``.
    """
    best_of = _inner(ctx, s) if inner is None else inner
    req = ctx.requirements
    bv = ctx.plant.bv
    none = Requirements()
    base = best_of(ctx.weights, none) if req.any else sol
    proof = ctx.c1_proof() if sol.nlp == "proof" else None
    if base.status != "optimal":
        if proof is not None:
            return proof.diagnosis()
        band = ctx.band
        # The engine's search failed: that is no proof that no gains exist, so say "found".
        return {
            "reason": sol.reason or "llewellyn",
            "conflicts": ["llewellyn", "gn_limit", "bfp_min", "bfp_max"],
            "best": {},
            "relax": [
                f"lower band.w_max (now {band.w_max:g} rad/s): the engine found no gains that "
                f"meet Llewellyn's conditions on [{band.w_min:g}, {band.w_max:g}] rad/s with "
                "this plant",
                "raise the sampling rate (smaller plant.te) or the master's damping plant.bv",
            ],
            "message": "the engine found no absolutely stable FP gains on the band (its search "
            "failed; that does not prove that none exist)",
        }
    best: dict[str, Any] = {}
    conflicts: list[str] = []
    advice: list[str] = []
    r, d = req.contact_stiffness_ratio, req.free_motion_damping
    ratio_alone = damp_alone = None
    if r is not None:
        b1 = best_of(_RATIO_W, none)
        ratio_alone = 1.0 / (1.0 + s / b1.kfp) if b1.status == "optimal" else None
        best["contact_stiffness_ratio"] = {"required": r, "best_alone": ratio_alone}
        if ratio_alone is not None and r > ratio_alone:
            conflicts += ["contact_stiffness_ratio", "llewellyn"]
            s_max = b1.kfp * (1.0 - r) / r
            advice.append(
                f"lower contact_stiffness_ratio to <= {ratio_alone:.4g}, or reduce "
                f"s = af*keq/ad from {s:.4g} to <= {s_max:.4g} N/m (smaller af or larger ad)"
            )
    if d is not None:
        b2 = best_of(_DAMP_W, none)
        damp_alone = 1.0 / b2.g + bv if b2.status == "optimal" else None
        best["free_motion_damping"] = {"required": d, "best_alone": damp_alone}
        if damp_alone is not None and d < damp_alone:
            conflicts += ["free_motion_damping", "gn_limit", "llewellyn"]
            advice.append(
                f"raise free_motion_damping to >= {damp_alone:.4g} N*s/m (the scaling does "
                "not help: the felt viscosity af/(ad*gn) + bv depends on g = gn*ad/af only)"
            )
    if r is not None and d is not None and not conflicts:
        # Each requirement alone is reachable: they conflict with each other.
        b3 = best_of(_RATIO_W, Requirements(free_motion_damping=d))
        b4 = best_of(_DAMP_W, Requirements(contact_stiffness_ratio=r))
        ratio_with = 1.0 / (1.0 + s / b3.kfp) if b3.status == "optimal" else None
        damp_with = 1.0 / b4.g + bv if b4.status == "optimal" else None
        best["contact_stiffness_ratio"]["best_with_other_requirements"] = ratio_with
        best["free_motion_damping"]["best_with_other_requirements"] = damp_with
        conflicts += ["contact_stiffness_ratio", "free_motion_damping", "gn_limit"]
        if ratio_with is not None:
            advice.append(
                f"keep free_motion_damping <= {d:g} and lower contact_stiffness_ratio to "
                f"<= {ratio_with:.4g}"
            )
        if damp_with is not None:
            advice.append(
                f"keep contact_stiffness_ratio >= {r:g} and raise free_motion_damping to "
                f">= {damp_with:.4g} N*s/m"
            )
    if not conflicts:
        conflicts = ["requirements", "llewellyn"]
        advice.append("relax the requirements")
    names = list(dict.fromkeys(conflicts))
    return {
        "reason": "requirements",
        "conflicts": names,
        "best": best,
        "relax": advice,
        "message": "the requirements cannot all hold with certified gains: "
        + "; ".join(advice + ([proof.message()] if proof else [])),
    }


def diagnose_many(
    ctx: Context, ss: Sequence[float], sols: Sequence[FPSolution]
) -> list[dict[str, Any]]:
    """``diagnose`` of many infeasible cases of one context (a sweep's), each the same dict.

    The problems every diagnosis of the context solves (without the requirements, and each
    requirement's best alone) are solved for all the cases at once by the batched path
    (``solver.batch``: each solution that of ``solve_case``); the rest (requirements that
    conflict only with each other) case by case.
    """
    from .batch import solve_batch  # batch imports fp, as this module does: imported here

    req, none = ctx.requirements, Requirements()
    problems: list[tuple[Weights, Requirements]] = []
    if req.any:
        problems.append((ctx.weights, none))
        if req.contact_stiffness_ratio is not None:
            problems.append((_RATIO_W, none))
        if req.free_motion_damping is not None:
            problems.append((_DAMP_W, none))
    values = list(ss)
    solved = {p: solve_batch(ctx.with_weights(*p), values) for p in problems} if values else {}

    def inner(j: int) -> Inner:
        def best_of(weights: Weights, r: Requirements) -> FPSolution:
            got = solved.get((weights, r))
            return (
                got[j] if got is not None else solve_case(ctx.with_weights(weights, r), values[j])
            )

        return best_of

    return [
        diagnose(ctx, s, x, inner(j)) for j, (s, x) in enumerate(zip(values, sols, strict=True))
    ]
