"""One step that resolves a case: kc -> keq -> (af, ad) -> s, shared by every entry point."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..models._doc import fill
from ..models._validate import ValidationError
from .options import TuneOptions, check_kc

__all__ = ["Case", "NoResultError", "resolve"]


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
