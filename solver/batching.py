"""Tunes that wait together for one worker: which may (small, bounded cost), and how they
are solved (their options built once).

A service that sends concurrent tunes to a worker in one message (``app.workers``) must not
put a slow request in front of fast ones: each one's time limit runs while those before it
are solved. The exact engine (the paper's two-port, no uncertainty box) answers any case in
milliseconds, an infeasible one with its diagnosis included; the finite-plant engine (a
delay, an operator damping, a box: ``solver.robust_tune``) can take seconds.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .options import TuneOptions

if TYPE_CHECKING:  # the engine is imported where it runs (a worker), not by the server
    from .fp import Context
    from .result import TuneResult

__all__ = ["Tuner", "exact_engine"]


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


class Tuner:
    """``solver.tune`` for a run of requests: the options of requests that share them apart
    from kc are built once (with their ``Context``).

    Each result is ``solver.tune(**request)``'s, bit for bit: ``tune`` builds the options and
    calls the same ``tune_with``. The cases are solved one by one: the engine's batched path
    (``solver.batch``) pays for dense families of cases, not for a few scattered ones.
    """

    def __init__(self) -> None:
        self._built: dict[str, tuple[TuneOptions, Context] | ValueError] = {}

    def tune(self, request: Mapping[str, Any]) -> TuneResult:
        """Tune one request.

        Parameters
        ----------
        request : mapping
            The keyword arguments of ``solver.tune``, ``kc`` (N/m) included.

        Returns
        -------
        TuneResult

        Raises
        ------
        ValidationError
            (a ValueError) As ``solver.tune`` for the same request.
        """
        from .tune import context, tune_with

        options = {k: v for k, v in request.items() if k != "kc"}
        key = json.dumps(options, sort_keys=True, default=repr)
        ready = self._built.get(key)
        if ready is None:
            try:
                opts = TuneOptions.build(**options)
                ready = self._built[key] = (opts, context(opts))
            except ValueError as e:
                ready = self._built[key] = e
        if isinstance(ready, ValueError):
            # A copy each time: the cached one would gather every raise's traceback (and
            # keep their frames) for as long as this Tuner lives.
            raise copy.copy(ready).with_traceback(None)
        return tune_with(request["kc"], *ready)
