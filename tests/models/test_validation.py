"""Input validation: every public entry point rejects bad numbers with a ValueError naming a field.

The convention of models._validate is a message that starts with "<field>:".
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models

BAD_POSITIVE = [
    pytest.param(-1.0, id="negative"),
    pytest.param(0.0, id="zero"),
    pytest.param(math.nan, id="nan"),
    pytest.param(math.inf, id="inf"),
    pytest.param(-math.inf, id="-inf"),
    pytest.param("abc", id="not-a-number"),
    pytest.param(None, id="none"),
]
BAD_W = [
    pytest.param([1.0, 0.0], id="zero"),
    pytest.param([1.0, -2.0], id="negative"),
    pytest.param([1.0, math.nan], id="nan"),
    pytest.param([1.0, math.inf], id="inf"),
    pytest.param([], id="empty"),
    pytest.param(-3.0, id="scalar-negative"),
]
W = np.geomspace(0.1, 100.0, 5)

AF, AD, KFP, BFP, GN, KEQ = 6e6, 0.05e6, 100.0, 2.0, 48.0, 2.4

#: name -> (callable, valid keyword arguments). Every float argument is a field to check.
FUNCTIONS: dict[str, tuple[Callable[..., Any], dict[str, Any]]] = {
    "dff_r_max": (models.dff_r_max, {"keq": KEQ}),
    "dff_characteristic": (models.dff_characteristic, {"af": AF, "ad": AD, "keq": KEQ}),
    "dff_poles": (models.dff_poles, {"af": AF, "ad": AD, "keq": KEQ}),
    "hertz_stiffness": (models.hertz_stiffness, {"force": 10e-9}),
    "equivalent_stiffness": (models.equivalent_stiffness, {"kc": KEQ, "ks": 100.0}),
    "scale_factors": (
        models.scale_factors,
        {
            "kc": KEQ,
            "felt_force": 5.0,
            "deflection": 0.5e-6,
            "master_range": 0.25,
            "slave_range": 5e-6,
        },
    ),
    "scaling_indicators": (models.scaling_indicators, {"af": AF, "ad": AD}),
    "gn_limit": (models.gn_limit, {"af": AF, "ad": AD, "kfp": KFP, "bfp": BFP}),
    "fp_bounds": (models.fp_bounds, {"kfp": KFP}),
    "admittance": (
        models.admittance,
        {"af": AF, "ad": AD, "kfp": KFP, "bfp": BFP, "gn": GN, "w": W},
    ),
    "llewellyn": (models.llewellyn, {"af": AF, "ad": AD, "kfp": KFP, "bfp": BFP, "gn": GN, "w": W}),
    "llewellyn_normalized": (
        models.llewellyn_normalized,
        {"kfp": KFP, "bfp": BFP, "g": 0.4, "w": W},
    ),
    "first_failure": (
        models.first_failure,
        {"af": AF, "ad": AD, "kfp": KFP, "bfp": BFP, "gn": GN, "w_min": 0.01, "w_max": 100.0},
    ),
    "first_failure_normalized": (
        models.first_failure_normalized,
        {"kfp": KFP, "bfp": BFP, "g": 0.4, "w_min": 0.01, "w_max": 100.0},
    ),
    "z_env": (models.z_env, {"keq": KEQ, "w": W}),
    "z_ideal": (models.z_ideal, {"af": AF, "ad": AD, "keq": KEQ, "w": W}),
    "zop_dff": (models.zop_dff, {"af": AF, "ad": AD, "keq": KEQ, "w": W}),
    "zop_dff_free": (
        models.zop_dff,
        {"af": AF, "ad": AD, "keq": KEQ, "w": W, "contact": False},
    ),
    "zop_fp": (
        models.zop_fp,
        {"af": AF, "ad": AD, "kfp": KFP, "bfp": BFP, "gn": GN, "keq": KEQ, "w": W},
    ),
    "zop_fp_free": (
        models.zop_fp,
        {
            "af": AF,
            "ad": AD,
            "kfp": KFP,
            "bfp": BFP,
            "gn": GN,
            "keq": KEQ,
            "w": W,
            "contact": False,
        },
    ),
    "approx_dff": (models.approx_dff, {"af": AF, "ad": AD, "keq": KEQ, "w": W}),
    "approx_fp": (
        models.approx_fp,
        {"af": AF, "ad": AD, "kfp": KFP, "gn": GN, "keq": KEQ, "w": W},
    ),
}
#: Optional fields for which None means "not given" (keq = kc; w_max = Nyquist).
OPTIONAL_FIELDS = {
    ("equivalent_stiffness", "ks"),
    ("first_failure", "w_max"),
    ("first_failure_normalized", "w_max"),
}

#: Functions that accept a ``plant=`` argument.
TAKES_PLANT = [
    "dff_r_max",
    "dff_characteristic",
    "dff_poles",
    "gn_limit",
    "fp_bounds",
    "admittance",
    "llewellyn",
    "llewellyn_normalized",
    "first_failure",
    "first_failure_normalized",
    "zop_dff",
    "zop_fp",
    "approx_dff",
    "approx_fp",
]

POSITIVE_FIELDS = [
    pytest.param(fn, field, id=f"{fn}-{field}")
    for fn, (_, kwargs) in FUNCTIONS.items()
    for field, value in kwargs.items()
    if isinstance(value, float)
]
PI_FIELDS = {"kfp": KFP, "bfp": BFP, "te": 0.005}
W_FUNCTIONS = [fn for fn, (_, kwargs) in FUNCTIONS.items() if "w" in kwargs]

PLANT_FIELDS = ["mv", "bv", "tau1", "tau2", "te"]
CONTACT_POSITIVE_FIELDS = ["tip_radius", "tip_young", "sample_young"]
CONTACT_POISSON_FIELDS = ["tip_poisson", "sample_poisson"]
BAD_POISSON = [
    pytest.param(-0.1, id="negative"),
    pytest.param(0.5, id="incompressible"),
    pytest.param(0.7, id="above-half"),
    pytest.param(1.0, id="one"),
    pytest.param(math.nan, id="nan"),
    pytest.param(math.inf, id="inf"),
]


def _names(field: str) -> str:
    return rf"^{re.escape(field)}:"


# -- valid arguments are accepted ---------------------------------------------------------------
@pytest.mark.parametrize("fn", list(FUNCTIONS))
def test_valid_arguments_are_accepted(fn: str) -> None:
    func, kwargs = FUNCTIONS[fn]
    func(**kwargs)


# -- positive scalars ---------------------------------------------------------------------------
@pytest.mark.parametrize("bad", BAD_POSITIVE)
@pytest.mark.parametrize(("fn", "field"), POSITIVE_FIELDS)
def test_rejects_bad_positive(fn: str, field: str, bad: object) -> None:
    func, kwargs = FUNCTIONS[fn]
    if bad is None and (fn, field) in OPTIONAL_FIELDS:
        func(**{**kwargs, field: None})  # None is the documented default
        return
    with pytest.raises(ValueError, match=_names(field)):
        func(**{**kwargs, field: bad})


@pytest.mark.parametrize("field", list(PI_FIELDS))
def test_pi_controller_z_rejects_bad_gains(field: str) -> None:
    # te = 0 would otherwise build a *continuous-time* (z + ...)/(z − 1) silently, and negative
    # or NaN gains a meaningless controller.
    accepted = []
    for bad in (-1.0, 0.0, math.nan, math.inf):
        try:
            models.pi_controller_z(**{**PI_FIELDS, field: bad})
        except ValueError as exc:
            assert re.match(_names(field), str(exc)), str(exc)
        else:
            accepted.append(bad)
    assert not accepted, f"pi_controller_z accepted {field} = {accepted}"


def test_pi_controller_z_valid() -> None:
    sys = models.pi_controller_z(**PI_FIELDS)
    assert sys.dt == PI_FIELDS["te"]


# -- frequencies --------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", BAD_W)
@pytest.mark.parametrize("fn", W_FUNCTIONS)
def test_rejects_bad_frequencies(fn: str, bad: object) -> None:
    func, kwargs = FUNCTIONS[fn]
    with pytest.raises(ValueError, match=_names("w")):
        func(**{**kwargs, "w": bad})


# -- plant= -------------------------------------------------------------------------------------
@pytest.mark.parametrize("fn", TAKES_PLANT)
def test_rejects_a_plant_that_is_not_a_plant(fn: str) -> None:
    func, kwargs = FUNCTIONS[fn]
    with pytest.raises(ValueError, match=_names("plant")):
        func(**kwargs, plant={"mv": 0.4})


def test_dff_gamma_and_resolve_plant_reject_non_plants() -> None:
    with pytest.raises(ValueError, match=_names("plant")):
        models.dff_gamma("paper")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=_names("plant")):
        models.resolve_plant(0.4)  # type: ignore[arg-type]
    assert models.resolve_plant(None) is models.PAPER_PLANT


# -- first_failure band ---------------------------------------------------------------------------
@pytest.mark.parametrize(("w_min", "w_max"), [(100.0, 100.0), (100.0, 10.0)])
@pytest.mark.parametrize("fn", ["first_failure", "first_failure_normalized"])
def test_first_failure_rejects_w_min_not_below_w_max(fn: str, w_min: float, w_max: float) -> None:
    func, kwargs = FUNCTIONS[fn]
    with pytest.raises(ValueError, match=_names("w_min")):
        func(**{**kwargs, "w_min": w_min, "w_max": w_max})


# -- Plant ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", BAD_POSITIVE)
@pytest.mark.parametrize("field", PLANT_FIELDS)
def test_plant_rejects(field: str, bad: object) -> None:
    with pytest.raises(ValueError, match=_names(field)):
        models.Plant(**{field: bad})


def test_plant_is_frozen_and_stores_floats() -> None:
    p = models.Plant(mv=1, bv=2, tau1=1e-3, tau2=2e-3, te=1e-2)
    assert all(type(getattr(p, f)) is float for f in PLANT_FIELDS)
    with pytest.raises(AttributeError):
        p.mv = 2.0  # type: ignore[misc]


@pytest.mark.parametrize("tau", [1.35e-3, 0.57e-3, 1e-5])
def test_plant_with_equal_time_constants_works(tau: float) -> None:
    p = models.Plant(tau1=tau, tau2=tau)
    assert p.tau_equal
    w = np.geomspace(0.1, 600.0, 50)
    z = p.z(w)
    n = p.n_z(z)
    assert np.all(np.isfinite(n))
    assert_allclose(p.n_z(1.0 + 0j), 1.0, rtol=1e-12)
    # The distinct-pole form is continuous into the double pole.
    near = models.Plant(tau1=tau, tau2=tau * (1 + 1e-4))
    assert not near.tau_equal
    assert_allclose(near.n_z(z), n, rtol=1e-3)
    # And the analyses run on it.
    assert math.isfinite(models.dff_r_max(KEQ, p))
    assert np.all(np.isfinite(np.concatenate(models.llewellyn(AF, AD, KFP, BFP, GN, w, p))))
    assert np.all(np.isfinite(models.zop_fp(AF, AD, KFP, BFP, GN, KEQ, w, p)))


# -- Contact --------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", BAD_POSITIVE)
@pytest.mark.parametrize("field", CONTACT_POSITIVE_FIELDS)
def test_contact_rejects_bad_positive(field: str, bad: object) -> None:
    with pytest.raises(ValueError, match=_names(field)):
        models.Contact(**{field: bad})


@pytest.mark.parametrize("bad", BAD_POISSON)
@pytest.mark.parametrize("field", CONTACT_POISSON_FIELDS)
def test_contact_rejects_bad_poisson(field: str, bad: float) -> None:
    with pytest.raises(ValueError, match=_names(field)):
        models.Contact(**{field: bad})


@pytest.mark.parametrize("field", CONTACT_POISSON_FIELDS)
def test_contact_accepts_zero_poisson(field: str) -> None:
    # ν = 0 is a real material (cork); only ν < 0 and ν >= 0.5 are excluded.
    c = models.Contact(**{field: 0.0})
    assert getattr(c, field) == 0.0
    assert models.hertz_stiffness(10e-9, c) > 0


def test_hertz_rejects_a_contact_that_is_not_a_contact() -> None:
    # Like plant= (resolve_plant), a wrong contact= is a ValueError naming the field.
    with pytest.raises(ValueError, match=_names("contact")):
        models.hertz_stiffness(10e-9, "glass")  # type: ignore[arg-type]


def test_the_field_helpers_declare_what_their_spelled_out_calls_do() -> None:
    # Each helper states one repeated declaration once; its Spec (what the schemas, the
    # command line and the docstrings are generated from) is the one spelled out.
    from bilatune.models._section import out, section, values
    from bilatune.models._validate import nonnegative, positive, quantity

    def spec(field: Any) -> Any:
        return field.metadata["spec"], field.metadata.get("required"), field.default

    group = models.Plant  # the class of the nested section: any class serves here
    assert spec(section(group, "h")) == spec(out("group", group=group, help="h", required=True))
    assert spec(section(group, "h", required=False)) == spec(out("group", group=group, help="h"))
    assert spec(values("float", "h", unit="s")) == spec(
        out("list", item="float", unit="s", help="h", required=True)
    )
    assert spec(values(group, "h")) == spec(
        out("list", group=group, item="group", help="h", required=True)
    )
    assert spec(positive(1.0, "m", "h")) == spec(quantity(1.0, unit="m", help="h", gt=0))
    assert spec(nonnegative(None, "s", "h", nullable=True, flag="--x")) == spec(
        quantity(None, unit="s", help="h", ge=0, nullable=True, flag="--x")
    )
    assert spec(positive(1.0, "m", "h")) != spec(nonnegative(1.0, "m", "h"))
