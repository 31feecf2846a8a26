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


def test_a_hard_band_gives_the_same_answers_whatever_the_chunks() -> None:
    """A band up to 300 rad/s (half the Nyquist frequency) with the paper's plant: many
    cases needed the single path's SQP/IPOPT fallback. The path in s
    once reached certified gains from two neighbours where the single tuning of the case
    finds none (kc = 0.0782 N/m: "optimal" in a sweep, "infeasible" alone, and "optimal"
    alone after that sweep, from the memo): it now only interpolates between anchors solved
    by the primary methods, so every item is its single tuning whatever came before."""
    from bilatune.solver.options import KcRange, TuneOptions
    from bilatune.solver.sweep import run_chunk

    band = {"w_min": 0.001, "w_max": 300.0}
    kcs = KcRange(min=0.01, max=50, num=10_000).values()[2368:2432]  # holds kc = 0.0782
    opts = TuneOptions.build(scaling={"af": 6e6}, band=band)

    def strip(r: solver.TuneResult) -> dict:
        d = r.to_dict()
        d.pop("solver")
        return d

    solver.clear_cache()
    single = [strip(solver.tune(k, scaling={"af": 6e6}, band=band)) for k in kcs]
    solver.clear_cache()
    whole = [strip(r) for r in run_chunk(kcs, opts)]
    solver.clear_cache()
    parts = [strip(r) for i in range(0, len(kcs), 23) for r in run_chunk(kcs[i : i + 23], opts)]
    assert whole == single and parts == single
    # It was a hard region: about half "infeasible" (a failed SQP/IPOPT search; certified
    # gains exist there) and the rest by the fallback. Newton now reaches every case from the
    # predicted active set's high-damping root; the equalities above must hold all the same.
    assert all(d["status"] == "optimal" and d["stability"]["certified"] for d in single)
    # and alone after the sweep, from the memo: the same answer
    assert strip(solver.tune(kcs[47], scaling={"af": 6e6}, band=band)) == single[47]
