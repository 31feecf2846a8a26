"""The convex relaxation of the FP problem (no Llewellyn conditions) in cvxpy + Clarabel.

In (Kfp, Bfp, h = 1/g) with g = Gn·Ad/Af the problem is convex: the objective is
w_c·s/Kfp + (w_n/Bv)·h + (w_b/Bv)·Bfp and every constraint is linear (Gn ≤ margin·Gn_lim reads
Kfp·Te/2 + Bfp ≤ margin·h). Its optimum is a lower bound on the full problem's objective.
The problem is vectorized over n independent cases (a sweep solves a chunk at once; the cases
are separable, so the joint optimum is every case's optimum) and compiled once per n with
DPP parameters.
"""

from __future__ import annotations

import math
import threading
import warnings
from dataclasses import dataclass
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver
from numpy.typing import NDArray

__all__ = ["H_MAX", "RelaxationResult", "relax"]

FloatArray = NDArray[np.float64]

#: Upper bound on h = 1/g (N·s/m) when no damping requirement sets one: only there to keep the
#: variables bounded (the problem is scaled, so the size of the box costs nothing).
H_MAX = 1e12
#: Largest bound of the scaled problem, in natural scales of its variables.
BOX = 1e6


@dataclass
class _Relaxation:
    n: int
    problem: cp.Problem
    params: dict[str, cp.Parameter]
    k: cp.Variable
    b: cp.Variable
    h: cp.Variable
    fast: _DirectMap | None = None
    cols: tuple[int, int, int] = (0, 0, 0)


_to_cones: Any = dims_to_solver_cones
_cp: Any = cp  # cvxpy's atoms are untyped


class _DirectMap:
    """cvxpy's compiled DPP map from parameters to Clarabel's data, applied with numpy.

    cvxpy compiles the problem once into an affine map, parameters → (c, A, b); applying it
    through scipy.sparse costs ~0.45 ms for this 4-variable problem, ten times the solve. The
    map is read off the compiled program once (one probe per parameter entry), checked on a
    random point, and then applied as a dense matrix product. Only for small problems.
    """

    def __init__(self, problem: cp.Problem, params: dict[str, cp.Parameter]) -> None:
        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        pp: Any = problem._cache.param_prog
        self._pp = pp
        self._cones = _to_cones(data[ConicSolver.DIMS])
        self._ids = [params[n].id for n in params]
        self._names = list(params)
        sizes = [pp.param_id_to_size[i] for i in self._ids]
        self._sizes = sizes
        zero = {i: np.zeros(sz) for i, sz in zip(self._ids, sizes, strict=True)}
        c, _, a, _ = pp.apply_parameters(id_to_param_value=zero, keep_zeros=True)
        self._nx = c.size
        self._shape = a.shape
        self._base = self._probe(zero)
        cols = []
        for i, sz in zip(self._ids, sizes, strict=True):
            for j in range(sz):
                e = np.zeros(sz)
                e[j] = 1.0
                cols.append(self._probe({**zero, i: e}) - self._base)
        self._map = np.column_stack(cols)
        rng = np.random.default_rng(0)
        trial = {i: rng.uniform(0.5, 2.0, sz) for i, sz in zip(self._ids, sizes, strict=True)}
        pv = np.concatenate([trial[i] for i in self._ids])
        if not np.allclose(self._base + self._map @ pv, self._probe(trial), rtol=1e-12, atol=0):
            raise ValueError("parameter map is not affine")  # caller falls back to solve()
        self._settings = clarabel.DefaultSettings()
        self._settings.verbose = False
        self._p = sp.csc_array((self._nx, self._nx))
        m = self._shape[0]
        self._a = sp.csc_array(
            (
                np.ones(m * self._nx),
                np.tile(np.arange(m, dtype=np.int64), self._nx),
                np.arange(0, m * self._nx + 1, m, dtype=np.int64),
            ),
            shape=(m, self._nx),
        )

    def _probe(self, vals: dict[int, Any]) -> FloatArray:
        c, d, a, b = self._pp.apply_parameters(id_to_param_value=vals, keep_zeros=True)
        return np.concatenate([c, [d], a.toarray().ravel(order="F"), np.atleast_1d(b)])

    def columns(self, *variables: cp.Variable) -> list[int]:
        """Offsets of scalar ``variables`` in the solver's solution vector."""
        return [int(self._pp.var_id_to_col[v.id]) for v in variables]

    def solve(self, pv: FloatArray) -> tuple[str, FloatArray]:
        """Solve for the parameter vector ``pv`` (the parameters' order); return x."""
        flat = self._base + self._map @ pv
        nx = self._nx
        c = flat[:nx]
        m = self._shape[0]
        # One CSC matrix with every entry stored, refilled in place: building a new one costs
        # more than the solve.
        self._a.data[:] = -flat[nx + 1 : nx + 1 + m * nx]
        b = flat[nx + 1 + m * nx :]
        sol = clarabel.DefaultSolver(self._p, c, self._a, b, self._cones, self._settings)
        res = sol.solve()
        if str(res.status) != "Solved":
            return str(res.status), np.zeros(0)
        return "optimal", np.asarray(res.x)


def _build(n: int) -> _Relaxation:
    cs = cp.Parameter(n, nonneg=True, name="cs")
    wn = cp.Parameter(nonneg=True, name="wn")
    wb = cp.Parameter(nonneg=True, name="wb")
    margin = cp.Parameter(pos=True, name="margin")
    te2 = cp.Parameter(pos=True, name="te2")
    bv = cp.Parameter(pos=True, name="bv")
    kmax = cp.Parameter(pos=True, name="kmax")
    bmax = cp.Parameter(pos=True, name="bmax")
    klo = cp.Parameter(n, nonneg=True, name="klo")
    hhi = cp.Parameter(n, pos=True, name="hhi")
    k = cp.Variable(n, name="kfp")
    b = cp.Variable(n, name="bfp")
    h = cp.Variable(n, name="h")
    terms = _cp.multiply(cs, _cp.inv_pos(k)) + wn * h + wb * b
    constraints = [
        te2 * k + b <= margin * h,
        b >= te2 * k - bv,
        b <= bmax,
        b >= 0,
        k <= kmax,
        k >= klo,
        h <= hhi,
    ]
    prob = cp.Problem(cp.Minimize(_cp.sum(terms)), constraints)
    params = {p.name(): p for p in (cs, wn, wb, margin, te2, bv, kmax, bmax, klo, hhi)}
    assert tuple(params) == _ORDER
    out = _Relaxation(n, prob, params, k, b, h)
    if n == 1:
        for name, value in _TRIAL.items():
            params[name].value = np.full(params[name].shape, value)
        try:
            out.fast = _DirectMap(prob, params)
            ik, ib, ih = out.fast.columns(k, b, h)
            out.cols = (ik, ib, ih)
        except (ValueError, KeyError, AttributeError):  # pragma: no cover - cvxpy internals moved
            out.fast = None
    return out


#: Order of the parameters in _build (and in the direct map's parameter vector).
_ORDER = ("cs", "wn", "wb", "margin", "te2", "bv", "kmax", "bmax", "klo", "hhi")

#: Parameter values used to compile the problem (any valid point will do).
_TRIAL = {
    "cs": 100.0,
    "wn": 10.0,
    "wb": 0.0,
    "margin": 0.9,
    "te2": 0.0025,
    "bv": 0.1,
    "kmax": 6.4e4,
    "bmax": 160.0,
    "klo": 1e-6,
    "hhi": 1e6,
}


_local = threading.local()


def _get(n: int) -> _Relaxation:
    cache: dict[int, _Relaxation] | None = getattr(_local, "cache", None)
    if cache is None:
        cache = {}
        _local.cache = cache
    r = cache.get(n)
    if r is None:
        r = cache[n] = _build(n)
    return r


@dataclass
class RelaxationResult:
    """Optimum of the relaxation for each case (NaN where infeasible).

    Attributes
    ----------
    status : str
        cvxpy's status of the joint problem.
    value : numpy.ndarray
        Per-case optimal objective (dimensionless).
    kfp, bfp, g : numpy.ndarray
        Per-case minimizer (N/m, N·s/m, m/(N·s)).
    """

    status: str
    value: FloatArray
    kfp: FloatArray
    bfp: FloatArray
    g: FloatArray


def _scales(
    c: float, wn: float, wb: float, margin: float, te2: float, kfp_max: float, k_lo: float
) -> tuple[float, float, float]:
    """Natural scales (kr, hr, jr) of Kfp, h and the objective (see ``relax``)."""
    den = wn * te2
    kr = math.sqrt(c * margin / den) if den > 0 and c > 0 else kfp_max
    kr = min(max(kr, k_lo, 1e-9), kfp_max)
    hr = max(te2 * kr / margin, 1e-12)
    return kr, hr, max(c / kr + wn * hr + wb, 1e-300)


def _relax_one(
    r: _Relaxation,
    c: float,
    wn: float,
    wb: float,
    margin: float,
    te: float,
    bv: float,
    kfp_max: float,
    bfp_max: float,
    k_lo: float,
    h_hi: float,
) -> RelaxationResult | None:
    """One case through the direct map, in scalars (None: let cvxpy's path report why)."""
    assert r.fast is not None
    te2 = 0.5 * te
    kr, hr, jr = _scales(c, wn, wb, margin, te2, kfp_max, k_lo)
    pv = np.array(
        [
            c / (kr * jr),
            wn * hr / jr,
            wb / jr,
            margin * hr,
            te2 * kr,
            bv,
            min(kfp_max / kr, BOX),
            bfp_max,
            k_lo / kr,
            min(h_hi / hr, BOX),
        ]
    )
    status, x = r.fast.solve(pv)
    if status != "optimal":
        return None
    ik, ib, ih = r.cols
    k, b, h = kr * x[ik], max(x[ib], 0.0), hr * x[ih]
    return RelaxationResult(
        status,
        np.array([c / k + wn * h + wb * b]),
        np.array([k]),
        np.array([b]),
        np.array([1.0 / h]),
    )


def relax(
    cs: FloatArray,
    *,
    wn: float,
    wb: float,
    margin: float,
    te: float,
    bv: float,
    kfp_max: float,
    bfp_max: float,
    k_lo: FloatArray,
    h_hi: FloatArray,
) -> RelaxationResult:
    """Solve the relaxation for a batch of cases sharing everything but s and requirements.

    Parameters
    ----------
    cs : numpy.ndarray
        w_contact·s per case, s = Af·keq/Ad (N/m).
    wn, wb : float
        w_free_motion/Bv and w_damping/Bv (m/(N·s)).
    margin : float
        Gn ≤ margin·Gn_lim.
    te, bv : float
        Sampling period (s) and master viscosity (N·s/m).
    kfp_max, bfp_max : float
        Bounds of Table 2 (N/m, N·s/m).
    k_lo, h_hi : numpy.ndarray
        Per-case Kfp lower bound (N/m) and h = 1/g upper bound (N·s/m) from requirements.

    Returns
    -------
    RelaxationResult
    """
    n = int(cs.size)
    r = _get(n)
    if n == 1 and r.fast is not None:
        res = _relax_one(
            r,
            float(cs[0]),
            wn,
            wb,
            margin,
            te,
            bv,
            kfp_max,
            bfp_max,
            float(k_lo[0]),
            float(h_hi[0]),
        )
        if res is not None:
            return res
    te2 = 0.5 * te
    # Solve in scaled variables k = kr·k', h = hr·h' and objective J/jr, all O(1): unscaled,
    # Clarabel fails once s passes ~5e7 N/m (Af = 1e10, Ad = 1e4, kc = 50). kr balances the
    # contact and free-motion terms; the problem's form is unchanged, only parameter values.
    kr, hr, jr = _scales(float(np.median(cs)), wn, wb, margin, te2, kfp_max, float(np.max(k_lo)))
    scaled = {
        "cs": cs / (kr * jr),
        "wn": wn * hr / jr,
        "wb": wb / jr,
        "margin": margin * hr,
        "te2": te2 * kr,
        "bv": bv,
        # Bounds more than 1e6 natural scales away cannot bind; capping them keeps the
        # interior point well conditioned ("optimal_inaccurate" with h <= 1e12 otherwise).
        "kmax": min(kfp_max / kr, BOX),
        "bmax": bfp_max,
        "klo": k_lo / kr,
        "hhi": np.minimum(h_hi / hr, BOX),
    }
    for name, value in scaled.items():
        r.params[name].value = value
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            problem: Any = r.problem
            problem.solve(solver=cp.CLARABEL)
            status = str(r.problem.status)
        except cp.error.SolverError:
            status = "solver_error"
    if status not in ("optimal", "optimal_inaccurate") or r.k.value is None:
        nan = np.full(n, np.nan)
        return RelaxationResult(status, nan, nan.copy(), nan.copy(), nan.copy())
    k = kr * np.asarray(r.k.value, dtype=np.float64)
    b = np.maximum(np.asarray(r.b.value, dtype=np.float64), 0.0)
    h = hr * np.asarray(r.h.value, dtype=np.float64)
    value = cs / k + wn * h + wb * b
    return RelaxationResult(status, value, k, b, 1.0 / h)
