"""The service's routers, one per resource."""

from . import analyze, identify, meta, pareto, plots, simulate, sweep, tune

__all__ = ["analyze", "identify", "meta", "pareto", "plots", "simulate", "sweep", "tune"]
