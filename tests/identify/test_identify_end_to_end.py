"""From three records to gains whose certificate holds at the true plant.

The records of a rig whose truth is known (the paper's devices, kc = 2.4 N/m) are
identified; the tuning takes the identified ``plant`` and ``uncertainty`` as they are
(robust over the intervals), and the gains are checked with the exact nominal certificate
at the true plant.
"""

from __future__ import annotations

import numpy as np

from bilatune import identify, solver
from bilatune.models import Plant
from bilatune.sim.records import Sensor, master_records, stage_records, thermal_records

TRUE = Plant()
KC = 2.4


def test_records_to_certified_gains_at_the_true_plant() -> None:
    rng = np.random.default_rng(42)
    t, f, x = master_records(TRUE, 2000, 1, rng, sensor=Sensor(2e-6, 5e-6, 1e-6, 0.02))
    m = identify.master(t, f[0], position=x[0])
    stage_truth = Plant(te=1e-4)
    t, r, y = stage_records(stage_truth, 2000, 1, rng, sensor=Sensor(2e-9, 5e-9, 1e-9, 0.02))
    s = identify.stage(t, r[0], y[0])
    chi = identify.DETECTION_FACTORS["optical_lever"]
    t, z = thermal_records(KC, 70e3, 60.0, 280e3, 2**16, 1, rng, background=1e-28, factor=chi)
    c = identify.cantilever(t, z[0])
    got = identify.combine(m, s, c)
    assert got["kc_interval"][0] <= KC <= got["kc_interval"][1]
    for name in ("mv", "bv", "tau1", "tau2"):
        lo, hi = got["uncertainty"][name]
        assert lo <= getattr(TRUE, name) <= hi, name
    tuned = solver.tune(got["kc"], plant=got["plant"], uncertainty=got["uncertainty"]).to_dict()
    assert tuned["status"] == "optimal" and tuned["stability"]["certified"]
    assert tuned["stability"]["robust"]["certified"] is True
    # The exact nominal certificate at the true plant and the true kc, same scaling.
    check = solver.analyze(KC, gains=tuned["gains"], scaling=tuned["scaling"], plant=TRUE)
    assert check.stability.certified, check.stability
