"""The engine's keyword defaults are the option specs' (one definition, never restated)."""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from typing import Any

import pytest

from bilatune import models
from bilatune.models._validate import Spec, specs
from bilatune.models.scaling import OperatorNeeds
from bilatune.solver import requests

# The modules (the package's names of the same spelling are the functions).
analyze, pareto, plotdata, simulate, tune = (
    importlib.import_module(f"bilatune.solver.{m}")
    for m in ("analyze", "pareto", "plotdata", "simulate", "tune")
)

CASES: list[tuple[Callable[..., Any], dict[str, Spec]]] = [
    (tune.tune, requests.TUNE.fields),
    (analyze.analyze, requests.ANALYZE.fields),
    (pareto.pareto, requests.PARETO.fields),
    (simulate.simulate, requests.SIMULATE.fields),
    (simulate.resolve_controller, requests.SIMULATE.fields),
    (simulate.export_controller, requests.EXPORT.fields),
    (plotdata.bode_data, requests.PLOT_BODE.fields),
    (plotdata.llewellyn_data, requests.PLOT_LLEWELLYN.fields),
    (plotdata.region_data, requests.PLOT_REGION.fields),
    (models.scale_factors, specs(OperatorNeeds)),
]


def _given_defaults(fn: Callable[..., Any]) -> dict[str, Any]:
    """The parameters with a default other than None (None means "the spec's default")."""
    return {
        name: p.default
        for name, p in inspect.signature(fn).parameters.items()
        if p.default is not inspect.Parameter.empty and p.default is not None
    }


@pytest.mark.parametrize(("fn", "fields"), CASES, ids=lambda c: getattr(c, "__qualname__", ""))
def test_signature_defaults_are_the_specs(fn: Callable[..., Any], fields: dict[str, Spec]) -> None:
    checked = 0
    for name, default in _given_defaults(fn).items():
        if name not in fields:
            continue  # not a request field (e.g. export's fmt)
        spec_default = fields[name].default
        assert default == spec_default, (
            f"{fn.__qualname__}({name}={default!r}): spec says {spec_default!r}"
        )
        if isinstance(default, float):
            # The same object, not an equal literal: a float written again in a signature is a
            # new constant, so this fails where a default is restated rather than derived.
            assert default is spec_default, f"{fn.__qualname__}({name}=...) restates the default"
        checked += 1
    assert checked, f"{fn.__qualname__}: no default checked"


def test_margin_is_restated_nowhere() -> None:
    """The margin every engine function takes is the TuneOptions spec's value."""
    margin = specs(requests.TuneOptions)["margin"].default
    for fn in (tune.tune, analyze.analyze, pareto.pareto, simulate.simulate):
        assert inspect.signature(fn).parameters["margin"].default is margin


@requests.takes(requests.PARETO)
def _echo(kc: float, *, extra: int = 1, **options: Any) -> tuple[float, int, dict[str, Any]]:
    """What the decorated function receives."""
    return kc, extra, options


def test_takes_passes_every_field_with_its_default() -> None:
    fields = {n: s for n, s in requests.PARETO.fields.items() if n != "kc"}
    kc, extra, options = _echo(2.4)
    assert (kc, extra) == (2.4, 1)
    assert options.keys() == fields.keys()
    assert options["points"] == fields["points"].default
    assert options["margin"] is fields["margin"].default
    assert options["plant"] is None  # a group: its class's defaults, as before
    assert _echo(kc=3.0, points=5, extra=2) == (3.0, 2, {**options, "points": 5})
    assert list(inspect.signature(_echo).parameters) == ["kc", *fields, "extra"]


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((2.4,), {"marginn": 0.5}, "unexpected keyword argument 'marginn'"),
        ((2.4, "fp"), {}, "too many positional arguments"),
        ((), {"margin": 0.5}, "missing a required argument: 'kc'"),
    ],
)
def test_takes_rejects_what_a_spelled_out_signature_rejects(
    args: tuple[Any, ...], kwargs: dict[str, Any], match: str
) -> None:
    for fn in (tune.tune, _echo):
        with pytest.raises(TypeError, match=match):
            fn(*args, **kwargs)
