"""A library call leaves the process as it found it: ``run_chunk`` does not touch the collector."""

from __future__ import annotations

import gc
import importlib
from typing import Any

import pytest

from bilatune.solver.options import TuneOptions

sweep = importlib.import_module("bilatune.solver.sweep")


@pytest.mark.parametrize("enabled", [True, False])
def test_run_chunk_leaves_the_garbage_collector_alone(monkeypatch: Any, enabled: bool) -> None:
    seen: list[bool] = []
    solve_batch = sweep.solve_batch

    def spy(*args: Any, **kwargs: Any) -> Any:
        seen.append(gc.isenabled())  # what another thread of the process sees meanwhile
        return solve_batch(*args, **kwargs)

    monkeypatch.setattr(sweep, "solve_batch", spy)
    was = gc.isenabled()
    try:
        gc.enable() if enabled else gc.disable()
        # Distinct cases (af fixed: each kc its own s), so the batch really runs.
        results = sweep.run_chunk([0.3, 2.4, 7.0], TuneOptions.build(scaling={"af": 6e6}))
        assert gc.isenabled() is enabled
    finally:
        gc.enable() if was else gc.disable()
    assert [r.status for r in results] == ["optimal"] * 3
    assert seen == [enabled]
