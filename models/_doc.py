"""Docstring fragments: each numpydoc parameter block written once, with its units.

A docstring names a fragment on a line of its own, ``%(gains)s``, and ``fill`` puts the block
there, indented as the placeholder is (as matplotlib's ``_docstring.interpd`` does);
``%(Parameters: scaling, gains, w)s`` is the section's header and those blocks in turn. The
rendered docstrings (``help()``, the API pages) are complete; the source says where each
block comes from. ``documented`` writes an option class's Parameters from its fields' specs
(type, help and unit), so an option's docstring and its schema say the same; ``option`` makes
a class a frozen dataclass so documented.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar, dataclass_transform

from ._validate import Spec, specs, validate

__all__ = ["FRAGMENTS", "documented", "fill", "option", "option_params"]

T = TypeVar("T")


def _entries(*entries: tuple[str, str, str]) -> str:
    """numpydoc entries from (names, type, description) triples."""
    return "\n".join(f"{names} : {kind}\n    {text}" for names, kind, text in entries)


_GN = ("gn", "float", "Proportional velocity gain of the slave (m/(N·s)).")
_K_B = (("kfp", "float", "Integral gain (N/m)."), ("bfp", "float", "Proportional gain (N·s/m)."))
_PLANT = "Plant, optional"
_G = ("g", "float", "Normalized velocity gain g = Gn·Ad/Af (m/(N·s)).")

#: The shared parameter blocks, by name.
FRAGMENTS: dict[str, str] = {
    "scaling": _entries(("af, ad", "float", "Force and motion scaling factors (dimensionless).")),
    "gains": _entries(*_K_B, _GN),
    "normalized": _entries(*_K_B, _G),
    "w": _entries(("w", "array_like", "Angular frequencies, > 0 (rad/s).")),
    "plant": _entries(("plant", _PLANT, "Devices and sampling period; None means the paper's.")),
    "devices": _entries(("plant", _PLANT, "Devices; None means the paper's.")),
    "keq": _entries(("keq", "float", "Environment stiffness (N/m).")),
    "kc": _entries(("kc", "float", "Cantilever stiffness (N/m).")),
    "s": _entries(("s", "float", "Af·keq/Ad (N/m).")),
    "contact": _entries(("contact", "bool", "False for free motion (Ze = 0).")),
    "zop_returns": "Returns\n-------\nnumpy.ndarray\n"
    "    Zop (N·s/m), complex, same shape as ``w``.",
}  # fmt: skip

_PLACEHOLDER = re.compile(r"^(?P<indent>[ \t]*)%\((?P<name>[\w:, ]+)\)s[ \t]*$", re.MULTILINE)
_KINDS = {"float": "float", "int": "int", "str": "str", "bool": "bool"}


def _kind(spec: Spec) -> str:
    """The numpydoc type of a field: its kind, or the class of a nested option group."""
    if spec.kind == "group" and spec.group is not None:
        return spec.group.__name__
    return _KINDS.get(spec.kind, "object")


#: The JSON literals a field's help uses (the schemas' and the CLI's words), as Python says them.
_PYTHON_WORDS = {"null": "None", "true": "True", "false": "False"}
_JSON_WORD = re.compile(r"\b(null|true|false)\b")


def _python_words(text: str) -> str:
    return _JSON_WORD.sub(lambda m: _PYTHON_WORDS[m[1]], text)


def option_params(cls: type) -> str:
    """The numpydoc entries of an option class's fields, from their specs (in Python's words:
    None, True and False where the help says null, true and false)."""
    return _entries(
        *(
            (
                name,
                _kind(s) + (", optional" if s.nullable else ""),
                _python_words(s.describe()),
            )
            for name, s in specs(cls).items()
        )
    )


def fill(**extra: str) -> Callable[[T], T]:
    """A decorator that fills the ``%(name)s`` lines of a docstring (FRAGMENTS, then ``extra``).

    An unknown name is an error at import, not a hole in the rendered docstring.
    """
    fragments = {**FRAGMENTS, **extra}

    def put(match: re.Match[str]) -> str:
        name = match["name"]
        if name.startswith("Parameters:"):  # the section: its header, then the fragments named
            names = [n.strip() for n in name.removeprefix("Parameters:").split(",")]
            text = "\n".join(["Parameters", "----------", *(fragments[n] for n in names)])
        else:
            text = fragments[name]
        return textwrap.indent(text, match["indent"])

    def decorate(obj: T) -> T:
        doc = getattr(obj, "__doc__", None)
        if doc:  # None under python -OO
            target: Any = obj
            target.__doc__ = _PLACEHOLDER.sub(put, doc)
        return obj

    return decorate


@dataclass_transform(frozen_default=True)
def option(cls: type[T]) -> type[T]:
    """A class decorator for option classes: a frozen dataclass (of ``quantity`` and ``group``
    fields) whose docstring ends with the Parameters section of its fields (``documented``),
    validated on construction (``validate``; a class with rules of its own calls it from its
    ``__post_init__``)."""
    doc = cls.__doc__
    if doc and "%(parameters)s" not in doc:
        cls.__doc__ = f"{doc.rstrip()}\n\n    %(parameters)s\n    "
    if "__post_init__" not in vars(cls):
        setattr(cls, "__post_init__", validate)  # noqa: B010 (a method set on the class)
    return documented(dataclass(frozen=True)(cls))


def documented(cls: type[T]) -> type[T]:
    """A class decorator (above ``@dataclass``) for option classes: a ``%(parameters)s`` line
    of the docstring becomes the Parameters section of its fields (from their specs) and the
    error their validation raises."""
    section = (
        f"Parameters\n----------\n{option_params(cls)}\n\nRaises\n------\nValidationError\n"
        "    (a ValueError) When a field is out of its range; ``err.field`` names it."
    )
    return fill(parameters=section)(cls)
