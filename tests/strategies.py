"""Hypothesis strategies shared by the property tests: log-uniform numbers, random plants."""

from __future__ import annotations

from hypothesis import strategies as st

from bilatune import models

Decades = tuple[float, float]


def log_uniform(lo_exp: float, hi_exp: float) -> st.SearchStrategy[float]:
    """10**e with e uniform in [lo_exp, hi_exp]: a positive number spanning those decades."""
    return st.floats(lo_exp, hi_exp, allow_nan=False, allow_infinity=False).map(
        lambda e: float(10.0**e)
    )


def plants(
    mv: Decades, bv: Decades, tau: Decades, te: Decades | None = None
) -> st.SearchStrategy[models.Plant]:
    """Plants with Mv (kg), Bv (N·s/m), τ1 and τ2 (s) and Te (s; None: the paper's) drawn
    log-uniformly over the given decades."""
    fields = {"mv": mv, "bv": bv, "tau1": tau, "tau2": tau}
    if te is not None:
        fields["te"] = te
    return st.builds(models.Plant, **{k: log_uniform(*v) for k, v in fields.items()})
