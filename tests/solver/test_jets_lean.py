"""The lean jets: the full jets' bits wherever they keep a value, and less work."""

from __future__ import annotations

import ast
import inspect

import numpy as np
import pytest

from bilatune.solver import _llewellyn_jets
from bilatune.solver import _llewellyn_jets_lean as lean
from bilatune.solver._llewellyn_jets import JETS


@pytest.mark.parametrize(
    ("table", "keep"),
    [(lean.JETS_X, lean.KEEP_X), (lean.JETS_1, lean.KEEP_1), (lean.JETS_G, lean.KEEP_G)],
)
def test_the_kept_values_are_the_full_jets_bits(table: tuple, keep: tuple[int, ...]) -> None:
    rng = np.random.default_rng(len(keep))
    for i in range(3):
        for _ in range(200):
            a0, r = 10 ** rng.uniform(-5, -1), 10 ** rng.uniform(-1, 2)
            b, h, g = 10 ** rng.uniform(-3, 2), 10 ** rng.uniform(-3, 2), 10 ** rng.uniform(-4, 3)
            args = (a0, r, b, h, g, 10 ** rng.uniform(-9, 1), 1e-9)
            full, part = JETS[i](*args), table[i](*args)
            assert [repr(full[k]) for k in keep] == [repr(part[k]) for k in keep]
            assert all(part[k] is None for k in range(15) if k not in keep)


def test_pruning_drops_the_assignments_only_unused_outputs_need() -> None:
    tree = ast.parse(inspect.getsource(_llewellyn_jets))
    jet = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == "jet_3")
    sizes = [len(lean.prune(jet, keep).body) for keep in (lean.KEEP_X, lean.KEEP_1, lean.KEEP_G)]
    assert len(jet.body) >= sizes[0] > sizes[1] > sizes[2]
    with pytest.raises(ValueError, match="not a generated jet"):
        lean.prune(ast.parse("def f():\n    return 1\n").body[0], (0,))  # type: ignore[arg-type]
