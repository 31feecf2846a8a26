"""The haptic master V(s) = 1/(Mv·s + Bv) from a record of its force and motion.

Under a zero-order hold the model is exactly discrete (Eq. 18): with λ = Bv/Mv,
p = e^(−λ·Te), a = (1 − p)/λ and b = (Te − a)/λ,

    v(k+1) = p·v(k) + a/Mv·F(k),        x(k+1) = x(k) + a·v(k) + b/Mv·F(k),

so v = p^k·v0 + G/Mv and x = x0 + v0·(1 − p^k)/λ + S/Mv with G, S the force filtered once
and summed: linear in (x0, v0, 1/Mv) once λ is given. The fit is an output-error fit (the
model simulated from the force against the measured position or velocity), unbiased under
measurement noise of any colour; λ is found by variable projection (``_fit``), then the
fit is weighted by the noise's spectrum on the record's DFT (``_fit.spectral_fit``), whose
covariance gives the intervals through the exact map (Mv, Bv) = (1/μ, λ/μ) by the delta
method. a and b are
written with expm1 so that λ → 0 (no friction) is a limit of the model, not a division by
zero.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ..models._validate import ValidationError
from ._common import Series, Warnings, estimate, fit_summary, relative_width, used_samples
from ._fit import spectral_fit
from .options import MasterOptions
from .records import column, pick, sampling
from .result import IdentifiedPlant, IdentifiedUncertainty, MasterEstimates, MasterResult

__all__ = ["fit_master", "master"]

Array = NDArray[np.float64]

#: A haptic device's workspace and speeds are under these (m, m/s, N): a record beyond them
#: is in another unit (µm or mm given as m, mN as N).
MAX_RANGE = 2.0
MAX_SPEED = 20.0
MAX_FORCE = 500.0
#: Samples of the prefix on which the starting λ is searched (count).
_GRID_SAMPLES = 20_000
#: Samples of the prefix on which the output-error fit and the noise model are made (count).
_HEAD_SAMPLES = 100_000


def _phi1(x: Array | float) -> Array:
    """(1 − e^(−x))/x, 1 at x = 0 (dimensionless)."""
    x = np.asarray(x, dtype=np.float64)
    small = np.abs(x) < 1e-8
    safe = np.where(small, 1.0, x)
    return np.where(small, 1.0 - x / 2.0, -np.expm1(-safe) / safe)


def _coefficients(lam: float, te: float) -> tuple[float, float, float]:
    """p = e^(−λTe) (dimensionless), a = (1 − p)/λ (s), b = (Te − a)/λ (s²)."""
    x = lam * te
    p = math.exp(-x)
    a = te * float(_phi1(x))
    b = te * te * (0.5 - x / 6.0 + x * x / 24.0) if abs(x) < 1e-3 else (te - a) / lam
    return p, a, b


def _basis(force: Array, te: float, velocity: bool) -> Any:
    n = force.size
    k = np.arange(n, dtype=np.float64)

    def basis(eta: Array) -> Array:
        lam = float(eta[0])
        p, a, b = _coefficients(lam, te)
        # Columns written in place, column-major (each contiguous for the filters and FFTs).
        out = np.empty((n, 2 if velocity else 3), order="F")
        g = signal.lfilter([0.0, a], [1.0, -p], force)
        if velocity:
            np.exp(-lam * te * k, out=out[:, 0])
            out[:, 1] = g
            return out
        out[:, 0] = 1.0
        if abs(lam) * te > 1e-12:  # (1 − p^k)/λ, k·Te at λ = 0
            np.multiply(k, -lam * te, out=out[:, 1])
            np.expm1(out[:, 1], out=out[:, 1])
            out[:, 1] /= -lam
        else:
            np.multiply(k, te, out=out[:, 1])
        g *= a
        g += b * force
        out[0, 2] = 0.0
        np.cumsum(g[:-1], out=out[1:, 2])
        return out

    return basis


def _response(te: float, velocity: bool) -> Any:
    """η = (λ,) ↦ the ZOH transfer function from the force to the output over μ = 1/Mv.

    v(k+1) = p·v(k) + μ·a·F(k) and x(k+1) = x(k) + a·v(k) + μ·b·F(k), so
    V/F = μ·a·z⁻¹/(1 − p·z⁻¹) and X/F = μ·z⁻¹·(b + (a² − b·p)·z⁻¹)/((1 − z⁻¹)(1 − p·z⁻¹)).
    """

    def response(eta: Array) -> tuple[Array, Array]:
        lam = float(eta[0])
        p, a, b = _coefficients(lam, te)
        if velocity:
            return np.array([0.0, a]), np.array([lam * te])
        return np.array([0.0, b, a * a - b * p]), np.array([0.0, lam * te])

    return response


def _force_saturated(force: Array, limit: float | None) -> float:
    """Fraction of the samples at the force's rails (dimensionless)."""
    if limit is not None:
        return float(np.mean(np.abs(force) >= limit * (1.0 - 1e-9)))
    levels, counts = np.unique(force[: 1 << 17], return_counts=True)
    if levels.size <= 16:  # a binary or few-level excitation lives at its extremes
        return 0.0
    # A rail holds the force far longer than the record holds any of its other values.
    typical = float(np.median(counts)) * force.size / min(force.size, 1 << 17)
    n_hi = int(np.count_nonzero(force == force.max()))
    n_lo = int(np.count_nonzero(force == force.min()))
    at = n_hi + n_lo
    rail = min(n_hi, n_lo) > 5 * typical or max(n_hi, n_lo) > 10 * typical
    return float(at / force.size) if rail and at >= max(3, 0.002 * force.size) else 0.0


def _resolution(y: Array) -> float:
    """The smallest step between the record's distinct values (its quantum, same unit)."""
    levels = np.unique(y[: 1 << 17])  # a prefix holds the quantum (a full sort costs)
    if levels.size < 2:
        return 0.0
    steps = np.diff(levels)
    tiny = 1e-9 * max(abs(levels[0]), abs(levels[-1]), 1e-300)
    steps = steps[steps > tiny]
    return float(steps.min()) if steps.size else 0.0


def _high_band_share(residual: Array) -> float:
    """Share of the residual's power in the top fifth of the band below Nyquist."""
    if residual.size < 64:
        return 0.0
    # a prefix is plenty for a share of power (Welch over 1e6 samples costs a second)
    head = residual[: 1 << 16]
    f, pxx = signal.welch(head, nperseg=min(256, head.size))
    tot = float(pxx.sum())
    return float(pxx[f >= 0.4].sum() / tot) if tot > 0 else 0.0


def fit_master(
    t: Any,
    force: Any,
    position: Any = None,
    velocity: Any = None,
    **options: Any,
) -> tuple[MasterResult, Series]:
    """``master`` and the series its plot shows (measured and predicted output)."""
    opts = MasterOptions(**options)
    cols = pick(
        {"t": t, "force": force, "position": position, "velocity": velocity},
        ("t", "force"),
        ("position", "velocity"),
    )
    tt = column("t", cols["t"])
    n = tt.size
    ff = column("force", cols["force"], n)
    out_name = "position" if "position" in cols else "velocity"
    y = column(out_name, cols[out_name], n)
    te = sampling(tt)
    if float(np.ptp(ff)) == 0.0:
        raise ValidationError("force", f"is constant ({ff[0]!r} N): not exciting, nothing to fit")
    if float(np.max(np.abs(ff))) > MAX_FORCE:
        raise ValidationError(
            "force",
            f"reaches {np.max(np.abs(ff)):.4g} N: a haptic device gives under {MAX_FORCE:g} N; "
            "is the force in mN rather than N?",
        )
    if out_name == "position" and float(np.ptp(y)) > MAX_RANGE:
        raise ValidationError(
            "position",
            f"spans {np.ptp(y):.4g} m: a haptic device's workspace is under {MAX_RANGE:g} m; "
            "is the position in µm or mm rather than m?",
        )
    if out_name == "velocity" and float(np.max(np.abs(y))) > MAX_SPEED:
        raise ValidationError(
            "velocity",
            f"reaches {np.max(np.abs(y)):.4g} m/s: a hand moves under {MAX_SPEED:g} m/s; is the "
            "velocity in mm/s or µm/s rather than m/s?",
        )
    warnings = Warnings()
    use = used_samples(out_name, y, warnings)
    sat = _force_saturated(ff, opts.force_limit)
    if sat > 0.01:
        warnings.add(
            "force_saturated",
            f"{100 * sat:.1f} % of the force samples are at its limits: if the device "
            "saturated, the force it applied is not the one recorded; lower the excitation",
        )

    velocity_out = out_name == "velocity"
    basis = _basis(ff, te, velocity_out)
    duration = te * (n - 1)
    lo, hi = -1.0 / duration, 0.5 / te
    # Starting λ: the best of a log grid, on a prefix (the residual is smooth in λ).
    m = min(n, _GRID_SAMPLES)
    pre = _basis(ff[:m], te, velocity_out)
    grid = np.concatenate([[0.0], np.geomspace(0.05 / duration, 0.2 / te, 24)])
    best, best_rss = 0.0, math.inf
    for lam in grid:
        phi = pre(np.array([lam]))[use[:m]]
        beta = np.linalg.lstsq(phi, y[:m][use[:m]], rcond=None)[0]
        r = y[:m][use[:m]] - phi @ beta
        rss = float(r @ r)
        if rss < best_rss:
            best, best_rss = float(lam), rss
    m0 = min(n, _HEAD_SAMPLES)
    wf = spectral_fit(
        basis,
        _response(te, velocity_out),
        ff,
        np.array([best]),
        y,
        use=use,
        forced=1 if velocity_out else 2,
        leak=velocity_out,
        lower=np.array([lo]),
        upper=np.array([hi]),
        head=(m0, _basis(ff[:m0], te, velocity_out)),
    )
    cov = wf.covariance
    mu, lam = float(wf.beta[0]), float(wf.eta[0])
    i_mu, i_lam = 0, wf.beta.size
    if not mu > 0:
        raise ValidationError(
            "force",
            "the record's motion does not follow its force (the fitted mass is not positive): "
            "check the sign convention of the force and the position",
        )
    mv, bv = 1.0 / mu, lam / mu
    g_mv = np.zeros(cov.shape[0])
    g_mv[i_mu] = -1.0 / mu**2
    g_bv = np.zeros(cov.shape[0])
    g_bv[i_mu], g_bv[i_lam] = -lam / mu**2, 1.0 / mu
    se_mv = math.sqrt(max(float(g_mv @ cov @ g_mv), 0.0))
    se_bv = math.sqrt(max(float(g_bv @ cov @ g_bv), 0.0))
    est = MasterEstimates(mv=estimate(mv, se_mv), bv=estimate(bv, se_bv))

    rw_mv, rw_bv = relative_width(est.mv), relative_width(est.bv)
    if rw_mv > 0.2 or rw_bv > 0.5:
        warnings.add(
            "not_exciting",
            f"the record pins Mv to ±{100 * rw_mv:.0f} % and Bv to ±{100 * rw_bv:.0f} %: "
            f"excite longer and lower (Bv shows below Bv/Mv ≈ {max(lam, 1e-12):.3g} rad/s, "
            "Mv above it)",
        )
    quantum = _resolution(y)
    rms = float(np.sqrt(np.mean(wf.residual**2)))
    if quantum > 0 and quantum / math.sqrt(12.0) > 0.5 * rms:
        unit = "m" if out_name == "position" else "m/s"
        warnings.add(
            "quantization",
            f"the {out_name}'s resolution ({quantum:.3g} {unit}) dominates the residual "
            f"({rms:.3g} {unit} rms): a larger motion, or a finer encoder, would pin the "
            "parameters better",
        )
    if _high_band_share(wf.residual) > 0.5:
        warnings.add(
            "aliasing_risk",
            "the residual's power lies near the Nyquist frequency: dynamics faster than the "
            "sampling (a structural mode, the hand) alias into the record; sample faster or "
            "low-pass the sensor",
        )
    if bv <= 0:
        warnings.add(
            "bv_not_positive",
            f"the fitted Bv is {bv:.3g} N·s/m (friction too small for this record to see): "
            "the plant keeps the tuning's default Bv",
        )
    plant = IdentifiedPlant(mv=mv, bv=bv if bv > 0 else None, te=te)
    bv_low = est.bv.low if est.bv.low > 0 else min(1e-6 * est.bv.high, 1e-9)
    unc = IdentifiedUncertainty(
        mv=[max(est.mv.low, 1e-12), est.mv.high],
        bv=[bv_low, est.bv.high] if est.bv.high > 0 else None,
    )
    result = MasterResult(
        kind="master",
        estimates=est,
        fit=fit_summary(y[use], wf),
        warnings=list(warnings),
        plant=plant,
        uncertainty=unc,
    )
    unit = "m" if out_name == "position" else "m/s"
    series = Series(tt, y, wf.prediction, "t", out_name, "s", unit, used=use)
    return result, series


def master(
    t: Any,
    force: Any,
    position: Any = None,
    velocity: Any = None,
    *,
    force_limit: float | None = None,
) -> MasterResult:
    """Identify the haptic master V(s) = 1/(Mv·s + Bv) from a record at its sampling period.

    The force is taken as held between samples (zero-order hold): the exact discrete model
    is fitted to the measured position (or velocity) by output-error least squares, so the
    estimates are unbiased under measurement noise of any colour (sensor noise, encoder
    quantization, 1/f drift); the fit is then weighted by a white + flicker model of the
    noise's spectrum, so that the 95 % intervals stay honest when the noise is coloured. A
    free-motion record (a force step or chirp with the hand off) is the usual input.

    Parameters
    ----------
    t : array_like
        Sample times (s), uniform: the sampling period is the plant's Te.
    force : array_like
        Force command (N), held over each period.
    position, velocity : array_like
        The handle's position (m) or its velocity (m/s): exactly one.
    force_limit : float, optional
        The device's force limit (N): samples at it are counted as saturated.

    Returns
    -------
    MasterResult
        ``estimates`` mv (kg), bv (N·s/m) with 95 % intervals; ``fit`` (NRMSE, Ljung-Box
        p-value, samples); ``warnings``; ``plant`` {mv, bv, te} and ``uncertainty``
        {mv, bv} as a tuning takes them.

    Raises
    ------
    ValidationError
        A bad record: the column and the reason (too short, non-uniform or non-increasing
        t, NaN or inf, a constant force, a unit its magnitude gives away, over 20 % clipped).

    Examples
    --------
    >>> import numpy as np
    >>> from bilatune import identify
    >>> t = np.arange(2000) * 0.005
    >>> f = 0.05 * np.sign(np.sin(2 * np.pi * 0.3 * t))
    >>> # r = identify.master(t, f, position=x)   # x: the measured position (m)
    """
    result, _ = fit_master(t, force, position, velocity, force_limit=force_limit)
    return result
