"""The FP two-port's own stability, proven (models.twoport_stability), and why it is needed."""

from __future__ import annotations

import numpy as np
import pytest
from flint import arb

from bilatune import models, solver
from bilatune.models.robust import general_certificate
from bilatune.models.twoport_stability import schur_stable, twoport_poly, twoport_stable
from bilatune.solver.sip import spectral_radius
from tests.helpers import random_plant

SCALING = {"af": 6e6, "ad": 5e4}


def _rand(seed: int) -> tuple[float, float, float, models.Plant, int, float]:
    rng = np.random.default_rng(seed)
    p = random_plant(rng)
    k, b = float(10 ** rng.uniform(0, 4)), float(10 ** rng.uniform(-1, 2))
    g = float(10 ** rng.uniform(-3, 1))
    return k, b, g, p, int(rng.integers(0, 6)), float(rng.choice([0.0, 0.5, 3.0]))


@pytest.mark.parametrize("seed", range(8))
def test_the_polynomial_is_the_two_ports_denominator(seed: int) -> None:
    """p11 of models.admittance = V·(1 + g·C·z^-2d)·(z − 1)(z − δ)z^{2d} / N(z) on the circle."""
    k, b, g, p, d, bo = _rand(seed)
    w = np.geomspace(0.05, 0.95 * p.nyquist, 50)
    z = np.exp(1j * w * p.te)
    n = [float(c.mid()) for c in twoport_poly(k, b, g, arb(p.mv), arb(p.bv), arb(p.te), d, bo)]
    nz = np.polynomial.polynomial.polyval(z, n)
    v = p.v_z(z)
    c = b + 0.5 * k * p.te * (z + 1) / (z - 1)
    lam2 = z ** (-2 * d)
    p11 = v * (1 + g * c * lam2) * (z - 1) * (z - p.delta) * z ** (2 * d) / nz
    ref = models.admittance(1.0, 1.0, k, b, g, w, p, delay=d, operator_damping=bo)[0]
    np.testing.assert_allclose(p11, ref, rtol=1e-8)


@pytest.mark.parametrize("seed", range(40))
def test_schur_cohn_agrees_with_the_roots(seed: int) -> None:
    k, b, g, p, d, bo = _rand(seed)
    rho = spectral_radius(k, b, g, p, d, bo)
    got = schur_stable(k, b, g, (p.mv, p.mv), (p.bv, p.bv), (p.te, p.te), d, bo)
    if abs(rho - 1.0) > 1e-6:
        assert got is (rho < 1.0), rho


def test_a_box_is_proven_stable_at_every_plant() -> None:
    r = solver.tune(2.4, scaling=SCALING, plant={"delay": 1})
    assert r.gains is not None
    g = r.gains.gn * 5e4 / 6e6
    box = {"mv": (0.32, 0.48), "bv": (0.08, 0.12), "te": (0.0049, 0.0051)}
    p1 = models.Plant(delay=1)
    assert twoport_stable(r.gains.kfp, r.gains.bfp, g, p1, box, 1) is True
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = models.Plant(**{n: float(rng.uniform(*iv)) for n, iv in box.items()})
        assert spectral_radius(r.gains.kfp, r.gains.bfp, g, q, 1, 0.0) < 1.0


def test_llewellyn_on_the_band_alone_would_certify_an_unstable_two_port() -> None:
    """plant.delay 5: gains that meet the conditions on the band with a pole at |z| > 1 exist
    (Kfp 37.5, Bfp 1.164, Gn 85.9 were the optimum of the conditions alone); the tuning holds
    the poles inside the circle and proves it."""
    p5 = models.Plant(delay=5)
    k, b, gn = 37.53, 1.164, 85.88
    g = gn * 5e4 / 6e6
    assert general_certificate(k, b, g, p5, 0.01, 35.0).certified is True
    assert spectral_radius(k, b, g, p5, 5, 0.0) > 1.0
    assert twoport_stable(k, b, g, p5, None, 5) is False
    r = solver.tune(2.4, scaling=SCALING, plant={"delay": 5})
    assert r.status == "optimal" and r.gains is not None
    g5 = r.gains.gn * 5e4 / 6e6
    assert twoport_stable(r.gains.kfp, r.gains.bfp, g5, p5, None, 5) is True
    assert spectral_radius(r.gains.kfp, r.gains.bfp, g5, p5, 5, 0.0) < 1.0


UNSTABLE_D5 = {"kfp": 37.53, "bfp": 1.164, "gn": 85.88}


def test_analyze_does_not_certify_an_unstable_delayed_two_port() -> None:
    """The gains above meet Llewellyn's conditions on the band at delay 5, but the two-port
    has a pole outside the unit circle: analyze must not call them certified (it did, with a
    margin that lets their Gn pass)."""
    a = solver.analyze(2.4, gains=UNSTABLE_D5, scaling=SCALING, plant={"delay": 5}, margin=0.99)
    st = a.stability
    assert st.llewellyn_on_band is True  # the conditions alone hold on the band
    assert st.certified is False
    assert a.checks.twoport is not None and a.checks.twoport.ok is False


def test_the_robust_certificate_needs_the_two_port_stable_on_the_box() -> None:
    """The same gains on a small box around the delay-5 plant: the conditions may hold on the
    box, the two-port does not, so the robust certificate is not true."""
    a = solver.analyze(
        2.4,
        gains=UNSTABLE_D5,
        scaling=SCALING,
        plant={"delay": 5},
        uncertainty={"mv": [0.3999, 0.4001]},
        margin=0.99,
    )
    assert a.stability.robust is not None
    assert a.stability.robust.certified is False
    assert "two-port itself is unstable" in a.stability.robust.method


def test_decisions_in_two_threads_do_not_leave_the_process_at_a_raised_precision() -> None:
    # flint's ctx.prec is process-wide: _decide raises it and restores it. Two threads deciding
    # at once restored each other's value (and left 106 bits for every later computation).
    import threading

    from flint import ctx

    from bilatune.models import twoport_stability as ts

    inside, go, second_in = threading.Event(), threading.Event(), threading.Event()
    seen: list[int] = []

    def first() -> list[arb]:
        seen.append(ctx.prec)
        inside.set()
        go.wait(10)
        return [arb(1), arb(0.1)]

    def second() -> list[arb]:
        second_in.set()
        seen.append(ctx.prec)
        return [arb(1), arb(0.1)]

    start = ctx.prec
    a = threading.Thread(target=ts._decide, args=(first,))
    b = threading.Thread(target=ts._decide, args=(second,))
    a.start()
    assert inside.wait(10)
    b.start()
    assert not second_in.wait(0.2)  # one decision at a time
    go.set()
    a.join(10)
    b.join(10)
    assert second_in.is_set() and seen == [ts.PRECISIONS[0], ts.PRECISIONS[0]]
    assert ctx.prec == start
