"""Input checks shared by the models: every error names the offending field."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["as_frequencies", "check_fraction", "check_positive"]


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``name``.

    Parameters
    ----------
    name : str
        Field name used in the error message.
    value : float
        The value to check (must be finite and > 0, or >= 0 with ``allow_zero``).
    allow_zero : bool
        Accept 0.

    Returns
    -------
    float
        The value as a Python float.
    """
    if isinstance(value, str | bytes | bool):
        # float("2.4") would pass: a quantity must be a number, not text or a flag.
        raise ValueError(f"{name}: must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v!r}")
    if v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name}: must be {bound}, got {v!r}")
    return v


def check_fraction(name: str, value: float, *, closed_low: bool = False) -> float:
    """Return ``value`` if it lies in (0, 1) ([0, 1) with ``closed_low``), else raise.

    Parameters
    ----------
    name : str
        Field name used in the error message.
    value : float
        The value to check (dimensionless).
    closed_low : bool
        Accept 0.

    Returns
    -------
    float
        The value as a Python float.
    """
    v = check_positive(name, value, allow_zero=closed_low)
    if v >= 1.0:
        raise ValueError(f"{name}: must be < 1, got {v!r}")
    return v


def as_frequencies(w: ArrayLike, name: str = "w") -> NDArray[np.float64]:
    """Return angular frequencies as a float array; all must be finite and > 0 (rad/s).

    Parameters
    ----------
    w : array_like
        Angular frequencies (rad/s).
    name : str
        Field name used in the error message.

    Returns
    -------
    numpy.ndarray
        ``w`` as a float64 array of the same shape.
    """
    try:
        arr = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be real angular frequencies (rad/s)") from None
    if arr.size == 0:
        raise ValueError(f"{name}: must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite")
    if not np.all(arr > 0):
        raise ValueError(f"{name}: must be > 0 rad/s (C(z) has a pole at w = 0)")
    return arr
