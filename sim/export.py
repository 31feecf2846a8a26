"""The controllers a lab embeds: JSON coefficients and a C header, from the simulated object.

``to_json`` gives the difference equations at Te (as text, in the order they run), their
coefficients, the state with units and initial values, and the same controller as a state
space; ``from_json`` rebuilds the object. ``to_c_header`` writes a self-contained C99 header
(``static inline`` functions, no allocation, no library) running the very arithmetic of
``step``, in the same order and with the coefficients printed to round-trip exactly, so a
real-time loop runs what was simulated (a test compiles it and compares both on a recorded
input to 1e-12).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from ..models._validate import ValidationError
from .controllers import DFFController, FPController

__all__ = ["FORMAT", "from_json", "to_c_header", "to_json"]

#: Identifier of the JSON layout.
FORMAT = "bilatune.controller/1"

_INPUTS = [
    {"name": "vm", "unit": "m/s", "help": "velocity of the master handle, read at sample k"},
    {"name": "fe", "unit": "N", "help": "force on the tip (kc times the deflection), at k"},
]
_OUTPUTS = [
    {"name": "fm", "unit": "N", "help": "force to send to the master at k (before saturation)"},
    {"name": "xs", "unit": "m", "help": "position reference of the nanotranslator at k"},
]
_EQUATIONS = {
    "dff": [
        "xs = xs_prev + (te/2)*(vm + vm_prev)/ad  (with motion_delay m: vm(k-m))",
        "fm = af*fe  (with delay d: fm = af*fe(k-d))",
        "xs_prev = xs; vm_prev = vm",
    ],
    "fp": [
        "(outputs) fm = fm_k; xs = xs_k",
        "(with delay d: fm_in = fm(k-d), vs_in = vs_k(k-d), from the delay lines; else fm, vs_k)",
        "dv = ad*vs_in - vm",
        "dx = dx_prev + (te/2)*(dv + dv_prev)",
        "fm_k = bfp*dv + kfp*dx                (Eq. 32-33: Fm(k+1))",
        "vs_next = gn*(fe - fm_in/af)          (Eq. 34: Vs(k+1))",
        "xs_k = xs + (te/2)*(vs_next + vs_k)   (Tustin: Xs(k+1))",
        "vs_k = vs_next; dx_prev = dx; dv_prev = dv",
    ],
}


def _num(x: float) -> str:
    """A double literal that reads back to exactly ``x`` (C99 and JSON alike)."""
    if not math.isfinite(x):
        raise ValueError(f"cannot export a non-finite coefficient {x!r}")
    r = repr(float(x))
    return r if ("." in r or "e" in r or "n" in r) else r + ".0"


def to_json(
    controller: DFFController | FPController, saturation: float | None = None
) -> dict[str, Any]:
    """The controller as JSON-ready coefficients (difference equations at Te).

    Parameters
    ----------
    controller : DFFController or FPController
    saturation : float, optional
        Largest |fm| the device sends (N), recorded for the lab's output stage.

    Returns
    -------
    dict
        ``format``, ``scheme``, ``te`` (s), ``parameters``, ``inputs``, ``outputs``,
        ``state`` (names, units, initial values), ``equations`` (text, in order),
        ``state_space`` {a, b, c, d, states, inputs, outputs}, ``saturation`` (N or None).
    """
    sd = controller.state_space()
    units = controller.STATE_UNITS
    state = [
        {"name": n, "unit": units.get(n, units.get(n.rstrip("0123456789"), "")), "init": 0.0}
        for n in sd.states
    ]
    return {
        "format": FORMAT,
        "scheme": controller.scheme,
        "te": controller.te,
        "parameters": controller.parameters(),
        "inputs": _INPUTS,
        "outputs": _OUTPUTS,
        "state": state,
        "equations": list(_EQUATIONS[controller.scheme]),
        "state_space": {
            "a": sd.a.tolist(),
            "b": sd.b.tolist(),
            "c": sd.c.tolist(),
            "d": sd.d.tolist(),
            "states": list(sd.states),
            "inputs": list(sd.inputs),
            "outputs": list(sd.outputs),
        },
        "saturation": saturation,
    }


def from_json(data: Mapping[str, Any]) -> DFFController | FPController:
    """The controller ``to_json`` described.

    Parameters
    ----------
    data : Mapping
        A ``to_json`` dict.

    Returns
    -------
    DFFController or FPController
    """
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        raise ValidationError("format", f"must be {FORMAT!r}")
    p = data.get("parameters") or {}
    try:
        if data.get("scheme") == "dff":
            return DFFController(
                p["af"],
                p["ad"],
                p["te"],
                int(p.get("delay", 0)),
                int(p.get("motion_delay", 0)),
            )
        if data.get("scheme") == "fp":
            return FPController(
                p["kfp"], p["bfp"], p["gn"], p["af"], p["ad"], p["te"], int(p.get("delay", 0))
            )
    except KeyError as e:
        raise ValidationError(f"parameters.{e.args[0]}", "missing") from None
    raise ValidationError("scheme", f"must be fp or dff, got {data.get('scheme')!r}")


def to_c_header(
    controller: DFFController | FPController,
    saturation: float | None = None,
    prefix: str = "bilatune",
) -> str:
    """A C99 header running the controller: a state struct, ``reset`` and ``step``.

    ``PREFIX_step(&s, vm, fe, &fm, &xs)`` reads vm (m/s) and fe (N) at a sample and writes
    the force to send (N, saturated to ±``PREFIX_FM_MAX`` when ``saturation`` is given)
    and the nanotranslator's position reference (m). Compile without contraction of
    multiply-adds (``-ffp-contract=off``) to match ``step`` to the last bit.

    Parameters
    ----------
    controller : DFFController or FPController
    saturation : float, optional
        Largest |fm| sent (N).
    prefix : str
        C identifier prefix.

    Returns
    -------
    str
        The header's text.
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix):
        raise ValidationError("prefix", f"must be a C identifier, got {prefix!r}")
    if saturation is not None and not (math.isfinite(saturation) and saturation > 0):
        raise ValidationError("saturation", f"must be > 0 N, got {saturation!r}")
    P = prefix.upper()
    guard = f"{P}_CONTROLLER_H"
    params = controller.parameters()
    lines = [
        f"/* {prefix}: {controller.scheme.upper()} coupling at te = {controller.te!r} s, "
        "generated by bilatune (bilatune.sim.export).",
        " * Inputs at each sample: vm, velocity of the master handle (m/s); fe, force on the",
        " * tip, kc times the deflection (N). Outputs: fm, force to send to the master (N);",
        " * xs, position reference of the nanotranslator (m). Positions and forces are",
        " * positive away from the sample; positions count from the reset.",
        " * Parameters: " + ", ".join(f"{k} = {v!r}" for k, v in params.items()) + ".",
        " * Compile with -ffp-contract=off to reproduce bilatune's simulation bit for bit. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        f"#define {P}_TE {_num(controller.te)}",
    ]
    if saturation is not None:
        lines.append(f"#define {P}_FM_MAX {_num(saturation)}")
    lines.append("")
    if isinstance(controller, DFFController):
        d, m = controller.delay, controller.motion_delay
        # The delay lines (force: d samples, motion: m samples), each only when it is there.
        delays = (
            ("line", d, "forces read, oldest first (N)"),
            ("vm_line", m, "velocities read, oldest first (m/s)"),
        )
        lines += [
            "typedef struct {",
            "    double xs;  /* reference sent at the previous sample (m) */",
            "    double vm;  /* handle velocity read at the previous sample (m/s) */",
            *(f"    double {name}[{n}];  /* {what} */" for name, n, what in delays if n),
            f"}} {prefix}_state;",
            "",
            f"static inline void {prefix}_reset({prefix}_state *s) {{",
            "    s->xs = 0.0;",
            "    s->vm = 0.0;",
            *(
                f"    for (int i = 0; i < {n}; ++i) s->{name}[i] = 0.0;"
                for name, n, _ in delays
                if n
            ),
            "}",
            "",
            f"static inline void {prefix}_step({prefix}_state *s, double vm, double fe,",
            "                                  double *fm, double *xs) {",
            f"    const double h = {_num(controller._h)};  /* te/(2 ad) */",
            f"    const double af = {_num(controller.af)};",
        ]
        if m:
            lines += [
                "    double vm_in = s->vm_line[0];  /* vm(k - motion_delay) */",
                f"    for (int i = 0; i < {m - 1}; ++i) s->vm_line[i] = s->vm_line[i + 1];",
                f"    s->vm_line[{m - 1}] = vm;",
                "    vm = vm_in;",
            ]
        lines.append("    double x = s->xs + h * (vm + s->vm);")
        if d:
            lines += [
                "    double f = af * s->line[0];",
                f"    for (int i = 0; i < {d - 1}; ++i) s->line[i] = s->line[i + 1];",
                f"    s->line[{d - 1}] = fe;",
            ]
        else:
            lines.append("    double f = af * fe;")
        lines += ["    s->xs = x;", "    s->vm = vm;"]
    else:
        c = controller
        d = c.delay
        lines += [
            "typedef struct {",
            "    double fm;  /* Fm(k), computed at k-1 (N) */",
            "    double vs;  /* Vs(k), computed at k-1 (m/s) */",
            "    double xs;  /* Xs(k), the stage's reference (m) */",
            "    double dx;  /* DX(k-1) (m) */",
            "    double dv;  /* DV(k-1) (m/s) */",
        ]
        if d:
            lines += [
                f"    double fm_line[{d}];  /* Fm in transit to the slave, oldest first (N) */",
                f"    double vs_line[{d}];  /* Vs in transit to the master, oldest first (m/s) */",
            ]
        lines += [
            f"}} {prefix}_state;",
            "",
            f"static inline void {prefix}_reset({prefix}_state *s) {{",
            "    s->fm = 0.0; s->vs = 0.0; s->xs = 0.0; s->dx = 0.0; s->dv = 0.0;",
        ]
        if d:
            lines.append(
                f"    for (int i = 0; i < {d}; ++i) {{ s->fm_line[i] = 0.0; s->vs_line[i] = 0.0; }}"
            )
        lines += [
            "}",
            "",
            f"static inline void {prefix}_step({prefix}_state *s, double vm, double fe,",
            "                                  double *fm, double *xs) {",
            f"    const double h = {_num(c._h)};  /* te/2 */",
            f"    const double kfp = {_num(c.kfp)}, bfp = {_num(c.bfp)}, gn = {_num(c.gn)};",
            f"    const double af = {_num(c.af)}, ad = {_num(c.ad)};",
            "    double f = s->fm;",
            "    double vs = s->vs;",
            "    double x = s->xs;",
        ]
        if d:
            lines += [
                "    double f_in = s->fm_line[0];  /* Fm(k-d) */",
                "    double vs_in = s->vs_line[0];  /* Vs(k-d) */",
                f"    for (int i = 0; i < {d - 1}; ++i) {{",
                "        s->fm_line[i] = s->fm_line[i + 1];",
                "        s->vs_line[i] = s->vs_line[i + 1];",
                "    }",
                f"    s->fm_line[{d - 1}] = f;",
                f"    s->vs_line[{d - 1}] = vs;",
            ]
        f_in, vs_in = ("f_in", "vs_in") if d else ("f", "vs")
        lines += [
            f"    double dv = ad * {vs_in} - vm;".ljust(46) + "/* Eq. 33 */",
            "    double dx = s->dx + h * (dv + s->dv);     /* Tustin */",
            "    s->fm = bfp * dv + kfp * dx;              /* Eq. 32: Fm(k+1) */",
            f"    double vs1 = gn * (fe - {f_in} / af);".ljust(46) + "/* Eq. 34: Vs(k+1) */",
            "    s->xs = x + h * (vs1 + vs);               /* Tustin: Xs(k+1) */",
            "    s->vs = vs1;",
            "    s->dx = dx;",
            "    s->dv = dv;",
        ]
    if saturation is not None:
        lines.append(f"    if (f > {P}_FM_MAX) f = {P}_FM_MAX;")
        lines.append(f"    if (f < -{P}_FM_MAX) f = -{P}_FM_MAX;")
    lines += ["    *fm = f;", "    *xs = x;", "}", "", f"#endif /* {guard} */", ""]
    return "\n".join(lines)
