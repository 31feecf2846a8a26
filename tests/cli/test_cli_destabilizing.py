"""``bilatune analyze`` with the paper's gains shows the destabilizing pair (hand, sample, the
grown pole) in its table, each value with its unit, and ``--json`` carries it as the library
gives it."""

from __future__ import annotations

import json
import re
from typing import Any

import bilatune

from .conftest import Run

PAPER = ["--kc", "2.4", "--af", "6e6", "--ad", "5e4", "--kfp", "100", "--bfp", "2", "--gn", "48"]
LIBRARY: dict[str, Any] = {
    "gains": {"kfp": 100.0, "bfp": 2.0, "gn": 48.0},
    "scaling": {"af": 6e6, "ad": 5e4},
}


def _rows(text: str) -> dict[str, tuple[str, str]]:
    """The table's rows ``name: (value, unit)`` under ``stability`` (the section is named on
    its first row only)."""
    rows: dict[str, tuple[str, str]] = {}
    section = ""
    for line in text.splitlines():
        m = re.match(r"^(\S+)?\s+(\S+)\s{2,}(\S+)(?:\s{2}(.*))?$", line)
        if not m:
            continue
        section = m.group(1) or section
        if section == "stability":
            rows[m.group(2)] = (m.group(3), (m.group(4) or "").strip())
    return rows


def test_analyze_prints_the_papers_destabilizing_pair(run: Run) -> None:
    d = bilatune.analyze(2.4, **LIBRARY).to_dict()["stability"]["destabilizing"]
    assert d["found"] is True and d["pole"]["modulus"] > 1
    proc = run("analyze", *PAPER)
    assert proc.returncode == 1, proc.stderr  # not certified
    rows = _rows(proc.stdout)
    assert rows["destabilizing.found"] == ("yes", "")
    units = {"mass": "kg", "damping": "N·s/m", "stiffness": "N/m"}
    for part in ("hand", "environment"):
        for k, unit in units.items():
            value, shown = rows[f"destabilizing.{part}.{k}"]
            assert shown == unit
            assert float(value) == float(f"{d[part][k]:.4g}")
    for k, unit in (("modulus", ""), ("growth_rate", "1/s"), ("frequency", "Hz")):
        value, shown = rows[f"destabilizing.pole.{k}"]
        assert (float(value), shown) == (float(f"{d['pole'][k]:.4g}"), unit)
    assert rows["destabilizing.pole.modulus"][0] == "1.196"
    assert rows["destabilizing.w"] == ("241.4", "rad/s")
    assert rows["destabilizing.in_band"] == ("no", "")
    assert rows["destabilizing.plant.te"] == ("0.005", "s")
    assert "destabilizing.reason" in proc.stdout and "|z| = 1.19625" in proc.stdout

    proc = run("analyze", *PAPER, "--json")
    assert proc.returncode == 1, proc.stderr
    assert json.loads(proc.stdout)["stability"]["destabilizing"] == d


def test_analyze_on_a_box_prints_the_pair_on_the_boxs_plant(run: Run) -> None:
    """Certified at the nominal plant with one sample of delay, not on a ±20 % mv, bv box: the
    pair is built on the failing plant of the box, and the table says which."""
    box = ["--uncertainty-mv", "0.32:0.48", "--uncertainty-bv", "0.08:0.12", "--delay", "1"]
    proc = run("analyze", *PAPER, *box, "--json")
    d = json.loads(proc.stdout)
    lib = bilatune.analyze(
        2.4,
        **LIBRARY,
        plant={"delay": 1},
        uncertainty={"mv": [0.32, 0.48], "bv": [0.08, 0.12]},
    ).to_dict()
    assert d["stability"] == lib["stability"]
    assert d["stability"]["certified"] is True and d["stability"]["robust"]["certified"] is False
    pair = d["stability"]["destabilizing"]
    assert pair["found"] and pair["plant"]["mv"] != 0.4 and pair["plant"]["delay"] == 1
    # not certified for the rig as declared: a script's `analyze ... && deploy` must stop
    assert proc.returncode == 1, proc.stderr
    text = run("analyze", *PAPER, *box)
    assert text.returncode == 1, text.stderr
    rows = _rows(text.stdout)
    assert rows["destabilizing.plant.mv"] == (f"{pair['plant']['mv']:.4g}", "kg")
    assert rows["destabilizing.plant.delay"] == ("1", "")
    assert rows["destabilizing.pole.growth_rate"][1] == "1/s"


def test_analyze_exits_0_when_the_box_is_certified(run: Run) -> None:
    """The same box with the operator's damping of 0.5 N·s/m is proven: exit 0, no pair."""
    box = ["--uncertainty-mv", "0.32:0.48", "--uncertainty-bv", "0.08:0.12", "--delay", "1"]
    proc = run("analyze", *PAPER, *box, "--operator-damping", "0.5", "--json")
    assert proc.returncode == 0, proc.stdout
    s = json.loads(proc.stdout)["stability"]
    assert s["robust"]["certified"] is True and "destabilizing" not in s
