"""One result type for a simulation: the simulator's and the engine's are the same class, with
the same JSON and the same CSV."""

from __future__ import annotations

import math

import numpy as np

from bilatune import sim, solver

GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 30.0}
SCALING = {"af": 6e6, "ad": 5e4}
EXP = {"duration": 2.0}


def test_engine_and_simulator_give_one_result() -> None:
    r = solver.simulate(2.4, gains=GAINS, scaling=SCALING, experiment=EXP)
    c = sim.FPController(GAINS["kfp"], GAINS["bfp"], GAINS["gn"], 6e6, 5e4, 0.005)
    s = sim.approach_retract(c, 2.4, experiment=EXP)
    assert isinstance(r, sim.SimulationResult) and type(r.verdict) is type(s.verdict)
    assert r.to_csv() == s.to_csv()
    d, e = r.to_dict(), s.to_dict()
    assert list(d) == list(e)  # the same fields, in the same order
    for k in d:
        if k not in ("keq", "gains_source", "tune"):
            assert d[k] == e[k], k
    assert e["keq"] is None and d["keq"] == 2.4 and d["gains_source"] == "given"
    assert solver.SimulateResult.from_dict(d).to_dict() == d


def test_csv_names_units_and_not_finite_values() -> None:
    c = sim.DFFController(1e5, 5e4, 0.005)
    s = sim.approach_retract(c, 2.4, experiment={"duration": 0.02})
    s.series["fe"][1] = math.nan
    lines = s.to_csv().splitlines()
    assert lines[0].startswith("t (s),xm (m),vm (m/s),fm (N)")
    assert len(lines) == 1 + s.series["t"].size
    row = lines[2].split(",")
    assert row[list(sim.SERIES).index("fe")] == ""
    assert float(row[0]) == s.series["t"][1]
    assert np.isnan(s.series["fe"][1])
