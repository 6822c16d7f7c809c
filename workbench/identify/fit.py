"""IDIM-LS fits of the rigid 1-DOF inverse dynamic model u = J·a + Fv·v + F(v) + offset.

The friction part F is one of the workbench's static laws (SPEC §1, names as in the scenario
format): ``coulomb`` (Fc·sign v, with Fv the viscous term), ``asymmetric`` (Fc⁺ for v > 0,
−Fc⁻ for v < 0: the same fit as ``coulomb`` with its offset, since a constant force and the two
levels are collinear; reported as Fc_pos = Fc + offset, Fc_neg = Fc − offset), ``stribeck-exp``
(Fc + (Fs − Fc)·exp(−|v/vs|^δ)) [6.3] and ``stribeck-rational`` (Fc + (Fs − Fc)/(1 + |v/vs|^δ))
[6.4], δ fixed or free.

The model is linear in (J, Fv, Fc, Fs − Fc, offset) for given (vs, δ): Coulomb+viscous is one
linear least-squares solve; the Stribeck laws are a separable nonlinear least-squares problem,
solved by variable projection (the linear parameters eliminated by a solve inside the residual;
the constraint Fs ≥ Fc of the law is kept: where the unconstrained drop is negative the
constrained optimum is the Coulomb fit)
with :func:`scipy.optimize.least_squares` over (log vs, log δ), started from the best point of a
grid. The covariance is the autocorrelation-consistent sandwich of :mod:`workbench.identify.hac`
(:func:`~workbench.identify.hac.ar_covariance` by default) with the full Jacobian at the optimum.

Examples
--------
>>> import numpy as np
>>> from workbench.identify.fit import fit_law
>>> rng = np.random.default_rng(1)
>>> v = rng.uniform(-1, 1, 4000); a = rng.standard_normal(4000)
>>> u = 2.0 * a + 0.5 * v + 1.5 * np.sign(v) - 0.2 + 0.01 * rng.standard_normal(4000)
>>> f = fit_law("coulomb", a, v, u, np.ones(4000, bool))
>>> [round(f.theta[k], 2) for k in ("J", "Fv", "Fc", "offset")]
[2.0, 0.5, 1.5, -0.2]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.errors import IdentificationError
from workbench.identify.hac import ar_covariance, newey_west

__all__ = ["LAWS", "STRIBECK_LAWS", "LawFit", "fit_law", "shape", "shape_derivatives"]

#: law names accepted by the identification (the scenario format's names)
LAWS = ("coulomb", "asymmetric", "stribeck-exp", "stribeck-rational")
STRIBECK_LAWS = ("stribeck-exp", "stribeck-rational")
#: bounds of a free shaping exponent δ
DELTA_BOUNDS = (0.3, 6.0)


def shape(law: str, s: np.ndarray, vs: float, delta: float) -> np.ndarray:
    """The Stribeck shape of ``law`` at speeds ``s`` ≥ 0: exp(−r^δ) [6.3] or 1/(1 + r^δ) [6.4], r = s/vs."""
    r = np.asarray(s, dtype=float) / vs
    rd = r ** delta
    return np.exp(-rd) if law == "stribeck-exp" else 1.0 / (1.0 + rd)


def shape_derivatives(law: str, s: np.ndarray, vs: float, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """(∂shape/∂vs, ∂shape/∂δ) at speeds ``s``."""
    r = np.asarray(s, dtype=float) / vs
    rd = r ** delta
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = np.where(r > 0, np.log(np.where(r > 0, r, 1.0)), 0.0)
    if law == "stribeck-exp":
        g = np.exp(-rd)
        return g * delta * rd / vs, -g * rd * lr
    g2 = 1.0 / (1.0 + rd) ** 2
    return delta * rd * g2 / vs, -rd * lr * g2


@dataclass(frozen=True)
class LawFit:
    """One fitted law (before the identifiability judgement).

    Attributes
    ----------
    law : str
        Law name; ``delta_fixed`` the fixed δ (None: free or not a Stribeck law).
    names : tuple[str, ...]
        Parameter names in the order of ``cov``: J, Fv, Fc, [Fs, vs, delta], offset.
    theta : dict
        Estimates (Fs = Fc + (Fs − Fc)).
    cov : (k, k) ndarray
        HAC covariance of ``names`` (Fs row/column: of Fs itself).
    cov_ols : (k, k) ndarray
        Ordinary LS covariance, for comparison.
    residual : (N,) ndarray
        u − û on the time grid (0 at unused samples).
    predicted : (N,) ndarray
        û at every sample (also the unused ones).
    hac : dict
        Bandwidth rule and lags.
    condition : float
        Condition number of the column-scaled Jacobian (information matrix conditioning).
    drop_cov : float
        HAC variance of the Stribeck drop Fs − Fc (NaN for laws without one).
    """

    law: str
    delta_fixed: float | None
    names: tuple[str, ...]
    theta: dict[str, float]
    cov: np.ndarray
    cov_ols: np.ndarray
    residual: np.ndarray
    predicted: np.ndarray
    hac: dict[str, Any]
    condition: float
    sse: float
    drop_var: float = float("nan")
    notes: tuple[str, ...] = field(default_factory=tuple)


def _columns(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.column_stack([a, v, np.sign(v), np.ones_like(v)])


def _condition(Jm: np.ndarray) -> float:
    norms = np.linalg.norm(Jm, axis=0)
    if np.any(norms == 0):
        return float("inf")
    sv = np.linalg.svd(Jm / norms, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")


def _finish(law: str, delta_fixed: float | None, names: tuple[str, ...], theta: dict[str, float],
            Jfull: np.ndarray, u: np.ndarray, pred: np.ndarray, used: np.ndarray, lags: int | None,
            T: np.ndarray | None = None, notes: tuple[str, ...] = (), prewhiten: bool = True,
            covariance: str = "ar", za: np.ndarray | None = None) -> LawFit:
    e = np.where(used, u - pred, 0.0)
    Jm = np.where(used[:, None], Jfull, 0.0)
    Zm = None
    if za is not None:         # instruments: the Jacobian with the acceleration column replaced
        Zm = Jm.copy()
        Zm[:, 0] = np.where(used, za, 0.0)
    if covariance == "ar":
        cov, info = ar_covariance(Jm, e, Z=Zm)
    elif covariance == "newey-west":
        if Zm is not None:
            raise ValueError("covariance='newey-west' is for least squares (no instrument)")
        cov, info = newey_west(Jm, e, lags, prewhiten=prewhiten)
    else:
        raise ValueError(f"covariance: expected 'ar' or 'newey-west', got {covariance!r}")
    ols = info.pop("ols_cov")
    drop_var = float("nan")
    if T is not None:          # raw parameters → reported ones (Fs = Fc + drop)
        drop_var = float(cov[3, 3])
        cov, ols = T @ cov @ T.T, T @ ols @ T.T
    return LawFit(law=law, delta_fixed=delta_fixed, names=names, theta=theta, cov=cov, cov_ols=ols,
                  residual=e, predicted=pred, hac=info, condition=_condition(Jm[used]),
                  sse=float(e @ e), drop_var=drop_var, notes=notes)


def fit_law(law: str, a: np.ndarray, v: np.ndarray, u: np.ndarray, used: np.ndarray, *,
            delta: float | None = None, lags: int | None = None, prewhiten: bool = True,
            covariance: str = "ar", za: np.ndarray | None = None) -> LawFit:
    """Fit ``law`` to u = J·a + Fv·v + F(v) + offset on the samples ``used`` (module docstring).

    Parameters
    ----------
    law
        One of :data:`LAWS`.
    a, v, u
        Acceleration [m/s²], velocity [m/s], force [N] on the time grid.
    used
        Boolean mask of the samples in the fit (|v| above the exclusion threshold, off the borders).
    delta
        Stribeck laws: the fixed δ, or ``None`` to estimate it.
    lags
        Newey–West bandwidth (``None``: the Andrews rule).
    prewhiten
        Newey–West: VAR(1) prewhitening of the scores (:func:`~workbench.identify.hac.newey_west`).
    covariance
        ``"ar"`` (default): :func:`~workbench.identify.hac.ar_covariance`, the Toeplitz covariance
        of an AR model of the residuals, bias-corrected; ``"newey-west"``: the kernel estimate.
    za
        Instrument for the acceleration column (e.g. the reference's filtered acceleration, which
        the disturbance does not move): the linear parameters are then the instrumental-variable
        solution of Zᵀ(u − Xθ) = 0 (Z = X with its acceleration column replaced by ``za``) instead of
        least squares. ``None``: least squares.
    """
    if law not in LAWS:
        raise ValueError(f"--law: unknown law {law!r} (choose from auto, {', '.join(LAWS)})")
    X = _columns(a, v)
    Xu, uu = X[used], u[used]
    if Xu.shape[0] < 10 * X.shape[1]:
        raise IdentificationError(f"only {Xu.shape[0]} samples with |v| above the exclusion threshold; "
                                  "the record has too little motion to identify from")
    Z = X.copy()
    if za is not None:
        Z[:, 0] = za
    if law in ("coulomb", "asymmetric"):
        Zu = Z[used]
        beta = np.linalg.solve(Zu.T @ Xu, Zu.T @ uu)
        theta = dict(zip(("J", "Fv", "Fc", "offset"), map(float, beta)))
        return _finish(law, None, ("J", "Fv", "Fc", "offset"), theta, X, u, X @ beta, used, lags,
                       prewhiten=prewhiten, covariance=covariance, za=za)
    return _fit_stribeck(law, X, Z, v, u, used, delta, lags, prewhiten, covariance, za)


def _fit_stribeck(law: str, X: np.ndarray, Z: np.ndarray, v: np.ndarray, u: np.ndarray, used: np.ndarray,
                  delta: float | None, lags: int | None, prewhiten: bool = True,
                  covariance: str = "ar", za: np.ndarray | None = None) -> LawFit:
    from scipy.optimize import least_squares

    s_all = np.abs(v)
    su, Xu, Zu, uu, sg = s_all[used], X[used], Z[used], u[used], np.sign(v[used])
    free = delta is None

    # blocks of the normal (or instrumental) equations of the fixed columns (a, v, sign v, 1):
    # only the shape column changes; the shape column is its own instrument
    G0 = Zu.T @ Xu
    b0 = Zu.T @ uu
    ls = np.log(np.maximum(su, 1e-300))
    b_c = np.linalg.solve(G0, b0)
    coulomb = np.array([b_c[0], b_c[1], b_c[2], 0.0, b_c[3]])
    r_coulomb = uu - Xu @ b_c

    def solve(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        vs = math.exp(p[0])
        d = math.exp(p[1]) if free else float(delta)
        rd = np.exp(d * (ls - p[0]))                   # (|v|/vs)^δ
        g = np.exp(-rd) if law == "stribeck-exp" else 1.0 / (1.0 + rd)
        c = sg * g
        G = np.empty((5, 5))
        G[:4, :4] = G0
        G[:4, 4] = Zu.T @ c
        G[4, :4] = c @ Xu
        G[4, 4] = c @ c
        rhs = np.r_[b0, c @ uu]
        try:
            beta4 = np.linalg.solve(G, rhs)
        except np.linalg.LinAlgError:
            beta4 = np.linalg.lstsq(G, rhs, rcond=None)[0]
        if beta4[4] < 0:
            # the law needs Fs >= Fc: with a negative drop the constrained optimum has drop = 0,
            # the Coulomb fit (so a rising curve cannot masquerade as a Stribeck dip)
            return coulomb, r_coulomb
        r = uu - Xu @ beta4[:4] - c * beta4[4]
        # order (J, Fv, Fc, drop, offset)
        return np.array([beta4[0], beta4[1], beta4[2], beta4[4], beta4[3]]), r

    lo_s, hi_s = float(np.min(su)), float(np.percentile(su, 99))
    grid_vs = np.geomspace(max(lo_s, 1e-12) * 0.3, hi_s, 16)
    grid_d = (1.0, 2.0) if free else (float(delta),)
    best = None
    for vs in grid_vs:
        for d in grid_d:
            p = np.array([math.log(vs)] + ([math.log(d)] if free else []))
            r = solve(p)[1]
            sse = float(r @ r)
            if best is None or sse < best[0]:
                best = (sse, p)
    assert best is not None
    lb = [math.log(lo_s * 0.01 + 1e-300)] + ([math.log(DELTA_BOUNDS[0])] if free else [])
    ub = [math.log(hi_s * 10.0)] + ([math.log(DELTA_BOUNDS[1])] if free else [])
    p0 = np.clip(best[1], np.array(lb) + 1e-9, np.array(ub) - 1e-9)
    sol = least_squares(lambda p: solve(p)[1], p0, bounds=(lb, ub), x_scale=1.0, method="trf",
                        xtol=1e-10, ftol=1e-12, gtol=1e-12, max_nfev=200)
    beta, _ = solve(sol.x)
    vs = math.exp(sol.x[0])
    d = math.exp(sol.x[1]) if free else float(delta)
    J, Fv, Fc, drop, off = map(float, beta)
    # full Jacobian of û w.r.t. (J, Fv, Fc, drop, offset, vs[, δ]) on the time grid
    sgn = np.sign(v)
    g = shape(law, s_all, vs, d)
    dvs, dd = shape_derivatives(law, s_all, vs, d)
    cols = [X[:, 0], X[:, 1], sgn, sgn * g, X[:, 3], drop * sgn * dvs] + ([drop * sgn * dd] if free else [])
    Jfull = np.column_stack(cols)
    pred = J * X[:, 0] + Fv * X[:, 1] + sgn * (Fc + drop * g) + off
    names = ("J", "Fv", "Fc", "Fs", "offset", "vs") + (("delta",) if free else ())
    k = len(names)
    T = np.eye(k)
    T[3, 2] = 1.0          # Fs = Fc + drop
    theta = {"J": J, "Fv": Fv, "Fc": Fc, "Fs": Fc + drop, "offset": off, "vs": vs}
    notes: list[str] = []
    if free:
        theta["delta"] = d
        if not (DELTA_BOUNDS[0] * 1.001 < d < DELTA_BOUNDS[1] * 0.999):
            notes.append(f"delta at its bound {d:.3g} (searched {DELTA_BOUNDS[0]}..{DELTA_BOUNDS[1]})")
    if vs <= lo_s * 0.0101 or vs >= hi_s * 9.99:
        notes.append(f"vs at its search bound {vs:.3g}")
    return _finish(law, None if free else float(delta), names, theta, Jfull, u, pred, used, lags, T=T,
                   notes=tuple(notes), prewhiten=prewhiten, covariance=covariance, za=za)
