"""The experiment's options: the paper's defaults, declared specs, errors naming the field."""

from __future__ import annotations

import dataclasses

import pytest

from bilatune import models, sim
from bilatune.models._validate import specs

#: The paper's protocol (Sections 2.1, 3.5, 4.5).
HANDLE_SPEED = 0.01  # m/s: 1 cm/s at the handle
SATURATION = 5.0  # N, Fig. 10
PRESS = 0.30  # N, Fig. 8


def test_defaults_are_the_paper_approach_retract() -> None:
    e = sim.Experiment()
    assert e.operator.mode == "motion" and e.operator.speed == HANDLE_SPEED
    assert e.operator.press_force == PRESS and e.saturation == SATURATION
    assert e.hand == sim.Hand() and e.interaction == sim.Interaction()
    assert e.interaction.contact() == models.PAPER_CONTACT
    # 1 cm/s at the handle is 0.2 µm/s at the slave with Ad = 0.05e6.
    assert e.operator.speed / 0.05e6 == pytest.approx(0.2e-6, rel=1e-12)


@pytest.mark.parametrize("cls", [sim.Experiment, sim.Operator, sim.Hand, sim.Interaction])
def test_every_field_is_declared(cls: type) -> None:
    declared = specs(cls)
    assert list(declared) == [f.name for f in dataclasses.fields(cls)]
    for name, spec in declared.items():
        assert spec.help, name
        if spec.kind == "float":
            assert spec.unit or "dimensionless" in spec.describe(), name


@pytest.mark.parametrize(
    ("value", "field"),
    [
        ({"duration": -1}, "experiment.duration"),
        ({"gap": -1e-9}, "experiment.gap"),
        ({"saturation": 0}, "experiment.saturation"),
        ({"operator": {"speed": 0}}, "experiment.operator.speed"),
        ({"operator": {"mode": "teleport"}}, "experiment.operator.mode"),
        ({"operator": {"mode": "force", "push_force": 0}}, "experiment.operator.push_force"),
        ({"hand": {"mass": -1}}, "experiment.hand.mass"),
        ({"interaction": {"pull_off": -1}}, "experiment.interaction.pull_off"),
        ({"interaction": {"sample_stiffness": 0}}, "experiment.interaction.sample_stiffness"),
        ({"wind": 3}, "experiment.wind"),
        ({"operator": {"sped": 3}}, "experiment.operator.sped"),
        ("fast", "experiment"),
    ],
)
def test_errors_name_the_field(value: object, field: str) -> None:
    with pytest.raises(models.ValidationError) as e:
        sim.coerce_experiment(value)
    assert e.value.field == field


def test_hand_null_and_too_long() -> None:
    assert sim.coerce_experiment({"hand": {"held": False}}).hand.held is False
    assert sim.coerce_experiment({"hand": None}).hand == sim.Hand()  # null: the default grip
    with pytest.raises(models.ValidationError) as e:
        sim.approach_retract(sim.DFFController(1e5, 5e4, 0.005), 2.4, experiment={"duration": 1e5})
    assert e.value.field == "experiment.duration"


def test_controller_and_plant_must_agree() -> None:
    with pytest.raises(models.ValidationError) as e:
        sim.approach_retract(sim.DFFController(1e5, 5e4, 0.001), 2.4)
    assert e.value.field == "plant.te"
    with pytest.raises(models.ValidationError) as e:
        sim.approach_retract(sim.DFFController(1e5, 5e4, 0.005), -2.4)
    assert e.value.field == "kc"


def test_duration_limit_is_inclusive_and_stated() -> None:
    # A duration of exactly MAX_SAMPLES periods is allowed; one period more is rejected by a
    # message stating the limit in samples and in seconds.
    te = 0.005
    assert sim.Experiment(duration=sim.MAX_SAMPLES * te).samples(te) == sim.MAX_SAMPLES + 1
    with pytest.raises(models.ValidationError) as e:
        sim.Experiment(duration=(sim.MAX_SAMPLES + 1) * te).samples(te)
    assert e.value.field == "duration"
    assert f"at most {sim.MAX_SAMPLES}" in e.value.reason
    assert f"{sim.MAX_SAMPLES * te:g} s" in e.value.reason
