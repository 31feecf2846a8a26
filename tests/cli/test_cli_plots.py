"""Rendering: every kind draws to PNG and SVG with matplotlib's Figure, never pyplot."""

from __future__ import annotations

import subprocess
import sys

import pytest
from matplotlib.figure import Figure

from bilatune.app.plots import MEDIA_TYPES, figure, render
from bilatune.solver.plotdata import plot_data

KC = 2.4  # N/m
SCALING = {"af": 6e6, "ad": 0.05e6}
GAINS = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SWEEP_ROWS = [
    {
        "kc": kc,
        "status": "optimal" if kc < 40 else "infeasible",
        "gains": {"kfp": 100.0 * kc, "bfp": 2.0, "gn": 48.0 / kc} if kc < 40 else None,
        "stability": {"certified": True} if kc < 40 else None,
        "transparency": {"contact_error": 0.1 * kc, "free_motion_error": 1 + kc}
        if kc < 40
        else None,
    }
    for kc in (0.05, 0.5, 2.4, 10.0, 48.0)
]
PARETO = {
    "kind": "pareto",
    "kc": KC,
    "keq": KC,
    "scaling": SCALING,
    "points": [
        {
            "weight_contact": w,
            "weight_free_motion": 1 - w,
            "contact_error": 2.0 - w,
            "free_motion_error": 1.0 + 10 * w,
            "objective": 1.0,
            "gains": GAINS,
            "certified": w < 0.9,
            "w_c": 35.0,
            "slope": -0.1,
        }
        for w in (0.1, 0.3, 0.5, 0.7, 0.95)
    ],
}


def _data(kind: str) -> dict:
    if kind == "sweep":
        return plot_data("sweep", results=SWEEP_ROWS)
    if kind == "pareto":
        return PARETO
    if kind == "region":
        return plot_data("region", kc=KC, scaling=SCALING)
    return plot_data(kind, kc=KC, gains=GAINS, scaling=SCALING)


@pytest.mark.parametrize("kind", ["bode", "llewellyn", "region", "sweep", "pareto"])
def test_png_and_svg(kind: str) -> None:
    data = _data(kind)
    png = render(kind, data, "png")
    assert png.startswith(PNG_MAGIC) and len(png) > 10_000
    svg = render(kind, data, "svg")
    assert svg.lstrip().startswith(b"<?xml") and b"<svg" in svg[:1000]
    assert isinstance(figure(kind, data), Figure)


def test_dff_bode_draws() -> None:
    data = plot_data("bode", kc=KC, scheme="dff", scaling=SCALING)
    assert render("bode", data, "png").startswith(PNG_MAGIC)


def test_bad_kind_or_format() -> None:
    with pytest.raises(ValueError, match=r"^format: "):
        render("region", _data("region"), "pdf")
    with pytest.raises(ValueError, match=r"^kind: "):
        render("nope", {}, "png")
    assert MEDIA_TYPES == {"png": "image/png", "svg": "image/svg+xml"}


def test_never_pyplot() -> None:
    """Rendering must not import pyplot (it would pick a GUI backend and keep global state)."""
    code = (
        "import sys; from bilatune.app.plots import render; "
        "from bilatune.solver.plotdata import plot_data; "
        "render('region', plot_data('region'), 'png'); "
        "render('region', plot_data('region'), 'svg'); "
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
