"""Where FP gains cannot exist (C1 at the band's top against the damping required), and the margin.

At u = tan²(ωTe/2), with a0 = 1 − δ, r = 1/Bv, h = Kfp·Te/2, b = Bfp and g = Gn·Ad/Af, the
sign polynomial of C1 (``models.llewellyn_poly``: C1 = q1/den, den = |NQ|² > 0) regroups as

    q1/(a0·r) = (β − α·g)·(g·h² + b·u·(1 + b·g)) − α·u·(1 + b·g),
    α = 2u − a0·(1 + u),   β = a0·r·(1 + u)

(expand q1's coefficients: the h² terms are g·h²·(β − α·g), the others (1 + b·g)·u·(a0·L + K·u)
with a0·L + K·u = b·(β − α·g) − α, since a1·u − a0 = α). So where α > 0 and g ≥ g* = β/α, both
terms are ≤ 0 and the last one < 0: **C1 < 0 at ω for every Kfp > 0 and Bfp > 0**. In terms of
the damping the operator feels in free motion, 1/g + Bv (Eq. 30), g ≥ g* is

    free_motion_damping ≤ D1(ω) = 2·Bv·sin²(ωTe/2)/(1 − δ),

so a requirement ``free_motion_damping`` ≤ D1(w_max) (the band's top, where D1 is largest) can
be met by no absolutely stable gains, whatever kc, scaling, margin, weights or contact
requirement: the engine's search may stop before it starts. D1 is a necessary bound only; a
requirement above it may still be out of reach (the engine then decides as before).

The decision is taken twice: in floats with a relative slack ``SLACK`` (the gate, a few
operations that every case with a damping requirement pays), then, where the gate holds, in
exact rational arithmetic with the slack ``SLACK``/10 on outward-rounded enclosures of a0 and
u = tan²(w_max·Te/2) (``models.llewellyn_poly.a0_enclosure``, ``u_enclosure``) and on g_lo from
the request's floats (python-flint's fmpq: no ball, no precision, no lock). The exact check
cannot fail where the gate holds (the enclosures are ~1e-30 wide, the floats' rounding
~1e-14), so the answer is a function of the request alone; a failing check would only mean no
proof (never a false one).

**The engine's margin near Nyquist.** At Kfp → 0, g → 0 and Bfp → Bfp_max (where K = 0 and
a0·L = a0 + a1 = 2) C3's sign polynomial and its magnitudes at u are exactly

    r3 = 8·a0·r·u,   r3_abs = 8·a0·r·u·(1 + 3·a1·u + a1³·u²),

so there r3/r3_abs = ρ(u) = 1/(1 + 3·a1·u + a1³·u²); with q1 = 2·a0·r·u, q2 = 4·u and
den = 4·u there, gains near that corner with g > 0 meet C1, C2 and C3 on any band below
Nyquist, for every plant (no proof of infeasibility without a requirement exists). In
the engine's domain (Bfp ≥ Kfp·Te/2 − Bv) no gains exceed ρ(u) where sampled (tests; a bound
not proved), so where ρ(u_hi) is below the engine's margin ε (from 0.01–624.53 rad/s at
Te = 5 ms and ε = 1e-9) the search met no gains with ψ_3 = r3 − ε·r3_abs ≥ 0 at the band's
top, although certified gains exist:
``band_margin`` lowers ε to ρ(u_hi)/``MARGIN_FRACTION`` (not below ``EPS_FLOOR``) where that is
less than ε, and leaves it unchanged on every other band.

This concerns the model the exact engine tunes (``solver.fp``: the paper's two-port, Llewellyn's
conditions of ``models.llewellyn_poly``); it imports nothing above ``solver.fp``'s own layer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from ..models.llewellyn_poly import a0_enclosure, u_enclosure

if TYPE_CHECKING:  # only for the annotations: fp imports this module
    from .fp import Context

__all__ = [
    "EPS_FLOOR",
    "MARGIN_FRACTION",
    "SLACK",
    "C1Proof",
    "band_margin",
    "c1_damping_bound",
    "c3_corner_ratio",
    "prove_c1",
]

#: Relative slack of the gate: g_lo·α ≥ β·(1 + SLACK). A request within it of the bound is
#: left to the engine; it also covers the engine's acceptance of bounds to ~1e-9.
SLACK = 1e-6
#: Where no gains reach the engine's margin at the band's top, the margin is the corner's
#: ratio ρ(u_hi) divided by this: room between it and the largest margin gains approach.
MARGIN_FRACTION = 10.0
#: The least margin the engine's constraints take: 70× the certificate's rounding bound
#: (``models.llewellyn_poly.DECIDE_KAPPA``·2⁻⁵²). Where ρ(u_hi) is below it no gains meet
#: the margin; what IPOPT returns there is then decided by the exact certificate alone (the
#: grid, which cannot prove, never certifies).
EPS_FLOOR = 1e-12


@dataclass(frozen=True)
class C1Proof:
    """That C1 < 0 at the band's top for every gain meeting the damping requirement.

    Attributes
    ----------
    w : float
        The frequency where C1 fails (rad/s): the band's top.
    bound : float
        D1(w) = 2·Bv·sin²(w·Te/2)/(1 − δ) (N·s/m): a free-motion damping at or below it
        leaves C1 < 0 at w for every Kfp > 0 and Bfp > 0.
    required : float
        The requirement's free_motion_damping (N·s/m), ≤ ``bound``.
    """

    w: float
    bound: float
    required: float

    def message(self) -> str:
        """One sentence: what is proved, where, and the bound it rests on."""
        return (
            f"proved: C1 = Re p11 < 0 at {self.w:g} rad/s (the band's top) for every Kfp and "
            f"Bfp with free_motion_damping <= {self.required:g} N*s/m; C1 there needs more "
            f"than 2*Bv*sin^2(w*Te/2)/(1 - delta) = {self.bound:.6g} N*s/m (a necessary "
            "bound: lower band.w_max or raise the sampling rate to lower it)"
        )

    def diagnosis(self) -> dict[str, Any]:
        """The contract's diagnosis of a case this proves infeasible (``Diagnosis`` fields)."""
        return {
            "reason": "requirements",
            "conflicts": ["free_motion_damping", "llewellyn"],
            "best": {"free_motion_damping": {"required": self.required, "bound": self.bound}},
            "relax": [
                f"raise free_motion_damping above {self.bound:.6g} N*s/m (necessary for C1 at "
                f"{self.w:g} rad/s)",
                f"lower band.w_max (now {self.w:g} rad/s) or raise the sampling rate (smaller "
                "plant.te): both lower that bound",
            ],
            "message": self.message(),
        }


def c1_damping_bound(w: float, mv: float, bv: float, te: float) -> float:
    """D1(w) = 2·Bv·sin²(w·Te/2)/(1 − δ) (N·s/m), δ = exp(−Bv·Te/Mv).

    Parameters
    ----------
    w : float
        Frequency (rad/s), below π/Te.
    mv, bv, te : float
        Master mass (kg), viscosity (N·s/m) and sampling period (s).

    Returns
    -------
    float
        The free-motion damping (1/g + Bv) at or below which C1 < 0 at w for every gain
        (a float estimate; ``prove_c1`` decides with enclosures).
    """
    s = math.sin(0.5 * w * te)
    return 2.0 * bv * s * s / -math.expm1(-bv * te / mv)


def prove_c1(ctx: Context) -> C1Proof | None:
    """The proof that no gains of ``ctx`` meet C1 at the band's top, or None.

    Parameters
    ----------
    ctx : solver.fp.Context
        The case's context (plant, band, requirements); kc and the scaling do not enter.

    Returns
    -------
    C1Proof or None
        None where the damping requirement is absent or above the bound (no proof: the
        engine decides).
    """
    d = ctx.requirements.free_motion_damping
    if d is None:
        return None
    c = ctx.consts()
    g_lo = ctx.g_lo()
    u, a0 = c.u_hi, c.a0
    alpha = 2.0 * u - a0 * (1.0 + u)
    beta = a0 * c.r * (1.0 + u)
    if not (alpha > 0.0 and g_lo * alpha >= beta * (1.0 + SLACK)):
        return None
    if not _holds_exactly(ctx, d, g_lo):
        return None
    p = ctx.plant
    return C1Proof(
        w=ctx.band.w_max, bound=c1_damping_bound(ctx.band.w_max, p.mv, p.bv, p.te), required=d
    )


def _holds_exactly(ctx: Context, d: float, g_lo: float) -> bool:
    """g·α ≥ β·(1 + SLACK/10) and α > 0 for every g ≥ g_lo, in exact rationals on enclosures.

    g_lo covers both the engine's float bound and the exact 1/(d − Bv); a0 and u are
    enclosed from the plant's and the band's floats (the true tan² at w_max, not its float).
    With α = 2u − a0(1 + u) and β = a0(1 + u)/Bv, g·α − (1 + s)·β falls with a0 and is linear
    in u, and α rises with u (a0 < 2): the worst of the box is at a0's top and one of u's
    ends, so a few exact evaluations decide it (python-flint's fmpq). No ball arithmetic: no
    lock on flint's precision, which another thread's robust certificate may hold for seconds.
    """
    from flint import fmpq  # imported where a proof is in sight: the gate is pure float

    def num(x: float | Fraction) -> Any:
        return fmpq(*x.as_integer_ratio())

    p = ctx.plant
    bv, dd = num(p.bv), num(d)
    if not dd > bv:
        return False
    a0 = num(a0_enclosure(p.bv, p.te, p.mv)[1])
    u_lo, u_hi = (num(x) for x in u_enclosure(ctx.band.w_max, p.te))
    g = min(num(g_lo), 1 / (dd - bv))
    k = 1 + num(SLACK) / 10
    if not (u_lo > 0 and 2 * u_lo - a0 * (1 + u_lo) > 0):
        return False
    return all(g * (2 * u - a0 * (1 + u)) >= k * a0 * (1 + u) / bv for u in (u_lo, u_hi))


def c3_corner_ratio(a0: float, u: float) -> float:
    """ρ(u) = 1/(1 + 3·a1·u + a1³·u²), a1 = 2 − a0: r3/r3_abs at Kfp, g → 0, Bfp → Bfp_max.

    Parameters
    ----------
    a0 : float
        1 − δ = −expm1(−Bv·Te/Mv) (dimensionless).
    u : float
        tan²(ωTe/2) (dimensionless).

    Returns
    -------
    float
        The relative margin of C3 at u at that corner (dimensionless): the largest that gains
        of the engine's domain approach there (sampled, never exceeded: tests).
    """
    a1 = 2.0 - a0
    return 1.0 / (1.0 + 3.0 * a1 * u + a1 * a1 * a1 * u * u)


def band_margin(a0: float, u_hi: float, eps: float) -> float:
    """The engine's relative Llewellyn margin on a band whose top is at u_hi.

    min(``eps``, ρ(u_hi)/``MARGIN_FRACTION``), not below ``EPS_FLOOR``: ``eps`` wherever the
    corner's ratio ρ(u_hi) is at least ``MARGIN_FRACTION``·``eps`` (every band but those
    within ~1 % of Nyquist: unchanged). Nearer Nyquist no gains meet ψ_3 ≥ 0 at the top with
    ``eps`` (from ρ(u_hi) < ``eps``), while gains with a margin near ρ exist. The margin is
    continuous in w_max, so a wider band does not get better gains from a smaller margin than
    a slightly narrower one (with a threshold at ρ = ``eps``, 0.01–624.5 rad/s at Te = 5 ms
    had an objective 22 times that of 0.01–624.6).

    Parameters
    ----------
    a0 : float
        1 − δ (dimensionless).
    u_hi : float
        tan²(w_max·Te/2) (dimensionless).
    eps : float
        The engine's margin elsewhere (``fp.LLEWELLYN_EPS``).

    Returns
    -------
    float
        ε of the constraints ψ_i = p_i − ε·p_i,abs ≥ 0 (dimensionless).
    """
    rho = c3_corner_ratio(a0, u_hi)
    if rho >= MARGIN_FRACTION * eps:
        return eps
    return max(rho / MARGIN_FRACTION, EPS_FLOOR)
