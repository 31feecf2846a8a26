"""solver.simulate: a tuning request run in time; its JSON contract; export_controller."""

from __future__ import annotations

import json

import numpy as np
import pytest

import bilatune
from bilatune import models, sim, solver

SERIES = {"t", "fm", "fe", "xm", "xs", "deflection", "af_fe", "fop"}
EVENT_KINDS = {"pull_in", "contact", "pull_off"}


@pytest.fixture(scope="module")
def default() -> dict:
    return solver.simulate(2.4).to_dict()


def test_contract(default: dict) -> None:
    d = default
    assert set(d["series"]) >= SERIES
    n = len(d["series"]["t"])
    assert n == round(sim.Experiment().duration / models.PAPER_PLANT.te) + 1
    assert all(len(v) == n for v in d["series"].values())
    assert all(set(e) == {"kind", "t", "force_tip", "force_felt"} for e in d["events"])
    assert {e["kind"] for e in d["events"]} <= EVENT_KINDS
    assert [e["kind"] for e in d["events"]] == ["pull_in", "contact", "pull_off"]
    v = d["verdict"]
    assert v["bounded"] is True
    assert v["oscillation"] is None or {"amplitude", "frequency", "growth_rate"} <= set(
        v["oscillation"]
    )
    tuned = solver.tune(2.4).to_dict()
    assert d["gains"] == tuned["gains"] and d["scaling"] == tuned["scaling"]
    assert d["gains_source"] == "tune" and d["tune"]["certified"] is True
    assert d["keq"] == 2.4 and d["scheme"] == "fp"
    json.dumps(d, allow_nan=False)  # plain JSON


def test_given_gains_and_determinism() -> None:
    g = {"kfp": 100.0, "bfp": 2.0, "gn": 48.0}
    a = solver.simulate(2.4, scaling={"af": 6e6, "ad": 5e4}, gains=g).to_dict()
    assert a["gains"] == g and a["gains_source"] == "given" and a["tune"] is None
    b = solver.simulate(2.4, scaling={"af": 6e6, "ad": 5e4}, gains=g).to_dict()
    assert a["series"] == b["series"] and a["events"] == b["events"]


def test_dff_and_auto() -> None:
    d = solver.simulate(2.4, scheme="dff", scaling={"af": 6e6, "ad": 5e4}).to_dict()
    assert d["scheme"] == "dff" and d["gains"] is None
    assert d["dff"]["stable"] is False and d["verdict"]["bounded"] is False
    a = solver.simulate(2.4, scheme="auto", scaling={"af": 0.12e6, "ad": 5e4}).to_dict()
    assert a["scheme"] == "dff" and a["verdict"]["bounded"] is True
    b = solver.simulate(2.4, scheme="auto", scaling={"af": 6e6, "ad": 5e4}).to_dict()
    assert b["scheme"] == "fp" and b["verdict"]["bounded"] is True


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"scheme": "dff", "gains": {"kfp": 1, "bfp": 1, "gn": 1}}, "gains"),
        ({"scheme": "auto", "gains": {"kfp": 1, "bfp": 1, "gn": 1}}, "gains"),
        ({"gains": {"kfp": 1, "bfp": 1}}, "gains.gn"),
        ({"requirements": {"free_motion_damping": 0.1}}, "gains"),  # tune: infeasible
        ({"experiment": {"operator": {"speed": -1}}}, "experiment.operator.speed"),
        ({"scaling": {"af": -1}}, "scaling.af"),
    ],
)
def test_errors_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(models.ValidationError) as e:
        solver.simulate(2.4, **kwargs)
    assert e.value.field == field
    with pytest.raises(models.ValidationError) as e:
        solver.simulate(-1.0)
    assert e.value.field == "kc"


def test_export_controller() -> None:
    d = solver.export_controller(2.4, scaling={"af": 6e6})
    assert isinstance(d, dict) and d["format"] == sim.FORMAT and d["scheme"] == "fp"
    tuned = solver.tune(2.4, scaling={"af": 6e6}).to_dict()
    assert {k: d["parameters"][k] for k in ("kfp", "bfp", "gn")} == tuned["gains"]
    assert d["parameters"]["af"] == 6e6 and d["saturation"] == 5.0
    c = solver.export_controller(2.4, scheme="dff", scaling={"af": 0.12e6}, fmt="c")
    assert isinstance(c, str) and "bilatune_step" in c and "BILATUNE_FM_MAX 5.0" in c
    back = sim.from_json(d)
    res = solver.simulate(2.4, scaling={"af": 6e6})
    rerun = sim.approach_retract(back, 2.4)
    assert np.array_equal(rerun.series["fm"], res.series["fm"])  # the very controller
    with pytest.raises(models.ValidationError) as e:
        solver.export_controller(2.4, fmt="pdf")
    assert e.value.field == "fmt"


def test_root_names() -> None:
    assert bilatune.simulate is solver.simulate
    assert bilatune.SimulationResult is sim.SimulationResult
    assert bilatune.SimulateResult is solver.SimulateResult
    assert isinstance(solver.simulate(2.4, experiment={"duration": 1.0}), solver.SimulateResult)
    assert bilatune.sim is sim
