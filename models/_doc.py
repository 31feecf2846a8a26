"""Docstring fragments: each numpydoc parameter block written once, with its units.

A docstring names a fragment on a line of its own, ``%(gains)s``, and ``fill`` puts the block
there, indented as the placeholder is (as matplotlib's ``_docstring.interpd`` does). The
rendered docstrings (``help()``, the API pages) are complete; the source says where each
block comes from. ``option_params`` writes the block of option fields from their specs (type,
help and unit), so an option's docstring and its schema say the same.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Callable
from typing import Any, TypeVar

from ._validate import specs

__all__ = ["FRAGMENTS", "documented", "fill", "option_params"]

T = TypeVar("T")

#: The shared parameter blocks, by name.
FRAGMENTS: dict[str, str] = {
    "scaling": """\
af, ad : float
    Force and motion scaling factors (dimensionless).""",
    "gains": """\
kfp : float
    Integral gain (N/m).
bfp : float
    Proportional gain (N·s/m).
gn : float
    Proportional velocity gain of the slave (m/(N·s)).""",
    "normalized": """\
kfp : float
    Integral gain (N/m).
bfp : float
    Proportional gain (N·s/m).
g : float
    Normalized velocity gain g = Gn·Ad/Af (m/(N·s)).""",
    "w": """\
w : array_like
    Angular frequencies, > 0 (rad/s).""",
    "plant": """\
plant : Plant, optional
    Devices and sampling period; None means the paper's.""",
    "devices": """\
plant : Plant, optional
    Devices; None means the paper's.""",
}

_PLACEHOLDER = re.compile(r"^(?P<indent>[ \t]*)%\((?P<name>\w+)\)s[ \t]*$", re.MULTILINE)
_KINDS = {"float": "float", "int": "int", "str": "str", "bool": "bool"}


def option_params(cls: type) -> str:
    """The numpydoc entries of an option class's fields, from their specs."""
    lines = []
    for name, spec in specs(cls).items():
        kind = _KINDS.get(spec.kind, "object")
        lines += [
            f"{name} : {kind}{', optional' if spec.nullable else ''}",
            f"    {spec.describe()}",
        ]
    return "\n".join(lines)


def fill(**extra: str) -> Callable[[T], T]:
    """A decorator that fills the ``%(name)s`` lines of a docstring (FRAGMENTS, then ``extra``).

    An unknown name is an error at import, not a hole in the rendered docstring.
    """
    fragments = {**FRAGMENTS, **extra}

    def put(match: re.Match[str]) -> str:
        return textwrap.indent(fragments[match["name"]], match["indent"])

    def decorate(obj: T) -> T:
        doc = getattr(obj, "__doc__", None)
        if doc:  # None under python -OO
            target: Any = obj
            target.__doc__ = _PLACEHOLDER.sub(put, doc)
        return obj

    return decorate


def documented(cls: type[T]) -> type[T]:
    """A class decorator (above ``@dataclass``): ``%(fields)s`` in the docstring becomes the
    entries of the class's option fields, from their specs."""
    return fill(fields=option_params(cls))(cls)
