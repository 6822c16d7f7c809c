"""Heteroskedasticity- and autocorrelation-consistent (HAC) covariance of a least-squares fit.

The residuals of an inverse-dynamic fit are strongly autocorrelated (unmodelled dynamics,
position-dependent friction, a slow disturbance, the filter itself: on the EMPS record the lag-1
autocorrelation is ≈ 0.95), so the ordinary covariance σ²(XᵀX)⁻¹ is far too small. The
Newey–West estimator replaces σ²XᵀX by the long-run covariance of the scores h_t = x_t·e_t,

    S = Γ₀ + Σ_{l=1}^{L} (1 − l/(L + 1))·(Γ_l + Γ_lᵀ),    Γ_l = Σ_t h_t h_{t−l}ᵀ,

(Bartlett weights, positive semi-definite), and Cov(θ̂) = H⁻¹ S H⁻¹ with H = XᵀX (for a
nonlinear fit X is the Jacobian at the optimum). Samples not used by the fit have h_t = 0 and
stay on the time grid, so the lags are lags in time, not in the list of used samples.

Bandwidth rule (Andrews 1991, AR(1) plug-in for the Bartlett kernel): fit an AR(1) coefficient
ρ_j and innovation variance σ_j² to every score series, form
α = Σ_j 4ρ_j²σ_j⁴/((1 − ρ_j)⁶(1 + ρ_j)²) / Σ_j σ_j⁴/(1 − ρ_j)⁴ and take
L = ⌈1.1447·(α·n)^{1/3}⌉ lags (capped at n/2). With ρ close to 1 this gives hundreds of lags at
1 kHz, the correlation time of the residuals.

Intervals: θ̂ ± c·σ_HAC with the fixed-b critical value c of Kiefer & Vogelsang (2005) for the
bandwidth ratio b = L/n (:func:`fixed_b_critical_value`), which accounts for the estimation
error of S itself (1.96 for b → 0; ≈ 2.2 at b = 0.08).

Prewhitening (Andrews & Monahan 1992, optional): a VAR(1) h_t = A h_{t−1} + η_t is fitted to the
scores (eigenvalues of A capped at 0.97), the kernel estimate S_η is formed from the whitened
η_t and recoloured, S = (I − A)⁻¹ S_η (I − A)⁻ᵀ. With residual correlation times of tens of
samples the Bartlett estimate alone is biased low (its weights shrink the long lags); the
prewhitened one removes most of that bias.

Examples
--------
White residuals: the HAC standard error of a mean is close to the ordinary one.

>>> import numpy as np
>>> from workbench.identify.hac import newey_west
>>> rng = np.random.default_rng(0)
>>> e = rng.standard_normal(20000)
>>> X = np.ones((20000, 1))
>>> cov, info = newey_west(X, e)
>>> bool(abs(np.sqrt(cov[0, 0]) * np.sqrt(20000) - 1.0) < 0.1)
True
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["newey_west", "andrews_bandwidth", "autocorrelation", "fixed_b_critical_value"]


def autocorrelation(x: np.ndarray, lag: int = 1) -> float:
    """Sample autocorrelation of ``x`` at ``lag`` (mean removed)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    den = float(x @ x)
    return float(x[lag:] @ x[:-lag] / den) if den > 0 and lag < x.size else 0.0


def andrews_bandwidth(h: np.ndarray) -> tuple[int, dict[str, Any]]:
    """Number of lags L of the Andrews (1991) AR(1) rule for the Bartlett kernel (module docstring)."""
    n = h.shape[0]
    num = den = 0.0
    rhos = []
    for j in range(h.shape[1]):
        x = h[:, j]
        x0, x1 = x[:-1], x[1:]
        d = float(x0 @ x0)
        if d <= 0:
            continue
        rho = float(np.clip((x1 @ x0) / d, -0.999, 0.999))
        s2 = float(np.mean((x1 - rho * x0) ** 2))
        rhos.append(rho)
        num += 4.0 * rho ** 2 * s2 ** 2 / ((1.0 - rho) ** 6 * (1.0 + rho) ** 2)
        den += s2 ** 2 / (1.0 - rho) ** 4
    alpha = num / den if den > 0 else 0.0
    lags = int(min(n // 2, max(1, math.ceil(1.1447 * (alpha * n) ** (1.0 / 3.0)))))
    return lags, {"rule": "Andrews (1991) AR(1) plug-in, Bartlett kernel", "alpha": alpha,
                  "score_ar1": rhos}


def _lagged_products(h: np.ndarray, L: int) -> np.ndarray:
    """Γ_l for l = 0..L, shape (L + 1, k, k), by FFT cross-correlation of the score columns."""
    n, k = h.shape
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    Fh = np.fft.rfft(h, n=nfft, axis=0)
    out = np.empty((L + 1, k, k))
    for i in range(k):
        for j in range(k):
            # c[l] = Σ_t h_i[t] h_j[t − l]
            c = np.fft.irfft(Fh[:, i] * np.conj(Fh[:, j]), n=nfft)[: L + 1]
            out[:, i, j] = c
    return out


def newey_west(X: np.ndarray, e: np.ndarray, lags: int | None = None, *,
               prewhiten: bool = True) -> tuple[np.ndarray, dict[str, Any]]:
    """HAC covariance H⁻¹ S H⁻¹ of a least-squares estimate (module docstring).

    Parameters
    ----------
    X
        (n, k) regressors or Jacobian of the model at the estimate; rows of unused samples zero.
    e
        (n,) residuals (zero at unused samples).
    lags
        Bandwidth L; ``None``: the Andrews rule.
    prewhiten
        VAR(1) prewhitening of the scores before the kernel estimate (module docstring).

    Returns
    -------
    cov : (k, k) ndarray
    info : dict
        ``lags``, the rule, ``ols_cov`` (σ²H⁻¹, for comparison) and ``ratio`` (HAC over ordinary
        standard errors, per parameter).
    """
    X = np.asarray(X, dtype=float)
    e = np.asarray(e, dtype=float)
    h = X * e[:, None]
    A = np.zeros((h.shape[1], h.shape[1]))
    if prewhiten:
        # Andrews–Monahan (1992): VAR(1) prewhitening h_t = A h_{t−1} + η_t, HAC of η, recoloured
        H0, H1 = h[:-1], h[1:]
        A = np.linalg.lstsq(H0, H1, rcond=None)[0].T
        ev = np.max(np.abs(np.linalg.eigvals(A)))
        if ev > 0.97:                       # keep (I − A) well conditioned (their eigenvalue cap)
            A = A * (0.97 / ev)
        h = np.vstack([h[:1], H1 - H0 @ A.T])
    if lags is None:
        L, info = andrews_bandwidth(h)
    else:
        L, info = int(lags), {"rule": "given"}
    G = _lagged_products(h, L)
    w = 1.0 - np.arange(1, L + 1) / (L + 1.0)
    S = G[0] + np.einsum("l,lij->ij", w, G[1:] + np.transpose(G[1:], (0, 2, 1)))
    if prewhiten:
        Ri = np.linalg.inv(np.eye(A.shape[0]) - A)
        S = Ri @ S @ Ri.T
        info["rule"] += ", VAR(1) prewhitening (Andrews-Monahan 1992)"
    Hinv = np.linalg.pinv(X.T @ X)
    cov = Hinv @ S @ Hinv
    cov = 0.5 * (cov + cov.T)
    used = int(np.count_nonzero(np.any(X != 0, axis=1)))
    k = X.shape[1]
    s2 = float(e @ e) / max(used - k, 1)
    ols = s2 * Hinv
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.sqrt(np.diag(cov)) / np.sqrt(np.diag(ols))
    info = {**info, "lags": L, "ols_cov": ols, "ratio": ratio, "critical_value": fixed_b_critical_value(L / X.shape[0])}
    return cov, info


def fixed_b_critical_value(b: float) -> float:
    """Two-sided 95 % critical value of the HAC t-statistic with the Bartlett kernel at bandwidth
    ratio b = L/n (Kiefer & Vogelsang 2005, their polynomial fit:
    1.96 + 2.9694 b + 0.4160 b² − 0.5324 b³); 1.96 at b = 0. The normal value ignores that the
    long-run variance is itself estimated from a finite record; this one does not."""
    b = min(max(float(b), 0.0), 1.0)
    return 1.959963984540054 + 2.9694 * b + 0.4160 * b ** 2 - 0.5324 * b ** 3
