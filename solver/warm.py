"""Defaults of the contract and the warm-up of a worker process's solvers."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from .options import Band, Requirements, Scaling, TuneOptions, Weights

__all__ = ["defaults", "warmup"]


def defaults() -> dict[str, Any]:
    """The default tuning request of the v1 contract (the paper's values, SI units)."""
    o = TuneOptions()
    return {
        "kc": 2.4,
        "scheme": o.scheme,
        "plant": asdict(o.plant),
        "contact": None,
        "scaling": asdict(Scaling()),
        "band": asdict(Band()),
        "margin": o.margin,
        "weights": asdict(Weights()),
        "requirements": asdict(Requirements()),
    }


def warmup() -> None:
    """Build this process's solvers and run one solve of each kind (a worker's initializer)."""
    from .tune import tune

    tune(2.4)
    tune(0.05)
    tune(48.0, scaling={"af": 6e6})
    tune(2.4, scheme="dff", scaling={"af": 6e6, "ad": 5e4})
    # The Newton path needs no CasADi object. Its SQP fallback is built on first use (rarely
    # needed, and slow to build): building it here would cost every sweep worker that
    # start-up for nothing.
    # The finite-plant engine's optimizer (scipy.optimize, imported late by solver.sip): a
    # worker that may serve such requests loads it now, not on the first one.
    import scipy.optimize  # noqa: F401
