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

__all__ = ["newey_west", "andrews_bandwidth", "autocorrelation"]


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


def newey_west(X: np.ndarray, e: np.ndarray, lags: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
    """HAC covariance H⁻¹ S H⁻¹ of a least-squares estimate (module docstring).

    Parameters
    ----------
    X
        (n, k) regressors or Jacobian of the model at the estimate; rows of unused samples zero.
    e
        (n,) residuals (zero at unused samples).
    lags
        Bandwidth L; ``None``: the Andrews rule.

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
    if lags is None:
        L, info = andrews_bandwidth(h)
    else:
        L, info = int(lags), {"rule": "given"}
    G = _lagged_products(h, L)
    w = 1.0 - np.arange(1, L + 1) / (L + 1.0)
    S = G[0] + np.einsum("l,lij->ij", w, G[1:] + np.transpose(G[1:], (0, 2, 1)))
    Hinv = np.linalg.pinv(X.T @ X)
    cov = Hinv @ S @ Hinv
    cov = 0.5 * (cov + cov.T)
    used = int(np.count_nonzero(np.any(X != 0, axis=1)))
    k = X.shape[1]
    s2 = float(e @ e) / max(used - k, 1)
    ols = s2 * Hinv
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.sqrt(np.diag(cov)) / np.sqrt(np.diag(ols))
    info = {**info, "lags": L, "ols_cov": ols, "ratio": ratio}
    return cov, info
