"""Independent verification of an SPR/KYP observer certificate (SPEC §4, Thm 6.4.1).

Everything here is hand-written on top of NumPy/SciPy dense linear algebra; nothing is
taken from the LMI solver except the candidate matrices it returned. The checks re-derive
``M = A − L C − B_f Λ H`` and ``Q = −(P M + Mᵀ P)`` from the raw plant data and the gains and
test, with scale-aware (dimensionless) margins:

==================  ===================================================================
check               quantity (must be > threshold unless stated)
==================  ===================================================================
M_hurwitz           −max Re λ(M) / max |λ(M)|
HB_positive         λmin(sym(D H B_f)) / (‖D H T‖ ‖T⁻¹B_f‖), T balancing M (relative degree one, [6.18])
spr_high_frequency  lim ω²·λmin He Z(jω) = λmin(sym(−D H M B_f)), normalised
spr_frequency       min over a dense log grid (+ refinement) of λmin He Z(jω), normalised
MB_controllable     PBH: min over λ(M) of σmin([M − μI, B_f]) (balanced, scaled matrices)
HM_observable       PBH: min over λ(M) of σmin([M − μI; H])  (balanced, scaled matrices)
P_posdef            λmin(P_z) / λmax(P_z), P_z = S P S, S = diag(P)^(-1/2) (unit-free)
Q_posdef            λmin(Q_z) / (2 ‖P_z‖ ‖M_z‖), same coordinates
kyp_residual        ‖B_zᵀ P_z − D H_z‖ / (‖B_z‖ ‖P_z‖), same coordinates (must be < threshold)
decay               ε / ω_c of the claimed decay ε; T(s − ε) must also pass the SPR test
==================  ===================================================================

(‖·‖ in the normalisations is the Frobenius norm.)

with ``Z(s) = D H (sI − M)⁻¹ B_f`` (``= T(s)`` of [6.18] for one contact, D = 1) and the
normalisation ``λmin He Z(jω) · (ω² + ω_c²) / (s₀ ω_c)``, ``ω_c = max |λ(M)|``,
``s₀ = λmin(sym(D H B_f))``, which is bounded on [0, ∞] for relative degree one.

The decay rate reported is the Lyapunov rate of V = eᵀPe, ``ε_P = ½ λmin(P⁻¹Q)``, backed off
by :data:`DECAY_BACKOFF` and confirmed by the frequency test of the shifted system
``M + εI`` (which depends on the gains only, not on P). The constants of Thm 6.4.1 [6.15],
``α = √(λmax(P)/λmin(P))`` and ``β = λmin(Q)/(2λmax(P))``, are reported as well
(β ≤ ε_P, both are valid rates in ‖e(t)‖ ≤ α‖e(0)‖e^{−rate·t}).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from .errors import Check, SynthesisError

__all__ = [
    "Certificate",
    "verify_certificate",
    "frequency_margin",
    "pbh_controllability_margin",
    "pbh_observability_margin",
    "hurwitz_margin",
    "polish_P",
    "noise_gain",
    "noise_rms",
    "TOLERANCES",
    "DECAY_BACKOFF",
]

#: Thresholds of the dimensionless margins (all far above double-precision noise).
TOLERANCES: dict[str, float] = {
    "M_hurwitz": 1e-12,
    "HB_positive": 1e-12,
    "HB_symmetric": 1e-8,
    "spr_high_frequency": 1e-10,
    "spr_frequency": 1e-10,
    "MB_controllable": 1e-9,
    "HM_observable": 1e-9,
    "P_posdef": 1e-13,
    "Q_posdef": 1e-13,
    "kyp_residual": 1e-9,
    "decay": 1e-12,
}

#: Relative back-off of the claimed decay from the Lyapunov rate ε_P = ½λmin(P⁻¹Q).
DECAY_BACKOFF = 1e-3


# ---------------------------------------------------------------------------------------
# elementary tests
# ---------------------------------------------------------------------------------------
def _norm(X: np.ndarray) -> float:
    """Frobenius norm (used only for normalisation; 1 for a zero matrix)."""
    v = float(np.sqrt(np.sum(np.square(X)))) if X.size else 0.0
    return v if v > 0.0 else 1.0


def balance_scaling(A: np.ndarray) -> np.ndarray:
    """Diagonal scaling vector t (powers of 2) with diag(t)⁻¹ A diag(t) balanced."""
    try:
        _, (sc, _) = sla.matrix_balance(A, permute=False, separate=True)
        sc = np.asarray(sc, float)
        if np.all(np.isfinite(sc)) and np.all(sc > 0):
            return sc
    except Exception:  # pragma: no cover
        pass
    return np.ones(A.shape[0])


def hurwitz_margin(M: np.ndarray) -> tuple[float, np.ndarray]:
    """Relative stability margin ``−max Re λ(M) / max |λ(M)|`` and the eigenvalues."""
    ev = np.linalg.eigvals(M)
    rho = float(np.max(np.abs(ev))) if ev.size else 0.0
    if rho == 0.0:
        return 0.0, ev
    return float(-np.max(ev.real) / rho), ev


def pbh_controllability_margin(M: np.ndarray, B: np.ndarray, eigs: np.ndarray | None = None) -> float:
    """PBH margin ``min_μ σmin([M̃/‖M̃‖ − μ/‖M̃‖ I, B̃/‖B̃‖])`` over the eigenvalues μ of M.

    ``M̃ = T⁻¹MT``, ``B̃ = T⁻¹B`` with the diagonal balancing T of M (LAPACK gebal via
    ``scipy.linalg.matrix_balance``), so that states in very different units do not fake a
    small margin. Zero (to rounding) iff (M, B) is uncontrollable; invariant to scaling M and B.
    """
    n = M.shape[0]
    try:
        _, (t, _) = sla.matrix_balance(M, permute=False, separate=True)
        t = np.asarray(t, float)
        if not (np.all(np.isfinite(t)) and np.all(t > 0)):
            raise ValueError
    except Exception:
        t = np.ones(n)
    M = M * t[None, :] / t[:, None]
    B = B / t[:, None]
    sM, sB = _norm(M), _norm(B)
    Ms, Bs = M / sM, B / sB
    ev = np.linalg.eigvals(M) if eigs is None else eigs
    best = np.inf
    for mu in ev:
        W = np.hstack([Ms - (mu / sM) * np.eye(n), Bs])
        s = np.linalg.svd(W, compute_uv=False)
        best = min(best, float(s[-1]) if s.size >= n else 0.0)
    return float(best)


def pbh_observability_margin(M: np.ndarray, C: np.ndarray, eigs: np.ndarray | None = None) -> float:
    """PBH margin of the dual pair (balanced, scaled; zero iff (C, M) unobservable)."""
    return pbh_controllability_margin(M.T, C.T, eigs)


def _he_min(Z: np.ndarray) -> np.ndarray:
    """λmin of the Hermitian part of a stack of (p, p) complex matrices."""
    if Z.shape[-1] == 1:
        return Z[..., 0, 0].real
    Hm = 0.5 * (Z + np.conj(np.swapaxes(Z, -1, -2)))
    return np.linalg.eigvalsh(Hm)[..., 0]


#: From this many states on, the frequency test evaluates (jωI − M)⁻¹B_f through the Hessenberg
#: form of M (:func:`_resolvent_hessenberg`, O(n²) per frequency instead of a dense O(n³) solve).
HESSENBERG_MIN_N = 16


def _resolvent_hessenberg(M: np.ndarray, Bf: np.ndarray, DH: np.ndarray, w: np.ndarray,
                          chunk: int = 512) -> np.ndarray:
    """``DH (jωI − M)⁻¹ B_f`` for every ω in ``w``, as a (len(w), p, p) complex array.

    M = U Hh Uᵀ (Hessenberg reduction, orthogonal U: backward stable); each shifted system
    (jωI − Hh) x = UᵀB_f is upper Hessenberg and is solved by Gaussian elimination with partial
    pivoting between the two candidate rows of each column (the growth of GEPP on a Hessenberg
    matrix is at most n), vectorised over the frequencies, then back substitution.
    """
    Hh, U = sla.hessenberg(M, calc_q=True)
    n, p = Bf.shape
    R0 = (U.T @ Bf).astype(complex)
    C0 = DH @ U
    out = np.empty((w.size, DH.shape[0], p), dtype=complex)
    for a in range(0, w.size, chunk):
        wv = w[a:a + chunk]
        F = wv.size
        T = np.broadcast_to(-Hh.astype(complex), (F, n, n)).copy()
        T[:, np.arange(n), np.arange(n)] += 1j * wv[:, None]
        R = np.broadcast_to(R0, (F, n, p)).copy()
        for k in range(n - 1):
            swap = np.abs(T[:, k + 1, k]) > np.abs(T[:, k, k])
            if np.any(swap):
                rk, rk1 = T[swap, k, k:].copy(), T[swap, k + 1, k:].copy()
                T[swap, k, k:], T[swap, k + 1, k:] = rk1, rk
                bk, bk1 = R[swap, k].copy(), R[swap, k + 1].copy()
                R[swap, k], R[swap, k + 1] = bk1, bk
            piv = T[:, k, k]
            lk = np.divide(T[:, k + 1, k], piv, out=np.zeros(F, complex), where=piv != 0)
            T[:, k + 1, k:] -= lk[:, None] * T[:, k, k:]
            R[:, k + 1] -= lk[:, None] * R[:, k]
        X = np.empty_like(R)
        for i in range(n - 1, -1, -1):
            acc = R[:, i] - np.einsum("fj,fjq->fq", T[:, i, i + 1:], X[:, i + 1:])
            X[:, i] = acc / T[:, i, i][:, None]
        out[a:a + F] = np.einsum("ij,fjq->fiq", C0, X)
    return out


def _grid(M: np.ndarray, n_freq: int) -> tuple[np.ndarray, float]:
    ev = np.linalg.eigvals(M)
    mags = np.abs(ev)
    wc = float(np.max(mags)) if mags.size and np.max(mags) > 0 else 1.0
    wmin = float(np.min(mags[mags > 0])) if np.any(mags > 0) else wc
    lo, hi = np.log10(wmin) - 3.0, np.log10(wc) + 3.0
    pts = [np.logspace(lo, hi, n_freq)]
    # resolve resonances: points around each |Im λ| at steps of |Re λ|/4
    for lam_i in ev:
        w0, bw = abs(lam_i.imag), abs(lam_i.real)
        if w0 > 0:
            pts.append(w0 + bw * np.linspace(-3.0, 3.0, 25))
    w = np.concatenate(pts)
    w = np.unique(w[w > 0])
    return w, wc


def frequency_margin(M: np.ndarray, Bf: np.ndarray, DH: np.ndarray, *, n_freq: int = 1500,
                     omega_c: float | None = None, s0: float | None = None) -> dict[str, float]:
    """Frequency test of strict positive realness of ``Z(s) = DH (sI − M)⁻¹ B_f``.

    Parameters
    ----------
    M : (n, n) ndarray
        Hurwitz matrix [1/s].
    Bf : (n, p) ndarray
        Input matrix of Z.
    DH : (p, n) ndarray
        Output matrix of Z (``H = E − kC`` for one contact, [6.18]).
    n_freq : int
        Number of log-spaced grid points (6 decades around the spectrum of M), to which
        points around every resonance are added; the grid minimum is refined by a bounded
        scalar minimisation.
    omega_c, s0 : float, optional
        Normalisation (default ``max|λ(M)|`` and ``λmin(sym(DH B_f))``).

    Returns
    -------
    dict
        ``min`` (normalised min over ω ∈ [0, ∞] incl. ω = 0), ``omega_min`` [rad/s] where it
        occurs (``inf`` for the high-frequency limit), ``at_zero`` (normalised Re Z(0)),
        ``high_freq`` (normalised lim ω² He Z(jω)), ``omega_c``, ``s0``.
    """
    n, p = Bf.shape
    w, wc_grid = _grid(M, n_freq)
    # NumPy scalar: with absurd gains (|λ(M)| ~ 1e300) ω_c² overflows to inf (the check then
    # fails) instead of raising OverflowError as a Python float would
    wc = np.float64(omega_c if omega_c is not None else wc_grid)
    S = DH @ Bf
    if s0 is None:
        s0 = float(np.linalg.eigvalsh(0.5 * (S + S.T))[0]) if p > 1 else float(S[0, 0])
    scale = abs(s0) if abs(s0) > 0 else _norm(DH) * _norm(Bf)

    I = np.eye(n)

    def r_at(wv: np.ndarray) -> np.ndarray:
        if n >= HESSENBERG_MIN_N and wv.size >= 32:
            Z = _resolvent_hessenberg(M, Bf, DH, wv)
        else:
            Ast = 1j * wv[:, None, None] * I[None] - M[None]
            X = np.linalg.solve(Ast, np.broadcast_to(Bf.astype(complex), (wv.size, n, p)))
            Z = DH[None] @ X
        return _he_min(Z) * (wv ** 2 + wc ** 2) / (scale * wc)

    r = r_at(w)
    # ω = 0: Z(0) = −DH M⁻¹ B_f
    Z0 = -DH @ np.linalg.solve(M, Bf)
    r0 = float(_he_min(Z0[None].astype(complex))[0]) * wc / scale
    # ω → ∞: ω² He Z(jω) → sym(−DH M B_f) (skew part of DH B_f must vanish)
    Zi = -DH @ M @ Bf
    rinf = float(np.linalg.eigvalsh(0.5 * (Zi + Zi.T))[0]) / (scale * wc)

    i = int(np.argmin(r))
    rmin, wmin = float(r[i]), float(w[i])
    if 0 < i < w.size - 1:
        a, b = np.log(w[i - 1]), np.log(w[i + 1])
        res = minimize_scalar(lambda t: float(r_at(np.array([np.exp(t)]))[0]), bounds=(a, b),
                              method="bounded", options={"xatol": 1e-6})
        if res.fun < rmin:
            rmin, wmin = float(res.fun), float(np.exp(res.x))
    cands = [(rmin, wmin), (r0, 0.0), (rinf, float("inf"))]
    best = min(cands, key=lambda c: c[0])
    return {"min": best[0], "omega_min": best[1], "at_zero": r0, "high_freq": rinf,
            "omega_c": wc, "s0": float(s0)}


def _noise_channel(A: Any, C: Any, E: Any, L: Any, k: Any, out_weight: Any):
    """``(n, m, A − LC, E − kC, L, K, W)`` of the S5 noise channel (see :func:`noise_gain`)."""
    A = np.asarray(A, float)
    n = A.shape[0]
    C = np.atleast_2d(np.asarray(C, float))
    m = C.shape[0]
    E = np.atleast_2d(np.asarray(E, float))
    L = np.asarray(L, float).reshape(n, m)
    K = np.asarray(k, float).reshape(E.shape[0], m)
    W = np.ones(m) if out_weight is None else np.asarray(out_weight, float).ravel()
    return n, m, A - L @ C, E - K @ C, L, K, W


def noise_gain(A: np.ndarray, C: np.ndarray, E: np.ndarray, L: np.ndarray, k: np.ndarray, *,
               out_weight: np.ndarray | None = None, n_freq: int = 1500) -> dict[str, float]:
    """Peak gain (H∞ norm, by a dense frequency sweep) of the measurement-noise channel of S5.

    With y = Cx + n the observer error obeys e' = (A − LC)e − L n − B_f ΔF and the velocity the
    compensation is evaluated at [6.11] has the error ŵ − w = −(E − kC)e + k n. Without the
    friction difference ΔF this is the linear channel ``G(s) = (E − kC)(sI − A + LC)⁻¹L + k``
    (from n to ŵ − w, up to sign). Returned: ``hinf`` = max over a log grid (6 decades around the
    spectrum of A − LC, plus points around every resonance, refined by a bounded scalar search)
    and at ω = 0, ∞ of ‖G(jω) W‖₂ (W = ``out_weight``, a per-output column weight, default 1),
    ``omega_peak`` [rad/s], ``hurwitz`` (A − LC Hurwitz; ``hinf`` is ``inf`` otherwise).

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [0.0, -3.04]])
    >>> g = noise_gain(A, np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]]), np.array([[100.0], [80.0]]), 98.0)
    >>> g["hurwitz"], g["hinf"] >= 98.0      # at least the feed-through k at ω → ∞
    (True, True)
    """
    n, m, Mn, H, L, K, W = _noise_channel(A, C, E, L, k, out_weight)
    hm, _ = hurwitz_margin(Mn)
    if hm <= 0:
        return {"hinf": float("inf"), "omega_peak": float("nan"), "hurwitz": False}
    I = np.eye(n)
    LW, KW = L * W[None, :], K * W[None, :]

    def gain(wv: np.ndarray) -> np.ndarray:
        X = np.linalg.solve(1j * wv[:, None, None] * I[None] - Mn[None],
                            np.broadcast_to(LW.astype(complex), (wv.size, n, m)))
        G = H[None] @ X + KW[None]
        return np.linalg.norm(G, ord=2, axis=(1, 2))

    w, _ = _grid(Mn, n_freq)
    g = gain(w)
    i = int(np.argmax(g))
    best, wpk = float(g[i]), float(w[i])
    if 0 < i < w.size - 1:
        res = minimize_scalar(lambda t: -float(gain(np.array([np.exp(t)]))[0]),
                              bounds=(np.log(w[i - 1]), np.log(w[i + 1])), method="bounded",
                              options={"xatol": 1e-8})
        if -res.fun > best:
            best, wpk = float(-res.fun), float(np.exp(res.x))
    g0 = float(np.linalg.norm(H @ np.linalg.solve(-Mn, LW) + KW, 2))
    ginf = float(np.linalg.norm(KW, 2))
    for val, wv in ((g0, 0.0), (ginf, float("inf"))):
        if val > best:
            best, wpk = val, wv
    return {"hinf": best, "omega_peak": wpk, "hurwitz": True}


def noise_rms(A: np.ndarray, C: np.ndarray, E: np.ndarray, L: np.ndarray, k: np.ndarray, h: float, *,
              out_weight: np.ndarray | None = None, n_freq: int = 4000) -> dict[str, float]:
    """Mean-square gain of the S5 noise channel for a sampled white measurement noise.

    ``J = ‖k W‖² + h‖G_sp W‖₂²`` with ``G_sp(s) = (E − kC)(sI − A + LC)⁻¹L`` (see
    :func:`noise_gain`; W the per-output weight): the mean square of ŵ − w per unit variance of
    a white noise sampled at h, band-limited integral's cross term neglected. ``J`` from the
    observability Gramian (scipy Lyapunov solver), ``J_sweep`` the same from a frequency sweep
    (trapezoidal ∫|G_sp(jω)W|² dω/π on a log grid 8 decades around the spectrum), ``hinf`` the
    peak gain of the whole channel, ``hurwitz``.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [0.0, -3.04]])
    >>> r = noise_rms(A, [[1.0, 0.0]], [[0.0, 1.0]], [[100.0], [80.0]], 98.0, 2e-4)
    >>> bool(abs(r["J"] - r["J_sweep"]) < 1e-3 * r["J"]), r["J"] > 98.0 ** 2
    (True, True)
    """
    import scipy.linalg as _sla
    n, m, Mn, H, L, K, W = _noise_channel(A, C, E, L, k, out_weight)
    hm, ev = hurwitz_margin(Mn)
    if hm <= 0:
        return {"J": float("inf"), "J_sweep": float("inf"), "hinf": float("inf"), "hurwitz": False}
    LW, KW = L * W[None, :], K * W[None, :]
    Wo = _sla.solve_continuous_lyapunov(Mn.T, -H.T @ H)
    h2 = float(np.trace(LW.T @ Wo @ LW))
    mags = np.abs(ev)
    w = np.logspace(np.log10(np.min(mags[mags > 0])) - 4, np.log10(np.max(mags)) + 4, n_freq)
    extra = [abs(z.imag) + abs(z.real) * np.linspace(-3, 3, 61) for z in ev if abs(z.imag) > 0]
    w = np.unique(np.concatenate([w] + extra))
    w = w[w > 0]
    X = np.linalg.solve(1j * w[:, None, None] * np.eye(n)[None] - Mn[None],
                        np.broadcast_to(LW.astype(complex), (w.size, n, m)))
    G = H[None] @ X
    g2 = np.sum(np.abs(G) ** 2, axis=(1, 2))
    h2s = float(np.trapezoid(g2, w) / np.pi + g2[0] * w[0] / np.pi)   # the band below the grid, ≈ flat
    kk = float(np.sum(KW ** 2))
    return {"J": kk + h * h2, "J_sweep": kk + h * h2s,
            "hinf": noise_gain(A, C, E, L, K, out_weight=W)["hinf"], "hurwitz": True}


def polish_P(P: np.ndarray, Bf: np.ndarray, DH: np.ndarray) -> np.ndarray:
    """Smallest symmetric correction of P towards ``B_fᵀ P = D H``.

    With ``U = B_f (B_fᵀB_f)⁻¹`` and ``r = B_fᵀP − DH`` the correction
    ``ΔP = −U r − rᵀUᵀ + U sym(r B_f) Uᵀ`` removes the residual exactly when ``r B_f`` is
    symmetric (always for one contact); for p > 1 the skew part of ``DH B_f`` remains and is
    reported by the ``kyp_residual`` check.
    """
    P = 0.5 * (P + P.T)
    U = Bf @ np.linalg.inv(Bf.T @ Bf)
    r = Bf.T @ P - DH
    X = r @ Bf
    X = 0.5 * (X + X.T)
    dP = -U @ r - r.T @ U.T + U @ X @ U.T
    Pn = P + dP
    return 0.5 * (Pn + Pn.T)


# ---------------------------------------------------------------------------------------
# certificate
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Certificate:
    """Verified SPR/KYP certificate of the S5 observer error dynamics (Thm 6.4.1).

    Attributes
    ----------
    P, Q : (n, n) ndarray
        Lyapunov matrix and ``Q = −(P M + Mᵀ P)``.
    M : (n, n) ndarray
        ``A − L C − B_f Λ H`` [1/s].
    H : (p, n) ndarray
        ``E_f − K C``.
    D : (p,) ndarray
        Diagonal multiplier (1 for one contact; scale factors at robust vertices).
    lam_design : (p,) ndarray
        Sector slopes used by the certificate (``min(λ, 0)``).
    alpha, beta : float
        Constants of [6.15]: ‖e(t)‖ ≤ α‖e(0)‖ exp(−βt).
    eps_P : float
        Lyapunov rate ``½ λmin(P⁻¹Q)`` [1/s] (≥ β).
    decay_rate : float
        Claimed, verified decay rate [1/s] (ε_P backed off by DECAY_BACKOFF and confirmed by
        the shifted frequency test).
    checks : tuple of Check
    """

    P: np.ndarray
    Q: np.ndarray
    M: np.ndarray
    H: np.ndarray
    D: np.ndarray
    lam_design: np.ndarray
    alpha: float
    beta: float
    eps_P: float
    decay_rate: float
    checks: tuple[Check, ...]
    label: str = "nominal"
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def first_failure(self) -> Check | None:
        for c in self.checks:
            if not c.passed:
                return c
        return None

    def check(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def raise_if_failed(self, prefix: str = "certificate") -> None:
        """Raise :class:`SynthesisError` (kind ``certificate``) naming the first failed check."""
        c = self.first_failure()
        if c is not None:
            where = "" if self.label == "nominal" else f" at {self.label}"
            raise SynthesisError(f"{prefix}{where}: check {c.describe()}", kind="certificate",
                                 check=c, details={"label": self.label})

    def summary(self) -> dict[str, Any]:
        """Compact JSON-ready summary (no matrices)."""
        return {
            "passed": self.passed,
            "label": self.label,
            "alpha": float(self.alpha),
            "beta": float(self.beta),
            "eps_P": float(self.eps_P),
            "decay_rate": float(self.decay_rate),
            "lambda_design": [float(x) for x in self.lam_design],
            "checks": {c.name: c.to_dict() for c in self.checks},
            **{k: v for k, v in self.info.items()},
        }

    def to_dict(self) -> dict[str, Any]:
        """Full JSON-ready dict: :meth:`summary` plus ``P``, ``Q``, ``M``, ``H``, ``D``."""
        d = self.summary()
        d.update(P=self.P.tolist(), Q=self.Q.tolist(), M=self.M.tolist(), H=self.H.tolist(),
                 D=self.D.tolist())
        return d


def _as2d(x: Any, shape: tuple[int, int] | None = None) -> np.ndarray:
    a = np.atleast_2d(np.asarray(x, dtype=float))
    if shape is not None and a.shape != shape:
        if a.size == shape[0] * shape[1]:
            a = a.reshape(shape)
        else:
            raise SynthesisError(f"expected shape {shape}, got {a.shape}", kind="input")
    return a


def verify_certificate(A: np.ndarray, Bf: np.ndarray, C: np.ndarray, Ef: np.ndarray,
                       lam_design: Sequence[float] | float, L: np.ndarray, K: np.ndarray,
                       P: np.ndarray | None, D: Sequence[float] | None = None, *,
                       claim_decay: bool = True, requested_decay: float | None = None,
                       n_freq: int = 1500, label: str = "nominal",
                       raw_residual: float | None = None) -> Certificate:
    """Re-check an observer design (L, k) and its KYP matrix P from scratch (SPEC §4).

    Parameters
    ----------
    A : (n, n) ndarray
        Plant matrix [6.9].
    Bf : (n, p) ndarray
        Friction input columns (``B`` for one contact).
    C : (m, n) ndarray
        Measurement matrix.
    Ef : (p, n) ndarray
        Contact velocity rows (``E`` for one contact).
    lam_design : float or (p,) array
        Sector slopes λᵢ ≤ 0 of [6.5] used by the design [N·m·s/rad or N·s/m].
    L : (n, m) ndarray
        Observer gain.
    K : (p, m) ndarray
        Compensation gain(s) ``k`` of [6.11].
    P : (n, n) ndarray or None
        Candidate KYP matrix; ``None`` runs only the P-free checks (M, SPR, minimality).
    D : (p,) array, optional
        Diagonal multiplier with ``B_fᵀ P = diag(D) H`` (default ones).
    claim_decay : bool
        Compute and confirm a decay rate from P.
    requested_decay : float, optional
        A decay rate the design promised [1/s]; the claim must reach it.
    n_freq : int
        Frequency grid size.
    label : str
        Name of the plant instance (``nominal``, ``vertex 3`` ...).
    raw_residual : float, optional
        The solver's own relative residual before polishing (reported only).

    Returns
    -------
    Certificate
        Not raised on failure; inspect ``passed`` or call ``raise_if_failed``.
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    Bf = _as2d(Bf)
    if Bf.shape[0] != n:
        Bf = Bf.T
    p = Bf.shape[1]
    C = _as2d(C)
    m = C.shape[0]
    Ef = _as2d(Ef, (p, n))
    L = _as2d(L, (n, m))
    K = _as2d(K, (p, m))
    lamv = np.broadcast_to(np.asarray(lam_design, float).ravel(), (p,)).astype(float)
    Dv = np.ones(p) if D is None else np.asarray(D, float).ravel()
    H = Ef - K @ C
    DH = Dv[:, None] * H
    M = A - L @ C + Bf @ np.diag(-lamv) @ H  # A − LC − B_f Λ H
    tol = TOLERANCES
    checks: list[Check] = []

    hm, ev = hurwitz_margin(M)
    checks.append(Check("M_hurwitz", hm > tol["M_hurwitz"], hm, tol["M_hurwitz"], ">",
                        "−max Re λ(M)/max|λ(M)|", {"spectral_abscissa": float(np.max(ev.real))}))
    S = DH @ Bf
    s0 = float(np.linalg.eigvalsh(0.5 * (S + S.T))[0])
    tb = balance_scaling(M) if np.all(np.isfinite(M)) else np.ones(n)   # unit-free: balanced states
    hb = s0 / (_norm(DH * tb[None, :]) * _norm(Bf / tb[:, None]))
    checks.append(Check("HB_positive", hb > tol["HB_positive"], hb, tol["HB_positive"], ">",
                        "λmin(sym(D H B_f))/(‖DH T‖‖T⁻¹B_f‖), T balancing M", {"HB": s0}))
    if p > 1:
        sk = float(np.sqrt(np.sum(np.square(0.5 * (S - S.T)))) / _norm(S))
        checks.append(Check("HB_symmetric", sk < tol["HB_symmetric"], sk, tol["HB_symmetric"], "<",
                            "‖skew(D H B_f)‖/‖D H B_f‖"))
    stable = hm > 0
    if stable:
        fm = frequency_margin(M, Bf, DH, n_freq=n_freq)
        wc = fm["omega_c"]
        checks.append(Check("spr_high_frequency", fm["high_freq"] > tol["spr_high_frequency"],
                            fm["high_freq"], tol["spr_high_frequency"], ">",
                            "lim ω²·He Z(jω) normalised by HB·ω_c",
                            {"limit": float(fm["high_freq"] * abs(fm["s0"]) * wc)}))
        wm = fm["omega_min"]
        where = "ω → ∞" if not np.isfinite(wm) else f"ω = {wm:.4g} rad/s"
        checks.append(Check("spr_frequency", fm["min"] > tol["spr_frequency"], fm["min"],
                            tol["spr_frequency"], ">",
                            f"min over ω of Re T(jω)·(ω²+ω_c²)/(HB·ω_c) (attained at {where})",
                            {"omega_at_min": fm["omega_min"], "at_zero": fm["at_zero"]}))
    else:
        wc = float(np.max(np.abs(ev))) if ev.size else 1.0
        nan = float("nan")
        checks.append(Check("spr_high_frequency", False, nan, tol["spr_high_frequency"], ">",
                            "not evaluated: M not Hurwitz"))
        checks.append(Check("spr_frequency", False, nan, tol["spr_frequency"], ">",
                            "not evaluated: M not Hurwitz"))
    cm = pbh_controllability_margin(M, Bf, ev)
    checks.append(Check("MB_controllable", cm > tol["MB_controllable"], cm, tol["MB_controllable"],
                        ">", "PBH σmin[M−μI, B_f] (scaled)"))
    om = pbh_observability_margin(M, H, ev)
    checks.append(Check("HM_observable", om > tol["HM_observable"], om, tol["HM_observable"],
                        ">", "PBH σmin[M−μI; H] (scaled)"))

    alpha = beta = epsP = decay = float("nan")
    if P is None:
        Pm = np.full((n, n), np.nan)
        Q = np.full((n, n), np.nan)
    else:
        Pm = 0.5 * (np.asarray(P, float) + np.asarray(P, float).T)
        Q = -(Pm @ M + M.T @ Pm)
        Q = 0.5 * (Q + Q.T)
        evP = np.linalg.eigvalsh(Pm)
        evQ = np.linalg.eigvalsh(Q)
        # the P-, Q- and residual margins are taken in the unit-free coordinates x = S z,
        # S = diag(P_ii)^(-1/2) (P_z has a unit diagonal): a change of state, time, force or
        # output units (diagonal S, scalar factors) leaves all three numbers unchanged
        Pz, Qz, Mz, Bz, DHz = _unit_free(Pm, Q, M, Bf, DH)
        evPz = np.linalg.eigvalsh(Pz) if Pz is not None else np.array([-np.inf, 1.0])
        pd = float(evPz[0] / evPz[-1]) if evPz[-1] > 0 else -np.inf
        checks.append(Check("P_posdef", pd > tol["P_posdef"], pd, tol["P_posdef"], ">",
                            "λmin(P_z)/λmax(P_z), P_z = S P S, S = diag(P)^(-1/2)",
                            {"lambda_min": float(evP[0])}))
        if Pz is not None:
            qd = float(np.linalg.eigvalsh(Qz)[0] / (2.0 * _norm(Pz) * _norm(Mz)))
        else:
            qd = -np.inf
        checks.append(Check("Q_posdef", qd > tol["Q_posdef"], qd, tol["Q_posdef"], ">",
                            "λmin(Q_z)/(2‖P_z‖‖M_z‖) in the coordinates of P_posdef",
                            {"lambda_min": float(evQ[0])}))
        if Pz is None:
            res = float("inf")
        else:
            Rz = Bz.T @ Pz - DHz
            res = float(_norm(Rz) / (_norm(Bz) * _norm(Pz))) if np.any(Rz) else 0.0
        extra = {} if raw_residual is None else {"solver_residual": float(raw_residual)}
        checks.append(Check("kyp_residual", res < tol["kyp_residual"], res, tol["kyp_residual"],
                            "<", "‖B_zᵀP_z − DH_z‖/(‖B_z‖‖P_z‖) in the coordinates of P_posdef", extra))
        if evP[0] > 0 and evP[-1] > 0:
            alpha = float(np.sqrt(evP[-1] / evP[0]))
            beta = float(evQ[0] / (2.0 * evP[-1]))
            try:
                epsP = float(0.5 * sla.eigh(Q, Pm, eigvals_only=True)[0])
            except (np.linalg.LinAlgError, ValueError):
                epsP = float("nan")
        if claim_decay:
            decay, dcheck = _confirm_decay(M, Bf, DH, epsP, wc, n_freq, requested_decay)
            checks.append(dcheck)
    return Certificate(P=Pm, Q=Q, M=M, H=H, D=Dv, lam_design=lamv, alpha=alpha, beta=beta,
                       eps_P=epsP, decay_rate=decay, checks=tuple(checks), label=label)


def _unit_free(P: np.ndarray, Q: np.ndarray, M: np.ndarray, Bf: np.ndarray, DH: np.ndarray):
    """``(S P S, S Q S, S⁻¹ M S, S⁻¹ B_f, DH S)`` with ``S = diag(P_ii)^(-1/2)``, or Nones.

    In these coordinates P has a unit diagonal, so the certificate's margins do not depend on
    the units the states are written in (a diagonal change of coordinates x = T z maps P to
    TPT and leaves S P S unchanged); ``None`` when some P_ii ≤ 0 (P is not positive definite).
    """
    dg = np.diag(P)
    if not np.all(np.isfinite(dg)) or np.any(dg <= 0):
        return None, None, None, None, None
    s = 1.0 / np.sqrt(dg)
    Pz = P * s[:, None] * s[None, :]
    Qz = Q * s[:, None] * s[None, :]
    Mz = M * s[None, :] / s[:, None]
    return 0.5 * (Pz + Pz.T), 0.5 * (Qz + Qz.T), Mz, Bf / s[:, None], DH * s[None, :]


def _confirm_decay(M: np.ndarray, Bf: np.ndarray, DH: np.ndarray, epsP: float, wc: float,
                   n_freq: int, requested: float | None) -> tuple[float, Check]:
    """Claim ε = ε_P·(1 − DECAY_BACKOFF) and confirm that T(s − ε) passes the SPR test."""
    tol = TOLERANCES["decay"]
    if not np.isfinite(epsP) or epsP <= 0:
        return float("nan"), Check("decay", False, float(epsP) / wc if np.isfinite(epsP) else -np.inf,
                                   tol, ">", "Lyapunov rate ½λmin(P⁻¹Q)/ω_c")
    n = M.shape[0]
    last = None
    for f in (1.0 - DECAY_BACKOFF, 0.99, 0.9, 0.5):
        eps = epsP * f
        Ms = M + eps * np.eye(n)
        hm, _ = hurwitz_margin(Ms)
        if hm <= 0:
            last = ("shifted M not Hurwitz", hm)
            continue
        fm = frequency_margin(Ms, Bf, DH, n_freq=max(200, n_freq // 3))
        lo = min(fm["min"], fm["high_freq"])
        if lo > TOLERANCES["spr_frequency"]:
            rel = eps / wc
            ok = rel > tol
            detail = "claimed decay ε/ω_c (T(s−ε) SPR confirmed)"
            extra: dict[str, Any] = {"decay_rate": float(eps), "eps_P": float(epsP),
                                     "shifted_spr_margin": float(lo)}
            if requested is not None and eps < requested * (1.0 - 1e-6):
                return eps, Check("decay", False, eps / wc, requested / wc, ">",
                                  f"claimed decay ε/ω_c below the requested {requested:.4g} 1/s",
                                  extra)
            return eps, Check("decay", ok, rel, tol, ">", detail, extra)
        last = ("shifted SPR margin", lo)
    return float("nan"), Check("decay", False, float(last[1]) if last else -np.inf, tol, ">",
                               f"decay not confirmed ({last[0] if last else '?'}) at ε ≤ ε_P = "
                               f"{epsP:.4g} 1/s")
