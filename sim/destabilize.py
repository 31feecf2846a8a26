"""Destabilizing terminations: a passive hand and a passive sample that make a coupling grow.

Llewellyn's conditions are necessary and sufficient for absolute stability: where one fails
at ω, passive terminations exist that put a pole of the coupled loop on the unit circle at
z = e^{jωTe}. ``destabilizing_pair`` builds them as physical elements and proves the growth
on the very loop ``sim.run`` integrates.

The loop (``loop_matrix``), force-driven, contact from the start (law "linear", gap 0, no
saturation), sampled at Te:
- the hand is a mass mh, a damper bh and a spring kh (to the start) on the handle: it
  combines with the device's Mv, Bv under the same zero-order hold on the force sent
  (``sim.devices.master_block``): (Mv + mh)·v̇m = fm − (Bv + bh)·vm − kh·xm;
- the sample is a mass ms on a spring ks and a damper bs behind the cantilever kc, bonded to
  the tip; the stage N(s) holds its reference (``sim.devices.sample_block``); the force
  sensor reads fe = kc·(u − xs) at the samples;
- the controller is ``FPController``'s (or ``DFFController``'s) difference equations.
Its transition matrix is the simulator's, term for term, so its eigenvalues (the roots of the
loop's characteristic polynomial in z) are the modes the simulation shows.

Construction at a frequency ω where a condition fails (the certificate's two-port
p_ij(e^{jωTe}), ``models.admittance``):
1. the sample: with C2 = Re p22 > 0, the lossless environment admittance Ye that minimizes
   the real part of port 1's input admittance Y1 = p11 − p12·p21/(Ye + p22) (the minimum is
   C3/(2·C2) < 0, Llewellyn's C3 made explicit), realized behind the cantilever as a mass or
   a spring (1/Zs = Ye − jω/kc);
2. the hand: Zh = −1/Y1 on the simulated loop with that sample (exact, from its matrices),
   realized as (mh, bh, kh) ≥ 0 by matching the zero-order-hold impedance the hand adds at
   z = e^{jωTe}: a pole of the loop is then on the unit circle. A hand acts through the
   hold, which turns its impedance by about ωTe/2: only frequencies where
   Re(Y1·e^{jωTe/2}) < 0 can work, tried inside the certificate's band first, then the
   deepest above it;
3. the hand's damping lowered by ``DAMPING_CUT`` (never below the operator damping the
   certificate assumed): the pole leaves the circle. It is kept only when the eigenvalues
   of the loop with these terminations have |z| > 1.
With a transmission delay the controller carries it (``FPController(delay=)``) and the
two-port is the delayed one (``models.TRANSMISSION_DELAY``).
With C2 < 0 (port 2 itself active) the sample alone closes the loop: −1/p22's realization
behind the cantilever, matched on the simulated loop, its damping then lowered (the hand a
damper of the operator damping, or none).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ParamSpec, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..models import Plant, admittance, llewellyn
from ..models._section import Section, out, section
from .controllers import DFFController, FPController, StateSpace
from .devices import master_block, sample_block, stage_block

__all__ = [
    "DAMPING_CUT",
    "Destabilizing",
    "LoopPole",
    "PlantUsed",
    "Termination",
    "destabilizing_pair",
    "loop_matrix",
    "loop_poles",
    "pair_experiment",
]

#: Fraction of the hand's damping removed to move the pole off the unit circle.
DAMPING_CUT = 0.5
#: Frequencies tried, log-spaced over the failing part of (w_c, FREQ_TOP·π/Te).
FREQ_POINTS = 48
FREQ_TOP = 0.95
#: Frequencies above the band at which a construction is attempted, deepest failure first.
MAX_TRIES = 8
#: Frequencies tried inside the band (between the first failure and the band's top).
BAND_POINTS = 12
#: A pole counts as outside the unit circle when |z| exceeds 1 by this much (rounding of the
#: eigenvalues of a ~10×10 matrix is ~1e-14).
OUTSIDE = 1e-9


@dataclass(frozen=True)
class Termination(Section):
    """A passive mass-spring-damper (every coefficient ≥ 0)."""

    mass: float = out(unit="kg", help="Mass", required=True)
    damping: float = out(unit="N·s/m", help="Damping", required=True)
    stiffness: float = out(unit="N/m", help="Stiffness", required=True)

    def impedance(self, w: float) -> complex:
        """Its continuous impedance m·jω + b + k/(jω) at ``w`` (rad/s), N·s/m."""
        return complex(self.damping, self.mass * w - self.stiffness / w)


# Not factored: alike in shape only; each field declares its own unit, help and bounds.
@dataclass(frozen=True)
class PlantUsed(Section):
    """The devices, the sampling period and the delay a result is about."""

    mv: float = out(unit="kg", help="Mass of the haptic master Mv", required=True)
    bv: float = out(unit="N·s/m", help="Viscous friction of the haptic master Bv", required=True)
    tau1: float = out(unit="s", help="First time constant of the nanotranslator", required=True)
    tau2: float = out(unit="s", help="Second time constant of the nanotranslator", required=True)
    te: float = out(unit="s", help="Sampling period Te", required=True)
    delay: int = out(
        "int", help="Transmission delay in each direction, in samples (count)", required=True
    )

    @classmethod
    def of(cls, plant: Plant) -> PlantUsed:
        """The section of a ``models.Plant``."""
        return cls(**{f.name: getattr(plant, f.name) for f in dataclasses.fields(cls)})


@dataclass(frozen=True)
class LoopPole(Section):
    """A pole z of the sampled loop."""

    re: float = out(help="Real part of z", required=True)
    im: float = out(help="Imaginary part of z (≥ 0: the upper one of the pair)", required=True)
    modulus: float = out(help="|z|: > 1 grows", required=True)
    growth_rate: float = out(unit="1/s", help="ln|z|/Te: the envelope's e^(σt)", required=True)
    frequency: float = out(unit="Hz", help="|arg z|/(2π·Te)", required=True)

    @classmethod
    def of(cls, z: complex, te: float) -> LoopPole:
        """The section of pole ``z`` of a loop sampled at ``te`` (s)."""
        return cls(
            re=z.real,
            im=z.imag,
            modulus=abs(z),
            growth_rate=math.log(abs(z)) / te,
            frequency=abs(math.atan2(z.imag, z.real)) / (2.0 * math.pi * te),
        )


@dataclass(frozen=True)
class Destabilizing(Section):
    """Passive terminations that make the coupling grow, where the certificate fails."""

    found: bool = out("bool", help="A pair was built and its pole verified |z| > 1", required=True)
    reason: str = out("str", help="How it was built, or why none could be", required=True)
    plant: PlantUsed | None = section(
        PlantUsed, "The plant of the loop; null when none was found", required=False
    )
    hand: Termination | None = section(
        Termination,
        "The operator's hand on the handle, under the device's zero-order hold (simulate: "
        "experiment.hand); null when none was found",
        required=False,
    )
    environment: Termination | None = section(
        Termination,
        "The sample behind the cantilever, bonded to the tip (simulate: "
        "experiment.interaction law linear, sample_mass, sample_damping, sample_stiffness); "
        "null when none was found",
        required=False,
    )
    w: float | None = out(
        unit="rad/s",
        help="Frequency of the construction, where the condition fails; null when none was found",
    )
    in_band: bool | None = out(
        "bool",
        help="The pair was built inside the certificate's band (false: above it, where the "
        "failure inside was too shallow for a hand acting through the device's hold); null "
        "when none was found or no band was given",
    )
    condition: str | None = out(
        "str", help="The failing condition used: c1, c2 or c3; null when none was found"
    )
    pole: LoopPole | None = section(
        LoopPole,
        "The loop's pole of largest modulus with these terminations (force-driven, in "
        "contact, no saturation); null when none was found",
        required=False,
    )

    _OMIT_NONE = frozenset({"plant", "hand", "environment", "w", "in_band", "condition", "pole"})

    @property
    def growth_rate(self) -> float | None:
        """ln|z|/Te (1/s) of the pole."""
        return None if self.pole is None else self.pole.growth_rate

    @property
    def frequency(self) -> float | None:
        """|arg z|/(2π·Te) (Hz) of the pole."""
        return None if self.pole is None else self.pole.frequency

    def experiment(self, duration: float = 10.0, push_force: float = 1e-3) -> dict[str, Any]:
        """``simulate``'s experiment running this pair (force-driven, in contact).

        Pass it with the same gains, scaling and ``plant``; the run grows at ``pole``'s rate.

        Parameters
        ----------
        duration : float
            Simulated time (s).
        push_force : float
            The step of force on the handle that starts the motion (N).
        """
        if not self.found or self.environment is None:
            raise ValueError(f"no destabilizing pair: {self.reason}")
        hand = None if self.hand is None else self.hand.to_dict()
        return pair_experiment(hand, self.environment.to_dict(), duration, push_force)


def _none(reason: str) -> Destabilizing:
    return Destabilizing(found=False, reason=reason)


def pair_experiment(
    hand: Mapping[str, float] | None,
    environment: Mapping[str, float],
    duration: float = 10.0,
    push_force: float = 1e-3,
) -> dict[str, Any]:
    """The experiment that runs a hand and a sample as ``loop_matrix`` models them.

    Force-driven (a step of ``push_force`` starts the motion), in contact from the start
    (law "linear", gap 0), no saturation: the sampled loop is linear, its poles are
    ``loop_poles``.

    Parameters
    ----------
    hand : Mapping or None
        {mass (kg), damping (N·s/m), stiffness (N/m)}; None: no hand.
    environment : Mapping
        The sample behind the cantilever: {mass (kg), damping (N·s/m), stiffness (N/m)}.
    duration : float
        Simulated time (s).
    push_force : float
        The step of force on the handle (N).

    Returns
    -------
    dict
        ``experiment`` of ``sim.approach_retract`` and ``solver.simulate``.
    """
    return {
        "duration": duration,
        "gap": 0.0,
        "saturation": None,
        "hand": {"held": False} if hand is None else {"held": True, **hand},
        "operator": {"mode": "force", "push_force": push_force},
        "interaction": {
            "law": "linear",
            "sample_mass": environment["mass"],
            "sample_damping": environment["damping"],
            "sample_stiffness": environment["stiffness"],
        },
    }


def _stage(
    plant: Plant, kc: float, sample: Termination | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Stage (and sample) transition Φ, reference input Γ and the force row, as ``sim.run``."""
    if sample is not None:
        dyn = sample_block(plant, kc, sample.stiffness, sample.damping, 0.0, sample.mass)
        if dyn is not None:
            phi = np.array(dyn.phi)
            row = np.zeros(len(dyn.states))
            row[0], row[2] = -kc, kc  # fe = kc·(u − xs)
            return phi, np.array(dyn.gamma)[:, 0], row
    st = stage_block(plant)
    keq = kc if sample is None else 1.0 / (1.0 / kc + 1.0 / sample.stiffness)
    return np.array(st.phi), np.array(st.gamma)[:, 0], np.array([-keq, 0.0])


def _master(plant: Plant, hand: Termination | None) -> tuple[NDArray[Any], NDArray[Any]]:
    h = hand or Termination(0.0, 0.0, 0.0)
    blk = master_block(plant, h.mass, h.damping, h.stiffness)
    # xd stays at the start (force mode): the (xm, vm) block and the force's column.
    return np.array(blk.phi)[:2, :2], np.array(blk.gamma)[:2, 0]


def loop_matrix(
    controller: FPController | DFFController,
    kc: float,
    plant: Plant,
    hand: Termination | None = None,
    sample: Termination | None = None,
) -> NDArray[np.float64]:
    """Transition matrix of the sampled loop with a hand and a sample (see the module).

    Parameters
    ----------
    controller : FPController or DFFController
    kc : float
        Cantilever stiffness (N/m).
    plant : models.Plant
        Devices and Te (s).
    hand : Termination, optional
        The hand on the handle; None: no hand.
    sample : Termination, optional
        The sample behind the cantilever (stiffness > 0); None: rigid.

    Returns
    -------
    numpy.ndarray
        x(k+1) = A·x(k), x = (controller's states, xm, vm, the stage's and sample's states).
    """
    return _assemble(controller.state_space(), _master(plant, hand), _stage(plant, kc, sample))


def _assemble(
    sd: StateSpace,
    master: tuple[NDArray[Any], NDArray[Any]],
    stage: tuple[NDArray[Any], NDArray[Any], NDArray[Any]],
) -> NDArray[np.float64]:
    """``loop_matrix`` from the controller's matrices and the blocks' (reused by a search)."""
    phm, gm = master
    phs, gs, fe_row = stage
    nc, ns = sd.a.shape[0], phs.shape[0]
    n = nc + 2 + ns
    u = np.zeros((2, n))  # (vm, fe) read at the sample
    u[0, nc + 1] = 1.0
    u[1, nc + 2 :] = fe_row
    y = np.zeros((2, n))  # (fm, xs_ref)
    y[:, :nc] = sd.c
    y += sd.d @ u
    a = np.zeros((n, n))
    a[:nc, :nc] = sd.a
    a[:nc] += sd.b @ u
    a[nc : nc + 2, nc : nc + 2] = phm
    a[nc : nc + 2] += np.outer(gm, y[0])
    a[nc + 2 :, nc + 2 :] = phs
    a[nc + 2 :] += np.outer(gs, y[1])
    return a


_P = ParamSpec("_P")
_R = TypeVar("_R")


def _arguments_of(of: Callable[_P, object]) -> Callable[[Callable[..., _R]], Callable[_P, _R]]:
    """Give a function that passes its arguments on to ``of`` the signature of ``of``.

    Its own return annotation is kept; mypy, ``help()`` and ``inspect.signature`` see ``of``'s
    parameters.
    """

    def decorate(f: Callable[..., _R]) -> Callable[_P, _R]:
        own = inspect.signature(f).return_annotation
        f.__signature__ = inspect.signature(of).replace(return_annotation=own)  # type: ignore[attr-defined]
        return f

    return decorate


@_arguments_of(loop_matrix)
def loop_poles(*args: Any, **kwargs: Any) -> NDArray[np.complex128]:
    """The poles of ``loop_matrix`` (its eigenvalues, same arguments), largest modulus first."""
    z = np.linalg.eigvals(loop_matrix(*args, **kwargs))
    return np.asarray(z[np.argsort(-np.abs(z))], dtype=np.complex128)


def _port1_admittance(
    sd: StateSpace,
    master: tuple[NDArray[Any], NDArray[Any]],
    kc: float,
    plant: Plant,
    sample: Termination | None,
    z0: complex,
) -> complex:
    """Vm/Fop at z0 of the loop without a hand (``master``): a force Fop held with fm."""
    a = _assemble(sd, master, _stage(plant, kc, sample))
    nc = sd.a.shape[0]
    gm = master[1]
    b = np.zeros(a.shape[0])
    b[nc : nc + 2] = gm
    x = np.linalg.solve(z0 * np.eye(a.shape[0]) - a, b.astype(np.complex128))
    return complex(x[nc + 1])


def _hand_impedance(plant: Plant, hand: Termination, z0: complex) -> complex:
    """The discrete impedance a hand adds at z0: 1/V_h(z0) − 1/V(z0), both under ZOH."""

    def adm(h: Termination | None) -> complex:
        phi, gam = _master(plant, h)
        x = np.linalg.solve(z0 * np.eye(2) - phi, gam.astype(np.complex128))
        return complex(x[1])

    return 1.0 / adm(hand) - 1.0 / adm(None)


def _newton(
    resid: Callable[[list[float]], complex],
    x0: list[float],
    free: tuple[int, int],
    scale: float,
    positive: int,
) -> Termination | None:
    """Newton on two of (mass, damping, stiffness), the third held, for resid(x) = 0.

    None unless it converges to every coefficient ≥ 0 and coefficient ``positive`` > 0.
    """
    x = list(x0)
    for _ in range(30):
        f = resid(x)
        if abs(f) <= 1e-13 * scale:
            break
        cols = []
        for i in free:
            dx = max(1e-7 * abs(x[i]), 1e-12)
            xp = list(x)
            xp[i] += dx
            cols.append((resid(xp) - f) / dx)
        jac = np.array([[cols[0].real, cols[1].real], [cols[0].imag, cols[1].imag]])
        try:
            step = np.linalg.solve(jac, [-f.real, -f.imag])
        except np.linalg.LinAlgError:
            return None
        for i, d in zip(free, step, strict=True):
            x[i] += float(d)
        if not all(math.isfinite(v) for v in x):
            return None
    if min(x) < 0.0 or x[positive] <= 0.0 or abs(resid(x)) > 1e-9 * scale:
        return None
    return Termination(*x)


def _newton_hand(
    plant: Plant, target: complex, z0: complex, x0: list[float], free: tuple[int, int]
) -> Termination | None:
    """Newton on two of (mh, bh, kh), the third held, for a ZOH impedance ``target``."""

    def resid(v: list[float]) -> complex:
        return _hand_impedance(plant, Termination(*v), z0) - target

    return _newton(resid, x0, free, abs(target), 1)


def _realize_hand(plant: Plant, target: complex, w: float) -> Termination | None:
    """(mh, bh, kh) ≥ 0, bh > 0, whose ZOH impedance at e^{jωTe} is ``target``; None if none.

    Under the zero-order hold a spring on the handle also dissipates (≈ kh·Te/2 of real part)
    and a mass gives back (≈ −mh·ω²·Te/2): first a damper and one reactive element, then, if
    that needs a negative damper, a damper at the continuous estimate with a mass and a spring.
    """
    if target.real <= 0.0:
        return None
    z0 = complex(np.exp(1j * w * plant.te))
    b = target.real
    if target.imag >= 0.0:
        first = _newton_hand(plant, target, z0, [target.imag / w, b, 0.0], (0, 1))
    else:
        first = _newton_hand(plant, target, z0, [0.0, b, -target.imag * w], (1, 2))
    if first is not None:
        return first
    k0 = max(-target.imag * w, 0.0)
    m0 = max(target.imag / w, 0.0) + b / (w * w * plant.te)
    return _newton_hand(plant, target, z0, [m0, b, k0], (0, 2))


def _realize_sample(ye: complex, w: float, kc: float) -> Termination | None:
    """The sample whose series with the cantilever has admittance ``ye`` at jω; None: none.

    1/Zs = ye − jω/kc; Zs = bs + j(ms·ω − ks/ω), ks > 0 kept (a sample without a spring is
    not one the simulator takes): a positive reactance takes a mass on a spring of a
    hundredth of its reactance.
    """
    inv = ye - 1j * w / kc
    if inv == 0:
        return None
    zs = 1.0 / inv
    bs = zs.real if zs.real > 0.0 else 0.0
    x = zs.imag
    if x < 0.0:
        return Termination(0.0, bs, -x * w)
    ks = 0.01 * x * w if x > 0.0 else 0.01 * kc
    return Termination((x + ks / w) / w, bs, ks)


def _port2_gain(sd: StateSpace, master: tuple[NDArray[Any], NDArray[Any]], z0: complex) -> complex:
    """xs_ref/fe at z0 of the controller with the master (and its hand): port 2 opened."""
    n = sd.a.shape[0]
    g = sd.c @ np.linalg.solve(z0 * np.eye(n) - sd.a, sd.b.astype(np.complex128)) + sd.d
    phi, gam = master
    v = complex(np.linalg.solve(z0 * np.eye(2) - phi, gam.astype(np.complex128))[1])
    return complex(g[1, 1] + g[1, 0] * v * g[0, 1] / (1.0 - g[0, 0] * v))


def _sample_gain(plant: Plant, kc: float, sample: Termination, z0: complex) -> complex:
    """fe/xs_ref at z0 of the stage with the sample behind the cantilever (sampled force)."""
    phi, gam, row = _stage(plant, kc, sample)
    n = phi.shape[0]
    return complex(row @ np.linalg.solve(z0 * np.eye(n) - phi, gam.astype(np.complex128)))


def _realize_sample_on_loop(
    plant: Plant, kc: float, target: complex, z0: complex, guess: Termination
) -> Termination | None:
    """A sample (ms, bs, ks ≥ 0, bs > 0) whose fe/xs_ref at z0 is ``target``; None: none."""

    def resid(v: list[float]) -> complex:
        return _sample_gain(plant, kc, Termination(*v), z0) - target

    x0 = [guess.mass, max(guess.damping, 1e-9), guess.stiffness]
    free = (1, 0) if guess.mass > 0.0 else (1, 2)
    return _newton(resid, x0, free, abs(target), 1)


def _port2_pair(
    c: FPController,
    kc: float,
    plant: Plant,
    w: float,
    p22: complex,
    b_min: float,
) -> tuple[Termination | None, Termination, complex] | None:
    """Where C2 < 0: the hand a damper b_min (none with 0), the sample closing the loop.

    The sample is −1/p22's realization behind the cantilever, matched on the simulated loop
    (fe/xs_ref = 1/(xs_ref/fe) at e^{jωTe}), its damping then lowered by ``DAMPING_CUT``.
    Returns (hand, sample, the pole of largest modulus outside the unit circle) or None.
    """
    te = plant.te
    z0 = complex(np.exp(1j * w * te))
    hand = None if b_min <= 0.0 else Termination(0.0, b_min, 0.0)
    guess = _realize_sample(-p22, w, kc)
    if guess is None:
        return None
    h22 = _port2_gain(c.state_space(), _master(plant, hand), z0)
    if h22 == 0:
        return None
    sample = _realize_sample_on_loop(plant, kc, 1.0 / h22, z0, guess)
    if sample is None:
        return None
    cut = Termination(sample.mass, sample.damping * (1.0 - DAMPING_CUT), sample.stiffness)
    poles = loop_poles(c, kc, plant, hand, cut)
    out = poles[(np.abs(poles) > 1.0 + OUTSIDE) & (poles.imag > 0.0)]
    if out.size == 0:
        return None
    return hand, cut, complex(out[np.argmax(np.abs(out))])


def destabilizing_pair(
    controller: FPController,
    kc: float,
    plant: Plant,
    w_from: float,
    w_to: float | None = None,
    *,
    operator_damping: float = 0.0,
    band_top: float | None = None,
) -> Destabilizing:
    """A passive hand and sample that make the FP coupling grow (see the module).

    Parameters
    ----------
    controller : FPController
        The coupling.
    kc : float
        Cantilever stiffness (N/m).
    plant : models.Plant
        Devices and Te (s).
    w_from : float
        Lowest frequency to try (rad/s): the certificate's first failure w_c.
    w_to : float, optional
        Highest (rad/s); None: ``FREQ_TOP``·π/Te.
    operator_damping : float
        Least damping of the hand (N·s/m): the conditions are those of the two-port with
        this damper absorbed at port 1, and the hand built keeps at least this much.
    band_top : float, optional
        Top of the certificate's band (rad/s): frequencies inside it are tried first
        (``Destabilizing.in_band`` says where the pair was built).

    Returns
    -------
    Destabilizing
        ``found`` False with the reason when no frequency gives a verified pole.
    """
    te = plant.te
    top = FREQ_TOP * plant.nyquist if w_to is None else min(w_to, FREQ_TOP * plant.nyquist)
    if not w_from < top:
        return _none("no failing frequency below Nyquist")
    c = controller
    lo = w_from * (1.0 + 1e-6)
    grids = []
    if band_top is not None and lo < band_top:
        grids.append(np.geomspace(lo, min(band_top, top), BAND_POINTS))
        lo = min(band_top, top)
    grids.append(np.geomspace(lo, top, FREQ_POINTS))
    w = np.concatenate(grids)
    inside = w <= (np.inf if band_top is None else band_top)
    b_min = operator_damping
    kw: dict[str, Any] = {"delay": c.delay, "operator_damping": b_min}
    c1, c2, c3 = llewellyn(c.af, c.ad, c.kfp, c.bfp, c.gn, w, plant, **kw)
    _, p12, p21, p22 = admittance(c.af, c.ad, c.kfp, c.bfp, c.gn, w, plant, **kw)
    fails = (c1 < 0) | (c2 < 0) | (c3 < 0)
    if not np.any(fails):
        return _none(
            "every Llewellyn condition holds from w_c to Nyquist on the grid: a marginal "
            "failure (a tangency) that no passive pair can turn into a growing pole"
        )
    # The lossless optimum sample (port 1's input admittance then has the real part
    # C3/(2·C2) in the certificate's two-port), and port 1's input admittance Y1 of the
    # simulated loop with it: a physical hand acts through the hold, which turns its
    # impedance by about the half-sample phase ωTe/2, so it can close the loop on Y1 only
    # where Re(Y1·e^{jωTe/2}) < 0. The deepest of those first.
    pw = p12 * p21
    e = np.conj(pw) / np.where(np.abs(pw) > 0, np.abs(pw), 1.0)
    ok = fails & (c2 > 0) & (np.abs(1.0 + e) > 1e-12)
    q = 2.0 * np.where(c2 > 0, c2, 1.0) / np.where(ok, 1.0 + e, 1.0)
    ye = 1j * (q - p22).imag
    cands: list[tuple[float, int, Termination, complex]] = []
    sd, bare = c.state_space(), _master(plant, None)
    for j in np.flatnonzero(ok).tolist():
        sample = _realize_sample(complex(ye[j]), float(w[j]), kc)
        if sample is None:
            continue
        z0 = complex(np.exp(1j * w[j] * te))
        y1 = _port1_admittance(sd, bare, kc, plant, sample, z0)
        turned = (y1 * np.exp(0.5j * w[j] * te)).real / abs(y1)
        if turned < 0.0:
            cands.append((turned, j, sample, y1))
    # Inside the band first (all of them), then the deepest above it.
    cands.sort(key=lambda t: (not inside[t[1]], t[0]))
    n_in = sum(bool(inside[t[1]]) for t in cands)
    best: Destabilizing | None = None
    tried = 0
    for _, i, sample, y1 in cands[: n_in + MAX_TRIES]:
        tried += 1
        wi = float(w[i])
        cond = "c1" if c1[i] < 0 else "c3"
        hand = _realize_hand(plant, -1.0 / y1, wi)
        if hand is None or hand.damping <= b_min:
            continue
        lowered = max(hand.damping * (1.0 - DAMPING_CUT), b_min)
        cut = Termination(hand.mass, lowered, hand.stiffness)
        poles = loop_poles(c, kc, plant, cut, sample)
        out = poles[(np.abs(poles) > 1.0 + OUTSIDE) & (poles.imag > 0.0)]
        if out.size == 0:
            continue
        pole = complex(out[np.argmax(np.abs(out))])
        where = (
            ""
            if band_top is None or inside[i]
            else f", above the band (to {band_top:.4g} rad/s: inside it the failure is too "
            "shallow for a hand acting through the hold)"
        )
        best = Destabilizing(
            found=True,
            reason=f"{cond.upper()} < 0 at {wi:.4g} rad/s{where}: a hand and a sample built "
            f"there put a pole of the sampled loop at |z| = {abs(pole):.6g} (growth "
            f"{math.log(abs(pole)) / te:.4g} 1/s at {np.angle(pole) / (2 * math.pi * te):.4g} "
            "Hz)",
            plant=PlantUsed.of(plant),
            hand=cut,
            environment=sample,
            w=wi,
            in_band=None if band_top is None else bool(inside[i]),
            condition=cond,
            pole=LoopPole.of(pole, te),
        )
        break
    if best is None:
        # Port 2 itself active (C2 < 0): the sample alone closes the loop.
        for i in (
            np.flatnonzero(fails & (c2 < 0) & inside).tolist()
            + np.flatnonzero(fails & (c2 < 0) & ~inside).tolist()
        ):
            found = _port2_pair(c, kc, plant, float(w[i]), complex(p22[i]), b_min)
            tried += 1
            if found is None:
                continue
            hand2, sample2, pole = found
            wi = float(w[i])
            best = Destabilizing(
                found=True,
                reason=f"C2 < 0 at {wi:.4g} rad/s: a sample built there"
                f"{'' if hand2 is None else ' with a hand of damping ' + f'{b_min:g} N·s/m'} "
                f"puts a pole of the sampled loop at |z| = {abs(pole):.6g} (growth "
                f"{math.log(abs(pole)) / te:.4g} 1/s)",
                plant=PlantUsed.of(plant),
                hand=hand2,
                environment=sample2,
                w=wi,
                in_band=None if band_top is None else bool(inside[i]),
                condition="c2",
                pole=LoopPole.of(pole, te),
            )
            break
    if best is not None:
        return best
    return _none(
        f"{int(np.count_nonzero(fails))} frequencies fail from {w_from:.4g} rad/s, but at "
        f"none ({tried} tried) did a passive hand and sample give a verified pole outside "
        "the unit circle: the failure is too shallow to survive the half-sample phase of "
        "the zero-order hold through which a physical hand acts (a marginal case)"
    )
