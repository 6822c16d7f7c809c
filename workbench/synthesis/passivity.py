"""Strict positive realness of a python-control system, by a scaled KYP LMI (SPEC §4; ours).

:func:`is_spr` answers "is T(s) = C(sI − A)⁻¹B + D strictly positive real?" for a square,
continuous-time :class:`control.StateSpace` or :class:`control.TransferFunction` (or an
``(A, B, C, D)`` tuple), with the margin that makes the answer trustworthy. What is ours: the
scaling and the margin; cvxpy + Clarabel solve the LMI.

The test (KYP lemma, strict form; Khalil, *Nonlinear Systems*, Lemma 6.3): T is SPR with
margin β > 0 — T(s − β) is positive real and A + βI is Hurwitz — iff some P ≻ 0 satisfies ::

    [ P(A + βI) + (A + βI)ᵀP    PB − Cᵀ     ]
    [ BᵀP − C                   −(D + Dᵀ)   ]  ⪯ 0.

The largest such β is found by bisection (a generalised eigenvalue problem). The LMI is
solved after scaling time by ω = max |λ(A)| (or ‖A‖ when A is nilpotent, 1 for A = 0), the
states by a diagonal T and the input/output pair by a common factor g (T(s) → g²T(s)), T and
g minimising Σ (log |entry|)² of the scaled (A, B, C, D) — the unit-free coordinates of
:class:`workbench.synthesis.kyp.UnitScaling` for this problem. None of these change SPR, so
the answer and the relative margin β/ω do not depend on the units: A·10¹² (a system 10¹²
times faster) gets the same margin in 1/s × 10¹² and the same verdict.

A realisation with a mode on or right of the imaginary axis is never SPR here (P ≻ 0 and
the (1,1) block force A + βI Hurwitz), also when that mode is uncontrollable or unobservable
— the internal (state-space) reading of SPR that the observer theorem of SPEC §4 needs.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SynthesisError
from .time_limit import after_solve, solver_options
from .solver_failures import panics_as_solver_errors

__all__ = ["SPRResult", "is_spr", "SPR_MARGIN_REL"]

#: β/ω below this is "not strictly" (the boundary of the PR set, to the solver's accuracy 1e-8)
SPR_MARGIN_REL = 1e-6
_BISECTIONS = 40


@dataclass(frozen=True)
class SPRResult:
    """Outcome of :func:`is_spr`.

    Attributes
    ----------
    spr : bool
        T(s) is strictly positive real with relative margin ``margin_rel > SPR_MARGIN_REL``.
    margin : float
        The largest β [1/s] with T(s − β) positive real and A + βI Hurwitz (0 when none; to
        the bisection's relative accuracy 1e-9 of ω).
    margin_rel : float
        ``margin / omega`` (unit-free).
    omega : float
        The time scale ω of the system [1/s].
    P : ndarray or None
        A KYP matrix at 0.9·margin, in the original coordinates.
    """

    spr: bool
    margin: float
    margin_rel: float
    omega: float
    P: np.ndarray | None = None

    def __bool__(self) -> bool:
        return self.spr

    def to_dict(self) -> dict[str, Any]:
        return {"spr": self.spr, "margin": self.margin, "margin_rel": self.margin_rel, "omega": self.omega,
                "threshold_rel": SPR_MARGIN_REL}


def _abcd(sys: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if isinstance(sys, tuple) and len(sys) == 4:
        A, B, C, D = (np.atleast_2d(np.asarray(x, float)) for x in sys)
        if A.size == 0:
            A = np.zeros((0, 0))
        return A, B, C, D
    import control

    if isinstance(sys, control.TransferFunction) or not isinstance(sys, control.StateSpace):
        try:
            sys = control.ss(sys)
        except Exception as exc:  # noqa: BLE001 - any conversion failure is bad input
            raise SynthesisError(f"sys: not a python-control LTI system ({exc})", kind="input") from None
    if not control.isctime(sys):
        raise SynthesisError(f"sys: a continuous-time system is needed, got dt = {sys.dt}", kind="input")
    return (np.asarray(sys.A, float), np.asarray(sys.B, float), np.asarray(sys.C, float),
            np.asarray(sys.D, float))


def _scaling(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: float):
    """log least-squares state scaling t and in/out factor g of the time-scaled system."""
    n = A.shape[0]
    rows, rhs = [], []

    def add(val: float, coef: dict[int, float], const: float) -> None:
        if val != 0.0 and math.isfinite(val):
            r = np.zeros(n + 1)
            for j, c in coef.items():
                r[j] += c
            rows.append(r)
            rhs.append(-(math.log(abs(val)) + const))

    lw = math.log(w)
    for i in range(n):
        for j in range(n):
            if i != j:
                add(A[i, j], {j: 1.0, i: -1.0}, -lw)       # A_ij t_j/(t_i ω)
        for k in range(B.shape[1]):
            add(B[i, k], {n: 1.0, i: -1.0}, -lw)           # g B_ik/(t_i ω)
    for r_ in range(C.shape[0]):
        for j in range(n):
            add(C[r_, j], {j: 1.0, n: 1.0}, 0.0)           # g C_rj t_j
        for k in range(D.shape[1]):
            add(D[r_, k], {n: 2.0}, 0.0)                   # g² D
    if not rows:
        return np.ones(n), 1.0
    x = np.clip(np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0], -300.0, 300.0)
    return np.exp(x[:n]), float(np.exp(x[n]))


def is_spr(sys: Any, *, solver: str = "CLARABEL") -> SPRResult:
    """Is the square continuous-time system ``sys`` strictly positive real? (module docstring)

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or (A, B, C, D)
        Square (as many inputs as outputs), continuous time.
    solver : {"CLARABEL", "SCS"}
        The conic solver of cvxpy (Clarabel by default, as everywhere in the workbench).

    Returns
    -------
    SPRResult
        Truthy iff SPR; ``margin`` the largest β with T(s − β) PR [1/s], ``margin_rel`` = β/ω.

    Raises
    ------
    SynthesisError
        ``input`` for a non-square or discrete-time system or one that is not an LTI object.

    Examples
    --------
    >>> import control
    >>> r = is_spr(control.tf([1], [1, 2]))          # 1/(s + 2): SPR, margin up to the pole at −2
    >>> bool(r), round(r.margin, 6)
    (True, 2.0)
    >>> bool(is_spr(control.tf([1], [1, -2])))       # unstable
    False
    """
    import cvxpy as cp
    from .kyp import _solver_const

    A, B, C, D = _abcd(sys)
    n = A.shape[0]
    m = D.shape[0]
    if D.shape[0] != D.shape[1] or (n and (B.shape[1] != m or C.shape[0] != m)):
        raise SynthesisError(f"sys: strict positive realness needs a square system, got {D.shape[0]} outputs "
                             f"and {D.shape[1]} inputs", kind="input")
    if n == 0:
        s = np.linalg.eigvalsh(0.5 * (D + D.T))[0] if m else 0.0
        return SPRResult(bool(s > 0), math.inf if s > 0 else 0.0, math.inf if s > 0 else 0.0, 1.0)
    ev = np.linalg.eigvals(A)
    w = float(np.max(np.abs(ev)))
    if w <= 0:
        w = float(np.linalg.norm(A, 2)) or 1.0
    abscissa = -float(np.max(ev.real))
    if abscissa <= 0:   # a mode on or right of the jω axis: A + βI is never Hurwitz for β > 0
        return SPRResult(False, 0.0, 0.0, w)
    t, g = _scaling(A, B, C, D, w)
    As = (A * t[None, :]) / t[:, None] / w
    Bs = g * B / t[:, None] / w
    Cs = g * C * t[None, :]
    Ds = g * g * D
    Pv = cp.Variable((n, n), symmetric=True)
    beta = cp.Parameter(nonneg=True)
    X = Pv @ As + As.T @ Pv + 2 * beta * Pv
    Mx = cp.bmat([[X, Pv @ Bs - Cs.T], [Bs.T @ Pv - Cs, -(Ds + Ds.T)]])
    tau = 1e-9 * max(float(np.linalg.norm(Cs)) / max(float(np.linalg.norm(Bs)), 1e-300), 1e-300) \
        if np.any(Bs) else 1e-9
    tau = min(tau, 1e-6)
    prob = cp.Problem(cp.Minimize(0), [Pv >> tau * np.eye(n), 0.5 * (Mx + Mx.T) << 0])
    const = _solver_const(solver)

    def feasible(b: float) -> np.ndarray | None:
        beta.value = b
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                with panics_as_solver_errors():
                    prob.solve(solver=const, warm_start=False, **solver_options(solver))
        except cp.error.SolverError:
            after_solve("solver_error")
            return None
        after_solve(prob.status)
        if prob.status != "optimal" or Pv.value is None:
            return None
        return np.asarray(Pv.value, float)

    hi = abscissa / w            # β_s < −max Re λ(A_s)
    lo = 0.0
    P_lo = None
    b0 = SPR_MARGIN_REL * 0.5
    if b0 < hi:
        P_lo = feasible(b0)
        if P_lo is not None:
            lo = b0
    if P_lo is None:
        return SPRResult(False, 0.0, 0.0, w)
    for _ in range(_BISECTIONS):
        if hi - lo <= 1e-9 * max(hi, 1e-300):
            break
        mid = 0.5 * (lo + hi)
        if feasible(mid) is not None:
            lo = mid
        else:
            hi = mid
    Pin = feasible(0.9 * lo)
    Ps = Pin if Pin is not None else P_lo
    P = Ps / t[:, None] / t[None, :] / w   # P = T⁻¹P_sT⁻¹/ω: then PB − Cᵀ = (T⁻¹(P_sB_s − C_sᵀ))/g
    return SPRResult(bool(lo > SPR_MARGIN_REL * 0.999), float(lo * w), float(lo), w, 0.5 * (P + P.T))
