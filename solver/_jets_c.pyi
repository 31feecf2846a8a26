"""Stub of the C extension built from _jets_c.c (tools/gen_jets_c.py): see _llewellyn_jets_lean."""

from collections.abc import Callable
from typing import Any

#: The jets' names, in the order of ``bind``'s tuple: each is a module attribute
#: ``(a0, r, b, h, g, u, eps, /) -> tuple`` (15 values, None where a lean jet keeps none).
NAMES: tuple[str, ...]
SOURCE_SHA256: str

def bind(jets: tuple[Callable[..., tuple[Any, ...]], ...], /) -> None: ...
def __getattr__(name: str) -> Callable[..., tuple[Any, ...]]: ...
