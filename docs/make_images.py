"""Regenerate docs/img/*.png, one picture per plot kind, with the README's own commands.

usage (from the project root):  .venv/bin/python docs/make_images.py

Each picture is drawn by ``bilatune plot`` exactly as the README shows it, so the README's
examples are run whenever the pictures are refreshed.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"

#: (picture, the bilatune command line that draws it); "{sweep}" is a sweep file made first.
COMMANDS = [
    ("bode.png", "plot bode --kc 2.4 --af 6e6 --out {out}"),
    ("llewellyn.png", "plot llewellyn --kc 2.4 --af 6e6 --out {out}"),
    ("region.png", "plot region --kc 2.4 --af 6e6 --out {out}"),
    ("sweep.png", "plot sweep --from {sweep} --out {out}"),
    ("pareto.png", "plot pareto --kc 2.4 --af 6e6 --out {out}"),
    (
        "approach.png",
        "plot approach --kc 2.4 --scheme dff --af 6e6 --ad 5e4 --pull-off 1.08e-6 "
        "--duration 10 --out {out}",
    ),
]
SWEEP = "sweep --kc 0.01:50:200 --log --af 6e6 --out {sweep}"


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from bilatune.app.cli import main as bilatune

    IMG.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        sweep = str(Path(tmp) / "sweep.csv")
        if bilatune(SWEEP.format(sweep=sweep).split()) != 0:
            return 1
        for name, command in COMMANDS:
            out = IMG / name
            argv = command.format(out=out, sweep=sweep).split()
            print("bilatune", command.format(out=out.relative_to(ROOT), sweep="sweep.csv"))
            if bilatune(argv) != 0:
                return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
