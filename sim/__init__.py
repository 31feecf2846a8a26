"""bilatune.sim: the paper's loops in time, and the discrete controllers a lab embeds.

The approach-retract experiments of the paper (Figs. 8-10, 15, 16) simulated at the
coupling's sampling period: the haptic master and the nanotranslator integrated exactly
under zero-order hold, a quasi-static cantilever with van der Waals pull-in, a DMT contact
with adhesion and pull-off, the operator's motion through a hand impedance, and the force
sent saturated; the passive hand and sample that make a failing certificate grow
(``destabilizing_pair``, on the same loop: ``loop_poles``). The controllers are small state
machines (``DFFController``, ``FPController``), exported as JSON coefficients or a C header
(``to_json``, ``to_c_header``). Imports models/ only. All quantities SI; positions and forces are
positive away from the sample (repulsion is positive, as in the paper's plots).

>>> from bilatune import sim
>>> c = sim.DFFController(af=0.12e6, ad=0.05e6, te=0.005)
>>> r = sim.approach_retract(c, 2.4, experiment={"interaction": {"pull_off": 1.08e-6}})
>>> r.verdict.bounded, round(r.event("pull_off")["force_felt"], 3)
(True, -0.13)
"""

from .approach import approach_retract
from .controllers import Controller, DFFController, FPController, StateSpace, controller_from
from .destabilize import (
    Destabilizing,
    Termination,
    destabilizing_pair,
    loop_matrix,
    loop_poles,
    pair_experiment,
)
from .devices import Block, master_block, sample_block, stage_block, zoh
from .experiment import MAX_SAMPLES, Experiment, coerce_experiment
from .export import FORMAT, from_json, to_c_header, to_json
from .interaction import LAWS, Interaction, TipSample, vdw_force, vdw_gradient
from .linear import linear_loop
from .loop import DIVERGENCE, SERIES, Trace, run
from .operator import MODES, Hand, Operator, OperatorModel
from .result import SimulationResult
from .verdict import Oscillation, Verdict, chatter, judge, oscillation

__all__ = [
    "DIVERGENCE",
    "FORMAT",
    "LAWS",
    "MAX_SAMPLES",
    "MODES",
    "SERIES",
    "Block",
    "Controller",
    "DFFController",
    "Destabilizing",
    "Experiment",
    "FPController",
    "Hand",
    "Interaction",
    "Operator",
    "OperatorModel",
    "Oscillation",
    "SimulationResult",
    "StateSpace",
    "Termination",
    "TipSample",
    "Trace",
    "Verdict",
    "approach_retract",
    "chatter",
    "coerce_experiment",
    "controller_from",
    "destabilizing_pair",
    "from_json",
    "judge",
    "linear_loop",
    "loop_matrix",
    "loop_poles",
    "master_block",
    "oscillation",
    "pair_experiment",
    "run",
    "sample_block",
    "stage_block",
    "to_c_header",
    "to_json",
    "vdw_force",
    "vdw_gradient",
    "zoh",
]
