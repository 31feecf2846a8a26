"""Result sections: dataclasses with attribute access, read-only mapping access, to/from JSON.

The base of every typed result (the engine's, ``solver.result``, and the simulator's,
``sim.result``) and of the gains, which are both an input and a result section. Fields are
declared with ``out(...)``: a ``Spec`` (kind, unit, help) from which the service's response
schemas are generated.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar, TypeVar

from ._json import json_ready
from ._validate import Spec

__all__ = ["Section", "clean", "out", "section", "values"]

S = TypeVar("S", bound="Section")


def clean(value: Any) -> Any:
    """Make ``value`` JSON-ready: sections to dicts, numpy scalars to floats, NaN/inf to None."""
    return json_ready(value, _section_dict)


def _section_dict(value: Any) -> Any:
    return value.to_dict() if isinstance(value, Section) else NotImplemented


def out(
    kind: str = "float",
    *,
    unit: str = "",
    help: str,
    group: type | None = None,
    item: str | None = None,
    default: Any = None,
    required: bool = False,
) -> Any:
    """A result field: its kind, unit and one-line help (``Spec``); None unless ``default``.

    ``required`` marks a field every result of the class carries (never absent, maybe null).
    """
    spec = Spec(kind, unit, help, nullable=not required, group=group, item=item)
    meta = {"spec": spec, "required": required}
    if kind in ("list", "object") and default is None and required:
        factory = list if kind == "list" else dict
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def section(group: type, help: str, *, required: bool = True) -> Any:
    """A result field holding one section of class ``group`` (``out("group", ...)``).

    Required unless told: every result of the class carries it, null where it does not apply.
    """
    return out("group", group=group, help=help, required=required)


def values(item: str | type, help: str, *, unit: str = "", required: bool = True) -> Any:
    """A result field holding a list: of values of kind ``item`` ("float", "str", "pair"), in
    ``unit``, or of sections of class ``item`` (``out("list", ...)``); required unless told.
    """
    if isinstance(item, str):
        return out("list", item=item, unit=unit, help=help, required=required)
    return out("list", group=item, item="group", unit=unit, help=help, required=required)


class Section(Mapping[str, Any]):
    """Base of every result class: attributes, read-only mapping access, to/from JSON.

    Subclasses are dataclasses. Fields whose value is None and that are not ``required`` are
    left out of ``to_dict()`` when the class lists them in ``_OMIT_NONE`` (scheme-specific
    sections such as ``dff``); every other field is always present, null where it does not
    apply.
    """

    _OMIT_NONE: ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        # Only the fields holding sections need a look (per class, cached: a sweep builds
        # tens of thousands of results and walking every field's metadata dominated it).
        for name, kind, group in _nested(type(self)):
            v = getattr(self, name)
            if kind == "group" and isinstance(v, Mapping):
                object.__setattr__(self, name, _coerce(group, v))
            elif kind == "list" and isinstance(v, list):
                object.__setattr__(self, name, [_coerce(group, x) for x in v])
            elif kind == "object" and isinstance(v, Mapping):
                object.__setattr__(self, name, {k: _coerce(group, x) for k, x in v.items()})

    @classmethod
    def trusted(cls: type[S], **values: Any) -> S:
        """An instance from values already in their final form, without ``__init__``.

        For results the engine assembles from its own numbers: nested sections are passed as
        sections, numbers as Python floats (checked by the caller, once for a whole batch,
        where the class would check them per field); fields left out take their defaults.
        ``__post_init__`` does not run, so nothing is coerced.

        Raises
        ------
        TypeError
            For a name that is not a field of the class.
        """
        obj = object.__new__(cls)
        # Filled in field order, as __init__ does: the instances then share their keys (a
        # dict built apart and assigned would take twice the memory of each).
        d = obj.__dict__
        given = 0
        for name, default, factory in _defaults(cls):
            if name in values:
                d[name] = values[name]
                given += 1
            elif factory is not None:
                d[name] = factory()
            elif default is not dataclasses.MISSING:
                d[name] = default
            else:
                raise TypeError(f"{cls.__name__}: missing field {name!r}")
        if given != len(values):
            unknown = sorted(set(values) - set(_field_names(cls)))
            raise TypeError(f"{cls.__name__}: unknown field {unknown[0]!r}")
        return obj

    # -- mapping access (read-only) ------------------------------------------------------------
    @classmethod
    def _names(cls) -> tuple[str, ...]:
        return _field_names(cls)

    def __getitem__(self, key: str) -> Any:
        if key in self._names():
            return getattr(self, key)
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    # -- JSON ------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The contract's JSON of this result (plain floats, lists, dicts and None)."""
        out: dict[str, Any] = {}
        omit = self._OMIT_NONE
        for name in self._names():
            v = getattr(self, name)
            if v is None and name in omit:
                continue
            out[name] = clean(v)
        return out

    @classmethod
    def from_dict(cls: type[S], data: Mapping[str, Any], *, strict: bool = True) -> S:
        """Rebuild a result from its JSON (``to_dict()`` or a service's response).

        Parameters
        ----------
        data : Mapping
            The JSON object.
        strict : bool
            Unknown keys are a ``TypeError`` (a drift between two definitions); with False
            they are ignored (a newer service may send more).
        """
        names = cls._names()
        unknown = [k for k in data if k not in names]
        if unknown and strict:
            raise TypeError(f"{cls.__name__}: unknown field {unknown[0]!r}")
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            if f.name not in data:
                continue
            v = data[f.name]
            spec: Spec | None = f.metadata.get("spec")
            if spec is not None and spec.group is not None and v is not None:
                if spec.kind == "group":
                    v = _from(spec.group, v, strict)
                elif spec.kind == "list":
                    v = [_from(spec.group, x, strict) for x in v]
                elif spec.kind == "object":
                    v = {k: _from(spec.group, x, strict) for k, x in v.items()}
            kwargs[f.name] = v
        return cls(**kwargs)


@functools.cache
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@functools.cache
def _defaults(cls: type) -> tuple[tuple[str, Any, Any], ...]:
    """(name, default, default factory or None) of each field of a class, in order."""
    return tuple(
        (
            f.name,
            f.default,
            None if f.default_factory is dataclasses.MISSING else f.default_factory,
        )
        for f in dataclasses.fields(cls)
    )


@functools.cache
def _nested(cls: type) -> tuple[tuple[str, str, type], ...]:
    """(name, kind, group) of the fields of ``cls`` whose values are sections."""
    out = []
    for f in dataclasses.fields(cls):
        spec: Spec | None = f.metadata.get("spec")
        if spec is not None and spec.group is not None and spec.kind in ("group", "list", "object"):
            out.append((f.name, spec.kind, spec.group))
    return tuple(out)


def _coerce(cls: type, v: Any) -> Any:
    if isinstance(v, cls) or not isinstance(v, Mapping):
        return v
    if issubclass(cls, Section):
        return cls.from_dict(v)
    return cls(**v)


def _from(cls: type, v: Any, strict: bool) -> Any:
    if isinstance(v, cls) or not isinstance(v, Mapping):
        return v
    if issubclass(cls, Section):
        return cls.from_dict(v, strict=strict)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    return cls(**{k: x for k, x in v.items() if k in names or strict})
