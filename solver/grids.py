"""Frequency grids and the Llewellyn signs on them (numpy): the tests' and bench's cross-check.

The engine certifies exactly (``models.llewellyn_certificate``); these dense grids only
cross-check it and serve the SLSQP baseline of the benchmark.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..models import Plant
from .options import Band

__all__ = [
    "DENSITY",
    "BandGrid",
    "band_grid",
    "certificate_grid",
    "density",
    "margins",
    "signs",
    "slsqp",
    "slsqp_constraints",
]

FloatArray = NDArray[np.float64]

#: The certificate grid refines every interval of the optimizer's grid at least this many
#: times, and has at least CERT_PER_DECADE points per decade whatever the band's size.
DENSITY = 20
CERT_PER_DECADE = 320


def density(band: Band) -> int:
    """Refinement factor of the certificate grid for ``band`` (an integer ≥ DENSITY)."""
    decades = math.log10(band.w_max / band.w_min)
    return max(DENSITY, math.ceil(CERT_PER_DECADE * decades / (band.points - 1)))


def certificate_grid(plant: Plant, band: Band) -> BandGrid:
    """The grid gains are certified on; it contains the band's grid (every density-th point)."""
    return band_grid(plant, band, density(band))


@dataclass(frozen=True, eq=False)
class BandGrid:
    """A logarithmic grid with the plant's frequency data precomputed.

    Attributes
    ----------
    w : numpy.ndarray
        Angular frequencies (rad/s).
    vr, vi : numpy.ndarray
        Real and imaginary parts of V(z) at z = e^{jωTe} (m/(N·s)).
    t : numpy.ndarray
        (z + 1)/(z − 1) = j·t on the unit circle (dimensionless): C(z) = Bfp + j·t·Kfp·Te/2.
    wt2 : numpy.ndarray
        (ω·Te)², the natural scale of C3 near ω = 0, where C3 vanishes as ω².
    tvr, tvi : numpy.ndarray
        t·Re V and t·Im V (m/(N·s)), precomputed products.
    """

    w: FloatArray
    vr: FloatArray
    vi: FloatArray
    t: FloatArray
    wt2: FloatArray
    tvr: FloatArray
    tvi: FloatArray

    @classmethod
    def from_w(cls, plant: Plant, w: FloatArray) -> BandGrid:
        """Precompute the plant's data on ``w`` (rad/s)."""
        z = plant.z(w)
        v = plant.v_z(z)
        t = -1.0 / np.tan(0.5 * w * plant.te)  # (z+1)/(z-1) = -j·cot(ωTe/2)
        vr, vi = v.real.copy(), v.imag.copy()
        arrays = [w, vr, vi, t, (w * plant.te) ** 2, t * vr, t * vi]
        for a in arrays:  # cached and shared by every caller: nobody may write into them
            a.flags.writeable = False
        return cls(*arrays)

    def take(self, idx: NDArray[np.intp]) -> BandGrid:
        """The sub-grid at indices ``idx``."""
        return BandGrid(
            self.w[idx],
            self.vr[idx],
            self.vi[idx],
            self.t[idx],
            self.wt2[idx],
            self.tvr[idx],
            self.tvi[idx],
        )

    def __len__(self) -> int:
        return int(self.w.size)


@lru_cache(maxsize=64)
def band_grid(plant: Plant, band: Band, density: int = 1) -> BandGrid:
    """The band's grid (``density`` 1) or its refinement (see ``certificate_grid``).

    geomspace(a, b, (n − 1)·m + 1) holds every point of geomspace(a, b, n), so the certificate
    grid contains the optimizer's grid.
    """
    n = (band.points - 1) * density + 1
    w = np.geomspace(band.w_min, band.w_max, n)
    return BandGrid.from_w(plant, w)


def signs(
    grid: BandGrid, kfp: float, bfp: float, g: float, te: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """a, b, a·b − g·x² (the signs of C1, C2, C3) and Re Q, Im Q on a grid; see ``margins``.

    Written for few array passes (the certificate runs it on ~8000 points per tuning): with
    X = C·V, A = V + g·X and B = 1 + X, so b = Re Q + x and a = u + g·x, u = Re(V·Q̄).
    """
    h = 0.5 * kfp * te
    xr = bfp * grid.vr - h * grid.tvi
    xi = bfp * grid.vi + h * grid.tvr
    qr = xr + (1.0 + g * bfp)
    qi = (g * h) * grid.t + xi
    x = xr * qr + xi * qi
    u = grid.vr * qr + grid.vi * qi
    # a·b − g·x² = u·Re Q + x·(u + g·Re Q): the g·x² terms cancel algebraically; subtracted
    # numerically they lose every digit below ω ≈ 1e-5 rad/s, where C3 ~ ω².
    c3n = u * qr + x * (u + g * qr)
    return u + g * x, qr + x, c3n, qr, qi


def margins(
    grid: BandGrid, kfp: float, bfp: float, g: float, te: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Exact Llewellyn quantities on a grid, in real arithmetic.

    With X = C·V, Q = 1 + g·C + X, A = V·(1 + g·C), B = 1 + X and a = Re(A·Q̄), b = Re(B·Q̄),
    x = Re(X·Q̄): C1 = a/|Q|², C2 = gn·b/|Q|², C3 = 2·gn·(a·b − g·x²)/|Q|⁴ (|w|² + Re w² =
    2(Re w)² turns |p12·p21| + Re(p12·p21) into a square).

    Returns
    -------
    a, b, c3n, q2 : numpy.ndarray
        a and b (signs of C1, C2), a·b − g·x² (sign of C3), and |Q|².
    """
    a, b, c3n, qr, qi = signs(grid, kfp, bfp, g, te)
    return a, b, c3n, qr * qr + qi * qi


def slsqp_constraints(
    grid: BandGrid, plant: Plant, margin: float
) -> Callable[[FloatArray], FloatArray]:
    """The FP constraints at y = log(Kfp, Bfp, g), each ≥ 0 when met, sampled on ``grid``.

    Gn ≤ margin·Gn_lim, Bfp ≥ Kfp·Te/2 − Bv and the Llewellyn signs at the grid's points: the
    problem a general solver (SciPy's SLSQP) is given in the tests' and the bench's baseline.
    """
    te, bv = plant.te, plant.bv

    def cons(y: FloatArray) -> FloatArray:
        k, b, g = (float(v) for v in np.exp(y))
        a, bb, c3n, q2 = margins(grid, k, b, g, te)
        alg = [
            math.log(margin) - y[2] - math.log(k * te / 2 + b),
            math.log(b + bv) - math.log(k * te / 2),
        ]
        return np.concatenate([alg, a / q2, bb / q2, c3n / (q2 * q2 * grid.wt2)])

    return cons


def slsqp(
    objective: Callable[[FloatArray], float],
    x0: FloatArray,
    cons: Callable[[FloatArray], FloatArray],
    bounds: list[tuple[float, float]],
    *,
    maxiter: int,
    ftol: float,
) -> tuple[FloatArray, float]:
    """SciPy's SLSQP on y = log(Kfp, Bfp, g) under ``cons`` ≥ 0: (exp(y*), objective(y*))."""
    from scipy.optimize import minimize  # late: only the tests and the bench use it

    r = minimize(
        objective,
        x0,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": cons}],
        options={"maxiter": maxiter, "ftol": ftol},
    )
    return np.exp(r.x), float(r.fun)
