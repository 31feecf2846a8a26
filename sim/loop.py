"""The sampled loop of Figs. 3, 4 and 11, run sample by sample.

At each sample k (t = k·Te):
1. the force sensor reads the tip's quasi-static equilibrium at the stage's current position
   (``sim.interaction``), fe(k) = kc·d; the master's encoder gives xm(k), vm(k);
2. the controller (``sim.controllers``) maps (vm(k), fe(k)) to the force fm(k) and the
   stage's position reference xs_ref(k);
3. the haptic device saturates the force (|Fm| ≤ the experiment's saturation) and holds it
   (zero-order hold) on the master; the stage holds its reference (zero-order hold);
4. the operator (``sim.operator``) decides from the force felt what to do until the next
   sample;
5. every continuous part is advanced exactly to the next sample (``sim.devices``).
The tip-sample force reaches the loop only through the sensor; between samples nothing
depends on it, which is why the exact zero-order-hold step is the whole integration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..models import Plant
from .controllers import Controller
from .devices import master_block, sample_block, stage_block
from .experiment import Experiment
from .interaction import TipSample
from .operator import OperatorModel

__all__ = ["DIVERGENCE", "SERIES", "Trace", "run"]

#: The series recorded, with their units, in order.
SERIES = {
    "t": "s",
    "xm": "m",
    "vm": "m/s",
    "fm": "N",
    "fm_command": "N",
    "fop": "N",
    "xs": "m",
    "xs_ref": "m",
    "deflection": "m",
    "fe": "N",
    "af_fe": "N",
}

#: A run stops as diverged past any of these: the stage 1 cm from its start (twice a
#: nanotranslator's range, a thousand times), the handle at 100 m/s, a commanded force of
#: 1e9 N, or anything not finite.
DIVERGENCE = {"xs": 1e-2, "vm": 1e2, "fm_command": 1e9}


@dataclass
class Trace:
    """What one run produced.

    Attributes
    ----------
    series : dict of str to numpy.ndarray
        ``SERIES``, all of the same length (SI).
    events : list of dict
        {kind, t (s), force_tip (N), force_felt (N)} in time order.
    diverged_at : float or None
        Time the run stopped as diverged (s).
    reversed_at : float or None
        Time the operator stopped pressing (s), motion mode.
    """

    series: dict[str, NDArray[np.float64]]
    events: list[dict[str, Any]] = field(default_factory=list)
    diverged_at: float | None = None
    reversed_at: float | None = None


def run(
    controller: Controller,
    kc: float,
    plant: Plant,
    experiment: Experiment,
    progress: Callable[[float], None] | None = None,
) -> Trace:
    """Run the approach-retract of ``experiment`` with ``controller`` (see the module).

    Parameters
    ----------
    controller : Controller
        The coupling; reset first.
    kc : float
        Cantilever stiffness (N/m).
    plant : models.Plant
        Master, nanotranslator and Te (must be the controller's Te).
    experiment : Experiment
        Operator, hand, interaction, duration, saturation.
    progress : callable, optional
        Called with the fraction done (0-1) about a hundred times.

    Returns
    -------
    Trace
    """
    te = plant.te
    n = experiment.samples(te)
    controller.reset()
    step = controller.step
    af = controller.af
    sat = math.inf if experiment.saturation is None else experiment.saturation
    gap = experiment.gap
    op = OperatorModel(experiment.operator, te)
    decide = op.decide
    hand = experiment.hand if experiment.hand.held else None
    rigid = op.motion and hand is None
    mh, bh, kh = (0.0, 0.0, 0.0) if hand is None else (hand.mass, hand.damping, hand.stiffness)
    bv = plant.bv
    master = master_block(plant, mh, bh, kh)
    (p00, p01, p02), (p10, p11, p12), _ = master.phi
    (g00, g01), (g10, g11), _ = master.gamma
    inter = experiment.interaction
    dmt = inter.law == "dmt"
    tip = TipSample(inter, kc, gap) if dmt else None
    ks = inter.sample_stiffness
    dyn = (
        None
        if dmt or ks is None
        else sample_block(plant, kc, ks, inter.sample_damping, gap, inter.sample_mass)
    )
    # The sample's velocity w is a state only with a mass.
    massive = dyn is not None and len(dyn.states) == 4
    s03 = s13 = s23 = s30 = s31 = s32 = s33 = h3 = c3 = 0.0
    if dyn is None:
        stage = stage_block(plant)
        (s00, s01), (s10, s11) = stage.phi
        (h0,), (h1,) = stage.gamma
        s02 = s12 = s20 = s21 = s22 = h2 = c0 = c1 = c2 = 0.0
    elif len(dyn.states) == 3:
        (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = dyn.phi
        (h0, c0), (h1, c1), (h2, c2) = dyn.gamma
    else:
        (
            (s00, s01, s02, s03),
            (s10, s11, s12, s13),
            (s20, s21, s22, s23),
            (s30, s31, s32, s33),
        ) = dyn.phi
        (h0, c0), (h1, c1), (h2, c2), (h3, c3) = dyn.gamma
    # Law linear without a relaxing sample: the tip force is −keq·zb once engaged.
    keq = kc if ks is None else 1.0 / (1.0 / kc + 1.0 / ks)
    engaged = not dmt and gap <= 0.0
    xm = vm = xd = 0.0
    xs = vs = u = w = 0.0
    fe_prev = fm_prev = 0.0
    touching = False  # repulsive contact reported (the "contact" event)
    events: list[dict[str, Any]] = []
    cols: list[list[float]] = [[] for _ in range(len(SERIES) - 1)]
    (a_xm, a_vm, a_fm, a_fc, a_fop, a_xs, a_xr, a_d, a_fe, a_afe) = (c.append for c in cols)
    lim_xs, lim_vm, lim_fm = DIVERGENCE["xs"], DIVERGENCE["vm"], DIVERGENCE["fm_command"]
    diverged_at = None
    every = max(1, n // 100)
    inv_kc = 1.0 / kc
    for k in range(n):
        t = k * te
        zb = gap + xs
        if tip is not None:
            event = tip.update(zb)
            fe = tip.force
            in_contact = tip.contact
            if event is not None:
                events.append({"kind": event, "t": t, "force_tip": fe_prev, "force_felt": fm_prev})
                if event == "pull_off":
                    touching = False
        else:
            if not engaged and zb <= 0.0:
                engaged = True
                u = w = 0.0  # a relaxing sample starts undeformed, at rest
            fe = (kc * (u - zb) if dyn is not None else -keq * zb) if engaged else 0.0
            in_contact = engaged
        fm_cmd, xr = step(vm, fe)
        fm = fm_cmd if -sat <= fm_cmd <= sat else (sat if fm_cmd > 0.0 else -sat)
        if in_contact and not touching and fe >= 0.0:
            touching = True
            events.append({"kind": "contact", "t": t, "force_tip": fe, "force_felt": fm})
        fprof, vd = decide(t, fm, xd, in_contact)
        fop = bv * vd - fm if rigid else fprof + kh * (xd - xm) + bh * (vd - vm)
        a_xm(xm)
        a_vm(vm)
        a_fm(fm)
        a_fc(fm_cmd)
        a_fop(fop)
        a_xs(xs)
        a_xr(xr)
        a_d(fe * inv_kc)
        a_fe(fe)
        a_afe(af * fe)
        fe_prev, fm_prev = fe, fm
        if not (abs(xs) < lim_xs and abs(vm) < lim_vm and abs(fm_cmd) < lim_fm):
            diverged_at = t
            break
        if progress is not None and k % every == 0:
            progress(k / n)
        # Advance every continuous part exactly to the next sample.
        if rigid:
            xd += vd * te
            xm, vm = xd, vd
        else:
            f = fm + fprof
            xm, vm, xd = (
                p00 * xm + p01 * vm + p02 * xd + g00 * f + g01 * vd,
                p10 * xm + p11 * vm + p12 * xd + g10 * f + g11 * vd,
                xd + te * vd,
            )
        if dyn is None:
            xs, vs = s00 * xs + s01 * vs + h0 * xr, s10 * xs + s11 * vs + h1 * xr
        elif not massive:
            xs, vs, u = (
                s00 * xs + s01 * vs + s02 * u + h0 * xr + c0,
                s10 * xs + s11 * vs + s12 * u + h1 * xr + c1,
                s20 * xs + s21 * vs + s22 * u + h2 * xr + c2,
            )
        else:
            xs, vs, u, w = (
                s00 * xs + s01 * vs + s02 * u + s03 * w + h0 * xr + c0,
                s10 * xs + s11 * vs + s12 * u + s13 * w + h1 * xr + c1,
                s20 * xs + s21 * vs + s22 * u + s23 * w + h2 * xr + c2,
                s30 * xs + s31 * vs + s32 * u + s33 * w + h3 * xr + c3,
            )
    if progress is not None:
        progress(1.0)
    m = len(cols[0])
    series = {"t": np.arange(m, dtype=np.float64) * te}
    for name, col in zip(list(SERIES)[1:], cols, strict=True):
        series[name] = np.asarray(col, dtype=np.float64)
    return Trace(series, events, diverged_at, op.reversed_at)
