"""Two-parameter continuation of cycle folds on the hybrid BVP (design charts).

SPEC §5 ("Continuation", "Bifurcations of periodic orbits"). On the hybrid BVP G(X, D(p)) = 0 of
:mod:`workbench.verify.orbits.hybrid_bvp` (X: segment states and durations, D(p): the loop's numbers as a
function of the design parameters p) a fold of the cycle branch is a point where G_X is singular;
the fold-extended system (Govaerts, *Numerical Methods for Bifurcations of Dynamical Equilibria*,
§4; the standard extended system of MATCONT/COCO)

    G(X, D(p)) = 0,     G_X(X, D(p))·w = 0,     w₀ᵀ·w − 1 = 0

in (X, w, p₁, p₂) defines a curve, followed by pseudo-arclength continuation ([2.23]–[2.35]:
tangent from the null space of the Jacobian with an orientation fix, Newton corrector on the
bordered system, step adapted from the corrector's convergence).  With the half-period form of a
symmetric orbit of an odd loop (R = −I) G_X is singular at folds of the symmetric branch only,
not at its symmetry-breaking points (a half-map multiplier −1, orbits.py).  All Jacobians with
respect to X and D are exact (CasADi AD, second derivatives for (G_X w)_X included); ∂D/∂p is a
central difference of the scenario's gain expressions (polynomials in p for the built-in ones).

A change of mode sequence along the curve (a segment's duration reaching 0, a guard crossed
inside a segment: a stick phase appears, a crossing becomes a graze) is detected after every
step; the curve is then *re-segmented* — the orbit is re-shot with the exact simulator at the new
parameters, its new mode sequence gives a new BVP, the fold is re-located at fixed p₂ and the
continuation goes on — or, when that fails, stopped with the reason recorded.

The seed comes from a one-parameter continuation of the BVP in p₁ at fixed p₂ from a cycle found
by shooting (its turning point in p₁ is the fold), so the side on which cycles exist is known:
the side the seed branch came from.

Hand-written here: the small dense pseudo-arclength driver (the systems have 2·m·(n + 1) + 2
unknowns, a few dozen) — :mod:`workbench.verify.orbits.continuation` is written around shooting flows.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from workbench.io import complex_pairs
from workbench.verify.budget import expired as _budget_expired, used_up as _used_up
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.orbits.hybrid_bvp import (HybridBVP, HybridBVPError, LoopStructure, ModeSequence, _rk_steps, loop_data,
                         mode_sequence)

__all__ = ["FoldPoint", "FoldCurve", "ChartSettings", "locate_fold", "seed_fold", "fold_curve"]


@dataclass(frozen=True)
class ChartSettings:
    """Step sizes are in units of the parameter box (0.02 = 2 % of its width)."""

    ds: float = 0.03
    ds_min: float = 1e-4
    ds_max: float = 0.06
    max_steps: int = 200
    newton_tol: float = 1e-10
    newton_iter: int = 8
    fd_rel: float = 1e-6
    err: float = 1e-11          # RK4 end-state error per segment (hybrid_bvp._rk_steps)
    inside_tol: float = 1e-9    # guard crossings below this are round-off

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class FoldPoint:
    params: tuple[float, float]
    period: float
    point: np.ndarray
    multipliers: np.ndarray
    stick_phases: int
    sequence: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"params": [float(v) for v in self.params], "period": float(self.period),
                "point": [float(v) for v in self.point],
                "floquet": complex_pairs(self.multipliers),
                "stick_phases": int(self.stick_phases), "mode_sequence": list(self.sequence)}


@dataclass
class FoldCurve:
    """A traced fold curve: points in order, where cycles exist (``cycle_side``: the unit vector in
    scaled parameter space pointing from the curve into the cycling side at each point), the
    mode-sequence changes met, why each end stopped."""

    param_names: tuple[str, str]
    points: list[FoldPoint] = field(default_factory=list)
    cycle_side: list[tuple[float, float]] = field(default_factory=list)
    mode_changes: list[dict] = field(default_factory=list)
    stop_reasons: list[str] = field(default_factory=list)
    kind: str = "fold"

    def params(self) -> np.ndarray:
        return np.array([p.params for p in self.points], dtype=float).reshape(-1, 2)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "param_names": list(self.param_names),
                "points": [p.to_dict() for p in self.points],
                "cycle_side": [list(map(float, s)) for s in self.cycle_side],
                "mode_changes": self.mode_changes, "stop_reasons": self.stop_reasons}


# --------------------------------------------------------------------------------------------
# the parametrised problem
# --------------------------------------------------------------------------------------------

class _Problem:
    """G(X, D(p)) and the fold-extended system for one BVP; ``loop_of(p)`` builds the loop."""

    def __init__(self, loop_of: Callable[[np.ndarray], ClosedLoop], bvp: HybridBVP,
                 lo: np.ndarray, hi: np.ndarray, settings: ChartSettings):
        self.loop_of = loop_of
        self.bvp = bvp
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.width = self.hi - self.lo
        self.s = settings
        self.N = bvp.N

    def D(self, p: np.ndarray) -> np.ndarray:
        return loop_data(self.loop_of(np.asarray(p, float)))

    def Dp(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, float)
        cols = []
        for j in range(2):
            h = self.s.fd_rel * max(abs(p[j]), self.width[j])
            e = np.zeros(2)
            e[j] = h
            cols.append((self.D(p + e) - self.D(p - e)) / (2 * h))
        return np.column_stack(cols)

    # y = [X, p1, p2] (one-parameter problems fix one of them through an extra row)
    def orbit_system(self, y: np.ndarray, fixed: int):
        N = self.N
        X, p = y[:N], y[N:N + 2]
        G, JX, JD = self.bvp.residual(X, self.D(p))
        Jp = JD @ self.Dp(p)
        J = np.zeros((N + 1, N + 2))
        J[:N, :N] = JX.toarray()
        J[:N, N:] = Jp
        J[N, N + fixed] = 1.0
        return np.concatenate([G, [0.0]]), J

    # z = [X, w, p1, p2]
    def fold_system(self, z: np.ndarray, w0: np.ndarray):
        N = self.N
        X, w, p = z[:N], z[N:2 * N], z[2 * N:2 * N + 2]
        D = self.D(p)
        G, Jw, JX, JwX, JD, JwD = self.bvp.fold_terms(X, w, D)
        Dp = self.Dp(p)
        J = np.zeros((2 * N + 1, 2 * N + 2))
        JXd = JX.toarray()
        J[:N, :N] = JXd
        J[:N, 2 * N:] = JD @ Dp
        J[N:2 * N, :N] = JwX.toarray()
        J[N:2 * N, N:2 * N] = JXd
        J[N:2 * N, 2 * N:] = JwD @ Dp
        J[2 * N, N:2 * N] = w0
        F = np.concatenate([G, Jw, [w0 @ w - 1.0]])
        return F, J

    def valid(self, X: np.ndarray, p: np.ndarray) -> tuple[bool, str]:
        d = self.bvp.durations(X)
        if float(np.max(np.abs(self.bvp.states(X)))) < 1e-9:
            return False, "the orbit collapsed onto the equilibrium at the origin"
        if np.any(d <= 1e-9 * float(np.sum(d))):
            k = int(np.argmin(d))
            return False, f"segment {k} ({self.bvp.seq.names()[k]}) shrank to zero duration"
        mg = self.bvp.inside_margin(X, self.D(p))
        if mg < -self.s.inside_tol:
            return False, f"a switching surface is crossed inside a segment (margin {mg:.2e})"
        return True, ""


def _newton(fun: Callable, y0: np.ndarray, extra: Callable | None, tol: float, max_iter: int):
    """Newton on [fun(y); extra(y)] = 0 (square after the extra rows). Returns (y, ok, its, ratios).
    Under a wall-time budget that is used up it stops before the next evaluation, not converged
    (the caller's own budget check names the cut)."""
    y = y0.copy()
    norms = []
    for it in range(max_iter):
        if _budget_expired():   # an evaluation of the fold system takes a good part of a second
            return y, False, it, norms
        F, J = fun(y)
        if extra is not None:
            e, Je = extra(y)
            F = np.concatenate([F, e])
            J = np.vstack([J, Je])
        nf = float(np.max(np.abs(F)))
        norms.append(nf)
        if not np.isfinite(nf):
            return y, False, it, norms
        if nf < tol:
            return y, True, it, norms
        if len(norms) >= 3 and norms[-1] > norms[-2]:
            return y, False, it, norms
        try:
            dy = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            return y, False, it, norms
        y = y + dy
    F, _ = fun(y)
    nf = float(np.max(np.abs(F)))
    return y, nf < tol, max_iter, norms + [nf]


def _tangent(J: np.ndarray, t_prev: np.ndarray | None, sc: np.ndarray) -> np.ndarray:
    """Unit tangent (in scaled coordinates y/sc) of the curve J·dy = 0, oriented like t_prev."""
    Js = J * sc[None, :]
    _, _, Vt = np.linalg.svd(Js)
    t = Vt[-1]
    if t_prev is not None and t @ t_prev < 0:
        t = -t
    return t


def _palc(fun: Callable, y0: np.ndarray, t0: np.ndarray, sc: np.ndarray, settings: ChartSettings, *,
          accept: Callable[[np.ndarray, np.ndarray], tuple[bool, str]],
          stop: Callable[[np.ndarray, np.ndarray], str | None],
          on_point: Callable[[np.ndarray, np.ndarray], None],
          pscale: Callable[[np.ndarray], float],
          max_steps: int | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """Pseudo-arclength continuation of fun(y) = 0 (k−1 equations in k unknowns) in scaled
    coordinates u = y/sc. ``accept(y, t)`` rejects a corrected point (then the step is halved; at
    ds_min the run ends with its reason), ``stop`` ends it, ``on_point`` records accepted points,
    ``pscale(t)`` the parameter-space length of a unit tangent (the step is capped so that the
    parameters move at most ds_max of the box per step). Returns (y, t, reason)."""
    s = settings
    y, t = y0.copy(), t0.copy()
    ds = s.ds
    for _ in range(max_steps or s.max_steps):
        if _budget_expired():   # the run's one wall-time budget (workbench.verify.budget)
            return y, t, _used_up().rstrip()
        ds_eff = min(ds, s.ds_max / max(pscale(t), 1e-12))
        yp = y + ds_eff * t * sc

        def extra(yy, yp=yp, t=t):
            return np.array([t @ ((yy - yp) / sc)]), (t / sc)[None, :]
        yn, ok, its, norms = _newton(fun, yp, extra, s.newton_tol, s.newton_iter)
        reason = ""
        if ok and float(np.linalg.norm((yn - yp) / sc)) > max(2.0 * ds_eff, 1e-12):
            # the corrector left the neighbourhood of the predictor: another solution branch
            # (e.g. the equilibrium on the switching surfaces, a degenerate 'orbit'), not ours
            ok, reason = False, "corrector jumped away from the predicted point"
        if ok:
            F, J = fun(yn)
            tn = _tangent(J, t, sc)
            ok, reason = accept(yn, tn)
        if not ok:
            ds *= 0.5
            if ds * max(pscale(t), 1e-12) < s.ds_min:
                return y, t, reason or "corrector failed at the minimum step"
            continue
        y, t = yn, tn
        on_point(y, t)
        why = stop(y, t)
        if why:
            return y, t, why
        if its <= 3:
            ds = min(ds * 1.5, 1e3)
        elif its >= 6:
            ds *= 0.7
    return y, t, "maximum number of steps"


# --------------------------------------------------------------------------------------------
# seeding: a one-parameter BVP continuation to the fold
# --------------------------------------------------------------------------------------------

def _build(loop: ClosedLoop, point: np.ndarray, period: float, settings: ChartSettings,
           half: bool | None = None) -> tuple[HybridBVP, np.ndarray]:
    seq, xs, durs = mode_sequence(loop, point, period, half=half)
    bvp = HybridBVP(LoopStructure.of(loop), seq, _rk_steps(loop, seq, xs, durs, err=settings.err))
    X = bvp.solve(bvp.pack(xs, durs), loop_data(loop), tol=settings.newton_tol)
    return bvp, X


def _orbit_scale(bvp: HybridBVP, X: np.ndarray, D: np.ndarray) -> np.ndarray:
    Z = bvp.samples(X, D)
    xsc = np.maximum(np.max(np.abs(Z), axis=0), 1e-6)
    return np.concatenate([np.tile(xsc, bvp.m), np.full(bvp.m, bvp.period(X))])


def _null(JX) -> np.ndarray:
    _, _, Vt = np.linalg.svd(JX.toarray() if hasattr(JX, "toarray") else JX)
    return Vt[-1]


def locate_fold(prob: _Problem, X: np.ndarray, p: np.ndarray, free: int, settings: ChartSettings
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newton on the fold-extended system with p[1 − free] fixed, from an orbit near the fold.
    Returns (X, w, p)."""
    N = prob.N
    _, JX, _ = prob.bvp.residual(X, prob.D(p))
    w0 = _null(JX)
    z = np.concatenate([X, w0, p])
    fixed = 1 - free

    def extra(zz):
        r = np.zeros((1, 2 * N + 2))
        r[0, 2 * N + fixed] = 1.0
        return np.array([zz[2 * N + fixed] - p[fixed]]), r
    zn, ok, its, norms = _newton(lambda zz: prob.fold_system(zz, w0), z, extra, settings.newton_tol,
                                 2 * settings.newton_iter)
    if not ok and _budget_expired():
        raise HybridBVPError(_used_up() + "while locating the fold")
    if not ok:
        raise HybridBVPError(f"fold location did not converge (residuals {', '.join(f'{v:.1e}' for v in norms[-4:])})")
    return zn[:N], zn[N:2 * N], zn[2 * N:]


def seed_fold(loop_of: Callable[[np.ndarray], ClosedLoop], point: np.ndarray, period: float,
              p0: Sequence[float], lo: Sequence[float], hi: Sequence[float],
              settings: ChartSettings | None = None, *, half: bool | None = None,
              progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Continue the BVP of the orbit (point, period) at p0 in p₁ (p₂ fixed) until its turning
    point (a fold), then locate the fold. Returns {'prob', 'X', 'w', 'p', 'direction', 'log'}:
    ``direction`` is the sign of the p₁-step that led to the fold (cycles exist on the other
    side), or raises :class:`HybridBVPError` when no fold is met inside the box."""
    s = settings or ChartSettings()
    p0 = np.asarray(p0, float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    log: list[str] = []
    bvp, X = _build(loop_of(p0), point, period, s, half)
    prob = _Problem(loop_of, bvp, lo, hi, s)
    direction = 1.0 if p0[0] <= 0.5 * (lo[0] + hi[0]) else -1.0
    y = np.concatenate([X, p0])
    prob0, y0, tried_back = prob, y.copy(), False
    for _restart in range(8):
        if _budget_expired():
            raise HybridBVPError(_used_up() + "before a fold was reached")
        N = prob.N
        sc = np.concatenate([_orbit_scale(prob.bvp, y[:N], prob.D(y[N:])), prob.width])
        F, J = prob.orbit_system(y, 1)
        t = _tangent(J, None, sc)
        if t[N] * direction < 0:
            t = -t
        state = {"turn": None, "change": None}

        def accept(yy, tt, prob=prob):
            ok, why = prob.valid(yy[:prob.N], yy[prob.N:])
            if not ok:
                state["change"] = (yy.copy(), why)
            return ok, why

        def stop(yy, tt, prob=prob):
            p = yy[prob.N:]
            if np.any(p < prob.lo - 1e-12) or np.any(p > prob.hi + 1e-12):
                return "left the parameter box"
            if tt[prob.N] * direction < 0:
                state["turn"] = yy.copy()
                return "turning point"
            return None

        def fun(yy, prob=prob):
            return prob.orbit_system(yy, 1)

        pts: list[tuple[np.ndarray, np.ndarray]] = [(y.copy(), t.copy())]
        y, t, why = _palc(fun, y, t, sc, s, accept=accept, stop=stop,
                          on_point=lambda yy, tt: pts.append((yy.copy(), tt.copy())),
                          pscale=lambda tt: abs(tt[prob.N]) + abs(tt[prob.N + 1]))
        log.append(f"p1-continuation: {why} at p = {y[prob.N:].tolist()}")
        if progress:
            progress(log[-1])
        if why.startswith("wall_time"):
            raise HybridBVPError(f"{why} before a fold was reached")
        if why == "turning point":
            (ya, ta), (yb, _) = pts[-2], pts[-1]
            y = _refine_turn(fun, ya, ta, yb, sc, prob.N, direction, s)
            Xf, w, pf = locate_fold(prob, y[:prob.N], y[prob.N:], 0, s)
            return {"prob": prob, "X": Xf, "w": w, "p": pf, "direction": direction, "log": log}
        if state["change"] is not None and why.startswith(("segment", "a switching")):
            prob, y = _resegment(prob, y, state["change"][0][prob.N:], s)
            log.append(f"re-segmented: {', '.join(prob.bvp.seq.names())}")
            continue
        if not tried_back:
            # no fold that way: go back to the start and try the other direction
            tried_back = True
            direction = -direction
            prob, y = prob0, y0.copy()
            continue
        break
    raise HybridBVPError("no fold found in the box: " + "; ".join(log))


def _refine_turn(fun: Callable, ya: np.ndarray, ta: np.ndarray, yb: np.ndarray, sc: np.ndarray,
                 ip: int, direction: float, s: ChartSettings, n_bisect: int = 40,
                 tol: float = 1e-7) -> np.ndarray:
    """Bisect the arc between ya (tangent p-component along ``direction``) and yb (past the
    turning point) for the zero of the tangent's p-component: a start close enough to the fold
    for Newton on the extended system (the branch can turn sharply, so the last continuation
    point may be far from the fold in X though close in p)."""
    lo_s, hi_s = 0.0, float(ta @ ((yb - ya) / sc))
    best = yb
    for _ in range(n_bisect):
        if _budget_expired():
            raise HybridBVPError(_used_up() + "while refining the turning point")
        mid = 0.5 * (lo_s + hi_s)
        yp = ya + mid * ta * sc

        def extra(yy, yp=yp):
            return np.array([ta @ ((yy - yp) / sc)]), (ta / sc)[None, :]
        ym, ok, _, _ = _newton(fun, yp, extra, s.newton_tol, s.newton_iter)
        if not ok:
            hi_s = mid
            continue
        tm = _tangent(fun(ym)[1], ta, sc)
        best = ym
        if abs(tm[ip]) < tol:
            break
        if tm[ip] * direction > 0:
            lo_s = mid
        else:
            hi_s = mid
    return best


def _resegment(prob: _Problem, y: np.ndarray, p_new: np.ndarray, s: ChartSettings,
               fold: bool = False) -> tuple[_Problem, np.ndarray]:
    """Re-shoot the orbit at p_new from the last valid BVP solution y, build its new mode
    sequence and BVP. Returns the new problem and y = [X, p] on it."""
    from workbench.verify.orbits.shooting import ClosedLoopFlow, shoot

    N = prob.N
    X, p = y[:N], y[N:N + 2]
    loop = prob.loop_of(p_new)
    x0 = prob.bvp.states(X)[0]
    orb = shoot(ClosedLoopFlow(loop, rtol=1e-12, atol=1e-14), x0, prob.bvp.period(X), tol=1e-11)
    bvp, Xn = _build(loop, orb.point, orb.period, s)
    return _Problem(prob.loop_of, bvp, prob.lo, prob.hi, s), np.concatenate([Xn, p_new])


# --------------------------------------------------------------------------------------------
# the fold curve
# --------------------------------------------------------------------------------------------

def _fold_point(prob: _Problem, X: np.ndarray, p: np.ndarray) -> FoldPoint:
    D = prob.D(p)
    return FoldPoint(params=(float(p[0]), float(p[1])), period=prob.bvp.period(X),
                     point=prob.bvp.states(X)[0].copy(), multipliers=prob.bvp.multipliers(X, D),
                     stick_phases=prob.bvp.seq.stick_phases(), sequence=tuple(prob.bvp.seq.names()))


def fold_curve(loop_of: Callable[[np.ndarray], ClosedLoop], seed: dict[str, Any],
               param_names: tuple[str, str], settings: ChartSettings | None = None, *,
               progress: Callable[[str], None] | None = None, max_resegment: int = 4) -> FoldCurve:
    """Trace the fold curve through a seed of :func:`seed_fold` in both directions until it leaves
    the parameter box (or a mode-sequence change cannot be re-segmented)."""
    s = settings or ChartSettings()
    halves = []
    for sgn in (1.0, -1.0):
        prob: _Problem = seed["prob"]
        z = np.concatenate([seed["X"], seed["w"], seed["p"]])
        pts: list[tuple[np.ndarray, np.ndarray, _Problem]] = []
        reason = ""
        changes: list[dict] = []
        t_prev = None
        for _round in range(max_resegment + 1):
            if _budget_expired():
                reason = _used_up().rstrip()
                break
            N = prob.N
            w0 = z[N:2 * N].copy()
            xs = _orbit_scale(prob.bvp, z[:N], prob.D(z[2 * N:]))
            sc = np.concatenate([xs, np.full(N, 1.0 / math.sqrt(N)), prob.width])
            F, J = prob.fold_system(z, w0)
            t = _tangent(J, None, sc)
            tp = t[2 * N:]
            if t_prev is None:
                # start: the first half runs towards increasing p₂
                if tp[1] * sgn < 0 or (abs(tp[1]) < 1e-12 and tp[0] * sgn < 0):
                    t = -t
            elif tp @ t_prev < 0:
                t = -t
            state = {"change": None, "w0": w0}

            def fun(zz, prob=prob, state=state):
                return prob.fold_system(zz, state["w0"])

            def accept(zz, tt, prob=prob, state=state):
                N = prob.N
                ok, why = prob.valid(zz[:N], zz[2 * N:])
                if not ok:
                    state["change"] = (zz.copy(), why)
                return ok, why

            def on_point(zz, tt, prob=prob, state=state):
                N = prob.N
                pts.append((zz[:N].copy(), zz[2 * N:].copy(), prob))
                state["w0"] = zz[N:2 * N] / np.linalg.norm(zz[N:2 * N])
                if progress and len(pts) % 5 == 0:
                    progress(f"fold curve: {len(pts)} points, at {param_names[0]} = {zz[2 * N]:.6g}, "
                             f"{param_names[1]} = {zz[2 * N + 1]:.6g}")

            def stop(zz, tt, prob=prob):
                p = zz[2 * prob.N:]
                if np.any(p < prob.lo) or np.any(p > prob.hi):
                    return "left the parameter box"
                return None

            z, t, reason = _palc(fun, z, t, sc, s, accept=accept, stop=stop, on_point=on_point,
                                 pscale=lambda tt, N=N: float(np.hypot(tt[2 * N], tt[2 * N + 1])))
            t_prev = t[2 * N:]
            if state["change"] is None or reason in ("left the parameter box", "maximum number of steps"):
                break
            bad_p = state["change"][0][2 * N:]
            rec = {"params": [float(v) for v in bad_p], "why": state["change"][1],
                   "old_sequence": prob.bvp.seq.names()}
            try:
                prob2, y2 = _resegment(prob, np.concatenate([z[:N], z[2 * N:]]), bad_p, s)
                Xf, w, pf = locate_fold(prob2, y2[:prob2.N], bad_p, 0, s)
                rec["new_sequence"] = prob2.bvp.seq.names()
                rec["action"] = "re-segmented and continued"
                changes.append(rec)
                if progress:
                    progress(f"mode sequence changed at {bad_p.tolist()}: re-segmented")
                prob, z = prob2, np.concatenate([Xf, w, pf])
                pts.append((Xf.copy(), pf.copy(), prob))
            except Exception as exc:  # noqa: BLE001 - the reason is reported
                rec["action"] = f"stopped: re-segmentation failed ({exc})"
                changes.append(rec)
                reason = "mode sequence changed: " + state["change"][1]
                break
        halves.append((pts, reason, changes))
    (fw, r_fw, c_fw), (bw, r_bw, c_bw) = halves
    seq_pts = bw[::-1] + [(seed["X"], seed["p"], seed["prob"])] + fw
    curve = FoldCurve(param_names=tuple(param_names))
    for X, p, prob in seq_pts:
        curve.points.append(_fold_point(prob, X, p))
    curve.stop_reasons = [f"decreasing {param_names[1]}: {r_bw}", f"increasing {param_names[1]}: {r_fw}"]
    curve.mode_changes = c_bw + c_fw
    # cycles exist on the side the seed branch came from: −direction·e₁ at the seed, carried
    # along the curve as the normal with a consistent orientation
    P = (curve.params() - seed["prob"].lo) / seed["prob"].width
    k0 = len(bw)
    d0 = np.array([-seed["direction"], 0.0])
    sides = []
    for k in range(len(P)):
        a, b = P[max(k - 1, 0)], P[min(k + 1, len(P) - 1)]
        tg = b - a
        nrm = np.array([-tg[1], tg[0]])
        nrm /= max(np.linalg.norm(nrm), 1e-300)
        sides.append(nrm)
    ref = sides[k0] if sides[k0] @ d0 >= 0 else -sides[k0]
    sgn0 = 1.0 if sides[k0] @ d0 >= 0 else -1.0
    curve.cycle_side = [tuple(sgn0 * v) for v in sides]
    del ref
    return curve
