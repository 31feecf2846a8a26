"""Synthetic identification records: the devices in time with a known truth and real sensors.

The records a lab would take to identify its rig (``bilatune.identify``), made by the same
exact zero-order-hold blocks as the loops (``devices``): the haptic master in free motion
under a held force, the nanotranslator under a held position reference, and the
cantilever's thermal noise. The sensors add white noise, 1/f (pink) noise, quantization and
clipping at a rail. Every generator makes a batch of independent records at once (one per
row, from one ``numpy.random.Generator``), for coverage studies over many seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..models import Plant
from .devices import master_block, stage_block

__all__ = [
    "BOLTZMANN",
    "Sensor",
    "master_records",
    "pink_noise",
    "stage_records",
    "thermal_psd",
    "thermal_records",
]

Array = NDArray[np.float64]

#: Boltzmann's constant (J/K, exact in the SI since 2019).
BOLTZMANN = 1.380649e-23


@dataclass(frozen=True)
class Sensor:
    """A sensor: white noise, 1/f noise, quantization and a rail (all in the signal's unit).

    Attributes
    ----------
    white : float
        Standard deviation of the white noise.
    pink : float
        Standard deviation of the 1/f noise (its PSD ∝ 1/f down to 1/duration).
    quantum : float
        Quantization step (0: none).
    clip : float
        Fraction of the samples clipped at the top rail (the rail is set at the record's
        1 − clip quantile), dimensionless.
    """

    white: float = 0.0
    pink: float = 0.0
    quantum: float = 0.0
    clip: float = 0.0

    def measure(self, x: Array, rng: np.random.Generator) -> Array:
        """The sensor's reading of the true signals ``x`` (batch × n)."""
        y = np.array(x, dtype=np.float64)
        if self.white:
            y += self.white * rng.standard_normal(y.shape)
        if self.pink:
            y += self.pink * pink_noise(y.shape, rng)
        if self.quantum:
            y = np.round(y / self.quantum) * self.quantum
        if self.clip:
            level = np.quantile(y, 1.0 - self.clip, axis=-1, method="higher", keepdims=True)
            y = np.minimum(y, level)
        return y


def pink_noise(shape: tuple[int, ...], rng: np.random.Generator) -> Array:
    """Unit-variance 1/f noise along the last axis (spectrum synthesis, random phases)."""
    n = shape[-1]
    f = np.fft.rfftfreq(n)
    amp = np.zeros_like(f)
    amp[1:] = 1.0 / np.sqrt(f[1:])
    spec = amp * (
        rng.standard_normal((*shape[:-1], f.size)) + 1j * rng.standard_normal((*shape[:-1], f.size))
    )
    x = np.fft.irfft(spec, n, axis=-1)
    x -= x.mean(axis=-1, keepdims=True)
    return np.asarray(x / x.std(axis=-1, keepdims=True))


def _held(
    batch: int, n: int, amplitude: float, hold: tuple[int, int], rng: np.random.Generator
) -> Array:
    """Random levels in [−amplitude, amplitude], each held for a random number of samples."""
    out = np.empty((batch, n))
    for i in range(batch):
        k = 0
        while k < n:
            m = int(rng.integers(hold[0], hold[1] + 1))
            out[i, k : k + m] = amplitude * rng.uniform(-1.0, 1.0)
            k += m
    return out


def _run(phi: Array, gamma: Array, u: Array, out: int) -> Array:
    """State ``out`` of x(k+1) = Φx(k) + Γu(k) from rest, for a batch of inputs (batch × n)."""
    batch, n = u.shape
    x = np.zeros((batch, phi.shape[0]))
    y = np.empty((batch, n))
    for k in range(n):
        y[:, k] = x[:, out]
        x = x @ phi.T + u[:, k : k + 1] * gamma[:, 0]
    return y


def master_records(
    plant: Plant,
    n: int,
    batch: int,
    rng: np.random.Generator,
    *,
    force: float = 0.02,
    hold: tuple[int, int] = (20, 120),
    sensor: Sensor | None = None,
    velocity: bool = False,
) -> tuple[Array, Array, Array]:
    """Free-motion records of the haptic master: (t, force, measured position or velocity).

    The force is a random staircase (levels in ±``force`` N held ``hold`` samples), applied
    through the exact ZOH block of the master with the hand off; the position (m) or the
    velocity (m/s) is read by ``sensor``. Returns t (n, s), force and the reading (batch × n).
    """
    block = master_block(plant, 0.0, 0.0, 0.0)
    phi = np.array(block.phi)
    gamma = np.array(block.gamma)[:, :1]
    f = _held(batch, n, force, hold, rng)
    x = _run(phi, gamma, f, 1 if velocity else 0)
    y = (sensor or Sensor()).measure(x, rng)
    return np.arange(n, dtype=np.float64) * plant.te, f, y


def stage_records(
    plant: Plant,
    n: int,
    batch: int,
    rng: np.random.Generator,
    *,
    step: float = 1e-6,
    hold: tuple[int, int] = (40, 160),
    delay: int = 0,
    gain: float = 1.0,
    sensor: Sensor | None = None,
) -> tuple[Array, Array, Array]:
    """Records of the nanotranslator: (t, reference, measured position), sampled at plant.te.

    The position reference (m) is a random staircase (levels in ±``step``), delayed by
    ``delay`` samples and scaled by ``gain`` before the exact ZOH block of N(s).
    """
    block = stage_block(plant)
    r = _held(batch, n, step, hold, rng)
    u = np.roll(r, delay, axis=1) * gain
    if delay:
        u[:, :delay] = gain * r[:, :1]
    phi, gamma = np.array(block.phi), np.array(block.gamma)
    # The stage starts at rest at its first reference (a record taken after settling).
    x = _run(phi, gamma, u - u[:, :1], 0) + u[:, :1]
    y = (sensor or Sensor()).measure(x, rng)
    return np.arange(n, dtype=np.float64) * plant.te, r, y


def thermal_psd(
    f: Array, kc: float, f0: float, q: float, temperature: float = 295.0, factor: float = 1.0
) -> Array:
    """One-sided PSD (m²/Hz) of a simple harmonic oscillator's thermal motion.

    S(f) = A·f0⁴/((f0² − f²)² + (f·f0/Q)²) with ∫S df = factor·kB·T/kc: ``factor`` is the
    detection's (0.817 for an optical lever calibrated statically, 1 for one mode seen as
    it is).
    """
    msq = factor * BOLTZMANN * temperature / kc
    a = msq * 2.0 / (math.pi * f0 * q)
    return np.asarray(a * f0**4 / ((f0**2 - f**2) ** 2 + (f * f0 / q) ** 2))


def thermal_records(
    kc: float,
    f0: float,
    q: float,
    fs: float,
    n: int,
    batch: int,
    rng: np.random.Generator,
    *,
    background: float = 0.0,
    temperature: float = 295.0,
    factor: float = 1.0,
) -> tuple[Array, Array]:
    """Thermal deflection records (m): the SHO's thermal motion plus a white background.

    Spectrum synthesis: Gaussian Fourier coefficients with the variance of the one-sided PSD
    (``thermal_psd`` plus ``background`` m²/Hz) on the record's frequencies, so the record is
    a stationary Gaussian process with that PSD below fs/2 (periodic over the record).
    Returns t (n, s) and the deflections (batch × n).
    """
    freqs = np.asarray(np.fft.rfftfreq(n, 1.0 / fs), dtype=np.float64)
    s = thermal_psd(freqs, kc, f0, q, temperature, factor) + background
    s[0] = 0.0
    # One-sided PSD S: E|X_k|² = S·fs·n/2 for the unnormalized DFT of a real series.
    sigma = np.sqrt(s * fs * n / 4.0)
    spec = sigma * (
        rng.standard_normal((batch, freqs.size)) + 1j * rng.standard_normal((batch, freqs.size))
    )
    if n % 2 == 0:
        spec[:, -1] = spec[:, -1].real * math.sqrt(2.0)
    x = np.fft.irfft(spec, n, axis=-1)
    return np.arange(n) / fs, x
