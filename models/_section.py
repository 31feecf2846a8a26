"""Result sections: dataclasses with attribute access, read-only mapping access, to/from JSON.

The base of every typed result (the engine's, ``solver.result``, and the simulator's,
``sim.result``) and of the gains, which are both an input and a result section. Fields are
declared with ``out(...)``: a ``Spec`` (kind, unit, help) from which the service's response
schemas are generated.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import threading
from collections.abc import Callable, Iterator, Mapping
from typing import Any, ClassVar, TypeVar

from ._json import JSON, json_ready
from ._validate import Spec

__all__ = ["Section", "clean", "deferrable", "out", "section", "values"]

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
            For a name that is not a field of the class, or a field without a default left out.
        """
        return _install(cls)(**values)  # type: ignore[no-any-return]

    @classmethod
    def deferred(cls: type[S], build: Callable[[Any], S], key: Any, /, **values: Any) -> S:
        """An instance whose deferrable fields (``deferrable``) are built on first read.

        ``values`` are the other fields, as for ``trusted`` (defaults where left out);
        ``build(key)`` returns the whole instance, whose deferrable fields this one then
        takes, once, when any of them is first read (or the instance is pickled). A sweep's
        items hold their numbers this way until they are read: each is then one object for
        the cyclic collector, not eight.

        Raises
        ------
        TypeError
            For a class without deferrable fields, or a name that is not one of its other
            fields.
        """
        names = _DEFERRABLE.get(cls)
        if names is None:
            raise TypeError(f"{cls.__name__}: no deferrable fields")
        return _maker(cls, names)(build, key, **values)  # type: ignore[no-any-return]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # Each class its own ``trusted``, replaced at its first call by the constructor
        # generated for the class (a subclass must not find its parent's in the MRO).
        type.__setattr__(cls, "trusted", classmethod(_first_trusted))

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

    def to_json(self) -> str:
        """``to_dict()`` as compact JSON (no spaces, NaN and infinities as null): the same
        text as ``models._json.JSON.encode(self.to_dict())``, written by code generated for
        the class, without the dicts in between.

        Raises
        ------
        ValueError
            Where that encoding raises (a value JSON cannot hold).
        """
        return _json_writer(type(self))(self)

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


_STR = json.encoder.encode_basestring_ascii  # the encoder's own (``ensure_ascii``)
_FLOAT = float.__repr__
_INT = int.__repr__


def _value_json(v: Any) -> str:
    """``JSON.encode(clean(v))`` for a field's value: the usual types written here, any
    other (numpy values, dicts, a subclass of a builtin) by that encoding itself."""
    t = type(v)
    if t is float:
        return _FLOAT(v) if math.isfinite(v) else "null"
    if t is str:
        return _STR(v)
    if v is None:
        return "null"
    if t is bool:
        return "true" if v else "false"
    if t is int:
        return _INT(v)
    if t is list or t is tuple:
        return "[" + ",".join([_value_json(x) for x in v]) + "]"
    if isinstance(v, Section):
        return v.to_json()
    return JSON.encode(clean(v))


@functools.cache
def _json_writer(cls: type) -> Callable[[Any], str]:
    """``to_json`` of ``cls``: code generated from its fields (in ``to_dict``'s order, its
    ``_OMIT_NONE`` left out when None) that writes each value with ``_value_json``. A class
    with a ``to_dict`` of its own is written from that one."""
    own = getattr(cls, "to_dict", None) is not Section.to_dict
    if own or cls._names.__func__ is not Section._names.__func__:  # type: ignore[attr-defined]
        return lambda obj: JSON.encode(obj.to_dict())
    omit = cls._OMIT_NONE  # type: ignore[attr-defined]
    lines = []
    for name in _field_names(cls):
        if not name.isidentifier():
            raise TypeError(f"{cls.__name__}: field {name!r} cannot be an attribute")
        key = "," + JSON.encode(name) + ":"
        # the usual values written inline (a call of ``_value_json`` costs more than them)
        value = "(_f(_v) if _t is float and _fin(_v) else _s(_v) if _t is str else _j(_v))"
        lines.append(f"_v = _obj.{name}")
        if name in omit:
            lines.append("if _v is not None:")
            lines.append(f"    _t = type(_v); _out.append({key!r} + {value})")
        else:
            lines.append(f"_t = type(_v); _out.append({key!r} + {value})")
    src = "\n    ".join(
        [
            "def to_json(_obj):",
            "_out = []",
            *lines,
            "return '{' + ''.join(_out)[1:] + '}'",
        ]
    )
    env: dict[str, Any] = {"_j": _value_json, "_f": _FLOAT, "_fin": math.isfinite, "_s": _STR}
    exec(src, env)  # code from the class's own field names, nothing external
    fn: Callable[[Any], str] = env["to_json"]
    fn.__qualname__ = f"{cls.__qualname__}.to_json"
    return fn


class _Unset:
    """A keyword not given to a generated constructor (None is a value)."""

    def __repr__(self) -> str:
        return "<unset>"


_UNSET = _Unset()


@functools.cache
def _maker(cls: type, deferred: tuple[str, ...] = ()) -> Callable[..., Any]:
    """``cls.trusted``'s constructor: code generated for the class that assigns its fields in
    order to a new instance, as attributes (a mutable class) or into its ``__dict__`` (a
    frozen one, whose ``__setattr__`` refuses).

    In field order, as ``__init__`` does: the instances then share their keys (a dict built
    apart and assigned would take twice the memory of each). One generated function instead
    of a loop over the fields: a sweep builds seven sections per item. Attributes set one by
    one stay in the instance, without a dict object of their own for the collector to track.
    With ``deferred`` (``Section.deferred``): those fields are left out, and the builder and
    its key are kept instead.
    """
    env: dict[str, Any] = {"_new": object.__new__, "_cls": cls, "_UNSET": _UNSET}
    params, body = [], []
    mutable = getattr(cls, "__setattr__", None) is object.__setattr__

    def into(name: str) -> str:
        return f"_obj.{name}" if mutable else f"_d[{name!r}]"

    for i, f in enumerate(dataclasses.fields(cls)):
        # The generated code's own names begin with "_": a field's must not.
        if f.name.startswith("_") or not f.name.isidentifier():
            raise TypeError(f"{cls.__name__}: field {f.name!r} cannot be a keyword")
        if f.name in deferred:
            continue
        if f.default_factory is not dataclasses.MISSING:
            env[f"_f{i}"] = f.default_factory
            params.append(f"{f.name}=_UNSET")
            body.append(f"{into(f.name)} = _f{i}() if {f.name} is _UNSET else {f.name}")
        elif f.default is not dataclasses.MISSING:
            env[f"_d{i}"] = f.default
            params.append(f"{f.name}=_d{i}")
            body.append(f"{into(f.name)} = {f.name}")
        else:
            params.append(f"{f.name}=_UNSET")
            body.append(f"if {f.name} is _UNSET: _missing({f.name!r})")
            body.append(f"{into(f.name)} = {f.name}")
    env["_missing"] = functools.partial(_no_field, cls, "missing")
    env["_unknown"] = functools.partial(_no_field, cls, "unknown")
    head = "_build, _key, /, *" if deferred else "*"
    if deferred:
        body += [f"{into('_defer_build')} = _build", f"{into('_defer_key')} = _key"]
    src = "\n    ".join(
        [
            f"def trusted({head}, {', '.join(params)}, **_extra):",
            "if _extra: _unknown(min(_extra))",
            "_obj = _new(_cls)",
            "" if mutable else "_d = _obj.__dict__",
            *body,
            "return _obj",
        ]
    )
    exec(src, env)  # code from the class's own field names, nothing external
    fn: Callable[..., Any] = env["trusted"]
    fn.__qualname__ = f"{cls.__qualname__}.trusted"
    fn.__doc__ = Section.trusted.__doc__
    return fn


#: The deferrable fields of each class that has some (``deferrable``).
_DEFERRABLE: dict[type, tuple[str, ...]] = {}


def deferrable(*names: str) -> Callable[[type[S]], type[S]]:
    """Let a dataclass's fields ``names`` be built on first read (``Section.deferred``).

    Applied above ``@dataclass``. Each field gets a descriptor that only an instance lacking
    the field reaches (a non-data descriptor: every other read is the plain attribute's);
    the class reads as before (``Cls.field`` is its default). Pickling builds them first.
    """

    def decorate(cls: type[S]) -> type[S]:
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = [n for n in names if n not in fields]
        if unknown:
            raise TypeError(f"{cls.__name__}: {unknown[0]!r} is not a field")
        for n in names:
            setattr(cls, n, _Deferred(n, fields[n].default, names))
        _DEFERRABLE[cls] = tuple(names)
        cls.__getstate__ = _getstate  # type: ignore[method-assign]
        return cls

    return decorate


class _Deferred:
    """A deferrable field (``deferrable``): reached only from an instance lacking it."""

    __slots__ = ("default", "name", "names")

    def __init__(self, name: str, default: Any, names: tuple[str, ...]) -> None:
        self.name, self.default, self.names = name, default, names

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            if self.default is dataclasses.MISSING:
                raise AttributeError(self.name)
            return self.default
        built = _build_deferred(obj, self.names)
        if built is not None:
            return built[self.name]
        try:  # built by another thread meanwhile, or a field never set
            return obj.__dict__[self.name]
        except KeyError:
            raise AttributeError(
                f"{type(obj).__name__!r} object has no attribute {self.name!r}"
            ) from None


#: One build at a time: the first wins, and every reader then sees the objects it built.
_BUILD_LOCK = threading.RLock()


def _build_deferred(obj: Any, names: tuple[str, ...]) -> dict[str, Any] | None:
    """Give ``obj`` its deferred fields from its builder; their values, or None if it had
    no builder (built already, maybe by another thread, or never deferred).

    A field the instance was given meanwhile (a write before the first read) keeps that
    value.
    """
    with _BUILD_LOCK:
        whole = _whole(obj)
        if whole is None:
            return None
        own = obj.__dict__
        for n in names:
            if n not in own:
                object.__setattr__(obj, n, getattr(whole, n))
        object.__delattr__(obj, "_defer_build")
        object.__delattr__(obj, "_defer_key")
        return {n: own[n] for n in names}


def _whole(obj: Any) -> Any:
    """The whole instance a deferred ``obj`` stands for (None: it has no builder)."""
    try:
        build = object.__getattribute__(obj, "_defer_build")
        key = object.__getattribute__(obj, "_defer_key")
    except AttributeError:
        return None
    return build(key)


def _getstate(self: Any) -> dict[str, Any]:
    """Pickling: the values of every field, never a builder. An unread item's are its own
    (what it was given, or written since) over those of the whole instance it stands for,
    built for the pickle and not kept."""
    own = self.__dict__
    if "_defer_build" not in own:
        return dict(own)
    with _BUILD_LOCK:
        whole = _whole(self)
        if whole is None:  # built meanwhile by another thread
            return dict(own)
        state = {n: getattr(whole, n) for n in _DEFERRABLE[type(self)]}
        state.update((k, v) for k, v in own.items() if not k.startswith("_defer_"))
        return state


def _first_trusted(cls: Any, /, **values: Any) -> Any:
    return _install(cls)(**values)


def _install(cls: type) -> Callable[..., Any]:
    """Generate ``cls.trusted`` and put it on the class: later calls go to it directly."""
    fn = _maker(cls)
    if cls is not Section:
        type.__setattr__(cls, "trusted", staticmethod(fn))
    return fn


def _no_field(cls: type, what: str, name: str) -> None:
    raise TypeError(f"{cls.__name__}: {what} field {name!r}")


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
