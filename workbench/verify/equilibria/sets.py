"""Equilibrium sets of the frictional closed loops and the steady-state error bound.

Every structure S1–S6 (SPEC §3) reduces to the closed loop of ``docs/ARCHITECTURE.md``

    ż = A z − b·F(c·z) + d·s·F̂(g·z),

with the true friction ``F`` set-valued at the contact velocity ``v = c·z = 0`` (rest interval
``[−Fs⁻, Fs⁺]``) and the compensation ``F̂`` a single-valued function of ``w = g·z`` away from
``w = 0`` and ``F̂(0) = clip(h·z, rest interval of the compensation law)`` at ``w = 0``.

This module provides

* the closed-form equilibrium sets of the thesis, one function per structure:
  :func:`flexible_servo_set` (S1, [3.5]), :func:`observer_feedback_set` (S2, [3.10]–[3.13], also
  the uncompensated S5 loop), :func:`full_order_observer_set` (S3, [4.12]–[4.13]),
  :func:`reduced_order_observer_set` (S4, [5.14]–[5.17], [5.23]–[5.24]), :func:`spr_design_set`
  (S5, Theorem 6.4.2) and :func:`pd_compensation_set` (S6, [7.12]);
* a general numerical computation of the equilibrium inclusion of any ``ClosedLoop``:
  :func:`compute_equilibria`;
* the steady-state error bound on the controlled position: :func:`steady_state_bound`,
  :func:`steady_state_report`;
* the S4 bound-versus-observer-gain curves of thesis §5.4–5.5 (Figure 5.4):
  :func:`s4_critical_gains`, :func:`s4_bound_vs_L`, :data:`THESIS_5_5`;
* local stability of an equilibrium set by perturbation (thesis §3.2.2):
  :func:`perturbation_stability` (needs ``workbench.verify.simulation.simulator``; everything else here is
  analytic/numeric and does not).

All sets are :class:`EquilibriumSet` values made of :class:`EquilibriumPiece` pieces (points,
segments, curves parametrised by the compensation velocity, and — only in degenerate loops —
polygons). Units are those of the loop's state (rad, rad/s, m, m/s) and forces (N or N·m).

Kernel row layout (``friction``/``compensation`` arrays, shape (2, 6)): columns
``KIND, FC, FS, VS, DELTA, FV``; row 0 is the v > 0 branch ``+g⁺(v)``, row 1 the v < 0 branch
``−g⁻(|v|)``; KIND 0 Coulomb (+viscous, +static), 1 exponential Stribeck, 2 rational Stribeck,
3 square-root law (FC holds Fd) — SPEC §1, [2.6]–[2.9], [6.3]–[6.4].
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from workbench.io import to_jsonable
from workbench.models.friction import (COL_FC as FC, COL_FS as FS, COL_FV as FV,
                                       COL_KIND as KIND, COL_VS as VS, branch_force, branch_slope, kernel_kind)
from workbench.models.structures import S1, S2, S3, S4, S5, S6, register_aspect
from workbench.verify.simulation.aot import kernels as _kernels

__all__ = [
    "EquilibriaStatus",
    "signed_force",
    "rest_interval_from_kernel",
    "min_branch_slope",
    "EquilibriumPiece",
    "EquilibriumSet",
    "flexible_servo_set",
    "observer_feedback_set",
    "full_order_observer_set",
    "reduced_order_observer_set",
    "spr_design_set",
    "pd_compensation_set",
    "compute_equilibria",
    "steady_state_bound",
    "steady_state_report",
    "THESIS_5_5",
    "s4_critical_gains",
    "s4_bound_vs_L",
    "PerturbationStudy",
    "perturbation_stability",
]

# --------------------------------------------------------------------------------------------
# Friction kernel helpers: g(s) and dg/ds are workbench.models.friction's NumPy reference
# --------------------------------------------------------------------------------------------

_DEFAULT_GRID = 3000


def _kernel(params: Any) -> np.ndarray:
    """Return kernel parameters as a float (2, 6) array (accepts a law with ``kernel_params``)."""
    if hasattr(params, "kernel_params"):
        params = params.kernel_params()
    arr = np.asarray(params, dtype=float)
    if arr.shape == (6,):
        arr = np.vstack([arr, arr])
    if arr.shape != (2, 6):
        raise ValueError(f"kernel params must have shape (2, 6), got {arr.shape}")
    return arr


def signed_force(params: Any, w: Any) -> np.ndarray:
    """Signed branch force of a law: +g⁺(w) for w > 0, −g⁻(|w|) for w < 0, 0 at w = 0.

    Parameters
    ----------
    params : array_like, shape (2, 6)
        Kernel parameters.
    w : float or array_like
        Velocity [rad/s].

    Returns
    -------
    numpy.ndarray
        Force [N·m]; exactly 0 at w = 0 (the value at rest is set-valued, see
        :func:`rest_interval_from_kernel`).
    """
    p = _kernel(params)
    w = np.asarray(w, dtype=float)
    out = np.zeros_like(w)
    pos = w > 0
    neg = w < 0
    if np.any(pos):
        out[pos] = branch_force(p[0], w[pos])
    if np.any(neg):
        out[neg] = -branch_force(p[1], -w[neg])
    return out


def rest_interval_from_kernel(params: Any) -> tuple[float, float]:
    """Rest (stick) interval ``(−Fs⁻, Fs⁺)`` of a law from its kernel rows (SPEC §1, [2.5]).

    For KIND 0 (Coulomb / Coulomb + static) the bound is max(FC, FS); for the Stribeck and
    square-root laws it is FS (= g(0+)).
    """
    p = _kernel(params)
    return (-kernel_kind(p[1, KIND]).rest_bound(p[1]), kernel_kind(p[0, KIND]).rest_bound(p[0]))


def min_branch_slope(row: Sequence[float]) -> float:
    """Most negative slope of a smooth branch, λ of [6.5] for that branch [N·m·s/rad].

    Computed numerically (dense logarithmic grid over s/VS ∈ [1e−8, 1e3] refined with a bounded
    scalar minimiser) from the analytic derivative, so it is an independent check of the
    closed forms of SPEC §1 ([5.12], [5.13], [6.6], [6.7]). Includes the row's FV. Returns
    −inf for the square-root law and for δ < 1 (no finite sector bound).
    """
    row = np.asarray(row, dtype=float)
    closed = kernel_kind(row[KIND]).min_slope(row)
    if closed is not None:
        return float(closed)
    vs = row[VS]
    s = vs * np.geomspace(1e-8, 1e3, 4001)
    d = branch_slope(row, s)
    i = int(np.argmin(d))
    lo = s[max(i - 1, 0)]
    hi = s[min(i + 1, len(s) - 1)]
    if hi > lo:
        from scipy import optimize  # lazily: scipy.optimize costs ~0.4 s to import
        res = optimize.minimize_scalar(
            lambda x: float(branch_slope(row, x)), bounds=(lo, hi), method="bounded",
            options={"xatol": 1e-14 * vs},
        )
        return float(min(res.fun, d[i]))
    return float(d[i])


# --------------------------------------------------------------------------------------------
# One-dimensional solvers: inclusion lo ≤ G(u) ≤ hi and roots of r(u) on (0, W]
# --------------------------------------------------------------------------------------------


def _grid(W: float, n: int) -> np.ndarray:
    """Grid on (0, W]: logarithmic near 0 (down to 1e−12·W) merged with a uniform one."""
    g1 = W * np.geomspace(1e-12, 1.0, n)
    g2 = np.linspace(0.0, W, n)[1:]
    return np.unique(np.concatenate([g1, g2]))


def _refine_extrema(f: Callable[[np.ndarray], np.ndarray], u: np.ndarray, vals: np.ndarray):
    """Insert local extrema of a sampled function (bounded minimiser on each bracketing cell)."""
    dv = np.diff(vals)
    sg = np.sign(dv)
    idx = np.nonzero(sg[:-1] * sg[1:] < 0)[0]
    extra_u, extra_v = [], []
    for i in idx:
        a, b = u[i], u[i + 2]
        is_max = sg[i] > 0
        fun = (lambda x: -float(f(np.array([x]))[0])) if is_max else (lambda x: float(f(np.array([x]))[0]))
        from scipy import optimize  # lazily: scipy.optimize costs ~0.4 s to import
        res = optimize.minimize_scalar(fun, bounds=(a, b), method="bounded",
                                       options={"xatol": 1e-13 * max(b, 1e-300)})
        extra_u.append(res.x)
        extra_v.append(-res.fun if is_max else res.fun)
    if extra_u:
        u2 = np.concatenate([u, extra_u])
        v2 = np.concatenate([vals, extra_v])
        order = np.argsort(u2, kind="stable")
        u2, v2 = u2[order], v2[order]
        keep = np.concatenate([[True], np.diff(u2) > 0])
        return u2[keep], v2[keep]
    return u, vals


def _brent(f: Callable[[float], float], a: float, b: float) -> float:
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    from scipy import optimize  # lazily: scipy.optimize costs ~0.4 s to import
    return float(optimize.brentq(f, a, b, xtol=1e-15 * max(abs(b), 1e-300) + 1e-300,
                                 rtol=1e-15, maxiter=200))


def _inclusion_intervals(G: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, W: float,
                         n_grid: int = _DEFAULT_GRID) -> tuple[list[tuple[float, float]], bool]:
    """All u ∈ (0, W] with lo ≤ G(u) ≤ hi, as closed intervals (a, b).

    A start a = 0 means the interval reaches down to u → 0+ (open end). Boundaries are located
    with ``brentq`` between grid points; local extrema of G are inserted first (bounded scalar
    minimiser), so non-monotone G that dips across a bound inside one grid cell is not missed.
    Tangential touches of a bound at isolated points may be missed (measure zero).

    Returns
    -------
    intervals, reached_W
        ``reached_W`` is True if the last grid point is inside (set may extend beyond W).
    """
    K = _kernels()      # the simulator's stick rule (compiled ahead of time when built): one rest test for both

    u = _grid(W, n_grid)
    vals = np.asarray(G(u), dtype=float)
    u, vals = _refine_extrema(G, u, vals)
    up, down = K.rest_margins(vals, float(lo), float(hi))
    inside = (up <= 0.0) & (down <= 0.0)
    g1 = lambda x: float(G(np.array([x]))[0])  # noqa: E731
    intervals: list[tuple[float, float]] = []
    start = 0.0 if inside[0] else None
    for i in range(len(u) - 1):
        a, b = u[i], u[i + 1]
        va, vb = vals[i], vals[i + 1]
        if inside[i] == inside[i + 1]:
            if not inside[i] and (va - hi) * (vb - hi) < 0 and (va - lo) * (vb - lo) < 0:
                # G jumps over the whole band within one cell: both crossings lie in (a, b)
                r1 = _brent(lambda x: g1(x) - hi, a, b)
                r2 = _brent(lambda x: g1(x) - lo, a, b)
                intervals.append((min(r1, r2), max(r1, r2)))
            continue
        # which bound is crossed between a and b
        if inside[i]:  # exiting
            bound = hi if vb > hi else lo
            root = _brent(lambda x: g1(x) - bound, a, b)
            intervals.append((start, root))  # type: ignore[arg-type]
            start = None
        else:  # entering
            bound = hi if va > hi else lo
            start = _brent(lambda x: g1(x) - bound, a, b)
    reached = bool(inside[-1])
    if start is not None:
        intervals.append((start, float(u[-1])))
    return intervals, reached


def _roots(r: Callable[[np.ndarray], np.ndarray], W: float, n_grid: int = _DEFAULT_GRID,
           scale: float = 1.0) -> list[float]:
    """Roots of r(u) on (0, W]: sign changes refined by ``brentq`` plus tangential touches."""
    u = _grid(W, n_grid)
    vals = np.asarray(r(u), dtype=float)
    u, vals = _refine_extrema(r, u, vals)
    r1 = lambda x: float(r(np.array([x]))[0])  # noqa: E731
    out: list[float] = []
    tol = 1e-12 * max(scale, 1e-300)
    for i in range(len(u) - 1):
        if vals[i] == 0.0:
            out.append(float(u[i]))
        elif vals[i] * vals[i + 1] < 0:
            out.append(_brent(r1, u[i], u[i + 1]))
    for i in range(1, len(u) - 1):  # tangential touches at local extrema
        if abs(vals[i]) <= tol and vals[i] != 0.0:
            out.append(float(u[i]))
    out = sorted(x for x in out if x > 1e-11 * W)
    dedup: list[float] = []
    for x in out:
        if not dedup or x - dedup[-1] > 1e-12 * W:
            dedup.append(x)
    return dedup


#: |w| searched [velocity units] when no finite radius guarantees that every rest point has
#: |w| ≤ W (the report then says so in its assumptions).
FALLBACK_RADIUS = 1e3


def _search_radius(alpha: float, beta: float, row: np.ndarray, M: float,
                   w_max: float | None) -> tuple[float, bool]:
    """(W, guaranteed): the caller's ``w_max``, else :func:`_radius`, else ``FALLBACK_RADIUS``
    (``guaranteed`` False only in that last case)."""
    if w_max is not None:
        return float(w_max), True
    W = _radius(alpha, beta, row, M)
    return (W, True) if math.isfinite(W) else (FALLBACK_RADIUS, False)


def _unguarded(label: str, W: float) -> str:
    """The assumption a report states when the rest points were searched only in |w| ≤ W."""
    return f"{label}: no guaranteed search radius, |w| ≤ {W:g} searched"


def _fixed_points(k: float, phi: Callable[[Any], np.ndarray], sign: float, row: np.ndarray,
                  w_max: float | None, n_grid: int, label: str,
                  assumptions: list[str]) -> list[tuple[float, float]]:
    """The rest velocities w of one sign with w = k·F̂(w), as pairs (w, F̂(w)).

    Searched in |w| ≤ W (:func:`_search_radius`); a radius that is not guaranteed is appended to
    ``assumptions``.
    """
    W, guaranteed = _search_radius(1.0, -k, row, 0.0, w_max)
    if not guaranteed:
        assumptions.append(_unguarded(label, W))
    out = []
    for u in _roots(lambda u: np.asarray(sign * u, float) - k * phi(sign * u), W, n_grid, scale=W):
        w = sign * u
        out.append((w, float(phi(np.array([w]))[0])))
    return out


def _radius(alpha: float, beta: float, row: np.ndarray, M: float) -> float:
    """Radius W with |α·u + β·g(u)| > M for all u > W (g = branch of ``row``); inf if none.

    Uses g(u) = FV·u + rem(u), |rem(u)| ≤ b0 + b1·√u (b1 = 0 except for the square-root law).
    """
    a = abs(alpha + beta * row[FV])
    b0, b1 = kernel_kind(row[KIND]).remainder(np.asarray(row, dtype=float))
    b0 = abs(beta) * b0 + abs(M)
    b1 = abs(beta) * b1
    if a <= 1e-14 * (abs(alpha) + abs(beta) * (abs(row[FV]) + 1.0)):
        return math.inf
    su = (b1 + math.sqrt(b1 * b1 + 4.0 * a * b0)) / (2.0 * a)
    W = su * su
    return 1.1 * W + 1e-9 * max(W, 1.0) + 1e-12


# --------------------------------------------------------------------------------------------
# Value types
# --------------------------------------------------------------------------------------------


def _ro(a: Any) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


def _dist_polyline(z: np.ndarray, P: np.ndarray) -> float:
    if len(P) == 1:
        return float(np.linalg.norm(z - P[0]))
    A = P[:-1]
    AB = P[1:] - A
    L2 = np.einsum("ij,ij->i", AB, AB)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(L2 > 0, np.einsum("ij,ij->i", z - A, AB) / np.where(L2 > 0, L2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    proj = A + t[:, None] * AB
    return float(np.min(np.linalg.norm(z - proj, axis=1)))


@dataclass(frozen=True, eq=False)
class EquilibriumPiece:
    """One connected piece of an equilibrium set.

    Attributes
    ----------
    kind : str
        ``"point"``, ``"segment"`` (straight, ``points`` holds its two ends), ``"curve"``
        (``points`` samples it densely, parametrised by the compensation velocity w) or
        ``"polygon"`` (convex; ``points`` are its vertices in order, degenerate loops only).
    points : numpy.ndarray, shape (k, nz)
        States on the piece (see ``kind``).
    param_name : str
        What parametrises the piece: ``"F"`` (friction force at rest [N·m]), ``"w"``
        (compensation velocity [rad/s]) or ``"F,Fhat"``.
    params : numpy.ndarray
        Parameter value of each entry of ``points`` (shape (k,) or (k, 2)).
    position : tuple of float
        (min, max) of the controlled position over the piece [rad or m].
    friction_force : tuple of float
        Range of the friction force F over the piece [N·m].
    comp_force : tuple of float or None
        Range of the compensation force F̂ over the piece (None without compensation).
    open_ends : tuple of bool
        True where the piece's end is a limit not attained (curve ending at w → 0±).
    note : str
        Where the piece comes from (equation / branch).
    basis : numpy.ndarray or None
        For polygons the (nz, 2) linear map (F, F̂) ↦ z.
    """

    kind: str
    points: np.ndarray
    param_name: str
    params: np.ndarray
    position: tuple[float, float]
    friction_force: tuple[float, float]
    comp_force: tuple[float, float] | None = None
    open_ends: tuple[bool, bool] = (False, False)
    note: str = ""
    basis: np.ndarray | None = None
    extremes: np.ndarray | None = None  # (2, nz): states at min and max position

    def distance(self, z: Any) -> float:
        """Euclidean distance from state ``z`` to the piece (state units)."""
        z = np.asarray(z, dtype=float)
        if self.kind == "polygon" and self.basis is not None:
            Z = np.asarray(self.basis)
            p, *_ = np.linalg.lstsq(Z, z, rcond=None)
            V = np.asarray(self.params)
            if _point_in_convex_polygon(p, V):
                return float(np.linalg.norm(Z @ p - z))
            closed = np.vstack([self.points, self.points[:1]])
            return _dist_polyline(z, closed)
        return _dist_polyline(z, np.asarray(self.points))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "kind": self.kind,
            "param_name": self.param_name,
            "param_range": [float(np.min(self.params)), float(np.max(self.params))]
            if np.size(self.params) else [],
            "position": [float(self.position[0]), float(self.position[1])],
            "friction_force": [float(x) for x in self.friction_force],
            "comp_force": None if self.comp_force is None else [float(x) for x in self.comp_force],
            "open_ends": [bool(x) for x in self.open_ends],
            "note": self.note,
            "points": np.asarray(self.points).tolist() if self.kind != "curve"
            else np.asarray(self.points)[:: max(1, len(self.points) // 20)].tolist(),
        }


def _point_in_convex_polygon(p: np.ndarray, V: np.ndarray, tol: float = 1e-12) -> bool:
    n = len(V)
    sgn = 0
    for i in range(n):
        a, b = V[i], V[(i + 1) % n]
        cr = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        if abs(cr) <= tol:
            continue
        s = 1 if cr > 0 else -1
        if sgn == 0:
            sgn = s
        elif s != sgn:
            return False
    return True



class EquilibriaStatus(enum.StrEnum):
    """Whether :func:`compute_equilibria` could describe the set: ``ok``, or ``unsupported`` (the
    inclusion is not a finite set of curves for this loop; the set is then empty and
    ``EquilibriumSet.message`` says why)."""

    OK = "ok"
    UNSUPPORTED = "unsupported"


@dataclass(frozen=True, eq=False)
class EquilibriumSet:
    """Set of equilibria of a frictional closed loop, possibly in several pieces.

    Attributes
    ----------
    structure : str
        The structure id (``workbench.models.structures``) for the closed forms, ``"general"``
        for :func:`compute_equilibria`.
    pieces : tuple of EquilibriumPiece
        The connected pieces (empty tuple: no equilibrium).
    position_index : int
        Index of the controlled position in the state.
    state_names : tuple of str
        Names of the state components.
    formula : str
        The equation(s) used (with SPEC/thesis equation numbers).
    setpoint : float
        Set-point of the controlled position (the loop is in error coordinates: 0) [rad].
    assumptions : tuple of str
        Conditions under which the set is exact.
    parameters : dict
        Numbers that went into the formula.
    velocity_row : numpy.ndarray or None
        Row c of the contact velocity v = c·z (used by the rest checks).
    free_directions : numpy.ndarray, shape (nz, k)
        Orthonormal directions along which the set extends without bound (nullspace of the
        linear part); empty (nz, 0) for a bounded set.
    status : EquilibriaStatus
        ``ok``, or ``unsupported`` (no pieces; ``message`` gives the reason).
    message : str
        Why the set could not be computed (empty when ``ok``).
    """

    structure: str
    pieces: tuple[EquilibriumPiece, ...]
    position_index: int
    state_names: tuple[str, ...]
    formula: str
    setpoint: float = 0.0
    assumptions: tuple[str, ...] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)
    velocity_row: np.ndarray | None = None
    free_directions: np.ndarray | None = None
    status: EquilibriaStatus = EquilibriaStatus.OK
    message: str = ""

    @property
    def ok(self) -> bool:
        """True when the set was computed (``status`` is ``ok``)."""
        return self.status == EquilibriaStatus.OK

    # -- geometry ---------------------------------------------------------------------------
    @property
    def nz(self) -> int:
        """State dimension."""
        return len(self.state_names)

    @property
    def is_empty(self) -> bool:
        """True if the loop has no equilibrium."""
        return len(self.pieces) == 0

    @property
    def bounded(self) -> bool:
        """False if the set extends without bound along the controlled position."""
        fd = self.free_directions
        if fd is None or fd.size == 0:
            return True
        return bool(np.all(np.abs(fd[self.position_index]) <= 1e-12))

    @property
    def position(self) -> tuple[float, float]:
        """Hull (lo, hi) of the controlled position over the set [rad or m]."""
        if not self.bounded:
            return (-math.inf, math.inf)
        if self.is_empty:
            return (math.nan, math.nan)
        return (min(p.position[0] for p in self.pieces), max(p.position[1] for p in self.pieces))

    @property
    def error_interval(self) -> tuple[float, float]:
        """Steady-state position error interval (lo − setpoint, hi − setpoint)."""
        lo, hi = self.position
        return (lo - self.setpoint, hi - self.setpoint)

    @property
    def bound(self) -> float:
        """Steady-state error bound: max |position − setpoint| over the set [rad or m]."""
        lo, hi = self.error_interval
        return float(max(abs(lo), abs(hi)))

    @property
    def piece_intervals(self) -> list[tuple[float, float]]:
        """Position interval of each piece, sorted."""
        return sorted((float(p.position[0]), float(p.position[1])) for p in self.pieces)

    def _project(self, z: np.ndarray) -> np.ndarray:
        fd = self.free_directions
        if fd is None or fd.size == 0:
            return z
        return z - fd @ (fd.T @ z)

    def distance(self, z: Any) -> float:
        """Euclidean distance of state ``z`` to the set (inf for an empty set)."""
        z = self._project(np.asarray(z, dtype=float).reshape(-1))
        if self.is_empty:
            return math.inf
        return float(min(p.distance(z) for p in self.pieces))

    def contains(self, z: Any, tol: float = 1e-9) -> bool:
        """True if state ``z`` lies within Euclidean distance ``tol`` of the set."""
        return self.distance(z) <= tol

    def extreme_states(self) -> np.ndarray:
        """States at which the controlled position attains its min and max, shape (2, nz)."""
        if self.is_empty:
            return np.empty((0, self.nz))
        lo_p = min(self.pieces, key=lambda p: p.position[0])
        hi_p = max(self.pieces, key=lambda p: p.position[1])
        return np.vstack([_piece_extreme(lo_p, 0), _piece_extreme(hi_p, 1)])

    def sample(self, n: int, rng: np.random.Generator | int | None = 0) -> np.ndarray:
        """``n`` states in the set: first the two extreme-position states, then random ones.

        Parameters
        ----------
        n : int
            Number of states.
        rng : numpy.random.Generator or int or None
            Seed or generator for the random part.
        """
        rng = np.random.default_rng(rng)
        if self.is_empty or n <= 0:
            return np.empty((0, self.nz))
        out = list(self.extreme_states())[: min(n, 2)]
        while len(out) < n:
            p = self.pieces[int(rng.integers(len(self.pieces)))]
            P = np.asarray(p.points)
            if p.kind == "point":
                out.append(P[0].copy())
            elif p.kind == "segment":
                t = rng.random()
                out.append((1 - t) * P[0] + t * P[-1])
            elif p.kind == "polygon":
                wts = rng.dirichlet(np.ones(len(P)))
                out.append(wts @ P)
            else:
                i = int(rng.integers(len(P) - 1))
                t = rng.random()
                out.append((1 - t) * P[i] + t * P[i + 1])
        return np.array(out[:n])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (numbers as floats; ``inf``/``nan`` kept as floats)."""
        lo, hi = self.position
        return {
            "structure": self.structure,
            "status": str(self.status),
            **({"message": self.message} if self.message else {}),
            "formula": self.formula,
            "position_index": self.position_index,
            "state_names": list(self.state_names),
            "setpoint": float(self.setpoint),
            "position_interval": [float(lo), float(hi)],
            "error_interval": [float(x) for x in self.error_interval],
            "bound": self.bound,
            "bounded": self.bounded,
            "n_pieces": len(self.pieces),
            "piece_intervals": [list(x) for x in self.piece_intervals],
            "pieces": [p.to_dict() for p in self.pieces],
            "assumptions": list(self.assumptions),
            "parameters": to_jsonable(dict(self.parameters)),
        }


def _piece_extreme(p: EquilibriumPiece, which: int) -> np.ndarray:
    if p.extremes is None:  # all builders set it; fall back to the first/last point
        return np.asarray(p.points[0 if which == 0 else -1]).copy()
    return np.asarray(p.extremes[which]).copy()


# -- piece builders ---------------------------------------------------------------------------


def _point_piece(z: np.ndarray, pos: int, F: float, Fhat: float | None, note: str,
                 param_name: str = "F") -> EquilibriumPiece:
    z = _ro(np.asarray(z, dtype=float).reshape(1, -1))
    x = float(z[0, pos])
    return EquilibriumPiece(
        kind="point", points=z, param_name=param_name, params=_ro([F]), position=(x, x),
        friction_force=(float(F), float(F)),
        comp_force=None if Fhat is None else (float(Fhat), float(Fhat)), note=note,
        extremes=_ro(np.vstack([z, z])),
    )


def _segment_piece(z0: np.ndarray, z1: np.ndarray, pos: int, p0: float, p1: float,
                   F: tuple[float, float], Fhat: tuple[float, float] | None, note: str,
                   param_name: str = "F") -> EquilibriumPiece:
    z0 = np.asarray(z0, float)
    z1 = np.asarray(z1, float)
    if np.allclose(z0, z1, rtol=0, atol=1e-300):
        return _point_piece(z0, pos, F[0], None if Fhat is None else Fhat[0], note, param_name)
    pts = _ro(np.vstack([z0, z1]))
    ext = pts if z0[pos] <= z1[pos] else pts[::-1]
    return EquilibriumPiece(
        kind="segment", points=pts, param_name=param_name, params=_ro([p0, p1]),
        position=(float(min(z0[pos], z1[pos])), float(max(z0[pos], z1[pos]))),
        friction_force=(float(min(F)), float(max(F))),
        comp_force=None if Fhat is None else (float(min(Fhat)), float(max(Fhat))),
        note=note, extremes=_ro(ext),
    )


def _curve_piece(zfun: Callable[[np.ndarray], np.ndarray], Ffun: Callable[[np.ndarray], np.ndarray],
                 phifun: Callable[[np.ndarray], np.ndarray], sign: float, ua: float, ub: float,
                 pos: int, note: str, n: int = 401) -> EquilibriumPiece:
    """Curve w = sign·u, u ∈ [ua, ub]; ua = 0 means open end at w → 0 (limit not attained)."""
    open_a = ua <= 0.0
    if ub <= ua:
        u = np.array([ua])
    elif open_a:
        # first sample at u = 1e-300: numerically the limit w → 0± (F̂ → ±Fs there)
        u = np.unique(np.concatenate([[1e-300], ub * np.geomspace(1e-9, 1.0, n // 2),
                                      np.linspace(0.0, ub, n - n // 2 + 1)[1:]]))
    else:
        u = np.linspace(ua, ub, n)
    w = sign * u
    Z = np.asarray(zfun(w), dtype=float)  # (k, nz)
    F = np.asarray(Ffun(w), dtype=float)
    Ph = np.asarray(phifun(w), dtype=float)
    x = Z[:, pos]
    # refine position extremes with a bounded minimiser around the best samples
    ext_u = []
    for which in (0, 1):
        i = int(np.argmin(x)) if which == 0 else int(np.argmax(x))
        a, b = u[max(i - 1, 0)], u[min(i + 1, len(u) - 1)]
        best_u = u[i]
        if b > a:
            sgn = 1.0 if which == 0 else -1.0
            from scipy import optimize  # lazily: scipy.optimize costs ~0.4 s to import
            res = optimize.minimize_scalar(
                lambda uu: sgn * float(zfun(np.array([sign * uu]))[0, pos]), bounds=(a, b),
                method="bounded", options={"xatol": 1e-14 * max(b, 1e-300)})
            if sgn * res.fun < sgn * x[i]:
                best_u = res.x
        ext_u.append(best_u)
    ext = np.asarray(zfun(sign * np.array(ext_u)), dtype=float)
    if ub <= ua:
        kind = "point"
    else:
        kind = "curve"
    return EquilibriumPiece(
        kind=kind, points=_ro(Z), param_name="w", params=_ro(w),
        position=(float(min(x.min(), ext[0, pos])), float(max(x.max(), ext[1, pos]))),
        friction_force=(float(F.min()), float(F.max())),
        comp_force=(float(Ph.min()), float(Ph.max())),
        open_ends=(open_a, False) if sign > 0 else (False, open_a),
        note=note, extremes=_ro(ext),
    )


# --------------------------------------------------------------------------------------------
# Closed forms, one per structure
# --------------------------------------------------------------------------------------------


def _rest(rest: float | tuple[float, float]) -> tuple[float, float]:
    if np.isscalar(rest):
        r = abs(float(rest))  # type: ignore[arg-type]
        return (-r, r)
    lo, hi = (float(x) for x in rest)  # type: ignore[union-attr]
    if lo > hi:
        raise ValueError(f"rest interval must satisfy lo ≤ hi, got {rest}")
    return (lo, hi)


def flexible_servo_set(Kc: float, Fc: float | tuple[float, float], *,
                       state_names: tuple[str, ...] = ("x1", "x2", "x3", "x4")) -> EquilibriumSet:
    """S1 flexible servo under PD output feedback: equilibrium set [3.5].

    ``{x1 = x2, −Fc⁺ ≤ −Kc·x1 ≤ …}``, i.e. ``|x1 = x2| ≤ Fc/Kc, x3 = x4 = 0`` for symmetric
    Coulomb friction: at rest the link spring is relaxed (x1 = x2) and the motor friction
    balances the proportional torque, F = −Kc·x1 ∈ [−Fc, Fc].

    Parameters
    ----------
    Kc : float
        Proportional gain [N·m/rad], > 0.
    Fc : float or (lo, hi)
        Coulomb level [N·m] (or the rest interval of the motor friction).
    state_names : tuple of str
        Names of [link pos, motor pos, link vel, motor vel].
    """
    if Kc <= 0:
        raise ValueError("Kc must be positive")
    lo, hi = _rest(Fc)
    zF = np.array([-1.0 / Kc, -1.0 / Kc, 0.0, 0.0])
    piece = _segment_piece(lo * zF, hi * zF, 0, lo, hi, (lo, hi), None,
                           "[3.5]: F = −Kc·x1 ∈ rest interval, x1 = x2, x3 = x4 = 0")
    return EquilibriumSet(
        structure=S1.id, pieces=(piece,), position_index=0, state_names=tuple(state_names),
        formula="[3.5] {|x1 = x2| ≤ Fc/Kc, x3 = x4 = 0}",
        assumptions=("u = −Kc·x1 − Kc·td·x3 [3.3]", "Coulomb friction on the motor [3.2]"),
        parameters={"Kc": Kc, "rest_interval": [lo, hi], "Fc_over_Kc": max(-lo, hi) / Kc},
        velocity_row=_ro([0.0, 0.0, 0.0, 1.0]),
    )


def observer_feedback_set(A: Any, B: Any, C: Any, N: Any, K: Any, rest: float | tuple[float, float],
                          *, position_index: int = 0, structure: str = S2.id,
                          state_names: tuple[str, ...] | None = None,
                          E: Any | None = None) -> EquilibriumSet:
    """Observer-based output feedback without compensation: equilibrium set (S2, [3.10]–[3.13]).

    Plant ẋ = A x − B F + B u, y = C x; controller u = N x̂; observer
    x̂' = A x̂ + B u + K (y − C x̂). With e = x − x̂ the loop is
    ė = (A − KC) e − B F, x̂' = (A + BN) x̂ + KC e, so at rest (v = E x = 0, F ∈ [−Fs⁻, Fs⁺])

        e* = (A − KC)⁻¹ B F,   x̂* = −(A + BN)⁻¹ K C e*,   x* = x̂* + e*,

    a straight segment through the origin parametrised by the friction force at rest — our
    derivation of the thesis's [3.13] (for the Furuta pendulum F = (a23/b2)·x3 + u [3.9]).
    The same set is the uncompensated S5 loop (u = N x̂, x̂' = (A + BN) x̂ + L(y − Cx̂), [6.12]).

    Parameters
    ----------
    A, B, C : array_like
        Plant matrices (n×n, n×1, m×n).
    N : array_like
        State-feedback gain (1×n), A + BN Hurwitz.
    K : array_like
        Observer gain (n×m), A − KC Hurwitz.
    rest : float or (lo, hi)
        Rest interval of the friction [N·m].
    position_index : int
        Controlled position in x (z = [x; x̂]).
    E : array_like, optional
        Contact-velocity row; checked to vanish on the set when given.

    Returns
    -------
    EquilibriumSet
        z = [x; x̂] on the segment F ↦ F·[ξ; ξ̂], F ∈ rest.
    """
    A = np.atleast_2d(np.asarray(A, float))
    n = A.shape[0]
    B = np.asarray(B, float).reshape(n, 1)
    C = np.atleast_2d(np.asarray(C, float))
    N = np.asarray(N, float).reshape(1, n)
    K = np.asarray(K, float).reshape(n, C.shape[0])
    lo, hi = _rest(rest)
    e1 = np.linalg.solve(A - K @ C, B).ravel()
    xh1 = -np.linalg.solve(A + B @ N, K @ (C @ e1))
    x1 = xh1 + e1
    zF = np.concatenate([x1, xh1])
    if E is not None:
        v = float(np.asarray(E, float).reshape(-1) @ x1)
        if abs(v) > 1e-9 * (np.linalg.norm(x1) + 1e-300):
            raise ValueError(f"E x* = {v} ≠ 0: the loop has no rest equilibria of this form")
    names = tuple(state_names) if state_names else tuple(
        [f"x{i + 1}" for i in range(n)] + [f"xhat{i + 1}" for i in range(n)])
    piece = _segment_piece(lo * zF, hi * zF, position_index, lo, hi, (lo, hi), None,
                           "e* = (A−KC)⁻¹BF, x̂* = −(A+BN)⁻¹KCe*, x* = x̂* + e*")
    vrow = None if E is None else _ro(np.concatenate([np.asarray(E, float).reshape(-1), np.zeros(n)]))
    return EquilibriumSet(
        structure=structure, pieces=(piece,), position_index=position_index, state_names=names,
        formula="[3.13] (derived): x* = F·[(A−KC)⁻¹B − (A+BN)⁻¹KC(A−KC)⁻¹B], "
                "x̂* = −F·(A+BN)⁻¹KC(A−KC)⁻¹B, F ∈ [−Fs⁻, Fs⁺]",
        assumptions=("A + BN and A − KC nonsingular (Hurwitz)", "no friction compensation"),
        parameters={"x_per_unit_F": x1.tolist(), "xhat_per_unit_F": xh1.tolist(),
                    "rest_interval": [lo, hi]},
        velocity_row=vrow,
    )


def _one_dim_set(*, structure: str, G: Callable[[np.ndarray], np.ndarray], alpha: float,
                 beta: float, comp: np.ndarray, rest: tuple[float, float],
                 zfun: Callable[[np.ndarray], np.ndarray], F_at_zero: float | None, pos: int,
                 names: tuple[str, ...], formula: str, assumptions: tuple[str, ...],
                 parameters: dict, vrow: np.ndarray | None, n_grid: int,
                 w_max: float | None) -> EquilibriumSet:
    """Set {w : lo ≤ G(w) ≤ hi} with G(w) = α·w + β·F̂(w) mapped to z = zfun(w) (S3, S4)."""
    lo, hi = rest
    pieces: list[EquilibriumPiece] = []
    if beta == 0.0 and alpha != 0.0:
        # no compensation: G(w) = α·w is linear, the set is one segment w ∈ [lo, hi]/α
        wa, wb = sorted((lo / alpha, hi / alpha))
        za, zb = zfun(np.array([wa, wb]))
        pieces.append(_segment_piece(za, zb, pos, wa, wb, (lo, hi), None,
                                     "no compensation: w ∈ [−Fs⁻, Fs⁺]/α", param_name="w"))
        return EquilibriumSet(structure=structure, pieces=tuple(pieces), position_index=pos,
                              state_names=names, formula=formula, assumptions=assumptions,
                              parameters=parameters, velocity_row=vrow)
    if F_at_zero is not None and lo <= F_at_zero <= hi:
        pieces.append(_point_piece(zfun(np.array([0.0]))[0], pos, F_at_zero, None, "w = 0",
                                   param_name="w"))
    unbounded = False
    M = max(abs(lo), abs(hi))
    phi = lambda w: signed_force(comp, w)  # noqa: E731
    for sign, row in ((1.0, comp[0]), (-1.0, comp[1])):
        W, guaranteed = _search_radius(alpha, beta, row, M, w_max)
        unbounded |= not guaranteed
        ivs, reached = _inclusion_intervals(lambda u, s=sign: G(s * u), lo, hi, W, n_grid)
        unbounded |= reached and w_max is None
        for a, b in ivs:
            branch = "w > 0" if sign > 0 else "w < 0"
            pieces.append(_curve_piece(zfun, G, phi, sign, a, b, pos,
                                       f"{branch} branch of {formula.split(':')[0]}"))
    extra = ("set unbounded in w: reported for |w| ≤ search radius",) if unbounded else ()
    return EquilibriumSet(structure=structure, pieces=tuple(pieces), position_index=pos,
                          state_names=names, formula=formula, assumptions=assumptions + extra,
                          parameters=parameters, velocity_row=vrow)


def full_order_observer_set(J: float, Fv: float, N: Sequence[float], L: Sequence[float],
                            compensation: Any, rest: float | tuple[float, float], *,
                            comp_scale: float = 1.0, comp_at_zero: float = 0.0,
                            n_grid: int = _DEFAULT_GRID, w_max: float | None = None,
                            state_names: tuple[str, ...] = ("x1", "x2", "xhat1", "xhat2"),
                            ) -> EquilibriumSet:
    """S3 rotating arm, full-order observer + compensation at x̂2: set [4.12]–[4.13].

    Equilibria: x2 = 0,

        x1 = ((J l2 + Fv l1 − n2 l1 − n1)/(n1 l1))·x̂2,   x̂1 = ((J l2 + Fv l1 − n2 l1)/(n1 l1))·x̂2,
        −Fs⁻ ≤ G(x̂2) := (J l2/l1 + Fv)·x̂2 + s·F̂(x̂2) ≤ Fs⁺,

    the friction at rest being F = G(x̂2). The x̂2 satisfying the inclusion are found exactly
    (grid + brentq, extrema refined) on both branches; at x̂2 = 0 the compensation takes
    ``comp_at_zero`` (0 for the ClosedLoop convention h = 0) and the point is the origin.

    Parameters
    ----------
    J : float
        Inertia [kg·m²].
    Fv : float
        Viscous coefficient in the plant/observer model A [N·m·s/rad].
    N : (n1, n2)
        Controller gains u = N x̂ + F̂ [N·m/rad, N·m·s/rad] (negative, SPEC §3).
    L : (l1, l2)
        Observer gains [1/s, 1/s²].
    compensation : array_like (2, 6)
        Kernel of the compensation law F̂ (viscous part kept in A: FV = 0 usually).
    rest : float or (lo, hi)
        Rest interval of the plant friction [N·m].
    comp_scale : float
        Scale s of the compensation (1 in the thesis).
    comp_at_zero : float
        F̂(0) [N·m].
    n_grid : int
        Grid size per branch for the root finder.
    w_max : float, optional
        Search radius in x̂2 (default: a guaranteed radius from the law's growth).
    """
    n1, n2 = (float(x) for x in N)
    l1, l2 = (float(x) for x in L)
    comp = _kernel(compensation)
    s = float(comp_scale)
    c1 = (J * l2 + Fv * l1 - n2 * l1 - n1) / (n1 * l1)
    c2 = (J * l2 + Fv * l1 - n2 * l1) / (n1 * l1)
    k = J * l2 / l1 + Fv

    def G(w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, float)
        return k * w + s * signed_force(comp, w)

    def zfun(w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, float).reshape(-1)
        return np.column_stack([c1 * w, np.zeros_like(w), c2 * w, w])

    return _one_dim_set(
        structure=S3.id, G=G, alpha=k, beta=s, comp=comp, rest=_rest(rest), zfun=zfun,
        F_at_zero=s * comp_at_zero, pos=0, names=tuple(state_names),
        formula="[4.12]-[4.13]: x2 = 0, x1 = c1·x̂2, x̂1 = c2·x̂2, "
                "−Fs⁻ ≤ (J l2/l1 + Fv)·x̂2 + F̂(x̂2) ≤ Fs⁺",
        assumptions=("z = [x1, x2, x̂1, x̂2]", "A = [[0,1],[0,−Fv/J]], B = [0,1/J]ᵀ, C = [1,0]",
                     "observer cancels the compensation (x̂' = Ax̂ − BF̂ + Bu + L(y − Cx̂))"),
        parameters={"J": J, "Fv": Fv, "N": [n1, n2], "L": [l1, l2], "c1": c1, "c2": c2,
                    "k": k, "comp_scale": s, "rest_interval": list(_rest(rest))},
        vrow=_ro([0.0, 1.0, 0.0, 0.0]), n_grid=n_grid, w_max=w_max,
    )


def reduced_order_observer_set(J: float, Fv: float, L: float, n1: float, n2: float,
                               compensation: Any, rest: float | tuple[float, float], *,
                               r: float = 1.0, comp_at_zero: float = 0.0,
                               n_grid: int = _DEFAULT_GRID, w_max: float | None = None,
                               state_names: tuple[str, ...] = ("q", "qhatdot", "e"),
                               ) -> EquilibriumSet:
    """S4 reduced-order observer + scaled compensation: set [5.14]–[5.17], [5.23]–[5.24].

    In x = [q, q̂̇, e = q̇ − q̂̇] ([5.10]) the equilibria are x3* = −x2*,
    x1* = −((Fv + LJ + n2)/n1)·x2*, and the friction at rest F = G(x2*) with

        G(x) = (Fv + L J)·x + r·F̂(x) ∈ [−Fs⁻, Fs⁺]   [5.17], [5.24].

    With r = 0 (no compensation) x2* ∈ [−Fs⁻, Fs⁺]/(Fv + LJ).

    Parameters
    ----------
    J : float
        Inertia [kg·m²].
    Fv : float
        Observer's viscous coefficient [N·m·s/rad] (Table 5.1: 0.0809).
    L : float
        Observer gain [1/s].
    n1, n2 : float
        PD gains u = −n1 q − n2 q̂̇ + r F̂(q̂̇) [N·m/rad, N·m·s/rad] (positive).
    compensation : array_like (2, 6)
        Kernel of F̂ (Stribeck part only; viscous is in the observer).
    rest : float or (lo, hi)
        Rest interval of the plant friction [N·m].
    r : float
        Compensation scale.
    """
    comp = _kernel(compensation)
    a = Fv + L * J
    q_coef = -(Fv + L * J + n2) / n1

    def G(w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, float)
        return a * w + r * signed_force(comp, w)

    def zfun(w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, float).reshape(-1)
        return np.column_stack([q_coef * w, w, -w])

    return _one_dim_set(
        structure=S4.id, G=G, alpha=a, beta=float(r), comp=comp, rest=_rest(rest), zfun=zfun,
        F_at_zero=float(r) * comp_at_zero, pos=0, names=tuple(state_names),
        formula="[5.14]-[5.17], [5.23]-[5.24]: x3* = −x2*, x1* = −((Fv + LJ + n2)/n1)·x2*, "
                "G(x2*) = (Fv + LJ)·x2* + r·F̂(x2*) ∈ [−Fs⁻, Fs⁺]",
        assumptions=("x = [q, q̂̇, e], observer [5.7] driven by uc = −n1 q − n2 q̂̇",),
        parameters={"J": J, "Fv": Fv, "L": L, "n1": n1, "n2": n2, "r": r,
                    "q_per_x2": q_coef, "rest_interval": list(_rest(rest))},
        vrow=_ro([0.0, 1.0, 1.0]), n_grid=n_grid, w_max=w_max,
    )


def spr_design_set(n_plant: int = 2, *, position_index: int = 0,
                   state_names: tuple[str, ...] | None = None) -> EquilibriumSet:
    """S5 with the SPR design (Theorems 6.4.1–6.4.2): the single equilibrium z = 0 (zero error).

    Valid when T(s) = H(sI − M)⁻¹B is SPR (observer error GES) and A + BN is Hurwitz; the
    general computation (:func:`compute_equilibria`) confirms it for a given loop. The
    uncompensated loop has the segment of :func:`observer_feedback_set`.
    """
    nz = 2 * n_plant
    names = tuple(state_names) if state_names else tuple(
        [f"x{i + 1}" for i in range(n_plant)] + [f"xhat{i + 1}" for i in range(n_plant)])
    return EquilibriumSet(
        structure=S5.id, pieces=(_point_piece(np.zeros(nz), position_index, 0.0, 0.0, "origin"),),
        position_index=position_index, state_names=names,
        formula="Theorem 6.4.2: origin GES, equilibrium set {0}",
        assumptions=("T(s) SPR with λ of [6.5] (Theorem 6.4.1)", "A + BN Hurwitz"),
        parameters={},
    )


def pd_compensation_set(Kp: float, alpha: float, rest: float | tuple[float, float], *,
                        state_names: tuple[str, ...] = ("x", "xdot")) -> EquilibriumSet:
    """S6 state-feedback PD + scaled compensation: SE = {|x| ≤ |α − 1|·Fs/Kp, ẋ = 0} [7.12].

    With the convexified net friction (1 − α)·[−Fs⁻, Fs⁺] ([7.9], [7.10]) the rest balance
    Kp·x + Φ = 0 gives x ∈ −(1 − α)·[−Fs⁻, Fs⁺]/Kp (ends ordered).

    Parameters
    ----------
    Kp : float
        Proportional gain [N·m/rad] (> 0).
    alpha : float
        Compensation scale α.
    rest : float or (lo, hi)
        Rest interval of the friction [N·m].
    """
    if Kp <= 0:
        raise ValueError("Kp must be positive")
    lo, hi = _rest(rest)
    a, b = sorted(((1 - alpha) * lo, (1 - alpha) * hi))
    zF = np.array([-1.0 / Kp, 0.0])
    piece = _segment_piece(a * zF, b * zF, 0, a, b, (a, b), None,
                           "[7.12]: Kp·x = −Φ, Φ ∈ (1 − α)·[−Fs⁻, Fs⁺]")
    return EquilibriumSet(
        structure=S6.id, pieces=(piece,), position_index=0, state_names=tuple(state_names),
        formula="[7.12] SE = {|x| ≤ |α − 1|·Fs/Kp, ẋ = 0}",
        assumptions=("ΔF = αF̂ − F convexified directly [7.9]",),
        parameters={"Kp": Kp, "alpha": alpha, "rest_interval": [lo, hi],
                    "half_width": abs(alpha - 1.0) * max(-lo, hi) / Kp},
        velocity_row=_ro([0.0, 1.0]),
    )


# --------------------------------------------------------------------------------------------
# Thesis §5.5 data and the S4 bound-versus-L curves (Figure 5.4)
# --------------------------------------------------------------------------------------------

#: Printed data of thesis §5.5 (Table 5.1 arm, the S4 design) used by the bound-versus-L curves.
THESIS_5_5: dict[str, Any] = {
    "J": 0.026,
    "Fv": 0.0809,  # observer's viscous coefficient (SPEC §6, Table 5.1)
    "n1": 0.4,
    "n2": 0.02,
    # Table 5.1 asymmetric exponential Stribeck, δ = 1; the plant rows carry Fv± ...
    "plant_friction": np.array([[1.0, 0.3990, 0.5735, 0.0688, 1.0, 0.0828],
                                [1.0, 0.3887, 0.5123, 0.0817, 1.0, 0.0790]]),
    # ... the compensation is the Stribeck part only (viscous is in the observer), which is what
    # makes the bounds vanish at Lc± = (−λ± − Fv)/J [5.18] (SPEC §3: Lc⁺ = 94.4, Lc⁻ = 55.07).
    "compensation": np.array([[1.0, 0.3990, 0.5735, 0.0688, 1.0, 0.0],
                              [1.0, 0.3887, 0.5123, 0.0817, 1.0, 0.0]]),
}


def s4_critical_gains(J: float = THESIS_5_5["J"], Fv: float = THESIS_5_5["Fv"],
                      compensation: Any = None, r: float = 1.0) -> tuple[float, float]:
    """Critical observer gains (Lc⁺, Lc⁻) of S4 [5.18], generalised to scale r.

    Lc± = (−r·λ± − Fv)/J, λ± the most negative slope of each branch of F̂ ([6.5]). For L > Lc±
    the w ≷ 0 branch of the equilibrium set is empty: G(x) − Fs± ≥ (Fv + LJ + rλ±)·x ([5.17]).

    Returns
    -------
    (float, float)
        (Lc⁺, Lc⁻) [1/s]; Lc = max of the two.
    """
    comp = _kernel(THESIS_5_5["compensation"] if compensation is None else compensation)
    lam_p = min_branch_slope(comp[0])
    lam_m = min_branch_slope(comp[1])
    return ((-r * lam_p - Fv) / J, (-r * lam_m - Fv) / J)


def s4_bound_vs_L(L_values: Iterable[float], *, r: float = 1.0,
                  data: Mapping[str, Any] = THESIS_5_5,
                  n_grid: int = 1500) -> dict[str, np.ndarray]:
    """Steady-state error bound of S4 against the observer gain L (thesis §5.4–5.5, Fig. 5.4).

    Parameters
    ----------
    L_values : iterable of float
        Observer gains [1/s].
    r : float
        Compensation scale (1: with compensation, 0: without).
    data : mapping
        Scenario numbers (default :data:`THESIS_5_5`: Table 5.1, n1 = 0.4, n2 = 0.02,
        observer Fv = 0.0809).
    n_grid : int
        Grid size per branch of the root finder.

    Returns
    -------
    dict
        ``L``; ``bound`` (max |q*|) [rad]; ``bound_plus`` / ``bound_minus``: max |q*| over the
        equilibria with q̂̇* > 0 / q̂̇* < 0 (they vanish for L ≥ Lc⁺ / L ≥ Lc⁻ when r = 1);
        ``position_lo``, ``position_hi`` [rad]; ``Lc_plus``, ``Lc_minus`` [1/s].
    """
    Ls = np.asarray(list(L_values), dtype=float)
    rest = rest_interval_from_kernel(data["plant_friction"])
    out = {k: np.zeros_like(Ls) for k in ("bound", "bound_plus", "bound_minus",
                                           "position_lo", "position_hi")}
    for i, L in enumerate(Ls):
        es = reduced_order_observer_set(data["J"], data["Fv"], L, data["n1"], data["n2"],
                                        data["compensation"], rest, r=r, n_grid=n_grid)
        bp = [max(abs(p.position[0]), abs(p.position[1])) for p in es.pieces
              if p.kind != "point" and np.all(np.asarray(p.params) > 0)]
        bm = [max(abs(p.position[0]), abs(p.position[1])) for p in es.pieces
              if p.kind != "point" and np.all(np.asarray(p.params) < 0)]
        out["bound"][i] = es.bound
        out["bound_plus"][i] = max(bp, default=0.0)
        out["bound_minus"][i] = max(bm, default=0.0)
        out["position_lo"][i], out["position_hi"][i] = es.position
    lcp, lcm = s4_critical_gains(data["J"], data["Fv"], data["compensation"], r=r)
    out["L"] = Ls
    out["Lc_plus"] = np.array(lcp)
    out["Lc_minus"] = np.array(lcm)
    return out


# --------------------------------------------------------------------------------------------
# General computation for any ClosedLoop
# --------------------------------------------------------------------------------------------


def _loop_arrays(loop: Any) -> dict[str, Any]:
    A = np.atleast_2d(np.asarray(loop.A, dtype=float))
    nz = A.shape[0]

    def vec(name: str) -> np.ndarray:
        v = getattr(loop, name, None)
        return np.zeros(nz) if v is None else np.asarray(v, dtype=float).reshape(nz)

    comp = getattr(loop, "compensation", None)
    names = getattr(loop, "state_names", None) or tuple(f"z{i}" for i in range(nz))
    return {
        "A": A, "nz": nz, "b": vec("b"), "c": vec("c"), "d": vec("d"), "g": vec("g"),
        "h": vec("h"), "friction": _kernel(loop.friction),
        "compensation": np.zeros((2, 6)) if comp is None else _kernel(comp),
        "s": float(getattr(loop, "comp_scale", 0.0) or 0.0),
        "merged": bool(getattr(loop, "merged", False)),
        "pos": int(getattr(loop, "position_index", 0)),
        "names": tuple(names),
        "setpoint": float(getattr(loop, "setpoint", 0.0) or 0.0),
    }


def _solve_planar(eq_rows: list[np.ndarray], eq_rhs: list[float], ineq_rows: list[np.ndarray],
                  ineq_rhs: list[float], tol: float, big: float):
    """Solve {p ∈ R²: E p = e, D p ≤ f}. Returns (kind, vertices (k, 2), unbounded) or None."""
    E = np.array(eq_rows, float).reshape(-1, 2) if eq_rows else np.zeros((0, 2))
    e = np.array(eq_rhs, float)
    keep = []
    for i in range(len(E)):
        nrm = np.linalg.norm(E[i])
        if nrm <= tol:
            if abs(e[i]) > tol * big:
                return None
            continue
        E[i] /= nrm
        e[i] /= nrm
        keep.append(i)
    E, e = E[keep], e[keep]
    D = np.array(ineq_rows, float).reshape(-1, 2)
    f = np.array(ineq_rhs, float)
    if len(E):
        U, S, Vt = np.linalg.svd(E)
        rank = int(np.sum(S > 1e-9))
        p0 = np.linalg.lstsq(E, e, rcond=None)[0]
        if np.linalg.norm(E @ p0 - e) > 1e-9 * (1.0 + np.linalg.norm(e)):
            return None
        null = Vt[rank:].T
    else:
        p0 = np.zeros(2)
        null = np.eye(2)
    ftol = 1e-12 * (1.0 + np.abs(f))
    if null.shape[1] == 0:
        if np.all(D @ p0 <= f + ftol):
            return ("point", p0.reshape(1, 2), False)
        return None
    if null.shape[1] == 1:
        n = null[:, 0]
        Dn = D @ n
        slack = f - D @ p0
        tmin, tmax = -math.inf, math.inf
        for dn, sl, ft in zip(Dn, slack, ftol):
            if abs(dn) <= 1e-14:
                if sl < -ft:
                    return None
                continue
            t = sl / dn
            if dn > 0:
                tmax = min(tmax, t)
            else:
                tmin = max(tmin, t)
        unb = not (math.isfinite(tmin) and math.isfinite(tmax))
        tmin = max(tmin, -big)
        tmax = min(tmax, big)
        if tmin > tmax + 1e-12 * (1 + abs(tmax)):
            return None
        if tmax - tmin <= 1e-14 * (1 + abs(tmax)):
            return ("point", (p0 + tmin * n).reshape(1, 2), unb)
        return ("segment", np.vstack([p0 + tmin * n, p0 + tmax * n]), unb)
    # full plane: polygon from the half-planes (plus a big box)
    D2 = np.vstack([D, np.eye(2), -np.eye(2)])
    f2 = np.concatenate([f, [big, big, big, big]])
    verts = []
    for i in range(len(D2)):
        for j in range(i + 1, len(D2)):
            M = np.vstack([D2[i], D2[j]])
            if abs(np.linalg.det(M)) < 1e-14:
                continue
            p = np.linalg.solve(M, [f2[i], f2[j]])
            if np.all(D2 @ p <= f2 + 1e-10 * (1 + np.abs(f2))):
                verts.append(p)
    if not verts:
        return None
    V = np.unique(np.round(np.array(verts), 14), axis=0)
    unb = bool(np.any(np.abs(V) >= big * (1 - 1e-9)))
    if len(V) == 1:
        return ("point", V, unb)
    cen = V.mean(axis=0)
    ang = np.arctan2(V[:, 1] - cen[1], V[:, 0] - cen[0])
    V = V[np.argsort(ang)]
    if len(V) == 2 or np.linalg.matrix_rank(V - V[0], tol=1e-12) < 2:
        return ("segment", V[[0, -1]], unb)
    return ("polygon", V, unb)


def compute_equilibria(loop: Any, *, n_grid: int = _DEFAULT_GRID, w_max: float | None = None,
                       rtol: float = 1e-10, setpoint: float | None = None) -> EquilibriumSet:
    """Equilibrium set of any closed loop ż = A z − b F(c z) + d s F̂(g z) (ARCHITECTURE.md).

    Equilibria satisfy v = c·z = 0 (assumed: a constant state has zero contact velocity) and

        0 = A z − b F + s d F̂,   F ∈ [−Fs⁻, Fs⁺],
        F̂ = F̂(w) for w = g·z ≠ 0,   F̂ = clip(h·z, rest interval of F̂) at w = 0;

    for a merged loop (S6) F − sF̂ is one law whose rest set is hull{(1 − s)·[−Fs⁻, Fs⁺]}
    ([7.9]–[7.10]) and d, g, h are ignored.

    Notes
    -----
    1. Linear part: the stacked system [A; c] z = [b F − s d F̂; 0] is solved by SVD least
       squares for unit F and unit F̂, z = F·z_F + F̂·z_H (+ nullspace of [A; c]). Any residual
       gives a linear consistency condition on (F, F̂) (none for mechanical loops, where the
       position rows already force v = 0). A nullspace of [A; c] that does not touch w and the
       compensation argument is reported as ``free_directions`` (unbounded set: bound = inf
       if it moves the controlled position); one that does gives an empty set with
       ``status = "unsupported"`` and the reason in ``message`` (no exception).
    2. Branch w ≠ 0: F̂ = F̂(w) is known, the consistency w = g·z = F g·z_F + F̂(w) g·z_H gives
       F(w) (or, if g·z_F = 0, an equation in w alone). The inclusion F(w) ∈ rest interval
       (resp. the roots) is solved on each side of 0 by a fine grid (``n_grid`` log-plus-uniform
       points within a guaranteed search radius), local-extremum refinement and brentq.
    3. Branch w = 0: F̂ = clip(h·z): three linear problems in (F, F̂) (unsaturated, saturated
       at either end), each a point/segment/polygon.

    Parameters
    ----------
    loop : ClosedLoop-like
        Anything with ``A, b, c, friction`` and optionally ``d, g, h, compensation,
        comp_scale, merged, position_index, state_names, setpoint``.
    n_grid : int
        Grid points per branch (and per scale) for the 1-D solves.
    w_max : float, optional
        Override the search radius in w [rad/s].
    rtol : float
        Relative rank tolerance of the SVDs.
    setpoint : float, optional
        Set-point of the controlled position (default: ``loop.setpoint`` or 0).

    Returns
    -------
    EquilibriumSet
        ``structure="general"``.
    """
    L = _loop_arrays(loop)
    A, nz, b, c, d, g, h = L["A"], L["nz"], L["b"], L["c"], L["d"], L["g"], L["h"]
    pos, names = L["pos"], L["names"]
    s = L["s"]
    comp = L["compensation"]
    sp = L["setpoint"] if setpoint is None else float(setpoint)
    lo, hi = rest_interval_from_kernel(L["friction"])
    assumptions = ["equilibria have zero contact velocity v = c·z = 0",
                   "friction at rest in the closed interval [−Fs⁻, Fs⁺]"]
    comp_mag = float(np.max(np.abs(comp[:, [FC, FS, FV]])))
    if L["merged"]:
        lo, hi = sorted(((1.0 - s) * lo, (1.0 - s) * hi))
        active = False
        assumptions.append("merged loop: net friction F − sF̂ convexified to (1 − s)·[−Fs⁻, Fs⁺] [7.9]")
    else:
        active = s != 0.0 and np.linalg.norm(d) > 0 and comp_mag > 0
    M = np.vstack([A, c.reshape(1, -1)])
    U, S, Vt = np.linalg.svd(M)
    rank = int(np.sum(S > rtol * S[0])) if S.size and S[0] > 0 else 0
    null = Vt[rank:].T  # (nz, nz-rank)

    def solve(rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = U[:, :rank].T @ rhs / S[:rank]
        z = Vt[:rank].T @ y
        return z, rhs - M @ z

    rF = np.concatenate([b, [0.0]])
    rH = np.concatenate([-s * d, [0.0]]) if active else np.zeros(nz + 1)
    zF, resF = solve(rF)
    zH, resH = solve(rH)
    nF = np.linalg.norm(rF) or 1.0
    nH = np.linalg.norm(rH) or 1.0
    P = np.column_stack([resF / nF, resH / nH])
    _, SP, VtP = np.linalg.svd(P)
    rankP = int(np.sum(SP > 1e-9))
    Sbasis = VtP[rankP:].T / np.array([[nF], [nH]])  # columns span admissible (F, F̂)
    if Sbasis.size:
        Sbasis = Sbasis / np.linalg.norm(Sbasis, axis=0, keepdims=True)

    free = np.zeros((nz, 0))
    if null.shape[1]:
        touches = active and (np.linalg.norm(g @ null) > 1e-12 or np.linalg.norm(h @ null) > 1e-12)
        if touches:
            return EquilibriumSet(
                structure="general", pieces=(), position_index=pos, state_names=names,
                formula="0 = A z − b F + s d F̂ (not solved)", setpoint=sp,
                assumptions=tuple(assumptions), velocity_row=_ro(c), free_directions=_ro(null),
                status=EquilibriaStatus.UNSUPPORTED,
                message="the linear part [A; c] is singular along directions that change the "
                        "compensation argument w = g·z or h·z: the equilibrium inclusion is not a "
                        "finite set of curves; reduce the loop (remove the uncontrolled mode)")
        free = null
        assumptions.append(f"[A; c] singular: set extends along {null.shape[1]} free direction(s)")

    pieces: list[EquilibriumPiece] = []
    scale = max(abs(lo), abs(hi), 1e-300)
    if not active:
        # F̂ plays no role: z = F z_F with F in the rest interval, subject to residual condition
        consistent = np.linalg.norm(resF) <= 1e-9 * nF
        if consistent and hi > lo:
            pieces.append(_segment_piece(lo * zF, hi * zF, pos, lo, hi, (lo, hi), None,
                                         "z = F·z_F, F ∈ rest interval (no compensation)"))
        elif consistent:  # degenerate rest interval lo = hi
            pieces.append(_point_piece(lo * zF, pos, lo, None, "rest interval is a point"))
        elif lo <= 0.0 <= hi:  # residual forces F = 0
            pieces.append(_point_piece(np.zeros(nz), pos, 0.0, None,
                                       "linear part forces F = 0: isolated equilibrium"))
        formula = "A z = b F, c z = 0, F ∈ [−Fs⁻, Fs⁺]"
        if L["merged"]:
            formula = "A z = b Φ, c z = 0, Φ ∈ (1 − s)·[−Fs⁻, Fs⁺]  [7.9]-[7.12]"
    else:
        formula = ("A z = b F − s d F̂, c z = 0, F ∈ [−Fs⁻, Fs⁺], F̂ = F̂(g z) (w ≠ 0) or "
                   "clip(h z) (w = 0)")
        gF, gH = float(g @ zF), float(g @ zH)
        hF, hH = float(h @ zF), float(h @ zH)
        gscale = np.linalg.norm(g) * (np.linalg.norm(zF) + np.linalg.norm(zH)) + 1e-300
        phi = lambda w: signed_force(comp, w)  # noqa: E731
        mS = Sbasis.shape[1]

        # ---- branch w ≠ 0 -------------------------------------------------------------
        for sign, row in ((1.0, comp[0]), (-1.0, comp[1])):
            label = "w > 0" if sign > 0 else "w < 0"
            if mS == 2 and abs(gF) > 1e-9 * gscale:
                def Ffun(w, gF=gF, gH=gH):
                    w = np.asarray(w, float)
                    return (w - gH * phi(w)) / gF

                def zfun(w, Ffun=Ffun):
                    w = np.asarray(w, float).reshape(-1)
                    return Ffun(w)[:, None] * zF[None, :] + phi(w)[:, None] * zH[None, :]

                W, guaranteed = _search_radius(1.0 / gF, -gH / gF, row, scale, w_max)
                if not guaranteed:
                    assumptions.append(_unguarded(label, W))
                ivs, reached = _inclusion_intervals(lambda u, sg=sign: Ffun(sg * u), lo, hi, W, n_grid)
                if reached:
                    assumptions.append(f"{label}: inclusion holds up to the search radius {W:g}")
                for a_, b_ in ivs:
                    pieces.append(_curve_piece(zfun, Ffun, phi, sign, a_, b_, pos,
                                               f"{label}: F(w) = (w − g·z_H F̂(w))/g·z_F ∈ rest"))
            elif mS == 2:
                # w = gH·F̂(w) independent of F: roots, then F free in the rest interval
                for w, ph in _fixed_points(gH, phi, sign, row, w_max, n_grid, label, assumptions):
                    pieces.append(_segment_piece(lo * zF + ph * zH, hi * zF + ph * zH, pos, lo, hi,
                                                 (lo, hi), (ph, ph),
                                                 f"{label}: w* = g·z_H F̂(w*) = {w:.6g}, F free"))
            elif mS == 1:
                a1, a2 = float(Sbasis[0, 0]), float(Sbasis[1, 0])
                if abs(a2) > 1e-12:
                    kk = (a1 * gF + a2 * gH) / a2
                    for w, ph in _fixed_points(kk, phi, sign, row, w_max, n_grid, label,
                                               assumptions):
                        F = a1 * ph / a2
                        if lo - 1e-12 * scale <= F <= hi + 1e-12 * scale:
                            pieces.append(_point_piece(F * zF + ph * zH, pos, F, ph,
                                                       f"{label}: isolated, w* = {w:.6g}", "w"))
                # a2 = 0 would need F̂(w) = 0 at w ≠ 0: not for the laws of SPEC §1 (ignored)
        # ---- branch w = 0 -------------------------------------------------------------
        clo, chi = rest_interval_from_kernel(comp)
        eq_common = [np.array([gF, gH])]
        rhs_common = [0.0]
        if mS == 1:
            a = Sbasis[:, 0]
            eq_common.append(np.array([-a[1], a[0]]))
            rhs_common.append(0.0)
        elif mS == 0:
            eq_common += [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
            rhs_common += [0.0, 0.0]
        hrow = np.array([hF, hH])
        Fbox_rows = [np.array([1.0, 0.0]), np.array([-1.0, 0.0])]
        Fbox_rhs = [hi, -lo]
        cases = [("unsaturated F̂(0) = h·z", eq_common + [np.array([hF, hH - 1.0])],
                  rhs_common + [0.0], Fbox_rows + [hrow, -hrow], Fbox_rhs + [chi, -clo])]
        if chi > clo:
            cases.append(("F̂(0) saturated at +Fs", eq_common + [np.array([0.0, 1.0])],
                          rhs_common + [chi], Fbox_rows + [-hrow], Fbox_rhs + [-chi]))
            cases.append(("F̂(0) saturated at −Fs", eq_common + [np.array([0.0, 1.0])],
                          rhs_common + [clo], Fbox_rows + [hrow], Fbox_rhs + [clo]))
        big = 1e6 * (scale + max(abs(clo), abs(chi)))
        Z2 = np.column_stack([zF, zH])
        for label, E, e, D, f in cases:
            sol = _solve_planar(E, e, D, f, tol=1e-12, big=big)
            if sol is None:
                continue
            kind, V, unb = sol
            if unb:
                assumptions.append(f"w = 0 ({label}): set unbounded in (F, F̂)")
            Zv = V @ Z2.T
            note = f"w = 0, {label}"
            if kind == "point":
                pieces.append(_point_piece(Zv[0], pos, V[0, 0], V[0, 1], note))
            elif kind == "segment":
                pieces.append(_segment_piece(Zv[0], Zv[1], pos, V[0, 0], V[1, 0],
                                             (V[0, 0], V[1, 0]), (V[0, 1], V[1, 1]), note))
            else:
                xs = Zv[:, pos]
                pieces.append(EquilibriumPiece(
                    kind="polygon", points=_ro(Zv), param_name="F,Fhat", params=_ro(V),
                    position=(float(xs.min()), float(xs.max())),
                    friction_force=(float(V[:, 0].min()), float(V[:, 0].max())),
                    comp_force=(float(V[:, 1].min()), float(V[:, 1].max())), note=note,
                    basis=_ro(Z2), extremes=_ro(Zv[[int(np.argmin(xs)), int(np.argmax(xs))]])))
    # dedupe identical points
    uniq: list[EquilibriumPiece] = []
    for p in pieces:
        if p.kind == "point" and any(
                np.linalg.norm(np.asarray(q.points) - np.asarray(p.points)[0], axis=1).min()
                <= 1e-12 * (1 + np.linalg.norm(np.asarray(p.points))) for q in uniq
                if q.kind in ("point", "segment")):
            continue
        uniq.append(p)
    return EquilibriumSet(
        structure="general", pieces=tuple(uniq), position_index=pos, state_names=names,
        formula=formula, setpoint=sp, assumptions=tuple(assumptions),
        parameters={"rest_interval": [lo, hi], "comp_scale": s, "merged": L["merged"],
                    "z_F": zF.tolist(), "z_H": zH.tolist(), "rank_linear_part": rank},
        velocity_row=_ro(c), free_directions=_ro(free),
    )


def steady_state_bound(loop: Any, **kwargs: Any) -> float:
    """Steady-state position error bound of a loop: max |z[i] − setpoint| over its equilibria.

    Parameters
    ----------
    loop : ClosedLoop-like
    **kwargs
        Passed to :func:`compute_equilibria`.

    Returns
    -------
    float
        Bound [rad or m]; ``inf`` if the set is unbounded in the position, ``nan`` if empty.
    """
    return compute_equilibria(loop, **kwargs).bound


def steady_state_report(loop: Any, *, eq_set: EquilibriumSet | None = None,
                        **kwargs: Any) -> dict[str, Any]:
    """JSON-ready report of the equilibrium set and the steady-state error bound of a loop."""
    t0 = time.perf_counter()
    es = compute_equilibria(loop, **kwargs) if eq_set is None else eq_set
    lo, hi = es.error_interval
    return {
        "equilibrium_bound": es.bound,
        "error_interval": [float(lo), float(hi)],
        "position_interval": [float(x) for x in es.position],
        "n_pieces": len(es.pieces),
        "piece_intervals": [list(x) for x in es.piece_intervals],
        "piece_kinds": [p.kind for p in es.pieces],
        "zero_error_only": bool(es.bound == 0.0),
        "bounded": es.bounded,
        "formula": es.formula,
        "assumptions": list(es.assumptions),
        "wall_time_s": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------------------------
# Local stability by perturbation (thesis §3.2.2)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PerturbationStudy:
    """Outcome of a perturbation test of an equilibrium set (thesis §3.2.2).

    Attributes
    ----------
    n_points, radius, t_end, tol, seed, method : as requested
        Number of seeded initial states, perturbation radius (Euclidean, state units),
        horizon [s], return tolerance (distance to the set), RNG seed, simulation method.
    base_points : numpy.ndarray (n, nz)
        Points of the set that were perturbed (the two extreme-position states first).
    base_pieces : tuple of int
        Index (into ``eq_set.pieces``) of the piece each base point lies on.
    initial_states, final_states : numpy.ndarray (n, nz)
    final_distances : numpy.ndarray (n,)
        Distance of each final state to the set.
    verdicts : tuple of str
        ``"returned"`` (at rest inside the set within ``tol``), ``"escaped"`` (final distance
        > ``escape_factor``·radius, or sustained oscillation detected) or ``"undecided"``.
    statuses : tuple of str
        Simulator status of each run.
    classification : str
        ``"attracting"`` (all returned), ``"unstable"`` (some escaped) or ``"inconclusive"``.
    wall_time_s : float
    """

    n_points: int
    radius: float
    t_end: float
    tol: float
    seed: int
    method: str
    escape_factor: float
    base_points: np.ndarray
    base_pieces: tuple[int, ...]
    initial_states: np.ndarray
    final_states: np.ndarray
    final_distances: np.ndarray
    verdicts: tuple[str, ...]
    statuses: tuple[str, ...]
    wall_time_s: float

    @property
    def n_returned(self) -> int:
        """Number of runs that came back to the set."""
        return sum(v == "returned" for v in self.verdicts)

    @property
    def n_escaped(self) -> int:
        """Number of runs that left the set."""
        return sum(v == "escaped" for v in self.verdicts)

    @property
    def classification(self) -> str:
        """``attracting`` / ``unstable`` / ``inconclusive``."""
        if self.n_escaped:
            return "unstable"
        if self.n_returned == len(self.verdicts) and self.verdicts:
            return "attracting"
        return "inconclusive"

    def by_piece(self) -> dict[int, dict[str, int]]:
        """Verdict counts per perturbed piece: ``{piece: {"returned": n, ...}}``."""
        out: dict[int, dict[str, int]] = {}
        for p, v in zip(self.base_pieces, self.verdicts):
            d = out.setdefault(int(p), {"returned": 0, "escaped": 0, "undecided": 0})
            d[v] += 1
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "what": "perturbation test of an equilibrium set (thesis §3.2.2)",
            "n_points": self.n_points, "radius": self.radius, "t_end": self.t_end,
            "tol": self.tol, "seed": self.seed, "method": self.method,
            "escape_factor": self.escape_factor, "classification": self.classification,
            "n_returned": self.n_returned, "n_escaped": self.n_escaped,
            "verdicts": list(self.verdicts), "statuses": list(self.statuses),
            "base_pieces": list(self.base_pieces),
            "by_piece": {str(k): v for k, v in self.by_piece().items()},
            "final_distances": self.final_distances.tolist(),
            "initial_states": self.initial_states.tolist(),
            "final_states": self.final_states.tolist(),
            "wall_time_s": self.wall_time_s,
        }


def perturbation_stability(loop: Any, eq_set: EquilibriumSet | None = None, *,
                           n_points: int = 8, radius: float = 1e-2, t_end: float = 20.0,
                           tol: float = 1e-6, seed: int = 0, method: str = "exact",
                           escape_factor: float = 10.0,
                           simulate_fn: Callable[..., Any] | None = None,
                           scale: Sequence[float] | None = None,
                           **sim_kwargs: Any) -> PerturbationStudy:
    """Local stability of an equilibrium set by perturbation (thesis §3.2.2, SPEC §5).

    ``n_points`` states of the set (the two extreme-position states, then random ones, seeded)
    are displaced by a random direction of Euclidean length ``radius`` (componentwise scaled by
    ``scale`` if given), simulated for ``t_end`` seconds with ``simulate_fn`` (default
    :func:`workbench.verify.simulation.simulator.simulate`), and classified by
    :func:`workbench.verify.simulation.checks.converged_to_rest` and
    :func:`workbench.verify.simulation.checks.detect_oscillation`.

    Parameters
    ----------
    loop : ClosedLoop
    eq_set : EquilibriumSet, optional
        Default: :func:`compute_equilibria` of the loop.
    n_points : int
        Number of perturbed initial states.
    radius : float
        Perturbation size (state units).
    t_end : float
        Horizon [s].
    tol : float
        Distance to the set counted as "returned" (state units).
    seed : int
        RNG seed (base points and directions).
    method : str
        Passed to the simulator.
    escape_factor : float
        Final distance > escape_factor·radius counts as "escaped".
    simulate_fn : callable, optional
        ``simulate_fn(loop, z0, t_end, method=..., **sim_kwargs) -> Trajectory``.
    scale : sequence of float, optional
        Componentwise scale of the perturbation.
    """
    from workbench.verify.simulation.checks import converged_to_rest, detect_oscillation

    if simulate_fn is None:
        from workbench.verify.simulation.simulator import simulate as simulate_fn  # type: ignore[no-redef]
    t0 = time.perf_counter()
    es = compute_equilibria(loop) if eq_set is None else eq_set
    rng = np.random.default_rng(seed)
    base = es.sample(n_points, rng)
    pieces_of = tuple(int(np.argmin([p.distance(zb) for p in es.pieces])) for zb in base)
    nz = base.shape[1]
    dirs = rng.standard_normal((n_points, nz))
    if scale is not None:
        dirs = dirs * np.asarray(scale, float)[None, :]
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    z0s = base + radius * dirs
    finals, dists, verdicts, statuses = [], [], [], []
    for z0 in z0s:
        traj = simulate_fn(loop, z0, t_end, method=method, **sim_kwargs)
        rc = converged_to_rest(traj, es, tol)
        osc = detect_oscillation(traj, section=np.asarray(es.velocity_row)
                                 if es.velocity_row is not None else None)
        fz = rc.final_state
        finals.append(fz)
        dists.append(rc.distance_to_set)
        statuses.append(str(getattr(traj, "status", "")))
        if rc.converged:
            verdicts.append("returned")
        elif osc.oscillating or rc.distance_to_set > escape_factor * radius:
            verdicts.append("escaped")
        else:
            verdicts.append("undecided")
    return PerturbationStudy(
        n_points=n_points, radius=radius, t_end=t_end, tol=tol, seed=seed, method=method,
        escape_factor=escape_factor, base_points=_ro(base), base_pieces=pieces_of,
        initial_states=_ro(z0s),
        final_states=_ro(np.array(finals)), final_distances=_ro(dists),
        verdicts=tuple(verdicts), statuses=tuple(statuses),
        wall_time_s=time.perf_counter() - t0,
    )


# The closed-form equilibrium set of each structure (SPEC §3–§7), attached to its type.
for _st, _fn in ((S1, flexible_servo_set), (S2, observer_feedback_set), (S3, full_order_observer_set),
                 (S4, reduced_order_observer_set), (S5, spr_design_set), (S6, pd_compensation_set)):
    register_aspect(_st, "equilibria", _fn)
del _st, _fn
