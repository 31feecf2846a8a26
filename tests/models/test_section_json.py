"""``Section.to_json``: the same text as the compact JSON of ``to_dict()``, for every result."""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, ClassVar

import numpy as np
import pytest

from bilatune import solver
from bilatune.app import workers
from bilatune.models._json import JSON
from bilatune.models._section import Section, out, section, values


def _same(r: Any) -> None:
    assert r.to_json() == JSON.encode(r.to_dict())


def test_tunes_of_every_kind_write_their_dicts_json() -> None:
    kcs = np.geomspace(0.011, 49.0, 25).tolist()
    for kc in kcs:
        _same(solver.tune(kc, scaling={"af": 6e6}))
        _same(solver.tune(kc))
    _same(solver.tune(2.4, band={"w_min": 0.01, "w_max": 620.0}))  # infeasible, diagnosed
    _same(solver.tune(2.4, requirements={"free_motion_damping": 0.5}))
    _same(solver.tune(2.4, scheme="dff", scaling={"af": 1.2e5, "ad": 5e4}))
    _same(solver.tune(2.4, scheme="dff"))


def test_analyses_pareto_fronts_and_sweep_items_write_their_dicts_json() -> None:
    r = solver.tune(2.4)
    _same(solver.analyze(2.4, gains=dict(r.gains)))
    _same(solver.analyze(2.4, gains={"kfp": 1e5, "bfp": 0.01, "gn": 200.0}))
    _same(solver.pareto(2.4, points=5))
    items = solver.sweep(np.geomspace(0.02, 40.0, 12).tolist(), scaling={"af": 6e6})
    for item in items:  # unread items (deferred fields) are built by the writer's reads
        _same(item)


def test_the_worker_sends_the_same_bytes_as_before() -> None:
    for kc in (0.05, 2.4, 30.0):
        status, body = workers.run_job("tune", {"kc": kc, "scaling": {"af": 6e6}})
        assert status == "ok"
        # ``time_ms`` differs between two tunes: compare with the same result's dict
        r = solver.tune(kc, scaling={"af": 6e6})
        assert workers._result(r) == workers._encode(r.to_dict())
        assert body.startswith(b'{"status":"optimal"')


class Color(enum.StrEnum):
    RED = "red"


@dataclasses.dataclass
class Leaf(Section):
    x: float | None = out(help="x", unit="m", required=True)
    tag: str | None = out("str", help="a tag", required=True)
    extra: float | None = out(help="extra")

    _OMIT_NONE: ClassVar[frozenset[str]] = frozenset({"extra"})


@dataclasses.dataclass
class Tree(Section):
    a: Any = out(help="anything", required=True)
    leaf: Leaf | None = section(Leaf, "a leaf")
    leaves: list[Leaf] = values(Leaf, "leaves")
    table: Any = out("object", group=Leaf, help="by name")
    note: Any = out(help="omitted when None")

    _OMIT_NONE: ClassVar[frozenset[str]] = frozenset({"note"})


VALUES = [
    0.1,
    -0.0,
    1e-5,
    1e300,
    math.nan,
    math.inf,
    -math.inf,
    np.float64(2.5),
    np.float32(0.1),
    np.int64(7),
    np.bool_(True),
    np.array([1.0, math.nan, 3.0]),
    7,
    -(10**30),
    True,
    False,
    None,
    "plain",
    'quote " back \\ µ \u2028 \x00',
    Color.RED,
    [],
    (),
    [1.0, math.inf, None, "s", [2, (3.0,)]],
    (np.float64(1.5), {"k": math.nan}),
    {"a": 1.0, "b": [math.nan], "c": {"d": None}},
    {},
]


@pytest.mark.parametrize("value", VALUES, ids=repr)
def test_any_value_of_a_field_is_written_as_its_dict_writes_it(value: Any) -> None:
    leaf = Leaf(x=value, tag=value if isinstance(value, str) else "t", extra=value)
    _same(leaf)
    tree = Tree(a=value, leaf=leaf, leaves=[leaf, Leaf(x=1.0, tag="u")], table={"p": leaf})
    _same(tree)
    _same(Tree(a=[leaf, (leaf,)], note=value))


def test_omitted_fields_and_empty_sections() -> None:
    _same(Leaf(x=None, tag=None))
    assert Leaf(x=None, tag=None).to_json() == '{"x":null,"tag":null}'
    assert Leaf(x=1.0, tag="a", extra=2.0).to_json() == '{"x":1.0,"tag":"a","extra":2.0}'

    @dataclasses.dataclass
    class Empty(Section):
        pass

    assert Empty().to_json() == "{}" == JSON.encode(Empty().to_dict())


def test_a_class_with_its_own_to_dict_is_written_from_it() -> None:
    @dataclasses.dataclass
    class Own(Leaf):
        def to_dict(self) -> dict[str, Any]:
            return {"own": True, **super().to_dict()}

    own = Own(x=1.0, tag="a")
    assert own.to_json() == '{"own":true,"x":1.0,"tag":"a"}' == JSON.encode(own.to_dict())
    _same(Tree(a=1, leaf=own, leaves=[own]))


def test_a_value_json_cannot_hold_fails_as_the_dicts_encoding_does() -> None:
    leaf = Leaf(x=object(), tag="t")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        JSON.encode(leaf.to_dict())
    with pytest.raises(TypeError):
        leaf.to_json()
    bad_key = Tree(a={math.nan: 1})
    with pytest.raises(ValueError):
        JSON.encode(bad_key.to_dict())
    with pytest.raises(ValueError):
        bad_key.to_json()


def _timeless(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k != "solver"}  # its time differs between solves


def test_a_chunks_items_are_its_sweeps_results_with_their_statuses_counted() -> None:
    import json

    from bilatune.solver.options import TuneOptions
    from bilatune.solver.sweep import run_chunk

    kcs = np.geomspace(0.02, 40.0, 9).tolist()
    for options in ({"scaling": {"af": 6e6}}, {"scaling": {"af": 1e300, "ad": 1e-12}}):
        counts, items, lines = workers._chunk(kcs, options)
        expected = [r.to_dict() for r in run_chunk(kcs, TuneOptions.build(**options))]
        assert lines is None
        assert [_timeless(json.loads(x)) for x in items] == [_timeless(d) for d in expected]
        statuses = [d["status"] for d in expected]
        assert counts == {s: statuses.count(s) for s in ("optimal", "infeasible", "error")}
        assert sum(counts.values()) == len(kcs)
