"""A damping requirement beyond the lightest free motion the engine reaches: decided by that
optimum before the search (``fp._beyond_reach``), the same answer as the whole search's."""

from __future__ import annotations

from typing import Any

import pytest

from bilatune import solver
from bilatune.solver import fp, infeasible

SCALING = {"af": 6e6}


def _strip(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k != "solver"}


def _tune(kc: float, d: float, **kw: Any) -> solver.TuneResult:
    return solver.tune(kc, scaling=SCALING, requirements={"free_motion_damping": d}, **kw)


# Between the C1 bound (1.22 N·s/m on the paper's band: proved) and the lightest free motion
# (2.4702 N·s/m): every Newton attempt, then SQP and IPOPT, failed (~20-50 ms a tune).
@pytest.mark.parametrize(
    ("kc", "d", "band"),
    [
        (0.37, 1.3, None),
        (2.9, 2.0, None),
        (17.0, 2.46, None),
        (1.1, 15.0, {"w_max": 100.0}),  # lightest there: 20.58 N·s/m
    ],
)
def test_a_requirement_beyond_the_lightest_free_motion_gets_the_whole_searchs_answer(
    kc: float, d: float, band: dict[str, float] | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    kw: dict[str, Any] = {} if band is None else {"band": band}
    fp.clear_cache()
    early = _tune(kc, d, **kw)
    assert early.status == "infeasible" and early.solver.nlp == "best_alone"
    assert early.diagnosis is not None and "raise free_motion_damping" in early.diagnosis.message
    monkeypatch.setattr(fp, "_beyond_reach", lambda ctx, s: None)
    fp.clear_cache()
    searched = _tune(kc, d, **kw)
    assert searched.status == "infeasible" and searched.solver.nlp in ("ipopt", "sqpmethod")
    assert _strip(early.to_dict()) == _strip(searched.to_dict())


def test_a_requirement_just_within_reach_is_still_tuned() -> None:
    fp.clear_cache()
    probe = _tune(2.4, 2.0)
    assert probe.diagnosis is not None
    best = probe.diagnosis.best["free_motion_damping"]["best_alone"]
    r = _tune(2.4, best * (1 + 1e-4))
    assert r.status == "optimal"
    assert r.transparency is not None and r.transparency.free_motion_damping <= best * (1 + 1e-4)
    # Within REACH_SLACK of it the search decides, not the comparison.
    assert _tune(2.4, best * (1 - 0.5 * fp.REACH_SLACK)).solver.nlp != "best_alone"


def test_the_gate_is_speed_only() -> None:
    # Without the gate's early comparison the same answer comes after the failed attempts.
    fp.clear_cache()
    gated = _tune(5.3, 2.2)
    assert gated.solver.nlp == "best_alone"
    old = infeasible.NEAR_LIGHTEST
    try:
        infeasible.NEAR_LIGHTEST = 10.0  # never near: the comparison waits for the attempts
        fp.clear_cache()
        late = _tune(5.3, 2.2)
    finally:
        infeasible.NEAR_LIGHTEST = old
    assert late.solver.nlp == "best_alone"
    assert _strip(gated.to_dict()) == _strip(late.to_dict())
