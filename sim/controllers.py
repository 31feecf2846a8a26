"""The couplings as discrete-time state machines: the very objects the simulator runs.

Each controller is read and written at the samples k·Te: it takes the master handle's
velocity vm(k) (m/s) and the force on the tip fe(k) (N, the photodiode's kc·d), and returns
the force to send to the master fm(k) (N) and the nanotranslator's position reference
xs(k) (m). Positions are measured from where the controller was reset (the handle's and
the stage's start), forces and positions positive away from the sample.

- ``DFFController``, Direct Force Feedback (Fig. 4): fm(k) = Af·fe(k − delay), and
  Vs = Vm/Ad integrated by Tustin into the position reference,
  xs(k) = xs(k−1) + (Te/2)·(vm(k) + vm(k−1))/Ad.
- ``FPController``, Force-Position (Fig. 11), the paper's update laws (Eq. 32-34):
  Fm(k+1) = Bfp·ΔV(k) + Kfp·ΔX(k), ΔV(k) = Ad·Vs(k) − Vm(k), ΔX the Tustin integral of ΔV
  (ΔX(k) = ΔX(k−1) + (Te/2)(ΔV(k) + ΔV(k−1)), i.e. Ad·Xs − Xm with both positions
  integrated by Tustin, Eq. 35's λ3, λ4), Vs(k+1) = Gn·[Fe(k) − Fm(k)/Af], and
  Xs(k+1) = Xs(k) + (Te/2)(Vs(k+1) + Vs(k)), the reference sent to the stage. The outputs
  at k were computed from the inputs up to k − 1: one sample of computation, as written.

``step`` is the difference equations; ``state_space`` the same controller as matrices
(x(k+1) = A·x(k) + B·u(k), y(k) = C·x(k) + D·u(k), u = (vm, fe), y = (fm, xs)), for
cross-checks and for export (``sim.export``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from ..models import Plant, resolve_plant
from ..models._validate import ValidationError, check_positive

__all__ = [
    "Controller",
    "DFFController",
    "FPController",
    "StateSpace",
    "controller_from",
]


@dataclass(frozen=True)
class StateSpace:
    """A controller as matrices: x(k+1) = A·x(k) + B·u(k), y(k) = C·x(k) + D·u(k).

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
        The matrices (n×n, n×2, 2×n, 2×2).
    states : tuple of str
        State names, in order (units in the controller's ``STATE_UNITS``).
    inputs : tuple of str
        ("vm", "fe"): m/s, N.
    outputs : tuple of str
        ("fm", "xs"): N, m.
    te : float
        Sampling period (s).
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: NDArray[np.float64]
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    te: float


class Controller(Protocol):
    """What the simulator needs of a coupling (``DFFController``, ``FPController``)."""

    scheme: str
    te: float
    af: float
    ad: float

    def reset(self) -> None:
        """Back to the initial state (all zero)."""

    def step(self, vm: float, fe: float) -> tuple[float, float]:
        """One sample: inputs vm (m/s), fe (N); outputs fm (N), xs (m)."""

    @property
    def state(self) -> dict[str, float]:
        """The state, by name."""

    def parameters(self) -> dict[str, float]:
        """The coefficients, by name (SI)."""

    def state_space(self) -> StateSpace:
        """The same controller as matrices."""


def _te(te: float) -> float:
    return check_positive("te", te)


#: Most samples of delay a controller carries (DFF's loop has twice the plant's 50).
MAX_CONTROLLER_DELAY = 100


def _delay(delay: int) -> int:
    if (
        isinstance(delay, bool)
        or not isinstance(delay, int | np.integer)
        or not 0 <= delay <= MAX_CONTROLLER_DELAY
    ):
        raise ValidationError(
            "delay", f"must be an integer in [0, {MAX_CONTROLLER_DELAY}], got {delay!r}"
        )
    return int(delay)


class DFFController:
    """Direct Force Feedback at Te: fm = Af·fe, Vs = Vm/Ad (Fig. 4).

    Parameters
    ----------
    af : float
        Force amplification Af (dimensionless).
    ad : float
        Motion reduction Ad (dimensionless).
    te : float
        Sampling period (s).
    delay : int
        Samples between reading fe and sending Af·fe (0: the same sample, the loop of
        ``models.dff_gamma_sampled(plant, 0)``).
    motion_delay : int
        Samples between reading vm and the stage's reference moving with it (0: the same
        sample). A transmission delay d (``models.TRANSMISSION_DELAY``) is ``delay = d``
        and ``motion_delay = d``: the loop then has 2·d samples.
    """

    scheme = "dff"
    STATE_UNITS: ClassVar[dict[str, str]] = {"xs": "m", "vm": "m/s", "fe": "N", "vmd": "m/s"}

    def __init__(
        self, af: float, ad: float, te: float, delay: int = 0, motion_delay: int = 0
    ) -> None:
        self.af = check_positive("af", af)
        self.ad = check_positive("ad", ad)
        self.te = _te(te)
        self.delay = _delay(delay)
        self.motion_delay = _delay(motion_delay)
        self._h = 0.5 * self.te / self.ad
        self.reset()

    def reset(self) -> None:
        """Zero state: the reference at the stage's start, nothing in the delay lines."""
        self.xs = 0.0  # reference sent at the previous sample (m)
        self.vm = 0.0  # handle velocity the reference last moved with (m/s)
        self.line = [0.0] * self.delay  # forces read, oldest first (N)
        self.vm_line = [0.0] * self.motion_delay  # velocities read, oldest first (m/s)

    def step(self, vm: float, fe: float) -> tuple[float, float]:
        """One sample: read vm (m/s) and fe (N); return fm (N) and xs (m)."""
        if self.motion_delay:
            vm_line = self.vm_line
            vm_in = vm_line[0]
            del vm_line[0]
            vm_line.append(vm)
        else:
            vm_in = vm
        xs = self.xs + self._h * (vm_in + self.vm)
        if self.delay:
            line = self.line
            fm = self.af * line[0]
            del line[0]
            line.append(fe)
        else:
            fm = self.af * fe
        self.xs = xs
        self.vm = vm_in
        return fm, xs

    @property
    def state(self) -> dict[str, float]:
        """xs (m), vm (m/s), the force line fe1..feN (N) and the velocity line vmd1.. (m/s)."""
        out = {"xs": self.xs, "vm": self.vm}
        out.update({f"fe{i + 1}": v for i, v in enumerate(self.line)})
        out.update({f"vmd{i + 1}": v for i, v in enumerate(self.vm_line)})
        return out

    def parameters(self) -> dict[str, float]:
        """af, ad (dimensionless), te (s), delay and motion_delay (samples)."""
        out = {"af": self.af, "ad": self.ad, "te": self.te, "delay": float(self.delay)}
        if self.motion_delay:
            out["motion_delay"] = float(self.motion_delay)
        return out

    def state_space(self) -> StateSpace:
        """x = (xs(k−1), vm, fe(k−delay)…fe(k−1), vm(k−m)…vm(k−1)), u = (vm, fe), y = (fm, xs)."""
        d, m = self.delay, self.motion_delay
        n = 2 + d + m
        h = self._h
        unit = np.eye(n + 2)  # rows over (states | vm, fe)
        vm_in = unit[2 + d] if m else unit[n]
        fe_in = unit[2] if d else unit[n + 1]
        xs1 = unit[0] + h * unit[1] + h * vm_in  # xs(k) = xs(k−1) + h(vm_in + vm_prev)
        rows = [xs1, vm_in]
        rows += [unit[3 + i] for i in range(d - 1)] + ([unit[n + 1]] if d else [])
        rows += [unit[3 + d + i] for i in range(m - 1)] + ([unit[n]] if m else [])
        a_b = np.vstack(rows)
        out = np.vstack([self.af * fe_in, xs1])
        names = (
            "xs",
            "vm",
            *(f"fe{i + 1}" for i in range(d)),
            *(f"vmd{i + 1}" for i in range(m)),
        )
        return StateSpace(
            a_b[:, :n],
            a_b[:, n:],
            out[:, :n],
            out[:, n:],
            names,
            ("vm", "fe"),
            ("fm", "xs"),
            self.te,
        )


class FPController:
    """Force-Position at Te, the paper's update laws (Eq. 32-34).

    Parameters
    ----------
    kfp : float
        Integral (stiffness) gain Kfp (N/m).
    bfp : float
        Proportional (damping) gain Bfp (N·s/m).
    gn : float
        Slave velocity gain Gn (m/(N·s)).
    af, ad : float
        Force and motion scaling factors (dimensionless).
    te : float
        Sampling period (s).
    delay : int
        Transmission delay d in each direction (samples, ``models.TRANSMISSION_DELAY``):
        the master's law reads Vs(k − d) (ΔV(k) = Ad·Vs(k − d) − Vm(k)) and the slave's
        reads Fm(k − d) (Vs(k+1) = Gn·[Fe(k) − Fm(k − d)/Af]); 0: the paper's laws. The
        delay lines are part of the state.
    """

    scheme = "fp"
    STATE_UNITS: ClassVar[dict[str, str]] = {
        "fm": "N",
        "vs": "m/s",
        "xs": "m",
        "dx": "m",
        "dv": "m/s",
        "fmd": "N",
        "vsd": "m/s",
    }

    def __init__(
        self,
        kfp: float,
        bfp: float,
        gn: float,
        af: float,
        ad: float,
        te: float,
        delay: int = 0,
    ) -> None:
        self.kfp = check_positive("kfp", kfp)
        self.bfp = check_positive("bfp", bfp)
        self.gn = check_positive("gn", gn)
        self.af = check_positive("af", af)
        self.ad = check_positive("ad", ad)
        self.te = _te(te)
        self.delay = _delay(delay)
        self._h = 0.5 * self.te
        self.reset()

    def reset(self) -> None:
        """Zero state: no force, the slave at rest at its start, the coupling unstretched."""
        self.fm = 0.0  # Fm(k), computed at k − 1 (N)
        self.vs = 0.0  # Vs(k), computed at k − 1 (m/s)
        self.xs = 0.0  # Xs(k), the stage's reference (m)
        self.dx = 0.0  # ΔX(k − 1) (m)
        self.dv = 0.0  # ΔV(k − 1) (m/s)
        # In transit, oldest first: Fm(k − d) … Fm(k − 1) and Vs(k − d) … Vs(k − 1).
        self.fm_line = [0.0] * self.delay
        self.vs_line = [0.0] * self.delay

    def step(self, vm: float, fe: float) -> tuple[float, float]:
        """One sample: read vm (m/s) and fe (N); return Fm(k) (N) and Xs(k) (m)."""
        h = self._h
        fm = self.fm
        vs = self.vs
        xs = self.xs
        if self.delay:
            fm_in = self.fm_line.pop(0)
            vs_in = self.vs_line.pop(0)
            self.fm_line.append(fm)
            self.vs_line.append(vs)
        else:
            fm_in, vs_in = fm, vs
        dv = self.ad * vs_in - vm
        dx = self.dx + h * (dv + self.dv)
        self.fm = self.bfp * dv + self.kfp * dx
        vs1 = self.gn * (fe - fm_in / self.af)
        self.xs = xs + h * (vs1 + vs)
        self.vs = vs1
        self.dx = dx
        self.dv = dv
        return fm, xs

    @property
    def state(self) -> dict[str, float]:
        """fm (N), vs (m/s), xs (m), dx (m), dv (m/s), and the delay lines fmd1.., vsd1.."""
        out = {"fm": self.fm, "vs": self.vs, "xs": self.xs, "dx": self.dx, "dv": self.dv}
        out.update({f"fmd{i + 1}": v for i, v in enumerate(self.fm_line)})
        out.update({f"vsd{i + 1}": v for i, v in enumerate(self.vs_line)})
        return out

    def parameters(self) -> dict[str, float]:
        """kfp (N/m), bfp (N·s/m), gn (m/(N·s)), af, ad (dimensionless), te (s), delay."""
        out = {
            "kfp": self.kfp,
            "bfp": self.bfp,
            "gn": self.gn,
            "af": self.af,
            "ad": self.ad,
            "te": self.te,
        }
        if self.delay:
            out["delay"] = float(self.delay)
        return out

    def state_space(self) -> StateSpace:
        """x = (Fm(k), Vs(k), Xs(k), ΔX(k−1), ΔV(k−1), Fm(k−d)…Fm(k−1), Vs(k−d)…Vs(k−1)).

        u = (vm, fe), y = (fm, xs), D = 0.
        """
        h, ad, af, kfp, bfp, gn = self._h, self.ad, self.af, self.kfp, self.bfp, self.gn
        d = self.delay
        n = 5 + 2 * d
        # Each new state as a row over (states | vm, fe); the signals the laws read.
        fm_in = np.zeros(n + 2)
        vs_in = np.zeros(n + 2)
        fm_in[0 if d == 0 else 5] = 1.0
        vs_in[1 if d == 0 else 5 + d] = 1.0
        vm = np.zeros(n + 2)
        vm[n] = 1.0
        fe = np.zeros(n + 2)
        fe[n + 1] = 1.0
        unit = np.eye(n + 2)
        dv = ad * vs_in - vm
        dx = unit[3] + h * unit[4] + h * dv
        fm1 = bfp * dv + kfp * dx
        vs1 = gn * fe - (gn / af) * fm_in
        xs1 = unit[2] + h * unit[1] + h * vs1
        rows = [fm1, vs1, xs1, dx, dv]
        for line, newest in ((5, 0), (5 + d, 1)):  # each line shifts, the newest enters
            rows += [unit[line + i + 1] for i in range(d - 1)] + ([unit[newest]] if d else [])
        m = np.vstack(rows)
        c = np.zeros((2, n))
        c[0, 0] = 1.0
        c[1, 2] = 1.0
        names = (
            "fm",
            "vs",
            "xs",
            "dx",
            "dv",
            *(f"fmd{i + 1}" for i in range(d)),
            *(f"vsd{i + 1}" for i in range(d)),
        )
        return StateSpace(
            m[:, :n], m[:, n:], c, np.zeros((2, 2)), names, ("vm", "fe"), ("fm", "xs"), self.te
        )


def controller_from(
    result: Any, plant: Plant | None = None, *, gains: Mapping[str, float] | None = None
) -> DFFController | FPController:
    """The controller a tuning result describes (or its scaling with given FP gains).

    Parameters
    ----------
    result : Mapping or object with ``to_dict()``
        A ``solver.TuneResult`` or its dict: ``scheme``, ``scaling`` {af, ad} and, for FP,
        ``gains`` {kfp, bfp, gn}.
    plant : models.Plant, optional
        For the sampling period Te and the transmission delay (``plant.delay``); None: the
        paper's (5 ms, no delay).
    gains : Mapping, optional
        FP gains {kfp (N/m), bfp (N·s/m), gn (m/(N·s))} to use instead of the result's.

    Returns
    -------
    DFFController or FPController
    """
    d = result.to_dict() if hasattr(result, "to_dict") else result
    if not isinstance(d, Mapping):
        raise ValidationError("result", f"must be a tuning result, got {type(result).__name__}")
    p = resolve_plant(plant)
    te = p.te
    scaling = d.get("scaling") or {}
    af, ad = scaling.get("af"), scaling.get("ad")
    if af is None or ad is None:
        raise ValidationError("scaling", "the result has no scaling {af, ad}")
    scheme = d.get("scheme")
    if scheme == "dff":
        if gains is not None:
            raise ValidationError("gains", "DFF has no gains: Fm = Af*Fe, Vs = Vm/Ad")
        return DFFController(af, ad, te, p.delay, p.delay)
    if scheme != "fp":
        raise ValidationError("scheme", f"must be fp or dff, got {scheme!r}")
    g = gains if gains is not None else d.get("gains")
    if not g:
        raise ValidationError(
            "gains", "the result has no gains (status infeasible?): give {kfp, bfp, gn}"
        )
    return FPController(g["kfp"], g["bfp"], g["gn"], af, ad, te, p.delay)
