"""The nanotranslator N(s) = 1/((τ1·s + 1)(τ2·s + 1)) from a record of its reference and position.

The reference is held between samples (the coupling sends it at Te), so the model is the
exact ZOH discretization (Eq. 19) of K·e^(−s·d)·N(s) with a dead time d of whole samples:

    y = K·N(q)·r(k − d) + c + (the free response of the initial state),

linear in the gain K, the offset c and the two initial-state coefficients once τ1, τ2 and d
are given. τ1 and τ2 (as logarithms: positive, and equally resolved across decades) are
found by variable projection; d by the smallest residual over the delays tried; the fit is
then weighted by the noise's spectrum (``_fit.spectral_fit``) for honest intervals.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from ..models._validate import ValidationError
from ._common import (
    Series,
    Warnings,
    estimate,
    fit_summary,
    log_estimate,
    relative_width,
    used_samples,
)
from ._fit import Z95, separable_fit, spectral_fit
from .options import StageOptions
from .records import column, pick, sampling
from .result import (
    Estimate,
    IdentifiedPlant,
    IdentifiedUncertainty,
    StageEstimates,
    StageResult,
)

__all__ = ["fit_stage", "stage"]

Array = NDArray[np.float64]

#: A nanotranslator's range is under this (m): a record beyond it is in µm or nm given as m.
MAX_RANGE = 0.01
_PREFIX = 5_000
_REL_EQUAL = 1e-5


def _zoh(tau1: float, tau2: float, te: float) -> tuple[list[float], list[float]]:
    """ZOH discretization of 1/((τ1 s + 1)(τ2 s + 1)): numerator and denominator in z⁻¹."""
    p1, p2 = math.exp(-te / tau1), math.exp(-te / tau2)
    if abs(tau1 - tau2) <= _REL_EQUAL * max(tau1, tau2):
        tau = 0.5 * (tau1 + tau2)
        s1 = 1.0 - (1.0 + te / tau) * math.exp(-te / tau)
    else:
        s1 = 1.0 - (tau1 * p1 - tau2 * p2) / (tau1 - tau2)
    b2 = (1.0 - p1) * (1.0 - p2) - s1
    return [0.0, s1, b2], [1.0, -(p1 + p2), p1 * p2]


def _response(te: float) -> Any:
    """η = (ln τ1, ln τ2) ↦ the ZOH transfer function's numerator and poles' exponents."""

    def response(eta: Array) -> tuple[Array, Array]:
        t1, t2 = math.exp(eta[0]), math.exp(eta[1])
        b, _ = _zoh(t1, t2, te)
        return np.array(b), np.array([te / t1, te / t2])

    return response


def _delayed(r: Array, d: int) -> Array:
    if d == 0:
        return r
    out = np.empty_like(r)
    out[:d] = r[0]
    out[d:] = r[:-d]
    return out


def _basis(r: Array, te: float, d: int) -> Any:
    n = r.size
    rd = _delayed(r, d)
    imp = np.zeros(n)
    imp[0] = 1.0

    def basis(eta: Array) -> Array:
        t1, t2 = math.exp(eta[0]), math.exp(eta[1])
        b, a = _zoh(t1, t2, te)
        forced = signal.lfilter(b, a, rd)
        # The free responses die out within tens of the slow time constant: filtered on
        # that stretch only (zero beyond, to rounding).
        span = int(min(n, 60.0 * max(t1, t2) / te + 16))
        h1 = np.zeros(n)
        h2 = np.zeros(n)
        h1[:span] = signal.lfilter([1.0], a, imp[:span])
        h2[:span] = signal.lfilter([0.0, 1.0], a, imp[:span])
        return np.column_stack([forced, np.ones(n), h1, h2])

    return basis


def _rss(basis: Any, eta: Array, y: Array, use: NDArray[np.bool_]) -> float:
    phi = basis(eta)[use]
    beta = np.linalg.lstsq(phi, y[use], rcond=None)[0]
    r = y[use] - phi @ beta
    return float(r @ r)


def fit_stage(t: Any, reference: Any, position: Any, **options: Any) -> tuple[StageResult, Series]:
    """``stage`` and the series its plot shows (measured and predicted position)."""
    opts = StageOptions(**options)
    cols = pick(
        {"t": t, "reference": reference, "position": position}, ("t", "reference", "position")
    )
    tt = column("t", cols["t"])
    n = tt.size
    r = column("reference", cols["reference"], n)
    y = column("position", cols["position"], n)
    te = sampling(tt)
    if float(np.ptp(r)) == 0.0:
        raise ValidationError("reference", f"is constant ({r[0]!r} m): not exciting")
    for name, v in (("reference", r), ("position", y)):
        if float(np.ptp(v)) > MAX_RANGE:
            raise ValidationError(
                name,
                f"spans {np.ptp(v):.4g} m: a nanotranslator's range is under {MAX_RANGE:g} m; "
                "is it in µm or nm rather than m?",
            )
    warnings = Warnings()
    use = used_samples("position", y, warnings)
    duration = te * (n - 1)
    max_d = int(
        min(20, n // 10) if opts.max_delay is None else min(round(opts.max_delay / te), n // 10)
    )
    lo = np.log([te / 50.0, te / 50.0])
    hi = np.log([duration / 4.0, duration / 4.0])
    # Start: the best pair of a log grid (τ1 > τ2: on τ1 = τ2 the fit is symmetric and
    # would stay there) on a prefix, at no delay.
    m = min(n, _PREFIX)
    rp, yp, up = r[:m], y[:m], use[:m]
    grid = np.geomspace(te / 5.0, duration / 20.0, 7)
    pre = _basis(rp, te, 0)
    start = min(
        ((math.log(a), math.log(b)) for i, a in enumerate(grid) for b in grid[:i]),
        key=lambda e: _rss(pre, np.array(e), yp, up),
    )
    eta = np.array(start)
    rss_d: list[float] = []
    etas: list[Array] = []
    resid: list[Array] = []
    for d in range(max_d + 1):
        f = separable_fit(_basis(rp, te, d), eta, yp, use=up, lower=lo, upper=hi, max_iter=8)
        # Judged on the residual's differences: a dead time shows in the steps' fast
        # transients, and differencing takes out the 1/f drift that would mask them.
        dr = np.diff(f.residual)
        rss_d.append(float(dr @ dr))
        etas.append(f.eta)
        resid.append(dr)
        eta = f.eta
        # the residual grows past the true delay: stop 3 delays after the best
        if d - int(np.argmin(rss_d)) >= 3:
            break
    d_best = int(np.argmin(rss_d))
    sigma2 = rss_d[d_best] / max(int(up.sum()) - 6, 1)
    # Coloured residuals carry less information than as many white ones: the variance of
    # a difference of residual sums grows by the AR(1) long-run factor (1 + ρ)/(1 − ρ).
    rb = resid[d_best]
    rho = float(np.clip((rb[1:] @ rb[:-1]) / max(float(rb @ rb), 1e-300), 0.0, 0.99))
    sigma2 *= (1.0 + rho) / (1.0 - rho)
    # The delays the record cannot tell apart: a residual within χ²(1, 95 %) of the best.
    tied = [d for d, v in enumerate(rss_d) if v - rss_d[d_best] <= 3.84 * sigma2]
    m0 = min(n, 100_000)

    wf = spectral_fit(
        _basis(r, te, d_best),
        _response(te),
        _delayed(r, d_best),
        etas[d_best],
        y,
        use=use,
        forced=0,
        leak=True,
        lower=lo,
        upper=hi,
        head=(m0, _basis(r[:m0], te, d_best)),
    )
    cov = wf.covariance
    e1, e2 = float(wf.eta[0]), float(wf.eta[1])
    i1 = wf.beta.size
    s1 = math.sqrt(max(cov[i1, i1], 0.0))
    s2 = math.sqrt(max(cov[i1 + 1, i1 + 1], 0.0))
    if e2 > e1:  # the slow one is τ1
        e1, e2, s1, s2 = e2, e1, s2, s1
    tau1, tau2 = log_estimate(math.exp(e1), s1), log_estimate(math.exp(e2), s2)
    gain = estimate(float(wf.beta[0]), math.sqrt(max(cov[0, 0], 0.0)))
    delay = Estimate(value=d_best * te, low=min(tied) * te, high=max(tied) * te)
    est = StageEstimates(tau1=tau1, tau2=tau2, gain=gain, delay=delay)

    if abs(gain.value - 1.0) > max(0.02, Z95 * (gain.high - gain.low) / (2 * Z95)):
        warnings.add(
            "gain_not_unity",
            f"the static gain is {gain.value:.4g} (interval {gain.low:.4g}-{gain.high:.4g}), "
            "the model's is 1: the sensor's or the reference's calibration differs",
        )
    if min(tied) > 0:
        warnings.add(
            "dead_time",
            f"a dead time of {d_best} sample(s) ({d_best * te:.3g} s) fits better than none: "
            "a delay the tuning's plant does not model",
        )
    if tau2.value < te:
        warnings.add(
            "sampling_slow",
            f"τ2 = {tau2.value:.3g} s is under the sampling period {te:.3g} s: sample the "
            "stage faster than its time constants to resolve them",
        )
    if relative_width(tau1) > 0.5 or relative_width(tau2) > 0.5:
        warnings.add(
            "not_exciting",
            f"the record pins τ1 to ±{100 * relative_width(tau1):.0f} % and τ2 to "
            f"±{100 * relative_width(tau2):.0f} %: use steps held longer than the time "
            "constants, and more of them",
        )
    if tau1.low <= tau2.high:
        warnings.add(
            "tau_close",
            "τ1 and τ2 overlap within their intervals: the record cannot tell the two poles "
            "apart; the intervals of each are then wide",
        )
    fit = fit_summary(y[use], wf)
    result = StageResult(
        kind="stage",
        estimates=est,
        fit=fit,
        warnings=list(warnings),
        plant=IdentifiedPlant(tau1=tau1.value, tau2=tau2.value),
        uncertainty=IdentifiedUncertainty(tau1=tau1.pair(), tau2=tau2.pair()),
    )
    series = Series(tt, y, wf.prediction, "t", "position", "s", "m", used=use)
    return result, series


def stage(t: Any, reference: Any, position: Any, *, max_delay: float | None = None) -> StageResult:
    """Identify the nanotranslator 1/((τ1·s + 1)(τ2·s + 1)) from a record of its steps.

    The reference is taken as held between samples (the coupling's zero-order hold); the
    exact discrete model, with a static gain, an offset and a dead time of whole samples,
    is fitted to the measured position. The gain and the dead time are checked (warnings
    when the gain is not 1 or a delay fits better than none) and reported with their
    intervals. Sample the stage well faster than its time constants (τ2 = 0.57 ms in the
    paper: a 10 kHz record or faster).

    Parameters
    ----------
    t : array_like
        Sample times (s), uniform.
    reference : array_like
        Position reference sent to the stage (m), held over each period.
    position : array_like
        Measured position of the stage (m).
    max_delay : float, optional
        Longest dead time tried (s); None: 20 samples (at most a tenth of the record).

    Returns
    -------
    StageResult
        ``estimates`` tau1 ≥ tau2 (s), gain (dimensionless), delay (s), with 95 % intervals;
        ``fit``; ``warnings``; ``plant`` {tau1, tau2} and ``uncertainty`` {tau1, tau2}.

    Raises
    ------
    ValidationError
        A bad record: the column and the reason.
    """
    result, _ = fit_stage(t, reference, position, max_delay=max_delay)
    return result
