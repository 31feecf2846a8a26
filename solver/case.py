"""One step that resolves a case: kc -> keq -> (af, ad) -> s, shared by every entry point."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..models._doc import fill
from .options import TuneOptions, check_kc

__all__ = ["Case", "resolve"]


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
