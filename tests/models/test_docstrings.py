"""Docstring fragments (models/_doc.py): every placeholder is filled, with its indentation."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import bilatune
from bilatune.models._doc import FRAGMENTS, documented, fill, option_params
from bilatune.models._validate import specs
from bilatune.models.scaling import OperatorNeeds


def _modules() -> list[str]:
    names = []
    for sub in ("models", "sim", "solver"):
        pkg = importlib.import_module(f"bilatune.{sub}")
        names.append(pkg.__name__)
        names += [m.name for m in pkgutil.walk_packages(pkg.__path__, f"{pkg.__name__}.")]
    return names


@pytest.mark.parametrize("name", _modules())
def test_no_placeholder_is_left_in_a_rendered_docstring(name: str) -> None:
    module = importlib.import_module(name)
    for attr, obj in vars(module).items():
        if obj in (fill, documented) or getattr(obj, "__module__", None) != name:
            continue
        members = [obj, *(m for _, m in inspect.getmembers(obj))] if inspect.isclass(obj) else [obj]
        for m in members:
            doc = getattr(m, "__doc__", None) or ""
            assert "%(" not in doc, f"{name}.{attr}: unfilled {doc[doc.index('%(') :][:30]!r}"


def test_a_fragment_takes_the_indentation_of_its_placeholder() -> None:
    @fill()
    def f() -> None:
        """Doc.

        Parameters
        ----------
        %(scaling)s
        """

    assert f.__doc__ is not None
    assert "        af, ad : float\n            Force and motion scaling factors" in f.__doc__
    assert FRAGMENTS["scaling"].startswith("af, ad : float")


def test_an_unknown_fragment_fails_at_definition() -> None:
    with pytest.raises(KeyError):

        @fill()
        def f() -> None:
            """%(no_such_block)s"""


def test_option_blocks_come_from_the_specs_with_units() -> None:
    text = option_params(OperatorNeeds)
    assert "felt_force : float\n    Force the operator should feel (N)." in text
    assert "slave_range : float\n    Motion range of the nanotranslator (m)." in text
    assert "felt_force : float" in (bilatune.models.scale_factors.__doc__ or "")


def test_option_docstrings_say_none_true_false_where_the_schemas_say_null_true_false() -> None:
    from bilatune.sim.experiment import Experiment
    from bilatune.models.uncertainty import Uncertainty
    from bilatune.solver.options import Requirements, Scaling

    doc = Experiment.__doc__ or ""
    assert "(5 N in Fig. 10); None: none (N)." in doc
    assert "held False: none" in doc
    for cls in (Experiment, Requirements, Scaling, Uncertainty):
        params = re.split(r"Parameters\n\s*----------\n", cls.__doc__ or "", maxsplit=1)[1]
        assert not re.search(r"\b(null|true|false)\b", params), cls.__name__
    # The schemas keep JSON's words.
    assert "null: none" in specs(Experiment)["saturation"].describe()


def test_a_parameters_placeholder_is_the_section_with_its_blocks() -> None:
    @fill()
    def f() -> None:
        """Doc.

        %(Parameters: scaling, keq)s
        """

    lines = (f.__doc__ or "").splitlines()
    assert lines[2:6] == [
        "        Parameters",
        "        ----------",
        "        af, ad : float",
        "            Force and motion scaling factors (dimensionless).",
    ]
    assert lines[6:8] == ["        keq : float", "            Environment stiffness (N/m)."]


def test_an_option_class_is_frozen_documented_and_validated() -> None:
    import dataclasses

    from bilatune.models._doc import option
    from bilatune.models._validate import ValidationError, quantity

    @option
    class Probe:
        """A probe."""

        length: float = quantity(1.0, unit="m", help="Length of the probe", gt=0)

    assert Probe.__doc__ is not None
    assert "length : float\n        Length of the probe (m)." in Probe.__doc__
    assert "Raises\n    ------\n    ValidationError" in Probe.__doc__
    with pytest.raises(ValidationError, match="length: must be > 0"):
        Probe(length=-1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        Probe().length = 2.0  # type: ignore[misc]
