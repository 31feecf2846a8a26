"""The tuning result: the contract's result JSON as a dataclass."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["TuneResult", "clean"]


def clean(value: Any) -> Any:
    """Make ``value`` JSON-ready: numpy scalars to floats, non-finite floats to None."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    try:
        f = float(value)
    except (TypeError, ValueError):
        return value
    return f if math.isfinite(f) else None


@dataclass
class TuneResult:
    """Outcome of one tuning; ``to_dict()`` is the contract's result JSON.

    Attributes
    ----------
    status : str
        "optimal", "infeasible", or "error" (sweeps only: the item's input was rejected).
    scheme : str
        "fp" or "dff" (the scheme chosen, also under ``scheme="auto"``).
    kc, keq : float
        Cantilever and environment stiffness (N/m).
    scaling : dict
        ``af``, ``ad`` (dimensionless).
    gains : dict or None
        ``kfp`` (N/m), ``bfp`` (N·s/m), ``gn`` (m/(N·s)); None for DFF or infeasible.
    limits : dict or None
        ``gn_lim`` (m/(N·s)), ``kfp_max`` (N/m), ``bfp_min``, ``bfp_max`` (N·s/m).
    stability : dict or None
        ``certified``, ``band`` [w_min, w_max] (rad/s), ``w_c`` (rad/s, None if no failure
        below π/Te), ``c1_min``, ``c2_min``, ``c3_min`` (the conditions' minima on the
        certificate grid), ``certified_points``.
    transparency : dict or None
        Errors, objective, relaxed_bound (dimensionless), contact_stiffness_ratio
        (dimensionless), free_motion_damping (N·s/m).
    active : list of str
        Constraints binding at the optimum.
    diagnosis : dict or None
        For "infeasible": what conflicts, the best reachable values, what to relax.
    solver : dict
        ``iterations``, ``time_ms`` and details of the solve.
    extra : dict
        Scheme-specific sections (``dff``, ``choice``) and ``message`` for errors.
    """

    status: str
    scheme: str
    kc: float | None
    keq: float | None
    scaling: dict[str, Any] | None = None
    gains: dict[str, Any] | None = None
    limits: dict[str, Any] | None = None
    stability: dict[str, Any] | None = None
    transparency: dict[str, Any] | None = None
    active: list[str] = field(default_factory=list)
    diagnosis: dict[str, Any] | None = None
    solver: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the status is "optimal"."""
        return self.status == "optimal"

    def to_dict(self) -> dict[str, Any]:
        """The contract's result JSON (plain floats, lists and None)."""
        d: dict[str, Any] = {
            "status": self.status,
            "scheme": self.scheme,
            "kc": self.kc,
            "keq": self.keq,
            "scaling": self.scaling,
            "gains": self.gains,
            "limits": self.limits,
            "stability": self.stability,
            "transparency": self.transparency,
            "active": list(self.active),
            "diagnosis": self.diagnosis,
            "solver": self.solver,
        }
        d.update(self.extra)
        out: dict[str, Any] = clean(d)
        return out

    @classmethod
    def error(cls, kc: Any, scheme: str, message: str) -> TuneResult:
        """An item of a sweep whose input was rejected (status "error")."""
        k = kc if isinstance(kc, int | float) and not isinstance(kc, bool) else None
        return cls(status="error", scheme=scheme, kc=k, keq=None, extra={"message": message})
