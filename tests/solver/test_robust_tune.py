"""Tuning with delay, operator damping and uncertainty: the finite-plant engine and its pieces."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bilatune import models, solver
from bilatune.solver import sip
from bilatune.solver.fp import BFP_FLOOR, G_CEIL
from bilatune.solver.options import TuneOptions
from bilatune.solver.robust_tune import (
    algebraic_bounds,
    box_corners,
    worst_corner,
)
from bilatune.solver.tune import context

PAPER = models.Plant()


def _reference_conditions(
    kfp: float, bfp: float, g: float, plant: models.Plant, w: np.ndarray, d: int, b: float
) -> np.ndarray:
    """The normalized conditions from models.admittance (af = ad = 1, gn = g)."""
    p11, p12, p21, p22 = models.admittance(
        1.0, 1.0, kfp, bfp, g, w, plant, delay=d, operator_damping=b
    )
    w12 = p12 * p21
    c3 = 2.0 * p11.real * p22.real - np.abs(w12) - w12.real
    u = np.tan(0.5 * w * plant.te) ** 2
    return np.array(
        [
            p11.real / np.abs(p11),
            p22.real / np.abs(p22),
            c3 / (2.0 * np.abs(p11) * np.abs(p22) + 2.0 * np.abs(w12)) * (1.0 + u) / u,
        ]
    )


@pytest.mark.parametrize("seed", range(6))
def test_normalized_conditions_are_the_two_port_of_models(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plant = models.Plant(
        mv=float(rng.uniform(0.1, 1.0)),
        bv=float(rng.uniform(0.02, 0.5)),
        te=float(rng.uniform(1e-3, 1e-2)),
    )
    kfp, bfp = float(10 ** rng.uniform(0, 3)), float(10 ** rng.uniform(-1, 1))
    g = float(10 ** rng.uniform(-3, 0))
    d, b = int(rng.integers(0, 4)), float(rng.choice([0.0, 0.5, 2.0]))
    w = np.geomspace(0.1, 0.9 * plant.nyquist, 200)
    n = w.shape[0]
    mine = sip.normalized_conditions(
        kfp, bfp, g, np.full(n, plant.mv), np.full(n, plant.bv), np.full(n, plant.te), w, d, b
    )
    ref = _reference_conditions(kfp, bfp, g, plant, w, d, b)
    assert_allclose(mine, ref, rtol=1e-9, atol=1e-9)
    # The signs are those of models.llewellyn_normalized's conditions.
    c = models.llewellyn_normalized(kfp, bfp, g, w, plant, delay=d, operator_damping=b)
    for i in range(3):
        decided = np.abs(ref[i]) > 1e-9
        assert np.array_equal(np.sign(mine[i][decided]), np.sign(c[i][decided]))


def _limits(p: models.Plant, kfp: float, bfp: float) -> tuple[float, ...]:
    """(Gn_lim·Ad/Af, −Bfp_min, Kfp_max, Bfp_max): each larger is looser."""
    return (
        models.gn_limit_normalized(kfp, bfp, p),
        -models.bfp_min(kfp, p),
        models.kfp_max(p),
        models.bfp_max(p),
    )


@pytest.mark.parametrize("seed", range(20))
def test_the_worst_corner_is_the_worst_plant_of_every_algebraic_limit(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    p = models.Plant(
        mv=float(rng.uniform(0.05, 2.0)),
        bv=float(rng.uniform(0.01, 2.0)),
        te=float(rng.uniform(1e-4, 2e-2)),
    )
    rel = rng.uniform(0.0, 0.5, size=3)
    box = tuple(
        (n, getattr(p, n) * (1 - r), getattr(p, n) * (1 + r))
        for n, r in zip(("mv", "bv", "te"), rel, strict=True)
    )
    wc = worst_corner(p, box)
    kfp, bfp = float(10 ** rng.uniform(0, 4)), float(10 ** rng.uniform(-1, 1))
    worst = _limits(wc, kfp, bfp)
    ab = algebraic_bounds(p, box)
    assert (ab.kfp_max, ab.bfp_max) == (worst[2], worst[3])
    pts = [*box_corners(p, box)]
    for _ in range(50):
        pts.append(replace(p, **{n: float(rng.uniform(lo, hi)) for n, lo, hi in box}))
    for q in pts:
        lim = _limits(q, kfp, bfp)
        for a, w in zip(lim, worst, strict=True):
            assert a >= w * (1 - 1e-14) - 1e-14 * abs(w)


def test_box_corners_are_the_eight_corners_worst_first() -> None:
    box = (("mv", 0.32, 0.48), ("bv", 0.08, 0.12), ("te", 0.0049, 0.0051))
    cs = box_corners(PAPER, box)
    assert len(cs) == 8
    assert (cs[0].mv, cs[0].bv, cs[0].te) == (0.32, 0.08, 0.0051)
    assert len({(c.mv, c.bv, c.te) for c in cs}) == 8


def _problem(s: float, af: float = 6e6) -> tuple[sip.SipProblem, object]:
    opts = TuneOptions.build(scaling={"af": af, "ad": 5e4})
    ctx = context(opts)
    wc, wn, wb = ctx.solve_weights()
    p = ctx.plant
    pb = sip.SipProblem(
        s,
        wc,
        wn / p.bv,
        wb / p.bv,
        ctx.margin,
        ctx.band.w_min,
        ctx.band.w_max,
        sip.AlgebraicBounds(p.te, p.bv, ctx.kfp_max, ctx.bfp_max),
        ctx.k_lo(s),
        BFP_FLOOR,
        ctx.g_lo(),
        G_CEIL,
    )
    return pb, ctx


def _exact_oracle(pb: sip.SipProblem):  # type: ignore[no-untyped-def]
    def oracle(k: float, b: float, g: float, pl: models.Plant) -> list[float]:
        c = models.llewellyn_certificate(k, b, g, pl, w_min=pb.w_min, w_max=pb.w_max)
        if c.certified:
            return []
        return [c.w_c if c.w_c is not None and c.w_c <= pb.w_max else pb.w_max]

    return oracle


@pytest.mark.parametrize("kc", [0.05, 0.7, 2.4, 11.0, 48.0])
def test_the_finite_plant_engine_finds_the_exact_engines_optimum(kc: float) -> None:
    """On the nominal plant without delay both engines solve one problem: same optimum."""
    r = solver.tune(kc, scaling={"af": 6e6, "ad": 5e4})
    assert r.status == "optimal"
    s = 6e6 * kc / 5e4
    pb, _ = _problem(s)
    res = sip.solve_sip(pb, [PAPER], _exact_oracle(pb), (100.0, 2.0, 1e-3))
    assert res.ok
    assert r.transparency.objective is not None
    j = res.objective
    # The cuts' relative margin (1e-7) and the exact engine's (1e-9) differ: J by ~1e-8.
    assert abs(j / r.transparency.objective - 1.0) < 1e-6
    assert r.gains is not None
    assert_allclose(res.x[0], r.gains.kfp, rtol=1e-5)
    assert_allclose(res.x[1], r.gains.bfp, rtol=1e-5)
    assert math.isfinite(j)


def test_the_llewellyn_plot_draws_each_conditions_envelope_over_the_box() -> None:
    from bilatune.solver.plotdata import llewellyn_data

    unc = {"mv": [0.32, 0.48], "bv": [0.08, 0.12], "te": [0.0049, 0.0051]}
    kw = {"gains": {"kfp": 100, "bfp": 2, "gn": 48}, "scaling": {"af": 6e6, "ad": 5e4}}
    d = llewellyn_data(2.4, uncertainty=unc, **kw)
    assert "envelope" not in llewellyn_data(2.4, **kw)
    env = d["envelope"]
    assert env["plants"] == 125
    w = np.asarray(d["w"])
    corner = models.Plant(mv=0.32, bv=0.12, te=0.0051)
    cc = models.llewellyn(6e6, 5e4, 100, 2, 48, w, corner)
    for i, name in enumerate(("c1", "c2", "c3")):
        lo = np.array([np.nan if v is None else v for v in env[name]["min"]])
        hi = np.array([np.nan if v is None else v for v in env[name]["max"]])
        nominal = np.asarray(d[name])
        ok = np.isfinite(lo)
        assert ok.sum() > 0.9 * w.size
        # The symmetric box's grid holds the nominal plant and this corner.
        assert np.all(lo[ok] <= nominal[ok]) and np.all(nominal[ok] <= hi[ok])
        assert np.all(lo[ok] <= cc[i][ok]) and np.all(cc[i][ok] <= hi[ok])
        assert np.any(hi[ok] - lo[ok] > 1e-3 * np.abs(nominal[ok]).max())
