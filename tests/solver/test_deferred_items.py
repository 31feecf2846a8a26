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
