"""A sweep's items, `solver` statistics too, do not depend on what the process solved
before: cases in the memo used to be taken out of a batch, which moved the path's anchors
and changed how the other cases were reached (path or Newton, iterations)."""

from __future__ import annotations

from typing import Any

from bilatune.solver import fp
from bilatune.solver.options import TuneOptions, kc_values
from bilatune.solver.sweep import run_chunk

#: A batch of new cases (af fixed), as a service's worker solves it.
KCS = kc_values({"min": 0.01, "max": 50, "num": 2000})[:64]
OPTS = TuneOptions.build(scaling={"af": 6e6})


def _items(kcs: list[float]) -> list[dict[str, Any]]:
    out = []
    for r in run_chunk(kcs, OPTS):
        d = r.to_dict()
        d["solver"].pop("time_ms")  # how long it took is never the same twice
        out.append(d)
    return out


def test_a_batch_after_single_tunes_of_some_of_its_cases_is_the_fresh_batch() -> None:
    fp.clear_cache()
    fresh = _items(KCS)
    for history in ([1, 48, 49], [0, 10, 20, 30, 40, 50, 63], list(range(0, 64, 2))):
        fp.clear_cache()
        run_chunk([KCS[i] for i in history], OPTS)  # these cases are in the memo now
        assert _items(KCS) == fresh, history
    fp.clear_cache()
    run_chunk(KCS[:32], OPTS)  # half of it, as a batch of its own
    assert _items(KCS) == fresh
    assert _items(KCS) == fresh  # and again: the batch from the memo, whole


def test_a_repeated_batch_is_answered_from_the_memo() -> None:
    fp.clear_cache()
    first = run_chunk(KCS, OPTS)
    again = run_chunk(KCS, OPTS)
    assert [r.gains for r in again] == [r.gains for r in first]
    assert len(fp._families()) == 1
