"""The cantilever's stiffness from its thermal noise (Hutter & Bechhoefer), and Sader's method.

The one-sided PSD of the deflection near the first resonance is a simple harmonic
oscillator on a white background,

    S(f) = A·f0⁴/((f0² − f²)² + (f·f0/Q)²) + B,       ⟨z²⟩ = ∫(S − B) df = A·π·f0·Q/2,

and equipartition gives kc = χ·kB·T/⟨z²⟩ with the detection's factor χ:

- ``optical_lever`` (default): χ = 0.817 (Butt & Jaschke 1995). An optical lever sees the
  slope at the end, converted to a deflection with the static InvOLS (the end-loaded
  shape, slope·L/z = 3/2); the first mode's shape has slope·L/z = 1.377, so it reads its
  deflection 0.918 times too small, and holds 12/α1⁴ = 0.971 of the thermal energy:
  χ = 0.971·0.918²... written exactly, χ = (12/α1⁴)·(2/3·φ1'(L)·L/φ1(L))² = 0.817.
- ``displacement``: the tip's true displacement (interferometer), first mode: χ = 0.971.
- ``none``: a single-mode oscillator (a simulation, or a factor applied elsewhere): χ = 1.

The PSD comes from the deflection record by Welch's method (Hann, 50 % overlap, a segment
long enough to resolve the line: a bin under a tenth of its width f0/Q) or is given. Each
averaged bin is Ŝ ~ S·χ²(ν)/ν; the fit is weighted least squares with weights 1/S from the
model (iterated: unbiased since E Ŝ = S, where weights from the data are not), and the
covariance accounts for ν and the window's correlation of neighbouring bins (or, for a
given PSD, both estimated from the residuals). kc's interval propagates the fit's and the
InvOLS's uncertainty (kc ∝ 1/InvOLS²).

Sader et al. (Rev. Sci. Instrum. 70, 3967, 1999) for a rectangular lever in a fluid:
kc = 0.1906·ρ·b²·L·Q·Γi(Re)·ωf², Re = ρ·ωf·b²/(4η), ωf = 2π·f0, with Γ the hydrodynamic
function of a rectangular beam (the circular cylinder's, corrected by their rational fit
Ω(log10 Re)).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal, special

from ..models._validate import ValidationError
from ._common import Series, Warnings, log_estimate
from ._fit import Z95, ljung_box, nrmse, separable_fit
from .options import CantileverOptions
from .records import clipped, column, sampling
from .result import CantileverEstimates, CantileverResult, Estimate, Fit

__all__ = [
    "BOLTZMANN",
    "DETECTION_FACTORS",
    "cantilever",
    "fit_cantilever",
    "sader_stiffness",
]

Array = NDArray[np.float64]

#: Boltzmann's constant (J/K, exact in the SI since 2019).
BOLTZMANN = 1.380649e-23
#: The first root of 1 + cos α·cosh α = 0 (clamped-free beam, first mode).
ALPHA1 = 1.8751040687119611


def _optical_lever_factor() -> float:
    a = ALPHA1
    sigma = (math.cosh(a) + math.cos(a)) / (math.sinh(a) + math.sin(a))
    phi = math.cosh(a) - math.cos(a) - sigma * (math.sinh(a) - math.sin(a))
    slope = a * (math.sinh(a) + math.sin(a) - sigma * (math.cosh(a) - math.cos(a)))
    return 12.0 / a**4 * (2.0 / 3.0 * slope / phi) ** 2


#: kc·⟨z²⟩/(kB·T) of the first mode by detection scheme (see the module's docstring).
DETECTION_FACTORS = {
    "optical_lever": _optical_lever_factor(),
    "displacement": 12.0 / ALPHA1**4,
    "none": 1.0,
}
#: Thermal deflections are sub-nanometre to nanometres: an rms over this (m) is another unit.
MAX_RMS = 1e-6
#: Peak-to-background ratio under which the line is hard to see (dimensionless).
MIN_SNR = 10.0


# -- Sader ------------------------------------------------------------------------------------
def _omega(re: float) -> complex:
    """Sader's rational fit Ω(τ), τ = log10 Re: Γ_rect = Ω·Γ_circ."""
    t = math.log10(re)
    nr = (0.91324, -0.48274, 0.46842, -0.12886, 0.044055, -0.0035117, 0.00069085)
    dr = (1.0, -0.56964, 0.48690, -0.13444, 0.045155, -0.0035862, 0.00069085)
    ni = (-0.024134, -0.029256, 0.016294, -0.00010961, 0.000064577, -0.000044510)
    di = (1.0, -0.59702, 0.55182, -0.18357, 0.079156, -0.014369, 0.0028361)

    def poly(c: tuple[float, ...]) -> float:
        return sum(ci * t**i for i, ci in enumerate(c))

    return complex(poly(nr) / poly(dr), poly(ni) / poly(di))


def hydrodynamic_rect(re: float) -> complex:
    """Hydrodynamic function Γ(Re) of a rectangular beam (dimensionless), Sader 1998/1999."""
    s = np.sqrt(1j * re)
    circ = 1.0 + 4j * special.kv(1, -1j * s) / (s * special.kv(0, -1j * s))
    return complex(_omega(re) * complex(circ))


def sader_stiffness(
    f0: float, q: float, length: float, width: float, density: float, viscosity: float
) -> float:
    """Sader's stiffness of a rectangular lever (N/m) from f0 (Hz), Q and its plan (m)."""
    w = 2.0 * math.pi * f0
    re = density * w * width**2 / (4.0 * viscosity)
    gi = hydrodynamic_rect(re).imag
    return 0.1906 * density * width**2 * length * q * gi * w**2


def _sader(
    est_f0: Estimate,
    est_q: Estimate,
    se_lf0: float,
    se_lq: float,
    cov_fq: float,
    opts: CantileverOptions,
) -> Estimate | None:
    if opts.length is None or opts.width is None:
        return None
    args = (opts.length, opts.width, opts.fluid_density, opts.fluid_viscosity)
    k = sader_stiffness(est_f0.value, est_q.value, *args)
    h = 1e-4
    k_f = sader_stiffness(est_f0.value * math.exp(h), est_q.value, *args)
    k_b = sader_stiffness(
        est_f0.value,
        est_q.value,
        opts.length,
        opts.width * math.exp(h),
        opts.fluid_density,
        opts.fluid_viscosity,
    )
    d_f = math.log(k_f / k) / h  # ∂ln k/∂ln f0 (2 plus Γi's dependence on Re)
    d_b = math.log(k_b / k) / h
    var = (
        d_f**2 * se_lf0**2
        + se_lq**2
        + 2.0 * d_f * cov_fq
        + (opts.length_error / opts.length) ** 2
        + (d_b * opts.width_error / opts.width) ** 2
    )
    return log_estimate(k, math.sqrt(max(var, 0.0)))


# -- the PSD ----------------------------------------------------------------------------------
def _welch_stats(nperseg: int, n: int) -> tuple[float, float, float]:
    """Welch's (Hann, 50 % overlap) degrees of freedom ν and neighbouring bins' correlations."""
    w = signal.windows.hann(nperseg, sym=False)
    step = nperseg // 2
    k = max(1, (n - nperseg) // step + 1)
    w2 = float(w @ w)
    # correlation of overlapping segments' periodograms (Percival & Walden, Eq. 292b)
    rho = float(w[step:] @ w[:-step]) / w2 if step < nperseg else 0.0
    nu = 2.0 * k / (1.0 + 2.0 * (1.0 - 1.0 / k) * rho**2) if k > 1 else 2.0
    # neighbouring frequencies: |Σ w² e^(−2πi j t/N)|² / (Σ w²)² for white noise
    spec = np.fft.fft(w * w)
    r1 = float(abs(spec[1]) ** 2 / abs(spec[0]) ** 2)
    r2 = float(abs(spec[2]) ** 2 / abs(spec[0]) ** 2)
    return nu, r1, r2


def _sho(f: Array, f0: float, q: float) -> Array:
    return np.asarray(f0**4 / ((f0**2 - f**2) ** 2 + (f * f0 / q) ** 2))


def _guess(f: Array, s: Array) -> tuple[float, float, float, float]:
    """Starting f0 (Hz), Q, A and B (the PSD's unit) from the PSD's peak and its width."""
    m = max(1, s.size // 400) * 2 + 1
    smooth = signal.medfilt(s, m) if s.size > m else s
    lo = max(1, s.size // 100)  # skip the lowest bins (1/f, DC)
    i = lo + int(np.argmax(smooth[lo:]))
    f0 = float(f[i])
    b = float(np.quantile(smooth[lo:], 0.1))
    h = max(float(smooth[i]) - b, 1e-300)
    above = smooth > b + h / 2
    j, k = i, i
    while j > 0 and above[j - 1]:
        j -= 1
    while k < s.size - 1 and above[k + 1]:
        k += 1
    width = max(float(f[k] - f[j]), float(f[1] - f[0]))
    q = max(f0 / width, 0.5)
    return f0, q, h / q**2, max(b, 1e-300)


def _psd_from_record(z: Array, fs: float, invols: float | None) -> tuple[Array, Array, int]:
    """Welch's PSD of the deflection (m²/Hz, or V²/Hz) with a segment that resolves the line."""
    n = z.size
    first = int(min(n, max(256, 2 ** round(math.log2(max(n / 64, 256))))))
    f, s = signal.welch(z, fs, nperseg=first)
    f0, q, _, _ = _guess(f[1:], s[1:])
    line = f0 / q
    want = fs / max(line / 10.0, 1e-300)
    nper = int(min(2 ** math.ceil(math.log2(max(want, 256))), max(256, n // 8)))
    f, s = signal.welch(z, fs, nperseg=nper)
    return f[1:], s[1:], nper


def _pair(first: tuple[str, Any], second: tuple[str, Any], why: str) -> tuple[Array, Array]:
    """Two columns of a record (name, values), the second as long as the first; a missing
    one is named (``why`` the first one is needed)."""
    if first[1] is None:
        raise ValidationError(first[0], f"missing column ({why})")
    if second[1] is None:
        raise ValidationError(second[0], "missing column")
    x = column(*first)
    return x, column(*second, x.size)


def fit_cantilever(
    t: Any = None,
    deflection: Any = None,
    f: Any = None,
    psd: Any = None,
    **options: Any,
) -> tuple[CantileverResult, Series]:
    """``cantilever`` and the series its plot shows (the PSD and its fit)."""
    opts = CantileverOptions(**options)
    warnings = Warnings()
    given_t = t is not None or deflection is not None
    given_f = f is not None or psd is not None
    if given_t == given_f:
        raise ValidationError(
            "deflection",
            "give either t and deflection (a time record) or f and psd (a PSD), not "
            + ("both" if given_t else "neither"),
        )
    nper = 0
    if given_t:
        tt, z = _pair(("t", t), ("deflection", deflection), "a deflection record needs its times")
        te = sampling(tt, minimum=1024)
        rms = float(np.std(z)) * (opts.invols or 1.0)
        if rms > MAX_RMS:
            raise ValidationError(
                "deflection",
                f"has an rms of {rms:.3g} m: thermal motion is sub-nanometre to nanometres; is "
                "it in nm rather than m, or in V (then give invols)?",
            )
        if rms == 0.0:
            raise ValidationError("deflection", "is constant: no thermal noise to fit")
        rail = clipped("deflection", z)
        if rail.any():
            warnings.add(
                "clipped",
                f"{int(rail.sum())} samples of the deflection are at a rail: the detector "
                "saturated, which distorts the PSD",
            )
        ff, ss, nper = _psd_from_record(z - float(np.mean(z)), 1.0 / te, opts.invols)
        nu, r1, r2 = _welch_stats(nper, z.size)
    else:
        ff, ss = _pair(("f", f), ("psd", psd), "a PSD needs its frequencies")
        if ff.size < 32:
            raise ValidationError("f", f"too short: {ff.size} bins, at least 32 needed")
        step = np.diff(ff)
        if (step <= 0).any():
            k = int(np.argmax(step <= 0)) + 1
            raise ValidationError(
                "f", f"must be strictly increasing: row {k} ({ff[k]!r} Hz) follows {ff[k - 1]!r}"
            )
        if (ss < 0).any():
            k = int(np.argmax(ss < 0))
            raise ValidationError("psd", f"must be >= 0 (a power density): row {k} is {ss[k]!r}")
        keep = ff > 0
        ff, ss = ff[keep], ss[keep]
        if float(np.ptp(ss)) == 0.0:
            raise ValidationError("psd", "is flat: no resonance to fit")
        nu = r1 = r2 = float("nan")

    f0_0, q_0, a_0, b_0 = _guess(ff, ss)
    line = f0_0 / q_0
    half = max(25.0 * line, 0.5 * f0_0)
    f_lo = opts.f_min if opts.f_min is not None else max(f0_0 - half, float(ff[0]))
    f_hi = opts.f_max if opts.f_max is not None else min(f0_0 + half, float(ff[-1]))
    band = (ff >= f_lo) & (ff <= f_hi)
    if int(band.sum()) < 16:
        raise ValidationError(
            "f_min" if opts.f_min is not None else "f",
            f"the fitted band {f_lo:.4g}-{f_hi:.4g} Hz holds {int(band.sum())} bins, at "
            "least 16 needed",
        )
    fb, sb = ff[band], ss[band]

    def basis(eta: Array) -> Array:
        return np.column_stack([_sho(fb, math.exp(eta[0]), math.exp(eta[1])), np.ones(fb.size)])

    eta = np.array([math.log(f0_0), math.log(q_0)])
    lo = np.array([math.log(fb[0]), math.log(0.05)])
    hi = np.array([math.log(fb[-1]), math.log(1e5)])
    model = a_0 * _sho(fb, f0_0, q_0) + b_0
    fit = None
    for _ in range(5):  # IRLS: weights 1/S from the model of the previous pass
        w = 1.0 / np.maximum(model, 1e-300)
        fit = separable_fit(basis, eta, sb, weights=w, lower=lo, upper=hi)
        eta = fit.eta
        model = basis(eta) @ fit.beta
    assert fit is not None
    a, b = float(fit.beta[0]), float(fit.beta[1])
    if not a > 0:
        raise ValidationError(
            "psd" if not given_t else "deflection",
            "no resonance above the background in the fitted band",
        )
    e = fit.residual  # (Ŝ − S)/S on the band
    j = fit.jacobian
    scale = np.sqrt(np.einsum("ij,ij->j", j, j))
    scale[scale == 0.0] = 1.0
    js = j / scale
    bread = np.linalg.pinv(js.T @ js)
    if not math.isfinite(nu):  # a given PSD: its statistics from the residuals
        var = float(e @ e) / max(e.size - 4, 1)
        den = float(e @ e)
        r1 = float(np.clip((e[1:] @ e[:-1]) / den, 0.0, 0.95)) if den > 0 else 0.0
        r2 = float(np.clip((e[2:] @ e[:-2]) / den, 0.0, 0.95)) if den > 0 else 0.0
        rho1, rho2 = r1, r2
    else:
        var = 2.0 / nu  # var(Ŝ/S) of a χ²(ν)/ν bin
        rho1, rho2 = r1, r2
    meat = js.T @ js + rho1 * (js[1:].T @ js[:-1] + js[:-1].T @ js[1:])
    meat += rho2 * (js[2:].T @ js[:-2] + js[:-2].T @ js[2:])
    cov = var * (bread @ meat @ bread) / np.outer(scale, scale)
    f0, q = math.exp(eta[0]), math.exp(eta[1])
    # ln⟨z²⟩ = ln A + ln f0 + ln Q + const: its gradient in (A, B, ln f0, ln Q)
    g = np.array([1.0 / a, 0.0, 1.0, 1.0])
    var_log = float(g @ cov @ g)
    invols = opts.invols or 1.0
    if opts.invols is not None:
        var_log += (2.0 * opts.invols_error / opts.invols) ** 2
    msq = a * math.pi * f0 * q / 2.0 * invols**2
    chi = DETECTION_FACTORS[opts.detection]
    kc_value = chi * BOLTZMANN * opts.temperature / msq
    kc = log_estimate(kc_value, math.sqrt(max(var_log, 0.0)))
    se_lf0, se_lq = math.sqrt(max(cov[2, 2], 0.0)), math.sqrt(max(cov[3, 3], 0.0))
    est_f0 = log_estimate(f0, se_lf0)
    est_q = log_estimate(q, se_lq)
    se_b = math.sqrt(max(cov[1, 1], 0.0))
    background = Estimate(
        value=b * invols**2, low=(b - Z95 * se_b) * invols**2, high=(b + Z95 * se_b) * invols**2
    )
    sader = _sader(est_f0, est_q, se_lf0, se_lq, float(cov[2, 3]), opts)

    snr = a * q * q / b if b > 0 else math.inf
    if snr < MIN_SNR:
        warnings.add(
            "low_snr",
            f"the peak is {snr:.3g} times the background (under {MIN_SNR:g}): kc is poorly "
            "determined; average longer or lower the detector's noise",
        )
    if given_t and fb.size and f0 > 0.4 / te:
        warnings.add(
            "aliasing_risk",
            f"f0 = {f0:.4g} Hz is close to the Nyquist frequency {0.5 / te:.4g} Hz: sample at "
            "least 4 times faster than the resonance",
        )
    if given_t and (fb[1] - fb[0]) > f0 / q / 4.0:
        warnings.add(
            "resolution",
            f"the PSD's bins ({fb[1] - fb[0]:.3g} Hz) are coarse for the line's width "
            f"({f0 / q:.3g} Hz): a longer record would resolve it",
        )
    if sader is not None:
        if sader.high < kc.low or sader.low > kc.high:
            warnings.add(
                "methods_disagree",
                f"thermal kc {kc.value:.4g} N/m ({kc.low:.4g}-{kc.high:.4g}) and Sader's "
                f"{sader.value:.4g} N/m ({sader.low:.4g}-{sader.high:.4g}) disagree beyond "
                "their intervals: check the InvOLS, the plan dimensions and the detection",
            )
        if q < 5.0:
            warnings.add("sader_low_q", f"Q = {q:.3g}: Sader's method assumes Q >> 1")
        if opts.length is not None and opts.width is not None and opts.length < 3 * opts.width:
            warnings.add("sader_aspect", "Sader's rectangular model assumes length > 3 widths")

    p = ljung_box(e[::3])  # every third bin: Hann's leakage correlates neighbours
    summary = Fit(
        nrmse=nrmse(sb, (sb - model)),
        whiteness_p=None if not math.isfinite(p) else p,
        samples=int(fb.size),
        iterations=fit.iterations,
    )
    est = CantileverEstimates(kc=kc, f0=est_f0, q=est_q, kc_sader=sader, background=background)
    result = CantileverResult(
        kind="cantilever", estimates=est, fit=summary, warnings=list(warnings), kc=kc
    )
    used = band
    series = Series(
        ff,
        ss * invols**2,
        (a * _sho(ff, f0, q) + b) * invols**2,
        "f",
        "psd",
        "Hz",
        "m²/Hz",
        used=used,
        extra={"f0": f0, "q": q, "background": b * invols**2, "segment": nper},
    )
    return result, series


#: The options ``cantilever`` takes as keywords, in order: CantileverOptions' fields.
_OPTIONS = tuple(f.name for f in dataclasses.fields(CantileverOptions))


def cantilever(
    t: Any = None,
    deflection: Any = None,
    f: Any = None,
    psd: Any = None,
    *,
    temperature: float = 295.0,
    invols: float | None = None,
    invols_error: float = 0.0,
    detection: str = "optical_lever",
    length: float | None = None,
    width: float | None = None,
    length_error: float = 0.0,
    width_error: float = 0.0,
    fluid_density: float = 1.18,
    fluid_viscosity: float = 1.83e-5,
    f_min: float | None = None,
    f_max: float | None = None,
) -> CantileverResult:
    """Calibrate a cantilever from its thermal noise: kc with its interval, f0 and Q.

    The first resonance of the deflection's one-sided PSD is fitted as a simple harmonic
    oscillator on a white background (weighted least squares with the statistics of
    averaged periodograms), and equipartition with the detection's correction gives kc
    (see the module ``bilatune.identify.cantilever`` for the factors: 0.817 for an optical
    lever, Butt & Jaschke 1995). With the plan dimensions, Sader's method gives a second
    estimate and a warning when the two disagree beyond their intervals.

    Parameters
    ----------
    t, deflection : array_like
        A thermal record: times (s, uniform) and the deflection (m; V with ``invols``).
    f, psd : array_like
        Or a one-sided PSD: frequencies (Hz, increasing) and the PSD (m²/Hz; V²/Hz with
        ``invols``).
    temperature : float
        Temperature (K).
    invols : float, optional
        Inverse optical lever sensitivity (m/V) when the deflection is in V.
    invols_error : float
        Its standard uncertainty (m/V), propagated into kc (kc ∝ 1/InvOLS²).
    detection : {"optical_lever", "displacement", "none"}
        How the deflection was measured: the correction factor 0.817, 0.971 or 1.
    length, width : float, optional
        Plan dimensions of a rectangular lever (m), for Sader's method.
    length_error, width_error : float
        Their standard uncertainties (m).
    fluid_density, fluid_viscosity : float
        The fluid (kg/m³, Pa·s); the defaults are air at 295 K and 1 atm.
    f_min, f_max : float, optional
        The fitted band (Hz); None: chosen around the resonance.

    Returns
    -------
    CantileverResult
        ``estimates`` kc (N/m), f0 (Hz), q, background (m²/Hz), kc_sader (N/m or None);
        ``kc`` with its 95 % interval; ``fit``; ``warnings``.

    Raises
    ------
    ValidationError
        A bad record or PSD: the column and the reason.
    """
    # The keywords are CantileverOptions' fields (a test holds them equal), passed on by name.
    given = locals()
    options = {name: given[name] for name in _OPTIONS}
    result, _ = fit_cantilever(t, deflection, f, psd, **options)
    return result
