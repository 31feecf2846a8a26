"""Recovery of a known truth from synthetic records made by the project's simulator.

The records come from ``bilatune.sim.records``: the devices' exact ZOH blocks (sim.devices)
read by sensors with white noise, 1/f noise, quantization and 2 % of the samples clipped at
a rail; the thermal records are an SHO's spectrum synthesis. Over 200 seeds the 95 %
intervals must cover the truth in at least 90 % of them, for each parameter of each fit.
"""

from __future__ import annotations

import numpy as np
import pytest

from bilatune import identify
from bilatune.models import Plant
from bilatune.sim.records import Sensor, master_records, stage_records, thermal_records

SEEDS = 200
COVERAGE = 0.90
PAPER = Plant()
#: The haptic master's encoder: 1 µm steps, white and 1/f noise of a few µm.
ENCODER = Sensor(white=2e-6, pink=5e-6, quantum=1e-6, clip=0.02)
#: The stage's capacitive sensor: 1 nm steps, nm of white and 1/f noise.
CAPACITIVE = Sensor(white=2e-9, pink=5e-9, quantum=1e-9, clip=0.02)
STAGE_TE = 1e-4  # a stage is sampled faster than its time constants (10 kHz)


def _covered(e: identify.Estimate, truth: float) -> bool:
    return e.low <= truth <= e.high


def _master_coverage(sensor: Sensor, seed: int, output: str) -> None:
    t, f, y = master_records(
        PAPER,
        2000,
        SEEDS,
        np.random.default_rng(seed),
        sensor=sensor,
        velocity=output == "velocity",
    )
    hits = {"mv": 0, "bv": 0}
    for i in range(SEEDS):
        r = identify.master(t, f[i], **{output: y[i]})
        hits["mv"] += _covered(r.estimates.mv, PAPER.mv)
        hits["bv"] += _covered(r.estimates.bv, PAPER.bv)
    assert min(hits.values()) >= COVERAGE * SEEDS, hits


def test_master_intervals_cover_the_truth() -> None:
    _master_coverage(ENCODER, 17, "position")


def test_master_from_velocity_covers_the_truth() -> None:
    # A velocity sensor with white noise, strong 1/f noise, quantization and a rail.
    _master_coverage(Sensor(white=2e-4, pink=5e-4, quantum=1e-4, clip=0.02), 18, "velocity")


def test_stage_intervals_cover_the_truth() -> None:
    plant = Plant(te=STAGE_TE)
    t, r, y = stage_records(plant, 1500, SEEDS, np.random.default_rng(19), sensor=CAPACITIVE)
    hits = {"tau1": 0, "tau2": 0, "gain": 0}
    for i in range(SEEDS):
        res = identify.stage(t, r[i], y[i])
        hits["tau1"] += _covered(res.estimates.tau1, plant.tau1)
        hits["tau2"] += _covered(res.estimates.tau2, plant.tau2)
        hits["gain"] += _covered(res.estimates.gain, 1.0)
        assert res.estimates.delay.low == 0.0  # no dead time: none is among those that fit
    assert min(hits.values()) >= COVERAGE * SEEDS, hits


def test_cantilever_intervals_cover_the_truth() -> None:
    kc, f0, q = 2.4, 70e3, 60.0
    chi = identify.DETECTION_FACTORS["optical_lever"]
    peak = chi * 1.380649e-23 * 295.0 / kc * 2.0 / (np.pi * f0 * q) * q * q
    t, z = thermal_records(
        kc,
        f0,
        q,
        4 * f0,
        2**15,
        SEEDS,
        np.random.default_rng(20),
        background=peak / 30,
        factor=chi,
    )
    hits = {"kc": 0, "f0": 0, "q": 0}
    for i in range(SEEDS):
        r = identify.cantilever(t, z[i])
        hits["kc"] += _covered(r.kc, kc)
        hits["f0"] += _covered(r.estimates.f0, f0)
        hits["q"] += _covered(r.estimates.q, q)
    assert min(hits.values()) >= COVERAGE * SEEDS, hits


def _widths(fit, n: int, seeds: int) -> np.ndarray:
    return np.median([fit(n, s) for s in range(seeds)], axis=0)


def _master_widths(n: int, seed: int) -> list[float]:
    sensor = Sensor(white=2e-4, pink=5e-4, quantum=1e-4, clip=0.02)
    t, f, y = master_records(
        PAPER, n, 1, np.random.default_rng(seed), sensor=sensor, velocity=True, hold=(2, 10)
    )
    e = identify.master(t, f[0], velocity=y[0]).estimates
    return [e.mv.high - e.mv.low, e.bv.high - e.bv.low]


def _stage_widths(n: int, seed: int) -> list[float]:
    t, r, y = stage_records(
        Plant(te=STAGE_TE), n, 1, np.random.default_rng(seed), sensor=CAPACITIVE
    )
    e = identify.stage(t, r[0], y[0]).estimates
    return [e.tau1.high - e.tau1.low, e.tau2.high - e.tau2.low]


def _thermal_widths(n: int, seed: int) -> list[float]:
    t, z = thermal_records(
        2.4, 70e3, 30.0, 280e3, n, 1, np.random.default_rng(seed), background=1e-28
    )
    e = identify.cantilever(t, z[0], detection="none").estimates
    return [e.kc.high - e.kc.low, e.f0.high - e.f0.low, e.q.high - e.q.low]


@pytest.mark.parametrize(
    ("fit", "n"),
    [(_master_widths, 4000), (_stage_widths, 2000), (_thermal_widths, 2**15)],
    ids=["master", "stage", "cantilever"],
)
def test_intervals_widen_by_sqrt10_with_ten_times_less_data(fit, n: int) -> None:
    # A stationary record (velocity of the master, steps of the stage, thermal noise): the
    # information grows as the record; the median over seeds of the widths' ratio ~ √10.
    ratio = _widths(fit, n, 8) / _widths(fit, 10 * n, 8)
    assert np.all(ratio > np.sqrt(10) / 1.5) and np.all(ratio < np.sqrt(10) * 1.5), ratio
