"""bilatune.solver: certified FP gains by optimization, DFF advice, sweeps.

A request in, a result out: ``tune`` for one cantilever, ``sweep`` for many, ``pareto`` for
the contact/free-motion trade-off, ``analyze`` for given gains, ``plot_data`` for the plots,
``simulate`` for the approach-retract in time (``export_controller`` for what a lab embeds).
Each request's options are defined once (``solver.options``, ``solver.requests``); results are
typed (``solver.result``). Imports models/ and sim/, never app/.

The names below are imported on first use: the option definitions (numpy only) load without
the numerical back ends (CasADi, cvxpy), which the service's front process never needs.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

#: Public name -> the submodule that defines it.
_LAZY: dict[str, str] = {
    "PLOT_KINDS": "plotdata",
    "AnalyzeResult": "result",
    "Band": "options",
    "ContactSpec": "options",
    "Gains": "options",
    "InfeasiblePlotError": "plotdata",
    "KcRange": "options",
    "ParetoResult": "result",
    "SimulateResult": "result",
    "Requirements": "options",
    "Scaling": "options",
    "TuneOptions": "options",
    "TuneResult": "result",
    "Weights": "options",
    "analyze": "analyze",
    "clear_cache": "fp",
    "defaults": "warm",
    "export_controller": "simulate",
    "iter_sweep": "sweep",
    "kc_values": "options",
    "pareto": "pareto",
    "plot_data": "plotdata",
    "simulate": "simulate",
    "sweep": "sweep",
    "tune": "tune",
    "warmup": "warm",
}

__all__ = [
    "PLOT_KINDS",
    "AnalyzeResult",
    "Band",
    "ContactSpec",
    "Gains",
    "InfeasiblePlotError",
    "KcRange",
    "ParetoResult",
    "Requirements",
    "Scaling",
    "SimulateResult",
    "TuneOptions",
    "TuneResult",
    "Weights",
    "analyze",
    "clear_cache",
    "defaults",
    "export_controller",
    "iter_sweep",
    "kc_values",
    "pareto",
    "plot_data",
    "simulate",
    "sweep",
    "tune",
    "warmup",
]

if TYPE_CHECKING:
    from .analyze import analyze
    from .fp import clear_cache
    from .options import (
        Band,
        ContactSpec,
        Gains,
        KcRange,
        Requirements,
        Scaling,
        TuneOptions,
        Weights,
        kc_values,
    )
    from .pareto import pareto
    from .plotdata import PLOT_KINDS, InfeasiblePlotError, plot_data
    from .result import AnalyzeResult, ParetoResult, SimulateResult, TuneResult
    from .simulate import export_controller, simulate
    from .sweep import iter_sweep, sweep
    from .tune import tune
    from .warm import defaults, warmup


class _Package(types.ModuleType):
    """This package, whose functions keep their names when their modules are imported.

    ``tune``, ``sweep``, ``analyze`` and ``pareto`` are functions defined in modules of the
    same names; importing ``solver.tune`` (the module) would bind the module to the package's
    attribute ``tune``. The import system's binding of such a submodule is skipped, so
    ``solver.tune`` is always the function (``sys.modules`` still holds the module).
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if (
            name in _LAZY
            and isinstance(value, types.ModuleType)
            and value.__name__ == f"{__name__}.{name}"
        ):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
