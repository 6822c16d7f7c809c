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

__all__ = ["newey_west", "ar_covariance", "andrews_bandwidth", "autocorrelation", "fixed_b_critical_value"]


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


def _xcorr(a: np.ndarray, b: np.ndarray, L: int) -> np.ndarray:
    """c[l] = Σ_t a[t]·b[t − l] (rows dotted, columns summed) for l = 0..L, by FFT."""
    n = a.shape[0]
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    Fa = np.fft.rfft(a, n=nfft, axis=0)
    Fb = np.fft.rfft(b, n=nfft, axis=0)
    return np.fft.irfft(np.sum(Fa * np.conj(Fb), axis=1), n=nfft)[: L + 1]


def _ar_select(g: np.ndarray, n: int, max_order: int) -> tuple[int, np.ndarray, float]:
    """AR(p) by Yule–Walker on the autocovariances ``g``, p ≤ ``max_order`` by BIC."""
    from scipy.linalg import solve_toeplitz

    best: tuple[float, int, np.ndarray, float] | None = None
    for p in range(1, min(max_order, g.size - 1) + 1):
        a = solve_toeplitz(g[:p], g[1: p + 1])
        s2 = float(g[0] - a @ g[1: p + 1])
        if not s2 > 0:
            break
        bic = n * math.log(s2) + p * math.log(n)
        if best is None or bic < best[0]:
            best = (bic, p, a, s2)
    if best is None:
        return 0, np.zeros(0), float(max(g[0], 0.0))
    return best[1], best[2], best[3]


def _stationary(a: np.ndarray) -> bool:
    """Whether e_t = Σ a_j e_{t−j} + η_t is stationary (every root of z^p − Σ a_j z^{p−j} inside |z| < 1)."""
    return a.size == 0 or bool(np.all(np.abs(np.roots(np.r_[1.0, -a])) < 1.0 - 1e-9))


def _ar_autocovariance(a: np.ndarray, s2: float, L: int) -> np.ndarray:
    """γ_0..γ_L of the AR process e_t = Σ a_j e_{t−j} + η_t, Var η = s2 (from its impulse response)."""
    from scipy.signal import lfilter

    if a.size == 0:
        return np.r_[s2, np.zeros(L)]
    imp = np.zeros(4 * (L + 1) + 16 * a.size)
    imp[0] = 1.0
    psi = lfilter([1.0], np.r_[1.0, -a], imp)
    nfft = 1 << int(math.ceil(math.log2(2 * psi.size)))
    F = np.fft.rfft(psi, n=nfft)
    return np.fft.irfft(F * np.conj(F), n=nfft)[: L + 1] * s2


def ar_covariance(X: np.ndarray, e: np.ndarray, *, Z: np.ndarray | None = None, max_order: int = 40,
                  iterations: int = 2, max_lags: int = 20000) -> tuple[np.ndarray, dict[str, Any]]:
    r"""Autocorrelation-consistent covariance H⁻¹ X^T Σ X H⁻¹ with Σ the Toeplitz covariance of an
    AR(p) model of the residuals, corrected for the fit's own absorption of the residuals.

    The scores of an inverse-dynamic fit are h_t = x_t·e_t with one common, strongly correlated
    residual e. Modelling e as a stationary AR(p) process independent of the regressors
    (p by BIC, Yule–Walker on the autocovariances of the used samples, lags in time across the
    unused ones) gives the long-run covariance of Σ h_t exactly at every lag,

        S = γ₀ C₀ + Σ_{l ≥ 1} γ_l (C_l + C_lᵀ),   C_l = Σ_t x_t x_{t−l}ᵀ,

    with no kernel truncation (the parametric, den Haan–Levin "VARHAC" idea with a common residual).
    The sample autocovariances of the residual ê = M e (M = I − X H⁻¹ Xᵀ) are biased low, most at
    the long lags and in the regressors' directions (the constant column absorbs the residual's
    mean, the speed columns its slow part): E[Σ_t ê_t ê_{t−l}] = Σ_t (MΣM)_{t,t−l}. ``iterations``
    corrections add the shortfall under the current model, γ̂ ← ĝ + (γ(Σ) − E_Σ[ĝ]), and refit the
    AR model. Intervals are θ̂ ± 1.96 σ (the AR parameters are estimated from all samples, the
    error of the long-run variance is O(p/n)).

    Parameters
    ----------
    X
        (n, k) regressors or Jacobian at the estimate; rows of unused samples zero.
    e
        (n,) residuals (zero at unused samples).
    Z
        (n, k) instruments of an instrumental-variable estimate θ̂ = (ZᵀX)⁻¹Zᵀu (``None``: Z = X,
        least squares); the sandwich is then (ZᵀX)⁻¹ ZᵀΣZ (XᵀZ)⁻¹ and the residual maker
        I − X(ZᵀX)⁻¹Zᵀ.
    max_order
        Largest AR order tried.
    iterations
        Bias-correction steps (0: the plain AR estimate).
    max_lags
        Cap on the lags summed (the AR autocovariance is summed until it falls below 1e-6 γ₀).

    Returns
    -------
    cov : (k, k) ndarray
    info : dict
        ``rule``, ``ar_order``, ``lags`` (summed), ``ols_cov``, ``ratio`` (over ordinary standard
        errors), ``critical_value`` (1.96).

    Examples
    --------
    An AR(1) residual with ρ = 0.9 multiplies the variance of a mean by (1 + ρ)/(1 − ρ) = 19:

    >>> import numpy as np
    >>> from workbench.identify.hac import ar_covariance
    >>> rng = np.random.default_rng(0)
    >>> n = 40000; e = np.zeros(n); w = rng.standard_normal(n)
    >>> for t in range(1, n): e[t] = 0.9 * e[t - 1] + w[t]
    >>> cov, info = ar_covariance(np.ones((n, 1)), e - e.mean())
    >>> bool(abs(cov[0, 0] * n / 100.0 - 1.0) < 0.15), info["ar_order"]
    (True, 1)
    """
    X = np.asarray(X, dtype=float)
    e = np.asarray(e, dtype=float)
    n, k = X.shape
    used = np.any(X != 0, axis=1)
    nu = int(np.count_nonzero(used))
    e = np.where(used, e, 0.0)
    Zi = X if Z is None else np.where(used[:, None], np.asarray(Z, dtype=float), 0.0)
    B = np.linalg.pinv(Zi.T @ X)              # θ̂ − θ ≈ B Zᵀ e
    pmax = int(min(max_order, max(nu // 20, 1)))
    g0 = _xcorr(e[:, None], e[:, None], pmax) / nu
    p, a, s2 = _ar_select(g0, nu, pmax)   # Yule–Walker on a positive-definite sequence: stationary
    gam = _ar_autocovariance(a, s2, min(n - 1, max_lags))
    small = np.nonzero(np.abs(gam) < 1e-6 * gam[0])[0]
    L = int(min(n - 1, max_lags, small[0] if small.size else n - 1))
    L = max(L, pmax)
    U = used.astype(float)[:, None]
    cnt = np.round(_xcorr(U, U, L))
    gobs = _xcorr(e[:, None], e[:, None], L)
    A = X @ B                                 # ê = (I − A Zᵀ) e
    for _ in range(iterations):
        from scipy.signal import fftconvolve

        gam = _ar_autocovariance(a, s2, L)
        kern = np.r_[gam[:0:-1], gam]
        SZ = np.column_stack([fftconvolve(Zi[:, j], kern, mode="same") for j in range(k)])
        W = SZ * U
        expected = gam * cnt - _xcorr(A, W, L) - _xcorr(W, A, L) + _xcorr(A @ (Zi.T @ SZ), A, L)
        g = (gobs + gam * cnt - expected) / nu
        step = _ar_select(g[: pmax + 1], nu, pmax)
        if not _stationary(step[1]):
            break                             # the corrected autocovariances are not a stationary AR model
        p, a, s2 = step
    gam = _ar_autocovariance(a, s2, L)
    C = _lagged_products(Zi, L)
    S = gam[0] * C[0] + np.einsum("l,lij->ij", gam[1:], C[1:] + np.transpose(C[1:], (0, 2, 1)))
    cov = B @ S @ B.T
    cov = 0.5 * (cov + cov.T)
    s2e = float(e @ e) / max(nu - k, 1)
    ols = s2e * (B @ (Zi.T @ Zi) @ B.T)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.sqrt(np.diag(cov)) / np.sqrt(np.diag(ols))
    rule = (f"AR({p}) model of the residuals (BIC), Toeplitz long-run covariance over {L} lags, "
            f"{iterations} bias corrections for the fit's absorption of the residuals")
    return cov, {"rule": rule, "ar_order": p, "lags": L, "ols_cov": ols, "ratio": ratio,
                 "critical_value": 1.959963984540054}
