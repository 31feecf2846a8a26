"""The continuous devices between samples, discretized exactly under zero-order hold.

Between two samples every continuous part of the loop is linear and time-invariant with
held inputs: the haptic master V(s) = 1/(Mv·s + Bv) (with the operator's hand, if any), the
nanotranslator N(s) = 1/((1 + τ1 s)(1 + τ2 s)) driven by its held position reference, and
a viscoelastic sample in series with the cantilever. The tip-sample force enters the
coupling only through the force sensor, at the samples, so it never acts between them
(the cantilever's force does not back-drive the piezo stage). Each block is therefore
advanced by x(k+1) = Φ·x(k) + Γ·u(k) with Φ = exp(A·Te) and Γ = ∫₀^Te exp(A·τ)dτ·B,
computed once from the matrix exponential of the augmented matrix [[A, B], [0, 0]]
(Van Loan): exact up to rounding, with no step-size error. The exponential is Higham's
scaling and squaring with a degree-13 Padé approximant (the algorithm of
``scipy.linalg.expm``), written with numpy's products and solves: on small matrices these
stay single-threaded, where a shared machine makes a threaded LAPACK call cost milliseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..models import Plant

__all__ = ["Block", "expm", "master_block", "sample_block", "stage_block", "zoh"]

#: A sample whose relaxation time bs/(kc + ks) is below this fraction of Te is treated as
#: purely elastic: its state would follow the stage within 1e-9 of a sample.
STATIC_SAMPLE_RATIO = 1e-9


#: Padé-13 coefficients b_0..b_13 and the 1-norm below which it is exact to rounding
#: (Higham, "The scaling and squaring method for the matrix exponential revisited", 2005).
_PADE13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
_THETA13 = 5.371920351148152


def expm(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Matrix exponential exp(M) by scaling and squaring with a Padé-13 approximant.

    The number of squarings s follows Al-Mohy and Higham (SIAM J. Matrix Anal. Appl. 31,
    2009): from α = max(‖M⁵‖^(1/5), ‖M⁶‖^(1/6)) rather than ‖M‖, which for the strongly
    non-normal matrices of a stage (entries of 1/(τ1τ2)·Te ~ 10⁴) avoids the overscaling
    that costs digits.

    Parameters
    ----------
    m : numpy.ndarray
        A square real matrix (dimensionless: A·Te).

    Returns
    -------
    numpy.ndarray
        exp(M), to rounding (relative to its norm).
    """
    a = np.asarray(m, dtype=np.float64)
    n = a.shape[0]
    ident = np.eye(n)
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2

    def norm1(x: NDArray[np.float64]) -> float:
        return float(np.max(np.sum(np.abs(x), axis=0))) if n else 0.0

    alpha = max(norm1(a4 @ a) ** 0.2, norm1(a6) ** (1.0 / 6.0))
    s = max(0, math.ceil(math.log2(alpha / _THETA13))) if alpha > _THETA13 else 0
    if s:
        f = 2.0**-s
        a, a2, a4, a6 = a * f, a2 * f**2, a4 * f**4, a6 * f**6
    b = _PADE13
    u = a @ (
        a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2)
        + b[7] * a6
        + b[5] * a4
        + b[3] * a2
        + b[1] * ident
    )
    v = (
        a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2)
        + b[6] * a6
        + b[4] * a4
        + b[2] * a2
        + b[0] * ident
    )
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return np.asarray(r, dtype=np.float64)


def zoh(
    a: NDArray[np.float64], b: NDArray[np.float64], te: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact zero-order-hold discretization of ẋ = A·x + B·u over one period ``te`` (s).

    Parameters
    ----------
    a : numpy.ndarray
        State matrix A (n×n, units 1/s and their products).
    b : numpy.ndarray
        Input matrix B (n×m).
    te : float
        Sampling period (s).

    Returns
    -------
    phi, gamma : numpy.ndarray
        Φ = exp(A·te) (n×n) and Γ = ∫₀^te exp(A·τ)dτ·B (n×m).
    """
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * te)
    return np.asarray(e[:n, :n]), np.asarray(e[:n, n:])


@dataclass(frozen=True)
class Block:
    """One discretized block: x(k+1) = Φ·x(k) + Γ·u(k), as nested tuples of floats.

    Attributes
    ----------
    phi : tuple of tuple of float
        Φ, row by row.
    gamma : tuple of tuple of float
        Γ, row by row.
    states : tuple of str
        Names of the states, in order.
    inputs : tuple of str
        Names of the held inputs, in order.
    """

    phi: tuple[tuple[float, ...], ...]
    gamma: tuple[tuple[float, ...], ...]
    states: tuple[str, ...]
    inputs: tuple[str, ...]

    @classmethod
    def of(
        cls,
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        te: float,
        states: tuple[str, ...],
        inputs: tuple[str, ...],
    ) -> Block:
        """Discretize ẋ = A·x + B·u (``zoh``) and keep the matrices as tuples."""
        phi, gamma = zoh(a, b, te)
        return cls(
            tuple(tuple(float(v) for v in row) for row in phi),
            tuple(tuple(float(v) for v in row) for row in gamma),
            states,
            inputs,
        )


def master_block(plant: Plant, mass: float, damping: float, stiffness: float) -> Block:
    """The haptic master with the operator's hand, states (xm, vm, xd), inputs (f, vd).

    (Mv + mh)·v̇m = f − Bv·vm + kh·(xd − xm) + bh·(vd − vm), ẋm = vm, ẋd = vd: the hand
    (mass mh moving with the handle, spring kh and damper bh) pulls the handle toward the
    operator's intended position xd, which moves at the held speed vd. With mh = bh = kh = 0
    it is the paper's V(s) = 1/(Mv·s + Bv) driven by the held force f.

    Parameters
    ----------
    plant : models.Plant
        Mv (kg), Bv (N·s/m), Te (s).
    mass : float
        Hand mass mh (kg).
    damping : float
        Hand damping bh (N·s/m).
    stiffness : float
        Hand stiffness kh (N/m).

    Returns
    -------
    Block
        States xm (m), vm (m/s), xd (m); inputs f (N: the force sent to the master plus the
        operator's prescribed force) and vd (m/s).
    """
    m = plant.mv + mass
    a = np.array(
        [
            [0.0, 1.0, 0.0],
            [-stiffness / m, -(plant.bv + damping) / m, stiffness / m],
            [0.0, 0.0, 0.0],
        ]
    )
    b = np.array([[0.0, 0.0], [1.0 / m, damping / m], [0.0, 1.0]])
    return Block.of(a, b, plant.te, ("xm", "vm", "xd"), ("f", "vd"))


def stage_block(plant: Plant) -> Block:
    """The nanotranslator N(s) as a position servo, states (xs, vs), input its reference.

    τ1τ2·ẍs + (τ1 + τ2)·ẋs + xs = r: the paper's Vc = N(s)·Vs, written for positions (the
    stage receives the position reference r, the integral of the velocity reference).

    Parameters
    ----------
    plant : models.Plant
        τ1, τ2 (s) and Te (s).

    Returns
    -------
    Block
        States xs (m), vs (m/s); input r (m).
    """
    t1, t2 = plant.tau1, plant.tau2
    a = np.array([[0.0, 1.0], [-1.0 / (t1 * t2), -(t1 + t2) / (t1 * t2)]])
    b = np.array([[0.0], [1.0 / (t1 * t2)]])
    return Block.of(a, b, plant.te, ("xs", "vs"), ("r",))


def sample_block(
    plant: Plant, kc: float, stiffness: float, damping: float, gap: float, mass: float = 0.0
) -> Block | None:
    """The stage with a Kelvin-Voigt sample behind the cantilever, states (xs, vs, u).

    With a ``mass`` ms > 0 the sample is a mass-spring-damper, states (xs, vs, u, w):
    ms·ẇ = kc·(gap + xs − u) − ks·u − bs·w, u̇ = w (the mass moves with the tip).

    The tip rests on the sample, whose surface is displaced by u (m, up positive):
    bs·u̇ = kc·(gap + xs − u) − ks·u, the cantilever (base at gap + xs, stiffness kc) in
    series with the sample's spring ks and damper bs; the force on the tip is
    kc·(u − gap − xs). None when the sample has no relaxation worth integrating
    (bs = 0, or bs/(kc + ks) below ``STATIC_SAMPLE_RATIO``·Te): u then follows the stage
    statically, u = kc·(gap + xs)/(kc + ks).

    Parameters
    ----------
    plant : models.Plant
        τ1, τ2, Te (s).
    kc : float
        Cantilever stiffness (N/m).
    stiffness : float
        Sample stiffness ks (N/m).
    damping : float
        Sample damping bs (N·s/m).
    gap : float
        Height of the cantilever's base above the contact point at xs = 0 (m).
    mass : float
        Sample mass ms (kg); 0: massless.

    Returns
    -------
    Block or None
        States xs (m), vs (m/s), u (m) (and w (m/s) with a mass); inputs r (m) and a
        constant 1 (for the gap).
    """
    t1, t2 = plant.tau1, plant.tau2
    if mass > 0.0:
        a = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-1.0 / (t1 * t2), -(t1 + t2) / (t1 * t2), 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [kc / mass, 0.0, -(kc + stiffness) / mass, -damping / mass],
            ]
        )
        b = np.array([[0.0, 0.0], [1.0 / (t1 * t2), 0.0], [0.0, 0.0], [0.0, kc * gap / mass]])
        return Block.of(a, b, plant.te, ("xs", "vs", "u", "w"), ("r", "one"))
    if damping == 0.0 or damping / (kc + stiffness) < STATIC_SAMPLE_RATIO * plant.te:
        return None
    a = np.array(
        [
            [0.0, 1.0, 0.0],
            [-1.0 / (t1 * t2), -(t1 + t2) / (t1 * t2), 0.0],
            [kc / damping, 0.0, -(kc + stiffness) / damping],
        ]
    )
    b = np.array([[0.0, 0.0], [1.0 / (t1 * t2), 0.0], [0.0, kc * gap / damping]])
    if not math.isfinite(float(np.max(np.abs(a)))):
        return None
    return Block.of(a, b, plant.te, ("xs", "vs", "u"), ("r", "one"))
