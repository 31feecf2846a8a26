"""The batched pieces of the engine against their single-case originals, bit for bit."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from bilatune import solver
from bilatune.models._validate import ValidationError
from bilatune.solver.relaxation import relax, relax_batch
from bilatune.solver.result import Gains, Stability, TuneResult, engine_gains


def test_the_batched_relaxation_is_the_single_one() -> None:
    rng = np.random.default_rng(0)
    n = 0
    for trial in range(60):
        te = float(np.exp(rng.uniform(np.log(1e-3), np.log(1e-2))))
        bv = float(np.exp(rng.uniform(-4, 0)))
        margin = float(rng.uniform(0.1, 0.99))
        kfp_max, bfp_max = float(np.exp(rng.uniform(2, 9))), float(np.exp(rng.uniform(-2, 5)))
        m = 50
        cs = np.exp(rng.uniform(-8, 8, m))
        wn = np.exp(rng.uniform(-10, 2, m)) * (rng.uniform(size=m) > 0.1)
        wb = np.exp(rng.uniform(-6, 2, m)) * (rng.uniform(size=m) > 0.5)
        k_lo = np.where(rng.uniform(size=m) > 0.5, 1e-6, np.exp(rng.uniform(-4, 10, m)))
        g_lo = np.where(rng.uniform(size=m) > 0.5, 1e-12, np.exp(rng.uniform(-8, 4, m)))
        if trial % 3 == 0:
            g_lo[:] = 0.0
        shared = (margin, te, bv, kfp_max, bfp_max)
        rb = relax_batch(cs, wn, wb, *shared, k_lo, 1e-6, g_lo, 1e6)
        for i in range(m):
            r = relax(float(cs[i]), float(wn[i]), float(wb[i]), *shared, float(k_lo[i]), 1e-6,
                      float(g_lo[i]), 1e6)  # fmt: skip
            got = [rb.status[i], *(float(x[i]) for x in (rb.value, rb.kfp, rb.bfp, rb.g))]
            got += [rb.bfp_at[i], rb.g_at[i], rb.kfp_at[i]]
            want = [r.status, r.value, r.kfp, r.bfp, r.g, r.bfp_at, r.g_at, r.kfp_at]
            assert repr(got) == repr(want), (trial, i)
            n += r.status == "optimal"
    assert n > 1000  # most of them feasible, all three kinds of pieces met


def test_trusted_sections_equal_the_checked_ones() -> None:
    kw = {"certified": True, "band": [0.01, 35.0], "w_c": None, "c1_min": 1e-3, "method": "exact"}
    assert Stability.trusted(**kw) == Stability(**kw)
    assert Stability.trusted(**kw).to_dict() == Stability(**kw).to_dict()
    # filled in field order: the instances share their keys, as __init__'s do (memory): their
    # dicts are smaller than one built apart (which a dict assigned as __dict__ would be)
    t = Stability.trusted(**kw)
    assert sys.getsizeof(t.__dict__) < sys.getsizeof(dict(t.__dict__))
    a, b = (
        TuneResult.trusted(status="error", scheme="fp", kc=None, keq=None),
        TuneResult(status="error", scheme="fp", kc=None, keq=None),
    )
    assert a.active == [] and a.active is not b.active  # a fresh list each, as the factory's
    with pytest.raises(TypeError, match="unknown field 'nope'"):
        Stability.trusted(certified=True, nope=1)


def test_engine_gains_are_checked() -> None:
    assert engine_gains(1.0, 2.0, 3.0) == Gains(kfp=1.0, bfp=2.0, gn=3.0)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValidationError):
            engine_gains(1.0, bad, 3.0)
    # numpy floats take the checked path (Gains makes them Python floats)
    g = engine_gains(np.float64(1.0), 2.0, 3.0)
    assert type(g.kfp) is float


def test_a_sweep_gives_the_results_of_single_tunes_as_objects() -> None:
    kcs = [0.05, 2.4, 30.0]
    swept = solver.sweep(kcs, scaling={"af": 6e6})
    solver.clear_cache()
    for kc, r in zip(kcs, swept, strict=True):
        one = solver.tune(kc, scaling={"af": 6e6})
        assert r.gains == one.gains and r.stability == one.stability
        assert r.transparency == one.transparency and r.limits == one.limits
        assert type(r.gains) is Gains and r.gains["kfp"] == r.gains.kfp
        assert TuneResult.from_dict(r.to_dict()).to_dict() == r.to_dict()
