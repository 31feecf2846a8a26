"""Lean jets: the jets of ``_llewellyn_jets`` without the outputs a caller does not use.

Each lean jet is built at import from its full jet's syntax tree: the unused return values
become None and the assignments they alone need are dropped (dead code). What remains is the
same expressions in the same order, so every value it returns has the full jet's bits
(tests/solver/test_jets_lean.py). Kept outputs, as indices into the full jet's 15-tuple:

- ``JETS_X``: ψ and its first and second derivatives in (b, h, g), none in u (a condition at
  an end of the band);
- ``JETS_1``: ψ and its gradient in (b, h, g) (Newton on the curve ψ = 0);
- ``JETS_G``: ψ and ψ_g (Newton in g alone).
"""

from __future__ import annotations

import ast
import copy
import inspect
from collections.abc import Callable
from typing import Any

from . import _llewellyn_jets

__all__ = ["JETS_1", "JETS_G", "JETS_X", "KEEP_1", "KEEP_G", "KEEP_X", "prune"]

Jet = Callable[..., tuple[Any, ...]]

KEEP_X = (0, 1, 2, 3, 5, 6, 7, 9, 10, 12)
KEEP_1 = (0, 1, 2, 3)
KEEP_G = (0, 3)


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def prune(fn: ast.FunctionDef, keep: tuple[int, ...]) -> ast.FunctionDef:
    """``fn`` (a generated jet: docstring, assignments, one returned tuple) returning only the
    outputs ``keep``, None in the other places, without the assignments nothing kept needs."""
    ret = fn.body[-1]
    if not (isinstance(ret, ast.Return) and isinstance(ret.value, ast.Tuple)):
        raise ValueError(f"{fn.name}: not a generated jet")
    need: set[str] = set()
    elts: list[ast.expr] = []
    for i, e in enumerate(ret.value.elts):
        if i in keep:
            need |= _names(e)
            elts.append(e)
        else:
            elts.append(ast.copy_location(ast.Constant(None), e))
    kept: list[ast.stmt] = []
    for st in reversed(fn.body[1:-1]):
        if not (isinstance(st, ast.Assign) and isinstance(st.targets[0], ast.Name)):
            raise ValueError(f"{fn.name}: not a generated jet")
        if st.targets[0].id in need:
            need |= _names(st.value)
            kept.append(st)
    # A new tree sharing the unchanged nodes (compile does not alter them; a deep copy of
    # every jet would cost more than the parse).
    tup = ast.copy_location(ast.Tuple(elts, ast.Load()), ret.value)
    out = copy.copy(fn)  # shallow: name, arguments and annotations shared
    out.body = [fn.body[0], *reversed(kept), ast.copy_location(ast.Return(tup), ret)]
    return out


def _build(**keeps: tuple[int, ...]) -> list[tuple[Jet, Jet, Jet]]:
    """The lean jets of C1, C2, C3 for each of ``keeps`` (jet_i_<name>; one parse, one
    compile)."""
    try:  # through the module's loader: a zip import has the source too
        source = inspect.getsource(_llewellyn_jets)
    except (OSError, TypeError):
        # Installed without sources: the full jets, whose outputs are the same values.
        return [_llewellyn_jets.JETS] * len(keeps)
    path = _llewellyn_jets.__file__ or "_llewellyn_jets.py"
    tree = ast.parse(source)
    full = [f for f in tree.body if isinstance(f, ast.FunctionDef)]
    fns = []
    for suffix, keep in keeps.items():
        for f in full:
            lean = prune(f, keep)
            lean.name = f"{f.name}_{suffix}"
            fns.append(lean)
    # Compiled under the full jets' file name and line numbers: tracebacks point there.
    code = compile(ast.Module(body=list(fns), type_ignores=[]), path, "exec")
    ns: dict[str, Any] = {"Any": Any}
    exec(code, ns)
    jets = [ns[f.name] for f in fns]
    return [(jets[3 * n], jets[3 * n + 1], jets[3 * n + 2]) for n in range(len(keeps))]


#: The lean jets of C1, C2, C3 in order, by kept outputs.
JETS_X, JETS_1, JETS_G = _build(x=KEEP_X, grad=KEEP_1, g=KEEP_G)
