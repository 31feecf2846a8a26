"""JSON-ready values, shared by every layer's results (models/ is the lowest layer)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["JSON", "json_ready"]

#: The contract's compact JSON: no spaces, NaN and infinities refused (every face sends it).
JSON = json.JSONEncoder(separators=(",", ":"), allow_nan=False)


def json_ready(value: Any, to_dict: Callable[[Any], Any] | None = None) -> Any:
    """``value`` as JSON: arrays to lists, numpy scalars to floats, NaN and ±inf to None.

    ``to_dict`` turns the caller's own objects (result sections) into dicts first; it
    returns ``NotImplemented`` for values it does not know.
    """
    t = type(value)
    if t is float:  # the common case first: a sweep serializes ~50 floats per result
        return value if math.isfinite(value) else None
    if value is None or t is str or t is bool or t is int:
        return value
    if to_dict is not None:
        d = to_dict(value)
        if d is not NotImplemented:
            return d
    if isinstance(value, dict):
        return {k: json_ready(v, to_dict) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [None if not math.isfinite(v) else v for v in value.astype(float).tolist()]
    if isinstance(value, list | tuple):
        return [json_ready(v, to_dict) for v in value]
    if isinstance(value, bool | str | int):
        return value
    try:
        f = float(value)
    except (TypeError, ValueError):
        return value
    return f if math.isfinite(f) else None
