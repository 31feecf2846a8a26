"""Timing helpers shared by the benchmarks: medians over repeats, never a single run."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def once_s(fn: Callable[[], Any], clock: Callable[[], float] = time.perf_counter) -> float:
    """The time of one call of ``fn()`` in seconds on ``clock`` (wall time by default)."""
    t0 = clock()
    fn()
    return clock() - t0


def median_s(
    fn: Callable[[], Any],
    *,
    repeat: int = 200,
    warmup: int = 5,
    clock: Callable[[], float] = time.perf_counter,
) -> float:
    """Median time of ``fn()`` in seconds over ``repeat`` calls, after ``warmup`` calls, on
    ``clock`` (wall time by default; ``time.process_time`` for this process's CPU)."""
    for _ in range(warmup):
        fn()
    return statistics.median(once_s(fn, clock) for _ in range(repeat))


def verdict(value: float, target: float, unit: str, *, higher_is_better: bool = False) -> str:
    """'value unit (target ≤ target) ok|MISS'."""
    ok = value >= target if higher_is_better else value <= target
    rel = ">=" if higher_is_better else "<="
    return f"{value:.4g} {unit} (target {rel} {target:g}) {'ok' if ok else 'MISS'}"
