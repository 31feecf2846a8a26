"""bilatune.solver: certified FP gains by optimization, DFF advice, sweeps.

A request in, a result out: ``tune`` for one cantilever, ``sweep`` for many, ``pareto`` for
the contact/free-motion trade-off, ``analyze`` for given gains, ``simulate`` for the
approach-retract in time (``export_controller`` for what a lab embeds). Imports models/ and
sim/, never app/.
"""

from .analyze import analyze
from .fp import clear_cache
from .options import (
    Band,
    ContactSpec,
    Requirements,
    Scaling,
    TuneOptions,
    Weights,
)
from .pareto import ParetoResult, pareto
from .plotdata import PLOT_KINDS, InfeasiblePlotError, plot_data
from .result import TuneResult
from .simulate import export_controller, simulate
from .sweep import iter_sweep, sweep
from .tune import tune
from .warm import defaults, warmup

__all__ = [
    "PLOT_KINDS",
    "Band",
    "ContactSpec",
    "InfeasiblePlotError",
    "ParetoResult",
    "Requirements",
    "Scaling",
    "TuneOptions",
    "TuneResult",
    "Weights",
    "analyze",
    "clear_cache",
    "defaults",
    "export_controller",
    "iter_sweep",
    "pareto",
    "plot_data",
    "simulate",
    "sweep",
    "tune",
    "warmup",
]
