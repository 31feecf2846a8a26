"""The C jets (solver/_jets_c.c): the generator's output, and the Python jets' bits."""

from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bilatune.solver import _llewellyn_jets_lean as lean
from tools import gen_jets_c

ROOT = Path(__file__).resolve().parents[2]
_SPECIALS = (0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, math.nan, 5e-324, 1e308, 2.0**-1022)

needs_c = pytest.mark.skipif(
    not lean.COMPILED, reason="the C extension is not built here (no compiler at install)"
)


def _python() -> list[Any]:
    return [j for triple in lean.PYTHON for j in triple]


def _chosen() -> list[Any]:
    return [*lean.JETS, *lean.JETS_X, *lean.JETS_1, *lean.JETS_G]


_same = lean._same  # the same value: bits, a zero's sign; a NaN for a NaN (its sign may differ)


def test_the_committed_source_is_the_generator_s() -> None:
    assert (ROOT / "solver" / "_jets_c.c").read_text() == gen_jets_c.generate()


def test_the_generator_refuses_what_c_would_round_otherwise() -> None:
    import ast

    with pytest.raises(ValueError, match="unexpected syntax"):
        gen_jets_c._expr(ast.parse("a / b", mode="eval").body)
    with pytest.raises(ValueError, match="unexpected syntax"):
        gen_jets_c._expr(ast.parse("a ** 2", mode="eval").body)
    with pytest.raises(ValueError, match="not exact as a double"):
        gen_jets_c._expr(ast.Constant(2**53 + 1))
    with pytest.raises(ValueError, match="not finite"):
        gen_jets_c._expr(ast.Constant(math.inf))
    # an exact one: C reads the round-trip form back to the same double
    assert gen_jets_c._expr(ast.parse("(-eps) * 0.1", mode="eval").body) == "((-eps) * 0.1)"
    assert gen_jets_c.FORMAT == lean.C_FORMAT


def test_compiled_jets_that_disagree_on_the_probes_are_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    python = tuple(_python())

    def off(*args: Any) -> tuple[Any, ...]:
        out = list(python[2](*args))
        out[0] = out[0] + 1.0  # one value rounded otherwise
        return tuple(out)

    assert lean.agree(python, python)
    assert not lean.agree(python, (*python[:2], off, *python[3:]))
    # a NaN for a NaN, whatever its sign; a zero's sign counts
    assert lean._same(math.nan, -math.nan) and not lean._same(0.0, -0.0)
    if lean.COMPILED:
        monkeypatch.setattr(lean, "agree", lambda *a: False)
        assert lean._compiled(python) is None


@needs_c
def test_every_c_jet_has_the_python_jet_s_bits() -> None:
    rng = random.Random(3)
    python, chosen = _python(), _chosen()
    assert len(python) == len(chosen) == 12
    assert all(type(f).__name__ == "builtin_function_or_method" for f in chosen)
    for trial in range(4000):
        if trial % 3 == 0:  # specials among wide magnitudes of both signs
            args = [
                rng.choice(_SPECIALS)
                if rng.random() < 0.3
                else rng.choice((1.0, -1.0)) * 10 ** rng.uniform(-300, 300)
                for _ in range(7)
            ]
        else:  # the engine's ranges
            args = [10 ** rng.uniform(-9, 6) for _ in range(7)]
        for py, c in zip(python, chosen, strict=True):
            want, got = py(*args), c(*args)
            assert len(want) == len(got)
            assert all(_same(x, y) for x, y in zip(want, got, strict=True)), (py.__name__, args)


@needs_c
def test_arrays_and_other_arguments_take_the_python_jet() -> None:
    python, chosen = _python(), _chosen()
    cols = [np.array([0.5, 2.0]) for _ in range(7)]
    for py, c in zip(python, chosen, strict=True):
        want, got = py(*cols), c(*cols)
        for x, y in zip(want, got, strict=True):
            assert (x is None and y is None) or np.array_equal(x, y)
    # a numpy scalar (not a Python float) too: the Python jet's numpy results, not floats
    args = (np.float64(0.5), 1.0, 2.0, 0.1, 0.3, 0.2, 1e-9)
    assert type(chosen[2](*args)[0]) is np.float64
    with pytest.raises(TypeError):
        chosen[2](1.0, 2.0)  # the Python jet's own error


def test_the_python_jets_where_asked_or_the_build_is_stale(monkeypatch: pytest.MonkeyPatch) -> None:
    flat = tuple(_python())
    monkeypatch.setenv("BILATUNE_JETS", "python")
    assert lean._compiled(flat) is None
    monkeypatch.delenv("BILATUNE_JETS")
    if not lean.COMPILED:
        assert lean._compiled(flat) is None
        return
    from bilatune.solver import _jets_c

    assert lean._compiled(flat) is not None
    monkeypatch.setattr(_jets_c, "SOURCE_SHA256", "0" * 64)  # built from other jets
    assert lean._compiled(flat) is None
