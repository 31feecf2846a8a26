"""Timing helpers shared by the benchmarks: medians over repeats, never a single run."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def median_s(fn: Callable[[], Any], *, repeat: int = 200, warmup: int = 5) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeat`` calls, after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def verdict(value: float, target: float, unit: str, *, higher_is_better: bool = False) -> str:
    """'value unit (target ≤ target) ok|MISS'."""
    ok = value >= target if higher_is_better else value <= target
    rel = ">=" if higher_is_better else "<="
    return f"{value:.4g} {unit} (target {rel} {target:g}) {'ok' if ok else 'MISS'}"
