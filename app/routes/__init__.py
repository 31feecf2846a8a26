"""The service's routers, one per resource."""

from . import analyze, meta, pareto, plots, simulate, sweep, tune

__all__ = ["analyze", "meta", "pareto", "plots", "simulate", "sweep", "tune"]
