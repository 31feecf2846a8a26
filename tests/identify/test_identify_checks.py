"""Bad records are errors naming the column and the reason; the model's closed forms hold."""

from __future__ import annotations

import dataclasses
import inspect
import math

import control
import numpy as np
import pytest

from bilatune import identify
from bilatune.identify.cantilever import _omega, fit_cantilever, hydrodynamic_rect
from bilatune.identify.options import CantileverOptions, MasterOptions, StageOptions
from bilatune.identify.stage import _zoh
from bilatune.models import Plant, ValidationError
from bilatune.sim.records import Sensor, master_records, stage_records, thermal_psd

PAPER = Plant()


@pytest.fixture(scope="module")
def record() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t, f, y = master_records(PAPER, 800, 1, np.random.default_rng(3), sensor=Sensor(white=2e-6))
    return t, f[0], y[0]


def _error(fn, *args, **kw) -> ValidationError:
    with pytest.raises(ValidationError) as e:
        fn(*args, **kw)
    return e.value


def test_noise_free_master_is_exact(record) -> None:
    t, f, _ = record
    _, _, x = master_records(PAPER, 800, 1, np.random.default_rng(3))
    r = identify.master(t, f, position=x[0])
    np.testing.assert_allclose(r.estimates.mv.value, PAPER.mv, rtol=1e-7)
    np.testing.assert_allclose(r.estimates.bv.value, PAPER.bv, rtol=1e-6)
    assert r.plant.te == pytest.approx(PAPER.te, rel=1e-12)


def test_stage_zoh_matches_python_control() -> None:
    for t1, t2 in ((1.35e-3, 0.57e-3), (1e-3, 1e-3 * (1 + 1e-7))):
        b, a = _zoh(t1, t2, 1e-4)
        ref = control.c2d(control.tf([1.0], [t1 * t2, t1 + t2, 1.0]), 1e-4, "zoh")
        num, den = ref.num[0][0], ref.den[0][0]
        np.testing.assert_allclose(a, den / den[0], rtol=1e-9)
        np.testing.assert_allclose(b[1:], num / den[0], rtol=1e-6)


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        (lambda t, f, y: (t[:20], f[:20], y[:20]), "t", "too short"),
        (lambda t, f, y: (np.r_[t[:10], t[9], t[11:]], f, y), "t", "strictly increasing"),
        (lambda t, f, y: (t * (1 + 0.3 * (np.arange(t.size) > 400)), f, y), "t", "uniform"),
        (lambda t, f, y: (t, np.r_[f[:5], np.nan, f[6:]], y), "force", "finite"),
        (lambda t, f, y: (t, f, np.r_[y[:5], np.inf, y[6:]]), "position", "finite"),
        (lambda t, f, y: (t, np.full_like(f, 0.01), y), "force", "not exciting"),
        (lambda t, f, y: (t, f, y * 1e6), "position", "µm"),
        (lambda t, f, y: (t, f, np.minimum(y, np.quantile(y, 0.7))), "position", "clipped"),
        (lambda t, f, y: (t, f, y[:-1]), "position", "rows"),
    ],
    ids=[
        "short",
        "non-increasing",
        "non-uniform",
        "nan",
        "inf",
        "constant",
        "um-as-m",
        "clipped",
        "length",
    ],
)
def test_bad_master_records(record, change, field: str, words: str) -> None:
    t, f, y = change(*record)
    e = _error(identify.master, t, f, position=y)
    assert e.field == field and words in e.reason, str(e)


def test_master_needs_one_output(record) -> None:
    t, f, y = record
    assert _error(identify.master, t, f).field == "position"
    assert "both" in _error(identify.master, t, f, position=y, velocity=y).reason


def test_bad_stage_and_psd() -> None:
    t, r, y = stage_records(Plant(te=1e-4), 500, 1, np.random.default_rng(1))
    assert _error(identify.stage, t, np.zeros(500), y[0]).field == "reference"
    assert "µm" in _error(identify.stage, t, r[0] * 1e6, y[0] * 1e6).reason
    f = np.linspace(1e3, 1e5, 400)
    s = thermal_psd(f, 2.4, 5e4, 50.0) + 1e-28
    e = _error(identify.cantilever, f=f[::-1], psd=s)
    assert e.field == "f" and "increasing" in e.reason
    assert _error(identify.cantilever, f=f, psd=-s).field == "psd"
    e = _error(identify.cantilever, t=np.arange(4096) * 1e-6, deflection=np.ones(4096) * 1e-3)
    assert e.field == "deflection"


def test_csv_reader_accepts_what_labs_write_and_names_what_it_cannot() -> None:
    rows = "".join(f"{0.005 * k},{0.01 * (k % 7)},{1e-3 * k}\n" for k in range(100))
    plain = identify.read_csv("t,force,position\n" + rows)
    bom = identify.read_csv(b"\xef\xbb\xbf" + ("t (s),Force [N],position\r\n" + rows).encode())
    for name in ("t", "force", "position"):
        np.testing.assert_array_equal(plain[name], bom[name])
    semi = identify.read_csv("t;force;position\n" + rows.replace(",", ";").replace(".", ","))
    np.testing.assert_allclose(semi["position"], plain["position"])
    chunks = [("t,force,position\n" + rows).encode()[i : i + 7] for i in range(0, 4000, 7)]
    np.testing.assert_array_equal(identify.read_csv(iter(chunks))["force"], plain["force"])
    e = _error(identify.read_csv, "t,force,position\n0,0,5\n1,0,5\n".replace("5", "0,5"))
    assert "comma" in e.reason
    e = _error(identify.read_csv, "t,force,position\n")
    assert "no data rows" in e.reason
    e = _error(identify.read_csv, "t,force,position\n0,1,x\n")
    assert e.field == "position" and "not a number" in e.reason
    cols = identify.read_csv("t,force\n" + "".join(f"{k},{k}\n" for k in range(100)))
    e = _error(identify.identify, "master", cols)
    assert e.field == "position" and "missing" in e.reason


def test_detection_factors() -> None:
    # Butt & Jaschke (1995): 0.817 for an optical lever, 12/α1⁴ = 0.971 of the energy.
    assert identify.DETECTION_FACTORS["optical_lever"] == pytest.approx(0.817, abs=5e-4)
    assert identify.DETECTION_FACTORS["displacement"] == pytest.approx(0.971, abs=5e-4)


def test_sader_hydrodynamic_function_limits() -> None:
    # The cylinder's Γ = Γ_rect/Ω → 1 + 4i/√(i·Re) at large Re (a thin boundary layer:
    # Im → 2√2/√Re), Sader's Ω → 1 there; the damping grows as Re falls.
    re = 1e5
    circ = hydrodynamic_rect(re) / _omega(re)
    assert circ.imag == pytest.approx(2 * math.sqrt(2) / math.sqrt(re), rel=0.01)
    assert abs(_omega(1e8) - 1) < 0.01
    assert hydrodynamic_rect(1.0).imag > hydrodynamic_rect(10.0).imag > 0


@pytest.mark.parametrize("kc", [0.05, 2.4, 48.0])
@pytest.mark.parametrize(("f0", "q"), [(10e3, 500.0), (70e3, 50.0), (300e3, 1.0)])
def test_thermal_psd_recovers_kc(kc: float, f0: float, q: float) -> None:
    # A PSD of 200 averages (χ² bins) at a peak-to-background ratio of 10 and of 1000.
    rng = np.random.default_rng(int(kc * 10 + f0 / 1e3 + q))
    line = f0 / q
    step = min(line / 10, f0 / 400)
    f = np.arange(1, int(2.5 * f0 / step)) * step
    s = thermal_psd(f, kc, f0, q, factor=1.0)
    for snr in (10.0, 1000.0):
        bg = s.max() / snr
        avg = (s + bg) * rng.chisquare(400, f.size) / 400
        r = identify.cantilever(f=f, psd=avg, detection="none")
        assert r.kc.low <= kc <= r.kc.high, (snr, r.kc)
        assert r.kc.value == pytest.approx(kc, rel=0.05)


def test_sader_agrees_and_disagrees() -> None:
    kc, f0, q, width = 0.3, 20e3, 40.0, 30e-6
    per_length = identify.sader_stiffness(f0, q, 1.0, width, 1.18, 1.83e-5)
    length = kc / per_length
    f = np.arange(1, 4000) * (f0 / q / 10)
    s = thermal_psd(f, kc, f0, q) + thermal_psd(f, kc, f0, q).max() / 100
    s = s * np.random.default_rng(0).chisquare(400, f.size) / 400
    ok = identify.cantilever(f=f, psd=s, detection="none", length=length, width=width)
    assert ok.estimates.kc_sader is not None
    assert ok.estimates.kc_sader.low <= kc <= ok.estimates.kc_sader.high
    assert "methods_disagree" not in [w.code for w in ok.warnings]
    bad = identify.cantilever(f=f, psd=s, detection="none", length=2 * length, width=width)
    assert "methods_disagree" in [w.code for w in bad.warnings]


@pytest.mark.parametrize(
    ("fn", "options"),
    [
        (identify.master, MasterOptions),
        (identify.stage, StageOptions),
        (identify.cantilever, CantileverOptions),
    ],
)
def test_a_fits_keywords_are_its_options_fields_with_their_defaults(fn, options) -> None:
    # cantilever passes its keywords on by the options' field names: they must stay equal.
    keywords = [
        (p.name, p.default)
        for p in inspect.signature(fn).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    ]
    assert keywords == [(f.name, f.default) for f in dataclasses.fields(options)]


def test_cantilever_passes_every_option_on() -> None:
    f = np.linspace(5e4, 9e4, 400)
    psd = thermal_psd(f, 2.4, 7e4, 200.0, 300.0) + 1e-30
    given = {"temperature": 300.0, "detection": "none", "f_min": 5.5e4, "f_max": 8.5e4}
    r, _ = fit_cantilever(f=f, psd=psd, **given)
    assert identify.cantilever(f=f, psd=psd, **given).to_dict() == r.to_dict()
    assert identify.cantilever(f=f, psd=psd).to_dict() != r.to_dict()
