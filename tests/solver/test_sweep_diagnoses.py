"""A sweep's infeasible items: their diagnoses' inner problems solved batched, the same dicts."""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np
import pytest

from bilatune import solver
from bilatune.solver import fp

# The module (``solver.tune`` is also the function the package exports).
tune_module = importlib.import_module("bilatune.solver.tune")

SCALING = {"af": 6e6}


def _strip(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k != "solver"}


@pytest.mark.parametrize(
    "req",
    [
        {"free_motion_damping": 0.5},  # proved by C1: every item infeasible
        {"contact_stiffness_ratio": 0.95},  # out of reach for the stiffer cantilevers
        # each reachable alone, not together (the diagnosis's per-case problems)
        {"contact_stiffness_ratio": 0.6, "free_motion_damping": 3.0},
        {"contact_stiffness_ratio": 0.95, "free_motion_damping": 0.5},
    ],
)
def test_sweep_diagnoses_equal_the_single_tunes(req: dict[str, float]) -> None:
    kcs = [float(k) for k in np.geomspace(0.0131, 47.3, 60)]
    items = solver.sweep(kcs, scaling=SCALING, requirements=req)
    assert any(r.status == "infeasible" for r in items)
    for kc, item in zip(kcs, items, strict=True):
        fp.clear_cache()  # the single tune solves its own inner problems, not the sweep's
        alone = solver.tune(kc, scaling=SCALING, requirements=req)
        assert _strip(item.to_dict()) == _strip(alone.to_dict())


def test_a_sweep_solves_its_diagnoses_inner_problems_together(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Each infeasible item's diagnosis solves the case without its requirement and the
    # lightest free motion: one by one, two engine tunes an item (10,000 proved kc: 14 s).
    calls = []
    single = tune_module.solve_case

    def counted(*a: Any, **k: Any) -> Any:
        calls.append(a[1])
        return single(*a, **k)

    monkeypatch.setattr(tune_module, "solve_case", counted)
    kcs = [float(k) for k in np.geomspace(0.0137, 46.9, 80)]
    items = solver.sweep(kcs, scaling=SCALING, requirements={"free_motion_damping": 0.5})
    assert [r.status for r in items] == ["infeasible"] * len(kcs)
    assert all(r.diagnosis is not None and r.diagnosis.best for r in items)
    assert calls == []
