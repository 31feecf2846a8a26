"""Tuning of the Force-Position coupling: relaxation, NLP, certification, diagnosis.

Everything here works in the scale-free form of the problem: the Llewellyn conditions and
Gn_lim depend on (Kfp, Bfp, g) with g = Gn·Ad/Af, and the objective on s = Af·keq/Ad. A
``Context`` holds what a sweep shares (plant, band, margin, weights, requirements); a case is
one s.
"""

from __future__ import annotations

import bisect
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..models import Plant
from . import nlp
from .grids import BandGrid, certificate_grid, first_failure_above, signs
from .options import Band, Requirements, Weights
from .relaxation import H_MAX, RelaxationResult, relax

__all__ = ["Context", "FPSolution", "clear_cache", "figures", "relax_case", "solve_case"]

FloatArray = NDArray[np.float64]

#: The scaled Llewellyn conditions must exceed this at the slots: certified gains sit strictly
#: inside the stable set, not on its rounding-noise boundary.
LLEWELLYN_EPS = 1e-8
#: Cutting-plane rounds (solve, certify, add failing frequencies) before backing off.
MAX_ROUNDS = 8
#: A multiplier above this (the objective is scaled to O(1)) marks a constraint as binding.
ACTIVE_TOL = 1e-7
#: Lower bounds of the log variables where no requirement sets one.
KFP_FLOOR = 1e-6
BFP_FLOOR = 1e-6
G_FLOOR = 1.0 / H_MAX
G_CEIL = 1e6
#: Slots placed across the band before any failure is known.
N_SPREAD = 5
#: Warm starts are moved along the solution path only between cases this close in ln s.
_PREDICT_SPAN = math.log(1.5)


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
        """4·Mv/Te² (N/m), Eq. 42-44."""
        return 4.0 * self.plant.mv / self.plant.te**2

    @property
    def bfp_max(self) -> float:
        """Bv·(1 + δ)/(1 − δ) (N·s/m), Eq. 43."""
        d = self.plant.delta
        return self.plant.bv * (1.0 + d) / (1.0 - d)

    def grid(self) -> BandGrid:
        """The certificate grid (it contains the band's grid)."""
        return certificate_grid(self.plant, self.band)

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

    def __hash__(self) -> int:
        # Hashing five nested dataclasses on every warm-start lookup showed in the profile.
        h: int | None = self.__dict__.get("_hash")
        if h is None:
            h = hash((self.plant, self.band, self.margin, self.weights, self.requirements))
            object.__setattr__(self, "_hash", h)
        return h

    def __getstate__(self) -> dict[str, Any]:
        # The cached hash is per process (hash(None) is by address): never pickle it.
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}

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
        The Llewellyn conditions hold on the whole certificate grid.
    w_c : float or None
        First failing frequency up to π/Te (rad/s), None if none.
    minima : tuple of float
        C1, C2/gn, C3/gn minima on the certificate grid.
    active : list of str
    iterations, rounds : int
    nlp : str
        "sqpmethod" or "ipopt".
    return_status : str
    reason : str
        Why a case is infeasible ("relaxation", "nlp", "certification", "requirements").
    slots : numpy.ndarray
        Certificate-grid indices the NLP used (warm start of the next case).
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
    active: list[str] = field(default_factory=list)
    iterations: int = 0
    rounds: int = 0
    nlp: str = "sqpmethod"
    return_status: str = ""
    reason: str = ""
    slots: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    cached: bool = False

    @property
    def gains(self) -> tuple[float, float, float]:
        """(Kfp, Bfp, g)."""
        return self.kfp, self.bfp, self.g


# -- warm starts ---------------------------------------------------------------------------
class _WarmStarts:
    """Solutions of earlier cases of the same context, by s, for this thread."""

    def __init__(self) -> None:
        self._by_ctx: dict[Context, tuple[list[float], list[tuple[FloatArray, Any]]]] = {}

    def nearest(self, ctx: Context, s: float) -> tuple[FloatArray, Any] | None:
        """The nearest earlier case's (y, extra), y moved along the path to ``s``.

        The solution is a smooth function of ln s: with two neighbours within a factor 1.5,
        y is interpolated (or extrapolated) linearly in ln s, which lands the SQP within one
        iteration of the answer along a sorted sweep.
        """
        entry = self._by_ctx.get(ctx)
        if not entry or not entry[0]:
            return None
        keys, vals = entry
        i = bisect.bisect_left(keys, s)
        ls = math.log(s)
        cands = [j for j in (i - 2, i - 1, i, i + 1) if 0 <= j < len(keys)]
        cands.sort(key=lambda j: abs(math.log(keys[j]) - ls))
        j = cands[0]
        y, extra = vals[j]
        if len(cands) > 1:
            m = cands[1]
            lj, lm = math.log(keys[j]), math.log(keys[m])
            if abs(lj - lm) > 1e-12 and abs(ls - lj) < _PREDICT_SPAN:
                f = (ls - lj) / (lj - lm)
                if abs(f) <= 2.0:
                    y = y + f * (y - vals[m][0])
        return y, extra

    def add(self, ctx: Context, s: float, y: FloatArray, slots: Any) -> None:
        """Remember case ``s``'s solution: ``y`` (log-gains) and ``slots`` (with multipliers)."""
        if len(self._by_ctx) > 64:
            self._by_ctx.clear()
        keys, vals = self._by_ctx.setdefault(ctx, ([], []))
        i = bisect.bisect_left(keys, s)
        if i < len(keys) and keys[i] == s:
            vals[i] = (y, slots)
            return
        if len(keys) >= 4096:  # keep memory bounded in long-lived workers
            del keys[::2], vals[::2]
            i = bisect.bisect_left(keys, s)
        keys.insert(i, s)
        vals.insert(i, (y, slots))


_local = threading.local()


#: Solved cases remembered per thread (a pure function of the context and s).
MEMO_SIZE = 2048


def _memo() -> OrderedDict[tuple[Context, float], FPSolution]:
    m: OrderedDict[tuple[Context, float], FPSolution] | None = getattr(_local, "memo", None)
    if m is None:
        m = _local.memo = OrderedDict()
    return m


def clear_cache() -> None:
    """Forget this thread's solved cases and warm starts (the built solvers stay).

    Results never depend on them; only the time a solve takes does.
    """
    _local.__dict__.pop("memo", None)
    _local.__dict__.pop("warm", None)


def _warm() -> _WarmStarts:
    w: _WarmStarts | None = getattr(_local, "warm", None)
    if w is None:
        w = _local.warm = _WarmStarts()
    return w


# -- the NLP rounds ------------------------------------------------------------------------
@lru_cache(maxsize=256)
def _spread(n_cert: int, count: int) -> NDArray[np.intp]:
    """``count`` certificate-grid indices spread in log-frequency (repeats on tiny grids)."""
    idx = np.unique(np.round(np.linspace(0, n_cert - 1, count)).astype(np.intp))
    return np.resize(idx, count)


def _pad(slots: NDArray[np.intp], k: int, n_cert: int) -> NDArray[np.intp]:
    """Fill ``slots`` up to ``k`` with frequencies spread over the band (valid constraints)."""
    if slots.size >= k:
        return slots[:k]
    taken = set(slots.tolist())
    extra = [i for i in _spread(n_cert, k + slots.size).tolist() if i not in taken]
    extra += [int(slots[-1])] * (k - slots.size - len(extra))  # only on tiny grids
    return np.concatenate([slots, np.asarray(extra[: k - slots.size], dtype=np.intp)])


# CasADi converts every numpy input to a DM (~20 µs each); constant inputs are converted once.
@lru_cache(maxsize=16)
def _lbg(k: int) -> ca.DM:
    return ca.DM(np.r_[-np.inf, -np.inf, np.full(3 * k, LLEWELLYN_EPS)])


@lru_cache(maxsize=16)
def _ubg(k: int) -> ca.DM:
    return ca.DM(np.r_[0.0, 0.0, np.full(3 * k, np.inf)])


@lru_cache(maxsize=256)
def _dm(values: tuple[float, ...]) -> ca.DM:
    return ca.DM(np.asarray(values))


def _params(ctx: Context, s: float, j0: float, sub: BandGrid) -> FloatArray:
    w = ctx.weights
    p = ctx.plant
    head = [w.contact * s, w.free_motion / p.bv, w.damping / p.bv, j0, ctx.margin, p.te, p.bv]
    return np.concatenate([head, sub.vr, sub.vi, sub.t, sub.wt2])


def figures(s: float, kfp: float, bfp: float, g: float, bv: float) -> dict[str, float]:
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


def _objective(ctx: Context, s: float, kfp: float, bfp: float, g: float) -> float:
    w = ctx.weights
    bv = ctx.plant.bv
    return w.contact * s / kfp + w.free_motion / (g * bv) + w.damping * bfp / bv


def _initial_guess(ctx: Context, s: float, k_lo: float, g_lo: float) -> FloatArray:
    """A start inside the necessary bounds, with the damping C1 needs at the band's top."""
    p = ctx.plant
    grid = ctx.grid()
    # C1 as g → 0 needs Re(1/V) + Bfp > 0; the ZOH master's Re(1/V) turns negative with ω.
    re_inv_v = p.bv * (np.cos(grid.w * p.te) - p.delta) / (1.0 - p.delta)
    b_need = max(1e-3, float(-np.min(re_inv_v)))
    w = ctx.weights
    k0 = math.sqrt(max(w.contact * s, 1e-12) * p.bv / max(w.free_motion, 1e-3) / (p.te / 2.0))
    k0 = min(max(k0, k_lo * 1.01, 1.0), 0.5 * ctx.kfp_max)
    b0 = min(max(1.5 * b_need, k0 * p.te / 2.0 - p.bv + 0.5 * b_need), 0.9 * ctx.bfp_max)
    g0 = 0.5 * ctx.margin / (k0 * p.te / 2.0 + b0)
    g0 = max(g0, min(g_lo * 1.01, G_CEIL))
    return np.log([k0, b0, g0])


def _active(
    ctx: Context,
    lam_x: FloatArray,
    lam_g: FloatArray,
    y: FloatArray,
    lbx: FloatArray,
    ubx: FloatArray,
) -> list[str]:
    out: list[str] = []
    if abs(lam_g[0]) > ACTIVE_TOL:
        out.append("gn_limit")
    if np.any(np.abs(lam_g[nlp.N_ALGEBRAIC :]) > ACTIVE_TOL):
        out.append("llewellyn")
    if abs(lam_g[1]) > ACTIVE_TOL:
        out.append("bfp_min")
    near_hi = np.abs(y - ubx) < 1e-6
    near_lo = np.abs(y - lbx) < 1e-6
    bound_active = np.abs(lam_x) > ACTIVE_TOL
    if bound_active[0] and near_hi[0]:
        out.append("kfp_max")
    if bound_active[1] and near_hi[1]:
        out.append("bfp_max")
    req = ctx.requirements
    if (bound_active[0] and near_lo[0] and req.contact_stiffness_ratio is not None) or (
        bound_active[2] and near_lo[2] and req.free_motion_damping is not None
    ):
        out.append("requirements")
    return out


def _scaled_violations(
    grid: BandGrid, a: FloatArray, b: FloatArray, c3n: FloatArray, qr: FloatArray, qi: FloatArray
) -> list[int]:
    """Certificate-grid indices of the deepest failure of each condition."""
    if a.min() >= 0.0 and b.min() >= 0.0 and c3n.min() >= 0.0:
        return []
    q2 = qr * qr + qi * qi
    new: list[int] = []
    for vals in (a / q2, b / q2, c3n / (q2 * q2 * grid.wt2)):
        j = int(np.argmin(vals))
        if vals[j] < 0.0:
            new.append(j)
    return new


#: Relative step by which the NLP's gains are moved inside the algebraic constraints: the
#: SQP meets them to ~1e-10 in logs, and a bound "met" at 64000.00000000002 is not met.
_INSIDE = 1e-9


def _inside(x: float, lo: float, hi: float, pad_lo: float, pad_hi: float) -> float:
    """Clamp ``x`` to [lo + pad_lo, hi − pad_hi] if that is not empty, else to [lo, hi]."""
    a, b = lo + pad_lo, hi - pad_hi
    if a > b:  # both bounds bind (a requirement met exactly at a limit): stay closed
        a, b = lo, hi
    return min(max(x, a), b)


def _project(
    ctx: Context, k_lo: float, g_lo: float, kfp: float, bfp: float, g: float
) -> tuple[float, float, float]:
    """Move (Kfp, Bfp, g) inside the bounds, Gn_lim and the requirements, by ~1e-9 relative."""
    p = ctx.plant
    kfp = _inside(kfp, k_lo, ctx.kfp_max, _INSIDE * k_lo, _INSIDE * ctx.kfp_max)
    for _ in range(4):
        h = kfp * p.te / 2.0
        b_min = h - p.bv
        bfp = _inside(bfp, b_min, ctx.bfp_max, _INSIDE * (abs(b_min) + p.bv), _INSIDE * ctx.bfp_max)
        g_max = ctx.margin / (h + bfp)
        if g_lo <= g_max or kfp <= k_lo:
            break
        # Gn_lim and the damping requirement both bind and rounding crossed them: a slightly
        # smaller Kfp raises Gn_lim and opens the gap.
        kfp = max(k_lo, kfp * (1.0 - 100.0 * _INSIDE))
    g = _inside(g, g_lo, g_max, _INSIDE * g_lo, _INSIDE * g_max)
    return kfp, bfp, g


def _algebraic_ok(ctx: Context, k_lo: float, g_lo: float, kfp: float, bfp: float, g: float) -> bool:
    """Every constraint but Llewellyn's, checked on the returned gains (no tolerance)."""
    p = ctx.plant
    h = kfp * p.te / 2.0
    return (
        k_lo <= kfp <= ctx.kfp_max
        and h - p.bv <= bfp <= ctx.bfp_max
        and g_lo <= g <= ctx.margin / (h + bfp)
    )


def _call(fn: Any, **kwargs: Any) -> Any:
    """Call a CasADi solver; CasADi turns Ctrl-C into a RuntimeError, turn it back."""
    try:
        return fn(**kwargs)
    except RuntimeError as e:
        if "KeyboardInterrupt" in str(e):
            raise KeyboardInterrupt from None
        raise


def solve_case(
    ctx: Context,
    s: float,
    relaxed: float | None = None,
    start: FloatArray | None = None,
    slots: NDArray[np.intp] | None = None,
) -> FPSolution:
    """Solve one case: the Llewellyn-constrained NLP with cutting planes, then certify.

    Parameters
    ----------
    ctx : Context
    s : float
        Af·keq/Ad (N/m).
    relaxed : float, optional
        The relaxation's optimum (reported as ``relaxed_bound``); computed if None.
    start : numpy.ndarray, optional
        Initial log-gains; else the nearest earlier case of this context, else a generic start.
    slots : numpy.ndarray, optional
        Certificate-grid indices to start the cutting planes from.

    Returns
    -------
    FPSolution
    """
    memo_key = (ctx, s) if start is None and slots is None else None
    if memo_key is not None:
        # With the scaling derived from the operator's needs, s = F/(d·Ad) is the same for
        # every kc: a service answering many kc solves one case once.
        hit = _memo().get(memo_key)
        if hit is not None:
            _memo().move_to_end(memo_key)
            return replace(hit, iterations=0, cached=True)
    sol = _solve_case(ctx, s, relaxed, start, slots)
    if memo_key is not None and sol.status == "optimal":
        m = _memo()
        m[memo_key] = sol
        if len(m) > MEMO_SIZE:
            m.popitem(last=False)
    return sol


def _solve_case(
    ctx: Context,
    s: float,
    relaxed: float | None,
    start: FloatArray | None,
    slots: NDArray[np.intp] | None,
) -> FPSolution:
    p = ctx.plant
    k_lo, g_lo = ctx.k_lo(s), ctx.g_lo()
    if not math.isfinite(g_lo) or k_lo >= ctx.kfp_max or g_lo >= G_CEIL:
        return FPSolution(status="infeasible", reason="requirements")
    if relaxed is None:
        rr = relax_case(ctx, s)
        relaxed = float(rr.value[0])
        if not math.isfinite(relaxed) and rr.status == "infeasible":
            # Proved infeasible without Llewellyn: the requirements conflict with the bounds.
            return FPSolution(status="infeasible", reason="relaxation")
    # A relaxation that merely failed numerically costs the bound only (reported as None),
    # never the tuning: the NLP is scaled on its own.
    grid = ctx.grid()
    n_cert = len(grid)
    last = n_cert - 1
    lam: tuple[FloatArray, FloatArray, float] | None = None
    if start is None and slots is None:
        prev = _warm().nearest(ctx, s)
        if prev is not None:
            start, (slots, lam_x, lam_g, j_prev) = prev[0], prev[1]
            lam = (lam_x, lam_g, j_prev)
    y0 = _initial_guess(ctx, s, k_lo, g_lo) if start is None else np.asarray(start, float)
    cur = np.asarray([last], dtype=np.intp) if slots is None else np.asarray(slots, np.intp)
    if last not in cur:
        cur = np.concatenate([cur, [last]]).astype(np.intp)
    lbt = (math.log(k_lo), math.log(BFP_FLOOR), math.log(g_lo))
    ubt = (math.log(ctx.kfp_max), math.log(ctx.bfp_max), math.log(G_CEIL))
    lbx, ubx = np.array(lbt), np.array(ubt)
    y0 = np.minimum(np.maximum(y0, lbx), ubx)
    # Scale the objective by its value at the start, so it is O(1) whatever s and the weights
    # (the relaxed bound can be 100× below the optimum where Llewellyn binds hard).
    j0 = max(_objective(ctx, s, *np.exp(y0)), 1e-12)
    iterations = 0
    engine = "sqpmethod"
    status_text = ""
    y = y0
    kfp = bfp = g = math.nan
    r: dict[str, Any] = {}
    certified = False
    rounds = 0
    for rounds in range(1, MAX_ROUNDS + 1):
        k = nlp.slot_size(cur.size + N_SPREAD)
        cur = cur[-(k - N_SPREAD) :] if cur.size > k - N_SPREAD else cur
        idx = _pad(cur, k, n_cert)
        solvers = nlp.solvers(k)
        args = {
            "p": _params(ctx, s, j0, grid.take(idx)),
            "lbx": _dm(lbt),
            "ubx": _dm(ubt),
            "lbg": _lbg(k),
            "ubg": _ubg(k),
        }
        warm = {}
        if lam is not None and rounds == 1 and lam[1].size == 3 * k + nlp.N_ALGEBRAIC:
            # Multipliers scale as 1/J0: carry over the binding ones of the neighbouring case.
            # Only those: qrqp takes any non-zero multiplier as an active constraint, and a
            # stray bound multiplier once froze Kfp at the neighbour's value (a zero step
            # reported as converged). Bounds are not carried over at all for the same reason.
            lg = np.where(np.abs(lam[1]) > ACTIVE_TOL, lam[1], 0.0) * (lam[2] / j0)
            warm = {"lam_g0": lg}
        r = _call(solvers.sqp, x0=y, **args, **warm)
        st = solvers.sqp.stats()
        iterations += int(st.get("iter_count", 0))
        engine, status_text = "sqpmethod", str(st.get("return_status", ""))
        if not st.get("success", False):
            # SQP can stall from a poor start; IPOPT from the generic start is the fallback.
            r = _call(solvers.ipopt, x0=_initial_guess(ctx, s, k_lo, g_lo), **args)
            st = solvers.ipopt.stats()
            iterations += int(st.get("iter_count", 0))
            engine, status_text = "ipopt", str(st.get("return_status", ""))
            if not st.get("success", False):
                return FPSolution(
                    status="infeasible",
                    relaxed_bound=relaxed,
                    reason="nlp",
                    iterations=iterations,
                    rounds=rounds,
                    nlp=engine,
                    return_status=status_text,
                )
        yl = r["x"].nonzeros()  # DM → list is 4× cheaper than DM → ndarray
        y = np.array(yl)
        kfp, bfp, g = _project(ctx, k_lo, g_lo, math.exp(yl[0]), math.exp(yl[1]), math.exp(yl[2]))
        a, b, c3n, qr, qi = signs(grid, kfp, bfp, g, p.te)
        new = _scaled_violations(grid, a, b, c3n, qr, qi)
        if not new:
            certified = True
            break
        add = [j for j in new if j not in set(cur.tolist())]
        if not add:
            break
        cur = np.concatenate([cur, np.asarray(add, dtype=np.intp)])
    if not certified:
        # Back off: a slightly smaller g moves the coupling into the stable set when the NLP
        # stopped on the boundary between two grid points.
        for eps in (1e-7, 1e-6, 1e-5, 1e-4, 1e-3):
            gb = g * (1.0 - eps)
            if gb < g_lo:  # the damping requirement forbids backing off further
                break
            a, b, c3n, qr, qi = signs(grid, kfp, bfp, gb, p.te)
            if not _scaled_violations(grid, a, b, c3n, qr, qi):
                g, certified = gb, True
                break
    if certified and not _algebraic_ok(ctx, k_lo, g_lo, kfp, bfp, g):
        certified = False  # pragma: no cover - _project makes this unreachable
    if not certified:
        return FPSolution(
            status="infeasible",
            relaxed_bound=relaxed,
            reason="certification",
            iterations=iterations,
            rounds=rounds,
            nlp=engine,
            return_status=status_text,
        )
    lam_x = np.array(r["lam_x"].nonzeros())
    lam_g = np.array(r["lam_g"].nonzeros())
    _warm().add(ctx, s, y, (cur, lam_x, lam_g, j0))
    q2 = qr * qr + qi * qi
    minima = (float(np.min(a / q2)), float(np.min(b / q2)), float(2.0 * np.min(c3n / (q2 * q2))))
    w_c = first_failure_above(ctx, kfp, bfp, g)
    objective = _objective(ctx, s, kfp, bfp, g)
    return FPSolution(
        status="optimal",
        kfp=kfp,
        bfp=bfp,
        g=g,
        objective=objective,
        # A lower bound; Clarabel's tolerance can put it ~1e-10 above a tight optimum.
        relaxed_bound=min(relaxed, objective) if math.isfinite(relaxed) else math.nan,
        certified=True,
        w_c=w_c,
        minima=minima,
        active=_active(ctx, lam_x, lam_g, y, lbx, ubx),
        iterations=iterations,
        rounds=rounds,
        nlp=engine,
        return_status=status_text,
        slots=cur,
    )


def relax_case(ctx: Context, s: float) -> RelaxationResult:
    """The convex relaxation of case ``s`` = Af·keq/Ad (N/m) of a context (cvxpy + Clarabel)."""
    p = ctx.plant
    w = ctx.weights
    g_lo = ctx.g_lo()
    h_hi = H_MAX if not math.isfinite(g_lo) else min(H_MAX, 1.0 / g_lo)
    return relax(
        np.array([w.contact * s]),
        wn=w.free_motion / p.bv,
        wb=w.damping / p.bv,
        margin=ctx.margin,
        te=p.te,
        bv=p.bv,
        kfp_max=ctx.kfp_max,
        bfp_max=ctx.bfp_max,
        k_lo=np.array([ctx.k_lo(s)]),
        h_hi=np.array([h_hi]),
    )
