"""The estimator every fit shares: separable least squares, noise-weighted intervals.

A model is linear in some parameters β given the others η (initial states, gains and
offsets are linear; time constants, a frequency and a quality factor are not): the
residual r(η) = y − Φ(η)·β̂(η) with β̂ the linear least-squares solution is minimized over
η alone (variable projection, Golub & Pereyra 1973), by Levenberg-Marquardt with the
Kaufman Jacobian. For time records, ``spectral_fit`` then weighs the fit by a white +
flicker model of the noise in the frequency domain, so that coloured noise (1/f drift,
quantization, a sensor's own dynamics) does not shrink the intervals; Ljung-Box and the
NRMSE describe the fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

__all__ = [
    "Z95",
    "SeparableFit",
    "ljung_box",
    "noise_spectrum",
    "nrmse",
    "separable_fit",
    "spectral_fit",
]

#: The two-sided 95 % standard normal quantile.
Z95 = float(stats.norm.ppf(0.975))

Basis = Callable[[NDArray[np.float64]], NDArray[np.float64]]
Array = NDArray[np.float64]


@dataclass(frozen=True)
class SeparableFit:
    """A converged separable fit.

    Attributes
    ----------
    eta : numpy.ndarray
        The nonlinear parameters (q).
    beta : numpy.ndarray
        The linear parameters (m).
    residual : numpy.ndarray
        y − ŷ on the samples used (n, in the unit of y, divided by the row weights if any).
    prediction : numpy.ndarray
        ŷ on every sample, including those left out of the fit (N).
    jacobian : numpy.ndarray
        ∂ŷ/∂(β, η) on the samples used (n × (m + q)), weighted like the residual.
    iterations : int
        Levenberg-Marquardt steps taken.
    """

    eta: Array
    beta: Array
    residual: Array
    prediction: Array
    jacobian: Array
    iterations: int

    @property
    def params(self) -> Array:
        """(β, η) as one vector, the order of the Jacobian's columns."""
        return np.concatenate([self.beta, self.eta])


def _gram_solve(phi: Array, rhs: Array) -> Array:
    """(ΦᵀΦ)⁻¹·Φᵀ·rhs with column scaling, by the normal equations (m is small, N large)."""
    scale = np.sqrt(np.einsum("ij,ij->j", phi, phi))
    scale[scale == 0.0] = 1.0
    gram = (phi.T @ phi) / np.outer(scale, scale)
    out = np.linalg.lstsq(
        gram, (phi.T @ rhs) / (scale if rhs.ndim == 1 else scale[:, None]), rcond=1e-13
    )[0]
    return np.asarray(out / (scale if rhs.ndim == 1 else scale[:, None]))


def _solve(phi: Array, y: Array) -> Array:
    """Least squares for the linear parameters (normal equations with column scaling)."""
    return _gram_solve(phi, y)


def separable_fit(
    basis: Basis,
    eta0: Array,
    y: Array,
    *,
    use: NDArray[np.bool_] | None = None,
    weights: Array | None = None,
    lower: Array | None = None,
    upper: Array | None = None,
    max_iter: int = 40,
    rtol: float = 1e-10,
    linear: tuple[Basis, Callable[[Array], Array]] | None = None,
) -> SeparableFit:
    """Minimize ‖w·(y − Φ(η)·β)‖² over β (linear) and η (nonlinear).

    ``linear`` = (raw, T) says that ``basis`` is T(raw(η)) with T linear: the derivative
    columns are then T(raw(η + h)·β), one transform each instead of one per column.

    Parameters
    ----------
    basis : callable
        η ↦ Φ(η), the model's columns on every sample (N × m).
    eta0 : numpy.ndarray
        Starting nonlinear parameters (q).
    y : numpy.ndarray
        The measured output on every sample (N).
    use : numpy.ndarray of bool, optional
        The samples that enter the fit (clipped samples are left out); all by default.
    weights : numpy.ndarray, optional
        Row weights w on the samples used (the inverse of each sample's standard deviation).
    lower, upper : numpy.ndarray, optional
        Bounds on η (steps are clipped to them).
    max_iter : int
        Most Levenberg-Marquardt steps.
    rtol : float
        Convergence: relative change of η, or of the residual sum of squares.

    Returns
    -------
    SeparableFit
    """
    eta = np.array(eta0, dtype=np.float64)
    q = eta.size
    lo = np.full(q, -np.inf) if lower is None else np.asarray(lower, dtype=np.float64)
    hi = np.full(q, np.inf) if upper is None else np.asarray(upper, dtype=np.float64)
    sel = None if use is None or bool(np.all(use)) else use
    w = None if weights is None else np.asarray(weights, dtype=np.float64)

    def rows(m: Array) -> Array:
        out = m if sel is None else m[sel]
        if w is not None:
            out = out * (w if out.ndim == 1 else w[:, None])
        return out

    yw = rows(y)

    def evaluate(e: Array) -> tuple[Array, Array, Array, float]:
        phi_all = basis(e)
        phi = rows(phi_all)
        beta = _solve(phi, yw)
        r = yw - phi @ beta
        return phi_all, phi, beta, float(r @ r)

    def columns(e: Array, phi: Array, beta: Array) -> Array:
        """∂(Φβ)/∂η by forward differences (the basis is cheap to evaluate again)."""
        cols = np.empty((phi.shape[0], q))
        base = phi @ beta
        for j in range(q):
            h = 1e-7 * max(abs(e[j]), 1e-3)
            e2 = e.copy()
            e2[j] = e[j] + h if e[j] + h <= hi[j] else e[j] - h
            step = e2[j] - e[j]
            moved = basis(e2) @ beta if linear is None else linear[1](linear[0](e2) @ beta)
            cols[:, j] = (rows(moved) - base) / step
        return cols

    phi_all, phi, beta, rss = evaluate(eta)
    mu = 1e-3
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is returned
        d = columns(eta, phi, beta)
        # Kaufman's Jacobian of the projected residual: (I − P_Φ)·∂(Φβ)/∂η.
        jk = d - phi @ _gram_solve(phi, d)
        r = yw - phi @ beta
        g = jk.T @ r
        h = jk.T @ jk
        improved = False
        for _ in range(12):
            step = np.linalg.solve(h + mu * np.diag(np.maximum(np.diag(h), 1e-300)), g)
            trial = np.clip(eta + step, lo, hi)
            t_all, t_phi, t_beta, t_rss = evaluate(trial)
            if t_rss <= rss:
                improved = True
                change = float(np.max(np.abs(trial - eta) / np.maximum(np.abs(eta), 1e-300)))
                drop = (rss - t_rss) / max(rss, 1e-300)
                eta, phi_all, phi, beta, rss = trial, t_all, t_phi, t_beta, t_rss
                mu = max(mu / 10.0, 1e-12)
                break
            mu *= 10.0
        if not improved or change < rtol or drop < rtol * 1e-3:
            break
    d = columns(eta, phi, beta)
    r = yw - phi @ beta
    return SeparableFit(
        eta=eta,
        beta=beta,
        residual=r,
        prediction=phi_all @ beta,
        jacobian=np.hstack([phi, d]),
        iterations=it,
    )


def noise_spectrum(periodogram: Array, freq: Array, at: Array | None = None) -> Array:
    """A white-plus-flicker noise PSD S(f) = w + c·f^(−α) fitted to a periodogram (Whittle).

    The canonical model of a sensor's noise (white: electronics, quantization; flicker:
    drift), fitted by Whittle's likelihood Σ m·(ln S + P̄/S) on the periodogram averaged in
    about 80 log-spaced bands of m bins each (S is smooth within a band), α in [0, 2.5].
    Returns S on ``at`` (default ``freq``; the periodogram's unit).
    """
    from scipy.optimize import minimize

    k = freq.size
    edges = np.unique(np.geomspace(1, k + 1, 81).astype(np.int64)) - 1
    edges[-1] = k
    counts = np.diff(edges).astype(np.float64)
    csum = np.concatenate([[0.0], np.cumsum(periodogram)])
    pbar = np.maximum((csum[edges[1:]] - csum[edges[:-1]]) / counts, 1e-300)
    lsum = np.concatenate([[0.0], np.cumsum(np.log(freq))])
    lf = (lsum[edges[1:]] - lsum[edges[:-1]]) / counts
    ref = float(np.median(pbar))
    pn = pbar / ref

    def nll(x: Array) -> float:
        a = min(max(x[2], 0.0), 2.5)
        sj = np.exp(x[0]) + np.exp(x[1] - a * lf)
        return float(np.sum(counts * (np.log(sj) + pn / sj))) / float(counts.sum())

    top = float(np.median(pn[pn.size // 2 :]))
    best = None
    for a0 in (0.5, 1.0, 2.0):
        x0 = np.array([math.log(max(top, 1e-300)), math.log(max(top, 1e-300)) + a0 * lf[0], a0])
        r = minimize(nll, x0, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-10})
        if best is None or r.fun < best.fun:
            best = r
    assert best is not None
    x = best.x
    a = min(max(x[2], 0.0), 2.5)
    where = freq if at is None else at
    return np.asarray(ref * (np.exp(x[0]) + np.exp(x[1] - a * np.log(where))))


@dataclass(frozen=True)
class WhitenedFit:
    """A fit weighted by its noise's spectrum (``spectral_fit``).

    Attributes
    ----------
    fit : SeparableFit
        The fit of the weighted problem in the frequency domain (its residuals are the
        normalized ones; its parameters exclude the constant columns, see ``kept``).
    prediction : numpy.ndarray
        The model's output on every sample (N, the unit of y).
    residual : numpy.ndarray
        y − prediction on the samples used (time domain).
    covariance : numpy.ndarray
        Covariance of every linear and nonlinear parameter (β then η, the basis's order;
        rows and columns of a constant column are those of its time-domain offset).
    beta : numpy.ndarray
        The linear parameters, in the basis's order (the constant columns' included).
    """

    fit: SeparableFit
    prediction: Array
    residual: Array
    covariance: Array
    beta: Array

    @property
    def eta(self) -> Array:
        """The nonlinear parameters."""
        return self.fit.eta


def spectral_fit(
    basis: Basis,
    eta0: Array,
    y: Array,
    *,
    use: NDArray[np.bool_],
    lower: Array | None = None,
    upper: Array | None = None,
    taper: float = 0.1,
    head: tuple[int, Basis] | None = None,
) -> WhitenedFit:
    """Output-error fit, then generalized least squares weighted by the noise's spectrum.

    ``head`` = (m, the basis of the first m samples): the output-error fit and the noise
    model on that prefix of a long record (the noise model is a PSD per normalized
    frequency, the same on the whole record), the weighted fit on all of it.

    The output-error fit is unbiased whatever the noise, but with flicker (1/f) noise its
    residuals are so persistent that no time-domain HAC estimate from one record is honest.
    So the residual's periodogram gives a white-plus-flicker noise model
    (``noise_spectrum``), and the fit is redone in the frequency domain: the output and the
    model's columns, tapered (Tukey, times the mask of the samples used: an exact linear map
    of both), are Fourier transformed and weighted by 1/√S(f) (Whittle's weighted least
    squares). The DC bin is dropped (flicker is unbounded there): a constant column's
    coefficient (an offset) is then the mean of what the others leave. The covariance is
    the weighted problem's σ²·(JᵀJ)⁻¹ (see ``_classical_covariance``).
    """
    n = y.size
    # The output-error fit (a start, and the residual the noise model is fitted to) on a
    # prefix of a long record: the noise model is a PSD per normalized frequency, the same
    # on the whole record.
    m0, basis0 = head if head is not None and head[0] < n else (n, basis)
    fit0 = separable_fit(
        basis0, eta0, y[:m0], use=use[:m0], lower=lower, upper=upper, max_iter=20, rtol=1e-8
    )
    phi0 = basis(fit0.eta)
    beta0 = _solve(phi0[use], y[use])
    pred0 = phi0 @ beta0
    const = np.ptp(phi0, axis=0) == 0.0
    keep = ~const
    # Left-out samples take the output-error prediction: holes in the window would spread
    # the flicker's power across the spectrum.
    y = np.where(use, y, pred0)
    win0 = _tukey(m0, taper)
    r = (y[:m0] - pred0[:m0]) * win0
    pxx = np.abs(np.fft.rfft(r)[1:]) ** 2 / float(win0 @ win0)
    freq = np.asarray(np.fft.rfftfreq(n)[1:], dtype=np.float64)
    wk = 1.0 / np.sqrt(
        noise_spectrum(pxx, np.asarray(np.fft.rfftfreq(m0)[1:], dtype=np.float64), freq)
    )
    win = _tukey(n, taper)

    def transform(m: Array) -> Array:
        spec = np.fft.rfft(m * (win if m.ndim == 1 else win[:, None]), axis=0)[1:]
        spec = spec * (wk if m.ndim == 1 else wk[:, None])
        return np.asarray(np.concatenate([spec.real, spec.imag], axis=0))

    def basis_f(e: Array) -> Array:
        return transform(basis(e)[:, keep])

    # From the output-error estimate a few steps reach the optimum to well within its
    # standard error (1e-7 relative).
    def raw(e: Array) -> Array:
        return basis(e)[:, keep]

    fit = separable_fit(
        basis_f,
        fit0.eta,
        transform(y),
        lower=lower,
        upper=upper,
        max_iter=12,
        rtol=1e-7,
        linear=(raw, transform),
    )
    cov_k = _classical_covariance(fit)
    phi = basis(fit.eta)
    beta = np.zeros(phi.shape[1])
    beta[keep] = fit.beta
    rest = y - phi @ beta
    if const.any():
        cols = np.flatnonzero(const)
        beta[cols[0]] = float(np.mean(rest[use])) / float(phi[0, cols[0]])
    prediction = phi @ beta
    # The full covariance in the basis's order (a constant's offset: its mean's variance).
    m, q = phi.shape[1], fit.eta.size
    idx = np.concatenate([np.flatnonzero(keep), m + np.arange(q)])
    cov = np.zeros((m + q, m + q))
    cov[np.ix_(idx, idx)] = cov_k
    for c in np.flatnonzero(const):
        cov[c, c] = float(np.var(rest[use])) / max(int(use.sum()), 1)
    return WhitenedFit(fit, prediction, (y - prediction)[use], cov, beta)


def _classical_covariance(fit: SeparableFit) -> Array:
    """σ²·(JᵀJ)⁻¹ of a weighted fit whose normalized residuals are white (σ² from them).

    In the frequency domain the information sits in a few low bins whose residuals the
    fit itself absorbs (leverage near 1): a heteroscedasticity-robust sandwich estimated
    from those residuals is then far too small, while the noise model's weights make the
    classical form the right one.
    """
    j, r = fit.jacobian, fit.residual
    dof = max(r.size - j.shape[1], 1)
    s2 = float(r @ r) / dof
    scale = np.sqrt(np.einsum("ij,ij->j", j, j))
    scale[scale == 0.0] = 1.0
    js = j / scale
    return np.asarray(s2 * np.linalg.pinv(js.T @ js) / np.outer(scale, scale))


def _tukey(n: int, alpha: float) -> Array:
    """A Tukey taper: raised-cosine ramps over alpha/2 of the record at each end, 1 between."""
    w = np.ones(n)
    m = int(alpha * (n - 1) / 2.0)
    if m > 0:
        ramp = 0.5 * (1.0 - np.cos(np.pi * np.arange(m) / m))
        w[:m] = ramp
        w[n - m :] = ramp[::-1]
    return w


def ljung_box(residual: Array, lags: int = 20) -> float:
    """Ljung-Box p-value of the hypothesis that ``residual`` is white (dimensionless).

    Autocorrelations up to ``lags`` (fewer on short records) from the FFT.
    """
    x = np.asarray(residual, dtype=np.float64) - float(np.mean(residual))
    n = x.size
    h = int(min(lags, max(1, n // 5)))
    v = float(x @ x)
    if n < 10 or v == 0.0:
        return float("nan")
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(x, size)
    acf = np.fft.irfft(f * np.conj(f), size)[1 : h + 1] / v
    k = np.arange(1, h + 1)
    qstat = n * (n + 2) * float(np.sum(acf**2 / (n - k)))
    return float(stats.chi2.sf(qstat, h))


def nrmse(y: Array, residual: Array) -> float:
    """‖y − ŷ‖/‖y − mean(y)‖ (dimensionless; 0 is a perfect fit, 1 the mean's)."""
    dev = np.asarray(y) - float(np.mean(y))
    den = float(np.sqrt(dev @ dev))
    return float(np.sqrt(residual @ residual)) / den if den > 0 else float("nan")
