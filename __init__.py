"""bilatune: certified gains for bilateral haptic coupling in AFM nanomanipulation.

Force-Position gains (Kfp, Bfp, Gn) and scaling factors (Af, Ad) that maximize transparency
under Llewellyn absolute stability, and the Routh-Hurwitz verdict of Direct Force Feedback,
after Bolopion, Cagneau, Haliyo, Régnier, J. Micro-Nano Mech. 4:145-158 (2009). All
quantities are SI (N, m, s, kg, rad/s).

>>> import bilatune
>>> r = bilatune.tune(2.4)            # kc in N/m; everything else: the paper's defaults
>>> r.gains.kfp                       # doctest: +SKIP
110.49...

Subpackages: ``bilatune.models`` (the physics, numpy), ``bilatune.sim`` (the loops in
time, and the controllers a lab embeds), ``bilatune.solver`` (the tuning engine),
``bilatune.identify`` (the rig from its own records) and ``bilatune.app`` (the REST service
and the command line). The names below are imported on first use, so ``import bilatune``
stays cheap for the command line.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"

#: Public name -> the module that defines it (imported on first access).
_LAZY: dict[str, str] = {
    "analyze": "bilatune.solver",
    "clear_cache": "bilatune.solver",
    "defaults": "bilatune.solver",
    "iter_sweep": "bilatune.solver",
    "pareto": "bilatune.solver",
    "simulate": "bilatune.solver",
    "plot_data": "bilatune.solver",
    "sweep": "bilatune.solver",
    "tune": "bilatune.solver",
    "warmup": "bilatune.solver",
    "TuneResult": "bilatune.solver",
    "ValidationError": "bilatune.models",
    "AsyncClient": "bilatune.app.client",
    "AuthenticationError": "bilatune.app.client",
    "BusyError": "bilatune.app.client",
    "Client": "bilatune.app.client",
    "JobError": "bilatune.app.client",
    "RemoteValidationError": "bilatune.app.client",
    "ServiceError": "bilatune.app.client",
    "connect": "bilatune.app.client",
    "ParetoResult": "bilatune.solver",
    "SimulationResult": "bilatune.sim",
    "SimulateResult": "bilatune.solver",
}

# The package's lazy re-exports (the client's are added from _LAZY below).
__all__ = [
    "ParetoResult",
    "SimulateResult",
    "SimulationResult",
    "TuneResult",
    "ValidationError",
    "__version__",
    "analyze",
    "app",
    "clear_cache",
    "defaults",
    "identify",
    "iter_sweep",
    "models",
    "pareto",
    "plot_data",
    "sim",
    "simulate",
    "solver",
    "sweep",
    "tune",
    "warmup",
]
#: The service client's names, lazy like the others (``app.client`` imports httpx).
__all__ += [name for name, module in _LAZY.items() if module == "bilatune.app.client"]

if TYPE_CHECKING:  # what the lazy names resolve to, for type checkers and editors
    from . import app, identify, models, sim, solver
    from .app.client import *  # noqa: F403  (the client's names are its __all__)
    from .models._validate import ValidationError
    from .sim.result import SimulationResult
    from .solver.analyze import analyze
    from .solver.fp import clear_cache
    from .solver.pareto import ParetoResult, pareto
    from .solver.plotdata import plot_data
    from .solver.result import SimulateResult, TuneResult
    from .solver.simulate import simulate
    from .solver.sweep import iter_sweep, sweep
    from .solver.tune import tune
    from .solver.warm import defaults, warmup


#: The subpackages, imported on first access: the names of ``__all__`` that are not lazy
#: names. They are pyproject.toml's package list (tests/packaging checks both lists).
_SUBPACKAGES = frozenset(__all__) - {*_LAZY, "__version__"}


def __getattr__(name: str) -> Any:
    if name in _SUBPACKAGES:
        return importlib.import_module(f"{__name__}.{name}")
    target = _LAZY.get(name)
    if target is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(target), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
