"""Controller synthesis: N with A + BN Hurwitz (SPEC §3 sign convention, Thm 6.4.2).

By certainty equivalence (Remark 6.4.1, Thm 6.4.2) any stabilising N combines with a
certified observer. Three methods:

* pole placement — python-control ``place`` (Tits–Yang via SciPy), falling back to
  ``acker`` for repeated poles of a single-input plant (library code);
* LQR — python-control ``lqr`` (library code);
* LMI (ours, SPEC §4): X ⪰ I, ``AX + XAᵀ + BW + WᵀBᵀ + 2μX ⪯ 0`` (decay rate μ) and,
  optionally, the Chilali–Gahinet conic-sector LMI
  ``[sinθ·S, cosθ·K; −cosθ·K, sinθ·S] ⪯ 0`` with ``S = AX + XAᵀ + BW + WᵀBᵀ``,
  ``K = AX − XAᵀ + BW − WᵀBᵀ`` and θ = arccos(ζ_min) (closed-loop damping ≥ ζ_min); N = WX⁻¹.
  Because the LMI is homogeneous, X ⪰ I is only a normalisation, and then ‖N‖₂ ≤ ‖W‖₂, so
  minimising ‖W‖ keeps the gain small and ``N_bound`` is a (sufficient) bound on ‖N‖₂.
  With ``vertices`` the LMI is imposed at every plant of a box (common X, W).

Every method returns only after :func:`check_controller` recomputed the closed-loop
eigenvalues (hand-written check, independent of the design method).

The controller convention is u = N x̂ with A + BN Hurwitz (N = −K of python-control).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .certificate import balance_scaling as _balance
from .errors import Check, SynthesisError
from .time_limit import after_solve, check_time, solver_options
from .solver_failures import panics_as_solver_errors

__all__ = ["ControllerDesign", "place_controller", "lqr_controller", "lmi_controller",
           "check_controller", "design_controller", "CONTROLLER_METHODS"]

CONTROLLER_METHODS = ("place", "lqr", "lmi")
_HURWITZ_TOL = 1e-12
_CACHE: dict[tuple, Any] = {}


@dataclass(frozen=True)
class ControllerDesign:
    """A verified state-feedback gain.

    Attributes
    ----------
    N : (q, n) ndarray
        Gain with u = N x (A + BN Hurwitz) [input units per state unit].
    method : str
        ``place``, ``lqr``, ``lmi`` or ``given``.
    poles : (n,) complex ndarray
        Eigenvalues of A + BN [1/s].
    decay_rate : float
        −max Re λ(A + BN) [1/s] (min over robust vertices).
    min_damping : float
        Smallest damping ratio of the closed-loop poles.
    checks : tuple of Check
    options : dict
        Design options used.
    """

    N: np.ndarray
    method: str
    poles: np.ndarray
    decay_rate: float
    min_damping: float
    checks: tuple[Check, ...]
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``N, method, poles (as [re, im] pairs), decay_rate, min_damping, checks, options``."""
        return {
            "N": self.N.tolist(),
            "method": self.method,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "decay_rate": float(self.decay_rate),
            "min_damping": float(self.min_damping),
            "checks": {c.name: c.to_dict() for c in self.checks},
            "options": {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.options.items()},
        }


def _mats(A: Any, B: Any) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise SynthesisError(f"A: expected a square matrix, got shape {A.shape}", kind="input")
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    if B.shape[0] != A.shape[0]:
        raise SynthesisError(f"B: expected {A.shape[0]} rows, got shape {B.shape}", kind="input")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise SynthesisError("A, B: non-finite entries", kind="input")
    return A, B


def _damping(p: np.ndarray) -> float:
    mags = np.abs(p)
    z = np.where(mags > 0, -p.real / np.where(mags > 0, mags, 1.0), 1.0)
    return float(np.min(z)) if z.size else 1.0


def check_controller(A: Any, B: Any, N: Any, *, decay: float | None = None,
                     min_damping: float | None = None, vertices: Sequence[tuple[Any, Any]] | None = None,
                     method: str = "given", options: dict[str, Any] | None = None) -> ControllerDesign:
    """Verify that A + BN is Hurwitz (and meets ``decay`` [1/s], ``min_damping``) at the nominal
    plant and every ``(A_v, B_v)`` vertex; raise :class:`SynthesisError` otherwise."""
    A, B = _mats(A, B)
    N = np.atleast_2d(np.asarray(N, dtype=float))
    if N.shape != (B.shape[1], A.shape[0]):
        if N.size == B.shape[1] * A.shape[0]:
            N = N.reshape(B.shape[1], A.shape[0])
        else:
            raise SynthesisError(f"N: expected shape ({B.shape[1]}, {A.shape[0]}), got {N.shape}", kind="input")
    plants = [("nominal", A, B)] + [(f"vertex {i}", *_mats(a, b)) for i, (a, b) in enumerate(vertices or [])]
    checks: list[Check] = []
    rates, damps = [], []
    poles_nom = None
    seen: dict[bytes, np.ndarray] = {}     # the poles of a closed loop met before (equal A + BN)
    for i, (label, Av, Bv) in enumerate(plants):
        check_time("checking the controller at the robust box's vertices", i, len(plants))
        Acl = Av + Bv @ N
        key = Acl.tobytes()
        p = seen.get(key)
        if p is None:
            p = seen[key] = np.linalg.eigvals(Acl)
        if poles_nom is None:
            poles_nom = p
        rho = float(np.max(np.abs(p))) or 1.0
        hm = float(-np.max(p.real) / rho)
        sfx = "" if label == "nominal" else f"_{label.replace(' ', '')}"
        checks.append(Check(f"controller_hurwitz{sfx}", hm > _HURWITZ_TOL, hm, _HURWITZ_TOL, ">",
                            f"−max Re λ(A+BN)/max|λ| ({label})"))
        rates.append(float(-np.max(p.real)))
        damps.append(_damping(p))
    rate, damp = min(rates), min(damps)
    if decay is not None and decay > 0:
        checks.append(Check("controller_decay", rate >= decay * (1 - 1e-6), rate / decay, 1 - 1e-6, ">",
                            f"−max Re λ(A+BN) / requested decay {decay:.4g} 1/s"))
    if min_damping is not None:
        checks.append(Check("controller_damping", damp >= min_damping - 1e-9, damp, min_damping - 1e-9, ">",
                            "smallest closed-loop damping ratio"))
    des = ControllerDesign(N=N, method=method, poles=poles_nom, decay_rate=rate, min_damping=damp,
                           checks=tuple(checks), options=dict(options or {}))
    for c in checks:
        if not c.passed:
            raise SynthesisError(f"controller check failed: {c.describe()}", kind="certificate", check=c)
    return des


def place_controller(A: Any, B: Any, poles: Sequence[complex]) -> ControllerDesign:
    """Pole placement (python-control ``place``; ``acker`` for repeated single-input poles).

    Parameters
    ----------
    A : (n, n) array
    B : (n, q) array
        Control input matrix.
    poles : sequence of complex
        Desired closed-loop eigenvalues (conjugate pairs) [1/s].
    """
    import control

    A, B = _mats(A, B)
    poles = np.asarray(poles, dtype=complex).ravel()
    if poles.size != A.shape[0]:
        raise SynthesisError(f"poles: expected {A.shape[0]} poles, got {poles.size}", kind="input")
    if np.any(poles.real >= 0):
        raise SynthesisError("poles: all requested poles must have negative real part", kind="input")
    try:
        K = np.asarray(control.place(A, B, poles), dtype=float)
    except Exception as exc:  # SciPy refuses multiplicity > rank(B)
        if B.shape[1] != 1:
            raise SynthesisError(f"pole placement failed: {exc}", kind="infeasible") from None
        try:
            K = np.asarray(control.acker(A, B, poles), dtype=float)
        except Exception as exc2:
            raise SynthesisError(f"pole placement failed: {exc2}", kind="infeasible") from None
    return check_controller(A, B, -K, method="place", options={"poles": [[p.real, p.imag] for p in poles]})


def lqr_controller(A: Any, B: Any, Q: Any = None, R: Any = None) -> ControllerDesign:
    """LQR (python-control ``lqr``) with weights Q (default I) and R (default I); N = −K."""
    import control

    A, B = _mats(A, B)
    n, q = A.shape[0], B.shape[1]
    Qm = np.eye(n) if Q is None else np.atleast_2d(np.asarray(Q, float))
    Rm = np.eye(q) if R is None else np.atleast_2d(np.asarray(R, float))
    try:
        K, _, _ = control.lqr(A, B, Qm, Rm)
    except Exception as exc:
        raise SynthesisError(f"LQR failed (is (A, B) stabilisable?): {exc}", kind="infeasible") from None
    return check_controller(A, B, -np.asarray(K, float), method="lqr",
                            options={"Q": Qm.tolist(), "R": Rm.tolist()})


def _distinct(plants: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """The plants ``(A, B)`` without those equal (to the bit) to one before them, in order."""
    seen: set[bytes] = set()
    out = []
    for Av, Bv in plants:
        key = Av.tobytes() + b"|" + Bv.tobytes() + repr((Av.shape, Bv.shape)).encode()
        if key not in seen:
            seen.add(key)
            out.append((Av, Bv))
    return out


def lmi_controller(A: Any, B: Any, *, decay: float = 0.0, min_damping: float | None = None,
                   N_bound: float | None = None, vertices: Sequence[tuple[Any, Any]] | None = None,
                   solver: str = "CLARABEL") -> ControllerDesign:
    """LMI state feedback with decay rate μ and optional conic damping region (SPEC §4).

    Parameters
    ----------
    A, B : arrays
        Nominal plant.
    decay : float
        Required decay rate μ ≥ 0 of the closed loop [1/s] (0: Hurwitz with a small relative
        margin 10⁻³·ρ(A)). Solved in balanced, time- and input-normalised coordinates.
    min_damping : float, optional
        Required damping ratio ζ_min ∈ (0, 1) of every closed-loop pole.
    N_bound : float, optional
        Sufficient bound ‖N‖₂ ≤ N_bound (via ‖W‖₂ ≤ N_bound with X ⪰ I).
    vertices : sequence of (A_v, B_v), optional
        Impose the LMIs at these plants too (common X, W). A plant equal to one before it (the
        corners of a robust box that differ only in friction parameters have the same A, B) adds
        the same constraint again and is left out of the program; the design is still checked
        at every vertex (:func:`check_controller`).
    """
    import cvxpy as cp

    A, B = _mats(A, B)
    n, q = A.shape[0], B.shape[1]
    verts = _distinct([(A, B)] + [_mats(a, b) for a, b in (vertices or [])])
    if decay < 0 or not math.isfinite(decay):
        raise SynthesisError("decay: must be ≥ 0", kind="input")
    if min_damping is not None and not (0.0 < min_damping < 1.0):
        raise SynthesisError("min_damping: must lie in (0, 1)", kind="input")
    # scaled coordinates: x = T z (balancing of A/ω), time by ω, input by β (‖B_s‖ = 1):
    # A_s = T⁻¹AT/ω, B_s = T⁻¹B/(ωβ), N_s = βNT, so A_s + B_sN_s = T⁻¹(A + BN)T/ω
    w = max(float(np.max(np.abs(np.linalg.eigvals(A)))), 1e-6)
    t = _balance(A / w)
    Bs0 = B / t[:, None] / w
    beta = float(np.linalg.norm(Bs0, 2)) or 1.0
    scaled = [((Av * t[None, :]) / t[:, None] / w, Bv / t[:, None] / (w * beta)) for Av, Bv in verts]
    mu = (decay * (1 + 2e-3) if decay > 0 else 1e-3 * w) / w
    cone = min_damping is not None
    key = ("ctrl", n, q, len(verts), cone, N_bound is not None, solver.upper())
    st = _CACHE.get(key)
    if st is None:
        X = cp.Variable((n, n), symmetric=True)
        W = cp.Variable((q, n))
        mu_p = cp.Parameter(nonneg=True)
        kap = cp.Parameter(nonneg=True) if N_bound is not None else None
        pars = []
        cons = [X >> np.eye(n)]
        for i in range(len(verts)):
            check_time("building the controller LMI at the robust box's vertices", i, len(verts))
            Ap, Bp = cp.Parameter((n, n)), cp.Parameter((n, q))
            S = Ap @ X + X @ Ap.T + Bp @ W + W.T @ Bp.T
            cons.append(0.5 * (S + S.T) + 2 * mu_p * X << 0)
            entry = {"A": Ap, "B": Bp}
            if cone:
                As, Ac = cp.Parameter((n, n)), cp.Parameter((n, n))
                Bs, Bc = cp.Parameter((n, q)), cp.Parameter((n, q))
                Ss = As @ X + X @ As.T + Bs @ W + W.T @ Bs.T
                Kc = Ac @ X - X @ Ac.T + Bc @ W - W.T @ Bc.T
                Mx = cp.bmat([[Ss, Kc], [-Kc, Ss]])
                cons.append(0.5 * (Mx + Mx.T) << 0)
                entry.update(As=As, Ac=Ac, Bs=Bs, Bc=Bc)
            pars.append(entry)
        if kap is not None:
            cons.append(cp.sigma_max(W) <= kap if q > 1 else cp.norm(cp.vec(W, order="F"), 2) <= kap)
        prob = cp.Problem(cp.Minimize(cp.norm(cp.vec(W, order="F"), 2)), cons)
        st = _CACHE[key] = {"X": X, "W": W, "mu": mu_p, "kap": kap, "pars": pars, "prob": prob}
    st["mu"].value = mu
    if st["kap"] is not None:
        # ‖N‖ = ‖N_s T⁻¹‖/β ≤ ‖W_s‖/(β min t) (X_s ⪰ I)
        st["kap"].value = float(N_bound) * beta * float(np.min(t))
    th = math.acos(min_damping) if cone else 0.0
    for (Av, Bv), entry in zip(scaled, st["pars"]):
        entry["A"].value, entry["B"].value = Av, Bv
        if cone:
            entry["As"].value, entry["Ac"].value = math.sin(th) * Av, math.cos(th) * Av
            entry["Bs"].value, entry["Bc"].value = math.sin(th) * Bv, math.cos(th) * Bv
    const = cp.CLARABEL if solver.upper() == "CLARABEL" else cp.SCS
    what = (f"decay {decay:.4g} 1/s" + (f", damping ≥ {min_damping:.3g}" if cone else "") +
            (f", ‖N‖ ≤ {N_bound:.4g}" if N_bound is not None else ""))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            with panics_as_solver_errors():
                st["prob"].solve(solver=const, warm_start=False, **solver_options(solver))
    except cp.error.SolverError:
        after_solve("solver_error")
        raise SynthesisError(f"controller LMI: solver {solver} failed to converge for {what}", kind="solver") from None
    status = str(st["prob"].status)
    after_solve(status)
    if status not in ("optimal", "optimal_inaccurate") or st["X"].value is None:
        raise SynthesisError(f"controller LMI infeasible (status '{status}') for {what}", kind="infeasible")
    Xv = np.asarray(st["X"].value, float)
    Ns = np.linalg.solve(Xv.T, np.asarray(st["W"].value, float).T).T  # W X⁻¹
    N = Ns / t[None, :] / beta
    return check_controller(A, B, N, decay=decay if decay > 0 else None, min_damping=min_damping,
                            vertices=vertices, method="lmi",
                            options={"decay": decay, "min_damping": min_damping, "N_bound": N_bound,
                                     "solver_status": status})




def design_controller(A: Any, B: Any, method: str | Any = "lqr", **options: Any) -> ControllerDesign:
    """Dispatch: ``method`` in ``place`` (needs ``poles``), ``lqr`` (``Q``, ``R``), ``lmi``
    (``decay``, ``min_damping``, ``N_bound``, ``vertices``), or an explicit gain array N."""
    if not isinstance(method, str):
        return check_controller(A, B, method, vertices=options.get("vertices"), method="given")
    if method == "place":
        if "poles" not in options:
            raise SynthesisError("controller 'place' needs options['poles']", kind="input")
        return place_controller(A, B, options["poles"])
    if method == "lqr":
        return lqr_controller(A, B, options.get("Q"), options.get("R"))
    if method == "lmi":
        return lmi_controller(A, B, decay=float(options.get("decay", 0.0)),
                              min_damping=options.get("min_damping"), N_bound=options.get("N_bound"),
                              vertices=options.get("vertices"), solver=options.get("solver", "CLARABEL"))
    raise SynthesisError(f"controller: unknown method {method!r} (use {', '.join(CONTROLLER_METHODS)} or an array)",
                         kind="input")
