"""Periodic orbits of (nonsmooth) closed loops: shooting, monodromy matrices, Floquet multipliers.

SPEC §5, thesis [2.14]–[2.22]. A periodic orbit of ż = f(z) solves H(x, T) = φ_T(x) − x = 0.
Newton's step on the bordered system

    [[Φ_T − I, f(φ_T(x))], [f(x)ᵀ, 0]] · [Δx; ΔT] = [x − φ_T(x); 0]            [2.20]–[2.22]

with the phase condition f(x)ᵀΔx = 0 in the last row. Φ_T = ∂φ_T/∂x (the monodromy matrix) is,
for nonsmooth flows, the product of the smooth-segment transition matrices and the saltation
matrices of every switching event (Leine et al. 1998); a central finite difference of the flow is
the fallback and a cross-check. The Floquet multipliers are the eigenvalues of Φ_T; one of them is
1 for an autonomous system (reported as an accuracy measure, ``trivial_error``) and the orbit is
stable iff all others lie inside the unit circle — besides the multipliers 1 of a family of
cycles (:func:`family_directions`: a cycle on which a contact stays stuck has a neighbour at every
nearby stuck position), which are reported, not counted (``isolated``, ``transverse``). The
identity Φ_T·f(x) = f(φ_T(x)) is a second per-orbit check (``identity_error``). A start held on
sliding surfaces (a stuck contact, a sliding compensation input: every point of such an orbit)
gets the projection onto them as the first factor of Φ_T: the simulator starts Φ there
(:func:`workbench.verify.simulation.multi.held_projection`).

Symmetric orbits of odd systems (f(−z) = −f(z)) are refined with the half-period condition
φ_τ(x) = −x, τ = T/2. Its Jacobian M = −Φ_τ has the trivial eigenvalue +1, and Φ_T = Φ_τ² = M², so
the half-map eigenvalues separate a fold (a second eigenvalue of M at +1) from a symmetry-breaking
bifurcation (an eigenvalue of M at −1, i.e. a full multiplier +1 without a turning point).

Everything here is written against a small flow interface (:class:`Flow`): a callable
``flow(z0, T, sensitivity) -> (zT, Phi or None, info)`` plus ``vector_field(z)``. Adapters:
:class:`ODEFlow` (smooth ODE via SciPy with variational equations), :class:`SwitchedODEFlow`
(two smooth fields separated by one switching surface, transversal crossings with saltation
matrices; an independent reference for nonsmooth tests), :class:`CallableFlow` (any pair of
callables) and :class:`ClosedLoopFlow` (a ``workbench.verify.simulation.loop.ClosedLoop`` through
``workbench.verify.simulation.simulator``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence, runtime_checkable

import numpy as np

from workbench.errors import FlowError, ShootingError
from workbench.models.friction import kernel_force, kernel_rest_interval

from workbench.verify.simulation.flows import (FlowSystem, LoopFlow, _event_kind, _event_state,  # noqa: F401
                                               _event_time, _fd_jacobian)
from workbench.verify.simulation.trajectory import Event, EventKind, EventLog, SimStatus, Trajectory

__all__ = [
    "Flow",
    "FlowError",
    "ShootingError",
    "SimpleTrajectory",
    "reference_trajectory",
    "FlowSystem",
    "ODEFlow",
    "SwitchedODEFlow",
    "CallableFlow",
    "ClosedLoopFlow",
    "as_flow",
    "fd_monodromy",
    "monodromy",
    "floquet",
    "is_stable",
    "shoot",
    "PeriodicOrbit",
    "orbit_from_point",
    "point_to_polyline_distance",
    "same_orbit",
    "on_family",
    "family_directions",
    "family_amplitude",
    "is_odd_flow",
    "pick_phase_point",
]


# --------------------------------------------------------------------------------------------
# The flow interface
# --------------------------------------------------------------------------------------------

@runtime_checkable
class Flow(Protocol):
    """What the shooting and continuation algorithms need from a dynamical system.

    ``flow(z0, T, sensitivity)`` returns ``(zT, Phi, info)``: the state at time T, the state
    transition matrix ∂zT/∂z0 (with saltation matrices for nonsmooth flows) or ``None`` when
    ``sensitivity`` is False or the flow cannot provide it, and a dict ``info`` with optional keys
    ``stick_phases`` (int: slip→stick events over [0, T]), ``event_counts`` (dict kind → count),
    ``signature`` (tuple of event kinds, in order), ``trajectory`` (an object with arrays ``t``,
    ``z`` and optionally ``at(t)``), ``status``.

    Optional attributes used when present: ``n`` (state dimension), ``odd`` (True when
    f(−z) = −f(z) and the events are mirror-symmetric), ``section_index`` (index of the contact
    velocity, the Poincaré section v = 0 of the search), ``state_names``, and
    ``trajectory(z0, t_end)`` (a long simulation for the limit-cycle search).
    """

    def __call__(self, z0: np.ndarray, T: float, sensitivity: bool = False
                 ) -> tuple[np.ndarray, np.ndarray | None, dict]: ...

    def vector_field(self, z: np.ndarray) -> np.ndarray: ...


def is_odd_flow(flow: Any) -> bool:
    return bool(getattr(flow, "odd", False))


def reference_trajectory(t: Any, z: Any, events: Sequence[Any] = (), status: Any = SimStatus.COMPLETED,
                         dense: Callable[[float], np.ndarray] | None = None) -> Trajectory:
    """The :class:`~workbench.verify.simulation.trajectory.Trajectory` of a reference flow (the smooth and
    switched ODE flows below, integrated with scipy): sample times ``t`` (k,), states ``z`` (k, n),
    events as ``(t, kind, z)`` tuples or :class:`Event` values, optional dense output. One
    trajectory type for every flow; modes are 0 (no friction modes)."""
    t = np.asarray(t, dtype=float)
    z = np.asarray(z, dtype=float)
    evs = [Event(float(e[0]), EventKind(e[1]), np.asarray(e[2], dtype=float), 0, 0) if isinstance(e, tuple)
           else e for e in events]
    return Trajectory(t=t, z=z, modes=np.zeros(t.size, dtype=np.int64), events=evs, final_state=z[-1].copy(),
                      final_mode=0, status=SimStatus.parse(status), method="reference",
                      regularisation={"name": "none (reference flow, scipy solve_ivp DOP853)"},
                      monodromy=None, wall_time_s=0.0, dense=dense)


#: former name of :func:`reference_trajectory` (kept for callers)
SimpleTrajectory = reference_trajectory


class ODEFlow(FlowSystem):
    """Smooth ODE ż = f(z) integrated by SciPy (DOP853) with the variational equation
    Φ' = Df(z)·Φ for the sensitivity. ``jac`` is optional (central differences otherwise)."""

    def __init__(self, f: Callable[[np.ndarray], np.ndarray], n: int, *, jac=None, odd: bool = False,
                 rtol: float = 1e-11, atol: float = 1e-12, section_index: int = 1,
                 state_names: Sequence[str] | None = None, n_samples: int = 400):
        self.f = f
        self.n = int(n)
        self.jac = jac
        self.odd = bool(odd)
        self.rtol = rtol
        self.atol = atol
        self.section_index = section_index
        self.state_names = tuple(state_names) if state_names else tuple(f"z{i+1}" for i in range(n))
        self.n_samples = n_samples

    def vector_field(self, z):
        return np.asarray(self.f(np.asarray(z, dtype=float)), dtype=float)

    def vf_jacobian(self, x):
        return self._J(np.asarray(x, dtype=float))

    def _J(self, x):
        if self.jac is not None:
            return np.asarray(self.jac(x), dtype=float)
        return _fd_jacobian(self.f, x)

    def _integrate(self, z0, T, sensitivity):
        from scipy.integrate import solve_ivp

        n = self.n
        if T < 0:
            raise FlowError("negative integration time")
        if sensitivity:
            def rhs(t, y):
                x = y[:n]
                P = y[n:].reshape(n, n)
                return np.concatenate([self.f(x), (self._J(x) @ P).ravel()])
            y0 = np.concatenate([z0, np.eye(n).ravel()])
        else:
            def rhs(t, y):
                return self.f(y)
            y0 = z0
        if T == 0:
            zT = z0.copy()
            traj = SimpleTrajectory(np.array([0.0]), z0[None, :].copy())
            return zT, (np.eye(n) if sensitivity else None), {
                "stick_phases": 0, "event_counts": {}, "signature": (), "trajectory": traj, "status": SimStatus.COMPLETED}
        sol = solve_ivp(rhs, (0.0, T), y0, method="DOP853", rtol=self.rtol, atol=self.atol,
                        dense_output=True)
        if not sol.success:
            raise FlowError(f"integration failed: {sol.message}")
        yT = sol.y[:, -1]
        zT = yT[:n].copy()
        Phi = yT[n:].reshape(n, n).copy() if sensitivity else None
        dense = sol.sol
        ts = np.linspace(0.0, T, self.n_samples)
        zs = dense(ts)[:n].T

        traj = SimpleTrajectory(ts, zs, [], SimStatus.COMPLETED, lambda t, d=dense: d(t)[:n])
        return zT, Phi, {"stick_phases": 0, "event_counts": {}, "signature": (),
                         "trajectory": traj, "status": SimStatus.COMPLETED}


class SwitchedODEFlow(FlowSystem):
    """Two smooth fields separated by one switching surface h(z) = 0: ż = f⁺(z) where h > 0 and
    ż = f⁻(z) where h < 0, with *transversal crossings only* (sliding raises :class:`FlowError`).

    The sensitivity is the product of the variational solutions of the smooth segments and the
    saltation matrices S = I + (f_new − f_old)·∇hᵀ / (∇h·f_old) at each crossing (Leine et al.
    1998). An independent reference implementation (SciPy event location) used to test the
    shooting code against closed forms and against the Filippov simulator.
    """

    def __init__(self, f_plus, f_minus, h, n: int, *, grad_h=None, jac_plus=None, jac_minus=None,
                 odd: bool = False, rtol: float = 1e-11, atol: float = 1e-12, section_index: int = 1,
                 state_names: Sequence[str] | None = None, max_events: int = 100000,
                 n_samples_per_segment: int = 60):
        self.fp, self.fm, self.h = f_plus, f_minus, h
        self.n = int(n)
        self.grad_h = grad_h
        self.jp, self.jm = jac_plus, jac_minus
        self.odd = bool(odd)
        self.rtol, self.atol = rtol, atol
        self.section_index = section_index
        self.state_names = tuple(state_names) if state_names else tuple(f"z{i+1}" for i in range(n))
        self.max_events = max_events
        self.nseg = n_samples_per_segment

    def vf_jacobian(self, x):
        x = np.asarray(x, dtype=float)
        side = self._side(x)
        j = self.jp if side > 0 else self.jm
        f = self.fp if side > 0 else self.fm
        return np.asarray(j(x), dtype=float) if j is not None else _fd_jacobian(f, x)

    def _grad(self, x):
        if self.grad_h is not None:
            return np.asarray(self.grad_h(x), dtype=float)
        return _fd_jacobian(lambda y: np.atleast_1d(self.h(y)), x)[0]

    def _side(self, x):
        hv = float(self.h(x))
        if hv > 0:
            return 1
        if hv < 0:
            return -1
        g = self._grad(x)
        a, b = g @ self.fp(x), g @ self.fm(x)
        if a > 0 and b > 0:
            return 1
        if a < 0 and b < 0:
            return -1
        raise FlowError("initial state on the switching surface with no transversal direction")

    def vector_field(self, z):
        z = np.asarray(z, dtype=float)
        hv = float(self.h(z))
        if hv > 0:
            return np.asarray(self.fp(z), dtype=float)
        if hv < 0:
            return np.asarray(self.fm(z), dtype=float)
        try:
            return np.asarray(self.fp(z) if self._side(z) > 0 else self.fm(z), dtype=float)
        except FlowError:
            return 0.5 * (np.asarray(self.fp(z)) + np.asarray(self.fm(z)))

    def _integrate(self, z0, T, sensitivity):
        from scipy.integrate import solve_ivp

        n = self.n
        t = 0.0
        x = z0.copy()
        Phi = np.eye(n)
        side = self._side(x)
        events: list = []
        segs: list = []
        ts_all = [np.array([0.0])]
        zs_all = [x[None, :].copy()]
        while t < T:
            f = self.fp if side > 0 else self.fm
            jf = self.jp if side > 0 else self.jm

            if sensitivity:
                def rhs(tt, y, f=f, jf=jf):
                    xx = y[:n]
                    P = y[n:].reshape(n, n)
                    J = np.asarray(jf(xx)) if jf is not None else _fd_jacobian(f, xx)
                    return np.concatenate([f(xx), (J @ P).ravel()])
                y0 = np.concatenate([x, Phi.ravel()])
            else:
                def rhs(tt, y, f=f):
                    return f(y)
                y0 = x

            def ev(tt, y):
                return float(self.h(y[:n]))
            ev.terminal = True
            ev.direction = -1.0 if side > 0 else 1.0
            sol = solve_ivp(rhs, (t, T), y0, method="DOP853", rtol=self.rtol, atol=self.atol,
                            events=ev, dense_output=True)
            if not sol.success and sol.status != 1:
                raise FlowError(f"integration failed: {sol.message}")
            dense = sol.sol
            if sol.status == 1 and len(sol.t_events[0]):
                te = float(sol.t_events[0][0])
                ye = sol.y_events[0][0]
            else:
                te = float(sol.t[-1])
                ye = sol.y[:, -1]
            segs.append((t, te, dense))
            if te > t:
                tt = np.linspace(t, te, self.nseg)[1:]
                ts_all.append(tt)
                zs_all.append(dense(tt)[:n].T)
            x = ye[:n].copy()
            if sensitivity:
                Phi = ye[n:].reshape(n, n).copy()
            t = te
            if sol.status == 1 and t < T:
                g = self._grad(x)
                f_old = np.asarray(f(x))
                f_new = np.asarray((self.fm if side > 0 else self.fp)(x))
                a, b = g @ f_old, g @ f_new
                if a * b <= 0:
                    raise FlowError("sliding on the switching surface (not a transversal crossing)")
                if sensitivity:
                    S = np.eye(n) + np.outer(f_new - f_old, g) / a
                    Phi = S @ Phi
                events.append((t, "crossing", x.copy()))
                side = -side
                if len(events) > self.max_events:
                    raise FlowError("too many events (Zeno?)")
            elif sol.status != 1:
                break
        ts = np.concatenate(ts_all)
        zs = np.vstack(zs_all)

        def at(tq, segs=segs):
            for (a, b, d) in segs:
                if tq <= b:
                    return d(min(max(tq, a), b))[:n]
            return segs[-1][2](segs[-1][1])[:n]

        traj = SimpleTrajectory(ts, zs, events, SimStatus.COMPLETED, at)
        return x, (Phi if sensitivity else None), {
            "stick_phases": 0, "event_counts": {k: v for k, v in traj.event_counts().items() if v},
            "signature": tuple(e.kind for e in traj.events), "trajectory": traj, "status": SimStatus.COMPLETED}


class CallableFlow(FlowSystem):
    """Wrap ``flow_fn(z0, T, sensitivity) -> (zT, Phi|None, info)`` and ``vector_field(z)``."""

    def __init__(self, flow_fn, vector_field, n: int, *, odd: bool = False, section_index: int = 1,
                 trajectory_fn=None, state_names: Sequence[str] | None = None):
        self._flow = flow_fn
        self._vf = vector_field
        self.n = int(n)
        self.odd = bool(odd)
        self.section_index = section_index
        self._traj = trajectory_fn
        self.state_names = tuple(state_names) if state_names else tuple(f"z{i+1}" for i in range(n))

    def __call__(self, z0, T, sensitivity: bool = False):
        zT, Phi, info = self._flow(np.asarray(z0, dtype=float), float(T), bool(sensitivity))
        return np.asarray(zT, dtype=float), (None if Phi is None else np.asarray(Phi, float)), dict(info or {})

    def vector_field(self, z):
        return np.asarray(self._vf(np.asarray(z, dtype=float)), dtype=float)

    def trajectory(self, z0, t_end, **kw):
        if self._traj is not None:
            return self._traj(np.asarray(z0, float), float(t_end))
        _, _, info = self(z0, t_end, False)
        if "trajectory" not in info:
            raise FlowError("this flow provides no trajectory")
        return info["trajectory"]


# --------------------------------------------------------------------------------------------
# ClosedLoop adapter (workbench.verify.simulation.loop / simulate)
# --------------------------------------------------------------------------------------------

class ClosedLoopFlow(LoopFlow):
    """A ``ClosedLoop`` (ż = A z − b F(c z) + d s F̂(g z), ARCHITECTURE.md) as a :class:`Flow`,
    through ``workbench.verify.simulation.simulator.flow`` / ``simulate`` (exact Filippov simulation with
    saltation matrices). ``odd`` is detected from the symmetry of the friction parameters."""

    def __init__(self, loop: Any, *, method: str = "exact", rtol: float = 1e-10, atol: float = 1e-12,
                 max_events: int | None = None, max_wall_s: float | None = 20.0, odd: bool | None = None):
        self.loop = loop
        self.method = method
        self.rtol, self.atol = rtol, atol
        self.max_events = max_events
        self.max_wall_s = max_wall_s
        A = np.asarray(loop.A, dtype=float)
        self.n = A.shape[0]
        self.c = np.asarray(loop.c, dtype=float)
        nz = np.flatnonzero(np.abs(self.c) > 0)
        self.section_index = int(nz[0]) if nz.size == 1 else int(np.argmax(np.abs(self.c)))
        self.state_names = tuple(getattr(loop, "state_names", ()) or (f"z{i+1}" for i in range(self.n)))
        if odd is None:
            odd = self._detect_odd()
        self.odd = bool(odd)

    def _detect_odd(self) -> bool:
        lp = self.loop
        fr = np.asarray(lp.friction, dtype=float)
        ok = np.allclose(fr[0], fr[1])
        s = float(getattr(lp, "comp_scale", 0.0) or 0.0)
        if s != 0.0:
            cp = np.asarray(lp.compensation, dtype=float)
            ok = ok and np.allclose(cp[0], cp[1])
        return bool(ok)

    def vf_jacobian(self, z):
        """Jacobian of the vector field in the mode at z (:meth:`ClosedLoop.jacobian`)."""
        return np.asarray(self.loop.jacobian(np.asarray(z, dtype=float)), dtype=float)

    def _run(self, z0, t_end, **kw):
        from workbench.verify.simulation import simulator as simmod

        return simmod.simulate(self.loop, z0, t_end, method=self.method, **kw)


def as_flow(obj: Any, **kw) -> Any:
    """A :class:`Flow` from a flow, a 1-contact ``ClosedLoop`` (anything with ``A, b, c,
    friction``) or a ``ClosedLoop`` of p > 1 contacts (its
    :class:`~workbench.verify.simulation.multi.MultiLoopFlow`)."""
    if hasattr(obj, "vector_field") and callable(obj) and not hasattr(obj, "friction"):
        return obj
    from workbench.verify.simulation.loop import ClosedLoop

    if isinstance(obj, ClosedLoop) and obj.p > 1:
        from workbench.verify.simulation.multi import MultiLoopFlow

        return MultiLoopFlow(obj, **kw)
    if all(hasattr(obj, a) for a in ("A", "b", "c", "friction")):
        return ClosedLoopFlow(obj, **kw)
    if hasattr(obj, "vector_field") and callable(obj):
        return obj
    raise TypeError(f"cannot make a flow from {type(obj).__name__}")


# --------------------------------------------------------------------------------------------
# Monodromy and multipliers
# --------------------------------------------------------------------------------------------

def fd_monodromy(flow: Flow, x: np.ndarray, T: float, *, h: float | None = None,
                 rel_h: float = 1e-6) -> np.ndarray:
    """Central finite-difference ∂φ_T/∂x (2n flow evaluations). Unreliable where the flow map has
    one-sided kinks (grazing, stick entry near the ends); prefer the saltation monodromy."""
    x = np.asarray(x, dtype=float)
    n = x.size
    scale = max(1e-12, float(np.max(np.abs(x))))
    Phi = np.empty((n, n))
    for j in range(n):
        hj = h if h is not None else rel_h * max(scale, abs(x[j]), 1e-3)
        e = np.zeros(n)
        e[j] = hj
        zp, _, _ = flow(x + e, T, False)
        zm, _, _ = flow(x - e, T, False)
        Phi[:, j] = (np.asarray(zp) - np.asarray(zm)) / (2 * hj)
    return Phi


def monodromy(flow: Flow, x: np.ndarray, T: float, *, method: str = "auto"):
    """(zT, Φ, info, method_used). ``method``: 'auto' (analytic if the flow gives it, else FD),
    'analytic' or 'fd'."""
    if method in ("auto", "analytic"):
        zT, Phi, info = flow(x, T, True)
        if Phi is not None:
            return np.asarray(zT), np.asarray(Phi), info, "analytic"
        if method == "analytic":
            raise FlowError("the flow provides no analytic sensitivity")
    zT, _, info = flow(x, T, False)
    return np.asarray(zT), fd_monodromy(flow, x, T), info, "fd"


def _trivial_index(eigvals: np.ndarray, eigvecs: np.ndarray, fx: np.ndarray) -> int:
    """Index of the trivial multiplier: the eigenvector best aligned with f(x), among the
    eigenvalues near 1 (within 0.1), else simply the closest to 1."""
    dist = np.abs(eigvals - 1.0)
    nf = float(np.linalg.norm(fx))
    if nf > 0:
        align = np.abs(eigvecs.conj().T @ fx) / (np.linalg.norm(eigvecs, axis=0) * nf + 1e-300)
        cand = np.flatnonzero(dist < max(0.1, 2 * dist.min()))
        if cand.size:
            return int(cand[np.argmax(align[cand] - 0.1 * dist[cand])])
    return int(np.argmin(dist))


def floquet(Phi: np.ndarray, fx: np.ndarray | None = None):
    """Multipliers of Φ sorted by decreasing modulus, the index of the trivial one, the
    eigenvectors. The trivial multiplier is the one whose eigenvector is aligned with f(x)."""
    w, V = np.linalg.eig(np.asarray(Phi, dtype=float))
    order = np.argsort(-np.abs(w), kind="stable")
    w, V = w[order], V[:, order]
    ti = _trivial_index(w, V, fx) if fx is not None else int(np.argmin(np.abs(w - 1.0)))
    return w, ti, V


# --------------------------------------------------------------------------------------------
# Orbit geometry helpers
# --------------------------------------------------------------------------------------------

def _nearest_on_polyline(q: np.ndarray, P: np.ndarray, closed: bool = True) -> tuple[float, int, float]:
    """(distance, k, t) of the point q to the polyline through the rows of P: the nearest point
    is P[k] + t·(P[k+1] − P[k]) (indices modulo len(P) when ``closed``)."""
    if closed:
        P = np.vstack([P, P[:1]])
    a = P[:-1]
    b = P[1:]
    if not a.shape[0]:
        return float(np.linalg.norm(P[0] - q)), 0, 0.0
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    tt = np.where(L2 > 0, np.einsum("ij,ij->i", q - a, ab) / np.where(L2 > 0, L2, 1), 0.0)
    tt = np.clip(tt, 0.0, 1.0)
    proj = a + tt[:, None] * ab
    d = np.linalg.norm(proj - q, axis=1)
    k = int(np.argmin(d))
    return float(d[k]), k, float(tt[k])


def point_to_polyline_distance(p: np.ndarray, pts: np.ndarray, closed: bool = True,
                               scale: np.ndarray | None = None) -> float:
    """Euclidean distance of p to the polyline through pts (k, n), optionally scaled per state."""
    P = np.asarray(pts, dtype=float)
    q = np.asarray(p, dtype=float)
    if scale is not None:
        P = P / scale
        q = q / scale
    return _nearest_on_polyline(q, P, closed)[0]


# --------------------------------------------------------------------------------------------
# PeriodicOrbit
# --------------------------------------------------------------------------------------------

def _cplx_pairs(w: np.ndarray) -> list[list[float]]:
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(w)]


@dataclass(frozen=True, eq=False)
class PeriodicOrbit:
    """A refined periodic orbit. ``point`` is on the orbit (chosen in a slip phase, away from
    switching surfaces), ``multipliers`` are all eigenvalues of the monodromy matrix (sorted by
    modulus, ``trivial_index`` marks the one that should be 1), ``samples`` are states along one
    period (for distances, plots, max |z_i|)."""

    point: np.ndarray
    period: float
    multipliers: np.ndarray
    trivial_index: int
    stable: bool
    max_abs: np.ndarray
    min_state: np.ndarray
    max_state: np.ndarray
    stick_phases: int
    symmetric: bool
    residual: float
    identity_error: float
    monodromy_method: str
    iterations: int = 0
    half_multipliers: np.ndarray | None = None
    event_counts: dict = field(default_factory=dict)
    signature: tuple = ()
    samples: np.ndarray | None = None
    param: float | None = None
    state_names: tuple = ()
    warnings: tuple = ()
    family_indices: tuple = ()
    family_directions: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.point.size)

    @property
    def amplitude(self) -> float:
        """The size of the first state's motion (e.g. the position), in its units: max |z₀| over
        the orbit, or, for a member of a family of cycles whose directions move z₀, the part that
        does not depend on the member.

        The members of a family of translates (the two-contact stage's cycles at every stuck
        position of carriage 2) carry the same oscillation about centres that move along the
        family; max |z₀| of a member would depend on which member a run reached first.  The
        amplitude is then the smallest max |z₀| over the translates z + D·α of the orbit along
        its family directions D (:func:`family_directions`): half the peak-to-peak of z₀,
        (max z₀ − min z₀)/2, the same for every member.  A direction moves z₀ when its z₀
        component, relative to z₀'s size, exceeds ``FAMILY_TOL`` of the direction's largest
        relative component.  An isolated orbit, or a family along which z₀ does
        not move, keeps max |z₀|.  ``max_abs``, ``min_state`` and ``max_state`` are always the
        member's own.

        Examples
        --------
        A member of a family of circles of radius 0.1 translated along the first state, built by
        hand at the centre 0.3 (and the same samples as an isolated orbit):

        >>> import numpy as np
        >>> th = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
        >>> S = np.column_stack([0.3 + 0.1 * np.cos(th), 0.1 * np.sin(th)])
        >>> orb = PeriodicOrbit(point=S[0], period=2 * np.pi, multipliers=np.array([1.0, 1.0]),
        ...                     trivial_index=0, stable=True, max_abs=np.abs(S).max(axis=0),
        ...                     min_state=S.min(axis=0), max_state=S.max(axis=0), stick_phases=0,
        ...                     symmetric=False, residual=0.0, identity_error=0.0, monodromy_method="fd",
        ...                     samples=S, family_indices=(1,), family_directions=np.array([[1.0], [0.0]]))
        >>> round(float(orb.max_abs[0]), 6), round(orb.amplitude, 6)
        (0.4, 0.1)
        >>> round(dataclasses.replace(orb, family_indices=(), family_directions=None).amplitude, 6)
        0.4
        """
        return family_amplitude(self.max_abs, self.min_state, self.max_state,
                                None if self.isolated else self.family_directions)

    @property
    def trivial_multiplier(self) -> complex:
        return complex(self.multipliers[self.trivial_index])

    @property
    def trivial_error(self) -> float:
        return float(abs(self.multipliers[self.trivial_index] - 1.0))

    @property
    def nontrivial(self) -> np.ndarray:
        return np.delete(self.multipliers, self.trivial_index)

    @property
    def isolated(self) -> bool:
        """False when the orbit is a member of a family of cycles (:func:`family_directions`)."""
        return not self.family_indices

    @property
    def transverse(self) -> np.ndarray:
        """The multipliers that decide stability: all but the trivial one and the family's."""
        return np.delete(self.multipliers, [self.trivial_index, *self.family_indices])

    @property
    def spectral_radius(self) -> float:
        """Largest modulus of the :attr:`transverse` multipliers (< 1: stable)."""
        nt = self.transverse
        return float(np.max(np.abs(nt))) if nt.size else 0.0

    def mirror(self) -> "PeriodicOrbit":
        """The orbit through −x (for odd systems, the mirror image; identical if symmetric)."""
        return dataclasses.replace(
            self, point=-self.point, min_state=-self.max_state, max_state=-self.min_state,
            samples=None if self.samples is None else -self.samples)

    def to_dict(self, *, include_samples: bool = False) -> dict:
        d = {
            "param": self.param,
            "period": float(self.period),
            "amplitude": self.amplitude,
            "max_abs": [float(v) for v in self.max_abs],
            "min_state": [float(v) for v in self.min_state],
            "max_state": [float(v) for v in self.max_state],
            "point": [float(v) for v in self.point],
            "floquet": _cplx_pairs(self.multipliers),
            "trivial_multiplier": [self.trivial_multiplier.real, self.trivial_multiplier.imag],
            "trivial_error": self.trivial_error,
            "identity_error": float(self.identity_error),
            "stable": bool(self.stable),
            "spectral_radius": self.spectral_radius,
            "isolated": self.isolated,
            "stick_phases": int(self.stick_phases),
            "symmetric": bool(self.symmetric),
            "residual": float(self.residual),
            "monodromy": self.monodromy_method,
            "iterations": int(self.iterations),
            "event_counts": {str(k): int(v) for k, v in self.event_counts.items()},
            "state_names": list(self.state_names),
        }
        if not self.isolated:
            d["family_dimension"] = len(self.family_indices)
            d["family_multipliers"] = _cplx_pairs(self.multipliers[list(self.family_indices)])
            d["family_directions"] = np.asarray(self.family_directions, dtype=float).T.tolist()
        if self.half_multipliers is not None:
            d["half_period_multipliers"] = _cplx_pairs(self.half_multipliers)
        if self.warnings:
            d["warnings"] = list(self.warnings)
        if include_samples and self.samples is not None:
            d["samples"] = self.samples.tolist()
        return d


def family_amplitude(max_abs: np.ndarray, min_state: np.ndarray, max_state: np.ndarray,
                     directions: np.ndarray | None) -> float:
    """The size of the first state's motion on an orbit, member-independent for a family of
    cycles (the rule of :attr:`PeriodicOrbit.amplitude`, also used for the points of a
    continued branch): max |z₀|, or, when the family ``directions`` (n×k, or None for an
    isolated orbit) move z₀, half its peak-to-peak (max z₀ − min z₀)/2 — the smallest max |z₀|
    over the translates of the orbit along them.

    Examples
    --------
    >>> import numpy as np
    >>> family_amplitude(np.array([0.4, 0.1]), np.array([0.2, -0.1]), np.array([0.4, 0.1]),
    ...                  np.array([[1.0], [0.0]]))
    0.1
    """
    if directions is not None:
        n = int(np.size(max_abs))
        D = np.asarray(directions, dtype=float).reshape(n, -1)
        Dr = np.abs(D) / _state_scale(max_abs)[:, None]     # relative to the size per state
        if np.any(Dr[0] > FAMILY_TOL * Dr.max(axis=0)):
            return 0.5 * float(max_state[0] - min_state[0])
    return float(max_abs[0])


def same_orbit(a: PeriodicOrbit, b: PeriodicOrbit, tol: float = 1e-3) -> bool:
    """The one rule that says two refined cycles are the same, for every flow and every number
    of contacts: their periods agree (within 10·tol relative) and

    * a point of one lies on the other (distance relative to the orbits' size per state, below
      tol·√n): the same closed curve, whatever the phase of the points; or
    * they are members of one family of cycles: one orbit, as a whole, is a translate of the
      other along the other's verified family directions (:func:`family_directions`; every
      sample of the one, shifted back, lies on the other within the same distance).  In the
      closed loops of this workbench (affine between switching surfaces, slip forces that depend
      on velocities only) a translate Δ with C·Δ = G·Δ = 0 changes the held forces affinely, so
      when both ends are cycles every translate in between is one: the family is connected.

    Examples
    --------
    >>> import numpy as np
    >>> from workbench.verify.orbits.shooting import ODEFlow, shoot, same_orbit
    >>> osc = ODEFlow(lambda z: np.array([z[1] + z[0] * (1 - z @ z), -z[0] + z[1] * (1 - z @ z)]), 2)
    >>> a = shoot(osc, [1.0, 0.0], 6.3)
    >>> b = shoot(osc, [0.0, 1.0], 6.3)          # the same circle, another phase
    >>> same_orbit(a, b)
    True
    """
    if abs(a.period - b.period) > 10 * tol * max(a.period, b.period):
        return False
    scale = np.maximum(np.maximum(a.max_abs, b.max_abs), 1e-12)
    if b.samples is not None:
        d = point_to_polyline_distance(a.point, b.samples, scale=scale)
    elif a.samples is not None:
        d = point_to_polyline_distance(b.point, a.samples, scale=scale)
    else:
        d = float(np.linalg.norm((a.point - b.point) / scale))
    if d < tol * math.sqrt(a.n):
        return True
    return _family_translate(a, b, tol) or _family_translate(b, a, tol)


def _family_translate(a: PeriodicOrbit, b: PeriodicOrbit, tol: float) -> bool:
    """Whether the orbit b is a translate of a along a's family directions (see
    :func:`same_orbit` and :func:`on_family`)."""
    if b.samples is None:
        return False
    return on_family(a, b.point, b.samples, tol, max_abs=b.max_abs)


def on_family(a: PeriodicOrbit, point: np.ndarray, samples: np.ndarray, tol: float = 1e-3, *,
              max_abs: np.ndarray | None = None) -> bool:
    """Whether the closed curve through ``point`` sampled by ``samples`` (states along one period,
    shape (k, n), in state units) is a translate of the orbit ``a`` along a's verified family
    directions (:func:`family_directions`): the family half of :func:`same_orbit`'s rule, for a
    refined orbit or for one period of a simulated motion that recurs (the search asks it before
    shooting).

    The translation Δ is the one that puts ``point``, seen across the family directions, onto a;
    every sample shifted back by Δ must lie on a's closed polyline within tol·√m (m states compared,
    each relative to the larger of the two curves' sizes, ``max_abs`` of the second, default the
    largest |state| of ``samples`` and ``point``).  States that stay below tol times the largest
    state's size on both curves carry no shape and are left out (relative to their own size they
    would decide alone: a member at the end of the family, where the held contact slips by 10⁻⁵ of
    the motion's velocity once a period, against one that stays stuck, 0).  An isolated orbit
    (no family directions) has no translates: False.

    Parameters
    ----------
    a : PeriodicOrbit
        The refined orbit whose family is asked about.
    point : ndarray
        A state on the second curve, shape (n,), state units.
    samples : ndarray
        States along one period of the second curve, shape (k, n), state units.
    tol : float
        Relative distance (dimensionless), as in :func:`same_orbit`.
    max_abs : ndarray, optional
        Size of the second curve per state (default: from ``samples`` and ``point``).

    Examples
    --------
    The Hopf oscillator with a third state that does not move (see :func:`family_directions`):
    the cycle at z₃ = 0.5 is a translate of the one at z₃ = 0.2, a circle of another radius is not.

    >>> import numpy as np
    >>> from workbench.verify.orbits.shooting import ODEFlow, on_family, shoot
    >>> def f(z):
    ...     r2 = z[0] ** 2 + z[1] ** 2
    ...     return np.array([0.3 * z[0] - 2 * z[1] - z[0] * r2, 2 * z[0] + 0.3 * z[1] - z[1] * r2, 0.0])
    >>> orb = shoot(ODEFlow(f, 3), [0.55, 0.0, 0.2], np.pi)
    >>> th = np.linspace(0.0, 2 * np.pi, 100, endpoint=False)
    >>> r = np.sqrt(0.3)
    >>> circle = np.column_stack([r * np.cos(th), r * np.sin(th), np.full(th.size, 0.5)])
    >>> on_family(orb, circle[0], circle), on_family(orb, 0.8 * circle[0], 0.8 * circle)
    (True, False)
    """
    if a.family_directions is None or a.samples is None:
        return False
    zs = np.asarray(samples, dtype=float)
    zp = np.asarray(point, dtype=float)
    if zs.ndim != 2 or zs.shape[0] == 0:
        return False
    mb = (np.maximum(np.abs(zs).max(axis=0), np.abs(zp)) if max_abs is None
          else np.asarray(max_abs, dtype=float))
    size = np.maximum(a.max_abs, mb)
    live = size >= tol * float(np.max(size, initial=0.0))
    if not np.any(live):
        return False
    scale = _state_scale(size)[live]
    lim = tol * math.sqrt(int(np.count_nonzero(live)))
    Q, _ = np.linalg.qr(np.asarray(a.family_directions, dtype=float)[live] / scale[:, None])
    Pp = np.eye(scale.size) - Q @ Q.T
    A = a.samples[:, live] / scale
    Bs = zs[:, live] / scale
    q = zp[live] / scale
    # the point a(θ) of a whose coordinates across the family directions are the point's
    d, k, t = _nearest_on_polyline(Pp @ q, A @ Pp.T)
    if d >= lim:
        return False
    pa = A[k] + t * (A[(k + 1) % A.shape[0]] - A[k])
    delta = Q @ (Q.T @ (q - pa))
    step = max(1, Bs.shape[0] // 200)
    return all(_nearest_on_polyline(zb - delta, A)[0] < lim for zb in Bs[::step])


# --------------------------------------------------------------------------------------------
# Shooting
# --------------------------------------------------------------------------------------------

def _traj_samples(info: dict, T: float, x0: np.ndarray, n_dense: int = 400) -> np.ndarray:
    traj = info.get("trajectory")
    if traj is None:
        return x0[None, :]
    z = np.asarray(traj.z, dtype=float)
    t = np.asarray(traj.t, dtype=float)
    pieces = [z]
    if hasattr(traj, "at") and t.size < n_dense:
        try:
            ts = np.linspace(0.0, T, n_dense)
            pieces.append(np.array([np.asarray(traj.at(tt), dtype=float) for tt in ts]))
        except Exception:  # pragma: no cover - defensive
            pass
    if len(pieces) > 1:
        # merge by time so the polyline stays ordered
        tt = np.concatenate([t, np.linspace(0.0, T, pieces[1].shape[0])])
        order = np.argsort(tt, kind="stable")
        return np.vstack(pieces)[order]
    return z


def pick_phase_point(traj: Any, t_from: float, t_to: float, vi: int, margin: float = 0.03) -> np.ndarray | None:
    """A state on the trajectory in [t_from, t_to] with large |v| (index vi) and at least
    margin·(t_to − t_from) away from every event (switching surfaces: the flow map has kinks
    there, and a velocity maximum often sits at a compensation switch). None if impossible."""
    t = np.asarray(traj.t, dtype=float)
    z = np.asarray(traj.z, dtype=float)
    sel = (t >= t_from) & (t <= t_to)
    if not np.any(sel):
        return None
    ts, zs = t[sel], z[sel]
    events = getattr(traj, "events", None)
    ev_t = events.t if isinstance(events, EventLog) else \
        np.array([_event_time(e) for e in (events or [])], dtype=float)
    ev_t = ev_t[(ev_t >= t_from - 1.0 * (t_to - t_from)) & (ev_t <= t_to + 1.0 * (t_to - t_from))]
    gap = margin * max(t_to - t_from, 1e-300)
    ok = np.ones(ts.size, dtype=bool)
    if ev_t.size:
        # |ts − te| > gap for every event te  <=>  for the nearest event on either side
        ev_s = np.sort(ev_t)
        j = np.searchsorted(ev_s, ts)
        ok &= np.abs(ts - ev_s[np.clip(j, 0, ev_s.size - 1)]) > gap
        ok &= np.abs(ts - ev_s[np.clip(j - 1, 0, ev_s.size - 1)]) > gap
    if not np.any(ok):
        return None
    k = np.flatnonzero(ok)[int(np.argmax(np.abs(zs[ok, vi])))]
    return zs[k].copy()


def _best_phase_point(samples: np.ndarray, flow: Flow) -> np.ndarray:
    """The sample with the largest |contact velocity| (away from the switching surfaces)."""
    vi = int(getattr(flow, "section_index", 1))
    vi = min(vi, samples.shape[1] - 1)
    return samples[int(np.argmax(np.abs(samples[:, vi])))].copy()


#: multipliers within this distance of 1, besides the trivial one, are tried as family directions
#: (the distance ``shoot`` accepts for the trivial multiplier itself)
FAMILY_TOL = 1e-3
#: shift along a candidate family direction, as a fraction of the orbit's size per state
FAMILY_SHIFT = 1e-2
#: a shifted point is periodic when φ_T moves it by less than this fraction of the shift: a
#: multiplier 1 without a family (a fold) moves it by O(shift²), i.e. by ~FAMILY_SHIFT of the shift
FAMILY_RESIDUAL = 1e-4
#: periods a shifted point is followed until it is periodic (its error off the neighbouring
#: member decays with the transverse multipliers)
FAMILY_PERIODS = 8


def _state_scale(max_abs: np.ndarray) -> np.ndarray:
    """Per-state size of an orbit for relative distances: max |zᵢ|, floored at 10⁻⁶ of the largest
    (a state that stays at 0, a stuck contact's velocity, would otherwise weigh 10¹² times more)."""
    m = np.asarray(max_abs, dtype=float)
    return np.maximum(m, max(1e-6 * float(np.max(m, initial=0.0)), 1e-12))


def _time_mean(info: dict, T: float, n: int = 512) -> np.ndarray | None:
    """The time average of the state over [0, T] on the flow's dense output (n equally spaced
    times: for a periodic motion the rectangle rule, accurate to O((T/n)²) across the kinks of
    the switching surfaces), or None without a dense output.  Phase-free: the average of a
    translated orbit is the translated average."""
    traj = info.get("trajectory")
    if traj is None or not hasattr(traj, "at"):
        return None
    try:
        return np.mean([np.asarray(traj.at(T * k / n), dtype=float) for k in range(n)], axis=0)
    except Exception:  # pragma: no cover - a dense output that cannot be evaluated
        return None


def family_directions(flow: Flow, x: np.ndarray, T: float, multipliers: np.ndarray, eigvecs: np.ndarray,
                      trivial_index: int, min_state: np.ndarray, max_state: np.ndarray, *,
                      residual: float = 0.0, tol: float = FAMILY_TOL, shift: float = FAMILY_SHIFT,
                      rel_residual: float = FAMILY_RESIDUAL, periods: int = FAMILY_PERIODS
                      ) -> tuple[tuple[int, ...], np.ndarray | None]:
    """The directions in which the periodic orbit through x is a member of a family of cycles, and
    the indices of their multipliers: ``(indices, D)`` with D of shape (n, k), or ``((), None)``.

    A cycle on which a contact sticks throughout (the two-contact stage: carriage 2 held while
    carriage 1 slips) has a neighbour at every nearby stuck position: the cycles form a family,
    and the monodromy has, besides the trivial multiplier 1 along f(x), one multiplier 1 per
    family dimension (SPEC §5: "one multiplier is 1 for an autonomous system"; the family's are
    not a bifurcation).  Candidates are the eigenvectors of the multipliers within ``tol`` of 1
    other than the trivial one, with their component along f(x) removed (the eigen-solver mixes
    the two in the double eigenvalue).  The flow decides: from y = x ± shift·u (u scaled to the
    orbit's size per state) one period takes the motion onto the neighbouring orbit, y₁ = φ_T(y),
    and y₁ is a family member when it is periodic, ‖φ_T(y₁) − y₁‖∞ ≤ rel_residual·‖shift·u‖∞ +
    10·residual, and its orbit is not x's (it moved by at least a tenth of the shift).  The
    removed f-part of u moves y along x's orbit's tangent, off a curved orbit by O(shift²): that
    error decays with the transverse multipliers, so y₁ is followed for up to ``periods``
    periods (y₁ ← φ_T(y₁)) until it is periodic.  A multiplier 1 without a family (a fold) keeps
    drifting by O(shift²) every period and is not confirmed; neither is a family whose
    transverse multipliers do not contract within ``periods`` (then the orbit stays "isolated").  The
    direction returned is the translation between the two orbits (see :func:`same_orbit`), the
    difference of their time averages over a period (phase-free), when the neighbour is that
    translate of the orbit; else u.

    Examples
    --------
    A Hopf oscillator with a third state that does not move (ż₃ = 0): a cycle at every z₃, the
    family of translates along e₃ (:func:`shoot` calls this through :func:`orbit_from_point`).

    >>> import numpy as np
    >>> from workbench.verify.orbits.shooting import ODEFlow, shoot
    >>> def f(z):
    ...     r2 = z[0] ** 2 + z[1] ** 2
    ...     return np.array([0.3 * z[0] - 2 * z[1] - z[0] * r2, 2 * z[0] + 0.3 * z[1] - z[1] * r2, 0.0])
    >>> orb = shoot(ODEFlow(f, 3), [0.55, 0.0, 0.2], np.pi)
    >>> orb.isolated, orb.stable, len(orb.family_indices)
    (False, True, 1)
    >>> np.round(orb.family_directions[:, 0] / orb.family_directions[2, 0], 6) + 0.0
    array([0., 0., 1.])
    """
    w = np.asarray(multipliers)
    cand = [k for k in range(w.size) if k != trivial_index and abs(w[k] - 1.0) < tol]
    if not cand:
        return (), None
    x = np.asarray(x, dtype=float)
    mn, mx = np.asarray(min_state, dtype=float), np.asarray(max_state, dtype=float)
    scale = _state_scale(np.maximum(np.abs(mn), np.abs(mx)))
    fs = np.asarray(flow.vector_field(x), dtype=float) / scale
    Vc = np.real(np.asarray(eigvecs)[:, cand]) / scale[:, None]
    if float(fs @ fs) > 0:
        Vc = Vc - np.outer(fs, fs @ Vc) / float(fs @ fs)
    Q, Rr = np.linalg.qr(Vc)
    rk = np.abs(np.diag(Rr))
    keep = rk > 1e-6 * max(float(rk.max(initial=0.0)), 1e-300)
    try:
        _, _, info0 = flow(x, T, False)
    except FlowError:
        return (), None
    own = np.vstack([x[None, :], _traj_samples(info0, T, x)])
    mean0 = _time_mean(info0, T)
    found = []
    for qv in Q[:, keep].T:
        u = qv / float(np.max(np.abs(qv))) * scale
        for sgn in (1.0, -1.0):
            lim = rel_residual * shift * float(np.max(np.abs(u))) + 10.0 * residual
            try:
                y1, _, _ = flow(x + sgn * shift * u, T, False)
                for _ in range(periods):
                    y2, _, info = flow(y1, T, False)
                    if float(np.max(np.abs(y2 - y1))) <= lim:
                        break
                    y1 = y2
                else:
                    continue
            except FlowError:
                continue
            if point_to_polyline_distance(y1, own, scale=scale) < 0.1 * shift:
                continue                      # back on x's own orbit: no neighbour
            mean1 = _time_mean(info, T)
            if mean0 is not None and mean1 is not None:
                delta = mean1 - mean0         # the translation, if the neighbour is a translate
                size = float(np.max(np.abs(delta / scale)))
                if size > 0 and point_to_polyline_distance(y1 - delta, own, scale=scale) < 1e-2 * size:
                    found.append(sgn * delta / size)
                    break
            found.append(u)
            break
    if not found:
        return (), None
    order = sorted(cand, key=lambda k: abs(w[k] - 1.0))[:len(found)]
    return tuple(sorted(order)), np.column_stack(found)


def is_stable(multipliers: np.ndarray, neutral: Sequence[int] = (), *, tol: float = 0.0) -> bool:
    """The stability rule for a periodic orbit (SPEC §5): every Floquet multiplier except the
    ``neutral`` ones (the trivial multiplier 1 of an autonomous orbit, and those of its family of
    cycles, :func:`family_directions`) lies inside the unit circle by ``tol``.

    Parameters
    ----------
    multipliers : ndarray
        The Floquet multipliers (eigenvalues of the monodromy Φ_T), dimensionless.
    neutral : sequence of int
        Indices left out of the test.
    tol : float
        Margin inside the unit circle (0: strictly inside).

    Examples
    --------
    >>> import numpy as np
    >>> is_stable(np.array([1.0, 0.5, -0.2]), (0,))
    True
    >>> is_stable(np.array([1.0, 1.02]), (0,))
    False
    """
    rest = np.delete(np.asarray(multipliers), list(neutral))
    return bool(np.all(np.abs(rest) < 1.0 - tol)) if rest.size else True


def orbit_from_point(flow: Flow, x: np.ndarray, T: float, *, monodromy_method: str = "auto",
                     residual: float = 0.0, iterations: int = 0, half: bool = False,
                     half_Phi: np.ndarray | None = None, sym_tol: float = 1e-5,
                     stable_tol: float = 0.0, param: float | None = None) -> PeriodicOrbit:
    """Evaluate everything about a (converged) periodic orbit through x with period T.

    The stability rule (SPEC §5), the one home of it: the orbit is ``stable`` iff every multiplier
    other than the trivial one and its family's (:func:`family_directions`) lies inside the unit
    circle by ``stable_tol``.  For a member of a family of cycles that means the family attracts
    its neighbourhood and the member is stable but not asymptotically so (a perturbation along
    the family moves the motion onto the neighbouring member); ``isolated`` says which case it is.
    """
    x = np.asarray(x, dtype=float)
    zT, Phi, info, used = monodromy(flow, x, T, method=monodromy_method)
    fx = flow.vector_field(x)
    fz = flow.vector_field(zT)
    w, ti, V = floquet(Phi, fx)
    nf = float(np.linalg.norm(fx))
    ident = float(np.linalg.norm(Phi @ fx - fz) / nf) if nf > 0 else float("nan")
    samples = _traj_samples(info, T, x)
    samples = np.vstack([x[None, :], samples])
    mx = samples.max(axis=0)
    mn = samples.min(axis=0)
    max_abs = np.maximum(np.abs(mx), np.abs(mn))
    fam_idx, fam_dirs = family_directions(flow, x, T, w, V, ti, mn, mx, residual=residual)
    stable = is_stable(w, (ti, *fam_idx), tol=stable_tol)
    scale = _state_scale(max_abs)
    # symmetry: φ_{T/2}(x) = −x up to tolerance
    traj = info.get("trajectory")
    z_half = None
    if traj is not None and hasattr(traj, "at"):
        try:
            z_half = np.asarray(traj.at(T / 2), dtype=float)
        except Exception:
            z_half = None
    if z_half is None:
        z_half = np.asarray(flow(x, T / 2, False)[0])
    sym_gap = float(np.max(np.abs((z_half + x) / scale)))
    live = max_abs > 1e-6 * float(np.max(max_abs, initial=0.0))   # states that move (not a held 0)
    smallest = float(scale[live].min()) if np.any(live) else float(scale.min())
    symmetric = bool(sym_gap < max(sym_tol, 100.0 * residual / smallest))
    half_w = None
    if half_Phi is None and symmetric and is_odd_flow(flow):
        try:
            _, half_Phi, _, _ = monodromy(flow, x, T / 2, method=monodromy_method)
        except FlowError:
            half_Phi = None
    if half_Phi is not None:
        M = -np.asarray(half_Phi)
        hw, hti, _ = floquet(M, fx)
        half_w = hw
    warnings = []
    if "warning" in info:
        warnings.append(str(info["warning"]))
    return PeriodicOrbit(
        point=x.copy(), period=float(T), multipliers=w, trivial_index=ti, stable=stable,
        max_abs=max_abs, min_state=mn, max_state=mx,
        stick_phases=int(info.get("stick_phases", 0)), symmetric=symmetric, residual=float(residual),
        identity_error=ident, monodromy_method=used, iterations=iterations, half_multipliers=half_w,
        event_counts=dict(info.get("event_counts", {})), signature=tuple(info.get("signature", ())),
        samples=samples, param=param,
        state_names=tuple(getattr(flow, "state_names", ()) or ()), warnings=tuple(warnings),
        family_indices=fam_idx, family_directions=fam_dirs)


def _newton_orbit(flow: Flow, x0, T0, *, half: bool, tol: float, max_iter: int, method: str,
                  max_halvings: int = 8):
    """Damped Newton on φ_τ(x) ∓ x = 0 with f(x_k)ᵀΔx = 0. Returns (x, τ, res, it, Phi_tau, used)."""
    sgn = 1.0 if half else -1.0  # residual r = φ_τ(x) + sgn·x
    x = np.asarray(x0, dtype=float).copy()
    tau = float(T0)
    n = x.size
    I = np.eye(n)
    zT, Phi, info, used = monodromy(flow, x, tau, method=method)
    r = zT + sgn * x
    res = float(np.max(np.abs(r)))
    for it in range(1, max_iter + 1):
        if res < tol:
            return x, tau, res, it - 1, Phi, used
        fx = flow.vector_field(x)
        fz = flow.vector_field(zT)
        J = np.zeros((n + 1, n + 1))
        J[:n, :n] = Phi + sgn * I
        J[:n, n] = fz
        J[n, :n] = fx
        rhs = -np.concatenate([r, [0.0]])
        try:
            d = np.linalg.solve(J, rhs)
        except np.linalg.LinAlgError:
            d = np.linalg.lstsq(J, rhs, rcond=None)[0]
        if not np.all(np.isfinite(d)):
            raise ShootingError("singular Newton system", residual=res, iterations=it, x=x, T=tau)
        lam = 1.0
        accepted = False
        for _ in range(max_halvings + 1):
            xt = x + lam * d[:n]
            tt = tau + lam * d[n]
            if tt <= 0:
                lam *= 0.5
                continue
            try:
                if used == "analytic":
                    zt, Pt, _, _ = monodromy(flow, xt, tt, method="analytic")
                else:
                    zt, _, _ = flow(xt, tt, False)
                    Pt = None
            except FlowError:
                lam *= 0.5
                continue
            rt = zt + sgn * xt
            rest = float(np.max(np.abs(rt)))
            if np.isfinite(rest) and (rest < (1 - 1e-4 * lam) * res or rest < tol):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            raise ShootingError(f"line search failed (residual {res:.3e})", residual=res,
                                iterations=it, x=x, T=tau)
        x, tau, r, res = xt, tt, rt, rest
        zT = zt
        if Pt is not None:
            Phi = Pt
        else:
            zT, Phi, _, used = monodromy(flow, x, tau, method=method)
    if res < tol:
        return x, tau, res, max_iter, Phi, used
    raise ShootingError(f"no convergence in {max_iter} iterations (residual {res:.3e})",
                        residual=res, iterations=max_iter, x=x, T=tau)


def shoot(flow: Flow, x0: Sequence[float], T0: float, *, tol: float = 1e-8, max_iter: int = 30,
          monodromy: str = "auto", symmetric: str | bool = "auto", sym_guess_tol: float = 0.1,
          reanchor: bool = True, stable_tol: float = 0.0, param: float | None = None,
          equilibrium_tol: float = 1e-4, trivial_tol: float = 1e-3) -> PeriodicOrbit:
    """Refine a periodic orbit from a guess (x0, T0) by Newton's method [2.20]–[2.22].

    Converges when ‖x − φ_T(x)‖∞ < tol (‖x + φ_{T/2}(x)‖∞ for the half-period condition).
    ``symmetric``: 'auto' uses the half-period condition φ_{T/2}(x) = −x when the flow is odd and
    the guess is roughly symmetric (‖φ_{T0/2}(x0) + x0‖ ≤ sym_guess_tol·‖x0‖), falling back to
    the full condition; True forces it; False never. ``monodromy``: 'auto' | 'analytic' | 'fd'.
    ``reanchor`` moves the guess to the point of largest contact velocity first (away from the
    switching surfaces where the flow map has kinks). A solution whose size is below
    ``equilibrium_tol`` times the guess's is an equilibrium (a trivial fixed point of φ_T), not an
    orbit, and so is one without a Floquet multiplier within ``trivial_tol`` of 1 (e.g. a state
    that rests for the whole period): both raise :class:`ShootingError`.
    """
    x0 = np.asarray(x0, dtype=float)
    T0 = float(T0)
    if not (T0 > 0):
        raise ShootingError("period guess must be positive")
    if reanchor:
        try:
            _, _, info = flow(x0, T0, False)
            tr = info.get("trajectory")
            if tr is not None:
                vi = min(int(getattr(flow, "section_index", 1)), x0.size - 1)
                xp = pick_phase_point(tr, 0.0, T0, vi)
                if xp is not None:
                    x0 = xp
        except FlowError:
            pass
    guess_spread = None
    try:
        _, _, ginfo = flow(x0, T0, False)
        gs = _traj_samples(ginfo, T0, x0)
        guess_spread = float(np.max(gs.max(axis=0) - gs.min(axis=0)))
    except FlowError:
        pass
    odd = is_odd_flow(flow)
    tries: list[bool] = []
    if symmetric is True:
        tries = [True]
    elif symmetric is False or not odd:
        tries = [False]
    else:
        try:
            zh, _, _ = flow(x0, T0 / 2, False)
            gap = float(np.max(np.abs(zh + x0)))
            tries = [True, False] if gap <= sym_guess_tol * max(1e-12, float(np.max(np.abs(x0)))) else [False]
        except FlowError:
            tries = [False]
    last_err: Exception | None = None
    for half in tries:
        try:
            tau0 = T0 / 2 if half else T0
            x, tau, res, it, Phi, used = _newton_orbit(flow, x0, tau0, half=half, tol=tol,
                                                       max_iter=max_iter, method=monodromy)
            T = 2 * tau if half else tau
            orb = orbit_from_point(flow, x, T, monodromy_method=monodromy, residual=res,
                                   iterations=it, half=half, half_Phi=Phi if half else None,
                                   stable_tol=stable_tol, param=param)
            spread = float(np.max(orb.max_state - orb.min_state))
            if guess_spread and spread < equilibrium_tol * guess_spread:
                raise ShootingError(f"converged onto an equilibrium (orbit size {spread:.2e}, guess"
                                    f" {guess_spread:.2e})", residual=res, iterations=it, x=x, T=T)
            if not (orb.trivial_error < trivial_tol):
                raise ShootingError(
                    f"degenerate solution: no Floquet multiplier near 1 (closest at distance"
                    f" {orb.trivial_error:.2e}); an equilibrium or a rest phase, not a periodic orbit",
                    residual=res, iterations=it, x=x, T=T)
            return orb
        except (ShootingError, FlowError, np.linalg.LinAlgError) as exc:
            last_err = exc
    if isinstance(last_err, ShootingError):
        raise last_err
    raise ShootingError(f"shooting failed: {last_err}")
