"""One step that resolves a case: kc -> keq -> (af, ad) -> s, shared by every entry point."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..models._doc import fill
from ..models._validate import ValidationError
from ..models.environment import equivalent_stiffness
from .options import TuneOptions, check_kc

__all__ = ["Case", "NoResultError", "Resolver", "resolve"]


class NoResultError(ValidationError):
    """A valid request whose tuning leaves nothing to work with; ``result`` holds the
    tuning's result JSON (its diagnosis says what to relax). Subclasses name the field
    (``FIELD``) and word the reason (``reason_of``)."""

    FIELD = "kc"

    def __init__(self, result: dict[str, Any]) -> None:
        self.result = result
        super().__init__(self.FIELD, self.reason_of(result))

    @staticmethod
    def reason_of(result: dict[str, Any]) -> str:
        return f"the tuning of kc = {result.get('kc')!r} N/m is {result.get('status')}"

    def __reduce__(self) -> tuple[Any, ...]:
        # Pickled across worker processes: rebuilt from the result alone.
        return (type(self), (self.result,))


@dataclass(frozen=True)
@fill()
class Case:
    """A cantilever under a set of options, resolved to the numbers the engine works with.

    Attributes
    ----------
    kc, keq : float
        Cantilever and environment stiffness (N/m).
    %(scaling)s
    opts : TuneOptions
        The validated options.
    """

    kc: float
    keq: float
    af: float
    ad: float
    opts: TuneOptions

    @property
    def s(self) -> float:
        """s = Af·keq/Ad (N/m): the one number the FP objective depends on."""
        return self.af * self.keq / self.ad

    @property
    def scaling(self) -> dict[str, float]:
        """``{"af", "ad"}`` as a result reports them."""
        return {"af": self.af, "ad": self.ad}


class Resolver:
    """``resolve`` of many kc under one set of options (a sweep's chunk): what they share
    (the contact's stiffness, the scaling's needs) is worked out once; each Case, and each
    error, is ``resolve``'s.

    Parameters
    ----------
    opts : TuneOptions
    """

    def __init__(self, opts: TuneOptions) -> None:
        self.opts = opts
        self._scale = opts.scaling.resolver()
        self._keq: Callable[[float], float] = opts.keq
        if opts.contact is None:
            self._keq = _rigid
        else:
            try:
                ks = opts.contact.stiffness()
            except ValueError:
                pass  # each kc then fails as opts.keq says
            else:
                self._keq = functools.partial(_in_series, ks=ks)

    def __call__(self, kc: Any) -> Case:
        """The Case of ``kc`` (N/m), as ``resolve(kc, opts)``."""
        k = check_kc(kc)
        keq = self._keq(k)
        af, ad = self._scale(k)
        return Case(k, keq, af, ad, self.opts)

    def many(self, kcs: Sequence[Any]) -> list[Case] | None:
        """The Cases of ``kcs`` (N/m), as ``__call__`` of each, when every kc is a finite
        float > 0 that resolves without error; None otherwise (``__call__`` of each then
        gives each one's Case or error)."""
        ks = list(kcs)
        if not all(type(k) is float and 0.0 < k < math.inf for k in ks):
            return None
        factors = self.opts.scaling.resolve_many(ks)
        if factors is None:
            return None
        if self._keq is _rigid:
            keqs = ks
        else:
            try:
                keqs = [self._keq(k) for k in ks]
            except ValueError:
                return None
        opts, new = self.opts, object.__new__
        out = []
        for k, keq, af, ad in zip(ks, keqs, *factors, strict=True):
            # A frozen dataclass's __init__ sets each field through object.__setattr__.
            case = new(Case)
            case.__dict__.update(kc=k, keq=keq, af=af, ad=ad, opts=opts)
            out.append(case)
        return out


def _rigid(k: float) -> float:
    # ``TuneOptions.keq`` of a checked kc without contact: kc itself.
    return k


def _in_series(k: float, ks: float) -> float:
    return equivalent_stiffness(k, ks)


def resolve(kc: Any, opts: TuneOptions) -> Case:
    """Validate ``kc`` (N/m) and derive keq (Hertz contact in series) and the scaling.

    Raises
    ------
    ValidationError
        Naming ``kc`` or the scaling field at fault.
    """
    k = check_kc(kc)
    keq = opts.keq(k)
    af, ad = opts.scaling.resolve(k)
    return Case(k, keq, af, ad, opts)
