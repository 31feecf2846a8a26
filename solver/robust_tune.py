"""FP tuning with delay, operator damping and a plant known within bounds (robust tuning).

Nominal with delay or operator damping: the finite-plant problem of ``solver.sip`` on the
nominal plant alone, its band proven by the exact certificate with that delay and damping.

Robust: maximize the nominal transparency (the nominal J) subject to the robust certificate,
by deterministic cutting planes over the box. The plant set starts with the nominal plant,
the worst corner of the algebraic limits and the other corners of the (Mv, Bv, Te) box; the
finite-plant problem is solved on it, the box is certified (``models.robust_certificate``),
its counterexample plant joins the set, and so on until the box is certified, or a budget
ends it: then the answer is "infeasible" with a diagnosis (never uncertified gains called
certified). The algebraic limits are held at their worst corner of the requested box.

The optimum over the requested box is tight at its worst plant, where outward-rounded
enclosures cannot separate a condition from 0: the certificate would stay undecided. So the
Llewellyn cuts are placed at the plants of the box widened ``INFLATIONS`` times about the
nominal (×1.5 first, wider while undecided), and the requested box is certified. The answer
is then proven but conservative: optimal for the widened box's plants, its J above the
requested box's optimum by what the widening costs (on the paper's ±20 % box: ×1.5 gives J
1.336 times the nominal, where the unwidened corners' optimum, not certifiable by the
enclosures, is 1.223). ``robustness_cost`` reports the J actually returned.

Every returned two-port is also proven stable (``models.twoport_stability``) for the nominal
plant and every plant of the box: with a delay, gains meeting Llewellyn's conditions on the
band can leave it unstable, and the cuts then hold its spectral radius below 1.

Only Mv, Bv and Te enter the FP two-port (the nanotranslator's τ1, τ2 act on the slave's
position loop outside it), so the FP robust problem depends on their intervals only.

Worst corners of the algebraic limits (each monotone in each parameter over the box, the
parameters being positive):

- Gn_lim·Ad/Af = 1/(Kfp·Te/2 + Bfp): decreasing in Te → worst at Te_max.
- Bfp_min = Kfp·Te/2 − Bv: increasing in Te, decreasing in Bv → worst at (Te_max, Bv_min).
- Kfp_max = 4·Mv/Te²: increasing in Mv, decreasing in Te → worst at (Mv_min, Te_max).
- Bfp_max = Bv·(1+δ)/(1−δ) = Bv·coth(y) with y = Bv·Te/(2Mv): coth is decreasing, so it is
  decreasing in Te and increasing in Mv; in Bv, d/dBv [Bv·coth(c·Bv)] = coth(y) − y/sinh²(y)
  = (sinh(2y)/2 − y)/sinh²(y) > 0 since sinh(x) > x for x > 0: increasing → worst at
  (Mv_min, Bv_min, Te_max).

So one corner, (Mv_min, Bv_min, Te_max), is the worst of all four; ``tests/solver`` checks
each monotonicity on random points of random boxes.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Generator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from itertools import product
from typing import Any

import numpy as np

from .. import models
from ..models import Plant
from ..models._doc import fill
from ..models.robust import RobustCertificate, general_certificate
from ..models.robust import robust_certificate as models_robust_certificate
from ..models.robust import robust_certificates as models_robust_certificates
from ..models.twoport_stability import twoport_stable
from .fp import BFP_FLOOR, G_CEIL, Context, FPSolution, objective, solve_case
from .result import RobustPoint, RobustStability
from .sip import (
    GRID0,
    AlgebraicBounds,
    SipProblem,
    SipResult,
    normalized_conditions,
    solve_sip,
)

__all__ = [
    "FP_PARAMETERS",
    "GeneralCase",
    "GeneralSolution",
    "algebraic_bounds",
    "box_corners",
    "solve_general",
    "solve_general_batch",
    "worst_corner",
]

#: The plant parameters the FP two-port depends on.
FP_PARAMETERS = ("mv", "bv", "te")
#: Rounds of the cutting planes over the box (a counterexample plant each).
MAX_ROBUST_ROUNDS = 8
#: How much wider than the requested box the cuts' plants are, tried in turn while the robust
#: certificate is undecided. The optimum of the requested box is tight at its worst plant, where
#: outward-rounded enclosures cannot separate the conditions from 0; tuning for a wider box
#: leaves slack there (at a cost in J the result's robustness_cost includes).
INFLATIONS = (1.5, 2.0, 3.0, 5.0)
#: Budget of boxes of each robust certificate of the tuning.
MAX_BOXES = 1000

Box = tuple[tuple[str, float, float], ...]


@dataclass(frozen=True)
class GeneralCase:
    """What a case shares with the others of a sweep, beyond today's ``Context``.

    Attributes
    ----------
    ctx : Context
    delay : int
        Samples of delay in each direction.
    damping : float
        Operator damping (N·s/m).
    box : tuple
        ((name, min, max), ...) for the uncertain plant parameters (their units), empty for
        the nominal plant.
    """

    ctx: Context
    delay: int = 0
    damping: float = 0.0
    box: Box = ()

    @property
    def fp_box(self) -> Box:
        """The intervals the FP two-port depends on (Mv, Bv, Te), with a nonzero width."""
        return tuple(b for b in self.box if b[0] in FP_PARAMETERS and b[2] > b[1])


@dataclass
class GeneralSolution:
    """A case's outcome.

    Attributes
    ----------
    sol : FPSolution
        Gains and figures in the engine's form (``solver.tune.fp_result`` assembles them).
    robust : Any
        The robust certificate of the gains (``models.robust_certificate``), None without a
        box.
    nominal_objective : float
        J of the nominal tuning (same delay and damping, no box), NaN if it has none.
    robustness_cost : float or None
        J / nominal J (dimensionless, ≥ 1 up to the NLP's tolerance).
    driver : str or None
        The interval that drives the cost: the one whose two end plants alone cost the most.
    driver_costs : dict
        That cost (J ratio, a lower bound of the interval's own cost) of each interval.
    inflation : float
        How much wider than the box the cuts' plants were (``INFLATIONS``).
    """

    sol: FPSolution
    robust: Any = None
    nominal_objective: float = math.nan
    robustness_cost: float | None = None
    driver: str | None = None
    driver_costs: dict[str, float] = field(default_factory=dict)
    inflation: float = 1.0


# -- the box ------------------------------------------------------------------------------------
def _interval(plant: Plant, box: Box, name: str) -> tuple[float, float]:
    for n, lo, hi in box:
        if n == name:
            return lo, hi
    v = float(getattr(plant, name))
    return v, v


def worst_corner(plant: Plant, box: Box) -> Plant:
    """The plant (Mv_min, Bv_min, Te_max) of the box: the worst of every algebraic limit."""
    mv, bv, te = (_interval(plant, box, n) for n in FP_PARAMETERS)
    return replace(plant, mv=mv[0], bv=bv[0], te=te[1])


def algebraic_bounds(plant: Plant, box: Box) -> AlgebraicBounds:
    """Gn_lim's Te, Bfp_min's (Te, Bv), Kfp_max and Bfp_max at their worst plant of the box."""
    w = worst_corner(plant, box)
    return AlgebraicBounds(te=w.te, bv=w.bv, kfp_max=models.kfp_max(w), bfp_max=models.bfp_max(w))


def box_corners(plant: Plant, box: Box) -> list[Plant]:
    """The corners of the (Mv, Bv, Te) box, the worst algebraic corner first, no duplicates."""
    ivs = [_interval(plant, box, n) for n in FP_PARAMETERS]
    first = worst_corner(plant, box)
    out = [first]
    seen = {(first.mv, first.bv, first.te)}
    for mv, bv, te in product(*ivs):
        if (mv, bv, te) not in seen:
            seen.add((mv, bv, te))
            out.append(replace(plant, mv=mv, bv=bv, te=te))
    return out


# -- oracles ------------------------------------------------------------------------------------
def nominal_certificate(
    kfp: float, bfp: float, g: float, plant: Plant, gc: GeneralCase
) -> models.LlewellynCertificate:
    """The exact certificate of one plant with the case's delay and operator damping."""
    band = gc.ctx.band
    return general_certificate(
        kfp,
        bfp,
        g,
        plant,
        band.w_min,
        band.w_max,
        None,
        delay=gc.delay,
        operator_damping=gc.damping,
    )


def _oracle(gc: GeneralCase) -> Any:
    band = gc.ctx.band

    def oracle(kfp: float, bfp: float, g: float, plant: Plant) -> list[float]:
        cert = nominal_certificate(kfp, bfp, g, plant, gc)
        if cert.certified:
            return []
        w = cert.w_c
        return [w if w is not None and band.w_min <= w <= band.w_max else band.w_max]

    return oracle


def certificate_request(kfp: float, bfp: float, g: float, gc: GeneralCase) -> dict[str, Any]:
    """The arguments of ``models.robust.robust_certificate`` for the gains and the case."""
    band = gc.ctx.band
    return {
        "kfp": kfp,
        "bfp": bfp,
        "g": g,
        "plant": gc.ctx.plant,
        "box": {n: (lo, hi) for n, lo, hi in gc.box},
        "w_min": band.w_min,
        "w_max": band.w_max,
        "delay": gc.delay,
        "operator_damping": gc.damping,
        "max_boxes": MAX_BOXES,
    }


def robust_certificate(kfp: float, bfp: float, g: float, gc: GeneralCase) -> RobustCertificate:
    """The robust certificate of the gains over the case's box (``models.robust``), in the
    normalized units (C2/gn, C3/gn: ``robust_section`` scales them)."""
    return models_robust_certificate(**certificate_request(kfp, bfp, g, gc))


def robust_section(rc: RobustCertificate, gn: float) -> RobustStability:
    """``stability.robust`` of a normalized robust certificate, C2 and C3 times Gn (m/(N·s))."""

    def point(d: dict[str, Any] | None) -> RobustPoint | None:
        if d is None:
            return None
        value = float(d["value"]) * (1.0 if int(d["condition"]) == 1 else gn)
        if not math.isfinite(value):
            return None  # no gains found (infeasible): C2 and C3 have no Gn to scale by
        return RobustPoint(**{**d, "value": value})

    return RobustStability(
        certified=rc.certified,
        method=rc.method,
        boxes=rc.boxes,
        worst=point(rc.worst),
        counterexample=point(rc.counterexample),
    )


# -- the problem --------------------------------------------------------------------------------
def problem(gc: GeneralCase, s: float, bounds: AlgebraicBounds) -> SipProblem:
    """The finite-plant problem of case ``s`` (N/m), with the context's weights."""
    ctx = gc.ctx
    bv = ctx.plant.bv
    wc, wn, wb = ctx.solve_weights()
    return SipProblem(
        s=s,
        wc=wc,
        wn=wn / bv,
        wb=wb / bv,
        margin=ctx.margin,
        w_min=ctx.band.w_min,
        w_max=ctx.band.w_max,
        bounds=bounds,
        k_lo=ctx.k_lo(s),
        b_lo=BFP_FLOOR,
        g_lo=ctx.g_lo(),
        g_hi=G_CEIL,
        delay=gc.delay,
        damping=gc.damping,
    )


def _undelayed(ctx: Context) -> Context:
    """The context with the plant's delay 0 (the exact engine's problem)."""
    if ctx.plant.delay == 0:
        return ctx
    return replace(ctx, plant=replace(ctx.plant, delay=0))


def _start(gc: GeneralCase, s: float, bounds: AlgebraicBounds) -> tuple[float, float, float]:
    """The exact engine's nominal gains (delay 0, no damping) moved inside the bounds."""
    sol = solve_case(_undelayed(gc.ctx), s)
    if sol.status == "optimal":
        k = min(sol.kfp, 0.5 * bounds.kfp_max)
        b = min(max(sol.bfp, 0.5 * k * bounds.te - bounds.bv + 1e-3), 0.99 * bounds.bfp_max)
        g = min(sol.g, 0.99 * gc.ctx.margin / (0.5 * k * bounds.te + b))
        return k, b, g
    p = gc.ctx.plant
    k = math.sqrt(max(s, 1e-12) * p.te) + 1.0
    b = max(1.0, 0.5 * k * bounds.te)
    return k, b, 0.5 * gc.ctx.margin / (0.5 * k * bounds.te + b)


def _solution(
    gc: GeneralCase,
    s: float,
    res: SipResult,
    plants: Sequence[Plant],
    rounds: int,
    box: Box = (),
    nlp: str = "slsqp",
    stable: bool | None = None,
) -> FPSolution:
    """The engine's solution form of proven gains: certificate, w_c, minima, figures.

    ``box``: the plants the algebraic bounds and the two-port's stability are proven for (the
    nominal plant only when empty); ``stable`` True: that stability is already proven for
    these gains (not proven again).
    """
    ctx = gc.ctx
    kfp, bfp, g = res.x
    cert = nominal_certificate(kfp, bfp, g, ctx.plant, gc)
    pb = problem(gc, s, algebraic_bounds(ctx.plant, box))
    if not (cert.certified and pb.algebraic_ok(kfp, bfp, g)):
        return FPSolution(status="infeasible", reason="certification", nlp=nlp)
    # Llewellyn's conditions prove absolute stability of a stable two-port only: its poles,
    # for the nominal plant and every plant of the box (delay can move them out).
    ivs = {n: (lo, hi) for n, lo, hi in box}
    if not stable and twoport_stable(kfp, bfp, g, ctx.plant, ivs, gc.delay, gc.damping) is not True:
        return FPSolution(status="infeasible", reason="twoport", nlp=nlp)
    active = _active(pb, res.x, plants)
    return FPSolution(
        status="optimal",
        kfp=kfp,
        bfp=bfp,
        g=g,
        objective=objective(ctx, s, kfp, bfp, g),
        certified=True,
        w_c=cert.w_c,
        minima=_minima(gc, kfp, bfp, g),
        method=cert.method,
        active=active,
        iterations=res.iterations,
        rounds=rounds,
        nlp=nlp,
        return_status=res.status,
    )


def _minima(gc: GeneralCase, kfp: float, bfp: float, g: float) -> tuple[float, float, float]:
    """C1, C2/gn, C3/gn minima on the band of the nominal plant (with delay or damping,
    ``solver.tune.fp_result`` reports those of ``solver.robust.nominal_certificate``)."""
    band = gc.ctx.band
    if gc.delay == 0 and gc.damping == 0.0:
        return models.llewellyn_minima(
            kfp, bfp, g, gc.ctx.plant, w_min=band.w_min, w_max=band.w_max
        )
    return (math.nan, math.nan, math.nan)


def _active(pb: SipProblem, x: tuple[float, float, float], plants: Sequence[Plant]) -> list[str]:
    """The contract's names of the binding constraints at the gains (relative 1e-6)."""
    kfp, bfp, g = x
    b = pb.bounds
    h = 0.5 * kfp * b.te
    out = []
    if g >= (1.0 - 1e-6) * pb.margin / (h + bfp):
        out.append("gn_limit")
    worst = math.inf
    for p in plants:
        worst = min(worst, *dense_margin(pb, x, p))
    if worst <= 1e-4:
        out.append("llewellyn")
    if bfp <= (h - b.bv) + 1e-6 * (abs(h) + b.bv):
        out.append("bfp_min")
    if kfp >= (1.0 - 1e-6) * b.kfp_max:
        out.append("kfp_max")
    if bfp >= (1.0 - 1e-6) * b.bfp_max:
        out.append("bfp_max")
    if kfp <= (1.0 + 1e-6) * pb.k_lo or g <= (1.0 + 1e-6) * pb.g_lo:
        out.append("requirements")
    return out


def dense_margin(pb: SipProblem, x: tuple[float, float, float], p: Plant) -> list[float]:
    """The least normalized condition of each kind on the dense grid (dimensionless)."""
    w = np.geomspace(pb.w_guide, pb.w_max, 400)
    n = w.shape[0]
    c = normalized_conditions(
        *x, np.full(n, p.mv), np.full(n, p.bv), np.full(n, p.te), w, pb.delay, pb.damping
    )
    return [float(v) for v in c.min(axis=1)]


# -- memo (per thread: only the time depends on it) -----------------------------------------
_local = threading.local()
MEMO_SIZE = 1024


def _memo() -> OrderedDict[tuple[GeneralCase, float], GeneralSolution]:
    m: OrderedDict[tuple[GeneralCase, float], GeneralSolution] | None = getattr(
        _local, "memo", None
    )
    if m is None:
        m = _local.memo = OrderedDict()
    return m


def clear_cache() -> None:
    """Forget this thread's solved general cases."""
    _local.__dict__.pop("memo", None)


# -- the engine ---------------------------------------------------------------------------------
def solve_general(gc: GeneralCase, s: float) -> GeneralSolution:
    """Solve one case with delay, operator damping and/or a box (s = Af·keq/Ad in N/m).

    Returns
    -------
    GeneralSolution
        Deterministic: a function of ``gc`` and ``s`` only.
    """
    return solve_general_batch(gc, [s])[0]


def solve_general_batch(gc: GeneralCase, ss: Sequence[float]) -> list[GeneralSolution]:
    """``solve_general`` of each case s of ``ss`` (N/m), in that order, the cases' robust
    certificates of each round of cutting planes computed together
    (``models.robust.robust_certificates``).

    Returns
    -------
    list of GeneralSolution
        Each what ``solve_general`` gives alone after the cases before it (a case met
        earlier, in the batch or the memo, is a memo hit), bit for bit.
    """
    out: list[GeneralSolution | None] = [None] * len(ss)
    first: dict[float, int] = {}
    steps: dict[int, tuple[Generator[dict[str, Any], RobustCertificate, GeneralSolution], Any]]
    steps = {}
    for i, s in enumerate(ss):
        key = (gc, s)
        hit = _memo().get(key)
        if hit is not None:
            _memo().move_to_end(key)
            out[i] = _hit(hit)
        elif s not in first:
            first[s] = i
            gen = _solve_general(gc, s)
            try:
                steps[i] = (gen, next(gen))
            except StopIteration as e:
                out[i] = e.value
    while steps:
        certs = models_robust_certificates([req for _, req in steps.values()])
        for (i, (gen, _)), cert in zip(list(steps.items()), certs, strict=True):
            try:
                steps[i] = (gen, gen.send(cert))
            except StopIteration as e:
                out[i] = e.value
                del steps[i]
    m = _memo()
    for i, s in enumerate(ss):
        j = first.get(s)
        if j is None:
            continue
        if j != i:
            out[i] = _hit(out[j])  # as the second of two single solves finds the first
            continue
        got = out[i]
        assert got is not None
        m[(gc, s)] = got
        if len(m) > MEMO_SIZE:
            m.popitem(last=False)
    return [x for x in out if x is not None]


def _hit(gs: GeneralSolution | None) -> GeneralSolution:
    assert gs is not None
    return replace(gs, sol=replace(gs.sol, iterations=0, cached=True))


def _empty(pb: SipProblem) -> bool:
    """The requirements leave no gains within the bounds: infeasible before any search.

    Free-motion damping d needs g ≥ 1/(d − Bv), none if d ≤ Bv; the contact ratio r needs
    Kfp ≥ s·r/(1 − r), none beyond Kfp_max (the worst corner's with a box).
    """
    return _no_g(pb) or _no_kfp(pb)


def _no_g(pb: SipProblem) -> bool:
    """The free-motion damping requirement leaves no g below the engine's ceiling."""
    return not (math.isfinite(pb.g_lo) and pb.g_lo < pb.g_hi)


def _no_kfp(pb: SipProblem) -> bool:
    """The contact ratio requirement leaves no Kfp below Kfp_max."""
    return pb.k_lo >= pb.bounds.kfp_max


def _requirements_diagnosis(gc: GeneralCase, s: float) -> dict[str, Any]:
    """Which requirement empties the bounds, the best value it can take, what to relax."""
    ctx = gc.ctx
    req = ctx.requirements
    bounds = algebraic_bounds(ctx.plant, gc.fp_box)
    pb = problem(gc, s, bounds)
    conflicts: list[str] = []
    best: dict[str, Any] = {}
    relax: list[str] = []
    if _no_g(pb):
        d = req.free_motion_damping
        # The felt viscosity 1/g + Bv, at the engine's largest g.
        bound = ctx.plant.bv + 1.0 / G_CEIL
        conflicts.append("free_motion_damping")
        best["free_motion_damping"] = {"required": d, "bound": bound}
        relax.append(
            f"raise free_motion_damping above {bound:.6g} N*s/m (the felt viscosity "
            f"1/g + Bv exceeds the plant's Bv = {ctx.plant.bv:g} N*s/m for every g)"
        )
    if _no_kfp(pb):
        r = req.contact_stiffness_ratio
        # 1/(1 + s/Kfp) at Kfp = Kfp_max: the stiffest contact the bounds allow.
        bound = bounds.kfp_max / (bounds.kfp_max + s)
        conflicts.append("contact_stiffness_ratio")
        best["contact_stiffness_ratio"] = {"required": r, "bound": bound}
        relax.append(
            f"lower contact_stiffness_ratio below {bound:.6g} (Kfp_max = "
            f"{bounds.kfp_max:.6g} N/m), or lower s = af*keq/ad (now {s:.6g} N/m)"
        )
    return {
        "reason": "requirements",
        "conflicts": conflicts,
        "best": best,
        "relax": relax,
        "message": "the requirements leave no FP gains within the engine's bounds: "
        + ", ".join(conflicts)
        + " cannot hold for any gains",
    }


def _nominal(gc: GeneralCase, s: float) -> FPSolution:
    """The nominal tuning with the case's delay and damping (the exact engine without them)."""
    ctx = gc.ctx
    if gc.delay == 0 and gc.damping == 0.0:
        return solve_case(ctx, s)
    bounds = algebraic_bounds(ctx.plant, ())
    pb = problem(gc, s, bounds)
    if _empty(pb):
        return FPSolution(status="infeasible", reason="requirements")
    res = solve_sip(pb, [ctx.plant], _oracle(gc), _start(gc, s, bounds))
    stable = res.ok and _stable(gc, res.x, ())
    if res.ok and not stable:
        # Gains meeting the conditions on the band leave the two-port unstable: hold its
        # poles inside the circle too.
        res = solve_sip(pb, [ctx.plant], _oracle(gc), res.x, pole_plants=[ctx.plant])
    if not res.ok:
        return FPSolution(
            status="infeasible",
            reason="nlp",
            nlp="slsqp",
            iterations=res.iterations,
            return_status=res.status,
        )
    return _solution(gc, s, res, [ctx.plant], res.rounds, stable=stable)


def _solve_general(
    gc: GeneralCase, s: float
) -> Generator[dict[str, Any], RobustCertificate, GeneralSolution]:
    """The case's solve; it yields each robust certificate it needs (the arguments of
    ``models.robust.robust_certificate``) and is sent the certificate."""
    nominal = _nominal(gc, s)
    box = gc.fp_box
    if not gc.box:
        return GeneralSolution(sol=nominal, nominal_objective=nominal.objective)
    j_nom = nominal.objective if nominal.status == "optimal" else math.nan
    if not box:
        # Only τ1, τ2 are uncertain: the FP two-port does not contain them.
        cert = None
        if nominal.status == "optimal":
            cert = yield certificate_request(nominal.kfp, nominal.bfp, nominal.g, gc)
        return GeneralSolution(
            sol=nominal,
            robust=cert,
            nominal_objective=j_nom,
            robustness_cost=1.0 if nominal.status == "optimal" else None,
        )
    ctx = gc.ctx
    bounds = algebraic_bounds(ctx.plant, box)
    pb = problem(gc, s, bounds)
    if _empty(pb):
        return GeneralSolution(
            sol=FPSolution(status="infeasible", reason="requirements"), nominal_objective=j_nom
        )
    oracle = _oracle(gc)
    x0 = nominal.gains if nominal.status == "optimal" else _start(gc, s, bounds)
    x0 = _clip(pb, x0)
    its = 0
    last_cert: Any = None
    reason = "robust_budget"
    for f in INFLATIONS:
        wide = inflate(ctx.plant, box, f, ctx.band.w_max)
        plist = [ctx.plant, *box_corners(ctx.plant, wide)]
        cuts: list[list[float]] | None = None
        x = x0
        for rnd in range(1, MAX_ROBUST_ROUNDS + 1):
            res = solve_sip(pb, plist, oracle, x, cuts=cuts)
            if not res.ok and rnd == 1 and x == x0:
                # A local search: from the engine's generic start instead of the nominal gains.
                res = solve_sip(pb, plist, oracle, _clip(pb, _start(gc, s, bounds)), cuts=cuts)
            stable: bool | None = None  # proven for res.x when True
            if res.ok:
                stable = _stable(gc, res.x, box)
                if not stable:
                    res = solve_sip(pb, plist, oracle, res.x, cuts=res.cuts, pole_plants=plist)
                    stable = None
            its += res.iterations
            if not res.ok:
                reason = "robust_nlp"
                break
            cert = yield certificate_request(*res.x, gc)
            last_cert = cert
            if cert.certified is True:
                sol = _solution(gc, s, res, plist, rnd, box, stable=stable)
                if sol.status != "optimal":
                    reason = sol.reason
                    break
                sol.iterations = its
                sol.return_status = (
                    f"certified on the box; the cuts used its plants widened x{f:g} about the "
                    f"nominal ({res.status})"
                )
                out = GeneralSolution(sol=sol, robust=cert, nominal_objective=j_nom, inflation=f)
                _cost(gc, s, out, pb, nominal)
                return out
            if cert.certified is None:
                reason = "robust_undecided"
                break  # more slack (a wider box in the cuts) lets the enclosures decide
            ce = cert.counterexample
            if ce is None:  # pragma: no cover - a false certificate comes with one
                reason = "robust_undecided"
                break
            # The counterexample plant, widened like the others about the nominal.
            p_ce = _widen(ctx.plant, {"mv": ce["mv"], "bv": ce["bv"], "te": ce["te"]}, f, wide)
            cuts = [*res.cuts, sorted({*_grid(pb), max(float(ce["w"]), pb.w_guide)})]
            plist.append(p_ce)
            x = res.x
            reason = "robust_budget"
        if reason == "robust_nlp":
            break
    sol = FPSolution(
        status="infeasible",
        reason=reason,
        nlp="slsqp",
        iterations=its,
        relaxed_bound=nominal.relaxed_bound,
    )
    return GeneralSolution(sol=sol, robust=last_cert, nominal_objective=j_nom)


def _stable(gc: GeneralCase, x: tuple[float, float, float], box: Box) -> bool:
    """The two-port proven stable at the gains (nominal plant and box)."""
    b = {n: (lo, hi) for n, lo, hi in box}
    return twoport_stable(*x, gc.ctx.plant, b, gc.delay, gc.damping) is True


def inflate(plant: Plant, box: Box, f: float, w_max: float) -> Box:
    """The box widened ``f`` times about the nominal plant, kept physical (Mv, Bv, Te > 0,
    π/Te above the band's top ``w_max``)."""
    out = []
    for n, lo, hi in box:
        c = float(getattr(plant, n))
        a, b = c - f * (c - lo), c + f * (hi - c)
        a = max(a, 0.5 * lo)
        if n == "te":
            b = min(b, max(hi, 0.99 * math.pi / w_max))
        out.append((n, a, b))
    return tuple(out)


def _widen(plant: Plant, values: dict[str, float], f: float, wide: Box) -> Plant:
    """A plant of the box moved ``f`` times as far from the nominal, within ``wide``."""
    kw: dict[str, Any] = {}
    for n, lo, hi in wide:
        c = float(getattr(plant, n))
        kw[n] = min(max(c + f * (values[n] - c), lo), hi)
    return replace(plant, **kw)


def _grid(pb: SipProblem) -> list[float]:
    return [float(v) for v in np.geomspace(pb.w_guide, pb.w_max, GRID0)]


def _clip(pb: SipProblem, x: tuple[float, float, float]) -> tuple[float, float, float]:
    b = pb.bounds
    k = min(max(x[0], pb.k_lo), 0.999 * b.kfp_max)
    bf = min(max(x[1], 0.5 * k * b.te - b.bv, pb.b_lo), 0.999 * b.bfp_max)
    g = min(max(x[2], pb.g_lo), pb.margin / (0.5 * k * b.te + bf), pb.g_hi)
    return k, bf, g


def _cost(
    gc: GeneralCase, s: float, out: GeneralSolution, pb: SipProblem, nominal: FPSolution
) -> None:
    """robustness_cost = J/J_nominal, and the interval that drives it."""
    if not math.isfinite(out.nominal_objective) or out.nominal_objective <= 0.0:
        return
    out.robustness_cost = out.sol.objective / out.nominal_objective
    ctx = gc.ctx
    costs: dict[str, float] = {}
    for name, lo, hi in gc.fp_box:
        one: Box = ((name, lo, hi),)
        b1 = algebraic_bounds(ctx.plant, one)
        p1 = problem(gc, s, b1)
        ends = [ctx.plant, *box_corners(ctx.plant, one)]
        r1 = solve_sip(p1, ends, _oracle(gc), _clip(p1, nominal.gains))
        if r1.ok:
            costs[name] = objective(ctx, s, *r1.x) / out.nominal_objective
    out.driver_costs = costs
    if costs:
        out.driver = max(costs, key=lambda k: (costs[k], k))


def box_of(uncertainty: Any) -> Box:
    """((name, min, max), ...) of an uncertainty option, in a fixed order."""
    if uncertainty is None:
        return ()
    out = []
    for n in ("mv", "bv", "tau1", "tau2", "te"):
        v = uncertainty.get(n) if isinstance(uncertainty, Mapping) else getattr(uncertainty, n)
        if v is not None:
            lo, hi = v
            out.append((n, float(lo), float(hi)))
    return tuple(out)


@fill()
def diagnose_general(gc: GeneralCase, s: float, gs: GeneralSolution) -> dict[str, Any]:
    """Why a case with delay, operator damping or a box has no certified gains, what to relax.

    Parameters
    ----------
    gc : GeneralCase
    %(s)s
    gs : GeneralSolution
        The infeasible outcome.

    Returns
    -------
    dict
        ``reason``, ``conflicts``, ``best``, ``relax``, ``message`` (the contract's Diagnosis).
    """
    band = gc.ctx.band
    reason = gs.sol.reason or "nlp"
    proof = gc.ctx.c1_proof() if gs.sol.nlp == "proof" else None
    if proof is not None:
        return proof.diagnosis()
    if reason == "requirements":
        return _requirements_diagnosis(gc, s)
    relax: list[str] = []
    conflicts = ["llewellyn", "gn_limit", "bfp_min", "bfp_max"]
    if gc.delay:
        relax.append(f"reduce plant.delay (now {gc.delay} samples in each direction)")
    relax.append(
        f"lower band.w_max (now {band.w_max:g} rad/s): no gains found certified on "
        f"[{band.w_min:g}, {band.w_max:g}] rad/s"
    )
    best: dict[str, Any] = {}
    if gc.box:
        conflicts.insert(0, "uncertainty")
        names = ", ".join(f"{n} [{lo:g}, {hi:g}]" for n, lo, hi in gc.fp_box) or "none"
        relax.insert(0, f"narrow the uncertainty intervals (of those FP depends on: {names})")
        if math.isfinite(gs.nominal_objective):
            best["nominal_objective"] = gs.nominal_objective
        rc = gs.robust
        if rc is not None and getattr(rc, "counterexample", None) is not None:
            ce = rc.counterexample
            best["counterexample"] = {
                k: ce[k] for k in ("mv", "bv", "te", "w", "condition", "value")
            }
    what = {
        "robust_budget": f"the box was not certified within {MAX_ROBUST_ROUNDS} rounds of "
        "cutting planes (each added a counterexample plant)",
        "robust_undecided": "the robust certificate could not decide the box within its budget "
        f"of {MAX_BOXES} boxes, even for gains tuned on a box {INFLATIONS[-1]:g} times wider",
        "robust_nlp": "the engine found no gains meeting Llewellyn's conditions on every plant "
        "of the box's corners and counterexamples (a local search: not a proof that none exist)",
        "certification": "the gains found were not certified by the exact certificate",
        "twoport": "the gains that meet Llewellyn's conditions leave a pole of the two-port "
        "itself on or outside the unit circle (or it could not be proven inside for every "
        "plant of the box): the coupling would oscillate whatever the terminations",
        "nlp": "the engine found no gains meeting Llewellyn's conditions on the band with this "
        "delay and operator damping (a local search: not a proof that none exist)",
    }.get(reason, "no certified gains were found")
    return {
        "reason": reason,
        "conflicts": conflicts,
        "best": best,
        "relax": relax,
        "message": f"no certified FP gains: {what}",
    }
