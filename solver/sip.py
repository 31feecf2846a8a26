"""FP tuning on a finite set of plants, with delay and operator damping: a semi-infinite program.

The exact engine (``solver.fp``) solves the nominal problem with delay 0 and no operator
damping in closed form and by Newton's method on its polynomial KKT conditions. With a
transmission delay, an operator damping or several plants (robust tuning), this module
solves the same problem,

    minimize J = w_c·s/Kfp + (w_n/Bv)/g + (w_b/Bv)·Bfp        (nominal Bv)
    s.t. the algebraic bounds at their worst plant (``AlgebraicBounds``), the requirements,
         C_i(x; plant, ω) ≥ 0 for i = 1, 2, 3, every plant of the set and every ω of the band,

by cutting planes in ω: SLSQP (scipy) on the conditions at a finite set of frequencies of
each plant, each normalized to be O(1) (``normalized_conditions``) and held above a relative
margin ``rho``; then each plant's exact certificate (the oracle, ``Oracle``) either proves
the whole band or gives the frequencies where a condition fails, which join the set. What is
returned is decided by the oracle only: the NLP is a model that proposes gains.

Everything here is deterministic: the answer is a function of the problem (the same floats in,
the same operations), so a case solved alone or in a sweep gets the same bits.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import ThreadpoolController

from ..models import Plant
from ..models._doc import fill

__all__ = [
    "AlgebraicBounds",
    "Oracle",
    "SipProblem",
    "SipResult",
    "normalized_conditions",
    "one_blas_thread",
    "solve_sip",
]

FloatArray = NDArray[np.float64]

#: Frequencies of the first cut set of each plant (log-spaced on the band, ends included).
GRID0 = 12
#: Points of the dense grid that places new cuts where the oracle reports a failure.
GRID_DENSE = 400
#: Least u = tan²(ωTe/2) at which the search samples the conditions (``SipProblem.w_guide``).
U_GUIDE = 1e-10
#: Cutting-plane rounds in ω before giving up.
MAX_CUT_ROUNDS = 12
#: SLSQP's iterations per solve and its tolerance on the (scaled) objective.
SLSQP_ITER = 200
SLSQP_FTOL = 1e-12
#: Log-step of the central differences of the conditions.
_FD = 1e-6


# -- one BLAS thread --------------------------------------------------------------------------
# SLSQP's linear algebra goes through OpenBLAS, whose kernels split their sums differently with
# one thread and with two: the same problem gave gains ~1e-9 apart. Every solve here runs with
# one BLAS thread, so an answer is a function of the problem alone (the service's workers and a
# library user on any machine get the same bits). Process-wide: a count of the solves inside
# restores the thread count only when the last one leaves.
_blas_lock = threading.Lock()
_blas_users = 0
_blas_saved: list[Any] = []
_controller: ThreadpoolController | None = None


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (restored on leaving; re-entrant, thread-safe)."""
    global _blas_users, _controller
    with _blas_lock:
        if _blas_users == 0:
            if _controller is None:
                # The controller sees the BLAS libraries loaded when it is made: scipy's own
                # OpenBLAS (SLSQP's) comes with scipy.optimize, imported late.
                import scipy.optimize  # noqa: F401

                _controller = ThreadpoolController()
            _blas_saved.append(_controller.limit(limits=1, user_api="blas"))
        _blas_users += 1
    try:
        yield
    finally:
        with _blas_lock:
            _blas_users -= 1
            if _blas_users == 0:
                _blas_saved.pop().restore_original_limits()


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
def normalized_conditions(
    kfp: float | FloatArray,
    bfp: float | FloatArray,
    g: float | FloatArray,
    mv: FloatArray,
    bv: FloatArray,
    te: FloatArray,
    w: FloatArray,
    delay: int = 0,
    damping: float = 0.0,
) -> FloatArray:
    """Llewellyn's conditions of the FP two-port, normalized to O(1), at points (plant, ω).

    The two-port with ``delay`` samples in each direction between the master's controller and
    the slave (z^{-d} on the slave's velocity reaching the master and on the force reaching
    the slave) is, with q = z^{-d}, X = C·V and Q = 1 + g·C·q² + X (scale-free, g = Gn·Ad/Af):
    p11 = V·(1 + g·C·q²)/Q, p22/Gn = (1 + X)/Q, p12·p21/Gn = g·(X·q/Q)². An operator damping
    b is absorbed at port 1: p11' = p11/(1 + b·p11), p22' = p22 − b·p12·p21/(1 + b·p11),
    p12'·p21' = p12·p21/(1 + b·p11)².

    Returned, each with the sign of its condition: C1/|p11|, C2/|p22| and
    C3/(2|p11||p22| + 2|p12·p21|)·(1 + u)/u with u = tan²(ωTe/2) (C3 touches 0 as ω → 0, like
    u: the factor keeps its margin meaningful at the band's bottom).

    Parameters
    ----------
    kfp, bfp, g : float or numpy.ndarray
        Gains: N/m, N·s/m, m/(N·s) (g = Gn·Ad/Af); or arrays of shape (m, 1), m gain triples
        at once (elementwise: the same numbers as m calls).
    mv, bv, te : numpy.ndarray
        The plant at each point: kg, N·s/m, s.
    w : numpy.ndarray
        Angular frequency of each point (rad/s), below π/te.
    delay : int
        Samples of delay in each direction.
    damping : float
        Operator damping b (N·s/m), ≥ 0.

    Returns
    -------
    numpy.ndarray
        Shape (3, n), or (3, m, n) for m gain triples; dimensionless. A point whose
        arithmetic gives no number (gains or a damping beyond any device: inf/inf) is -1:
        failed.
    """
    # Gains or a damping so extreme that the two-port's arithmetic overflows (inf/inf, 0·inf)
    # leave no number to hold above the margin: such a point counts as failed (the cautious
    # side), never as a NaN for the NLP to read. An infinity keeps its sign (as before).
    with np.errstate(all="ignore"):
        wte = w * te
        half = 0.5 * wte
        t = np.tan(half)
        u = t * t
        sh = np.sin(half)
        # z − δ = (z − 1) + (1 − δ), both without cancellation.
        zm1 = -2.0 * sh * sh + 1j * np.sin(wte)
        a0 = -np.expm1(-bv * te / mv)
        v = (a0 / bv) / (zm1 + a0)
        c = bfp - 1j * (0.5 * kfp * te) / t
        x = c * v
        if delay:
            q = np.exp(-1j * delay * wte)
            q2 = q * q
        else:
            q = q2 = np.ones_like(zm1)
        inv_q = 1.0 / (1.0 + g * c * q2 + x)
        p11 = v * (1.0 + g * c * q2) * inv_q
        r22 = (1.0 + x) * inv_q
        xq = x * q * inv_q
        w12 = g * xq * xq
        if damping:
            den = 1.0 + damping * p11
            p11 = p11 / den
            r22 = r22 - damping * w12 / den
            w12 = w12 / (den * den)
        a11, a22, a12 = np.abs(p11), np.abs(r22), np.abs(w12)
        c3 = 2.0 * p11.real * r22.real - a12 - w12.real
        out = np.empty((3, *c3.shape))
        out[0] = p11.real / a11
        out[1] = r22.real / a22
        out[2] = c3 / (2.0 * a11 * a22 + 2.0 * a12) * ((1.0 + u) / u)
    return np.where(np.isnan(out), -1.0, out)


@dataclass(frozen=True)
class AlgebraicBounds:
    """Table 2's bounds and Gn_lim at their worst plants (of a set or a box).

    Attributes
    ----------
    te : float
        Te of Gn_lim and Bfp_min (s): the largest.
    bv : float
        Bv of Bfp_min (N·s/m): the smallest.
    kfp_max : float
        4·Mv/Te² at its smallest (N/m).
    bfp_max : float
        Bv·(1+δ)/(1−δ) at its smallest (N·s/m).
    """

    te: float
    bv: float
    kfp_max: float
    bfp_max: float


@fill()
@dataclass(frozen=True)
class SipProblem:
    """One case of the finite-plant problem (scale-free).

    Attributes
    ----------
    %(s)s
    wc, wn, wb : float
        Weights of J in the engine's units: w_c·s is ``wc``·s; ``wn`` = w_n/Bv, ``wb`` = w_b/Bv.
    margin : float
        g ≤ margin/(Kfp·Te/2 + Bfp) (dimensionless).
    w_min, w_max : float
        The band (rad/s).
    bounds : AlgebraicBounds
    k_lo, b_lo, g_lo, g_hi : float
        Floors and requirement bounds: Kfp (N/m), Bfp (N·s/m), g (m/(N·s)).
    delay : int
        Samples in each direction.
    damping : float
        Operator damping (N·s/m).
    """

    s: float
    wc: float
    wn: float
    wb: float
    margin: float
    w_min: float
    w_max: float
    bounds: AlgebraicBounds
    k_lo: float
    b_lo: float
    g_lo: float
    g_hi: float
    delay: int = 0
    damping: float = 0.0

    @property
    def w_guide(self) -> float:
        """Lowest frequency of the search's grids and cuts (rad/s): ``w_min``, or where
        u = tan²(ωTe/2) reaches ``U_GUIDE`` if that is higher.

        C3 touches 0 like u as ω → 0, and its float value has a relative error of ~eps/u:
        below ~1e-5 rad/s (Te = 5 ms) the normalized C3 is noise, and cuts placed there sent
        the search to much worse gains, or none, than it finds from 0.01 rad/s (gains that are
        certified on the wider band too). Only guidance: the certificate covers the band.
        """
        return max(self.w_min, 2.0 / self.bounds.te * math.atan(math.sqrt(U_GUIDE)))

    def objective(self, kfp: float, bfp: float, g: float) -> float:
        """J in the engine's weights (dimensionless)."""
        return self.wc * self.s / kfp + self.wn / g + self.wb * bfp

    def algebraic_ok(self, kfp: float, bfp: float, g: float) -> bool:
        """Every constraint but Llewellyn's, without tolerance."""
        b = self.bounds
        h = 0.5 * kfp * b.te
        return bool(
            self.k_lo <= kfp <= b.kfp_max
            and max(h - b.bv, self.b_lo) <= bfp <= b.bfp_max
            and self.g_lo <= g <= min(self.margin / (h + bfp), self.g_hi)
        )


#: An oracle: (kfp, bfp, g, plant) -> list of frequencies (rad/s) where a condition fails
#: on the band (empty: the plant's band is proven).
Oracle = Callable[[float, float, float, Plant], list[float]]


@dataclass
class SipResult:
    """The outcome of ``solve_sip``.

    Attributes
    ----------
    ok : bool
        The gains meet the algebraic bounds and every plant's oracle proved its band.
    x : tuple of float
        (Kfp, Bfp, g): N/m, N·s/m, m/(N·s).
    objective : float
        J (engine weights).
    iterations, rounds : int
        SLSQP iterations and cutting-plane rounds.
    cuts : list of list of float
        Each plant's cut frequencies (rad/s), for a warm restart with more plants.
    status : str
        SLSQP's last message, or why it stopped.
    """

    ok: bool
    x: tuple[float, float, float]
    objective: float
    iterations: int = 0
    rounds: int = 0
    cuts: list[list[float]] = field(default_factory=list)
    status: str = ""


def _inside(x: float, lo: float, hi: float, rel: float = 1e-12) -> float:
    a, b = lo + rel * abs(lo), hi - rel * abs(hi)
    if a > b:
        a, b = lo, hi
    return min(max(x, a), b)


def project(pb: SipProblem, kfp: float, bfp: float, g: float) -> tuple[float, float, float]:
    """(Kfp, Bfp, g) moved inside the algebraic bounds by ~1e-12 relative."""
    b = pb.bounds
    kfp = _inside(kfp, pb.k_lo, b.kfp_max)
    h = 0.5 * kfp * b.te
    bfp = _inside(bfp, max(h - b.bv, pb.b_lo), b.bfp_max)
    g = _inside(g, pb.g_lo, min(pb.margin / (h + bfp), pb.g_hi))
    return kfp, bfp, g


def _grid(w_min: float, w_max: float, n: int) -> list[float]:
    return [float(v) for v in np.geomspace(w_min, w_max, n)]


def solve_sip(
    pb: SipProblem,
    plants: Sequence[Plant],
    oracle: Oracle,
    x0: tuple[float, float, float],
    rho: float = 1e-7,
    cuts: list[list[float]] | None = None,
    pole_plants: Sequence[Plant] = (),
) -> SipResult:
    """Solve the finite-plant problem by cutting planes in ω, each plant proven by ``oracle``.

    Parameters
    ----------
    pb : SipProblem
    plants : sequence of models.Plant
        The plants every condition must hold for (the first is the nominal one).
    oracle : Oracle
        Each plant's exact certificate: the failing frequencies, or none.
    x0 : tuple of float
        Start (Kfp, Bfp, g); need not be feasible.
    rho : float
        Relative margin of the normalized conditions at the cuts (dimensionless).
    cuts : list of list of float, optional
        Cut frequencies of the first plants (from an earlier solve); the rest start on a grid.
    pole_plants : sequence of models.Plant
        Plants whose two-port's spectral radius is held below ``1 − POLE_MARGIN`` too (where
        gains meeting the conditions on the band leave the two-port itself unstable).

    Returns
    -------
    SipResult
    """
    with one_blas_thread():
        return _solve_sip(pb, plants, oracle, x0, rho, cuts, pole_plants)


def _solve_sip(
    pb: SipProblem,
    plants: Sequence[Plant],
    oracle: Oracle,
    x0: tuple[float, float, float],
    rho: float,
    cuts: list[list[float]] | None,
    pole_plants: Sequence[Plant],
) -> SipResult:
    # Late: scipy.optimize is a large import (~0.4 s, tens of thousands of objects the cyclic
    # collector then walks), and only the finite-plant engine uses it.
    from scipy.optimize import minimize

    cut_w = [list(c) for c in (cuts or [])][: len(plants)]
    while len(cut_w) < len(plants):
        cut_w.append(_grid(pb.w_guide, pb.w_max, GRID0))
    b = pb.bounds
    lb = np.log([max(pb.k_lo, 1e-300), max(pb.b_lo, 1e-300), max(pb.g_lo, 1e-300)])
    ub = np.log([b.kfp_max, b.bfp_max, pb.g_hi])
    y = np.clip(np.log(np.asarray(x0, dtype=float)), lb, ub)
    j0 = max(pb.objective(*np.exp(y)), 1e-300)
    iterations = 0
    status = ""
    for rnd in range(1, MAX_CUT_ROUNDS + 1):
        pts = _points(plants, cut_w)  # (mv, bv, te, w), bound as defaults: this round's

        def cons(yy: FloatArray, pts: _Points = pts) -> FloatArray:
            k, bf, gg = np.exp(yy)
            c = normalized_conditions(k, bf, gg, *pts, pb.delay, pb.damping)
            return np.concatenate(
                (_algebraic(pb, k, bf, gg), c.ravel() - rho, _poles(pb, k, bf, gg, pole_plants))
            )

        def cons_jac(yy: FloatArray, pts: _Points = pts) -> FloatArray:
            k, bf, gg = np.exp(yy)
            # The 6 perturbed gains (+e0, −e0, +e1, …), each exp'd alone as before, through one
            # call: the conditions are elementwise in the points, so a leading axis of 6 gives
            # the same numbers as 6 calls.
            steps = []
            for i in range(3):
                e = np.zeros(3)
                e[i] = _FD
                steps += [np.exp(yy + e), np.exp(yy - e)]
            gains = np.array(steps)[:, :, None]  # (6, 3, 1)
            c6 = normalized_conditions(
                gains[:, 0], gains[:, 1], gains[:, 2], *pts, pb.delay, pb.damping
            )
            cols = []
            for i in range(3):
                (kp, bp, gp), (km, bm, gm) = steps[2 * i], steps[2 * i + 1]
                pp = _poles(pb, kp, bp, gp, pole_plants)
                pm = _poles(pb, km, bm, gm, pole_plants)
                dc = c6[:, 2 * i] - c6[:, 2 * i + 1]
                cols.append(np.concatenate((dc.ravel(), pp - pm)) / (2.0 * _FD))
            return np.vstack((_algebraic_jac(pb, k, bf, gg), np.column_stack(cols)))

        def fun(yy: FloatArray) -> float:
            k, bf, gg = np.exp(yy)
            return pb.objective(k, bf, gg) / j0

        def fun_jac(yy: FloatArray) -> FloatArray:
            k, bf, gg = np.exp(yy)
            return np.array([-pb.wc * pb.s / k, pb.wb * bf, -pb.wn / gg]) / j0

        res = minimize(
            fun,
            y,
            jac=fun_jac,
            method="SLSQP",
            bounds=list(zip(lb, ub, strict=True)),
            constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
            options={"maxiter": SLSQP_ITER, "ftol": SLSQP_FTOL},
        )
        iterations += int(res.nit)
        status = str(res.message)
        y = np.clip(res.x, lb, ub)
        x = project(pb, *(float(v) for v in np.exp(y)))
        if not pb.algebraic_ok(*x):
            return SipResult(False, x, pb.objective(*x), iterations, rnd, cut_w, "algebraic")
        new = 0
        failed = False
        for i, p in enumerate(plants):
            fails = oracle(*x, p)
            if not fails:
                continue
            failed = True
            # The oracle's frequencies, and the dense grid's worst points of that plant.
            for w_at in [*fails, *dense_failures(pb, *x, p)]:
                wf = max(w_at, pb.w_guide)
                if all(abs(wf - wk) > 1e-12 * wf for wk in cut_w[i]):
                    cut_w[i].append(wf)
                    new += 1
        if not failed:
            return SipResult(True, x, pb.objective(*x), iterations, rnd, cut_w, status)
        if new == 0:
            # Failing where it is already cut: the NLP did not meet its own constraints.
            return SipResult(False, x, pb.objective(*x), iterations, rnd, cut_w, "stalled")
    return SipResult(False, x, pb.objective(*x), iterations, MAX_CUT_ROUNDS, cut_w, "cut budget")


def spectral_radius(
    kfp: float, bfp: float, g: float, plant: Plant, delay: int, damping: float
) -> float:
    """The largest |pole| of the two-port (``models.twoport_stability``'s N(z)), in floats.

    A model for the NLP's constraint; stability is proven by ``models.twoport_stability``.
    The roots' eigenvalue problem runs with one BLAS thread (``one_blas_thread``); inf where
    the polynomial's coefficients overflow floats (extreme gains).
    """
    with one_blas_thread():
        return _spectral_radius(kfp, bfp, g, plant, delay, damping)


def _spectral_radius(
    kfp: float, bfp: float, g: float, plant: Plant, delay: int, damping: float
) -> float:
    dl = math.exp(-plant.bv * plant.te / plant.mv)
    beta = -math.expm1(-plant.bv * plant.te / plant.mv) / plant.bv
    h = 0.5 * kfp * plant.te
    pz = np.polynomial.polynomial
    c = [h - bfp, h + bfp]
    z2d = [0.0] * (2 * delay) + [1.0]
    with np.errstate(over="ignore", invalid="ignore"):
        n = pz.polyadd(
            pz.polymul(z2d, pz.polymul([-1.0, 1.0], [-dl, 1.0])), g * pz.polymul(c, [-dl, 1.0])
        )
        n = pz.polyadd(n, beta * pz.polymul(z2d, c))
        if damping:
            n = pz.polyadd(
                n, damping * beta * pz.polyadd(pz.polymul([-1.0, 1.0], z2d), g * np.asarray(c))
            )
    if not np.isfinite(n).all():
        return math.inf  # coefficients beyond floating point: no float radius (eigvals raises)
    return float(np.max(np.abs(pz.polyroots(n))))


#: The spectral radius the pole constraint holds the two-port below 1 by (dimensionless).
POLE_MARGIN = 1e-3


def _poles(pb: SipProblem, k: float, bf: float, g: float, plants: Sequence[Plant]) -> FloatArray:
    return np.array(
        [1.0 - POLE_MARGIN - _spectral_radius(k, bf, g, p, pb.delay, pb.damping) for p in plants]
    )


#: The points (plant, ω) of a round's constraints: mv (kg), bv (N·s/m), te (s), ω (rad/s).
_Points = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def _points(plants: Sequence[Plant], cut_w: list[list[float]]) -> _Points:
    mv, bv, te, w = [], [], [], []
    for p, ws in zip(plants, cut_w, strict=True):
        n = len(ws)
        mv += [p.mv] * n
        bv += [p.bv] * n
        te += [p.te] * n
        w += ws
    return np.asarray(mv), np.asarray(bv), np.asarray(te), np.asarray(w)


def _algebraic(pb: SipProblem, k: float, bf: float, g: float) -> FloatArray:
    """Gn_lim and Bfp_min as c ≥ 0, in logs (O(1) and scale-free)."""
    b = pb.bounds
    h = 0.5 * k * b.te
    return np.array(
        [math.log(pb.margin) - math.log(h + bf) - math.log(g), math.log(bf + b.bv) - math.log(h)]
    )


def _algebraic_jac(pb: SipProblem, k: float, bf: float, g: float) -> FloatArray:
    b = pb.bounds
    h = 0.5 * k * b.te
    return np.array([[-h / (h + bf), -bf / (h + bf), -1.0], [-1.0, bf / (bf + b.bv), 0.0]])


def dense_failures(
    pb: SipProblem, kfp: float, bfp: float, g: float, plant: Plant, rho: float = 0.0
) -> list[float]:
    """Where each condition is least on a dense grid of the band, if below ``rho`` (rad/s).

    Places cuts where an oracle reports a failure without saying where (its first failure
    alone may sit far from the violation's worst point).
    """
    w = np.geomspace(pb.w_guide, pb.w_max, GRID_DENSE)
    n = w.shape[0]
    c = normalized_conditions(
        kfp,
        bfp,
        g,
        np.full(n, plant.mv),
        np.full(n, plant.bv),
        np.full(n, plant.te),
        w,
        pb.delay,
        pb.damping,
    )
    out = []
    for i in range(3):
        j = int(np.argmin(c[i]))
        if c[i, j] < rho:
            out.append(float(w[j]))
    return out
