"""One question, one answer: the result of a request does not depend on what was solved before.

"History" is everything that could leak into an answer: earlier single tunes (the memo), the
sweep a case is solved in (its neighbours, anchors and batch), the process. The answer is
compared bit for bit (everything but the solver's statistics).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from bilatune import solver
from bilatune.solver import fp

KC = 1.7
SCALING = {"af": 6e6}


def _answer(r: solver.TuneResult) -> dict:
    return {k: v for k, v in r.to_dict().items() if k != "solver"}


def test_the_same_request_after_100_histories_gives_one_answer() -> None:
    fp.clear_cache()
    ref = _answer(solver.tune(KC, scaling=SCALING))
    rng = np.random.default_rng(2024)
    kinds = set()
    for h in range(100):
        fp.clear_cache()
        others = np.exp(rng.uniform(np.log(0.01), np.log(50.0), int(rng.integers(2, 40))))
        how = h % 4
        if how == 0:  # single tunes of other cases first, then the request
            for kc in others[:5]:
                solver.tune(float(kc), scaling=SCALING)
            got = solver.tune(KC, scaling=SCALING)
        elif how == 1:  # the case inside a sweep of random neighbours (one batch)
            kcs = [*map(float, others), KC]
            rng.shuffle(kcs)
            res = solver.sweep(kcs, scaling=SCALING, chunksize=len(kcs))
            got = res[kcs.index(KC)]
        elif how == 2:  # a sweep fills the memo, then the single request
            solver.sweep([*map(float, others), KC], scaling=SCALING, chunksize=7)
            got = solver.tune(KC, scaling=SCALING)
        else:  # other contexts in between (another plant, another band)
            solver.tune(KC, scaling=SCALING, band={"w_max": 30.0})
            solver.tune(KC, scaling=SCALING, plant={"mv": 0.5})
            got = solver.tune(KC, scaling=SCALING)
        kinds.add(got.solver.nlp)
        assert _answer(got) == ref, f"history {h} ({how}) changed the answer"
    # The histories took different routes to the answer (single path, batch path, memo).
    assert {"newton", "path"} <= kinds


def test_another_process_gives_the_same_bits() -> None:
    here = solver.tune(KC, scaling=SCALING).to_dict()
    code = (
        "import json; from bilatune import solver;"
        f"r = solver.tune({KC!r}, scaling={SCALING!r}).to_dict();"
        "print(json.dumps([r['gains'], r['stability'], r['transparency']]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    there = json.loads(out.stdout)
    assert there == json.loads(json.dumps([here["gains"], here["stability"], here["transparency"]]))
