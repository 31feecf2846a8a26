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
    columns : numpy.ndarray
        Φ(η) on the samples used (n × m), weighted like the residual.
    derivatives : numpy.ndarray
        ∂(Φβ)/∂η on the samples used (n × q), weighted like the residual.
    iterations : int
        Levenberg-Marquardt steps taken.
    """

    eta: Array
    beta: Array
    residual: Array
    columns: Array
    derivatives: Array
    iterations: int

    @property
    def params(self) -> Array:
        """(β, η) as one vector, the order of the Jacobian's columns."""
        return np.concatenate([self.beta, self.eta])

    @property
    def jacobian(self) -> Array:
        """∂ŷ/∂(β, η) on the samples used (n × (m + q)), weighted like the residual."""
        return np.hstack([self.columns, self.derivatives])

    def gram(self) -> Array:
        """JᵀJ of the Jacobian, block by block (no copy of a long Jacobian)."""
        a, d = self.columns, self.derivatives
        ad = a.T @ d
        return np.block([[a.T @ a, ad], [ad.T, d.T @ d]])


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
    se_tol: float | None = None,
    derivative: Callable[[Array, Array], Array] | None = None,
) -> SeparableFit:
    """Minimize ‖w·(y − Φ(η)·β)‖² over β (linear) and η (nonlinear).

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
    se_tol : float, optional
        Convergence also when the step asked for is under ``se_tol`` standard errors of
        every η (σ²·(JᵀJ)⁻¹ of the projected problem, σ² from the residual): nearer the
        optimum than that, the data do not tell the difference.
    derivative : callable, optional
        (η, β) ↦ ∂(Φ(η)·β)/∂η on every sample (N × q); by default forward differences of
        the basis.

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

    def evaluate(e: Array) -> tuple[Array, Array, float]:
        phi = rows(basis(e))
        beta = _solve(phi, yw)
        r = yw - phi @ beta
        return phi, beta, float(r @ r)

    def columns(e: Array, phi: Array, beta: Array) -> Array:
        """∂(Φβ)/∂η by forward differences (the basis is cheap to evaluate again)."""
        if derivative is not None:
            return rows(derivative(e, beta))
        cols = np.empty((phi.shape[0], q))
        base = phi @ beta
        for j in range(q):
            h = 1e-7 * max(abs(e[j]), 1e-3)
            e2 = e.copy()
            e2[j] = e[j] + h if e[j] + h <= hi[j] else e[j] - h
            step = e2[j] - e[j]
            cols[:, j] = (rows(basis(e2) @ beta) - base) / step
        return cols

    phi, beta, rss = evaluate(eta)
    d = columns(eta, phi, beta)
    mu = 1e-3
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is returned
        # Kaufman's Jacobian of the projected residual: (I − P_Φ)·∂(Φβ)/∂η.
        jk = d - phi @ _gram_solve(phi, d)
        r = yw - phi @ beta
        g = jk.T @ r
        h = jk.T @ jk
        del jk, r  # long: not held through the trials
        improved = converged = False
        if se_tol is not None:
            s2 = rss / max(yw.size - phi.shape[1] - q, 1)
            se = np.sqrt(np.maximum(s2 * np.diag(np.linalg.pinv(h)), 0.0))
        for _ in range(12):
            step = np.linalg.solve(h + mu * np.diag(np.maximum(np.diag(h), 1e-300)), g)
            trial = np.clip(eta + step, lo, hi)
            # The step asked for is below the tolerance: converged (trying it would only
            # compare rounding errors, or move well within the estimate's uncertainty).
            moved = np.abs(trial - eta)
            if np.all(moved <= rtol * np.abs(eta)) or (
                se_tol is not None and np.all(moved <= se_tol * se)
            ):
                converged = True
                break
            t_phi, t_beta, t_rss = evaluate(trial)
            if t_rss <= rss:
                improved = True
                change = float(np.max(np.abs(trial - eta) / np.maximum(np.abs(eta), 1e-300)))
                drop = (rss - t_rss) / max(rss, 1e-300)
                eta, phi, beta, rss = trial, t_phi, t_beta, t_rss
                mu = max(mu / 10.0, 1e-12)
                break
            mu *= 10.0
        if converged or not improved:
            break
        d = columns(eta, phi, beta)
        if change < rtol or drop < rtol * 1e-3:
            break
    return SeparableFit(
        eta=eta, beta=beta, residual=yw - phi @ beta, columns=phi, derivatives=d, iterations=it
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
    eta : numpy.ndarray
        The nonlinear parameters.
    beta : numpy.ndarray
        The frequency domain's linear parameters: the input's gain first, then the
        transient's coefficients (and the leakage's).
    covariance : numpy.ndarray
        Covariance of (``beta``, ``eta``).
    normalized : numpy.ndarray
        The weighted fit's residuals (each bin's real and imaginary parts over √S(f)).
    iterations : int
        Levenberg-Marquardt steps of the weighted fit.
    prediction : numpy.ndarray
        The model's output on every sample (N, the unit of y).
    residual : numpy.ndarray
        y − prediction on the samples used (time domain).
    """

    eta: Array
    beta: Array
    covariance: Array
    normalized: Array
    iterations: int
    prediction: Array
    residual: Array


#: η ↦ (b, s): the model's transfer function from the input to the output,
#: B(z⁻¹)/Π(1 − e^(−s_i)·z⁻¹) with B = b[0] + b[1]·z⁻¹ + ...; the poles as their exponents
#: s_i (p_i = e^(−s_i), s_i = Te/τ_i), so that each factor is exact where it is small.
Response = Callable[[Array], tuple[Array, Array]]


def spectral_fit(
    basis: Basis,
    response: Response,
    u: Array,
    eta0: Array,
    y: Array,
    *,
    use: NDArray[np.bool_],
    forced: int,
    leak: bool,
    lower: Array | None = None,
    upper: Array | None = None,
    head: tuple[int, Basis] | None = None,
) -> WhitenedFit:
    """Output-error fit, then generalized least squares weighted by the noise's spectrum.

    The model is y = B(q⁻¹)/A(q⁻¹)·u + (the free response) + an offset, with B and A from
    ``response(η)`` (see ``Response``); ``basis`` is the same model's columns in time
    (column ``forced`` the response to u, the others the free response and the offset),
    used for the start and the prediction. ``head`` = (m, the basis of the first m
    samples): the output-error start on that prefix of a long record.

    The output-error fit is unbiased whatever the noise, but with flicker (1/f) noise its
    residuals are so persistent that no time-domain HAC estimate from one record is honest.
    So the fit is redone in the frequency domain, on the record's DFT (taken once): for a
    linear recursion the DFT of a finite record obeys exactly
    A(ζ)·Y(k) = B(ζ)·U(k) + I(ζ), ζ = e^(−2πik/N), with I a polynomial of degree below the
    model's order (the initial and final states; Pintelon & Schoukens 2012, §6.3), so the
    model's columns at each bin cost O(1) whatever the record's length. ``leak`` adds a
    column 1/(1 − ζ), the leakage of the noise's own mismatch between the record's ends
    (a model with an integrator has it among its transients). The residual's periodogram
    gives a white-plus-flicker noise model (``noise_spectrum``), the bins are weighted by
    1/√S(f) (Whittle's weighted least squares), the DC bin (the offset; flicker is
    unbounded there) is dropped, and the covariance is the weighted problem's
    σ²·(JᵀJ)⁻¹ (see ``_classical_covariance``).
    """
    n = y.size
    m0, basis0 = head if head is not None and head[0] < n else (n, basis)
    fit0 = separable_fit(
        basis0,
        eta0,
        y[:m0],
        use=use[:m0],
        lower=lower,
        upper=upper,
        max_iter=20,
        rtol=1e-8,
        se_tol=0.01,
    )
    phi = basis(fit0.eta)
    # Left-out samples take the output-error prediction: holes in the record would spread
    # the flicker's power across the spectrum.
    filled = np.where(use, y, phi @ _solve(phi[use], y[use]))
    del phi
    eta, beta, cov, normalized, iterations = _weighted_fit(
        filled, u, response, fit0.eta, leak=leak, lower=lower, upper=upper
    )
    del filled
    # The prediction in time: the input's gain from the weighted fit, the free response
    # and the offset by least squares on what it leaves (on the samples used).
    phi = basis(eta)
    prediction = beta[0] * phi[:, forced]
    rest = np.where(use, y - prediction, 0.0)
    others = np.flatnonzero(np.arange(phi.shape[1]) != forced)
    masked = phi[:, others]
    masked[~use] = 0.0
    prediction += phi[:, others] @ _solve(masked, rest)
    return WhitenedFit(eta, beta, cov, normalized, iterations, prediction, (y - prediction)[use])


def _weighted_fit(
    y: Array,
    u: Array,
    response: Response,
    eta0: Array,
    *,
    leak: bool,
    lower: Array | None,
    upper: Array | None,
) -> tuple[Array, Array, Array, Array, int]:
    """``spectral_fit``'s frequency-domain part: (η, β, covariance, normalized residuals,
    iterations)."""
    n = y.size
    spec_y = np.fft.rfft(y)[1:]
    spec_u = np.fft.rfft(u)[1:]
    theta = 2.0 * np.pi * np.arange(1, spec_y.size + 1) / n
    zeta = np.exp(-1j * theta)
    # 1 − ζ = 2·sin²(θ/2) + i·sin θ, exact where it is small
    one_minus = 2.0 * np.sin(theta / 2.0) ** 2 + 1j * np.sin(theta)
    del theta
    b0, s0 = response(eta0)
    order = max(len(b0) - 1, len(s0))
    width = 1 + order + int(leak)
    powers = [zeta]  # ζ^1, ζ^2, ...
    for _ in range(2, order + 1):
        powers.append(powers[-1] * zeta)
    weights: Array | None = None

    def poly(c: Array) -> NDArray[np.complex128]:
        """c[0] + c[1]·ζ + c[2]·ζ² + ... at every bin."""
        out = zeta * c[1] if len(c) > 1 else np.zeros_like(zeta)
        out += c[0]
        for j in range(2, len(c)):
            out += c[j] * powers[j - 1]
        return np.asarray(out)

    def factors(poles: Array) -> list[NDArray[np.complex128]]:
        """1 − p·ζ = (1 − p) + p·(1 − ζ) for each pole p = e^(−s): a sum of terms in the
        same quadrant, so no cancellation where it is small (near DC with a slow pole,
        where the weight of 1/f noise is)."""
        return [-math.expm1(-float(p)) + math.exp(-float(p)) * one_minus for p in poles]

    def columns(e: Array) -> Array:
        """The model's columns at every bin times the bins' weights (none yet: 1), as a
        real problem: a bin's real and imaginary parts are two rows (2K × m)."""
        b, poles = response(e)
        # Each column is written as complex into a real array's row, so that the real
        # problem's matrix is its transpose, no copy.
        store = np.empty((width, 2 * zeta.size))
        out = store.view(np.complex128)
        inv_a = out[1]
        inv_a[:] = 1.0 if weights is None else weights
        for f in factors(poles):
            inv_a /= f
        np.multiply(poly(b), spec_u, out=out[0])
        out[0] *= inv_a
        for j in range(2, order + 1):
            np.multiply(inv_a, powers[j - 2], out=out[j])
        if leak:
            np.divide(1.0 if weights is None else weights, one_minus, out=out[-1])
        return np.asarray(store.T)

    def derivative(e: Array, beta: Array) -> Array:
        """∂(Φβ)/∂η at every bin (weighted): with P = β0·B·U + T (T = the transient's
        polynomial) and A = Π f_i, Φβ = P/A + leakage and
        ∂(Φβ)/∂η = β0·B′·U/A − (P/A)·Σ s_i′·(1 − f_i)/f_i, B′ and s′ from central
        differences of the coefficients (exact polynomials, no cancellation of whole
        columns)."""
        b, poles = response(e)
        fs = factors(poles)
        inv_a = (1.0 if weights is None else weights) / fs[0]
        for f in fs[1:]:
            inv_a /= f
        ratio = poly(b)
        ratio *= spec_u
        ratio *= beta[0]
        ratio += poly(beta[1 : 1 + order])
        ratio *= inv_a
        store = np.empty((e.size, 2 * zeta.size))
        out = store.view(np.complex128)
        for j in range(e.size):
            h = 1e-6 * max(abs(e[j]), 1e-3)
            up, down = e.copy(), e.copy()
            up[j] += h
            down[j] -= h
            (bu, su), (bd, sd) = response(up), response(down)
            db, ds = (bu - bd) / (2 * h), (su - sd) / (2 * h)
            np.multiply(poly(db), spec_u, out=out[j])
            out[j] *= beta[0]
            out[j] *= inv_a
            for dsi, f in zip(ds, fs, strict=True):
                # (1 − f)/f = 1/f − 1
                out[j] -= ratio * (dsi / f - dsi)
        return np.asarray(store.T)

    # The noise model from the residual at the output-error estimate.
    c0 = columns(eta0)
    real_y = spec_y.view(np.float64)
    r0 = (real_y - c0 @ _solve(c0, real_y)).view(np.complex128)
    del c0
    freq = np.asarray(np.fft.rfftfreq(n)[1:], dtype=np.float64)
    weights = 1.0 / np.sqrt(noise_spectrum(np.abs(r0) ** 2 / n, freq))
    del r0, freq
    spec_y *= weights
    # From the output-error estimate a few steps reach the optimum to within a hundredth
    # of its standard error.
    fit = separable_fit(
        columns,
        eta0,
        spec_y.view(np.float64),
        lower=lower,
        upper=upper,
        max_iter=12,
        rtol=1e-9,
        se_tol=0.01,
        derivative=derivative,
    )
    return fit.eta, fit.beta, _classical_covariance(fit), fit.residual, fit.iterations


def _classical_covariance(fit: SeparableFit) -> Array:
    """σ²·(JᵀJ)⁻¹ of a weighted fit whose normalized residuals are white (σ² from them).

    In the frequency domain the information sits in a few low bins whose residuals the
    fit itself absorbs (leverage near 1): a heteroscedasticity-robust sandwich estimated
    from those residuals is then far too small, while the noise model's weights make the
    classical form the right one.
    """
    r = fit.residual
    gram = fit.gram()
    dof = max(r.size - gram.shape[0], 1)
    s2 = float(r @ r) / dof
    scale = np.sqrt(np.diag(gram))
    scale[scale == 0.0] = 1.0
    outer = np.outer(scale, scale)
    return np.asarray(s2 * np.linalg.pinv(gram / outer) / outer)


def ljung_box(residual: Array, lags: int = 20) -> float:
    """Ljung-Box p-value of the hypothesis that ``residual`` is white (dimensionless).

    Autocorrelations up to ``lags`` (fewer on short records).
    """
    x = np.asarray(residual, dtype=np.float64) - float(np.mean(residual))
    n = x.size
    h = int(min(lags, max(1, n // 5)))
    v = float(x @ x)
    if n < 10 or v == 0.0:
        return float("nan")
    # h lagged products, block by block (each block stays in cache for its h lags)
    acf = np.zeros(h)
    block = 1 << 15
    for i in range(0, n - 1, block):
        seg = x[i : i + block + h]
        m = min(block, seg.size - 1)
        for j in range(1, min(h, seg.size - 1) + 1):
            stop = min(m, seg.size - j)
            acf[j - 1] += float(seg[j : j + stop] @ seg[:stop])
    acf /= v
    k = np.arange(1, h + 1)
    qstat = n * (n + 2) * float(np.sum(acf**2 / (n - k)))
    return float(stats.chi2.sf(qstat, h))


def nrmse(y: Array, residual: Array) -> float:
    """‖y − ŷ‖/‖y − mean(y)‖ (dimensionless; 0 is a perfect fit, 1 the mean's)."""
    dev = np.asarray(y) - float(np.mean(y))
    den = float(np.sqrt(dev @ dev))
    return float(np.sqrt(residual @ residual)) / den if den > 0 else float("nan")
