"""The command line's options, generated from the engine's request definitions.

Every option of ``tune``, ``analyze``, ``sweep``, ``pareto`` and ``plot`` is a field of a
``solver.requests.RequestDef``: its flag (``--af`` for ``scaling.af``, from the field's spec
or its name), type, unit and help come from there. This module only spells flags where two
fields would share one (each command's own ``points``), parses the command line's own
syntaxes (``LOW:HIGH``, ``K,K,...``, ``START:STOP:COUNT``, ``@FILE``), and maps an engine
``ValidationError``'s field back to the option that set it.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...models._validate import Spec, specs
from ...solver.options import KcRange
from ...solver.requests import RequestDef

__all__ = [
    "CliOption",
    "UsageError",
    "add_options",
    "collect",
    "flag_for",
    "kc_values",
    "options_for",
]


class UsageError(Exception):
    """A bad argument found after parsing; the message starts with the option's name."""


@dataclass(frozen=True)
class CliOption:
    """One request field exposed as a command-line option.

    Attributes
    ----------
    flag : str
        "--af".
    path : str
        The field's dotted path in the request ("scaling.af").
    spec : Spec
        Its definition.
    group : str
        The section of ``--help`` it is listed in.
    """

    flag: str
    path: str
    spec: Spec
    group: str

    @property
    def dest(self) -> str:
        """The argparse destination, from the flag ("--contact-force" -> "contact_force")."""
        return self.flag.lstrip("-").replace("-", "_")


#: Help sections of the request's groups.
_TITLES = {
    "": "problem",
    "plant": "plant (defaults: the paper's devices)",
    "contact": "contact (default none: keq = kc, the worst case)",
    "scaling": "scaling",
    "band": "stability band",
    "weights": "objective weights",
    "requirements": "requirements (hard limits)",
    "gains": "gains (all three together)",
    "experiment": "experiment",
    "experiment.operator": "operator (motion, or force)",
    "experiment.hand": "hand holding the handle",
    "experiment.interaction": "tip-sample interaction",
}


def _flag(name: str, spec: Spec) -> str:
    return spec.flag or "--" + name.replace("_", "-")


def options_for(
    request: RequestDef,
    *,
    flags: Mapping[str, str] | None = None,
    skip: Iterable[str] = (),
) -> list[CliOption]:
    """The options of ``request``: one per scalar field, groups flattened with their section.

    Parameters
    ----------
    request : RequestDef
        The engine's request.
    flags : mapping, optional
        Flags for these paths, where the derived one would clash ("points" -> "--plot-points").
    skip : iterable of str
        Paths the command handles itself (e.g. "kc" of a sweep, parsed from its own syntax).
    """
    renamed = dict(flags or {})
    skipped = set(skip)
    out: list[CliOption] = []

    def walk(group: type, prefix: str) -> None:
        # Groups nest (experiment.operator.speed): every scalar leaf is an option.
        for sub, sub_spec in specs(group).items():
            path = f"{prefix}.{sub}"
            if path in skipped:
                continue
            if sub_spec.kind == "group" and sub_spec.group is not None:
                walk(sub_spec.group, path)
                continue
            flag = renamed.get(path, _flag(sub, sub_spec))
            out.append(CliOption(flag, path, sub_spec, _TITLES.get(prefix, prefix)))

    for name, spec in request.fields.items():
        if name in skipped:
            continue
        if spec.kind == "group" and spec.group is not None:
            walk(spec.group, name)
        else:
            out.append(CliOption(renamed.get(name, _flag(name, spec)), name, spec, _TITLES[""]))
    return out


# -- argument types --------------------------------------------------------------------------------
def number(text: str) -> float:
    """A finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def integer(text: str) -> int:
    """An integer."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def count(text: str) -> int:
    """An integer >= 1."""
    n = integer(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return n


def stiffness(text: str) -> float:
    """A number > 0 (N/m)."""
    v = number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def pair(text: str) -> list[float]:
    """``LOW:HIGH``."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected LOW:HIGH, got {text!r}")
    return [number(p) for p in parts]


def number_list(text: str) -> list[float]:
    """``K,K,...``."""
    try:
        return [number(t) for t in text.split(",") if t.strip()]
    except argparse.ArgumentTypeError as e:
        raise argparse.ArgumentTypeError(f"{e} (in the list {text!r})") from None


def boolean(text: str) -> bool:
    """``true``/``false`` (also yes/no, on/off, 1/0)."""
    t = text.strip().lower()
    if t in ("true", "yes", "on", "1"):
        return True
    if t in ("false", "no", "off", "0"):
        return False
    raise argparse.ArgumentTypeError(f"must be true or false, got {text!r}")


def _type(spec: Spec) -> tuple[Any, str]:
    """argparse ``type`` and ``metavar`` of a spec."""
    if spec.kind == "bool":
        return boolean, "true|false"
    if spec.kind == "str":
        return str, "TEXT"
    if spec.kind == "int":
        return integer, "N"
    if spec.kind == "list" and spec.max_items == 2 and spec.min_items == 2:
        return pair, "LO:HI"
    if spec.kind == "list":
        return number_list, "X,X,..."
    return number, "X"


def _help(spec: Spec, default: Any) -> str:
    text = spec.describe().rstrip(".")
    if isinstance(default, bool):
        text += f"; default {str(default).lower()}"
    elif default is not None:
        text += f"; default {default:g}" if isinstance(default, float) else f"; default {default}"
    return text.replace("%", "%%")


def add_options(
    parser: argparse.ArgumentParser,
    options: Sequence[CliOption],
    *,
    required: Iterable[str] = (),
    hertz: bool = False,
) -> None:
    """Add ``options`` to ``parser``, grouped by section, with unit and default in the help.

    ``required`` paths are required options; ``hertz`` adds ``--hertz`` (the contact with the
    paper's silicon tip on glass, when no contact field is given).
    """
    needed = set(required)
    groups: dict[str, argparse._ArgumentGroup] = {}
    for opt in options:
        spec = opt.spec
        group = groups.get(opt.group)
        if group is None:
            group = groups[opt.group] = parser.add_argument_group(opt.group)
            if opt.group == _TITLES["contact"] and hertz:
                group.add_argument(
                    "--hertz",
                    action="store_true",
                    help="put the Hertz tip-sample contact in series (the paper's silicon tip "
                    "on glass, unless the fields below say otherwise)",
                )
        default = spec.default
        if spec.kind == "str" and spec.choices:
            group.add_argument(
                opt.flag,
                dest=opt.dest,
                choices=spec.choices,
                required=opt.path in needed,
                help=_help(spec, default),
            )
            continue
        kind, metavar = _type(spec)
        if opt.path == "kc":
            kind = stiffness
        group.add_argument(
            opt.flag,
            dest=opt.dest,
            type=kind,
            metavar=metavar,
            required=opt.path in needed,
            help=_help(spec, default),
        )


def collect(args: argparse.Namespace, options: Sequence[CliOption]) -> dict[str, Any]:
    """The engine's keyword arguments the user set, nested as in the contract.

    Unset options are left out (the engine's defaults apply); the gains are all or none.
    """
    out: dict[str, Any] = {}
    for opt in options:
        v = getattr(args, opt.dest, None)
        if v is None:
            continue
        *sections, leaf = opt.path.split(".")
        node = out
        for section in sections:  # nested groups: experiment.operator.speed
            node = node.setdefault(section, {})
        node[leaf] = v
    if getattr(args, "hertz", False):
        out.setdefault("contact", {})
    gains = out.get("gains")
    if gains is not None and len(gains) < 3:
        missing = next(
            o.flag
            for o in options
            if o.path.startswith("gains.") and o.path.split(".")[1] not in gains
        )
        raise UsageError(f"{missing}: required with --kfp, --bfp and --gn together")
    return out


def flag_for(
    path: str, options: Sequence[CliOption], extra: Mapping[str, str] | None = None
) -> str | None:
    """The option that set field ``path`` ("scaling.af" -> "--af"), if any.

    List indices are dropped ("keqs[0]" is "--keq"); a group's own error ("gains") names its
    first option; ``extra`` maps the command's own fields ("results" -> "--from").
    """
    base = path.split("[", 1)[0]
    table = {o.path: o.flag for o in options} | dict(extra or {})
    if base in table:
        return table[base]
    firsts = [o.flag for o in options if o.path.startswith(base + ".")]
    return firsts[0] if firsts else None


# -- the stiffnesses of a sweep --------------------------------------------------------------------
def kc_values(spec: str, log: bool = False) -> list[float]:
    """The stiffnesses of ``--kc`` (N/m): ``START:STOP:COUNT`` (linear, or logarithmic with
    ``log``: the engine's ``KcRange``), a comma list, or ``@FILE`` (one kc per line; blank
    lines and ``#`` comments skipped).

    Raises
    ------
    UsageError
        With a message naming ``--kc`` and the reason.
    """
    try:
        if spec.startswith("@"):
            path = Path(spec[1:])
            try:
                text = path.read_text()
            except OSError as e:
                raise UsageError(f"--kc: cannot read {str(path)!r}: {e.strerror}") from None
            items = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
            values = [stiffness(t) for t in items if t]
        elif ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise UsageError(f"--kc: expected START:STOP:COUNT, got {spec!r}")
            a, b = stiffness(parts[0]), stiffness(parts[1])
            n = integer(parts[2])
            if n < 1:
                raise UsageError(f"--kc: COUNT must be >= 1, got {parts[2]}")
            lo, hi = min(a, b), max(a, b)
            values = KcRange(min=lo, max=hi, num=n, spacing="log" if log else "linear").values()
            if a > b:
                values.reverse()
        else:
            values = [stiffness(t) for t in spec.split(",") if t.strip()]
    except argparse.ArgumentTypeError as e:
        raise UsageError(f"--kc: {e}") from None
    if not values:
        raise UsageError(f"--kc: no stiffness in {spec!r}")
    return values
