"""Which tune requests may wait together for one worker: those of small, bounded cost.

A service that sends concurrent tunes to a worker in one message (``app.workers``) must not
put a slow request in front of fast ones: each one's time limit runs while those before it
are solved. The exact engine (the paper's two-port, no uncertainty box) answers any case in
milliseconds, an infeasible one with its diagnosis included; the finite-plant engine (a
delay, an operator damping, a box: ``solver.robust_tune``) can take seconds.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["exact_engine"]


def exact_engine(options: Mapping[str, Any]) -> bool:
    """Whether the exact engine answers a tune request (no delay, operator damping or box).

    Parameters
    ----------
    options : mapping
        The request's fields as keyword arguments of ``solver.tune`` (plain JSON values, as
        the service's request model gives them; ``plant`` a mapping or absent).

    Returns
    -------
    bool
        True when nothing in the request calls for the finite-plant engine. A field of
        another type than expected answers False (the cautious side); the engine still
        validates every field.
    """
    if options.get("uncertainty") is not None:
        return False
    if options.get("operator_damping", 0) != 0:
        return False
    plant = options.get("plant")
    if plant is None:
        return True
    if not isinstance(plant, Mapping):
        return False
    return bool(plant.get("delay", 0) == 0)
