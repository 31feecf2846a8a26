"""The controllers: difference equations = state space; JSON round trip; the C header."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, sim

TE = models.PAPER_PLANT.te
#: The C header must reproduce the Python controller on a recorded input to this.
RTOL_C = 1e-12


def _controllers() -> list[sim.DFFController | sim.FPController]:
    return [
        sim.DFFController(0.12e6, 0.05e6, TE),
        sim.DFFController(6700e6, 50e6, TE, delay=3),
        sim.DFFController(6700e6, 50e6, TE, delay=2, motion_delay=2),
        sim.DFFController(0.12e6, 0.05e6, TE, motion_delay=1),
        sim.FPController(100.0, 2.0, 48.0, 6e6, 0.05e6, TE),
        sim.FPController(110.4955, 2.01099, 32.79, 4166666.7, 5e4, TE),
        sim.FPController(100.0, 2.0, 48.0, 6e6, 0.05e6, TE, delay=1),
        sim.FPController(110.4955, 2.01099, 32.79, 4166666.7, 5e4, TE, delay=3),
    ]


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    """A recorded input: vm and fe of a simulated FP approach-retract, plus noise."""
    c = sim.FPController(100.0, 2.0, 48.0, 6e6, 0.05e6, TE)
    r = sim.approach_retract(c, 2.4, experiment={"duration": 6.0})
    rng = np.random.default_rng(5)
    vm = r.series["vm"] + 1e-3 * rng.standard_normal(r.series["vm"].size)
    fe = r.series["fe"] + 1e-8 * rng.standard_normal(r.series["fe"].size)
    return {"vm": vm, "fe": fe}


def _run(c: sim.DFFController | sim.FPController, vm: np.ndarray, fe: np.ndarray) -> np.ndarray:
    c.reset()
    return np.array([c.step(float(a), float(b)) for a, b in zip(vm, fe, strict=True)])


@pytest.mark.parametrize(
    "ctrl", _controllers(), ids=lambda c: f"{c.scheme}-d{c.delay}-m{getattr(c, 'motion_delay', 0)}"
)
def test_step_is_the_state_space(ctrl: sim.DFFController | sim.FPController, recorded) -> None:
    vm, fe = recorded["vm"], recorded["fe"]
    got = _run(ctrl, vm, fe)
    sd = ctrl.state_space()
    x = np.zeros(sd.a.shape[0])
    expected = []
    for u in np.column_stack([vm, fe]):
        expected.append(sd.c @ x + sd.d @ u)
        x = sd.a @ x + sd.b @ u
    expected_arr = np.array(expected)
    for j in range(2):
        scale = float(np.max(np.abs(expected_arr[:, j])))
        assert_allclose(got[:, j], expected_arr[:, j], rtol=0, atol=1e-12 * scale)
    # reset() gives the same run again (no state leaks between runs).
    assert np.array_equal(_run(ctrl, vm, fe), got)
    assert all(v == 0.0 for v in (ctrl.reset() or ctrl.state).values())


def test_dff_and_fp_laws() -> None:
    d = sim.DFFController(2.0, 4.0, 0.1)
    assert d.step(1.0, 3.0) == (6.0, 0.1 / 2 * 1.0 / 4.0)  # fm = af*fe, Tustin of vm/ad
    f = sim.FPController(10.0, 2.0, 3.0, 5.0, 7.0, 0.1)
    assert f.step(1.0, 4.0) == (0.0, 0.0)  # outputs at k come from inputs up to k - 1
    # Fm(1) = Bfp*dv + Kfp*dx with dv = -vm, dx = te/2*dv; Vs(1) = Gn*(fe - 0/af).
    assert_allclose(f.state["fm"], 2.0 * -1.0 + 10.0 * (0.05 * -1.0), rtol=1e-15)
    assert_allclose(f.state["vs"], 12.0, rtol=1e-15)
    assert_allclose(f.state["xs"], 0.05 * 12.0, rtol=1e-15)


@pytest.mark.parametrize("ctrl", _controllers(), ids=lambda c: f"{c.scheme}")
def test_json_round_trip(ctrl: sim.DFFController | sim.FPController, recorded) -> None:
    d = sim.to_json(ctrl, saturation=5.0)
    text = json.dumps(d, allow_nan=False)
    back = sim.from_json(json.loads(text))
    assert type(back) is type(ctrl) and back.parameters() == ctrl.parameters()
    vm, fe = recorded["vm"][:500], recorded["fe"][:500]
    assert np.array_equal(_run(back, vm, fe), _run(ctrl, vm, fe))
    sd = ctrl.state_space()
    assert_allclose(np.array(d["state_space"]["a"]), sd.a, rtol=0, atol=0)
    assert d["saturation"] == 5.0 and d["te"] == TE and d["equations"]
    assert [s["name"] for s in d["state"]] == list(sd.states)


def test_from_json_rejects_bad_input() -> None:
    with pytest.raises(models.ValidationError) as e:
        sim.from_json({"format": "other"})
    assert e.value.field == "format"
    with pytest.raises(models.ValidationError) as e:
        sim.from_json({"format": sim.FORMAT, "scheme": "fp", "parameters": {"kfp": 1.0}})
    assert e.value.field == "parameters.bfp"


def test_controller_from_a_tune_result() -> None:
    from bilatune import solver

    res = solver.tune(2.4, scaling={"af": 6e6})
    c = sim.controller_from(res)
    g = res.to_dict()["gains"]
    assert isinstance(c, sim.FPController) and (c.kfp, c.bfp, c.gn) == (
        g["kfp"],
        g["bfp"],
        g["gn"],
    )
    d = sim.controller_from(solver.tune(2.4, scheme="dff", scaling={"af": 0.12e6}))
    assert isinstance(d, sim.DFFController) and d.af == 0.12e6
    with pytest.raises(models.ValidationError) as e:
        sim.controller_from({"scheme": "fp", "scaling": {"af": 1.0, "ad": 1.0}, "gains": None})
    assert e.value.field == "gains"


_C_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include "ctrl.h"
int main(int argc, char **argv) {
    FILE *in = fopen(argv[1], "r");
    %(prefix)s_state s;
    %(prefix)s_reset(&s);
    double vm, fe, fm, xs;
    while (fscanf(in, "%%la %%la", &vm, &fe) == 2) {
        %(prefix)s_step(&s, vm, fe, &fm, &xs);
        printf("%%a %%a\n", fm, xs);
    }
    fclose(in);
    return 0;
}
"""


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
@pytest.mark.parametrize("saturation", [None, 0.05])
@pytest.mark.parametrize(
    "ctrl", _controllers(), ids=lambda c: f"{c.scheme}-d{c.delay}-m{getattr(c, 'motion_delay', 0)}"
)
def test_c_header_matches_the_python_object(
    ctrl: sim.DFFController | sim.FPController,
    saturation: float | None,
    recorded,
    tmp_path: Path,
) -> None:
    prefix = "lab"
    (tmp_path / "ctrl.h").write_text(sim.to_c_header(ctrl, saturation=saturation, prefix=prefix))
    (tmp_path / "main.c").write_text(_C_MAIN % {"prefix": prefix})
    vm, fe = recorded["vm"], recorded["fe"]
    (tmp_path / "in.txt").write_text(
        "".join(f"{float(a).hex()} {float(b).hex()}\n" for a, b in zip(vm, fe, strict=True))
    )
    exe = tmp_path / "ctrl"
    subprocess.run(
        ["cc", "-std=c99", "-O2", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c")],
        check=True,
        capture_output=True,
    )
    out = subprocess.run([str(exe), str(tmp_path / "in.txt")], check=True, capture_output=True)
    lines = [line for line in out.stdout.decode().split("\n") if line]
    got = np.array([[float.fromhex(v) for v in line.split()] for line in lines])
    expected = _run(ctrl, vm, fe)
    if saturation is not None:
        expected[:, 0] = np.clip(expected[:, 0], -saturation, saturation)
    assert got.shape == expected.shape
    # Same operations in the same order, coefficients printed to round-trip: bit for bit
    # here (gcc on x86-64 contracts no multiply-add without -march); 1e-12 is the contract.
    for j in range(2):
        scale = float(np.max(np.abs(expected[:, j])))
        assert_allclose(got[:, j], expected[:, j], rtol=0, atol=RTOL_C * scale)


def test_c_header_rejects_bad_prefix() -> None:
    with pytest.raises(models.ValidationError) as e:
        sim.to_c_header(_controllers()[0], prefix="1bad")
    assert e.value.field == "prefix"


@pytest.mark.parametrize("delay", [1, 2])
def test_fp_delay_is_the_transmission_delay(delay: int) -> None:
    # Fm computed at the master reaches the slave's law d samples later, and Vs reaches the
    # master's d samples later: a force pulse in fe shows in Vs at once but in Fm d samples
    # later than without delay.
    c0 = sim.FPController(100.0, 2.0, 48.0, 6e6, 5e4, TE)
    cd = sim.FPController(100.0, 2.0, 48.0, 6e6, 5e4, TE, delay=delay)
    fe = np.zeros(12)
    fe[0] = 1e-6
    y0 = _run(c0, np.zeros(12), fe)
    yd = _run(cd, np.zeros(12), fe)
    first0 = int(np.flatnonzero(y0[:, 0])[0])
    firstd = int(np.flatnonzero(yd[:, 0])[0])
    assert firstd == first0 + delay
    assert int(np.flatnonzero(yd[:, 1])[0]) == int(np.flatnonzero(y0[:, 1])[0])
    d = sim.to_json(cd)
    assert d["parameters"]["delay"] == delay
    assert len(d["state"]) == 5 + 2 * delay
    back = sim.from_json(json.loads(json.dumps(d)))
    assert isinstance(back, sim.FPController) and back.delay == delay
    assert "delay" not in sim.to_json(c0)["parameters"]  # without delay: unchanged


def test_controller_from_a_result_carries_the_plant_delay() -> None:
    r = {"scheme": "fp", "scaling": {"af": 6e6, "ad": 5e4}, "gains": {"kfp": 1, "bfp": 1, "gn": 1}}
    c = sim.controller_from(r, models.Plant(delay=2))
    assert isinstance(c, sim.FPController) and c.delay == 2
    r = {"scheme": "dff", "scaling": {"af": 6e6, "ad": 5e4}}
    c = sim.controller_from(r, models.Plant(delay=2))
    assert isinstance(c, sim.DFFController) and c.delay == 2 and c.motion_delay == 2
    back = sim.from_json(json.loads(json.dumps(sim.to_json(c))))
    assert isinstance(back, sim.DFFController) and back.motion_delay == 2


def test_dff_delay_in_both_directions_is_the_sampled_loop_s() -> None:
    # d samples each way: the loop of models.dff_characteristic_sampled with 2·d, its
    # poles the roots of that polynomial (a rigid cantilever, no hand).
    from bilatune.sim.destabilize import loop_poles

    p = models.PAPER_PLANT
    for d in (1, 2):
        c = sim.DFFController(0.3e6, 5e4, TE, delay=d, motion_delay=d)
        got = loop_poles(c, 2.4, p)
        ref = np.roots(models.dff_characteristic_sampled(0.3e6, 5e4, 2.4, p, 2 * d))
        assert_allclose(np.max(np.abs(got)), np.max(np.abs(ref)), rtol=1e-9)
