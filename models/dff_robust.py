"""The sampled DFF bound over a box of plants: a proven lower bound, attained at a plant.

The sampled loop of ``models.dff.SAMPLED_LOOP`` closes as D(z) + g·M(z) = 0 with g = R·keq,

    D(z) = z^L·(z − δ)(z − 1)(z − e1)(z − e2),   M(z) = β·(Te/2)·(z + 1)·(n1·z + n0),

L the loop's delay (2·plant.delay, ``models.TRANSMISSION_DELAY``). γ_s is the smallest g > 0
at which a root reaches the unit circle z = e^{jθ} (``dff_gamma_sampled``). With
z − 1 = 2j·sin(θ/2)·e^{jθ/2}, the crossing gain is g = −D/M = sin(θ/2)·F(θ) with
F = −2j·e^{jθ/2}·D1/M, D1 = D/(z − 1): a crossing needs Im F = 0 and Re F > 0, and then
g = sin(θ/2)·Re F = |D|/|M|. F(0) = −2j·D1(1)/M(1) is imaginary with D1(1), M(1) > 0, so no
crossing starts at θ = 0; at θ = π, M = 0 (the Tustin zero) and |D|/|M| → ∞.

Lower bound. On a cell (a plant box, a θ interval) Arb encloses D1, M and F; a cell whose
Im F excludes 0, or whose Re F is ≤ 0, holds no crossing; any other cell's crossing gains
are ≥ max(lower(sin(θ/2)·Re F), lower|D|/upper|M|). θ cells are bisected where that bound is
below the target, plant boxes are split by branch and bound (lowest bound first). The
minimum of the bounds of the leaves is a lower bound of γ_s over the box: every plant of the
box is stable for R·keq below it (the loop is stable at g → 0⁺, as ``dff_gamma_sampled``
explains, and roots move continuously). The upper bound is γ_s of plants of the box (the
centres and corners of the boxes visited, by ``dff_gamma_sampled``): the minimum is attained
within the reported gap. n1 uses the mean value theorem where the τ balls are close:
n1 = 1 − (τ1·e1 − τ2·e2)/(τ1 − τ2) = 1 − f′(ξ), f(τ) = τ·e^{−Te/τ}, ξ between τ1 and τ2.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

from flint import acb, arb

from ._precision import fixed_precision
from ._validate import ValidationError, check_positive
from .dff import dff_gamma_sampled
from .plant import Plant, resolve_plant

__all__ = ["DffRobustBound", "dff_gamma_sampled_robust"]

#: Relative gap between the proven lower bound and the attained value at which the search stops.
GAP = 0.02
#: Plant boxes the search may split before it stops with a wider gap.
MAX_BOXES = 128
#: θ cells per box before the bound of a box is taken as it is.
MAX_CELLS = 256
_NAMES = ("mv", "bv", "tau1", "tau2", "te")


@dataclass(frozen=True)
class DffRobustBound:
    """γ_s over a box: a proven lower bound and the plant attaining the smallest value found.

    Attributes
    ----------
    gamma_lower : float
        Lower bound of γ_s over the box (N/m): proven (outward-rounded enclosures).
    gamma_attained : float
        γ_s of ``plant`` (N/m), the smallest found: the true minimum is in
        [gamma_lower, gamma_attained].
    plant : dict
        mv (kg), bv (N·s/m), tau1, tau2, te (s) of the plant attaining it.
    boxes : int
        Plant boxes processed (count).
    converged : bool
        Whether the gap (gamma_attained − gamma_lower)/gamma_attained is ≤ ``GAP``.
    """

    gamma_lower: float
    gamma_attained: float
    plant: dict[str, float]
    boxes: int
    converged: bool


def _ball(lo: float, hi: float) -> arb:
    return arb(0.5 * (lo + hi), 0.5 * (hi - lo) + math.ulp(max(abs(lo), abs(hi))))


def _n1(t1: arb, t2: arb, te: arb, e1: arb, e2: arb) -> arb:
    """n1 = 1 − (τ1·e1 − τ2·e2)/(τ1 − τ2): the tighter of the direct enclosure (where
    τ1 − τ2 excludes 0) and the mean value theorem's, 1 − f′(ξ) with
    f′(τ) = e^{−Te/τ}·(1 + Te/τ) on the hull of τ1 and τ2."""
    lo = min(float(t1.lower()), float(t2.lower()))
    hi = max(float(t1.upper()), float(t2.upper()))
    x = te / _ball(math.nextafter(lo, 0.0), math.nextafter(hi, math.inf))
    mvt = 1 - (-x).exp() * (1 + x)
    d = t1 - t2
    if d > 0 or d < 0:
        direct = 1 - (t1 * e1 - t2 * e2) / d
        if direct.rad() < mvt.rad():
            return direct
    return mvt


def _arg_upper(w: acb) -> arb:
    """arg w ∈ [0, π] for w known to lie in the closed upper half-plane, by the
    well-conditioned arctangent of each region (atan2's ball would straddle ±π near the
    negative axis, acos(Re/|w|) loses the correlation of Re and |w|)."""
    x, y = w.real, w.imag
    if x > 0:
        return (y / x).atan()
    if x < 0:
        return arb.pi() + (y / x).atan()
    if y > 0:
        return arb.pi() / 2 - (x / y).atan()
    return _ball(0.0, math.pi)


class _Box:
    """Balls of a plant box and what θ cells need: D1(z), M(z) at a θ ball."""

    def __init__(self, box: dict[str, tuple[float, float]], loop_delay: int) -> None:
        self.box = box
        b = {n: _ball(*box[n]) for n in _NAMES}
        mv, bv, t1, t2, te = b["mv"], b["bv"], b["tau1"], b["tau2"], b["te"]
        self.delta = (-bv * te / mv).exp()
        self.beta = -((-bv * te / mv).expm1()) / bv
        self.e1 = (-te / t1).exp()
        self.e2 = (-te / t2).exp()
        n1 = _n1(t1, t2, te, self.e1, self.e2)
        self.n1 = n1
        # n1·z + n0 = n1·(z − 1) + (1 − e1)(1 − e2): no cancellation near z = 1.
        self.c12 = (-te / t1).expm1() * (-te / t2).expm1()
        self.half_te = te / 2
        self.loop_delay = loop_delay

    def bound(self, theta: arb) -> float:
        """A lower bound of the crossing gains in the θ cell (inf: no crossing there).

        Phases rather than the quotient F (whose complex-ball division overestimates):
        arg F = L·θ + Σ arg(z − r) − arg(n1·(z − 1) + c12) − π/2 over r = δ, e1, e2 (the
        e^{jθ/2} of F and the arg(z + 1) = θ/2 of M cancel), each factor in the closed upper
        half-plane for θ ∈ [0, π]; a crossing needs arg F ∈ 2πℤ, and then g = |D|/|M|.
        """
        z = acb(theta.cos(), theta.sin())
        factors = [z - self.delta, z - self.e1, z - self.e2]
        mz = self.n1 * (z - 1) + self.c12
        if not self.n1 > 0:
            return 0.0  # its phase is not in the upper half-plane: no bound
        phase = arb(self.loop_delay) * theta - arb.pi() / 2 - _arg_upper(mz)
        for f in factors:
            phase = phase + _arg_upper(f)
        two_pi = 2 * math.pi
        ph_lo, ph_hi = float(phase.lower()), float(phase.upper())
        if not (math.isfinite(ph_lo) and math.isfinite(ph_hi)):
            return 0.0
        k_lo = math.ceil(ph_lo / two_pi - 1e-12)
        k_hi = math.floor(ph_hi / two_pi + 1e-12)
        if k_lo > k_hi:
            return math.inf
        d_abs = 2 * (theta / 2).sin() * abs(factors[0]) * abs(factors[1]) * abs(factors[2])
        m_abs = self.beta * self.half_te * 2 * (theta / 2).cos() * abs(mz)
        if not m_abs.upper() > 0:
            return math.inf
        # rounded down: float() of the ball's lower end may round up by half an ulp
        v = math.nextafter(float((d_abs.lower() / m_abs.upper()).lower()), -math.inf)
        return v if v > 0.0 else 0.0  # NaN (an undecidable ball) gives the trivial 0

    def lower(self, target: float, max_cells: int = MAX_CELLS) -> float:
        """Lower bound of γ_s over the box: the lowest-bound θ cell bisected first, until the
        lowest is ≥ ``target`` or ``max_cells`` cells were evaluated."""
        n0 = 64
        heap = []
        for i in range(n0):
            a, c = math.pi * i / n0, math.pi * (i + 1) / n0
            heap.append((self.bound(_ball(a, c)), a, c))
        heapq.heapify(heap)
        cells = n0
        while heap and cells < max_cells:
            v, a, c = heap[0]
            if v >= target or c - a < 1e-12:
                break
            heapq.heappop(heap)
            m = 0.5 * (a + c)
            for lo, hi in ((a, m), (m, c)):
                heapq.heappush(heap, (self.bound(_ball(lo, hi)), lo, hi))
            cells += 2
        return heap[0][0] if heap else math.inf


def _plant(nominal: Plant, values: dict[str, float]) -> Plant:
    return Plant(**{**{n: getattr(nominal, n) for n in _NAMES}, **values})


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
@fixed_precision
def dff_gamma_sampled_robust(
    plant: Plant | None,
    box: dict[str, tuple[float, float]],
    loop_delay: int = 0,
    *,
    gap: float = GAP,
    max_boxes: int = MAX_BOXES,
) -> DffRobustBound:
    """The minimum of γ_s over a box of plants: a proven lower bound and where it is attained.

    Parameters
    ----------
    plant : Plant or None
        The nominal plant (None: the paper's); names missing from ``box`` keep its values.
    box : dict
        ``{name: (min, max)}`` of mv (kg), bv (N·s/m), tau1, tau2, te (s).
    loop_delay : int
        Samples of delay in the loop (2·plant.delay).
    gap : float
        Stop when (attained − lower)/attained ≤ gap (dimensionless).
    max_boxes : int
        Budget of plant boxes (count).

    Returns
    -------
    DffRobustBound
    """
    p0 = resolve_plant(plant)
    if isinstance(loop_delay, bool) or not isinstance(loop_delay, int) or loop_delay < 0:
        raise ValidationError("delay", f"must be an integer >= 0 (samples), got {loop_delay!r}")
    check_positive("gap", gap)
    full = {n: (float(getattr(p0, n)), float(getattr(p0, n))) for n in _NAMES}
    for name, iv in box.items():
        if name not in full:
            raise ValidationError(name, f"unknown parameter (allowed: {', '.join(_NAMES)})")
        full[name] = (float(iv[0]), float(iv[1]))
    dims = [n for n in _NAMES if full[n][1] > full[n][0]]

    best_g, best_p = math.inf, dict.fromkeys(_NAMES, 0.0)

    def visit(values: dict[str, float]) -> None:
        nonlocal best_g, best_p
        pp = _plant(p0, values)
        g = dff_gamma_sampled(pp, loop_delay)
        if g < best_g:
            best_g, best_p = g, {n: float(getattr(pp, n)) for n in _NAMES}

    visit({n: 0.5 * (full[n][0] + full[n][1]) for n in _NAMES})
    for bits in range(2 ** len(dims)):
        visit({n: full[n][(bits >> i) & 1] for i, n in enumerate(dims)})
    heap: list[tuple[float, int, dict[str, tuple[float, float]]]] = []
    seq = 0
    lb = _Box(full, loop_delay).lower(best_g * (1 - gap))
    heapq.heappush(heap, (lb, seq, full))
    boxes = 1
    while heap:
        lb, _, bx = heap[0]
        if lb >= best_g * (1 - gap) or boxes >= max_boxes or not dims:
            break
        heapq.heappop(heap)
        widths = {n: (bx[n][1] - bx[n][0]) / abs(bx[n][0]) for n in dims}
        n = max(widths, key=lambda x: widths[x])
        lo, hi = bx[n]
        mid = 0.5 * (lo + hi)
        for half in ((lo, mid), (mid, hi)):
            child = {**bx, n: half}
            visit({k: 0.5 * (child[k][0] + child[k][1]) for k in _NAMES})
            seq += 1
            boxes += 1
            heapq.heappush(heap, (_Box(child, loop_delay).lower(best_g * (1 - gap)), seq, child))
    lower = min(min(h[0] for h in heap), best_g)
    conv = best_g - lower <= gap * best_g
    return DffRobustBound(lower, best_g, best_p, boxes, bool(conv))
