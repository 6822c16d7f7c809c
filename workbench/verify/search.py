"""Limit-cycle search: many initial states, simulate, detect recurrence, refine by shooting,
deduplicate. The "limit cycle" half of every verification verdict.

Initial states are space-filling in a box (seeded, scrambled Sobol or Halton points from
``scipy.stats.qmc``); the caller scales the box from the gains and the equilibrium set. Each
trajectory is simulated over ``horizon``; its crossings of the Poincaré section v = 0 (the contact
velocity; the simulator's v = 0 events when it reports them, else sign changes of the samples)
after ``transient`` are compared with lags 1…max_lag: a repeated state marks a recurrence, whose
lag gives the period guess. The guess (the point of largest |v| in the last period, away from
the switching surfaces) is refined by :func:`~workbench.verify.orbits.shoot`. Two orbits are the
same iff their periods agree and a point of one lies on the other
(:func:`~workbench.verify.orbits.same_orbit`). For odd systems the mirror image of every
asymmetric cycle is added (it exists by symmetry).

Forward simulation only finds attracting cycles (and rest): unstable cycles come from the
continuation. The result records exactly what was searched.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .orbits import (FlowError, PeriodicOrbit, ShootingError, _event_kind, _event_state, _event_time,
                     is_odd_flow, pick_phase_point, same_orbit, shoot)

__all__ = ["SearchResult", "search_cycles", "initial_states", "detect_recurrence", "Recurrence"]

_SECTION_KINDS = ("crossing", "slip_to_stick")


def initial_states(box: tuple[Sequence[float], Sequence[float]], n: int, *, seed: int = 0,
                   method: str = "sobol") -> np.ndarray:
    """``n`` space-filling points in the box [lo, hi] (scrambled, seeded)."""
    from scipy.stats import qmc

    lo = np.asarray(box[0], dtype=float)
    hi = np.asarray(box[1], dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ValueError("box: lo and hi must be 1-d arrays of equal length")
    if np.any(hi < lo):
        raise ValueError("box: hi < lo")
    d = lo.size
    if method == "sobol":
        eng = qmc.Sobol(d, scramble=True, seed=seed)
        m = int(math.ceil(math.log2(max(n, 1))))
        pts = eng.random_base2(m)[:n]
    elif method == "halton":
        pts = qmc.Halton(d, scramble=True, seed=seed).random(n)
    elif method == "random":
        pts = np.random.default_rng(seed).random((n, d))
    else:
        raise ValueError(f"method: unknown sampling method {method!r}")
    return qmc.scale(pts, lo, hi) if np.any(hi > lo) else np.tile(lo, (n, 1)) + pts * (hi - lo)


@dataclass
class Recurrence:
    found: bool
    period: float = float("nan")
    lag: int = 0
    distance: float = float("inf")
    t_end: float = float("nan")
    n_section: int = 0


def _section_points(traj: Any, t_from: float, vi: int) -> tuple[np.ndarray, np.ndarray]:
    events = list(getattr(traj, "events", []) or [])
    ts, zs = [], []
    for e in events:
        if _event_kind(e) in _SECTION_KINDS:
            t = _event_time(e)
            if t >= t_from:
                ts.append(t)
                zs.append(_event_state(e))
    if len(ts) >= 3:
        return np.asarray(ts), np.asarray(zs)
    # sample-based downward crossings of v = 0, refined on the dense output if there is one
    t = np.asarray(traj.t, dtype=float)
    z = np.asarray(traj.z, dtype=float)
    sel = t >= t_from
    t, z = t[sel], z[sel]
    if t.size < 3:
        return np.zeros(0), np.zeros((0, z.shape[1] if z.ndim == 2 else 0))
    v = z[:, vi]
    idx = np.flatnonzero((v[:-1] > 0) & (v[1:] <= 0))
    ts, zs = [], []
    at = getattr(traj, "at", None)
    for i in idx:
        ta, tb = t[i], t[i + 1]
        if callable(at) and v[i + 1] < 0:
            try:
                from scipy.optimize import brentq

                tc = brentq(lambda s: float(np.asarray(at(s))[vi]), ta, tb, xtol=1e-13)
                ts.append(tc)
                zs.append(np.asarray(at(tc), dtype=float))
                continue
            except Exception:
                pass
        w = v[i] / (v[i] - v[i + 1]) if v[i] != v[i + 1] else 0.0
        ts.append(ta + w * (tb - ta))
        zs.append(z[i] + w * (z[i + 1] - z[i]))
    return np.asarray(ts), (np.asarray(zs) if zs else np.zeros((0, z.shape[1])))


def detect_recurrence(traj: Any, *, t_from: float, vi: int, rec_tol: float = 1e-3,
                      max_lag: int = 8) -> Recurrence:
    """Repeated states on the section v = 0: the smallest lag m with
    ‖z_k − z_{k−m}‖ ≤ rec_tol (scaled per state by the tail's size) for the last two k."""
    ts, zs = _section_points(traj, t_from, vi)
    if ts.size < 3:
        return Recurrence(False, n_section=int(ts.size))
    z = np.asarray(traj.z, dtype=float)
    t = np.asarray(traj.t, dtype=float)
    best = Recurrence(False, n_section=int(ts.size))
    K = ts.size - 1
    for m in range(1, min(max_lag, K) + 1):
        # scale: the orbit's own size over the last candidate period (a decaying oscillation
        # is not mistaken for a cycle)
        win = (t >= ts[K - m]) & (t <= ts[K])
        loc = z[win] if np.count_nonzero(win) >= 2 else np.vstack([zs[K - m], zs[K]])
        scale = np.maximum(np.abs(loc).max(axis=0), 1e-300)
        scale = np.maximum(scale, 1e-9 * float(scale.max()))
        d1 = float(np.max(np.abs(zs[K] - zs[K - m]) / scale))
        d2 = float(np.max(np.abs(zs[K - 1] - zs[K - 1 - m]) / scale)) if K - 1 - m >= 0 else d1
        d = max(d1, d2)
        if d < best.distance:
            best = Recurrence(d <= rec_tol, float(ts[K] - ts[K - m]), m, d, float(ts[K]), int(ts.size))
        if d <= rec_tol:
            return Recurrence(True, float(ts[K] - ts[K - m]), m, d, float(ts[K]), int(ts.size))
    return best


@dataclass
class SearchResult:
    box: tuple[list[float], list[float]]
    n_initial: int
    horizon: float
    transient: float
    seed: int
    method: str
    tolerances: dict
    cycles: list[PeriodicOrbit] = field(default_factory=list)
    hits: list[int] = field(default_factory=list)
    mirror_added: list[bool] = field(default_factory=list)
    outcomes: dict = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    wall_time_s: float = float("nan")
    param: float | None = None
    extra_initial: int = 0

    @property
    def stable_cycles(self) -> list[PeriodicOrbit]:
        return [c for c in self.cycles if c.stable]

    def to_dict(self) -> dict:
        cycles = []
        for c, h, m in zip(self.cycles, self.hits, self.mirror_added):
            d = c.to_dict()
            d["hits"] = int(h)
            d["added_as_mirror_image"] = bool(m)
            cycles.append(d)
        return {"param": self.param,
                "searched": {"box": {"lo": list(self.box[0]), "hi": list(self.box[1])},
                             "n_initial": int(self.n_initial), "extra_initial": int(self.extra_initial),
                             "horizon": float(self.horizon), "transient": float(self.transient),
                             "seed": int(self.seed), "sampling": self.method,
                             "tolerances": dict(self.tolerances)},
                "outcomes": dict(self.outcomes), "n_cycles": len(self.cycles),
                "cycles": cycles, "failures": list(self.failures[:20]),
                "wall_time_s": float(self.wall_time_s),
                "note": "forward simulation finds attracting cycles only; unstable cycles come from continuation"}


def _is_rest(flow: Any, traj: Any, rest_tol: float) -> bool:
    status = str(getattr(traj, "status", ""))
    z = np.asarray(traj.z, dtype=float)
    zend = np.asarray(getattr(traj, "final_state", None) if getattr(traj, "final_state", None) is not None
                      else z[-1], dtype=float)
    if status in ("rest", "at_rest", "equilibrium"):
        return True
    t = np.asarray(traj.t, dtype=float)
    if t.size >= 2:
        tail = z[t >= t[-1] - 0.1 * (t[-1] - t[0])]
        if tail.shape[0] >= 2 and float(np.max(np.ptp(tail, axis=0))) < 1e-9 * max(1.0, float(np.max(np.abs(z)))):
            return True     # sitting still (e.g. stuck in the rest set)
    try:
        fz = flow.vector_field(zend)
    except Exception:
        return False
    scale = max(1.0, float(np.max(np.abs(z))))
    return bool(np.max(np.abs(fz)) < rest_tol * scale)


def search_cycles(flow: Any, box: tuple[Sequence[float], Sequence[float]], *, n_initial: int = 32,
                  horizon: float = 50.0, transient: float | None = None, seed: int = 0,
                  method: str = "sobol", rec_tol: float = 1e-3, loose_tol: float = 5e-2,
                  shoot_tol: float = 1e-8, dedup_tol: float = 1e-3, max_lag: int = 8,
                  rest_tol: float = 1e-8, extra_initial: Sequence[Sequence[float]] | None = None,
                  add_mirrors: bool = True, monodromy: str = "auto", param: float | None = None,
                  max_wall_s: float | None = None, min_size: float = 1e-6,
                  quiet: bool = True) -> SearchResult:
    """Search the box for limit cycles of ``flow`` (see the module docstring).

    ``flow`` is a :class:`~workbench.verify.orbits.Flow` with ``trajectory(z0, t_end)`` (or a
    ``ClosedLoop``). Returns a :class:`SearchResult` with every distinct cycle found and what
    was searched. ``max_wall_s`` bounds the whole search (the rest of the initial states is then
    skipped and counted). Refined "orbits" smaller than ``min_size`` times the box are
    equilibria and counted as rest.
    """
    from .orbits import as_flow

    flow = as_flow(flow)
    t0 = time.perf_counter()
    transient = 0.5 * horizon if transient is None else float(transient)
    lo = [float(v) for v in box[0]]
    hi = [float(v) for v in box[1]]
    Z0 = initial_states((lo, hi), n_initial, seed=seed, method=method)
    extras = np.asarray(extra_initial, dtype=float).reshape(-1, len(lo)) if extra_initial is not None else np.zeros((0, len(lo)))
    Z0 = np.vstack([extras, Z0])
    vi = int(getattr(flow, "section_index", 1))
    res = SearchResult((lo, hi), int(n_initial), float(horizon), transient, int(seed), method,
                       {"recurrence": rec_tol, "recurrence_loose": loose_tol, "shooting": shoot_tol,
                        "dedup": dedup_tol, "rest": rest_tol, "max_lag": max_lag},
                       param=param, extra_initial=int(extras.shape[0]))
    out = {"rest": 0, "recurrent": 0, "refined": 0, "new_cycle": 0, "duplicate": 0, "no_recurrence": 0,
           "shooting_failed": 0, "flow_failed": 0, "skipped_wall_time": 0}
    progress = None
    if not quiet:
        try:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                                transient=True)
            progress.start()
            task = progress.add_task("limit-cycle search", total=Z0.shape[0])
        except Exception:  # pragma: no cover
            progress = None
    try:
        for i, z0 in enumerate(Z0):
            if max_wall_s is not None and time.perf_counter() - t0 > max_wall_s:
                out["skipped_wall_time"] += Z0.shape[0] - i
                break
            if progress is not None:
                progress.update(task, completed=i,
                                description=f"limit-cycle search: {len(res.cycles)} cycle(s)")
            try:
                traj = flow.trajectory(z0, horizon)
            except (FlowError, RuntimeError, ValueError) as exc:
                out["flow_failed"] += 1
                res.failures.append(f"initial state {i}: flow failed: {exc}")
                continue
            if _is_rest(flow, traj, rest_tol):
                out["rest"] += 1
                continue
            rec = detect_recurrence(traj, t_from=transient, vi=vi, rec_tol=rec_tol, max_lag=max_lag)
            if not rec.found and not (rec.distance < loose_tol and rec.lag > 0):
                out["no_recurrence"] += 1
                continue
            out["recurrent"] += 1
            # guess: the state of largest |v| in the last period
            x0 = pick_phase_point(traj, rec.t_end - rec.period, rec.t_end, vi)
            if x0 is None:
                t = np.asarray(traj.t, dtype=float)
                z = np.asarray(traj.z, dtype=float)
                sel = (t >= rec.t_end - rec.period) & (t <= rec.t_end)
                if not np.any(sel):
                    sel = t >= t[-1] - rec.period
                zz = z[sel]
                x0 = zz[int(np.argmax(np.abs(zz[:, vi])))]
            # already known? (cheap: before shooting)
            try:
                orb = shoot(flow, x0, rec.period, tol=shoot_tol, monodromy=monodromy, param=param)
            except (ShootingError, FlowError, np.linalg.LinAlgError) as exc:
                out["shooting_failed"] += 1
                res.failures.append(f"initial state {i}: shooting failed: {exc}")
                continue
            out["refined"] += 1
            box_size = float(np.max(np.asarray(hi) - np.asarray(lo))) or 1.0
            if float(np.max(orb.max_state - orb.min_state)) < min_size * box_size:
                out["rest"] += 1        # an equilibrium (φ_T(x) = x trivially), not a cycle
                continue
            known = None
            for k, c in enumerate(res.cycles):
                if same_orbit(orb, c, dedup_tol) or same_orbit(c, orb, dedup_tol):
                    known = k
                    break
            if known is not None:
                res.hits[known] += 1
                out["duplicate"] += 1
                continue
            out["new_cycle"] += 1
            res.cycles.append(orb)
            res.hits.append(1)
            res.mirror_added.append(False)
            if add_mirrors and is_odd_flow(flow) and not orb.symmetric:
                mir = orb.mirror()
                if not any(same_orbit(mir, c, dedup_tol) for c in res.cycles):
                    res.cycles.append(mir)
                    res.hits.append(0)
                    res.mirror_added.append(True)
    finally:
        if progress is not None:
            progress.stop()
    # a mirror image that was later hit directly counts as found
    res.outcomes = out
    res.wall_time_s = time.perf_counter() - t0
    return res
