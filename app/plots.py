"""Drawing bilatune's plots from ``solver.plot_data``'s dicts: Figures, PNG and SVG bytes.

Only drawing lives here; every number comes from the data (computed in solver/plotdata.py with
models/). Rendered with ``matplotlib.figure.Figure`` and the Agg/SVG canvases, never pyplot, so
it is safe in a server and in worker threads.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.backends.backend_svg import FigureCanvasSVG
from matplotlib.figure import Figure
from numpy.typing import NDArray

__all__ = ["FORMATS", "MEDIA_TYPES", "figure", "render"]

#: Output formats and their media types (the REST route picks one by the Accept header).
MEDIA_TYPES = {"png": "image/png", "svg": "image/svg+xml"}
FORMATS = tuple(MEDIA_TYPES)
#: Resolution of PNG output (dots per inch).
PNG_DPI = 110

_UNIT_Z = "N·s/m"
_GAIN_LABELS = {"kfp": "Kfp (N/m)", "bfp": "Bfp (N·s/m)", "gn": "Gn (m/(N·s))"}


def _arr(values: Sequence[Any] | None) -> NDArray[np.float64]:
    """A data list as floats (None, i.e. missing or non-finite, becomes NaN)."""
    return np.array([np.nan if v is None else v for v in (values or [])], dtype=np.float64)


def _db(mag: Sequence[Any]) -> NDArray[np.float64]:
    with np.errstate(divide="ignore"):
        return np.asarray(20.0 * np.log10(_arr(mag)))


def _fmt(x: Any) -> str:
    return "—" if x is None else f"{float(x):.4g}"


def _subtitle(data: Mapping[str, Any]) -> str:
    scaling = data.get("scaling") or {}
    parts = [
        f"{str(data.get('scheme', '')).upper()}",
        f"kc = {_fmt(data.get('kc'))} N/m",
        f"keq = {_fmt(data.get('keq'))} N/m",
        f"Af = {_fmt(scaling.get('af'))}",
        f"Ad = {_fmt(scaling.get('ad'))}",
    ]
    gains = data.get("gains")
    if gains:
        parts.append(
            f"Kfp = {_fmt(gains.get('kfp'))} N/m, Bfp = {_fmt(gains.get('bfp'))} N·s/m, "
            f"Gn = {_fmt(gains.get('gn'))} m/(N·s)"
        )
    return ", ".join(p for p in parts if p)


def _bode(fig: Figure, data: Mapping[str, Any]) -> None:
    w = _arr(data["w"])
    asym = data["asymptotes"]
    axes = fig.subplots(2, 2, sharex=True)
    columns = [
        (
            "Contact (Ze = keq/jω)",
            data["contact"],
            [
                ("ideal (Af/Ad)·Ze", data["ideal"], "k--"),
                ("low-ω asymptote", asym["contact_low"], "C2:"),
            ],
        ),
        ("Free motion (Ze = 0)", data["free"], [("low-ω asymptote", asym["free_low"], "C2:")]),
    ]
    band = data.get("band")
    for col, (title, zop, refs) in enumerate(columns):
        mag_ax: Axes = axes[0, col]
        ph_ax: Axes = axes[1, col]
        mag_ax.semilogx(w, _db(zop["mag"]), "C0", lw=2, label="Zop")
        ph_ax.semilogx(w, _arr(zop["phase_deg"]), "C0", lw=2, label="Zop")
        for label, curve, style in [*refs, ("high-ω asymptote Mv·jω", asym["high"], "C3-.")]:
            mag_ax.semilogx(w, _db(curve["mag"]), style, lw=1.2, label=label)
            ph_ax.semilogx(w, _arr(curve["phase_deg"]), style, lw=1.2, label=label)
        mag_ax.set_title(title)
        mag_ax.set_ylabel(f"|Zop| (dB re 1 {_UNIT_Z})")
        ph_ax.set_ylabel("phase (°)")
        ph_ax.set_xlabel("ω (rad/s)")
        if band:
            for ax in (mag_ax, ph_ax):
                ax.axvspan(band[0], band[1], color="0.95", zorder=0)
        for ax in (mag_ax, ph_ax):
            ax.grid(True, which="both", alpha=0.3)
        mag_ax.legend(fontsize="small")
    fig.suptitle(f"Felt impedance\n{_subtitle(data)}", fontsize="medium")


def _llewellyn(fig: Figure, data: Mapping[str, Any]) -> None:
    w = _arr(data["w"])
    axes = fig.subplots(3, 1, sharex=True)
    units = data.get("units", {})
    band, w_c = data.get("band"), data.get("w_c")
    envelope = data.get("envelope")
    for ax, name in zip(axes, ("c1", "c2", "c3"), strict=True):
        y = _arr(data[name])
        if envelope:
            lo, hi = _arr(envelope[name]["min"]), _arr(envelope[name]["max"])
            ax.fill_between(w, lo, hi, color="C0", alpha=0.2, lw=0, label="over the box")
            ax.plot(w, lo, lw=0.8, color="C0", ls=":")
        ax.plot(w, y, lw=1.8, color="C0", label="nominal plant")
        ax.fill_between(w, y, 0.0, where=y < 0, color="C3", alpha=0.3, interpolate=True)
        ax.axhline(0.0, color="k", lw=0.8)
        if band:
            ax.axvspan(band[0], band[1], color="C2", alpha=0.1, zorder=0)
        if w_c is not None and w[0] <= w_c <= w[-1]:
            ax.axvline(w_c, color="C3", ls="--", lw=1.2)
        ax.set_ylabel(f"{name.upper()} ({units.get(name, '')})")
        ax.grid(True, alpha=0.3)
    if w_c is not None and w[0] <= w_c <= w[-1]:
        axes[0].annotate(
            f"ω_c = {w_c:.4g} rad/s",
            xy=(w_c, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(4, -12),
            textcoords="offset points",
            color="C3",
        )
    if envelope:
        axes[0].legend(loc="best", fontsize="small", title=f"{envelope['plants']} plants")
    axes[-1].set_xlabel("ω (rad/s)  (shaded: the band)")
    verdict = "certified on the band" if data.get("certified") else "fails inside the band"
    fig.suptitle(f"Llewellyn's conditions, {verdict}\n{_subtitle(data)}", fontsize="medium")


def _region(fig: Figure, data: Mapping[str, Any]) -> None:
    ax = fig.subplots()
    ad = _arr(data["ad"])
    af = _arr(data["af"])
    for i, reg in enumerate(data["regions"]):
        bound = _arr(reg["af_boundary"])
        sampled = _arr(reg["af_boundary_sampled"])
        color = f"C{i}"
        ax.loglog(
            ad,
            sampled,
            color=color,
            lw=2,
            label=f"keq = {reg['keq']:.4g} N/m: sampled Rmax = {reg['r_max_sampled']:.4g}",
        )
        ax.loglog(
            ad,
            bound,
            color=color,
            lw=1,
            ls="--",
            label=f"keq = {reg['keq']:.4g} N/m: continuous Rmax = {reg['r_max']:.4g} (Eq. 6)",
        )
        ax.fill_between(ad, af[0], np.minimum(sampled, af[-1]), color=color, alpha=0.12)
    point = data.get("point")
    if point:
        ok = point["stable"]
        ax.loglog(
            [point["ad"]],
            [point["af"]],
            "o" if ok else "X",
            color="C2" if ok else "C3",
            ms=10,
            label=f"kc = {point['kc']:.4g} N/m: R = {point['r']:.4g} "
            f"({'stable' if ok else 'unstable'})",
        )
    ax.set_xlim(ad[0], ad[-1])
    ax.set_ylim(af[0], af[-1])
    ax.set_xlabel("Ad (motion reduction)")
    ax.set_ylabel("Af (force amplification)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", loc="upper left")
    ax.set_title(
        f"DFF stability: stable below Af = Rmax·Ad; sampled at Te, Rmax = γs/keq with "
        f"γs = {data['gamma_sampled']:.4g} N/m\n(dashed: the paper's continuous "
        f"γ = {data['gamma']:.4g} N/m)",
        fontsize="medium",
    )


def _sweep(fig: Figure, data: Mapping[str, Any]) -> None:
    kc = _arr(data["kc"])
    order = np.argsort(kc)
    kc = kc[order]
    status = np.asarray(data["status"], dtype=object)[order]
    gains_ax, tr_ax = fig.subplots(2, 1, sharex=True)
    for i, (name, label) in enumerate(_GAIN_LABELS.items()):
        gains_ax.loglog(kc, _arr(data["gains"][name])[order], f"C{i}", lw=1.8, label=label)
    tr = data["transparency"]
    for i, (name, label) in enumerate(
        [("contact_error", "contact error e_c"), ("free_motion_error", "free-motion error e_n")]
    ):
        tr_ax.loglog(kc, _arr(tr[name])[order], f"C{i + 3}", lw=1.8, label=label)
    bad = status != "optimal"
    if bad.any():  # a rug of ticks along the bottom of each panel
        for ax in (gains_ax, tr_ax):
            ax.scatter(
                kc[bad],
                np.full(int(bad.sum()), 0.02),
                transform=ax.get_xaxis_transform(),
                marker="|",
                color="C3",
                s=80,
                label="infeasible or error" if ax is tr_ax else None,
            )
    gains_ax.set_ylabel("gain")
    tr_ax.set_ylabel("error (dimensionless)")
    tr_ax.set_xlabel("kc (N/m)")
    for ax in (gains_ax, tr_ax):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    n_ok = int((~bad).sum())
    fig.suptitle(f"Sweep of {kc.size} stiffnesses ({n_ok} optimal)", fontsize="medium")


def _pareto(fig: Figure, data: Mapping[str, Any]) -> None:
    ax = fig.subplots()
    pts = data.get("points") or []
    x = _arr([p.get("free_motion_error") for p in pts])
    y = _arr([p.get("contact_error") for p in pts])
    cert = np.array([bool(p.get("certified")) for p in pts], dtype=bool)
    ax.plot(x, y, "-", color="0.6", lw=1, zorder=1)
    ax.scatter(x[cert], y[cert], color="C0", zorder=2, label="certified")
    if (~cert).any():
        ax.scatter(x[~cert], y[~cert], color="C3", marker="x", zorder=2, label="not certified")
    step = max(1, len(pts) // 5)  # label about five points with their weights or Kfp
    for i in range(0, len(pts), step):
        p = pts[i]
        if p.get("weight_contact") is not None and p.get("weight_free_motion") is not None:
            label = f"weights {p['weight_contact']:.2g} : {p['weight_free_motion']:.2g}"
        else:
            label = f"Kfp = {_fmt((p.get('gains') or {}).get('kfp'))} N/m"
        ax.annotate(
            label, (x[i], y[i]), xytext=(5, 5), textcoords="offset points", fontsize="x-small"
        )
    if np.all(x[np.isfinite(x)] > 0) and np.all(y[np.isfinite(y)] > 0) and np.isfinite(x).any():
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel("free-motion error e_n = Af/(Ad·Gn·Bv)")
    ax.set_ylabel("contact error e_c = Af·keq/(Ad·Kfp)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    scaling = data.get("scaling") or {}
    ax.set_title(
        f"Contact / free-motion front, kc = {_fmt(data.get('kc'))} N/m, "
        f"Af = {_fmt(scaling.get('af'))}, Ad = {_fmt(scaling.get('ad'))}",
        fontsize="medium",
    )


#: Marker and colour of each event of an approach-retract.
_EVENTS = {
    "pull_in": ("v", "C2", "pull-in"),
    "contact": ("o", "C1", "contact"),
    "pull_off": ("^", "C3", "pull-off"),
}


def _approach(fig: Figure, data: Mapping[str, Any]) -> None:
    """The force felt Fm and Af·Fe against time, events marked (the paper's Figs. 8-10, 15)."""
    t = _arr(data["t"])
    ax: Axes = fig.subplots(1, 1)
    ax.plot(t, _arr(data["af_fe"]), color="0.55", lw=1.2, label="Af·Fe (tip force, scaled)")
    ax.plot(t, _arr(data["fm"]), color="C0", lw=1.6, label="Fm (force felt)")
    sat = data.get("saturation")
    peak = float(np.nanmax(np.abs(_arr(data["af_fe"])), initial=0.0))
    if sat is not None and peak >= 0.5 * sat:  # the saturation lines only where they bite
        for y in (sat, -sat):
            ax.axhline(y, color="C3", ls=":", lw=1.0)
        ax.annotate(
            f"saturation ±{sat:g} N",
            xy=(0.0, sat),
            xycoords=("axes fraction", "data"),
            xytext=(4, 3),
            textcoords="offset points",
            color="C3",
            fontsize="small",
        )
    fm = _arr(data["fm"])
    seen: set[str] = set()
    for e in data.get("events") or []:
        marker, color, label = _EVENTS.get(e["kind"], ("x", "k", e["kind"]))
        k = int(np.clip(np.searchsorted(t, e["t"]), 0, max(t.size - 1, 0)))
        y = e.get("force_felt")
        ax.axvline(e["t"], color=color, lw=0.8, alpha=0.5)
        ax.plot(
            [e["t"]],
            [fm[k] if y is None else y],
            marker=marker,
            color=color,
            ms=8,
            ls="none",
            label=None if label in seen else label,
        )
        seen.add(label)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force (N)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    verdict = data.get("verdict") or {}
    osc = verdict.get("oscillation")
    state = "bounded" if verdict.get("bounded") else "NOT bounded"
    if osc:
        state += (
            f"; oscillation {osc['frequency']:.3g} Hz, σ = {osc['growth_rate']:.3g} 1/s, "
            f"{osc['amplitude']:.3g} N"
        )
    fig.suptitle(f"Approach-retract: {state}\n{_subtitle(data)}", fontsize="medium")


def _identify(fig: Figure, data: Mapping[str, Any]) -> None:
    """A record against its model (time: master, stage; PSD: cantilever), and the residuals."""
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    x = _arr(data["x"]["values"])
    meas = _arr(data["measured"]["values"])
    pred = _arr(data["predicted"]["values"])
    res = _arr(data["residual"]["values"])
    xl = f"{data['x']['name']} ({data['x']['unit']})"
    yl = f"{data['measured']['name']} ({data['measured']['unit']})"
    if data.get("log"):
        top.loglog(x, meas, lw=0.6, color="0.5", label="measured")
        top.loglog(x, pred, lw=1.2, color="C3", label="SHO + white fit")
        bottom.semilogx(x, meas / pred - 1.0, lw=0.6, color="C0")
        bottom.set_ylabel("Ŝ/S − 1")
    else:
        top.plot(x, meas, lw=0.6, color="0.5", label="measured")
        top.plot(x, pred, lw=1.0, color="C3", label="model")
        bottom.plot(x, res, lw=0.6, color="C0")
        bottom.set_ylabel(f"residual ({data['residual']['unit']})")
    top.set_ylabel(yl)
    bottom.set_xlabel(xl)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    top.legend(fontsize="small")
    est = (data.get("result") or {}).get("estimates") or {}
    parts = [
        f"{k} = {v['value']:.4g} [{v['low']:.4g}, {v['high']:.4g}]"
        for k, v in est.items()
        if isinstance(v, Mapping) and k not in ("background",)
    ]
    fit = (data.get("result") or {}).get("fit") or {}
    fig.suptitle(
        f"Identified {data.get('record', '')}: NRMSE {fit.get('nrmse', float('nan')):.3g}\n"
        + ", ".join(parts),
        fontsize="medium",
    )


_DRAW: dict[str, tuple[Callable[[Figure, Mapping[str, Any]], None], tuple[float, float]]] = {
    "bode": (_bode, (11.0, 7.0)),
    "llewellyn": (_llewellyn, (9.0, 7.5)),
    "region": (_region, (8.0, 6.5)),
    "sweep": (_sweep, (8.5, 7.0)),
    "pareto": (_pareto, (8.0, 6.0)),
    "approach": (_approach, (10.0, 5.5)),
    "identify": (_identify, (9.0, 6.5)),
}


def figure(kind: str, data: Mapping[str, Any]) -> Figure:
    """Draw ``data`` (``solver.plot_data(kind, ...)``) on a new ``matplotlib.figure.Figure``.

    Parameters
    ----------
    kind : str
        "bode", "llewellyn", "region", "sweep", "pareto" or "approach".
    data : dict
        The plot's data, as returned by ``solver.plot_data``.

    Returns
    -------
    matplotlib.figure.Figure
        A figure with no pyplot state; draw it with any canvas.
    """
    entry = _DRAW.get(kind)
    if entry is None:
        raise ValueError(f"kind: must be one of {', '.join(_DRAW)}, got {kind!r}")
    draw, size = entry
    fig = Figure(figsize=size, dpi=PNG_DPI, layout="constrained")
    draw(fig, data)
    return fig


def render(kind: str, data: Mapping[str, Any], fmt: str) -> bytes:
    """Render a plot as PNG or SVG bytes.

    Parameters
    ----------
    kind : str
        "bode", "llewellyn", "region", "sweep" or "pareto".
    data : dict
        The plot's data, as returned by ``solver.plot_data``.
    fmt : str
        "png" or "svg".

    Returns
    -------
    bytes
        The image (media type ``MEDIA_TYPES[fmt]``).
    """
    if fmt not in MEDIA_TYPES:
        raise ValueError(f"format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    fig = figure(kind, data)
    buf = io.BytesIO()
    if fmt == "png":
        FigureCanvasAgg(fig)
        fig.savefig(buf, format="png", metadata={"Software": None})
    else:
        FigureCanvasSVG(fig)
        fig.savefig(buf, format="svg", metadata={"Date": None})
    return buf.getvalue()
