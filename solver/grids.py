"""Frequency grids and the fast, exact Llewellyn margins on them (numpy, no solver)."""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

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
    "first_failure_above",
    "margins",
    "signs",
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


def log_grid_size(w_min: float, w_max: float, per_decade: int) -> int:
    """Points of a log grid with ``per_decade`` points per decade (at least 2)."""
    return max(2, math.ceil(per_decade * math.log10(w_max / w_min)) + 1)


#: Scan density above the band for w_c, as in ``models.first_failure``.
_SCAN_PER_DECADE = 320


@lru_cache(maxsize=64)
def _scan_grid(plant: Plant, w_lo: float) -> BandGrid:
    """Log grid from ``w_lo`` to just below π/Te, with the plant's data precomputed."""
    hi = plant.nyquist * (1.0 - 1e-9)
    n = log_grid_size(w_lo, hi, _SCAN_PER_DECADE)
    return BandGrid.from_w(plant, np.exp(np.linspace(math.log(w_lo), math.log(hi), n)))


def _fails(grid: BandGrid, kfp: float, bfp: float, g: float, te: float) -> NDArray[np.bool_]:
    a, b, c3n, _, _ = signs(grid, kfp, bfp, g, te)
    return np.asarray((a < 0.0) | (b < 0.0) | (c3n < 0.0))


def _fails_at(plant: Plant, w: float, kfp: float, bfp: float, g: float) -> bool:
    """Whether a Llewellyn condition fails at one frequency (scalar complex arithmetic)."""
    z = cmath.exp(1j * w * plant.te)
    d = plant.delta
    v = (1.0 - d) / plant.bv / (z - d)
    c = bfp + 0.5 * kfp * plant.te * (z + 1.0) / (z - 1.0)
    x = c * v
    q = (1.0 + g * c + x).conjugate()
    u = (v * q).real
    r = q.real
    xr = (x * q).real
    return u + g * xr < 0.0 or r + xr < 0.0 or u * r + xr * (u + g * r) < 0.0


def first_failure_above(ctx: Any, kfp: float, bfp: float, g: float) -> float | None:
    """w_c above a certified band: the first failing frequency in [w_max, π/Te) (rad/s).

    Same scan density as ``models.first_failure`` on a grid whose plant data are cached, then
    bisection between the last passing and the first failing point to a relative 1e-6;
    below w_max the certificate already holds.
    """
    plant: Plant = ctx.plant
    grid = _scan_grid(plant, ctx.band.w_max)
    bad = np.flatnonzero(_fails(grid, kfp, bfp, g, plant.te))
    if bad.size == 0:
        return None
    i = int(bad[0])
    if i == 0:
        return float(grid.w[0])
    lo, hi = float(grid.w[i - 1]), float(grid.w[i])
    while hi - lo > 1e-6 * lo:
        mid = math.sqrt(lo * hi)
        if _fails_at(plant, mid, kfp, bfp, g):
            hi = mid
        else:
            lo = mid
    return hi
