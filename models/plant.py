"""The devices: haptic master V, nanotranslator N, PI coupling C (Eq. 2-3, 17-19).

Closed forms are evaluated with numpy on the unit circle; python-control objects are provided
for users and for cross-checks only (C(z) has a pole at z = 1, which python-control turns into
NaN, and composed transfer functions lose precision).
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._doc import option
from ._validate import ValidationError, check_positive, positive, quantity

__all__ = [
    "MAX_DELAY",
    "PAPER_PLANT",
    "TRANSMISSION_DELAY",
    "Plant",
    "pi_controller_z",
    "resolve_plant",
]

#: Largest transmission delay a plant may declare (samples).
MAX_DELAY = 50

#: What ``Plant.delay`` means, once for every scheme (reported with results that use it).
TRANSMISSION_DELAY = (
    "delay d (samples) in each direction between the master's controller and the slave's: "
    "FP: the slave's velocity and position reach the master's coupling C(z) d samples late "
    "(Fm = C·(Ad·z^-d·Vs − Vm)) and Fm reaches the slave's law d samples late "
    "(Vs = Gn·(Fe − z^-d·Fm/Af)); DFF: the measured force reaches the master d samples late "
    "and the master's velocity reaches the slave d samples late, so the sampled DFF loop has "
    "2·d samples of delay in its loop"
)

#: Relative gap under which tau1 and tau2 are treated as one double pole. The distinct-pole
#: form loses ~eps/gap to cancellation, the double-pole form (at the mean τ) errs by ~gap²;
#: they balance near eps^(1/3) ≈ 6e-6, where both stay below ~1e-11.
_TAU_EQUAL_RTOL = 1e-5


@option
class Plant:
    """Master and slave devices and the sampling period."""

    mv: float = positive(0.4, "kg", "Mass of the haptic master Mv")
    bv: float = positive(0.1, "N·s/m", "Viscous friction of the haptic master Bv")
    tau1: float = positive(1.35e-3, "s", "First time constant of the nanotranslator τ1")
    tau2: float = positive(0.57e-3, "s", "Second time constant of the nanotranslator τ2")
    te: float = positive(
        0.005, "s", "Sampling period of the coupling Te; the band must stay below π/Te"
    )
    delay: int = quantity(
        0,
        unit="",
        kind="int",
        help="Transmission delay in each direction between the master's controller and the "
        "slave's, in samples (count); FP's two-port and DFF's sampled loop, which has "
        "2·delay samples in its loop, carry it",
        ge=0,
        le=MAX_DELAY,
    )

    # -- derived constants -------------------------------------------------------------
    @cached_property
    def delta(self) -> float:
        """Pole of the ZOH master, δ = exp(−Bv·Te/Mv) (dimensionless)."""
        return math.exp(-self.bv * self.te / self.mv)

    @cached_property
    def nyquist(self) -> float:
        """Nyquist angular frequency π/Te (rad/s)."""
        return math.pi / self.te

    @property
    def tau_equal(self) -> bool:
        """Whether tau1 and tau2 are one double pole (to a relative 1e-5)."""
        return abs(self.tau1 - self.tau2) <= _TAU_EQUAL_RTOL * max(self.tau1, self.tau2)

    # -- closed forms (numpy) -----------------------------------------------------------
    def z(self, w: ArrayLike) -> NDArray[np.complex128]:
        """Return z = exp(jωTe) for angular frequencies ``w`` (rad/s)."""
        return np.asarray(np.exp(1j * self.te * np.asarray(w, dtype=np.float64)))

    def v_z(self, z: ArrayLike) -> NDArray[np.complex128]:
        """Master admittance V(z) = (1/Bv)(1 − δ)/(z − δ) (m/(N·s)), Eq. 18."""
        d = self.delta
        return np.asarray((1.0 - d) / self.bv / (np.asarray(z) - d), dtype=np.complex128)

    def n_z(self, z: ArrayLike) -> NDArray[np.complex128]:
        """Slave transfer N(z), the ZOH discretization of N(s) (dimensionless), Eq. 19."""
        zz = np.asarray(z, dtype=np.complex128)
        te, t1, t2 = self.te, self.tau1, self.tau2
        if self.tau_equal:
            # Double pole: y(t) = 1 − (1 + t/τ)e^{−t/τ}, so N(z) gains a (z − e)² term.
            tau = 0.5 * (t1 + t2)
            e = math.exp(-te / tau)
            out = 1.0 - (zz - 1.0) / (zz - e) - (te / tau) * e * (zz - 1.0) / (zz - e) ** 2
            return np.asarray(out, dtype=np.complex128)
        e1, e2 = math.exp(-te / t1), math.exp(-te / t2)
        a1 = t1 / (t1 - t2)
        a2 = t2 / (t2 - t1)
        return np.asarray(1.0 - a1 * (zz - 1.0) / (zz - e1) - a2 * (zz - 1.0) / (zz - e2))

    def v_s(self, s: ArrayLike) -> NDArray[np.complex128]:
        """Master admittance V(s) = 1/(Bv + Mv·s) (m/(N·s)), Eq. 2."""
        return np.asarray(1.0 / (self.bv + self.mv * np.asarray(s)), dtype=np.complex128)

    def n_s(self, s: ArrayLike) -> NDArray[np.complex128]:
        """Slave transfer N(s) = 1/((1 + τ1 s)(1 + τ2 s)) (dimensionless), Eq. 3."""
        ss = np.asarray(s)
        return np.asarray(1.0 / ((1.0 + self.tau1 * ss) * (1.0 + self.tau2 * ss)))

    # -- python-control objects, for users and cross-checks ------------------------------
    def master_tf(self) -> Any:
        """Continuous V(s) as a ``control.TransferFunction`` (m/(N·s))."""
        import control

        return control.tf([1.0], [self.mv, self.bv])

    def slave_tf(self) -> Any:
        """Continuous N(s) as a ``control.TransferFunction`` (dimensionless)."""
        import control

        return control.tf([1.0], [self.tau1 * self.tau2, self.tau1 + self.tau2, 1.0])

    def master_tf_z(self) -> Any:
        """V(z): zero-order-hold discretization of V(s) with period ``te``."""
        import control

        return control.tf([(1.0 - self.delta) / self.bv], [1.0, -self.delta], self.te)

    def slave_tf_z(self) -> Any:
        """N(z): zero-order-hold discretization of N(s) with period ``te``."""
        import control

        return control.c2d(self.slave_tf(), self.te, "zoh")


PAPER_PLANT = Plant()


def resolve_plant(plant: Plant | None) -> Plant:
    """Return ``plant``, or the paper's plant when it is None."""
    if plant is None:
        return PAPER_PLANT
    if not isinstance(plant, Plant):
        raise ValidationError("plant", f"must be a models.Plant, got {type(plant).__name__}")
    return plant


def pi_controller_z(kfp: float, bfp: float, te: float) -> Any:
    """PI coupling C(z) = Bfp + Kfp·Te·(z + 1)/(2(z − 1)) as a ``control.TransferFunction``.

    Parameters
    ----------
    kfp : float
        Integral (stiffness) gain (N/m).
    bfp : float
        Proportional (damping) gain (N·s/m).
    te : float
        Sampling period (s).

    Returns
    -------
    control.TransferFunction
        Discrete C(z), force (N) over velocity (m/s).
    """
    import control

    kfp = check_positive("kfp", kfp)
    bfp = check_positive("bfp", bfp)
    te = check_positive("te", te)
    h = kfp * te / 2.0
    return control.tf([bfp + h, h - bfp], [1.0, -1.0], te)
