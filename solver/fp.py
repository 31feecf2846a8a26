"""Tuning of the Force-Position coupling: the exact, deterministic engine for one case.

Everything here works in the scale-free form of the problem: the Llewellyn conditions and
Gn_lim depend on (Kfp, Bfp, g) with g = Gn·Ad/Af, the objective on s = Af·keq/Ad. A
``Context`` holds what a sweep shares (plant, band, margin, weights, requirements); a case is
one s. The answer to a case is defined without reference to any algorithm:

    minimize J = w_c·s/Kfp + (w_n/Bv)/g + (w_b/Bv)·Bfp
    s.t. Gn ≤ margin·Gn_lim, Bfp ≥ Kfp·Te/2 − Bv, Kfp ≤ 4Mv/Te², Bfp ≤ Bv(1+δ)/(1−δ),
         the requirements, floors KFP_FLOOR, BFP_FLOOR, G_FLOOR and the ceiling G_CEIL,
         ψ_i(u) = p_i(u) − ε·p_i,abs(u) ≥ 0 for i = 1, 2, 3 and every u of the band,

with p_i Llewellyn's sign polynomials in u = tan²(ωTe/2) and ε = LLEWELLYN_EPS
(``models.llewellyn_poly``): ψ_i ≥ 0 proves C_i > 0 on the band with a relative margin ε. On a
band whose top is so near Nyquist that no gains reach that margin there, ε is smaller
(``infeasible.band_margin``).
When w_n = 0, g is not determined by J; a tie-break weight ``TIE_WEIGHT``·w_c on the free
motion picks the lightest (reported figures use the true weights).

How it is found (only the time depends on this): the relaxation without Llewellyn, in closed
form (``solver.relaxation``); if its minimizer meets Llewellyn it is the answer, else an active
set is predicted and Newton's method solves the KKT conditions on it (``solver.kkt``); the
multipliers' signs and an exact check of every constraint on the whole band confirm it or
change the active set; CasADi's SQP (then IPOPT) with exact cutting planes is the fallback.
The converged point then takes ``kkt.canonical``'s step (36-bit rounding, one Newton step;
16 bits and two steps on the flat active sets near Nyquist, where Newton fixes Kfp only to
~1e-9): the bits do not depend on the start. Gains are moved inside the algebraic bounds by 1e-12
relative, certified exactly (``models.llewellyn_certificate``) and w_c is the first root above
the band. Solved cases are memoized per thread, keyed on the request (context and s).
"""

from __future__ import annotations

import itertools
import math
import threading
from collections import OrderedDict
from collections.abc import Hashable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import models
from ..models import Plant
from ..models.llewellyn_poly import (
    DECIDE_KAPPA,
    llewellyn_certificate_minima,
    llewellyn_coefficients,
    polynomial_min_ratio,
)
from . import kkt, nlp
from ._llewellyn_jets_lean import JETS_1, JETS_G, JETS_X
from .infeasible import C1Proof, band_margin, prove_c1
from .options import Band, Requirements, Weights
from .relaxation import RelaxationResult, relax, relax_batch

__all__ = [
    "BFP_FLOOR",
    "G_CEIL",
    "G_FLOOR",
    "KFP_FLOOR",
    "LLEWELLYN_EPS",
    "Context",
    "FPSolution",
    "clear_cache",
    "figures",
    "relax_case",
    "relax_cases",
    "solve_case",
]

FloatArray = NDArray[np.float64]

#: Relative margin of the Llewellyn constraints: p_i ≥ ε·p_i,abs on the band. It sits 5
#: decades above the rounding bound of the certificate (64·2⁻⁵² ≈ 1.4e-14), so certified gains
#: are decided, and costs at most ~1e-8 of the objective (measured against ε = 1e-11).
LLEWELLYN_EPS = 1e-9
# Not factored: constants alike in shape only (a test's table has the same layout).
#: Lower bounds of the gains where no requirement sets one (N/m, N·s/m, m/(N·s)).
KFP_FLOOR = 1e-6
BFP_FLOOR = 1e-6
G_FLOOR = 1e-12
#: Upper bound of g (m/(N·s)).
G_CEIL = 1e6
#: Free-motion weight (relative to the contact weight) that breaks ties in g when w_n = 0.
TIE_WEIGHT = 1e-9
#: Relative tolerance of the checks of a Newton solution: multipliers ≥ −tol, margins ≥ −tol.
CHECK_TOL = 1e-9
#: Active-set changes tried on the Newton path before the SQP fallback.
MAX_ROUNDS = 6
#: Newton's relative step accepted as converged where its steps stall above 1e-12 (the
#: SQP's point polished, when the strict polish failed).
STALL_TOL = 1e-8
#: Cutting-plane rounds of the SQP fallback.
MAX_SQP_ROUNDS = 8
#: Relative step by which returned gains are moved inside the algebraic bounds, so that
#: the reported Gn, Gn_lim and bounds meet the constraints in any rounding of their own.
_INSIDE = 1e-12


@dataclass(frozen=True, eq=True)
class Context:
    """What the cases of a sweep share.

    Attributes
    ----------
    plant : models.Plant
    band : Band
    margin : float
        Gn ≤ margin·Gn_lim (dimensionless).
    weights : Weights
    requirements : Requirements
    """

    plant: Plant
    band: Band
    margin: float
    weights: Weights
    requirements: Requirements

    @property
    def kfp_max(self) -> float:
        """4·Mv/Te² (N/m), Eq. 42-44 (``models.kfp_max``)."""
        return models.kfp_max(self.plant)

    @property
    def bfp_max(self) -> float:
        """Bv·(1 + δ)/(1 − δ) (N·s/m), Eq. 43 (``models.bfp_max``)."""
        return models.bfp_max(self.plant)

    def k_lo(self, s: float) -> float:
        """Kfp lower bound from the contact requirement: 1/(1 + s/Kfp) ≥ r (N/m)."""
        r = self.requirements.contact_stiffness_ratio
        return KFP_FLOOR if r is None else max(KFP_FLOOR, s * r / (1.0 - r))

    def g_lo(self) -> float:
        """g lower bound from the damping requirement: 1/g + Bv ≤ d (m/(N·s))."""
        d = self.requirements.free_motion_damping
        if d is None:
            return G_FLOOR
        room = d - self.plant.bv
        return math.inf if room <= 0 else max(G_FLOOR, 1.0 / room)

    def consts(self) -> kkt.Consts:
        """The constants of the constraints (cached on the instance)."""
        c: kkt.Consts | None = self.__dict__.get("_consts")
        if c is None:
            p = self.plant
            t_lo = math.tan(0.5 * self.band.w_min * p.te)
            t_hi = math.tan(0.5 * self.band.w_max * p.te)
            a0 = -math.expm1(-p.bv * p.te / p.mv)
            c = kkt.Consts(
                a0=a0,
                r=1.0 / p.bv,
                te=p.te,
                bv=p.bv,
                margin=self.margin,
                kfp_max=self.kfp_max,
                bfp_max=self.bfp_max,
                u_lo=t_lo * t_lo,
                u_hi=t_hi * t_hi,
                eps=band_margin(a0, t_hi * t_hi, LLEWELLYN_EPS),
            )
            object.__setattr__(self, "_consts", c)
        return c

    def c1_proof(self) -> C1Proof | None:
        """``infeasible.prove_c1`` of this context (cached on the instance: it depends on the
        context alone, and the search and the diagnosis both ask)."""
        if self.requirements.free_motion_damping is None:
            return None  # the proof's own first answer, without a cache entry
        if "_c1_proof" not in self.__dict__:
            object.__setattr__(self, "_c1_proof", prove_c1(self))
        proof: C1Proof | None = self.__dict__["_c1_proof"]
        return proof

    def solve_weights(self) -> tuple[float, float, float]:
        """(w_c, w_n, w_b) the engine solves with (w_n tie-broken when 0)."""
        w = self.weights
        wn = w.free_motion if w.free_motion > 0.0 else TIE_WEIGHT * w.contact
        return w.contact, wn, w.damping

    def __hash__(self) -> int:
        # Hashing five nested dataclasses on every memo lookup showed in the profile.
        h: int | None = self.__dict__.get("_hash")
        if h is None:
            h = hash((self.plant, self.band, self.margin, self.weights, self.requirements))
            object.__setattr__(self, "_hash", h)
        return h

    def __getstate__(self) -> dict[str, Any]:
        # The cached hash is per process (hash(None) is by address): never pickle it.
        return {
            k: v for k, v in self.__dict__.items() if k not in ("_hash", "_consts", "_c1_proof")
        }

    def with_weights(self, weights: Weights, requirements: Requirements) -> Context:
        """The same context with other weights and requirements (for the diagnosis)."""
        return Context(self.plant, self.band, self.margin, weights, requirements)


@dataclass
class FPSolution:
    """One case's outcome in scale-free form.

    Attributes
    ----------
    status : str
        "optimal" or "infeasible".
    kfp, bfp, g : float
        Gains (N/m, N·s/m, m/(N·s)); NaN when infeasible.
    objective, relaxed_bound : float
        J at the gains and the relaxation's optimum (dimensionless).
    certified : bool
        Llewellyn's conditions are proven on the whole band.
    w_c : float or None
        First failing frequency up to π/Te (rad/s), None if none.
    minima : tuple of float
        C1, C2/gn, C3/gn minima on the band.
    method : str
        How the certificate was decided: "exact" (polynomial roots) or "grid" (not
        certified: the grid samples the first failure only).
    active : list of str
        Binding constraints, by their contract names.
    kinds : tuple of int
        The active set (``solver.kkt`` kinds) of the solution.
    z : tuple of float
        The KKT unknowns (gains, multipliers, tangency points) of the solution.
    iterations, rounds : int
        Newton (or SQP) iterations and active-set rounds spent.
    nlp : str
        What found the active set: "relaxation", "newton", "sqpmethod" or "ipopt"; "proof"
        for an infeasible case decided before any search (``solver.infeasible``).
    return_status : str
    reason : str
        Why a case is infeasible ("relaxation", "nlp", "certification", "requirements").
    cached : bool
        The case was solved before in this thread and its solution reused.
    """

    status: str
    kfp: float = math.nan
    bfp: float = math.nan
    g: float = math.nan
    objective: float = math.nan
    relaxed_bound: float = math.nan
    certified: bool = False
    w_c: float | None = None
    minima: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    method: str = "exact"
    active: list[str] = field(default_factory=list)
    kinds: tuple[int, ...] = ()
    z: tuple[float, ...] = ()
    iterations: int = 0
    rounds: int = 0
    nlp: str = "newton"
    return_status: str = ""
    reason: str = ""
    cached: bool = False

    @property
    def gains(self) -> tuple[float, float, float]:
        """(Kfp, Bfp, g)."""
        return self.kfp, self.bfp, self.g


# -- memo ----------------------------------------------------------------------------------
_local = threading.local()

#: Solved cases remembered per thread (the answer is a function of the context and s only).
MEMO_SIZE = 4096


def _memo() -> OrderedDict[tuple[Context, float], FPSolution]:
    m: OrderedDict[tuple[Context, float], FPSolution] | None = getattr(_local, "memo", None)
    if m is None:
        m = _local.memo = OrderedDict()
    return m


def clear_cache() -> None:
    """Forget this thread's solved cases (the built solvers stay).

    Results never depend on them; only the time a solve takes does.
    """
    _local.__dict__.pop("memo", None)
    _local.__dict__.pop("families", None)


def _families() -> OrderedDict[Hashable, tuple[FPSolution, ...]]:
    """Solved families (``batch.solve_family``) of this thread, by their cases and path."""
    m: OrderedDict[Hashable, tuple[FPSolution, ...]] | None = getattr(_local, "families", None)
    if m is None:
        m = _local.families = OrderedDict()
    return m


def remember_family(key: Hashable, sols: tuple[FPSolution, ...]) -> None:
    """Put a solved family in this thread's memo of families (at most ``MEMO_SIZE`` cases in
    all, the oldest families forgotten first)."""
    m = _families()
    m[key] = sols
    total = sum(len(v) for v in m.values())
    while total > MEMO_SIZE and len(m) > 1:
        total -= len(m.popitem(last=False)[1])


def remember(ctx: Context, s: float, sol: FPSolution) -> None:
    """Put a solved case in this thread's memo (a batch's results serve later single tunes)."""
    if sol.status != "optimal":
        return
    m = _memo()
    m[(ctx, s)] = sol
    if len(m) > MEMO_SIZE:
        m.popitem(last=False)


# -- figures ---------------------------------------------------------------------------------
def figures(s: float, kfp: float, bfp: float, g: float, bv: float) -> dict[str, Any]:
    """The contract's transparency figures of FP gains (Eq. 27, 30), objective aside.

    Parameters
    ----------
    s : float
        Af·keq/Ad (N/m).
    kfp, bfp, g : float
        Gains (N/m, N·s/m) and g = Gn·Ad/Af (m/(N·s)).
    bv : float
        Master viscosity (N·s/m).

    Returns
    -------
    dict
        contact_error, free_motion_error, damping_error (dimensionless),
        contact_stiffness_ratio (dimensionless), free_motion_damping (N·s/m).
    """
    e_c = s / kfp
    return {
        "contact_error": e_c,
        "free_motion_error": 1.0 / (g * bv),
        "damping_error": bfp / bv,
        "contact_stiffness_ratio": 1.0 / (1.0 + e_c),
        "free_motion_damping": 1.0 / g + bv,
    }


def objective(ctx: Context, s: float, kfp: float, bfp: float, g: float) -> float:
    """J with the context's (true) weights (dimensionless)."""
    w = ctx.weights
    bv = ctx.plant.bv
    return w.contact * s / kfp + w.free_motion / (g * bv) + w.damping * bfp / bv


# -- the relaxation ------------------------------------------------------------------------------
def relax_case(ctx: Context, s: float) -> RelaxationResult:
    """The convex relaxation of case ``s`` = Af·keq/Ad (N/m), with the engine's weights."""
    c = ctx.consts()
    wc, wn, wb = ctx.solve_weights()
    return relax(
        wc * s,
        wn / c.bv,
        wb / c.bv,
        c.margin,
        c.te,
        c.bv,
        c.kfp_max,
        c.bfp_max,
        ctx.k_lo(s),
        BFP_FLOOR,
        ctx.g_lo(),
        G_CEIL,
    )


def relax_cases(ctxs: list[Context], s: list[float]) -> list[RelaxationResult]:
    """``relax_case`` of many cases of contexts sharing plant, band and margin, at once."""
    ctx = ctxs[0]
    c = ctx.consts()
    one = all(x is ctx for x in ctxs)  # a sweep: one context
    w = np.array([x.solve_weights() for x in ([ctx] if one else ctxs)]).reshape(-1, 3)
    ss = np.array(s, dtype=np.float64)
    rb = relax_batch(
        w[:, 0] * ss,
        w[:, 1] / c.bv,
        w[:, 2] / c.bv,
        c.margin,
        c.te,
        c.bv,
        c.kfp_max,
        c.bfp_max,
        np.array([x.k_lo(v) for x, v in zip(ctxs, s, strict=True)]),
        BFP_FLOOR,
        ctx.g_lo() if one else np.array([x.g_lo() for x in ctxs]),
        G_CEIL,
    )
    cols = (rb.value.tolist(), rb.kfp.tolist(), rb.bfp.tolist(), rb.g.tolist())
    return [
        RelaxationResult(st, v, k, b, g, ba, ga, ka)
        for st, v, k, b, g, ba, ga, ka in zip(
            rb.status, *cols, rb.bfp_at, rb.g_at, rb.kfp_at, strict=True
        )
    ]


def case_data(ctx: Context, s: float, j0: float) -> kkt.CaseData:
    """The per-case data of the KKT system (weights in the engine's units, bounds)."""
    bv = ctx.plant.bv
    wc, wn, wb = ctx.solve_weights()
    return kkt.CaseData(
        cs=wc * s,
        wn=wn / bv,
        wb=wb / bv,
        j0=j0,
        k_lo=ctx.k_lo(s),
        b_lo=BFP_FLOOR,
        g_lo=ctx.g_lo(),
        g_hi=G_CEIL,
    )


def relaxation_kinds(rr: RelaxationResult, ctx: Context) -> tuple[int, ...]:
    """The active set of the relaxation's minimizer (kkt kinds)."""
    kinds = {"g_hi": [kkt.G_HI], "gn_limit": [kkt.GN_LIMIT]}.get(rr.g_at, [kkt.GN_LIMIT, kkt.G_HI])
    kinds += {"bfp_min": [kkt.BFP_MIN], "floor": [kkt.BFP_LO]}.get(
        rr.bfp_at, [kkt.BFP_MIN, kkt.BFP_LO]
    )
    if rr.kfp_at == "k_lo":
        kinds.append(kkt.KFP_LO)
    elif rr.kfp_at == "k_hi":
        k, b, g = rr.kfp, rr.bfp, rr.g
        # Which bound stopped Kfp: kfp_max, Bfp reaching bfp_max, or g reaching g_lo.
        if k >= ctx.kfp_max * (1.0 - 1e-12):
            kinds.append(kkt.KFP_MAX)
        elif b >= ctx.bfp_max * (1.0 - 1e-12):
            kinds.append(kkt.BFP_MAX)
        elif g <= ctx.g_lo() * (1.0 + 1e-12):
            kinds.append(kkt.G_LO)
    return tuple(kinds)


# -- checks of a candidate -------------------------------------------------------------------
_PSI_NAMES = (("q1", "q1_abs"), ("q2", "q2_abs"), ("r3", "r3_abs"))


def _psi(co: dict[str, list[float]], eps: float, i: int) -> tuple[list[float], list[float]]:
    """(coefficients, magnitudes) of ψ_i = p_i − ε·p_i,abs (i = 0, 1, 2 for C1, C2, C3) from
    ``llewellyn_coefficients``' output."""
    name, name_abs = _PSI_NAMES[i]
    pa = co[name_abs]
    return [x - eps * y for x, y in zip(co[name], pa, strict=True)], pa


def worst_llewellyn(
    c: kkt.Consts, kfp: float, bfp: float, g: float, prefer_c3: bool = False
) -> tuple[float, int, float]:
    """(ratio, kind, v): the smallest ψ_i/p_i,abs on the band, as a constraint kind at v.

    With ``prefer_c3``, C3 is chosen whenever it is violated: where exactly one of C1, C2
    vanishes C3 is negative, so C3 is the one that binds at an optimum (generically).
    """
    best = (math.inf, kkt.TOP[2], c.u_hi)
    co = llewellyn_coefficients(c.a0, c.r, bfp, 0.5 * kfp * c.te, g)
    c3 = None
    if prefer_c3:
        c3 = r, u = polynomial_min_ratio(*_psi(co, c.eps, 2), c.u_lo, c.u_hi)
        if r < 0.0:
            kind = kkt.TOP[2] if u >= c.u_hi else (kkt.BOTTOM[2] if u <= c.u_lo else kkt.TANGENT[2])
            return r, kind, u
    for i in range(3):
        r, u = (
            c3
            if i == 2 and c3 is not None
            else polynomial_min_ratio(*_psi(co, c.eps, i), c.u_lo, c.u_hi)
        )
        if r < best[0]:
            if u >= c.u_hi:
                kind = kkt.TOP[i]
            elif u <= c.u_lo:
                kind = kkt.BOTTOM[i]
            else:
                kind = kkt.TANGENT[i]
            best = (r, kind, u)
    return best


def algebraic_margins(
    c: kkt.Consts, d: kkt.CaseData, kfp: Any, bfp: Any, g: Any
) -> tuple[Any, ...]:
    """The relative margins of the algebraic constraints, in ``kkt.ALGEBRAIC``'s order
    (floats, or arrays of a batch: the same operations)."""
    h = 0.5 * c.te * kfp
    return (
        (c.margin - g * (h + bfp)) / c.margin,
        (bfp + c.bv - h) / (bfp + c.bv + h),
        (c.kfp_max - kfp) / c.kfp_max,
        (kfp - d.k_lo) / kfp,
        (c.bfp_max - bfp) / c.bfp_max,
        (bfp - d.b_lo) / bfp,
        (g - d.g_lo) / g,
        (d.g_hi - g) / d.g_hi,
    )


def _algebraic_worst(
    c: kkt.Consts, d: kkt.CaseData, kfp: float, bfp: float, g: float
) -> tuple[float, int]:
    """(relative value, kind) of the most violated algebraic constraint."""
    vals = algebraic_margins(c, d, kfp, bfp, g)
    j = 0
    for i in range(1, 8):  # min(range(8), key=vals.__getitem__): the first smallest
        if vals[i] < vals[j]:
            j = i
    return vals[j], kkt.ALGEBRAIC[j]


def _multipliers(
    z: list[float],
    kinds: tuple[int, ...],
    c: kkt.Consts,
    d: kkt.CaseData,
    known: tuple[int, tuple[float, float, float]] | None = None,
) -> list[float]:
    """Each active constraint's multiplier times |∇c|/|∇J| (sign-meaningful, scale-free).

    ``known``: (j, ∇c_j at z) where the caller already has that gradient (the same bits).
    """
    k, b, g = z[0], z[1], z[2]
    gj = (d.cs / (k * k) / d.j0, d.wb / d.j0, d.wn / (g * g) / d.j0)
    nj = math.sqrt(sum(x * x for x in gj)) or 1.0
    tang = [j for j, kind in enumerate(kinds) if kind in kkt.TANGENT]
    pos = {j: 3 + len(kinds) + i for i, j in enumerate(tang)}
    out = []
    for j, kind in enumerate(kinds):
        v = z[pos[j]] if j in pos else 0.0
        if known is not None and known[0] == j:
            grad = known[1]
        else:
            grad = kkt.constraint_gradient(kind, k, b, g, v, c, d)
        ng = math.sqrt(sum(x * x * y * y for x, y in zip(grad, (k, b, g), strict=True)))
        out.append(z[3 + j] * ng / nj)
    return out


# -- the Newton path ---------------------------------------------------------------------------
@dataclass
class _Attempt:
    z: list[float]
    kinds: tuple[int, ...]
    iterations: int
    rounds: int


def _assemble(
    x: tuple[float, float, float], kinds: tuple[int, ...], vs: dict[int, float]
) -> list[float]:
    """z at gains x: zero multipliers (Newton's first step estimates them), tangency points."""
    tang = [vs[j] for j, kind in enumerate(kinds) if kind in kkt.TANGENT]
    return [x[0], x[1], x[2], *([0.0] * len(kinds)), *tang]


def _split(z: list[float], kinds: tuple[int, ...]) -> dict[int, float]:
    tang = [j for j, kind in enumerate(kinds) if kind in kkt.TANGENT]
    return {j: z[3 + len(kinds) + i] for i, j in enumerate(tang)}


def active_set_newton(
    x0: tuple[float, float, float],
    kinds: tuple[int, ...],
    vs: dict[int, float],
    c: kkt.Consts,
    d: kkt.CaseData,
    z0: list[float] | None = None,
    max_rounds: int = MAX_ROUNDS,
    converged: bool = False,
    iterations: int = 0,
    tol: float = 1e-12,
    seen: tuple[float, list[Any]] | None = None,
    known: tuple[int, tuple[float, float, float]] | None = None,
) -> _Attempt | None:
    """Newton on an active set, then fix it: drop a negative multiplier, add a violation.

    With ``converged``, z0 is already a KKT point of ``kinds`` (``_reduced_newton``'s): it is
    only checked. ``tol`` is Newton's relative step at convergence. ``seen`` goes to the first
    round's ``kkt.newton``; ``known`` to the first round's multipliers (a gradient at z0).
    Returns the converged, checked KKT point, or None (the caller falls back to the SQP).
    """
    z = _assemble(x0, kinds, vs) if z0 is None else list(z0)
    fresh = z0 is None
    for rounds in range(1, max_rounds + 1):
        if converged and rounds == 1:
            ok = True
        else:
            z, ok, its = kkt.newton(
                z,
                kinds,
                c,
                d,
                iterations=40,
                damp=0.5,
                count=True,
                ls_mu=fresh,
                tol=tol,
                seen=seen if rounds == 1 else None,
            )
            iterations += its
        if not ok or not all(map(math.isfinite, z)) or min(z[0], z[1], z[2]) <= 0.0:
            return None
        k, b, g = z[0], z[1], z[2]
        mus = _multipliers(z, kinds, c, d, known if converged and rounds == 1 else None)
        vs = _split(z, kinds)
        if mus:
            j = min(range(len(mus)), key=lambda i: mus[i])
            if mus[j] < -CHECK_TOL:
                kinds, vs, mus = _drop(kinds, vs, mus, j)
                z = _assemble((k, b, g), kinds, vs)
                fresh = True
                continue
        ra, ka = _algebraic_worst(c, d, k, b, g)
        rl, kl, vl = worst_llewellyn(c, k, b, g, prefer_c3=True)
        if ra >= -CHECK_TOL and rl >= -CHECK_TOL:
            return _Attempt(z, kinds, iterations, rounds)
        add, v = (ka, 0.0) if ra < rl else (kl, vl)
        # The same condition violated elsewhere (a tangency moved to the band's end, say)
        # replaces its earlier location; another condition at the same end gives way too
        # (C3 ∝ a·b − g·x² < 0 wherever exactly one of C1, C2 vanishes: they cannot both bind).
        for j in reversed(
            [j for j, kk in enumerate(kinds) if kk in _same_condition(add) + _same_end(add)]
        ):
            kinds, vs, mus = _drop(kinds, vs, mus, j)
        if len(kinds) >= 3:
            # Three constraints already fix the gains: the least bound of them gives way.
            j = min(range(len(kinds)), key=lambda i: mus[i] if i < len(mus) else math.inf)
            kinds, vs, mus = _drop(kinds, vs, mus, j)
        kinds = (*kinds, add)
        if add in kkt.TANGENT:
            vs[len(kinds) - 1] = v
        z = _assemble((k, b, g), kinds, vs)
        fresh = True
    return None


def _drop(
    kinds: tuple[int, ...], vs: dict[int, float], mus: list[float], j: int
) -> tuple[tuple[int, ...], dict[int, float], list[float]]:
    """Remove the j-th active constraint (and its tangency point and multiplier)."""
    vs2 = {(i if i < j else i - 1): v for i, v in vs.items() if i != j}
    return kinds[:j] + kinds[j + 1 :], vs2, mus[:j] + mus[j + 1 :]


def _same_end(kind: int) -> tuple[int, ...]:
    """The Llewellyn kinds at the same end of the band as ``kind`` (none for the others)."""
    if kind in kkt.TOP:
        return kkt.TOP
    if kind in kkt.BOTTOM:
        return kkt.BOTTOM
    return ()


def _same_condition(kind: int) -> tuple[int, ...]:
    """The kinds of the same Llewellyn condition (top, bottom, tangent), or ``(kind,)``."""
    if kind < kkt.TOP[0]:
        return (kind,)
    i = (kind - kkt.TOP[0]) % 3
    return (kkt.TOP[i], kkt.BOTTOM[i], kkt.TANGENT[i])


def _on_manifold(
    c: kkt.Consts, kfp: float, b0: float, kind: int, v: float
) -> tuple[float, float] | None:
    """(Bfp, dBfp/dKfp) where ψ of ``kind`` vanishes with Gn at its limit, g = margin/(h + Bfp).

    Newton's method in ln Bfp from ``b0`` (steps at most a factor e²); the slope along the
    curve ψ = 0 comes from implicit differentiation at the root.
    """
    jet = JETS_1[(kind - kkt.TOP[0]) % 3]
    a0, r, eps, m = c.a0, c.r, c.eps, c.margin
    h2 = 0.5 * c.te
    h = h2 * kfp
    lb = math.log(b0)
    for _ in range(30):
        b = math.exp(lb)
        hb = h + b
        gb = -m / (hb * hb)  # ∂g/∂Bfp; ∂g/∂Kfp = h2·gb
        o = jet(a0, r, b, h, m / hb, v, eps)
        db = o[1] + o[3] * gb
        slope = db * b
        if not (slope != 0.0 and math.isfinite(slope) and math.isfinite(o[0])):
            return None
        step = max(min(-o[0] / slope, 2.0), -2.0)
        lb += step
        if abs(step) < 1e-10:
            dk = h2 * (o[2] + o[3] * gb)
            return math.exp(lb), -dk / db
    return None


def _reduced_newton(
    c: kkt.Consts, d: kkt.CaseData, kind: int, u: float, k: float, b: float
) -> tuple[list[float], int, tuple[float, float, float]] | None:
    """Newton on {Gn at its limit, ψ of ``kind`` = 0 at u}, with g = margin/(h + Bfp) eliminated.

    Two unknowns (Kfp, Bfp) and one multiplier: a 3×3 KKT system per step, from one jet of
    ψ (chain rule through g). The same KKT point as ``kkt.newton`` on the full system, at a
    quarter of the cost; returns the full z = (Kfp, Bfp, g, μ_gn, μ_ψ), the steps taken, and
    ∇ψ at z (``kkt.constraint_gradient``'s bits: the multipliers' check needs it next). None
    where it does not converge in 40 steps, or freezes as ``kkt.COLLAPSE_STEPS`` says (a gain
    below its floor halved by the damping, Newton's step for it unchanged).
    """
    i = (kind - kkt.TOP[0]) % 3
    jet = JETS_X[i]
    a0, r, eps = c.a0, c.r, c.eps
    cs, wn, wb = d.cs, d.wn, d.wb
    h2 = 0.5 * c.te
    m = c.margin
    inv = 1.0 / d.j0
    mu = 0.0
    frozen = kkt.Frozen()  # kkt.newton's stop of a frozen collapse, the same
    for it in range(1, 41):
        h = h2 * k
        hb = h + b
        g = m / hb
        o = jet(a0, r, b, h, g, u, eps)
        gb = -m / (hb * hb)  # ∂g/∂Bfp; ∂g/∂Kfp = h2·gb
        gbb = 2.0 * m / (hb * hb * hb)  # ∂²g/∂Bfp²; ∂²g/∂Bfp∂Kfp = h2·gbb, ∂²/∂Kfp² = h2²·gbb
        gk = h2 * gb
        psi = o[0]
        pb = o[1] + o[3] * gb
        pk = h2 * o[2] + o[3] * gk
        pbb = o[5] + 2.0 * o[7] * gb + o[12] * gb * gb + o[3] * gbb
        pbk = h2 * o[6] + o[7] * gk + h2 * o[10] * gb + o[12] * gb * gk + o[3] * h2 * gbb
        pkk = h2 * h2 * o[9] + 2.0 * h2 * o[10] * gk + o[12] * gk * gk + o[3] * h2 * h2 * gbb
        jk = (-cs / (k * k) + wn * h2 / m) * inv
        jb = (wn / m + wb) * inv
        jkk = 2.0 * cs / (k * k * k) * inv
        if it == 1:
            mu = jb / pb if pb != 0.0 else 0.0
        # [[Lkk, Lkb, −pk], [Lkb, Lbb, −pb], [pk, pb, 0]]·(dk, db, dμ) = −(rk, rb, ψ)
        lkk, lkb, lbb = jkk - mu * pkk, -mu * pbk, -mu * pbb
        rk, rb = jk - mu * pk, jb - mu * pb
        a = (
            (lkk, lkb, -pk, -rk),
            (lkb, lbb, -pb, -rb),
            (pk, pb, 0.0, -psi),
        )
        sol = _solve3(a)
        if sol is None:
            return None
        dk, db, dmu = sol
        worst = max(abs(dk) / k, abs(db) / b)
        if not math.isfinite(worst):
            return None
        if worst > 0.5:
            wi, raw, x = (0, dk, k) if abs(dk) / k >= abs(db) / b else (1, db, b)
            if frozen.step(raw < -x and x < (d.k_lo, d.b_lo)[wi], wi, raw):
                return None  # frozen below the gain's floor: no KKT point here
            f = 0.5 / worst
            dk, db, dmu = dk * f, db * f, dmu * f
        else:
            frozen.step(False)
        k, b, mu = k + dk, b + db, mu + dmu
        if k <= 0.0 or b <= 0.0:
            return None
        if worst <= 1e-12:
            break
    else:
        return None
    h = h2 * k
    g = m / (h + b)
    # The full system's multipliers: its ∂/∂g and ∂/∂Bfp rows (the ∂/∂Kfp row then holds).
    o = JETS_1[i](c.a0, c.r, b, h, g, u, c.eps)
    # −wn/g²/j0 + μ_gn·(h + b) − μ_ψ·ψ_g = 0,  wb/j0 + μ_gn·g − μ_ψ·ψ_b = 0
    a11, a12, r1 = h + b, -o[3], d.wn / (g * g) * inv
    a21, a22, r2 = g, -o[1], -d.wb * inv
    det = a11 * a22 - a12 * a21
    if det == 0.0 or not math.isfinite(det):
        return None
    mu_gn = (r1 * a22 - a12 * r2) / det
    mu_psi = (a11 * r2 - a21 * r1) / det
    return [k, b, g, mu_gn, mu_psi], it, (h2 * o[2], o[1], o[3])


def _damped_newton(
    c: kkt.Consts,
    d: kkt.CaseData,
    k0: float,
    tol: float = 1e-12,
    record: list[Any] | None = None,
    replay: list[Any] | None = None,
) -> _Attempt | None:
    """Newton on {Bfp at Bfp_max, ψ_3 = 0 at the band's top}: bands close to Nyquist.

    There C1 and C3 fail at the top unless Bfp is at its bound and g is small; the optimum
    then has Bfp_max and ψ_3 at u_hi active (Gn_lim is slack), a set the relaxation does not
    predict. The start: the relaxation's Kfp, Bfp_max, and the g where ψ_3(u_hi) vanishes
    (Newton in ln g from Gn's limit). None where that g does not exist (ψ_3 already holds
    at Gn's limit, or nowhere).

    The retry at ``tol = STALL_TOL`` takes the strict run's first Newton steps again up to
    where they fell within STALL_TOL: the strict run (1e-12) fills ``record`` with that point
    (``kkt.newton``'s ``seen``), and the retry given it as ``replay`` starts there (an empty
    ``replay``: the steps never did, so the retry's first Newton fails as well).
    """
    k = min(max(k0, d.k_lo), c.kfp_max)
    b = c.bfp_max
    h = 0.5 * c.te * k
    g_hi = min(c.margin / (h + b), d.g_hi)
    if g_hi <= d.g_lo or not (JETS_G[2](c.a0, c.r, b, h, g_hi, c.u_hi, c.eps)[0] < 0.0):
        return None
    lg, lo = math.log(g_hi), math.log(d.g_lo)
    for _ in range(60):
        g = math.exp(lg)
        o = JETS_G[2](c.a0, c.r, b, h, g, c.u_hi, c.eps)
        slope = o[3] * g
        if not (slope != 0.0 and math.isfinite(slope) and math.isfinite(o[0])):
            return None
        step = max(min(-o[0] / slope, 2.0), -2.0)
        lg = max(lg + step, lo)
        if abs(step) < 1e-10:
            break
    else:
        return None
    x = (k, b, math.exp(lg))
    kinds = (kkt.BFP_MAX, kkt.TOP[2])
    if replay is not None:
        if not replay:
            return None
        z0, its = replay[0]
        return active_set_newton(x, kinds, {}, c, d, z0=z0, converged=True, iterations=its, tol=tol)
    seen = None if record is None else (STALL_TOL, record)
    return active_set_newton(x, kinds, {}, c, d, tol=tol, seen=seen)


def _high_damping_newton(
    c: kkt.Consts,
    d: kkt.CaseData,
    x0: tuple[float, float, float],
    kinds: tuple[int, ...],
    vs: dict[int, float],
) -> _Attempt | None:
    """The predicted {Gn_lim, ψ at an end} again, from the curve's root at high Bfp.

    On bands up to half Nyquist ψ = 0 with Gn at its limit has two roots in Bfp at the
    relaxation's Kfp; the start from the relaxation's Bfp finds the low one, from which Newton
    does not converge, and the optimum lies near the high one (Bfp ≈ 0.9·Bfp_max).
    """
    kind = kinds[1]
    u = c.u_hi if kind in kkt.TOP else (c.u_lo if kind in kkt.BOTTOM else None)
    if u is None:
        return None
    first = _on_manifold(c, x0[0], 0.5 * c.bfp_max, kind, u)
    if first is None or not b_ok(c, x0[0], first[0]):
        return None
    red = _reduced_newton(c, d, kind, u, x0[0], first[0])
    if red is None:
        return None
    return active_set_newton(
        x0, kinds, vs, c, d, z0=red[0], converged=True, iterations=red[1], known=(1, red[2])
    )


def _solve3(a: tuple[tuple[float, ...], ...]) -> tuple[float, float, float] | None:
    """Solve a 3×3 system given as rows [A | rhs] by elimination with partial pivoting."""
    # Unrolled (the reduced Newton solves one per step): the pivot is the first row of the
    # largest |entry| (NaN never wins), then the same eliminations in the same order.
    r0, r1, r2 = a
    p, best = 0, abs(r0[0])
    if abs(r1[0]) > best:
        p, best = 1, abs(r1[0])
    if abs(r2[0]) > best:
        p = 2
    if p == 1:
        r0, r1 = r1, r0
    elif p == 2:
        r0, r2 = r2, r0
    if r0[0] == 0.0:
        return None
    a00, a01, a02, a03 = r0
    b0, b1, b2, b3 = r1
    f = b0 / a00
    b1, b2, b3 = b1 - f * a01, b2 - f * a02, b3 - f * a03
    c0, c1, c2, c3 = r2
    f = c0 / a00
    c1, c2, c3 = c1 - f * a01, c2 - f * a02, c3 - f * a03
    if abs(c1) > abs(b1):
        b1, b2, b3, c1, c2, c3 = c1, c2, c3, b1, b2, b3
    if b1 == 0.0:
        return None
    f = c1 / b1
    c2, c3 = c2 - f * b2, c3 - f * b3
    if c2 == 0.0:
        return None
    x3 = c3 / c2
    x2 = (b3 - b2 * x3) / b1
    x1 = (a03 - a01 * x2 - a02 * x3) / a00
    return x1, x2, x3


def predicted(
    rr: RelaxationResult, ctx: Context, c: kkt.Consts, d: kkt.CaseData
) -> tuple[tuple[float, float, float], tuple[int, ...], dict[int, float], bool]:
    """Start and active set for a cold case: the relaxation's, plus its worst violation.

    Returns (x0, kinds, tangency points, llewellyn_ok): when the relaxation's minimizer meets
    Llewellyn's conditions it is the answer (llewellyn_ok True). Otherwise Gn_lim stays active
    and the worst violated margin joins it. The start is then put on both: at the relaxation's
    Kfp, the Bfp where that margin vanishes (``_on_manifold``); along that curve J is
    ≈ cs/Kfp + α·Kfp + const with α = (w_n/margin)(Te/2 + β) + w_b·β, β its slope, so
    Kfp = √(cs/α) is the predicted optimum (the relaxation's, √(cs·margin/(w_n·Te/2)), with
    the damping Llewellyn needs), and Bfp follows on the curve. Newton then takes ~3 steps.
    """
    x = (float(rr.kfp), float(rr.bfp), float(rr.g))
    kinds = relaxation_kinds(rr, ctx)
    ratio, kind, v = worst_llewellyn(c, *x, prefer_c3=True)
    if ratio >= 0.0:
        return x, kinds, {}, True
    keep = tuple(kk for kk in kinds if kk in (kkt.GN_LIMIT, kkt.G_HI, kkt.KFP_LO, kkt.G_LO))
    kinds = (*keep, kind)
    vs = {len(kinds) - 1: v} if kind in kkt.TANGENT else {}
    if kkt.GN_LIMIT in kinds:
        u = c.u_hi if kind in kkt.TOP else (c.u_lo if kind in kkt.BOTTOM else v)
        k0 = x[0]
        first = _on_manifold(c, k0, max(1.0, x[1]), kind, u)
        if first is not None and b_ok(c, k0, first[0]):
            b0, beta = first
            x = (k0, b0, c.margin / (0.5 * c.te * k0 + b0))
            alpha = d.wn / c.margin * (0.5 * c.te + beta) + d.wb * beta
            if kkt.KFP_LO not in kinds and alpha > 0.0 and d.cs > 0.0:
                k1 = min(max(math.sqrt(d.cs / alpha), 0.25 * k0, d.k_lo), 4.0 * k0, c.kfp_max)
                b1 = b0 + beta * (k1 - k0)  # along the curve's tangent; Newton corrects it
                if b1 > 0.0 and b_ok(c, k1, b1):
                    x = (k1, b1, c.margin / (0.5 * c.te * k1 + b1))
    return x, kinds, vs, False


def b_ok(c: kkt.Consts, kfp: float, bfp: float) -> bool:
    """Bfp within Table 2's bounds for Kfp."""
    return 0.5 * c.te * kfp - c.bv <= bfp <= c.bfp_max


# -- the SQP fallback --------------------------------------------------------------------------
def _sqp(
    ctx: Context, s: float, d: kkt.CaseData, c: kkt.Consts
) -> tuple[_Attempt | None, str, str, int]:
    """CasADi's SQP (then IPOPT) with exact cutting planes; its active set, polished."""
    p = ctx.plant
    lbx = [math.log(d.k_lo), math.log(d.b_lo), math.log(d.g_lo)]
    ubx = [math.log(c.kfp_max), math.log(c.bfp_max), math.log(d.g_hi)]
    y0 = _generic_start(ctx, s, d, c)
    us = [c.u_hi, c.u_lo, *np.geomspace(c.u_lo, c.u_hi, 6)[1:-1].tolist()]
    engine, status = "sqpmethod", ""
    iterations = 0
    for _round in range(MAX_SQP_ROUNDS):
        k = nlp.slot_size(len(us))
        slots = (us + [c.u_hi] * k)[:k]
        if len(us) > k:
            slots = [c.u_hi, c.u_lo, *us[-(k - 2) :]]
        pv = [d.cs, d.wn, d.wb, d.j0, c.margin, p.te, p.bv, c.a0, c.r, c.eps, *slots]
        args = {
            "p": pv,
            "lbx": lbx,
            "ubx": ubx,
            "lbg": [-math.inf, -math.inf] + [0.0] * (3 * k),
            "ubg": [0.0, 0.0] + [math.inf] * (3 * k),
        }
        sv = nlp.solvers(k)
        r = _call(sv.sqp, x0=y0, **args)
        st = sv.sqp.stats()
        iterations += int(st.get("iter_count", 0))
        engine, status = "sqpmethod", str(st.get("return_status", ""))
        if not st.get("success", False):
            r = _call(sv.ipopt, x0=_generic_start(ctx, s, d, c), **args)
            st = sv.ipopt.stats()
            iterations += int(st.get("iter_count", 0))
            engine, status = "ipopt", str(st.get("return_status", ""))
            if not st.get("success", False):
                return None, engine, status, iterations
        y = [float(v) for v in r["x"].nonzeros()]
        x = (math.exp(y[0]), math.exp(y[1]), math.exp(y[2]))
        ratio, _, v = worst_llewellyn(c, *x)
        if ratio < -CHECK_TOL and not any(abs(v - u) <= 1e-12 * v for u in us):
            us.append(v)
            y0 = y
            continue
        kinds, vs = _sqp_kinds(r, y, lbx, ubx, slots, k, c)
        att = _polish(x, kinds, vs, c, d)
        if att is None:
            # Where the KKT point fixes a gain only to the rounding of its evaluation (Kfp
            # of {Bfp_max, C3 at the top} near Nyquist: J is flat in it), Newton's steps stall
            # at that level above 1e-12; accepted at STALL_TOL (the checks and the exact
            # certificate decide as everywhere). Only a search that failed comes here.
            att = _polish(x, kinds, vs, c, d, tol=STALL_TOL)
        if att is not None:
            att.iterations += iterations
        return att, engine, status, iterations
    return None, engine, status, iterations


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
def _polish(
    x: tuple[float, float, float],
    kinds: tuple[int, ...],
    vs: dict[int, float],
    c: kkt.Consts,
    d: kkt.CaseData,
    tol: float = 1e-12,
) -> _Attempt | None:
    """Newton from the NLP's point on its active set, else on its subsets (largest first).

    The multipliers' threshold can call active a constraint that is only satisfied with
    equality: on a band close to Nyquist, ψ_1, ψ_2 and ψ_3 all vanish at the top with Bfp at
    Bfp_max, four constraints on three gains, and Newton on all four diverges. The first
    subset whose KKT point passes ``active_set_newton``'s checks (multipliers' signs, every
    constraint on the whole band) is the answer; the order is fixed, so it depends on the case.
    """
    att = active_set_newton(x, kinds, vs, c, d, tol=tol)
    if att is not None or len(kinds) < 2:
        return att
    for n in range(min(len(kinds) - 1, 3), 0, -1):
        for sub in itertools.combinations(range(len(kinds)), n):
            sk = tuple(kinds[j] for j in sub)
            svs = {i: vs[j] for i, j in enumerate(sub) if j in vs}
            att = active_set_newton(x, sk, svs, c, d, tol=tol)
            if att is not None:
                return att
    return None


def _sqp_kinds(
    r: Any, y: list[float], lbx: list[float], ubx: list[float], slots: list[float], k: int, c: Any
) -> tuple[tuple[int, ...], dict[int, float]]:
    """The active set from the NLP's multipliers."""
    lam_g = [float(v) for v in r["lam_g"].nonzeros()]
    lam_x = [float(v) for v in r["lam_x"].nonzeros()]
    tol = 1e-8
    kinds: list[int] = []
    vs: dict[int, float] = {}
    if abs(lam_g[0]) > tol:
        kinds.append(kkt.GN_LIMIT)
    if abs(lam_g[1]) > tol:
        kinds.append(kkt.BFP_MIN)
    lo_kinds = (kkt.KFP_LO, kkt.BFP_LO, kkt.G_LO)
    hi_kinds = (kkt.KFP_MAX, kkt.BFP_MAX, kkt.G_HI)
    for i in range(3):
        if abs(lam_x[i]) > tol:
            kinds.append(lo_kinds[i] if abs(y[i] - lbx[i]) < abs(y[i] - ubx[i]) else hi_kinds[i])
    best: dict[int, tuple[float, float]] = {}
    for i in range(3):
        for j in range(k):
            lam = abs(lam_g[2 + i * k + j])
            if lam > tol and lam > best.get(i, (0.0, 0.0))[0]:
                best[i] = (lam, slots[j])
    for i, (_, u) in sorted(best.items()):
        if u >= c.u_hi:
            kinds.append(kkt.TOP[i])
        elif u <= c.u_lo:
            kinds.append(kkt.BOTTOM[i])
        else:
            kinds.append(kkt.TANGENT[i])
            vs[len(kinds) - 1] = u
    return tuple(kinds), vs


def _generic_start(ctx: Context, s: float, d: kkt.CaseData, c: kkt.Consts) -> list[float]:
    """A start inside the bounds with the damping C1 needs at the band's top (log-gains)."""
    p = ctx.plant
    w = math.atan(math.sqrt(c.u_hi)) * 2.0 / p.te
    # C1 as g → 0 needs Re(1/V) + Bfp > 0; the ZOH master's Re(1/V) turns negative with ω.
    re_inv_v = p.bv * (math.cos(w * p.te) - p.delta) / (1.0 - p.delta)
    b_need = max(1e-3, -re_inv_v)
    k0 = math.sqrt(max(d.cs, 1e-12) / max(d.wn, 1e-12) / (p.te / 2.0))
    k0 = min(max(k0, d.k_lo * 1.01, 1.0), 0.5 * c.kfp_max)
    b0 = min(max(1.5 * b_need, k0 * p.te / 2.0 - p.bv + 0.5 * b_need), 0.9 * c.bfp_max)
    g0 = 0.5 * c.margin / (k0 * p.te / 2.0 + b0)
    g0 = max(g0, min(d.g_lo * 1.01, G_CEIL))
    return [math.log(k0), math.log(b0), math.log(g0)]


def _call(fn: Any, **kwargs: Any) -> Any:
    """Call a CasADi solver; CasADi turns Ctrl-C into a RuntimeError, turn it back."""
    try:
        return fn(**kwargs)
    except RuntimeError as e:
        if "KeyboardInterrupt" in str(e):
            raise KeyboardInterrupt from None
        raise


# -- the final stage: canonical step, projection, certificate ---------------------------------
def _inside(x: float, lo: float, hi: float, pad_lo: float, pad_hi: float) -> float:
    """Clamp ``x`` to [lo + pad_lo, hi − pad_hi] if that is not empty, else to [lo, hi]."""
    a, b = lo + pad_lo, hi - pad_hi
    if a > b:  # both bounds bind (a requirement met exactly at a limit): stay closed
        a, b = lo, hi
    return min(max(x, a), b)


def project(c: kkt.Consts, d: kkt.CaseData, kfp: float, bfp: float, g: float) -> tuple[float, ...]:
    """Move (Kfp, Bfp, g) inside the bounds, Gn_lim and the requirements, by ~1e-12 relative."""
    kfp = _inside(kfp, d.k_lo, c.kfp_max, _INSIDE * d.k_lo, _INSIDE * c.kfp_max)
    g_max = c.margin / (0.5 * c.te * kfp + bfp)
    for _ in range(4):
        h = kfp * c.te / 2.0
        b_min = h - c.bv
        lo = max(b_min, d.b_lo)
        bfp = _inside(bfp, lo, c.bfp_max, _INSIDE * (abs(lo) + c.bv), _INSIDE * c.bfp_max)
        g_max = min(c.margin / (h + bfp), d.g_hi)
        if d.g_lo <= g_max or kfp <= d.k_lo:
            break
        # Gn_lim and the damping requirement both bind and rounding crossed them: a slightly
        # smaller Kfp raises Gn_lim and opens the gap.
        kfp = max(d.k_lo, kfp * (1.0 - 100.0 * _INSIDE))
    g = _inside(g, d.g_lo, g_max, _INSIDE * d.g_lo, _INSIDE * g_max)
    return kfp, bfp, g


def algebraic_ok(c: kkt.Consts, d: kkt.CaseData, kfp: float, bfp: float, g: float) -> bool:
    """Every constraint but Llewellyn's, checked on the returned gains (no tolerance)."""
    h = kfp * c.te / 2.0
    return bool(
        d.k_lo <= kfp <= c.kfp_max
        and max(h - c.bv, d.b_lo) <= bfp <= c.bfp_max
        and d.g_lo <= g <= min(c.margin / (h + bfp), d.g_hi)
    )


def pole_free(c: kkt.Consts, kfp: float, bfp: float, g: float) -> bool:
    """Whether den = |NQ|² = u·E² + (a0·h·G + K·u)² is proven > 0 on the band, and by more
    than the rounding of its expanded coefficients (which the minima divide by).

    Llewellyn's polynomials carry the sign of C_i only where den > 0; den nearly vanishes
    where the loop has a pole next to the unit circle (Bfp = Kfp·Te/2 − Bv with g at its floor
    makes E ≈ 0, say), and there neither the signs nor the minima are decided. With
    ℓ(u) = a0·h·G + K·u: if ℓ keeps one decided sign on the band, den ≥ min ℓ² at its ends;
    if ℓ > 0 at 0 and vanishes at u* > 0, den ≥ min((a0·h·G/2)², (u*/2)·E²) (ℓ ≥ a0·h·G/2
    below u*/2, u·E² above). That bound must exceed 4× the rounding bound of den at u_hi.
    Where it does not (a bound from den's smallest value near u = 0 against its rounding at
    the band's top is crude near Nyquist, where den grows by orders of magnitude),
    ``den_clear`` decides the same margin point by point, in ball arithmetic.
    """
    tol, e, k, ka, ahg, den_abs = den_terms(c, kfp, bfp, g)
    v0, b0 = ahg + k * c.u_lo, tol * (ahg + ka * c.u_lo)  # ℓ and its rounding bound at the ends
    v1, b1 = ahg + k * c.u_hi, tol * (ahg + ka * c.u_hi)
    if (v0 > b0 and v1 > b1) or (v0 < -b0 and v1 < -b1):
        low = min(v0 * v0, v1 * v1)
    elif ahg > 0.0 and k < 0.0:
        low = min(0.25 * ahg * ahg, 0.5 * (-ahg / k) * e * e)
    else:
        return den_clear(c, kfp, bfp, g)
    return bool(low > 4.0 * tol * den_abs) or den_clear(c, kfp, bfp, g)


#: Relative margin, of its terms' magnitudes, by which ``den_clear``'s float gate must hold:
#: far above the floats' rounding (~1e-15), so the exact check confirms what the gate passes.
DEN_SLACK = 1e-9
#: Largest u_hi = tan²(w_max·Te/2) whose float value ``den_clear``'s 2⁻⁴⁰ widening covers:
#: tan²'s relative error grows as 1/cos(w_max·Te/2), ~4e-13 here; beyond (w_max within ~0.2 %
#: of Nyquist) the float band may miss the true one, and no claim is made.
U_TRUSTED = 1e5


def den_clear(c: kkt.Consts, kfp: float, bfp: float, g: float) -> bool:
    """Whether den(u) > 4·tol·den_abs(u) at every u of the band, proved in exact rational
    arithmetic from the gains and the plant's floats (the certificate's own rounding of h, G
    and the coefficients lies far within the 4·tol).

    den and den_abs (its rounding bound: every term's magnitude) are quadratics in u, so is
    q = den − 4·tol·den_abs = c0 + c1·u + c2·u²; q > 0 on [u_lo, u_hi] (widened by 2⁻⁴⁰) holds
    if it does at both ends and, when q is convex with its vertex inside, at the vertex
    (c0 − c1²/(4·c2)); where c2 is ~0, a vertex inside the band would need c1 ~ 0 too. A float
    gate first asks the same with the margin ``DEN_SLACK``; exact rationals then prove it (no
    ball, hence no lock on flint's precision). ``pole_free``'s first test
    implies this one (den_abs grows with u), which accepts what that bound is too crude for.
    Within ~0.2 % of Nyquist (u_hi > ``U_TRUSTED``) it makes no claim: False.
    """
    if not all(math.isfinite(x) and x > 0.0 for x in (kfp, bfp, g)) or not c.u_hi <= U_TRUSTED:
        return False
    widen = 2.0**-40
    lo, hi = c.u_lo * (1.0 - widen), c.u_hi * (1.0 + widen)
    c0, c1, c2, m0, m1, m2 = _den_quadratic(c, kfp, bfp, g, float)
    pts = [lo, hi]
    if c2 > DEN_SLACK * m2:  # convex: its vertex too, where inside
        v = -c1 / (2.0 * c2)
        if lo < v < hi:
            pts.append(v)
    elif c2 > -DEN_SLACK * m2 and abs(c1) <= 4.0 * DEN_SLACK * m2 * hi:
        # c2 ~ 0 within its rounding: a vertex inside the band needs |c1| <= 2·|c2|·u_hi.
        return False
    if not all(c0 + (c1 + c2 * u) * u > DEN_SLACK * (m0 + (m1 + m2 * u) * u) for u in pts):
        return False
    return _den_clear_exact(c, kfp, bfp, g, widen)


def _den_quadratic(c: kkt.Consts, kfp: Any, bfp: Any, g: Any, num: Any) -> tuple[Any, ...]:
    """(c0, c1, c2, m0, m1, m2): q = den − 4·tol·den_abs = c0 + c1·u + c2·u², and bounds on the
    magnitudes of its terms, in the number type ``num`` (float, or fmpq from a float) from
    the floats."""
    # e_abs ≥ |e| and ka ≥ |kk|: every term is > 0.
    e, e_abs, kk, ka, ahg = _den_parts(num(c.te), num(c.r), num(c.a0), num(kfp), num(bfp), num(g))
    t = 4 * num(DECIDE_KAPPA) * num(2) ** -52
    c0 = ahg * ahg * (1 - t)
    c1 = e * e + 2 * ahg * kk - t * (e_abs * e_abs + 2 * ahg * ka)
    c2 = kk * kk - t * ka * ka
    m1 = (e_abs * e_abs + 2 * ahg * ka) * (1 + t)
    return c0, c1, c2, ahg * ahg, m1, ka * ka * (1 + t)


def _den_clear_exact(c: kkt.Consts, kfp: float, bfp: float, g: float, widen: float) -> bool:
    """``den_clear``'s claim in exact rational arithmetic from the floats (python-flint's
    fmpq: no ball, so no precision to fix and no lock)."""
    from flint import fmpq  # imported where the float gate held

    def num(x: float) -> Any:
        return fmpq(*float(x).as_integer_ratio())

    c0, c1, c2, *_ = _den_quadratic(c, kfp, bfp, g, num)
    lo, hi = num(c.u_lo) * (1 - num(widen)), num(c.u_hi) * (1 + num(widen))
    if not (c0 + (c1 + c2 * lo) * lo > 0 and c0 + (c1 + c2 * hi) * hi > 0):
        return False
    if c2 <= 0:  # concave (or linear): least at an end
        return True
    v = -c1 / (2 * c2)
    if v < lo or v > hi:
        return True
    return bool(c0 - c1 * c1 / (4 * c2) > 0)


def den_terms(c: kkt.Consts, kfp: Any, bfp: Any, g: Any) -> tuple[Any, ...]:
    """(tol, E, K, |K|-bound, a0·h·G, the rounding bound of den at u_hi) of ``pole_free``
    (floats, or arrays of a batch: the same operations)."""
    tol = DECIDE_KAPPA * 2.0**-52
    e, e_abs, k, ka, ahg = _den_parts(c.te, c.r, c.a0, kfp, bfp, g)
    u = c.u_hi
    den_abs = ahg * ahg + (e_abs * e_abs + 2.0 * ahg * ka) * u + ka * ka * u * u
    return tol, e, k, ka, ahg, den_abs


def _den_parts(te: Any, r: Any, a0: Any, kfp: Any, bfp: Any, g: Any) -> tuple[Any, ...]:
    """(E, E_abs, K, |K|-bound, a0·h·G) of den = u·E² + (a0·h·G + K·u)², in the numbers given
    (floats, arrays or exact rationals: the same operations)."""
    # Integer literals: exact with rationals, and the same floats as 0.5·x, 1.0 + x, ... where
    # kfp·te neither overflows nor underflows (validated plants and gains keep it so).
    h = kfp * te / 2
    big_g = g + r
    ll = 1 + bfp * big_g
    e = a0 * ll - a0 * h * big_g + 2 * g * h
    e_abs = a0 * ll + a0 * h * big_g + 2 * g * h
    abr, a1bg = a0 * bfp * r, (2 - a0) * (1 + bfp * g)
    return e, e_abs, abr - a1bg, abr + a1bg, a0 * h * big_g


_CONTRACT_NAMES = {
    kkt.GN_LIMIT: "gn_limit",
    kkt.BFP_MIN: "bfp_min",
    kkt.KFP_MAX: "kfp_max",
    kkt.BFP_MAX: "bfp_max",
}
_CONTRACT_ORDER = ("gn_limit", "llewellyn", "bfp_min", "kfp_max", "bfp_max", "requirements")


def contract_active(ctx: Context, kinds: tuple[int, ...]) -> list[str]:
    """The contract's names of the binding constraints."""
    req = ctx.requirements
    out: list[str] = []
    names = _CONTRACT_NAMES
    for kind in kinds:
        if kind in names:
            out.append(names[kind])
        elif kind >= kkt.TOP[0]:
            out.append("llewellyn")
        elif (kind == kkt.KFP_LO and req.contact_stiffness_ratio is not None) or (
            kind == kkt.G_LO and req.free_motion_damping is not None
        ):
            out.append("requirements")
    return [n for n in _CONTRACT_ORDER if n in out]


def finish(
    ctx: Context,
    s: float,
    att: _Attempt,
    d: kkt.CaseData,
    relaxed: float,
    engine: str,
    status_text: str,
) -> FPSolution:
    """Canonical step, projection, exact certificate, w_c, minima: the returned solution."""
    c = ctx.consts()
    zc, ok = kkt.canonical(att.z, att.kinds, c, d)
    if not ok or min(zc[0], zc[1], zc[2]) <= 0.0:
        zc = att.z  # pragma: no cover - a converged point takes a finite step
    kfp, bfp, g = project(c, d, zc[0], zc[1], zc[2])
    return certify(ctx, s, (kfp, bfp, g), relaxed, att, engine, status_text, tuple(zc), d)


def certify(
    ctx: Context,
    s: float,
    x: tuple[float, ...],
    relaxed: float,
    att: _Attempt,
    engine: str,
    status_text: str,
    z: tuple[float, ...],
    d: kkt.CaseData,
) -> FPSolution:
    """The exact certificate, w_c and minima of final gains (``d``: the case's bounds)."""
    p, band = ctx.plant, ctx.band
    kfp, bfp, g = x
    cert, minima = llewellyn_certificate_minima(kfp, bfp, g, p, w_min=band.w_min, w_max=band.w_max)
    c = ctx.consts()
    # minima is None exactly where the certificate fails.
    if minima is None or not algebraic_ok(c, d, kfp, bfp, g) or not pole_free(c, *x):
        return FPSolution(
            status="infeasible",
            relaxed_bound=relaxed,
            reason="certification",
            kinds=att.kinds,  # the KKT point that failed: a sweep's path goes through it
            z=z,
            iterations=att.iterations,
            rounds=att.rounds,
            nlp=engine,
            return_status=status_text,
            method=cert.method,
        )
    obj = objective(ctx, s, kfp, bfp, g)
    return FPSolution(
        status="optimal",
        kfp=kfp,
        bfp=bfp,
        g=g,
        objective=obj,
        # A lower bound; with the tie-break weight it may exceed J by ~1e-9.
        relaxed_bound=min(relaxed, obj) if math.isfinite(relaxed) else math.nan,
        certified=True,
        w_c=cert.w_c,
        minima=minima,
        method=cert.method,
        active=contract_active(ctx, att.kinds),
        kinds=att.kinds,
        z=z,
        iterations=att.iterations,
        rounds=att.rounds,
        nlp=engine,
        return_status=status_text,
    )


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
def solve_case(
    ctx: Context,
    s: float,
    relaxed: float | None = None,
    start: Any = None,
    slots: Any = None,
) -> FPSolution:
    """Solve one case: relaxation, Newton on the KKT conditions (SQP fallback), certify.

    Parameters
    ----------
    ctx : Context
    s : float
        Af·keq/Ad (N/m).
    relaxed, start, slots
        Ignored (kept for callers of the earlier engine): the answer depends on ``ctx`` and
        ``s`` only.

    Returns
    -------
    FPSolution
    """
    del relaxed, start, slots
    key = (ctx, s)
    hit = _memo().get(key)
    if hit is not None:
        _memo().move_to_end(key)
        return replace(hit, iterations=0, cached=True)
    sol = _solve_case(ctx, s)
    remember(ctx, s, sol)
    return sol


def _solve_case(ctx: Context, s: float) -> FPSolution:
    c = ctx.consts()
    k_lo, g_lo = ctx.k_lo(s), ctx.g_lo()
    if not math.isfinite(g_lo) or k_lo >= ctx.kfp_max or g_lo >= G_CEIL:
        return FPSolution(status="infeasible", reason="requirements")
    rr = relax_case(ctx, s)
    if rr.status != "optimal":
        # Proved infeasible without Llewellyn: the requirements conflict with the bounds.
        return FPSolution(status="infeasible", reason="relaxation")
    relaxed = float(rr.value)
    # Every answer's bound is the relaxation's optimum with the true weights.
    bound = _relaxed_value(ctx, s, rr)
    if ctx.c1_proof() is not None:
        # No gains meet C1 at the band's top with the damping required: proved, no search.
        return FPSolution(
            status="infeasible", relaxed_bound=bound, reason="requirements", nlp="proof"
        )
    d = case_data(ctx, s, max(relaxed, 1e-300))
    x0, kinds, vs, ok = predicted(rr, ctx, c, d)
    att = None
    if not ok and len(kinds) == 2 and kinds[0] == kkt.GN_LIMIT and kinds[1] >= kkt.TOP[0]:
        u = c.u_hi if kinds[1] in kkt.TOP else (c.u_lo if kinds[1] in kkt.BOTTOM else None)
        red = None if u is None else _reduced_newton(c, d, kinds[1], u, x0[0], x0[1])
        if red is not None:
            att = active_set_newton(
                x0, kinds, vs, c, d, z0=red[0], converged=True, iterations=red[1], known=(1, red[2])
            )
    if att is None:
        att = active_set_newton(x0, kinds, vs, c, d)
    stalled: list[Any] = []
    if att is None and not ok:
        att = _damped_newton(c, d, x0[0], record=stalled)
    if att is None and not ok and len(kinds) == 2 and kinds[0] == kkt.GN_LIMIT:
        att = _high_damping_newton(c, d, x0, kinds, vs)
    if att is None and not ok:
        # {Bfp_max, C3 at the top} again, accepted where Newton stalls (``STALL_TOL``).
        att = _damped_newton(c, d, x0[0], tol=STALL_TOL, replay=stalled)
    engine = "relaxation" if ok else "newton"
    status_text = "converged" if att is not None else ""
    if att is None:
        att, engine, status_text, its = _sqp(ctx, s, d, c)
        if att is None:
            return FPSolution(
                status="infeasible",
                relaxed_bound=bound,
                reason="nlp",
                iterations=its,
                nlp=engine,
                return_status=status_text,
            )
    return finish(ctx, s, att, d, bound, engine, status_text)


def _relaxed_value(ctx: Context, s: float, rr: RelaxationResult) -> float:
    """The relaxation's optimum with the true weights (the tie-break weight aside)."""
    if ctx.weights.free_motion > 0.0:
        return float(rr.value)
    return objective(ctx, s, float(rr.kfp), float(rr.bfp), float(rr.g))
