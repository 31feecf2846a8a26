"""The batched pieces of the engine against their single-case originals, bit for bit."""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import numpy as np
import pytest

from bilatune import solver
from bilatune.models._section import Section
from bilatune.models._validate import ValidationError
from bilatune.solver.relaxation import relax, relax_batch
from bilatune.solver.result import Gains, SolverStats, Stability, TuneResult, engine_gains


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
    # a mutable class's (TuneResult) fields set as attributes: equal, and the same dict
    full = {"status": "error", "scheme": "fp", "kc": None, "keq": None, "solver": SolverStats()}
    a, b = TuneResult.trusted(**full), TuneResult(**full)
    assert a == b and a.to_dict() == b.to_dict()
    assert sys.getsizeof(a.__dict__) == sys.getsizeof(b.__dict__)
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


def test_each_class_builds_its_own_trusted_instances() -> None:
    # The constructor is generated per class: a subclass (SimulateResult extends
    # SimulationResult) must not build its parent's, whichever is called first.
    from bilatune.sim.result import SimulationResult
    from bilatune.solver.result import SimulateResult

    kw = {"scheme": "fp", "kc": 1.0}
    parent, child = SimulationResult.trusted(**kw), SimulateResult.trusted(**kw, keq=1.0)
    assert type(parent) is SimulationResult and type(child) is SimulateResult
    assert type(SimulationResult.trusted(**kw)) is SimulationResult
    assert child.keq == 1.0 and child.tune is None  # its own fields, their defaults

    @dataclasses.dataclass(frozen=True)
    class Two(Section):
        a: float
        b: list[float] = dataclasses.field(default_factory=list)

    assert Two.trusted(a=1.0) == Two(a=1.0) and Two.trusted(a=1.0).b is not Two.trusted(a=1.0).b
    with pytest.raises(TypeError, match="Two: missing field 'a'"):
        Two.trusted(b=[])


def _cases(kcs: list[Any], **options: Any) -> tuple[list[Any], list[Any]]:
    from bilatune.solver.case import Resolver, resolve
    from bilatune.solver.options import TuneOptions

    def outcome(f: Any, kc: Any) -> Any:
        try:
            return f(kc)
        except ValueError as e:
            return (type(e), str(e), getattr(e, "field", None))

    opts = TuneOptions.build(**options)
    one = Resolver(opts)
    return [outcome(one, k) for k in kcs], [outcome(lambda k: resolve(k, opts), k) for k in kcs]


@pytest.mark.parametrize(
    "options",
    [
        {"scaling": {"af": 6e6}},
        {},  # af derived from the operator's needs, per kc
        {"scaling": {"af": 6e6, "ad": 2e4}, "contact": {"force": 1e-8}},
        {"scaling": {"felt_force": 1e300}},  # af out of range for small kc: an error each
    ],
)
def test_a_chunks_resolver_gives_the_cases_and_errors_of_resolve(options: dict) -> None:
    kcs: list[Any] = [0.01, 2.4, 50.0, 1e-300, 1e300, -1.0, 0.0, math.nan, "2.4", None, True]
    kcs += [np.float64(3.1), 7]
    got, want = _cases(kcs, **options)
    assert got == want
    assert any(isinstance(x, tuple) for x in got) and any(not isinstance(x, tuple) for x in got)


@pytest.mark.parametrize(
    "options",
    [
        {"scaling": {"af": 6e6}},
        {},  # af derived from the operator's needs, per kc
        {"scaling": {"ad": 3e4}},
        {"scaling": {"af": 6e6, "ad": 2e4}, "contact": {"force": 1e-8}},
        {"contact": {"force": 2e-8}},
    ],
)
def test_a_chunks_cases_resolved_at_once_are_those_of_resolve(options: dict) -> None:
    from bilatune.solver.case import Resolver, resolve
    from bilatune.solver.options import TuneOptions

    opts = TuneOptions.build(**options)
    rng = np.random.default_rng(7)
    kcs = np.exp(rng.uniform(math.log(1e-200), math.log(1e200), 3000)).tolist()
    kcs += [*np.geomspace(0.01, 50.0, 500).tolist(), 5e-324, 1.7e308]
    kcs = [k for k in kcs if _resolves(k, opts)]
    assert len(kcs) > 2500
    many = Resolver(opts).many(kcs)
    assert many is not None
    one = [resolve(k, opts) for k in kcs]
    assert many == one
    assert all(repr(vars(a)) == repr(vars(b)) for a, b in zip(many, one, strict=True))


@pytest.mark.parametrize(
    "bad",
    [-1.0, 0.0, math.inf, math.nan, np.float64(2.0), 7, "2.4", None, True, 1e-300, 1e300],
)
def test_a_chunk_with_a_kc_that_fails_is_resolved_one_by_one(bad: Any) -> None:
    """Any kc that is not a float or would raise sends the chunk to ``__call__`` of each
    (its error is ``resolve``'s); 1e-300 and 1e300 fail only through the derived scaling."""
    from bilatune.solver.case import Resolver
    from bilatune.solver.options import TuneOptions

    for options in ({}, {"scaling": {"felt_force": 1e300}}):
        opts = TuneOptions.build(**options)
        fails = not _resolves(bad, opts)
        assert (Resolver(opts).many([0.5, bad, 2.0]) is None) == (fails or type(bad) is not float)


def test_a_kc_whose_scaling_overflows_is_an_error_item_without_warnings() -> None:
    # kc·deflection overflows for kc = 1e308: that item is resolve's error, and the chunk's
    # resolution at once must not warn (with warnings as errors, the sweep answered nothing).
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        items = solver.sweep([2.0, 1e308], scaling={"deflection": 10.0})
    assert [r.status for r in items] == ["optimal", "error"]
    assert "kc" in (items[1].message or "")


def _resolves(kc: Any, opts: Any) -> bool:
    from bilatune.solver.case import resolve

    try:
        resolve(kc, opts)
    except ValueError:
        return False
    return True


def test_a_chunks_results_are_those_of_fp_result_one_by_one() -> None:
    import importlib
    import pickle

    from bilatune.solver.batch import solve_batch
    from bilatune.solver.case import Resolver
    from bilatune.solver.options import TuneOptions

    tune = importlib.import_module("bilatune.solver.tune")
    # the default band and one beyond reach near Nyquist (infeasible items among them)
    for band in ({"w_min": 0.01, "w_max": 35.0}, {"w_min": 0.01, "w_max": 620.0}):
        opts = TuneOptions.build(scaling={"af": 6e6}, band=band)
        ctx = tune.context(opts)
        cases = [Resolver(opts)(k) for k in np.geomspace(0.01, 50.0, 60).tolist()]
        sols = solve_batch(ctx, [c.s for c in cases])
        many = tune.fp_results(cases, ctx, sols, 0.0)
        one = [tune.fp_result(c, ctx, x, 0.0) for c, x in zip(cases, sols, strict=True)]
        for a, b in zip(many, one, strict=True):
            da, db = a.to_dict(), b.to_dict()
            da.pop("solver"), db.pop("solver")
            assert repr(da) == repr(db)
            assert type(a.scaling) is type(b.scaling) and a.gains == b.gains
        again = pickle.loads(pickle.dumps(many))
        assert [r.to_dict() for r in again] == [r.to_dict() for r in many]
        assert again == many


def test_a_float_array_is_swept_as_its_floats() -> None:
    from bilatune.solver.sweep import _items

    a = np.geomspace(0.01, 50.0, 7)
    assert _items(a) == a.tolist() and all(type(x) is float for x in _items(a))
    assert _items(a.astype(np.float32)) == [float(x) for x in a.astype(np.float32)]
    flags = np.array([True, False])  # not numbers: left as given, each then an error item
    assert [type(x) for x in _items(flags)] == [np.bool_, np.bool_]
    assert _items([1, "x"]) == [1, "x"]
