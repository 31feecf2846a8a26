"""A sweep's optimal items hold their numbers and build their sections on first read.

Each item is then one object for the cyclic collector until it is read (its sections, lists
and their dicts were eight); what it reads is the single path's result, bit for bit.
"""

from __future__ import annotations

import copy
import dataclasses
import gc
import pickle
import threading

import numpy as np
import pytest

from bilatune import solver
from bilatune.models._section import Section
from bilatune.solver import fp
from bilatune.solver.result import DEFERRED, Gains, TuneResult

KCS = np.geomspace(0.013, 41.0, 40).tolist()
SCALING = {"af": 6e6}


def _sweep() -> list[TuneResult]:
    fp.clear_cache()
    return solver.sweep(KCS, scaling=SCALING, chunksize=len(KCS))


def _timeless(r: TuneResult) -> dict[str, object]:
    d = r.to_dict()
    d.pop("solver")  # its time differs from sweep to sweep
    return d


def _deferred(r: TuneResult) -> bool:
    return "_defer_build" in vars(r)


def test_an_unread_item_holds_no_tracked_object_of_its_own() -> None:
    items = _sweep()
    assert all(r.status == "optimal" for r in items) and all(map(_deferred, items))
    gc.collect()
    for r in items:
        # What it refers to: the text and numbers of its head (untracked) and the chunk's
        # builder, shared by every item of the chunk.
        own = [x for x in gc.get_referents(r) if gc.is_tracked(x)]
        assert len(own) <= 2, own  # the instance's values and the builder, nothing per item
    builders = {id(vars(r)["_defer_build"]) for r in items}
    assert len(builders) == 1


def test_each_item_reads_as_its_single_tune() -> None:
    items = _sweep()
    for kc, r in zip(KCS, items, strict=True):
        one = solver.tune(kc, scaling=SCALING)
        a, b = r.to_dict(), one.to_dict()
        a.pop("solver"), b.pop("solver")
        assert repr(a) == repr(b)
        assert not _deferred(r)  # built once, by the first read


def test_one_read_builds_every_deferred_field_once() -> None:
    r = _sweep()[7]
    gains = r.gains
    assert isinstance(gains, Gains) and not _deferred(r)
    assert set(DEFERRED) <= set(vars(r))
    assert r.gains is gains and r.stability is r.stability


@pytest.mark.parametrize("how", ["pickle", "copy", "deepcopy", "replace", "eq", "mapping"])
def test_every_way_of_reading_an_item_sees_its_fields(how: str) -> None:
    a, b = _sweep()[3], _sweep()[3]
    whole = b.to_dict()
    whole.pop("solver")  # its time differs from sweep to sweep
    if how == "pickle":
        state = pickle.dumps(a)
        assert b"_defer" not in state  # a pickle holds values, never the builder
        got = pickle.loads(state)
    elif how == "copy":
        got = copy.copy(a)
    elif how == "deepcopy":
        got = copy.deepcopy(a)
    elif how == "replace":
        got = dataclasses.replace(a, kc=a.kc)
    elif how == "eq":
        assert dataclasses.replace(a, solver=b.solver) == b
        got = a
    else:
        assert dict(a)["limits"] == b.limits and a["transparency"] == b.transparency
        got = a
    d = got.to_dict()
    assert d.pop("solver")["nlp"] == b.solver.nlp and d == whole


def test_the_class_reads_as_before() -> None:
    fields = {f.name: f for f in dataclasses.fields(TuneResult)}
    for name in DEFERRED:  # still fields, with their defaults read from the class
        default = fields[name].default
        if default is not dataclasses.MISSING:
            assert getattr(TuneResult, name) is default
    with pytest.raises(AttributeError):
        TuneResult.active  # noqa: B018 - a default factory: no class attribute, as before
    eager = TuneResult(status="error", scheme="fp", kc=None, keq=None, message="m")
    assert eager.gains is None and eager.active == []


def test_threads_reading_one_item_see_the_same_values() -> None:
    items = _sweep()
    want = [_timeless(r) for r in _sweep()]
    assert all(map(_deferred, items))
    barrier = threading.Barrier(4)
    seen: list[list[object]] = [[] for _ in range(4)]

    def read(i: int) -> None:
        barrier.wait()
        for r in items:
            seen[i].append((r.gains, r.stability, _timeless(r)))

    threads = [threading.Thread(target=read, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for got in seen:
        assert [d for _, _, d in got] == want  # type: ignore[misc]
    assert not any(map(_deferred, items))


def test_only_a_class_with_deferrable_fields_defers() -> None:
    with pytest.raises(TypeError, match="no deferrable fields"):
        Gains.deferred(lambda k: k, 0, kfp=1.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="unknown field"):
        TuneResult.deferred(
            lambda k: k, 0, status="optimal", scheme="fp", kc=1.0, keq=1.0, gains=None
        )
    assert issubclass(TuneResult, Section)


def test_a_chunk_for_another_process_is_built_at_once_with_the_same_values() -> None:
    from bilatune.solver.options import TuneOptions
    from bilatune.solver.sweep import run_chunk

    opts = TuneOptions.build(scaling=SCALING)
    fp.clear_cache()
    now = run_chunk(KCS, opts, defer=False)
    fp.clear_cache()
    later = run_chunk(KCS, opts)
    assert not any(map(_deferred, now)) and all(map(_deferred, later))
    assert [_timeless(r) for r in now] == [_timeless(r) for r in later]


#: Gn = g·Af/Ad overflows: the single tune rejects it ("gn: must be finite").
HUGE = {"af": 1e300, "ad": 1e-12}


def test_a_sweep_item_whose_single_tune_is_rejected_is_an_error_item() -> None:
    with pytest.raises(ValueError, match="gn"):
        solver.tune(1e-6, scaling=HUGE)
    fp.clear_cache()
    (r,) = solver.sweep([1e-6], scaling=HUGE)
    assert r.status == "error" and "gn" in (r.message or "")
    r.to_dict()


def test_a_process_pool_sweep_with_such_an_item_returns_its_other_items() -> None:
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1) as ex:
        res = solver.sweep([0.5, 1e-6], executor=ex, chunksize=2, scaling=HUGE)
    assert [r.status for r in res][1] == "error"


@pytest.mark.parametrize("how", [pickle.dumps, copy.copy, copy.deepcopy])
def test_a_change_to_an_unread_item_is_in_its_copies(how: object) -> None:
    r = _sweep()[0]
    r.message = "note"
    r.gains = None
    got = pickle.loads(how(r)) if how is pickle.dumps else how(r)  # type: ignore[operator]
    assert got.message == "note" and got.gains is None and got.stability is not None
    assert _deferred(r)  # the copy has its fields; the item itself is still unread


def test_a_deferrable_field_set_before_the_first_read_stays_set() -> None:
    r = _sweep()[1]
    r.gains = None
    assert r.stability is not None
    assert r.gains is None


def test_every_thread_gets_the_objects_the_item_keeps() -> None:
    import sys

    items = _sweep()
    seen: list[list[object]] = [[], []]
    barrier = threading.Barrier(2)

    def read(i: int) -> None:
        barrier.wait()
        seen[i] = [r.active for r in items]

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=read, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    for got in seen:
        assert all(a is r.active for a, r in zip(got, items, strict=True))


def test_kc_a_few_ulps_apart_warn_nothing() -> None:
    import warnings

    kcs = [1.7]
    for _ in range(700):
        kcs.append(float(np.nextafter(kcs[-1], 2.0)))
    fp.clear_cache()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        res = solver.sweep(kcs, scaling=SCALING)
    assert not seen, {str(w.message) for w in seen}
    for i in range(0, len(kcs), 50):  # and each its single tune
        fp.clear_cache()
        assert _timeless(res[i]) == _timeless(solver.tune(kcs[i], scaling=SCALING))
