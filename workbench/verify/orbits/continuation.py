"""Pseudo-arclength continuation of periodic orbits, bifurcation detection and location,
branch switching, and automatic tuning. SPEC §5, thesis [2.23]–[2.35].

Unknowns y = (x, τ, p): a point on the orbit, the (half-)period and the design parameter. The
branch equations are r(y) = φ_τ(x; p) ∓ x = 0 (minus: full period; plus: the half-period
condition φ_{T/2}(x) = −x of symmetric orbits of odd systems), the phase condition
f(x_k)ᵀ(x − x_k) = 0 anchored at the last accepted point, and for the corrector the arclength
condition t_kᵀ(y − y_pred) = 0 [2.33]. In scaled variables u = y / scale (x by the orbit's size,
τ by the start period, p by the parameter range):

- tangent [2.24]–[2.25]: ∂r/∂x·q_x + ∂r/∂τ·q_τ + ∂r/∂p·q_p = 0, f(x)ᵀq_x = 0, and the
  orientation tᵀt_prev > 0 [2.29], [2.30] (solved as one bordered system, so turning points are
  passed without special care); ∂r/∂p is a forward finite difference;
- predictor u + σ t with σ ∈ [σmin, σmax] [2.26]–[2.28];
- corrector: Newton on the bordered system orthogonal to the tangent [2.33], accepted when the
  residual falls monotonically [2.34] and the contraction ratio γ = ‖Δ₂‖/‖Δ₁‖ of the first two
  corrections is small; the next σ is σ·clip(√(γ_target/γ), ½, 2) [2.35].

Between accepted points the Floquet multipliers, the p-component of the tangent and the event
structure are monitored; each change is located by bisection/secant on the branch to a stated
tolerance in p and classified (fold, period doubling, Neimark–Sacker, symmetry breaking,
discontinuous). At a symmetry-breaking point the continuation switches onto the branch of
asymmetric cycles along the critical eigenvector and adds its mirror image.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from workbench.errors import ContinuationError
from workbench.verify.budget import expired as _budget_expired, used_up as _used_up, used_up_before
from workbench.verify.orbits.bifurcation import BifurcationDiagram, BifurcationPoint, Branch, BranchPoint
from workbench.verify.orbits.shooting import (FlowError, PeriodicOrbit, ShootingError, _time_mean, as_flow,
                                              family_directions, floquet, is_odd_flow, is_stable, monodromy,
                                              point_to_polyline_distance, same_orbit, shoot)

__all__ = ["ContinuationSettings", "ParametricFlow", "continue_orbit", "bifurcation_diagram",
           "TuningResult", "tune", "ContinuationError"]


@dataclass
class ContinuationSettings:
    """Numerical settings; step sizes are in scaled units (x / orbit size, τ / start period,
    p / parameter range), so that 0.02 is a 2 % change."""

    h0: float = 0.02
    h_min: float = 1e-6
    h_max: float = 0.08
    max_steps: int = 400
    tol: float = 1e-8               # ‖r‖∞ of the corrector (state units)
    max_newton: int = 7
    gamma_target: float = 0.15      # [2.35]
    gamma_reject: float = 0.7
    fd_param_rel: float = 1e-7      # ∂r/∂p finite-difference step, relative to the range
    monodromy: str = "auto"         # 'auto' | 'analytic' | 'fd'
    collapse_tol: float = 2e-3      # size (peak-to-peak relative to the start orbit's) = collapsed
    collapse_rel: float = 0.05      # ... or below this and shrinking fast (≤ 0.6× in one step)
    period_max_factor: float = 50.0
    loc_tol: float = 1e-6           # bifurcation location tolerance in p, relative to the range
    detect: bool = True
    locate: bool = True
    switch_branches: bool = True
    max_branches: int = 12
    symmetric: str | bool = "auto"  # half-period formulation for symmetric orbits of odd flows
    reanchor_ratio: float = 0.5     # move the point when |v(x)| < ratio·max|v| on the orbit
    switch_step: float = 0.03       # initial offset along the critical eigenvector (scaled)
    sym_tol: float = 1e-4           # asymmetry (scaled distance of −x to the orbit) below = symmetric
    scale_floor: float = 0.1        # state scale ≥ floor·(largest state amplitude)
    phase: str = "extremum"         # 'extremum' (c·f(x) = 0) | 'orthogonal' (f(x_k)ᵀ(x − x_k) = 0)
    max_direction_s: float | None = None   # wall-clock budget of one direction of one branch

    def to_dict(self) -> dict:
        return asdict(self)


_LOOP_ARRAYS = ("A", "B", "C", "D", "G", "H", "frictions", "compensations")


class ParametricFlow:
    """A family of flows p ↦ Flow. ``factory(p)`` may return a Flow or a ``ClosedLoop`` (then
    wrapped in :class:`~workbench.verify.orbits.shooting.ClosedLoopFlow` with ``flow_kwargs``).

    ``polynomial='auto'``: when the factory returns ClosedLoops and ``set_range`` was called,
    the loop's numeric fields are tested for being polynomials of degree ≤ 4 in p (fitted on
    Chebyshev nodes of the range, accepted only if two further exact evaluations agree to
    ``poly_tol`` relative); the fitted polynomials then replace the factory, which is
    typically far slower than a flow (symbolic substitution). Gains that are polynomial in the
    design parameter (pole placement in r or ω, PD gains, compensation scales) qualify; anything
    else keeps the exact factory. ``polynomial=False`` never does this.
    """

    def __init__(self, factory: Callable[[float], Any], *, flow_kwargs: dict | None = None, cache: int = 8,
                 polynomial: str | bool = "auto", poly_tol: float = 1e-11):
        self.factory = factory
        self.flow_kwargs = dict(flow_kwargs or {})
        self._cache: dict[float, Any] = {}
        self._order: list[float] = []
        self._cap = cache
        self.polynomial = polynomial
        self.poly_tol = poly_tol
        self._poly: dict | None = None
        self._poly_tried = False
        self.poly_info: dict = {}
        self._range: tuple[float, float] | None = None

    def set_range(self, lo: float, hi: float) -> None:
        if self._range is None or (lo, hi) != self._range:
            self._range = (float(lo), float(hi))
            self._poly, self._poly_tried = None, False

    def _try_polynomial(self, base) -> None:
        self._poly_tried = True
        if self.polynomial is False or self._range is None:
            return
        if not all(hasattr(base, a) for a in ("A", "b", "c", "friction")):
            return
        import dataclasses as _dc

        if not _dc.is_dataclass(base):
            return
        lo, hi = self._range
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) if hi > lo else 1.0
        fields = [f for f in _LOOP_ARRAYS if getattr(base, f, None) is not None] + ["comp_scale"]

        def arrays(loop):
            return [np.asarray(getattr(loop, f), dtype=float) for f in fields]

        cache: dict[float, list] = {}

        def exact(p):
            if p not in cache:
                cache[p] = arrays(self.factory(p))
            return cache[p]
        for deg in range(0, 5):
            nodes = mid + half * np.cos(np.pi * (np.arange(deg + 1) + 0.5) / (deg + 1))
            vals = [exact(float(q)) for q in nodes]
            V = np.vander((nodes - mid) / half, deg + 1)
            coefs = []
            for k in range(len(fields)):
                Y = np.stack([v[k].ravel() for v in vals])
                coefs.append(np.linalg.solve(V, Y))
            ok = True
            for q in (lo + 0.3183 * (hi - lo), lo + 0.8761 * (hi - lo)):
                ex = exact(float(q))
                vq = np.vander(np.array([(q - mid) / half]), deg + 1)
                for k in range(len(fields)):
                    approx = (vq @ coefs[k]).ravel()
                    ref = ex[k].ravel()
                    if np.max(np.abs(approx - ref), initial=0.0) > self.poly_tol * max(1.0, np.max(np.abs(ref), initial=0.0)):
                        ok = False
                        break
                if not ok:
                    break
            if ok:
                self._poly = {"fields": fields, "coefs": coefs, "deg": deg, "mid": mid, "half": half,
                              "shapes": [exact(float(nodes[0]))[k].shape for k in range(len(fields))],
                              "base": base}
                self.poly_info = {"degree": deg, "verified_at": 2, "tolerance": self.poly_tol,
                                  "range": [lo, hi]}
                return
        self.poly_info = {"degree": None, "note": "loop not polynomial in p (degree ≤ 4): exact factory"}

    def _poly_loop(self, p: float):
        import dataclasses as _dc

        P = self._poly
        vq = np.vander(np.array([(p - P["mid"]) / P["half"]]), P["deg"] + 1)
        kw = {}
        for f, c, shp in zip(P["fields"], P["coefs"], P["shapes"]):
            v = (vq @ c).reshape(shp)
            kw[f] = float(v) if f == "comp_scale" else v
        return _dc.replace(P["base"], **kw)

    def loop(self, p: float):
        """The object the factory returns at p (or its verified polynomial interpolant)."""
        if self._poly is not None:
            return self._poly_loop(float(p))
        obj = self.factory(float(p))
        if not self._poly_tried and self.polynomial in ("auto", True):
            self._try_polynomial(obj)
        return obj

    def __call__(self, p: float):
        p = float(p)
        if p in self._cache:
            return self._cache[p]
        fl = as_flow(self.loop(p), **self.flow_kwargs)
        self._cache[p] = fl
        self._order.append(p)
        if len(self._order) > self._cap:
            old = self._order.pop(0)
            self._cache.pop(old, None)
        return fl

    @classmethod
    def from_functions(cls, flow_fn: Callable, vector_field: Callable, n: int, *, odd: bool = False,
                       section_index: int = 1) -> "ParametricFlow":
        """From ``flow_fn(z0, T, p, sensitivity) -> (zT, Phi|None, info)`` and
        ``vector_field(z, p)``."""
        from workbench.verify.orbits.shooting import CallableFlow

        def factory(p):
            return CallableFlow(lambda z, T, s: flow_fn(z, T, p, s), lambda z: vector_field(z, p), n,
                                odd=odd, section_index=section_index)
        return cls(factory)


def _as_family(family) -> ParametricFlow:
    return family if isinstance(family, ParametricFlow) else ParametricFlow(family)


# --------------------------------------------------------------------------------------------
# The branch problem
# --------------------------------------------------------------------------------------------

@dataclass
class _Eval:
    y: np.ndarray
    r: np.ndarray
    Jx: np.ndarray
    JT: np.ndarray
    Jp: np.ndarray
    zT: np.ndarray
    fx: np.ndarray
    info: dict


class _Problem:
    def __init__(self, family: ParametricFlow, n: int, half: bool, settings: ContinuationSettings,
                 scale: np.ndarray, p_range: tuple[float, float]):
        self.family = family
        self.n = n
        self.half = half
        self.sgn = 1.0 if half else -1.0
        self.s = settings
        self.scale = scale.astype(float)   # (n + 2,)
        self.p_range = p_range
        self.width = float(p_range[1] - p_range[0])
        self.n_flows = 0
        self.ref_scale = self.scale[:n].copy()   # fixed: sizes are compared in these units
        # a family of cycles (shooting.family_directions): its directions (n×k, unscaled) and k
        self.fam_dirs: np.ndarray | None = None
        self.fam_k = 0

    def set_family(self, directions: np.ndarray | None) -> None:
        """The branch continues one member of a family of cycles with these directions (n×k), or
        an isolated orbit (None)."""
        D = None if directions is None else np.asarray(directions, dtype=float).reshape(self.n, -1)
        self.fam_dirs = D if D is not None and D.shape[1] else None
        self.fam_k = 0 if self.fam_dirs is None else int(self.fam_dirs.shape[1])

    def family_rows(self) -> np.ndarray:
        """k×(n+2) rows, in scaled variables, that pick one member of a family of cycles: no
        motion along the family's directions.  The full-period equations of a family member are
        singular along them (Φ_T·d = d, the family's multipliers 1); these rows make the corrector
        and the tangent regular.  None needed in the half-period form, where the symmetric
        member is isolated (Φ_{T/2}·d = d, so φ_{T/2}(x) + x is regular along d)."""
        n = self.n
        if self.fam_dirs is None or self.half:
            return np.zeros((0, n + 2))
        Q, _ = np.linalg.qr(self.fam_dirs / self.scale[:n, None])
        F = np.zeros((Q.shape[1], n + 2))
        F[:, :n] = Q.T
        return F

    def family_indices(self, w: np.ndarray, ti: int, hw: np.ndarray | None,
                       hti: int | None) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Indices of the family's multipliers: the k closest to 1 besides the trivial one (full
        period) and the k half-period multipliers closest to −1 (a translate of the symmetric
        member maps to its mirror image, −d, in half a period)."""
        k = self.fam_k
        if not k:
            return (), ()
        fam = tuple(sorted(sorted((i for i in range(w.size) if i != ti), key=lambda i: abs(w[i] - 1.0))[:k]))
        hfam: tuple[int, ...] = ()
        if hw is not None:
            hfam = tuple(sorted(sorted((i for i in range(hw.size) if i != hti),
                                       key=lambda i: abs(hw[i] + 1.0))[:k]))
        return fam, hfam

    def rescale(self, max_abs: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Adapt the state scales to the current orbit size (when a scale is off by > 2×);
        returns the tangent expressed in the new scaled variables."""
        n = self.n
        want = np.maximum(max_abs, self.s.scale_floor * max(float(np.max(max_abs)), 1e-300))
        ratio = want / self.scale[:n]
        if np.all((ratio > 0.5) & (ratio < 2.0)):
            return t
        ty = t * self.scale
        self.scale[:n] = want
        tu = ty / self.scale
        return tu / np.linalg.norm(tu)

    # scaled <-> unscaled
    def y_of(self, u):
        return u * self.scale

    def u_of(self, y):
        return y / self.scale

    def evaluate(self, y: np.ndarray, jac: bool = True) -> _Eval:
        n = self.n
        x, tau, p = y[:n], float(y[n]), float(y[n + 1])
        if not (tau > 0):
            raise FlowError("non-positive period")
        fl = self.family(p)
        if jac:
            zT, Phi, info, _ = monodromy(fl, x, tau, method=self.s.monodromy)
        else:
            zT, Phi, info = fl(x, tau, False)
        self.n_flows += 1
        zT = np.asarray(zT, float)
        r = zT + self.sgn * x
        fx = fl.vector_field(x)
        if not jac:
            return _Eval(y.copy(), r, None, None, None, zT, fx, info)
        fz = fl.vector_field(zT)
        dp = self.s.fd_param_rel * max(self.width, 1e-12)
        zp, _, _ = self.family(p + dp)(x, tau, False)
        self.n_flows += 1
        Jp = (np.asarray(zp, float) - zT) / dp
        Jx = np.asarray(Phi, float) + self.sgn * np.eye(n)
        return _Eval(y.copy(), r, Jx, fz, Jp, zT, fx, info)

    # ---- phase condition ----------------------------------------------------------------
    # 'extremum': s(x) = c·f(x) = 0, the point sits at an extremum of the contact velocity
    #   (a Poincaré section v̇ = 0 inside a slip phase, away from the switching surfaces). It
    #   does not drift along the orbit, so the tangent has no arbitrary phase component.
    # 'orthogonal': f(x_k)ᵀ(x − x_k) = 0 anchored at the last accepted point [2.22].
    def _section(self, fl) -> np.ndarray:
        c = getattr(fl, "c", None)
        if c is not None and np.size(c) == self.n:
            return np.asarray(c, dtype=float)
        e = np.zeros(self.n)
        e[min(int(getattr(fl, "section_index", 1)), self.n - 1)] = 1.0
        return e

    def _vf_jac(self, fl, x: np.ndarray) -> np.ndarray:
        jf = getattr(fl, "vf_jacobian", None)
        if callable(jf):
            try:
                return np.asarray(jf(x), dtype=float)
            except Exception:
                pass
        n = self.n
        J = np.empty((n, n))
        sx = self.scale[:n]
        for j in range(n):
            h = 1e-6 * sx[j]
            e = np.zeros(n)
            e[j] = h
            J[:, j] = (fl.vector_field(x + e) - fl.vector_field(x - e)) / (2 * h)
        return J

    def phase(self, y: np.ndarray, anchor_x=None, anchor_f=None) -> tuple[np.ndarray, float]:
        """(row, value) of the phase condition at y; the row is ∂/∂(x, τ, p) (unscaled)."""
        n = self.n
        x = y[:n]
        row = np.zeros(n + 2)
        p = float(y[n + 1])
        if self.s.phase == "extremum":
            fl = self.family(p)
            c = self._section(fl)
            val = float(c @ fl.vector_field(x))
            row[:n] = c @ self._vf_jac(fl, x)
            dp = self.s.fd_param_rel * max(self.width, 1e-12)
            row[n + 1] = (float(c @ self.family(p + dp).vector_field(x)) - val) / dp
            return row, val
        if anchor_f is None:
            fl = self.family(p)
            anchor_x, anchor_f = x, fl.vector_field(x)
        row[:n] = np.asarray(anchor_f, float)
        return row, float(row[:n] @ (x - anchor_x))

    def K(self, ev: _Eval, row: np.ndarray) -> np.ndarray:
        """(n+1)×(n+2) Jacobian in scaled variables: rows r/scale_x and the phase row."""
        n = self.n
        sx = self.scale[:n]
        K = np.zeros((n + 1, n + 2))
        K[:n, :n] = ev.Jx * sx[None, :] / sx[:, None]
        K[:n, n] = ev.JT * self.scale[n] / sx
        K[:n, n + 1] = ev.Jp * self.scale[n + 1] / sx
        fa = row * self.scale
        K[n, :] = fa / (np.linalg.norm(fa) + 1e-300)
        return K

    def phase_scaled(self, row: np.ndarray, value: float) -> float:
        return float(value / (np.linalg.norm(row * self.scale) + 1e-300))

    def tangent(self, ev: _Eval, t_prev: np.ndarray | None, direction: float = 1.0) -> np.ndarray:
        n = self.n
        row, _ = self.phase(ev.y)
        K = np.vstack([self.K(ev, row), self.family_rows()])
        if t_prev is None:
            _, _, Vt = np.linalg.svd(K)
            t = Vt[-1]
            if t[n + 1] * direction < 0 or (abs(t[n + 1]) < 1e-12 and t[n] * direction < 0):
                t = -t
            return t / np.linalg.norm(t)
        A = np.vstack([K, t_prev[None, :]])
        b = np.zeros(A.shape[0])
        b[-1] = 1.0
        try:
            if A.shape[0] != n + 2:
                raise np.linalg.LinAlgError("bordered by the family rows: least squares")
            t = np.linalg.solve(A, b)
        except np.linalg.LinAlgError:
            t = np.linalg.lstsq(A, b, rcond=None)[0]
        t = t / np.linalg.norm(t)
        if t @ t_prev < 0:
            t = -t
        # Orientation [2.29], [2.30]: tᵀt_prev > 0. With the 'orthogonal' phase condition the
        # x-part of the tangent carries a phase component (a multiple of f(x) fixed by the
        # anchor) that changes quickly where f(x) does, so tᵀt_prev can flip on a smooth branch;
        # there the period component, which does not depend on the phase, decides when it is
        # significant. The 'extremum' condition has no such component.
        if self.s.phase != "extremum" and abs(t[n]) > 0.05 and abs(t_prev[n]) > 0.05 \
                and t[n] * t_prev[n] < 0:
            t = -t
        return t

    def correct(self, y_pred: np.ndarray, t: np.ndarray, anchor_x, anchor_f, *,
                fixed_p: float | None = None):
        """Newton on [r; phase; tᵀ(u − u_pred)] (or p = fixed_p). Returns (y, ev, gamma, iters)
        or raises ContinuationError."""
        n = self.n
        sx = self.scale[:n]
        y = y_pred.copy()
        if fixed_p is not None:
            y[n + 1] = fixed_p
        u_pred = self.u_of(y_pred)
        norms: list[float] = []
        res_prev = math.inf
        for it in range(self.s.max_newton + 1):
            try:
                ev = self.evaluate(y)
            except FlowError as exc:
                raise ContinuationError(f"flow failed: {exc}")
            res = float(np.max(np.abs(ev.r)))
            if not np.isfinite(res):
                raise ContinuationError("non-finite residual")
            row, pval = self.phase(y, anchor_x, anchor_f)
            ph = abs(self.phase_scaled(row, pval))
            resG = max(float(np.max(np.abs(ev.r) / sx)), ph)
            if res < self.s.tol and it > 0 and ph < 1e-7:
                gamma = norms[1] / norms[0] if len(norms) >= 2 and norms[0] > 0 else 0.0
                return y, ev, gamma, it
            if it > 0 and resG > res_prev * 1.01 and res > 10 * self.s.tol:
                raise ContinuationError(f"residual not decreasing ({res_prev:.2e} → {resG:.2e})")
            if len(norms) >= 2 and norms[0] > 0 and norms[1] / norms[0] > self.s.gamma_reject:
                raise ContinuationError("slow contraction")
            if it == self.s.max_newton:
                break
            res_prev = resG
            K = self.K(ev, row)
            last = np.zeros(n + 2)
            if fixed_p is None:
                last[:] = t
                g_last = float(t @ (self.u_of(y) - u_pred))
            else:
                last[n + 1] = 1.0
                g_last = (y[n + 1] - fixed_p) / self.scale[n + 1]
            F = self.family_rows()
            A = np.vstack([K, F, last[None, :]])
            G = np.concatenate([ev.r / sx, [self.phase_scaled(row, pval)], F @ (self.u_of(y) - u_pred),
                                [g_last]])
            try:
                if F.shape[0]:
                    # a family member: the rows F make the system overdetermined and consistent
                    # (Gauss–Newton, quadratic like Newton when the family exists)
                    du, _, rank, _ = np.linalg.lstsq(A, -G, rcond=None)
                    if rank < n + 2:
                        raise np.linalg.LinAlgError("rank deficient")
                else:
                    du = np.linalg.solve(A, -G)
            except np.linalg.LinAlgError:
                raise ContinuationError("singular corrector matrix")
            if not np.all(np.isfinite(du)):
                raise ContinuationError("non-finite correction")
            norms.append(float(np.linalg.norm(du)))
            y = self.y_of(self.u_of(y) + du)
            if y[n] <= 0:
                raise ContinuationError("period became non-positive")
        raise ContinuationError(f"no convergence in {self.s.max_newton} iterations")

    # ---- orbit data at a converged point --------------------------------------------------
    def eigen(self, ev: _Eval):
        """Full multipliers (sorted, trivial index) and, in half mode, half-map eigenvalues."""
        n = self.n
        if self.half:
            Phi_tau = ev.Jx - np.eye(n)
            M = -Phi_tau
            hw, hti, hV = floquet(M, ev.fx)
            w, ti, _ = floquet(Phi_tau @ Phi_tau, ev.fx)
            return w, ti, hw, hti, hV
        Phi = ev.Jx + np.eye(n)
        w, ti, V = floquet(Phi, ev.fx)
        return w, ti, None, None, V

    def samples(self, ev: _Eval) -> np.ndarray:
        tr = ev.info.get("trajectory")
        x = ev.y[:self.n]
        if tr is None:
            Z = np.vstack([x, ev.zT])
        else:
            Z = np.vstack([x[None, :], np.asarray(tr.z, float)])
        if self.half:
            Z = np.vstack([Z, -Z])
        return Z

    def point_record(self, ev: _Eval, t: np.ndarray | None) -> tuple[BranchPoint, dict]:
        n = self.n
        y = ev.y
        w, ti, hw, hti, V = self.eigen(ev)
        fam, hfam = self.family_indices(w, ti, hw, hti)
        stable = is_stable(w, (ti, *fam))
        Z = self.samples(ev)
        mx, mn = Z.max(axis=0), Z.min(axis=0)
        max_abs = np.maximum(np.abs(mx), np.abs(mn))
        period = 2 * y[n] if self.half else y[n]
        sticks = int(ev.info.get("stick_phases", 0)) * (2 if self.half else 1)
        counts = dict(ev.info.get("event_counts", {}))
        sig = (sticks,) + tuple(sorted((str(k), int(v) * (2 if self.half else 1)) for k, v in counts.items()))
        if self.half:
            symmetric = True
        else:
            symmetric = self.asymmetry(ev, Z) < self.s.sym_tol
        bp = BranchPoint(param=float(y[n + 1]), period=float(period), point=y[:n].copy(), multipliers=w,
                         stable=stable, max_abs=max_abs, min_state=mn, max_state=mx, stick_phases=sticks,
                         symmetric=symmetric, trivial_error=float(abs(w[ti] - 1.0)),
                         half_multipliers=hw, signature=sig,
                         tangent_param=float(t[n + 1]) if t is not None else float("nan"),
                         family_dimension=len(fam),
                         family_directions=None if not fam else self.fam_dirs)
        aux = {"w": w, "ti": ti, "hw": hw, "hti": hti, "V": V, "Z": Z, "fam": fam, "hfam": hfam}
        return bp, aux

    def asymmetry(self, ev: _Eval, Z: np.ndarray | None = None) -> float:
        if Z is None:
            Z = self.samples(ev)
        sc = np.maximum(np.abs(Z).max(axis=0), 1e-12)
        return point_to_polyline_distance(-ev.y[:self.n], Z, closed=True, scale=sc)

    def spread(self, Z: np.ndarray) -> float:
        return float(np.max((Z.max(axis=0) - Z.min(axis=0)) / self.ref_scale))


# --------------------------------------------------------------------------------------------
# test functions
# --------------------------------------------------------------------------------------------

def _nontrivial(aux: dict, half: bool) -> np.ndarray:
    """The multipliers the test functions watch: all but the trivial one and a family's (full
    period, or half period in the half-period form)."""
    if half:
        return np.delete(aux["hw"], [aux["hti"], *aux.get("hfam", ())])
    return _deciding(aux)


def _deciding(aux: dict) -> np.ndarray:
    """The full-period multipliers that decide stability (shooting.is_stable's non-neutral ones)."""
    return np.delete(aux["w"], [aux["ti"], *aux.get("fam", ())])


def _psi(aux: dict, half: bool) -> dict[str, float]:
    lam = _nontrivial(aux, half)
    out = {"plus": float(np.real(np.prod(lam - 1.0))) if lam.size else 1.0,
           "minus": float(np.real(np.prod(lam + 1.0))) if lam.size else 1.0}
    prod = 1.0 + 0j
    for i in range(lam.size):
        for j in range(i + 1, lam.size):
            prod *= lam[i] * lam[j] - 1.0
    out["ns"] = float(np.real(prod))
    if not half:
        wfull = _deciding(aux)
        out["pd"] = float(np.real(np.prod(wfull + 1.0))) if wfull.size else 1.0
    else:
        # full multipliers μ = λ²: μ = −1 ⇔ λ = ±i
        out["pd"] = float(np.real(np.prod(lam ** 2 + 1.0))) if lam.size else 1.0
    return out


def _sign_changes(a: dict, b: dict) -> list[str]:
    return [k for k in a if np.sign(a[k]) != np.sign(b[k]) and a[k] != 0 and b[k] != 0]


@dataclass
class _Node:
    y: np.ndarray
    ev: _Eval
    t: np.ndarray
    bp: BranchPoint
    aux: dict


# --------------------------------------------------------------------------------------------
# Progress display
# --------------------------------------------------------------------------------------------

class _Progress:
    def __init__(self, quiet: bool, title: str):
        self.p = None
        if not quiet:
            try:
                from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
                self.p = Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                                  transient=True)
                self.p.start()
                self.task = self.p.add_task(title, total=None)
            except Exception:  # pragma: no cover
                self.p = None

    def update(self, text: str):
        if self.p is not None:
            self.p.update(self.task, description=text)

    def close(self):
        if self.p is not None:
            self.p.stop()


# --------------------------------------------------------------------------------------------
# One branch
# --------------------------------------------------------------------------------------------

class _BranchRunner:
    def __init__(self, prob: _Problem, settings: ContinuationSettings, branch_id: int, pname: str,
                 progress: _Progress, stop_fn=None, asym_start: bool = False):
        self.prob = prob
        self.s = settings
        self.id = branch_id
        self.pname = pname
        self.progress = progress
        self.stop_fn = stop_fn
        self.bifs: list[BifurcationPoint] = []
        self.sb_nodes: list[tuple[BifurcationPoint, _Node]] = []
        self.asym_start = asym_start
        self.located: list[_Node] = []
        self.collapse_param = float("nan")
        self.family_changes: list[dict] = []

    @property
    def n(self):
        return self.prob.n

    def node(self, y, ev, t) -> _Node:
        bp, aux = self.prob.point_record(ev, t)
        return _Node(y, ev, t, bp, aux)

    def refamily(self, nd: _Node) -> _Node:
        """Decide again, with the flow (:func:`~workbench.verify.orbits.shooting.family_directions`),
        whether the orbit at nd is a member of a family of cycles, after its event structure
        changed (a contact that stuck all period now slips in it, or the reverse: where a family
        begins or ends), and record nd again with the answer."""
        prob, n = self.prob, self.n
        if prob.half:
            Pt = nd.ev.Jx - np.eye(n)          # Jx = Φ_{T/2} + I
            Phi = Pt @ Pt
        else:
            Phi = nd.ev.Jx + np.eye(n)
        w, ti, V = floquet(Phi, nd.ev.fx)
        _, D = family_directions(prob.family(nd.bp.param), nd.y[:n], nd.bp.period, w, V, ti,
                                 nd.bp.min_state, nd.bp.max_state,
                                 residual=float(np.max(np.abs(nd.ev.r))))
        before = prob.fam_k
        prob.set_family(D)
        if prob.fam_k == before:
            return nd
        self.family_changes.append({"param": float(nd.bp.param), "family_dimension": prob.fam_k,
                                    "before": before})
        return self.node(nd.y, nd.ev, prob.tangent(nd.ev, nd.t))

    # ---- re-anchoring: keep the point away from the switching surfaces ---------------------
    def maybe_reanchor(self, nd: _Node) -> _Node:
        prob = self.prob
        if self.s.phase == "extremum":
            return nd
        fl = prob.family(float(nd.y[self.n + 1]))
        vi = min(int(getattr(fl, "section_index", 1)), self.n - 1)
        Z = nd.aux["Z"]
        vmax = float(np.max(np.abs(Z[:, vi])))
        if vmax <= 0 or abs(nd.y[vi]) >= self.s.reanchor_ratio * vmax:
            return nd
        tr = nd.ev.info.get("trajectory")
        if tr is None:
            return nd
        z = np.asarray(tr.z, float)
        k = int(np.argmax(np.abs(z[:, vi])))
        y2 = nd.y.copy()
        y2[:self.n] = z[k]
        try:
            f2 = fl.vector_field(z[k])
            y3, ev3, _, _ = prob.correct(y2, nd.t, z[k], f2, fixed_p=float(nd.y[self.n + 1]))
        except ContinuationError:
            return nd
        t3 = prob.tangent(ev3, None)
        # (τ, p) components do not depend on the phase of the point: orient by them
        if t3[self.n:] @ nd.t[self.n:] < 0:
            t3 = -t3
        return self.node(y3, ev3, t3)

    # ---- bifurcation location ----------------------------------------------------------
    def _point_at(self, a: _Node, s: float) -> _Node:
        prob = self.prob
        y_pred = prob.y_of(prob.u_of(a.y) + s * a.t)
        y, ev, _, _ = prob.correct(y_pred, a.t, a.y[:self.n], a.ev.fx)
        t = prob.tangent(ev, a.t)
        return self.node(y, ev, t)

    def _bisect(self, a: _Node, b: _Node, h: float, g: Callable[[_Node], float]) -> tuple[_Node, _Node, float]:
        """Locate a sign change of g between a (s=0) and b (s=h): Illinois regula falsi with a
        bisection safeguard, until the p-bracket < loc_tol·range. Returns (left, right, tol)."""
        tol_p = self.s.loc_tol * max(self.prob.width, 1e-300)
        lo, hi = 0.0, h
        glo, ghi = g(a), g(b)
        nlo, nhi = a, b
        side = 0
        for it in range(60):
            dp = abs(nhi.bp.param - nlo.bp.param)
            if dp < tol_p and it > 0:
                break
            if hi - lo < 1e-12 * max(h, 1e-300):
                break
            if it % 3 == 2 or not (np.isfinite(glo) and np.isfinite(ghi)) or glo == ghi:
                s = 0.5 * (lo + hi)
            else:
                s = hi - ghi * (hi - lo) / (ghi - glo)
                if not (lo < s < hi):
                    s = 0.5 * (lo + hi)
                # keep away from the ends
                s = min(max(s, lo + 0.02 * (hi - lo)), hi - 0.02 * (hi - lo))
            try:
                nm = self._point_at(a, s)
            except ContinuationError:
                s = 0.5 * (lo + hi)
                try:
                    nm = self._point_at(a, s)
                except ContinuationError:
                    break
            gm = g(nm)
            if np.sign(gm) == np.sign(glo):
                lo, glo, nlo = s, gm, nm
                if side == -1:
                    ghi *= 0.5
                side = -1
            else:
                hi, ghi, nhi = s, gm, nm
                if side == 1:
                    glo *= 0.5
                side = 1
        return nlo, nhi, abs(nhi.bp.param - nlo.bp.param)

    def _bisect_discrete(self, a: _Node, b: _Node, h: float) -> tuple[_Node, _Node, float]:
        tol_p = self.s.loc_tol * max(self.prob.width, 1e-300)
        lo, hi = 0.0, h
        nlo, nhi = a, b
        for _ in range(60):
            if abs(nhi.bp.param - nlo.bp.param) < tol_p or hi - lo < 1e-12 * h:
                break
            s = 0.5 * (lo + hi)
            try:
                nm = self._point_at(a, s)
            except ContinuationError:
                break
            if nm.bp.signature == a.bp.signature:
                lo, nlo = s, nm
            else:
                hi, nhi = s, nm
        return nlo, nhi, abs(nhi.bp.param - nlo.bp.param)

    def _record(self, kind: str, nd: _Node, tol: float, details: dict | None = None) -> BifurcationPoint:
        bp = BifurcationPoint(type=kind, param=nd.bp.param, branch=self.id, period=nd.bp.period,
                              amplitude=nd.bp.amplitude, point=nd.y[:self.n].copy(),
                              multipliers=nd.bp.multipliers, tolerance=tol,
                              details=dict(details or {}))
        bp.details.setdefault("max_x1", float(nd.bp.max_state[0]))
        bp.details.setdefault("stable_before_after", None)
        self.bifs.append(bp)
        self.located.append(nd)
        return bp

    def _smooth_detect(self, a: _Node, b: _Node, h: float, *, skip_plus: bool = False,
                       skip_fold: bool = False):
        half = self.prob.half
        pa, pb = _psi(a.aux, half), _psi(b.aux, half)
        changes = _sign_changes(pa, pb)
        fold = np.sign(a.t[self.n + 1]) != np.sign(b.t[self.n + 1]) and not skip_fold
        if fold:
            nlo, nhi, tol = self._bisect(a, b, h, lambda nd: float(nd.t[self.n + 1]))
            nd = nlo if abs(nlo.t[self.n + 1]) < abs(nhi.t[self.n + 1]) else nhi
            self._record("fold", nd, tol, {"stable_before_after": [a.bp.stable, b.bp.stable],
                                           "tangent_param": float(nd.t[self.n + 1])})
            changes = [c for c in changes if c != "plus"]
        if skip_plus:
            changes = [c for c in changes if c != "plus"]
        for c in changes:
            def g(nd, c=c):
                return _psi(nd.aux, half)[c]
            nlo, nhi, tol = self._bisect(a, b, h, g)
            nd = nlo if abs(g(nlo)) < abs(g(nhi)) else nhi
            det = {"stable_before_after": [a.bp.stable, b.bp.stable], "test_function": c}
            if c == "plus":
                kind = "branch_point"
            elif c == "minus":
                kind = "symmetry_breaking" if half else "period_doubling"
            elif c == "pd":
                if half:
                    kind = "period_doubling"
                else:
                    continue  # same as 'minus' in full mode
            else:  # 'ns'
                lam = _nontrivial(nd.aux, half)
                cpx = lam[np.abs(np.imag(lam)) > 1e-6 * np.maximum(1, np.abs(lam))]
                if cpx.size == 0 or np.min(np.abs(np.abs(cpx) - 1.0)) > 0.05:
                    continue  # neutral saddle, not a bifurcation
                wfull = _deciding(nd.aux)
                near = wfull[np.argmin(np.abs(np.abs(wfull) - 1.0))]
                if half and abs(near + 1.0) < 0.05:
                    kind = "period_doubling"
                else:
                    kind = "neimark_sacker"
                    det["angle"] = float(np.angle(near))
            rec = self._record(kind, nd, tol, det)
            if kind == "symmetry_breaking":
                self.sb_nodes.append((rec, nd))

    def detect(self, a: _Node, b: _Node, h: float, skip_plus: bool = False, skip_fold: bool = False):
        if not self.s.detect:
            return
        if a.bp.signature != b.bp.signature:
            if self.s.locate:
                nlo, nhi, tol = self._bisect_discrete(a, b, h)
            else:
                nlo, nhi, tol = a, b, abs(b.bp.param - a.bp.param)
            det = {"before": list(nlo.bp.signature), "after": list(nhi.bp.signature),
                   "stick_phases_before_after": [nlo.bp.stick_phases, nhi.bp.stick_phases],
                   "stable_before_after": [nlo.bp.stable, nhi.bp.stable],
                   "spectral_radius_before_after": [
                       float(np.max(np.abs(_deciding(nlo.aux)), initial=0)),
                       float(np.max(np.abs(_deciding(nhi.aux)), initial=0))],
                   "multiplier_jump": bool(nlo.bp.stable != nhi.bp.stable)}
            nd = nhi
            self._record("discontinuous", nd, tol, det)
            # smooth events on either side of the discontinuity
            if self.s.locate and nlo is not a:
                self._smooth_detect(a, nlo, self._s_of(a, nlo), skip_plus=skip_plus, skip_fold=skip_fold)
            if self.s.locate and nhi is not b:
                self._smooth_detect(nhi, b, self._s_of(nhi, b), skip_plus=skip_plus, skip_fold=skip_fold)
            return
        if self.s.locate:
            self._smooth_detect(a, b, h, skip_plus=skip_plus, skip_fold=skip_fold)
        else:
            pa, pb = _psi(a.aux, self.prob.half), _psi(b.aux, self.prob.half)
            for c in _sign_changes(pa, pb):
                self._record({"plus": "branch_point", "minus": "symmetry_breaking" if self.prob.half
                              else "period_doubling", "ns": "neimark_sacker", "pd": "period_doubling"}[c],
                             b, abs(b.bp.param - a.bp.param))

    def _collapse_reason(self, nodes: list[_Node], spreads: list[float], rel: float) -> str:
        """The orbit shrinks onto an equilibrium (set): extrapolate the parameter where the
        peak-to-peak size vanishes (quadratic fit of p against the size, as at a Hopf point)."""
        ps = np.array([nd.bp.param for nd in nodes[-3:]])
        sp = np.array(spreads[-3:])
        p_est = float("nan")
        if ps.size == 3 and np.ptp(sp) > 0:
            try:
                c = np.polyfit(sp, ps, 2)
                p_est = float(c[-1])
            except Exception:  # pragma: no cover
                pass
        self.collapse_param = p_est
        last = nodes[-1].bp.param
        est = f"; extrapolated collapse at {self.pname} ≈ {p_est:.6g}" if np.isfinite(p_est) else ""
        return (f"orbit shrinks onto an equilibrium (set): size {rel:.2e} of the initial one at"
                f" {self.pname} = {last:.6g}{est}")

    def _s_of(self, a: _Node, b: _Node) -> float:
        return float(a.t @ (self.prob.u_of(b.y) - self.prob.u_of(a.y)))

    # ---- the stepping loop ---------------------------------------------------------------
    def run_direction(self, start: _Node, p_range, *, max_steps: int, first_skip: bool = False,
                      label: str = "") -> tuple[list[_Node], str]:
        prob, s, n = self.prob, self.s, self.n
        nodes = [start]
        a = start
        h = s.h0
        lo, hi = p_range
        T0 = start.bp.period
        spread0 = prob.spread(start.aux["Z"])
        asym_seen = False
        u_start = prob.u_of(start.y)
        spreads = [spread0]
        check_asym = (not prob.half) and is_odd_flow(prob.family(start.bp.param))
        asym_hist = [prob.asymmetry(start.ev, start.aux["Z"])] if check_asym else []
        asym_max = asym_hist[0] if check_asym else 0.0
        self.end_symmetric = None
        periods: list[float] = []
        params: list[float] = []
        t_start = time.perf_counter()
        for step in range(max_steps):
            if s.max_direction_s is not None and time.perf_counter() - t_start > s.max_direction_s:
                return nodes, (f"time budget ({s.max_direction_s:g} s) used up at {self.pname} ="
                               f" {a.bp.param:.6g}")
            if _budget_expired():   # the run's one wall-time budget (workbench.verify.budget)
                return nodes, (_used_up() + f"at {self.pname} ="
                               f" {a.bp.param:.6g}")
            self.progress.update(f"branch {self.id}{label}: {self.pname} = {a.bp.param:.6g}, "
                                 f"T = {a.bp.period:.4g}, step {step}, σ = {h:.2e}")
            u_pred = prob.u_of(a.y) + h * a.t
            try:
                y, ev, gamma, iters = prob.correct(prob.y_of(u_pred), a.t, a.y[:n], a.ev.fx)
                t = prob.tangent(ev, a.t)
                b = self.node(y, ev, t)
            except ContinuationError as exc:
                h *= 0.5
                if h < s.h_min:
                    why = (f"step size below minimum (corrector failed: {exc}) at {self.pname} ="
                           f" {a.bp.param:.6g}")
                    if prob.fam_k and not prob.half:
                        why += (f"; the member of the family of cycles continued (fixed along its"
                                f" {prob.fam_k} direction(s)) may end there")
                    return nodes, why
                continue
            # leaving the parameter range: end exactly on the bound
            p_new = b.bp.param
            if p_new < lo or p_new > hi:
                pb = lo if p_new < lo else hi
                frac = (pb - a.bp.param) / (p_new - a.bp.param) if p_new != a.bp.param else 1.0
                yg = a.y + frac * (b.y - a.y)
                try:
                    fl = prob.family(pb)
                    yb, evb, _, _ = prob.correct(yg, a.t, a.y[:n], a.ev.fx, fixed_p=pb)
                    tb = prob.tangent(evb, a.t)
                    nb = self.node(yb, evb, tb)
                    nb_before = len(self.located)
                    self.detect(a, nb, self._s_of(a, nb), skip_plus=first_skip and len(nodes) == 1)
                    extra = [nd for nd in self.located[nb_before:] if nd is not a and nd is not nb]
                    extra.sort(key=lambda nd: self._s_of(a, nd))
                    nodes.extend(extra)
                    nodes.append(nb)
                except ContinuationError:
                    pass
                return nodes, f"parameter bound {self.pname} = {pb:.6g}"
            # passing through an equilibrium (the family shrinks to a point and re-emerges as its
            # own phase-shifted copy, e.g. at a Hopf point): stop there, do not call it a fold
            spread_b = prob.spread(b.aux["Z"])
            if (np.sign(a.t[n + 1]) != np.sign(b.t[n + 1])
                    and min(spread_b, spreads[-1]) < s.collapse_rel * max(spread0, 1e-300)):
                return nodes, self._collapse_reason(nodes, spreads, spreads[-1] / max(spread0, 1e-300))
            nb_before = len(self.located)
            self.detect(a, b, h, skip_plus=first_skip and len(nodes) == 1,
                        skip_fold=first_skip and len(nodes) == 1)
            if a.bp.signature != b.bp.signature:
                b = self.refamily(b)
            # an asymmetric branch that comes back to the symmetric cycles (the other end of a
            # pitchfork of cycles): p turns there and the continuation would go on along the
            # mirror image. Stop at the located turning point, or at the minimum of asymmetry.
            if check_asym:
                asym_b = prob.asymmetry(b.ev, b.aux["Z"])
                grown = asym_max > 3 * asym_hist[0] + 10 * s.sym_tol
                new = list(zip(self.bifs[nb_before:], self.located[nb_before:]))
                hit = None
                if grown:
                    for rec, nd in new:
                        if rec.type == "fold" and prob.asymmetry(nd.ev, nd.aux["Z"]) < 0.3 * asym_max:
                            hit = (rec, nd)
                            break
                if hit is not None:
                    s_hit = self._s_of(a, hit[1])
                    keep = [(r, nd) for r, nd in new if self._s_of(a, nd) < s_hit and r is not hit[0]]
                    del self.bifs[nb_before:]
                    del self.located[nb_before:]
                    for r, nd in keep:
                        self.bifs.append(r)
                        self.located.append(nd)
                    nodes.extend(sorted((nd for _, nd in keep), key=lambda nd: self._s_of(a, nd)))
                    nodes.append(hit[1])
                    self.end_symmetric = hit[1].bp
                    return nodes, (f"reached the symmetric cycles (pitchfork) at {self.pname} ="
                                   f" {hit[1].bp.param:.8g}")
                if (grown and asym_b > asym_hist[-1] and asym_hist[-1] < 0.3 * asym_max
                        and len(asym_hist) >= 2 and asym_hist[-1] < asym_hist[-2]):
                    del self.bifs[nb_before:]
                    del self.located[nb_before:]
                    self.end_symmetric = a.bp
                    return nodes, (f"passed through the symmetric cycles near {self.pname} ="
                                   f" {a.bp.param:.6g} (not located)")
                asym_hist.append(asym_b)
                asym_max = max(asym_max, asym_b)
            # the located bifurcation points become branch points too (in arclength order)
            extra = [nd for nd in self.located[nb_before:] if nd is not a and nd is not b]
            extra.sort(key=lambda nd: self._s_of(a, nd))
            nodes.extend(extra)
            b = self.maybe_reanchor(b)
            nodes.append(b)
            # stop conditions
            spread = prob.spread(b.aux["Z"])
            spreads.append(spread)
            rel = spread / max(spread0, 1e-300)
            shrinking = len(spreads) >= 2 and spread <= 0.6 * spreads[-2]
            if rel < s.collapse_tol or (rel < s.collapse_rel and shrinking):
                return nodes, self._collapse_reason(nodes, spreads, rel)
            # the period grows while p stagnates: approach to a homoclinic/heteroclinic orbit
            # (e.g. through the ends of an equilibrium set), where the cycle ceases to exist
            periods.append(b.bp.period)
            params.append(b.bp.param)
            if len(periods) > 25:
                dp_recent = max(params[-25:]) - min(params[-25:])
                if dp_recent < 1e-4 * prob.width and all(np.diff(periods[-25:]) > 0) or \
                        dp_recent < 1e-4 * prob.width and all(np.diff(periods[-25:]) < 0):
                    return nodes, (f"period grows without bound (T = {b.bp.period:.4g}) while {self.pname}"
                                   f" → {b.bp.param:.6g}: approach to a homoclinic/heteroclinic orbit"
                                   f" (e.g. through the ends of an equilibrium set)")
            if b.bp.period > s.period_max_factor * T0:
                return nodes, f"period diverges (T = {b.bp.period:.4g}) at {self.pname} = {b.bp.param:.6g}"
            if b.bp.period < T0 / s.period_max_factor:
                return nodes, f"period collapses (T = {b.bp.period:.4g}) at {self.pname} = {b.bp.param:.6g}"
            if not prob.half and is_odd_flow(prob.family(b.bp.param)):
                asym = prob.asymmetry(b.ev, b.aux["Z"])
                if asym > 10 * s.sym_tol:
                    asym_seen = True
                elif asym_seen and asym < s.sym_tol * 3:
                    return nodes, f"rejoined the symmetric branch at {self.pname} = {b.bp.param:.6g}"
            if self.stop_fn is not None:
                why = self.stop_fn(b.bp)
                if why:
                    return nodes, str(why)
            if step > 4 and np.linalg.norm(prob.u_of(b.y) - u_start) < 0.5 * h:
                return nodes, "closed branch (returned to its first point)"
            # adapt [2.35]
            if iters <= 1 or gamma <= 1e-12:
                fac = 2.0
            else:
                fac = min(2.0, max(0.5, math.sqrt(s.gamma_target / gamma)))
            h = min(s.h_max, max(s.h_min, h * fac))
            b.t = prob.rescale(b.bp.max_abs, b.t)
            a = b
        return nodes, f"maximum number of steps ({max_steps})"


# --------------------------------------------------------------------------------------------
# Public drivers
# --------------------------------------------------------------------------------------------

def _scales(orbit: PeriodicOrbit, half: bool, p_range, floor: float = 0.1) -> np.ndarray:
    sx = np.maximum(orbit.max_abs, floor * max(float(np.max(orbit.max_abs)), 1e-12))
    tau = orbit.period / 2 if half else orbit.period
    return np.concatenate([sx, [tau, max(abs(p_range[1] - p_range[0]), 1e-12)]])


def _start_node(runner: _BranchRunner, orbit: PeriodicOrbit, p0: float, direction: float) -> _Node:
    prob = runner.prob
    n = prob.n
    tau = orbit.period / 2 if prob.half else orbit.period
    y0 = np.concatenate([orbit.point, [tau, p0]])
    fl = prob.family(p0)
    y, ev, _, _ = prob.correct(y0, np.zeros(n + 2), orbit.point, fl.vector_field(orbit.point), fixed_p=p0)
    t = prob.tangent(ev, None, direction)
    return runner.node(y, ev, t)


def _symmetric_member(flow, orbit: PeriodicOrbit) -> PeriodicOrbit | None:
    """The symmetric member of the family of cycles ``orbit`` belongs to, for an odd flow, or
    None.  The mirror image −O of a member O is a member too; when the family is its own mirror
    image, its centre is symmetric.  For a family of translates O + c·d the time average of
    O + c·d is m + c·d with m = 0 at the symmetric member, so the member is found by moving
    the point by −c·d with c from the average's components along the family directions; it is
    accepted when the rest of the average is 0 and half a period maps the moved point to
    about its negative, φ_{T/2}(x) ≈ −x (then the half-period form corrects it)."""
    if orbit.family_directions is None:
        return None
    try:
        _, _, info = flow(orbit.point, orbit.period, False)
    except FlowError:
        return None
    m = _time_mean(info, orbit.period)
    if m is None:
        return None
    size = np.maximum(orbit.max_abs, 1e-6 * max(float(np.max(orbit.max_abs)), 1e-300))
    D = np.asarray(orbit.family_directions, dtype=float).reshape(orbit.n, -1)
    c, *_ = np.linalg.lstsq(D / size[:, None], m / size, rcond=None)
    shift = D @ c
    if float(np.max(np.abs((m - shift) / size))) > 1e-2:
        return None                       # the family is not its own mirror image
    x = orbit.point - shift
    try:
        zh, _, _ = flow(x, orbit.period / 2, False)
    except FlowError:
        return None
    if float(np.max(np.abs((np.asarray(zh, float) + x) / size))) > 5e-2:
        return None
    return dataclasses.replace(orbit, point=x, symmetric=True, min_state=orbit.min_state - shift,
                               max_state=orbit.max_state - shift, samples=None if orbit.samples is None
                               else orbit.samples - shift)


def _merge(back: list[_Node], fwd: list[_Node]) -> list[_Node]:
    return list(reversed(back[1:])) + fwd


def continue_orbit(family, orbit: PeriodicOrbit, p0: float, p_range: tuple[float, float], *,
                   param_name: str = "p", settings: ContinuationSettings | None = None,
                   directions: Sequence[int] = (1, -1), branch_id: int = 0, quiet: bool = True,
                   stop_fn: Callable[[BranchPoint], str | None] | None = None,
                   _progress: _Progress | None = None, _scale: np.ndarray | None = None,
                   _as_found: bool = False):
    """Continue one periodic orbit in p over p_range, in both directions.

    ``family``: p ↦ Flow or ClosedLoop (a :class:`ParametricFlow` or a plain callable).
    Returns ``(Branch, [BifurcationPoint], runner)``; the runner keeps the symmetry-breaking
    nodes for branch switching.
    """
    s = settings or ContinuationSettings()
    fam = _as_family(family)
    fam.set_range(min(p_range), max(p_range))
    fl0 = fam(p0)
    given = orbit
    member = "isolated"
    if not orbit.isolated:
        member = "fixed along the family's directions"
        if not (_as_found or orbit.symmetric) and is_odd_flow(fl0) and s.symmetric in ("auto", True):
            sym = _symmetric_member(fl0, orbit)
            if sym is not None:
                orbit, member = sym, "the symmetric member (the family's centre)"
    half = bool(orbit.symmetric and is_odd_flow(fl0) and s.symmetric in ("auto", True))
    n = orbit.point.size
    scale = _scales(orbit, half, p_range, s.scale_floor) if _scale is None else _scale
    if _scale is not None and half:
        scale = scale.copy()
    prob = _Problem(fam, n, half, s, scale, tuple(p_range))
    prob.set_family(orbit.family_directions if not orbit.isolated else None)
    progress = _progress or _Progress(quiet, "continuation")
    runner = _BranchRunner(prob, s, branch_id, param_name, progress, stop_fn)
    try:
        start = _start_node(runner, orbit, p0, 1.0)
    except ContinuationError as exc:
        if orbit is not given:
            # the symmetric member did not correct: continue the member found, in full period
            if _progress is None:
                progress.close()
            return continue_orbit(family, given, p0, p_range,
                                  param_name=param_name, settings=s, directions=directions,
                                  branch_id=branch_id, quiet=quiet, stop_fn=stop_fn,
                                  _progress=_progress, _scale=_scale, _as_found=True)
        if s.phase == "extremum":
            # no smooth velocity extremum (e.g. the maximum sits at a compensation switch):
            # fall back to the anchored orthogonal phase condition [2.22]
            from dataclasses import replace as _replace

            if _progress is None:
                progress.close()
            return continue_orbit(family, orbit, p0, p_range, param_name=param_name,
                                  settings=_replace(s, phase="orthogonal"), directions=directions,
                                  branch_id=branch_id, quiet=quiet, stop_fn=stop_fn,
                                  _progress=_progress, _scale=_scale, _as_found=_as_found)
        if _progress is None:
            progress.close()
        raise ContinuationError(f"could not correct the start orbit at {param_name} = {p0}: {exc}")
    reasons: dict[str, str] = {}
    results: dict[int, list[_Node]] = {}
    scale0 = prob.scale.copy()
    dirs0 = prob.fam_dirs
    for d in directions:
        prob.scale[:] = scale0          # the start tangent is expressed in these units
        prob.set_family(dirs0)          # and the start's family
        st = start
        if d < 0:
            st = _Node(start.y, start.ev, -start.t, start.bp, start.aux)
        nodes, why = runner.run_direction(st, p_range, max_steps=s.max_steps,
                                          label=" (+)" if d > 0 else " (−)")
        results[d] = nodes
        reasons["forward" if d > 0 else "backward"] = why
    if _progress is None:
        progress.close()
    if 1 in results and -1 in results:
        nodes = _merge(results[-1], results[1])
    else:
        nodes = results.get(1) or list(reversed(results.get(-1, [start])))
    kind = "symmetric" if half else ("symmetric" if start.bp.symmetric else
                                     ("asymmetric" if is_odd_flow(fl0) else "periodic"))
    br = Branch(branch_id, kind, [nd.bp for nd in nodes], reasons,
                origin=f"start orbit at {param_name} = {p0:.6g} (T = {orbit.period:.6g})")
    if not given.isolated:
        br.meta["family"] = {"dimension": len(given.family_indices), "member": member,
                             "directions": np.asarray(given.family_directions, float).T.tolist(),
                             "changes": list(runner.family_changes),
                             "note": "the family's multipliers 1 are left out of the stability and of the"
                                     " bifurcation test functions"}
    elif runner.family_changes:
        br.meta["family"] = {"dimension": 0, "member": member, "changes": list(runner.family_changes)}
    runner.nodes = nodes
    return br, runner.bifs, runner


def _switch_at_sb(fam: ParametricFlow, rec: BifurcationPoint, nd: _Node, parent_scale: np.ndarray,
                  p_range, s: ContinuationSettings, branch_id: int, pname: str, progress: _Progress,
                  stop_fn=None):
    """Branch switching at a symmetry-breaking point onto the asymmetric cycles."""
    n = nd.y.size - 2
    hw, hti, hV = nd.aux["hw"], nd.aux["hti"], nd.aux["V"]
    lam = np.array(hw)
    cand = [i for i in range(lam.size) if i != hti]
    k = cand[int(np.argmin([abs(lam[i] + 1.0) for i in cand]))]
    v = np.real(hV[:, k])
    fx = nd.ev.fx
    sx = parent_scale[:n]
    tau = float(nd.y[n])
    scale = np.concatenate([sx, [2 * tau, parent_scale[n + 1]]])
    prob = _Problem(fam, n, False, s, scale, tuple(p_range))
    runner = _BranchRunner(prob, s, branch_id, pname, progress, stop_fn, asym_start=True)
    y_sb = np.concatenate([nd.y[:n], [2 * tau, nd.y[n + 1]]])
    # direction: the critical eigenvector, projected along f onto the phase condition's plane
    row, _ = prob.phase(y_sb, nd.y[:n], fx)
    v = v - (row[:n] @ v) / (row[:n] @ fx) * fx
    vu = v / sx
    vu = vu / np.linalg.norm(vu)
    t0 = np.concatenate([vu, [0.0, 0.0]])
    last_exc = None
    for hs in (s.switch_step, s.switch_step / 3, s.switch_step * 3, s.switch_step / 10):
        y_pred = prob.y_of(prob.u_of(y_sb) + hs * t0)
        try:
            y, ev, _, _ = prob.correct(y_pred, t0, nd.y[:n], fx)
        except ContinuationError as exc:
            last_exc = exc
            continue
        b0 = runner.node(y, ev, None)
        if prob.asymmetry(ev, b0.aux["Z"]) < 3 * s.sym_tol:
            last_exc = ContinuationError("corrector fell back onto the symmetric branch")
            continue
        # tangent oriented away from the symmetry-breaking point
        t = prob.tangent(ev, None)
        if t @ (prob.u_of(y) - prob.u_of(y_sb)) < 0:
            t = -t
        b0 = _Node(y, ev, t, runner.node(y, ev, t).bp, b0.aux)
        break
    else:
        raise ContinuationError(f"branch switching failed: {last_exc}")
    nodes, why = runner.run_direction(b0, p_range, max_steps=s.max_steps, first_skip=True,
                                      label=" (asymmetric)")
    sb_point = nd.bp
    br = Branch(branch_id, "asymmetric", [sb_point] + [x.bp for x in nodes], {"forward": why},
                origin=f"switched at symmetry_breaking {pname} = {rec.param:.8g} (branch {rec.branch})")
    br.meta["starts_at_symmetric"] = {"param": float(rec.param), "period": float(rec.period)}
    if runner.end_symmetric is not None:
        br.meta["ends_at_symmetric"] = {"param": float(runner.end_symmetric.param),
                                        "period": float(runner.end_symmetric.period)}
    runner.nodes = nodes
    return br, runner.bifs, runner


def _on_branch(orbit: PeriodicOrbit, p: float, br: Branch, rel: float = 2e-2) -> bool:
    """Is (p, orbit) on branch br? Interpolates period and max/min state between neighbours.
    On a branch of members of a family of cycles (``br.meta['family']``) a translate along the
    family's directions is on the branch: its max and min states differ from the branch's by
    the same vector, which lies in the span of the directions."""
    fam = br.meta.get("family") or {}
    D = np.asarray(fam.get("directions") or [], dtype=float).T
    Q = np.linalg.qr(D)[0] if D.size else None
    pts = br.points
    for a, b in zip(pts[:-1], pts[1:]):
        if min(a.param, b.param) - 1e-12 <= p <= max(a.param, b.param) + 1e-12:
            w = 0.0 if b.param == a.param else (p - a.param) / (b.param - a.param)
            T = a.period + w * (b.period - a.period)
            mx = a.max_state + w * (b.max_state - a.max_state)
            mn = a.min_state + w * (b.min_state - a.min_state)
            sc = np.maximum(np.abs(mx), np.abs(mn)).max() + 1e-12
            dmx, dmn = orbit.max_state - mx, orbit.min_state - mn
            if Q is not None and Q.shape[0] == dmx.size and np.max(np.abs(dmx - dmn)) < rel * sc:
                shift = Q @ (Q.T @ (0.5 * (dmx + dmn)))
                dmx, dmn = dmx - shift, dmn - shift
            if (abs(T - orbit.period) < rel * max(T, orbit.period)
                    and np.max(np.abs(dmx)) < rel * sc and np.max(np.abs(dmn)) < rel * sc):
                return True
    if len(pts) == 1:
        a = pts[0]
        return abs(a.param - p) < 1e-9 and abs(a.period - orbit.period) < rel * a.period
    return False


def _cut_by_budget(reason: Any) -> bool:
    """Whether a branch's stop reason is a wall-time limit (the run's budget or ``max_direction_s``)."""
    text = str(reason)
    return text.startswith("wall_time") or text.startswith("time budget")


def bifurcation_diagram(family, p_range: tuple[float, float], *, param_name: str = "p",
                        starts: Sequence[tuple[float, PeriodicOrbit]] | None = None,
                        seed_params: Sequence[float] | None = None, search_box=None,
                        search_kwargs: dict | None = None,
                        settings: ContinuationSettings | None = None,
                        equilibrium_stability: Callable[[float], Any] | None = None,
                        n_equilibrium: int = 11,
                        stop_fn: Callable[[BranchPoint], str | None] | None = None,
                        quiet: bool = False) -> BifurcationDiagram:
    """The bifurcation diagram of periodic orbits against p ∈ p_range.

    Branches start from ``starts`` (pairs (p, orbit)) and from the cycles found by
    :func:`workbench.verify.orbits.search.search_cycles` at each of ``seed_params`` in ``search_box``
    (``(lo, hi)`` arrays or a callable p ↦ box); orbits already on a computed branch are skipped.
    Each branch is continued both ways; at every symmetry-breaking point the continuation switches
    onto the asymmetric cycles and adds their mirror images. ``equilibrium_stability(p)`` (if
    given) is evaluated on ``n_equilibrium`` parameter values and stored with the diagram.
    """
    t_start = time.perf_counter()
    s = settings or ContinuationSettings()
    fam = _as_family(family)
    lo, hi = float(min(p_range)), float(max(p_range))
    fam.set_range(lo, hi)
    diagram = BifurcationDiagram(param_name, (lo, hi), settings=s.to_dict())
    progress = _Progress(quiet, "bifurcation diagram")
    seeds: list[tuple[float, PeriodicOrbit]] = list(starts or [])
    try:
        if seed_params:
            from workbench.verify.orbits.search import search_cycles

            for k, ps in enumerate(seed_params):
                if _budget_expired():
                    diagram.incomplete_reasons.append(used_up_before("the searches", param_name, seed_params[k:]))
                    break
                box = search_box(ps) if callable(search_box) else search_box
                if box is None:
                    raise ValueError("seed_params needs search_box")
                progress.update(f"searching limit cycles at {param_name} = {ps:.6g}")
                res = search_cycles(fam(ps), box, quiet=True, param=ps, **(search_kwargs or {}))
                diagram.notes.append(f"search at {param_name} = {ps:.6g}: {len(res.cycles)} cycle(s)"
                                     f" from {res.n_initial} initial states")
                seeds.extend((ps, c) for c in res.cycles)
                if res.incomplete:
                    diagram.incomplete_reasons.append(f"search at {param_name} = {ps:.6g}: {res.incomplete_reason}")
        next_id = 0
        queue: list[tuple[BifurcationPoint, _Node, np.ndarray]] = []
        for ps, orb in seeds:
            if any(_on_branch(orb, ps, b) for b in diagram.branches):
                continue
            if len(diagram.branches) >= s.max_branches:
                diagram.notes.append("maximum number of branches reached")
                break
            try:
                br, bifs, runner = continue_orbit(fam, orb, ps, (lo, hi), param_name=param_name, settings=s,
                                                  branch_id=next_id, _progress=progress, stop_fn=stop_fn)
            except ContinuationError as exc:
                diagram.notes.append(f"start orbit at {param_name} = {ps:.6g} not continued: {exc}")
                if _budget_expired():
                    diagram.incomplete_reasons.append(
                        _used_up() + f"before the start orbit at {param_name} = {ps:.6g} was continued")
                continue
            next_id += 1
            diagram.branches.append(br)
            diagram.bifurcations.extend(bifs)
            if br.kind == "asymmetric" and is_odd_flow(fam(ps)) and not (
                    not orb.isolated and same_orbit(orb, orb.mirror())):
                # (a family of cycles that is its own mirror image has no mirror branch)
                m = br.mirrored(next_id)
                next_id += 1
                diagram.branches.append(m)
            queue.extend((rec, nd, runner.prob.scale) for rec, nd in runner.sb_nodes)
            # branch switching (breadth first)
            while queue and s.switch_branches:
                if _budget_expired():
                    diagram.incomplete_reasons.append(
                        _used_up() + f"before switching at "
                        f"{len(queue)} symmetry-breaking point(s)")
                    queue.clear()
                    break
                rec, nd, sc = queue.pop(0)
                if len(diagram.branches) >= s.max_branches:
                    diagram.notes.append("maximum number of branches reached; switching skipped")
                    break
                # skip if an asymmetric branch already ends here
                dup = False
                for b in diagram.branches:
                    if b.kind == "asymmetric" and b.points and b.mirror_of is None:
                        ends = [b.points[0], b.points[-1]]
                        for key in ("starts_at_symmetric", "ends_at_symmetric"):
                            if key in b.meta:
                                ends.append(b.meta[key])
                        for end in ends:
                            ep = end["param"] if isinstance(end, dict) else end.param
                            eT = end["period"] if isinstance(end, dict) else end.period
                            if abs(ep - rec.param) < max(2e-3 * (hi - lo), 50 * rec.tolerance) and \
                                    abs(eT - rec.period) < 1e-2 * rec.period:
                                dup = True
                if dup:
                    rec.details["switching"] = "asymmetric branch already computed (ends here)"
                    continue
                try:
                    br2, bifs2, r2 = _switch_at_sb(fam, rec, nd, sc, (lo, hi), s, next_id, param_name,
                                                   progress, stop_fn)
                except ContinuationError as exc:
                    rec.details["switching"] = f"failed: {exc}"
                    if _budget_expired():
                        diagram.incomplete_reasons.append(
                            _used_up() + f"before the switching at {param_name} = {rec.param:.6g} was done")
                    continue
                rec.switched_to = [next_id, next_id + 1]
                next_id += 1
                diagram.branches.append(br2)
                diagram.bifurcations.extend(bifs2)
                m = br2.mirrored(next_id)
                next_id += 1
                diagram.branches.append(m)
                # bifurcations on the mirror branch: same parameters
                for bb in bifs2:
                    diagram.bifurcations.append(BifurcationPoint(
                        bb.type, bb.param, m.id, bb.period, bb.amplitude,
                        None if bb.point is None else -bb.point, bb.multipliers, bb.tolerance,
                        dict(bb.details, mirror_of_branch=br2.id)))
        if equilibrium_stability is not None:
            for pe in np.linspace(lo, hi, n_equilibrium):
                if _budget_expired():
                    diagram.incomplete_reasons.append(
                        _used_up() + f"before the equilibrium-set "
                        f"stability at {param_name} = {pe:.6g} and beyond")
                    break
                progress.update(f"equilibrium set stability at {param_name} = {pe:.6g}")
                try:
                    res = equilibrium_stability(float(pe))
                except Exception as exc:  # pragma: no cover - user callable
                    res = {"error": str(exc)}
                if isinstance(res, dict):
                    entry = {"param": float(pe), **res}
                elif hasattr(res, "to_dict"):
                    entry = {"param": float(pe), **res.to_dict()}
                else:
                    entry = {"param": float(pe), "stable": bool(res)}
                diagram.equilibrium_stability.append(entry)
    finally:
        progress.close()
    if fam.poly_info:
        diagram.settings["loop_interpolation"] = dict(fam.poly_info)
    # the same point found twice on a branch (e.g. approached from both sides): keep one
    uniq: list[BifurcationPoint] = []
    for b in sorted(diagram.bifurcations, key=lambda b: (b.branch, b.param)):
        if any(u.branch == b.branch and u.type == b.type
               and abs(u.param - b.param) < max(10 * s.loc_tol * (hi - lo), 2 * max(u.tolerance, b.tolerance))
               and abs(u.period - b.period) < 1e-4 * max(u.period, 1e-300) for u in uniq):
            continue
        uniq.append(b)
    diagram.bifurcations = uniq
    for b in diagram.branches:
        if b.mirror_of is None:
            diagram.incomplete_reasons += [f"branch {b.id} {d}: {why}" for d, why in b.stop_reasons.items()
                                           if _cut_by_budget(why)]
    diagram.wall_time_s = time.perf_counter() - t_start
    return diagram


# --------------------------------------------------------------------------------------------
# Automatic tuning
# --------------------------------------------------------------------------------------------

@dataclass
class TuningResult:
    param_name: str
    linear_range: tuple[float, float]
    cycle_intervals: list[tuple[float, float]]
    no_cycle_intervals: list[tuple[float, float]]
    last_fold: float | None
    proposed: float | None
    bound_at_proposed: float | None
    margin: float
    margin_kind: str
    reason: str
    verified: dict | None = None
    diagram: BifurcationDiagram | None = None
    incomplete_reasons: list[str] = field(default_factory=list)

    @property
    def incomplete(self) -> bool:
        """Whether the diagram or the check at the proposal was cut short: then nothing is
        proposed (a range without a branch may hold cycles nobody searched for)."""
        return bool(self.incomplete_reasons)

    @property
    def status(self) -> str:
        """``"incomplete"`` (cut short), ``"proposed"`` or ``"no_proposal"``."""
        return "incomplete" if self.incomplete else ("proposed" if self.proposed is not None else "no_proposal")

    def to_dict(self) -> dict:
        d = {"param_name": self.param_name, "status": self.status,
             "incomplete_reasons": list(self.incomplete_reasons), "linear_range": list(self.linear_range),
             "cycle_intervals": [list(i) for i in self.cycle_intervals],
             "no_cycle_intervals": [list(i) for i in self.no_cycle_intervals],
             "last_fold": self.last_fold, "proposed": self.proposed,
             "bound_at_proposed": self.bound_at_proposed, "margin": self.margin,
             "margin_kind": self.margin_kind, "reason": self.reason, "verified": self.verified}
        if self.diagram is not None:
            d["diagram"] = self.diagram.to_dict()
        return d


def _subtract(iv: tuple[float, float], holes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out = [iv]
    for a, b in holes:
        nxt = []
        for c, d in out:
            if b <= c or a >= d:
                nxt.append((c, d))
                continue
            if a > c:
                nxt.append((c, a))
            if b < d:
                nxt.append((b, d))
        out = nxt
    return [(a, b) for a, b in out if b > a]


def tune(diagram: BifurcationDiagram, *, linear_range: tuple[float, float],
         bound_fn: Callable[[float], float], margin: float = 0.05, margin_kind: str = "relative",
         n_grid: int = 201, verify: Callable[[float], Any] | None = None) -> TuningResult:
    """Propose a parameter value with no limit cycle that minimises ``bound_fn`` (e.g. the
    steady-state error bound of the equilibrium set).

    The cycle-free set is the linear-stability range minus the parameter spans of all branches
    (each branch is connected, so a cycle exists for every p in its span), restricted to the
    computed range. The margin keeps the proposal away from the ends of the chosen interval (the
    last fold / collapse point, and the linear-stability boundary): ``relative`` = fraction of the
    range width, ``absolute`` = parameter units. ``verify(p)`` (e.g. a limit-cycle search) is run
    at the proposal and its ``to_dict()`` stored.
    """
    lin = (float(min(linear_range)), float(max(linear_range)))
    lo, hi = diagram.param_range
    if diagram.incomplete:      # branches may be missing: no range is known to be cycle-free
        cycles = diagram.cycle_param_intervals()
        return TuningResult(diagram.param_name, lin, cycles, [], None, None, None, margin, margin_kind,
                            "incomplete: the bifurcation diagram was cut short (" + "; ".join(diagram.incomplete_reasons)
                            + "); no value is proposed", None, diagram, list(diagram.incomplete_reasons))
    dom = (max(lin[0], lo), min(lin[1], hi))
    cycles = diagram.cycle_param_intervals()
    free = _subtract(dom, cycles) if dom[1] > dom[0] else []
    folds = [b.param for b in diagram.bifurcations if b.type == "fold"]
    ends = [p for iv in cycles for p in iv]
    width = dom[1] - dom[0]
    m_abs = margin * (hi - lo) if margin_kind == "relative" else margin
    last_fold = None
    best = (None, math.inf, None)
    reason = ""
    if not free:
        reason = "limit cycles exist over the whole linear-stability range that was computed"
    for a, b in free:
        # keep the margin from both ends: a fold / end of a branch, the linear-stability
        # boundary, or the end of the computed range (beyond which nothing is known)
        a2, b2 = a + m_abs, b - m_abs
        if b2 <= a2:
            continue
        grid = np.linspace(a2, b2, n_grid)
        vals = np.array([float(bound_fn(float(g))) for g in grid])
        k = int(np.nanargmin(vals))
        pbest, vbest = float(grid[k]), float(vals[k])
        # refine by a bounded scalar minimisation around the grid optimum
        try:
            from scipy.optimize import minimize_scalar

            l2 = grid[max(0, k - 1)]
            r2 = grid[min(n_grid - 1, k + 1)]
            if r2 > l2:
                opt = minimize_scalar(lambda q: float(bound_fn(float(q))), bounds=(l2, r2), method="bounded",
                                      options={"xatol": 1e-9 * max(1.0, abs(pbest))})
                if opt.success and opt.fun < vbest:
                    pbest, vbest = float(opt.x), float(opt.fun)
        except Exception:  # pragma: no cover
            pass
        if vbest < best[1]:
            best = (pbest, vbest, (a, b))
    if best[0] is not None:
        a, b = best[2]
        nearby = [f for f in folds if abs(f - a) < 1e-6 * max(1, abs(a)) * 1e3 or abs(f - b) < 1e-6 * max(1, abs(b)) * 1e3]
        last_fold = nearby[0] if nearby else None
        edge = "fold" if nearby else ("end of a branch" if any(abs(a - e) < 1e-9 or abs(b - e) < 1e-9 for e in ends)
                                      else "range end")
        reason = (f"no limit cycle found for {diagram.param_name} in [{a:.6g}, {b:.6g}] (bounded by a {edge});"
                  f" proposal keeps a margin of {m_abs:.3g} from its ends and minimises the supplied bound")
        if b >= hi - 1e-12 and hi < lin[1]:
            reason += f"; note: diagram computed only up to {hi:.6g}"
        if a <= lo + 1e-12 and lo > lin[0]:
            reason += f"; note: diagram computed only from {lo:.6g}"
    verified = None
    incomplete: list[str] = []
    if best[0] is not None and verify is not None:
        res = verify(best[0])
        verified = res.to_dict() if hasattr(res, "to_dict") else res
        if isinstance(verified, dict) and verified.get("status") == "incomplete":
            incomplete.append(f"check at {diagram.param_name} = {best[0]:.6g}: "
                              f"{verified.get('incomplete_reason') or 'cut short'}")
    if incomplete:
        return TuningResult(diagram.param_name, lin, cycles, free, last_fold, None, None, margin, margin_kind,
                            f"incomplete: {incomplete[0]}; no value is proposed", verified, diagram, incomplete)
    return TuningResult(diagram.param_name, lin, cycles, free, last_fold, best[0],
                        None if best[0] is None else best[1], margin, margin_kind, reason, verified, diagram)
