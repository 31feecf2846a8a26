"""Input checks and option definitions shared by every layer: each error names its field.

Two things live here because every package builds on them (models/ is the lowest layer):

- ``ValidationError``: a ``ValueError`` carrying the dotted path of the offending field as
  data (``err.field == "scaling.af"``) and the reason (``err.reason``); its message is
  ``"scaling.af: must be > 0, got -1.0"``. Callers never parse messages.
- ``quantity`` and ``group``: dataclass fields that declare a request option once, with its
  unit, default, bounds and one-line help (``Spec``); ``positive`` and ``nonnegative`` are
  ``quantity`` with the two common bounds. ``validate`` checks an instance against
  its specs, ``from_mapping`` builds one from the contract's dict; the service's schemas and
  the command line's options are generated from the same specs.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Spec",
    "ValidationError",
    "as_frequencies",
    "check_positive",
    "check_positives",
    "from_mapping",
    "group",
    "nonnegative",
    "positive",
    "quantity",
    "same_as",
    "specs",
    "validate",
]

T = TypeVar("T")


class ValidationError(ValueError):
    """Bad input: ``field`` is the dotted path of the field, ``reason`` what is wrong with it.

    Parameters
    ----------
    field : str
        Dotted path of the offending field ("kc", "scaling.af", "band.w_max"); "" when the
        error concerns the request as a whole.
    reason : str
        What is wrong, as a sentence fragment ("must be > 0, got -1.0").
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}" if field else reason)

    def within(self, prefix: str) -> ValidationError:
        """The same error with ``prefix`` put in front of its field ("af" -> "scaling.af")."""
        if not prefix:
            return self
        path = f"{prefix}.{self.field}" if self.field else prefix
        return type(self)(path, self.reason)

    def __reduce__(self) -> tuple[Any, ...]:
        # Pickled across worker processes: rebuild from the two fields, not from args.
        return (type(self), (self.field, self.reason))


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, or raise ``ValidationError`` naming ``name``.

    Parameters
    ----------
    name : str
        Field name used in the error.
    value : float
        The value to check (must be finite and > 0, or >= 0 with ``allow_zero``).
    allow_zero : bool
        Accept 0.

    Returns
    -------
    float
        The value as a Python float.
    """
    v = _real(name, value)
    if v > 0.0:
        return v
    if v < 0 or not allow_zero:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValidationError(name, f"must be {bound}, got {v!r}")
    return v


def check_positives(**values: float) -> tuple[float, ...]:
    """Each keyword's value checked by ``check_positive`` under its name, returned in order.

    >>> af, ad = check_positives(af=6e6, ad=5e4)
    """
    return tuple(check_positive(name, v) for name, v in values.items())


def _real(name: str, value: Any) -> float:
    """A finite real number as a float; text, flags and non-numbers are errors."""
    if type(value) is float and math.isfinite(value):
        return value  # the common case first: a sweep checks tens of thousands of these
    if isinstance(value, str | bytes | bool) or value is None:
        # float("2.4") would pass: a quantity must be a number, not text or a flag.
        raise ValidationError(name, f"must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError(name, f"must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValidationError(name, f"must be finite, got {v!r}")
    return v


def as_frequencies(w: ArrayLike, name: str = "w") -> NDArray[np.float64]:
    """Return angular frequencies as a float array; all must be finite and > 0 (rad/s).

    Parameters
    ----------
    w : array_like
        Angular frequencies (rad/s).
    name : str
        Field name used in the error.

    Returns
    -------
    numpy.ndarray
        ``w`` as a float64 array of the same shape.
    """
    try:
        arr = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(name, "must be real angular frequencies (rad/s)") from None
    if arr.size == 0:
        raise ValidationError(name, "must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(name, "must be finite")
    if not np.all(arr > 0):
        raise ValidationError(name, "must be > 0 rad/s (C(z) has a pole at w = 0)")
    return arr


# -- option definitions --------------------------------------------------------------------------
@dataclass(frozen=True)
class Spec:
    """How one request option is defined: type, unit, bounds, help, and its command-line flag.

    Attributes
    ----------
    kind : {"float", "int", "str", "bool", "group", "list", "object", "any"}
        The value's type; "group" is a nested option object (``group``); "list" a list of
        ``item`` (a kind, or of ``group`` objects); "object" a free-form JSON object; "any"
        a value validated by its owner.
    unit : str
        SI unit ("N/m", "rad/s"); "" for dimensionless.
    help : str
        One line: what it is, in the contract's words.
    gt, ge, lt, le : float, optional
        Bounds the library enforces (the service may add tighter ones of its own).
    nullable : bool
        None is a value of its own (it means "derive it": e.g. ``scaling.af``).
    choices : tuple of str, optional
        Allowed values of a "str" option.
    flag : str, optional
        The command-line option ("--af"); None derives "--" + the name with dashes.
    group : type, optional
        For kind "group" (and "list" of objects): the option class.
    item : str, optional
        For kind "list": the kind of its items ("float", "str", "group").
    min_items, max_items : int, optional
        For kind "list": bounds on its length.
    default : object
        The value when the field is left out (for a group: None, its class's defaults).
    example : object
        A typical value for documentation, where the default is none or not typical.
    off_below : float, optional
        For kind "float": 0 turns the option off, any other value is at least this (a
        weight of 1e-12 is a typo, not a weight).
    pattern : str, optional
        For kind "str": the whole value matches this regular expression.
    max_length : int, optional
        For kind "str": most characters.
    """

    kind: str
    unit: str
    help: str
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    nullable: bool = False
    choices: tuple[str, ...] | None = None
    flag: str | None = None
    group: type | None = None
    item: str | None = None
    min_items: int | None = None
    max_items: int | None = None
    default: Any = None
    example: Any = None
    off_below: float | None = None
    pattern: str | None = None
    max_length: int | None = None

    def describe(self) -> str:
        """The help with its unit, as shown in schemas and ``--help``: "Mass (kg)."."""
        unit = (
            f" ({self.unit})" if self.unit else " (dimensionless)" if self.kind == "float" else ""
        )
        text = self.help.rstrip(".")
        if unit and text.endswith(unit):  # the help already states it
            unit = ""
        return f"{text}{unit}."

    def check(self, name: str, value: Any) -> Any:
        """``value`` validated and normalized (float, int, str, bool), or ``ValidationError``."""
        if value is None:
            if self.nullable:
                return None
            raise ValidationError(name, "must not be null")
        if self.kind == "float":
            v: Any = _real(name, value)
            self._bounds(name, v)
            if self.off_below is not None and 0 < v < self.off_below:
                raise ValidationError(
                    name, f"must be 0 (off) or at least {_num(self.off_below)}, got {v!r}"
                )
            return v
        if self.kind == "int":
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValidationError(name, f"must be an integer, got {value!r}")
            f = float(value)
            if not math.isfinite(f) or f != int(f):
                raise ValidationError(name, f"must be an integer, got {value!r}")
            n = int(f)
            self._bounds(name, n)
            return n
        if self.kind == "str":
            if not isinstance(value, str):
                raise ValidationError(name, f"must be a string, got {value!r}")
            if self.max_length is not None and len(value) > self.max_length:
                raise ValidationError(
                    name, f"must have at most {self.max_length} characters, got {len(value)}"
                )
            if self.pattern is not None and not re.fullmatch(self.pattern, value):
                raise ValidationError(name, f"must match {self.pattern}, got {value!r}")
            if self.choices is not None and value not in self.choices:
                raise ValidationError(
                    name, f"must be one of {', '.join(self.choices)}, got {value!r}"
                )
            return value
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ValidationError(name, f"must be true or false, got {value!r}")
            return value
        if self.kind == "list":
            return self._items(name, value)
        return value

    def _items(self, name: str, value: Any) -> list[Any]:
        if isinstance(value, str | bytes | Mapping) or not isinstance(value, list | tuple):
            raise ValidationError(name, f"must be a list, got {type(value).__name__}")
        n = len(value)
        if self.min_items is not None and n < self.min_items:
            raise ValidationError(name, f"must have at least {self.min_items} items, got {n}")
        if self.max_items is not None and n > self.max_items:
            raise ValidationError(name, f"must have at most {self.max_items} items, got {n}")
        out: list[Any] = []
        for i, x in enumerate(value):
            where = f"{name}[{i}]"
            if self.item == "group" and self.group is not None:
                out.append(from_mapping(self.group, x, where))
            elif self.item == "float":
                v = _real(where, x)
                self._bounds(where, v)
                out.append(v)
            elif self.item == "str":
                if not isinstance(x, str):
                    raise ValidationError(where, f"must be a string, got {x!r}")
                out.append(x)
            else:
                out.append(x)
        return out

    def _bounds(self, name: str, v: float) -> None:
        lo, lo_open = (self.gt, True) if self.gt is not None else (self.ge, False)
        hi, hi_open = (self.lt, True) if self.lt is not None else (self.le, False)
        low_ok = lo is None or (v > lo if lo_open else v >= lo)
        high_ok = hi is None or (v < hi if hi_open else v <= hi)
        if low_ok and high_ok:
            return
        if lo is not None and hi is not None:
            interval = f"{'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}"
            raise ValidationError(name, f"must be in {interval}, got {v!r}")
        if not low_ok:
            raise ValidationError(name, f"must be {'>' if lo_open else '>='} {_num(lo)}, got {v!r}")
        raise ValidationError(name, f"must be {'<' if hi_open else '<='} {_num(hi)}, got {v!r}")


def _num(x: float | None) -> str:
    assert x is not None
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(x)


def quantity(
    default: Any,
    *,
    unit: str,
    help: str,
    kind: str = "float",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    nullable: bool = False,
    choices: tuple[str, ...] | None = None,
    flag: str | None = None,
    off_below: float | None = None,
) -> Any:
    """A dataclass field declaring a request option (see ``Spec``); ``default`` is its value."""
    spec = Spec(
        kind,
        unit,
        help,
        gt,
        ge,
        lt,
        le,
        nullable,
        choices,
        flag,
        default=default,
        off_below=off_below,
    )
    return dataclasses.field(default=default, metadata={"spec": spec})


def positive(
    default: Any, unit: str, help: str, *, nullable: bool = False, flag: str | None = None
) -> Any:
    """A ``quantity`` that must be > 0, in ``unit``; ``nullable``: None is allowed too."""
    return quantity(default, unit=unit, help=help, gt=0, nullable=nullable, flag=flag)


def nonnegative(
    default: Any, unit: str, help: str, *, nullable: bool = False, flag: str | None = None
) -> Any:
    """A ``quantity`` that must be >= 0, in ``unit``; ``nullable``: None is allowed too."""
    return quantity(default, unit=unit, help=help, ge=0, nullable=nullable, flag=flag)


def same_as(cls: Any, name: str) -> Any:
    """A new dataclass field declared as field ``name`` of option class ``cls`` is."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return dataclasses.field(default=f.default, metadata=f.metadata)


def group(cls: type, *, help: str, nullable: bool = False) -> Any:
    """A dataclass field holding a nested option object of class ``cls`` (default: ``cls()``).

    With ``nullable`` the default is None (the option is off unless given).
    """
    spec = Spec("group", "", help, nullable=nullable, group=cls)
    if nullable:
        return dataclasses.field(default=None, metadata={"spec": spec})
    return dataclasses.field(default_factory=cls, metadata={"spec": spec})


def specs(cls: Any) -> dict[str, Spec]:
    """The declared options of an option class, by field name, in declaration order."""
    return dict(_specs(cls if isinstance(cls, type) else type(cls)))


@functools.cache
def _specs(cls: type) -> tuple[tuple[str, Spec], ...]:
    # Per class, once: every option object is validated on construction (a sweep builds
    # tens of thousands of result gains) and walking the fields' metadata dominated it.
    return tuple(
        (f.name, f.metadata["spec"]) for f in dataclasses.fields(cls) if "spec" in f.metadata
    )


def validate(obj: Any) -> None:
    """Check and normalize every declared field of a frozen option dataclass, in place.

    Call it from ``__post_init__``; errors name the field (the caller adds the prefix).
    """
    for name, spec in specs(obj).items():
        value = getattr(obj, name)
        v: Any
        if spec.kind == "group":
            assert spec.group is not None
            if value is None and spec.nullable:
                continue
            v = from_mapping(spec.group, value, name)
        else:
            v = spec.check(name, value)
        object.__setattr__(obj, name, v)


def from_mapping(cls: type[T], value: Any, name: str) -> T:
    """Build option ``cls`` from None, an instance or the contract's dict (errors: name.field).

    Parameters
    ----------
    cls : type
        An option dataclass.
    value : None, cls or Mapping
        The option as the caller gave it: None means all defaults; missing keys take their
        defaults; unknown keys are errors.
    name : str
        The option's path in the request ("scaling", "experiment.interaction").

    Returns
    -------
    cls
        The validated option.
    """
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ValidationError(name, f"must be an object, got {type(value).__name__}")
    assert dataclasses.is_dataclass(cls)
    known = [f.name for f in dataclasses.fields(cls) if f.init]
    for key in value:
        if key not in known:
            raise ValidationError(
                f"{name}.{key}", f"unknown field (allowed: {', '.join(sorted(known))})"
            )
    try:
        return cls(**dict(value))
    except ValidationError as e:
        raise e.within(name) from None
