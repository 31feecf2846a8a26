"""The lean jets: the generator's output, and the full jets' bits where they keep a value."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from bilatune.solver import _llewellyn_jets_lean as lean
from bilatune.solver._llewellyn_jets import JETS

ROOT = Path(__file__).resolve().parents[2]


def _tool():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("gen_lean_jets", ROOT / "tools/gen_lean_jets.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_module_is_the_generators_output() -> None:
    tool = _tool()
    want = {f.name: ast.dump(f) for f in tool.lean_functions()}
    tree = ast.parse((ROOT / "solver/_llewellyn_jets_lean.py").read_text())
    have = {f.name: ast.dump(f) for f in tree.body if isinstance(f, ast.FunctionDef)}
    assert have == want


@pytest.mark.parametrize(("table", "keep"), [(lean.JETS_X, 10), (lean.JETS_1, 4), (lean.JETS_G, 2)])
def test_the_kept_values_are_the_full_jets_bits(table: tuple, keep: int) -> None:
    rng = np.random.default_rng(keep)
    for i in range(3):
        kept = set()
        for _ in range(200):
            a0, r = 10 ** rng.uniform(-5, -1), 10 ** rng.uniform(-1, 2)
            b, h, g = 10 ** rng.uniform(-3, 2), 10 ** rng.uniform(-3, 2), 10 ** rng.uniform(-4, 3)
            args = (a0, r, b, h, g, 10 ** rng.uniform(-9, 1), 1e-9)
            full, part = JETS[i](*args), table[i](*args)
            assert len(part) == len(full)
            for k, v in enumerate(part):
                if v is not None:
                    assert repr(v) == repr(full[k])
                    kept.add(k)
        assert len(kept) == keep
