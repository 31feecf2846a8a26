"""The linear loop built from python-control's primitives, for cross-checks and baselines.

In the linear regime (law "linear", contact from the start, no saturation, the operator's
force prescribed) the sampled loop is linear and time-invariant. ``linear_loop`` builds it
independently of ``sim.devices`` and ``sim.loop``: the devices discretized by
``control.c2d(..., "zoh")``, the controller's own state space, and ``control.interconnect``;
``control.forced_response`` of it must equal ``sim.approach_retract``'s series.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..models import Plant
from .controllers import Controller
from .operator import Hand

__all__ = ["linear_loop"]


# Not factored: a spelled-out signature (help(), IDEs and mypy read each argument).
def linear_loop(
    controller: Controller,
    kc: float,
    plant: Plant,
    *,
    hand: Hand | None = None,
    sample_stiffness: float | None = None,
    sample_damping: float = 0.0,
    sample_mass: float = 0.0,
) -> Any:
    """The closed loop in contact, from the operator's force to the recorded signals.

    Parameters
    ----------
    controller : Controller
        The coupling (its ``state_space()`` is used).
    kc : float
        Cantilever stiffness (N/m).
    plant : models.Plant
        Devices and Te (s).
    hand : Hand, optional
        A hand holding the handle around its start (force mode).
    sample_stiffness : float, optional
        Stiffness of the sample in series with the cantilever (N/m); None: rigid.
    sample_damping : float
        Damping of the sample (N·s/m); needs ``sample_stiffness``.
    sample_mass : float
        Mass of the sample (kg), moving with the tip; needs ``sample_stiffness``.

    Returns
    -------
    control.StateSpace
        Discrete (dt = Te); input ``fop`` (N); outputs ``xm`` (m), ``vm`` (m/s), ``fm``
        (N), ``xs`` (m), ``xs_ref`` (m), ``fe`` (N).
    """
    import control

    te = plant.te
    if hand is not None and not hand.held:
        hand = None
    mh, bh, kh = (0.0, 0.0, 0.0) if hand is None else (hand.mass, hand.damping, hand.stiffness)
    m = plant.mv + mh
    master = control.ss(
        [[0.0, 1.0], [-kh / m, -(plant.bv + bh) / m]],
        [[0.0], [1.0 / m]],
        np.eye(2),
        np.zeros((2, 1)),
        inputs=["f"],
        outputs=["xm", "vm"],
        name="master",
    )
    t1, t2 = plant.tau1, plant.tau2
    a = [[0.0, 1.0], [-1.0 / (t1 * t2), -(t1 + t2) / (t1 * t2)]]
    b = [[0.0], [1.0 / (t1 * t2)]]
    if sample_mass > 0.0:
        if sample_stiffness is None:
            raise ValueError("sample_mass needs sample_stiffness")
        ks, bs, ms = sample_stiffness, sample_damping, sample_mass
        # u (the sample's displacement) and w = du/dt: ms·dw/dt = kc·(xs − u) − ks·u − bs·w
        a = [
            [*a[0], 0.0, 0.0],
            [*a[1], 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [kc / ms, 0.0, -(kc + ks) / ms, -bs / ms],
        ]
        b = [*b, [0.0], [0.0]]
        stage = control.ss(a, b, [[1.0, 0.0, 0.0, 0.0], [-kc, 0.0, kc, 0.0]], [[0.0], [0.0]])
    elif sample_damping > 0.0:
        if sample_stiffness is None:
            raise ValueError("sample_damping needs sample_stiffness")
        ks, bs = sample_stiffness, sample_damping
        a = [[*a[0], 0.0], [*a[1], 0.0], [kc / bs, 0.0, -(kc + ks) / bs]]
        b = [*b, [0.0]]
        # fe = kc·(u − xs)
        stage = control.ss(a, b, [[1.0, 0.0, 0.0], [-kc, 0.0, kc]], [[0.0], [0.0]])
    else:
        keq = kc if sample_stiffness is None else 1.0 / (1.0 / kc + 1.0 / sample_stiffness)
        stage = control.ss(a, b, [[1.0, 0.0], [-keq, 0.0]], [[0.0], [0.0]])
    stage = control.ss(
        stage.A, stage.B, stage.C, stage.D, inputs=["xs_ref"], outputs=["xs", "fe"], name="stage"
    )
    sd = controller.state_space()
    ctrl = control.ss(
        sd.a, sd.b, sd.c, sd.d, te, inputs=["vm", "fe"], outputs=["fm", "xs_ref"], name="ctrl"
    )
    master_d = control.c2d(master, te, "zoh")
    stage_d = control.c2d(stage, te, "zoh")
    add = control.summing_junction(inputs=["fm", "fop"], output="f", dt=te, name="sum")
    return control.interconnect(
        [master_d, stage_d, ctrl, add],
        inplist=["fop"],
        outlist=["xm", "vm", "fm", "xs", "xs_ref", "fe"],
        inputs=["fop"],
        outputs=["xm", "vm", "fm", "xs", "xs_ref", "fe"],
        dt=te,
        name="loop",
    )
