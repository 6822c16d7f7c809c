"""Limit-cycle search: many initial states, simulate, detect recurrence, refine by shooting,
deduplicate. The "limit cycle" half of every verification verdict.

Initial states are space-filling in a box (seeded, scrambled Sobol or Halton points from
``scipy.stats.qmc``, kept in the disk cache of :mod:`workbench.cache`); the caller scales the box from the gains and the equilibrium set. Each
trajectory is simulated over ``horizon``; its crossings of the Poincaré section v = 0 (the contact
velocity; the simulator's v = 0 events when it reports them, else sign changes of the samples)
after ``transient`` are compared with lags 1…max_lag: a repeated state marks a recurrence, whose
lag gives the period guess. The guess (the point of largest |v| in the last period, away from
the switching surfaces) is refined by :func:`~workbench.verify.orbits.shooting.shoot`. Two orbits are the
same iff their periods agree and a point of one lies on the other, or both are members of one
family of cycles (translates along a family direction the flow confirmed: the two-contact
stage's cycles at every stuck position of carriage 2), the one rule of
:func:`~workbench.verify.orbits.shooting.same_orbit`: a family is reported once, its other
members count as ``duplicate`` and in its ``hits``. Before shooting, a start whose last
simulated period already lies on a known cycle, or is a translate of a known member along its
family directions (:func:`~workbench.verify.orbits.shooting.on_family`), counts so without being
shot (``refined`` counts the starts shot). For odd systems the mirror image of every
asymmetric cycle is added (it exists by symmetry) unless it is the same by that rule.

Where the states start (every start is counted by origin in ``SearchResult.origins``):

* ``box``: ``n_initial`` space-filling points in the box;
* ``given``: the caller's states (the scenario's initial conditions);
* ``equilibrium``: around every component (piece) of the equilibrium set of a closed loop, at
  its end points and middle, displaced by ``radii`` × the box half-widths (log-spaced, by default
  1e−3 … 1: from well below any cycle a designer could care about up to the box) in
  ``n_directions`` seeded random directions — a small stable cycle around a locally attracting
  rest set (thesis Fig. 4.8) is only reached from there;
* ``perturbation``: every start of the equilibrium perturbation test (thesis §3.2.2,
  :func:`~workbench.verify.equilibria.sets.perturbation_stability`) that escaped, followed from its
  end state. The test's classification (``attracting`` / ``unstable`` / ``inconclusive``) is part
  of the result and of the verdict.

The horizon adapts: a start that neither rests nor recurs within ``horizon`` is continued from
its end state, doubling, until ``horizon_cap_factor`` × ``horizon`` in total; if it still neither
rests nor recurs it is counted ``undecided`` (and listed), never dropped. "Rest" is the one rest
test of :func:`workbench.verify.simulation.checks.converged_to_rest` (stationary, and inside the
equilibrium set when the loop has one).

Forward simulation only finds attracting cycles (and rest): unstable cycles come from the
continuation. The result records exactly what was searched.
"""
from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from workbench.verify.budget import expired as _budget_expired
from workbench.verify.orbits.shooting import (FlowError, PeriodicOrbit, ShootingError, _event_kind, _event_state, _event_time,
                     is_odd_flow, pick_phase_point, same_orbit, shoot)
from workbench.verify.simulation.trajectory import EventKind, EventLog, SimStatus

__all__ = ["SearchOutcome", "SearchResult", "search_cycles", "initial_states", "detect_recurrence", "Recurrence",
           "equilibrium_starts", "EQUILIBRIUM_RADII", "HORIZON_CAP_FACTOR", "ORIGINS"]

_SECTION_KINDS = (EventKind.CROSSING, EventKind.SLIP_TO_STICK)


class SearchOutcome(enum.StrEnum):
    """The counters of ``SearchResult.outcomes`` (a ``StrEnum``: equal to, and written to JSON
    as, its string). A start ends as ``rest``, ``recurrent`` (then ``refined`` by shooting into a
    ``new_cycle`` or a ``duplicate``, or ``shooting_failed``), ``undecided`` (neither rest nor
    recurrence up to the horizon cap), ``flow_failed``, ``skipped_wall_time`` (not run: the
    search's wall-time cap was reached) or ``cut_wall_time`` (stopped by the budget mid-simulation); ``extended`` counts starts followed past the first
    horizon and ``no_recurrence`` is kept for readers of older reports."""

    REST = "rest"
    RECURRENT = "recurrent"
    REFINED = "refined"
    NEW_CYCLE = "new_cycle"
    DUPLICATE = "duplicate"
    NO_RECURRENCE = "no_recurrence"
    UNDECIDED = "undecided"
    EXTENDED = "extended"
    SHOOTING_FAILED = "shooting_failed"
    FLOW_FAILED = "flow_failed"
    SKIPPED_WALL_TIME = "skipped_wall_time"
    CUT_WALL_TIME = "cut_wall_time"


def initial_states(box: tuple[Sequence[float], Sequence[float]], n: int, *, seed: int = 0,
                   method: str = "sobol") -> np.ndarray:
    """``n`` space-filling points in the box [lo, hi] (scrambled, seeded).

    The points in the unit cube come from ``scipy.stats.qmc`` (Sobol: the first ``n`` of
    ``random_base2(⌈log₂ n⌉)``; Halton) and are kept in the content-keyed cache of
    :mod:`workbench.cache` (key: method, dimension, ``n``, seed; the installed SciPy is part of
    every key): they are the same points, and a warm run does not import ``scipy.stats``
    (0.6 s, more than the rest of the search's set-up). ``method="random"`` is NumPy's
    ``default_rng(seed)``.
    """
    lo = np.asarray(box[0], dtype=float)
    hi = np.asarray(box[1], dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ValueError("box: lo and hi must be 1-d arrays of equal length")
    if np.any(hi < lo):
        raise ValueError("box: hi < lo")
    d = lo.size
    if method in ("sobol", "halton"):
        from workbench.cache import cached

        pts = cached("qmc-points", {"method": method, "d": int(d), "n": int(n), "seed": int(seed)},
                     lambda: _unit_qmc(method, int(d), int(n), int(seed)))
    elif method == "random":
        pts = np.random.default_rng(seed).random((n, d))
    else:
        raise ValueError(f"method: unknown sampling method {method!r}")
    return pts * (hi - lo) + lo       # qmc.scale's formula (it refuses a box with hi = lo somewhere)


def _unit_qmc(method: str, d: int, n: int, seed: int) -> np.ndarray:
    """``n`` scrambled, seeded points of ``scipy.stats.qmc`` in the unit cube [0, 1)^d."""
    from scipy.stats import qmc

    if method == "sobol":
        m = int(math.ceil(math.log2(max(n, 1))))
        return qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)[:n]
    return qmc.Halton(d, scramble=True, seed=seed).random(n)


@dataclass
class Recurrence:
    found: bool
    period: float = float("nan")
    lag: int = 0
    distance: float = float("inf")
    t_end: float = float("nan")
    n_section: int = 0


def _section_points(traj: Any, t_from: float, vi: int) -> tuple[np.ndarray, np.ndarray]:
    events = getattr(traj, "events", None)
    if isinstance(events, EventLog):      # the simulator's events: select on the arrays
        sel = events.mask(*_SECTION_KINDS) & (events.t >= t_from)
        if np.count_nonzero(sel) >= 3:
            return events.t[sel], events.z[sel]
    else:
        ts, zs = [], []
        for e in events or ():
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


#: default radii of the starts around the equilibrium set, as fractions of the box half-widths
EQUILIBRIUM_RADII = tuple(float(x) for x in np.logspace(-3.0, 0.0, 7))
#: default cap of the adaptive horizon, as a multiple of ``horizon`` (one home with the verdict's
#: horizon extension: :data:`workbench.verify.simulation.horizon.HORIZON_CAP_FACTOR`)
from workbench.verify.simulation.horizon import HORIZON_CAP_FACTOR  # noqa: E402
#: origins of the initial states, in search order
ORIGINS = ("given", "perturbation", "equilibrium", "box")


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
    origins: dict = field(default_factory=dict)
    horizon_cap: float = float("nan")
    radii: tuple[float, ...] = ()
    n_directions: int = 0
    equilibrium_pieces: int = 0
    equilibrium_stability: Any = None
    undecided: list[dict] = field(default_factory=list)
    cycle_origins: list[str] = field(default_factory=list)
    perturbation_followup: list[tuple[str, str]] = field(default_factory=list)
    #: per cycle, (min, max) per state over every motion the search saw end on it (its members,
    #: for a family of cycles: the part of the family found so far)
    reached: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def _add_cycle(self, orb: PeriodicOrbit, hits: int, mirror: bool, origin: str) -> None:
        self.cycles.append(orb)
        self.hits.append(hits)
        self.mirror_added.append(mirror)
        self.cycle_origins.append(origin)
        self.reached.append((np.array(orb.min_state, dtype=float), np.array(orb.max_state, dtype=float)))

    def _hit(self, k: int, states: np.ndarray | None) -> None:
        """Count a start that ended on cycle k; ``states``: its motion over one period."""
        self.hits[k] += 1
        if states is not None and k < len(self.reached) and np.size(states):
            zs = np.asarray(states, dtype=float).reshape(-1, self.cycles[k].n)
            lo, hi = self.reached[k]
            self.reached[k] = (np.minimum(lo, zs.min(axis=0)), np.maximum(hi, zs.max(axis=0)))

    @property
    def stable_cycles(self) -> list[PeriodicOrbit]:
        return [c for c in self.cycles if c.stable]

    @property
    def n_cut_by_budget(self) -> int:
        """Starts not searched to their end because a wall-time limit (the run's budget or
        ``max_wall_s``) was reached: skipped, or stopped with status ``wall_time``."""
        return int(self.outcomes.get("skipped_wall_time", 0)) + int(self.outcomes.get("cut_wall_time", 0))

    @property
    def incomplete(self) -> bool:
        """Whether the search was cut short by a wall-time limit: its cycles are the ones found
        so far, and "no cycle" means nothing (status ``incomplete`` in :meth:`to_dict`)."""
        return self.n_cut_by_budget > 0

    @property
    def status(self) -> str:
        """``"complete"`` or ``"incomplete"`` (cut short by a wall-time limit)."""
        return "incomplete" if self.incomplete else "complete"

    @property
    def incomplete_reason(self) -> str | None:
        """One line saying how much was left unsearched (``None`` when complete)."""
        if not self.incomplete:
            return None
        total = sum(int(v) for v in self.origins.values())
        return (f"wall-time limit reached (status wall_time): {self.n_cut_by_budget} of {total} search start(s) not searched "
                f"to the end ({int(self.outcomes.get('skipped_wall_time', 0))} skipped, "
                f"{int(self.outcomes.get('cut_wall_time', 0))} stopped early)")

    @property
    def n_undecided(self) -> int:
        """Starts that neither rested nor recurred up to the horizon cap."""
        return int(self.outcomes.get(str(SearchOutcome.UNDECIDED), 0))

    @property
    def n_skipped(self) -> int:
        """Starts not run because the search's wall-time cap was reached."""
        return int(self.outcomes.get(str(SearchOutcome.SKIPPED_WALL_TIME), 0))

    @property
    def equilibrium_classification(self) -> str | None:
        """``attracting`` / ``unstable`` / ``inconclusive`` from the perturbation test, or None.

        A perturbed start the test left ``undecided`` (neither back in the set nor escaped within
        its horizon) is followed by the search with the adaptive horizon: if every such start
        then rests, the set counts as ``attracting``; an ``escaped`` start always makes it
        ``unstable``."""
        st = self.equilibrium_stability
        if st is None:
            return None
        if st.n_escaped:
            return "unstable"
        if st.n_returned == len(st.verdicts) and st.verdicts:
            return "attracting"
        und = [out for verdict, out in self.perturbation_followup if verdict == "undecided"]
        if und and len(und) == len(st.verdicts) - st.n_returned and all(o == "rest" for o in und):
            return "attracting"
        return "inconclusive"

    def to_dict(self) -> dict:
        cycles = []
        for k, (c, h, m) in enumerate(zip(self.cycles, self.hits, self.mirror_added)):
            d = c.to_dict()
            d["hits"] = int(h)
            d["added_as_mirror_image"] = bool(m)
            if k < len(self.cycle_origins):
                d["found_from"] = self.cycle_origins[k]
            if not c.isolated and k < len(self.reached):
                lo, hi = self.reached[k]
                d["family_extent"] = {"min_state": [float(v) for v in lo], "max_state": [float(v) for v in hi]}
            cycles.append(d)
        st = self.equilibrium_stability
        return {"param": self.param, "status": self.status, "incomplete_reason": self.incomplete_reason,
                "searched": {"box": {"lo": list(self.box[0]), "hi": list(self.box[1])},
                             "n_initial": int(self.n_initial), "extra_initial": int(self.extra_initial),
                             "origins": dict(self.origins),
                             "equilibrium_radii_of_box": [float(r) for r in self.radii],
                             "equilibrium_directions": int(self.n_directions),
                             "equilibrium_pieces": int(self.equilibrium_pieces),
                             "horizon": float(self.horizon), "horizon_cap": float(self.horizon_cap),
                             "transient": float(self.transient),
                             "seed": int(self.seed), "sampling": self.method,
                             "tolerances": dict(self.tolerances)},
                "outcomes": dict(self.outcomes), "n_cycles": len(self.cycles),
                "cycles": cycles, "failures": list(self.failures[:20]),
                "undecided": list(self.undecided[:20]),
                "equilibrium_stability": None if st is None else {
                    **{k: v for k, v in st.to_dict().items()
                       if k not in ("initial_states", "final_states", "final_distances")},
                    "classification_after_followup": self.equilibrium_classification,
                    "followup": [{"verdict": v, "outcome": o} for v, o in self.perturbation_followup]},
                "wall_time_s": float(self.wall_time_s),
                "note": "forward simulation finds attracting cycles only; unstable cycles come from continuation"}


def _loop_of(flow: Any) -> Any:
    return getattr(flow, "loop", None)


def _is_rest(flow: Any, traj: Any, rest_tol: float, eq_set: Any = None) -> bool:
    """The rest test of the search: :func:`~workbench.verify.simulation.checks.converged_to_rest` (stationary
    over the final 5 % and, with an equilibrium set, inside it within ``rest_tol`` relative to the
    trajectory's size); without a set, a flow whose vector field vanishes at the end also rests."""
    from workbench.verify.simulation.checks import converged_to_rest

    z = np.asarray(traj.z, dtype=float)
    scale = max(1.0, float(np.max(np.abs(z))))
    rc = converged_to_rest(traj, eq_set, tol=rest_tol * scale)
    if eq_set is not None:
        return bool(rc.at_rest and rc.in_set)
    if rc.at_rest:
        return True
    try:
        fz = flow.vector_field(np.asarray(rc.final_state, dtype=float))
    except Exception:
        return False
    return bool(np.max(np.abs(fz)) < rest_tol * scale)


def equilibrium_starts(eq_set: Any, box: tuple[Sequence[float], Sequence[float]], *,
                       radii: Sequence[float] = EQUILIBRIUM_RADII, n_directions: int = 2,
                       seed: int = 0) -> np.ndarray:
    """Initial states around every piece of an equilibrium set: at the piece's end points and
    middle, displaced by r × the box half-widths (r in ``radii``) in ``n_directions`` seeded
    random directions (unit vectors in box-scaled coordinates). Shape (k, nz)."""
    lo = np.asarray(box[0], dtype=float)
    hi = np.asarray(box[1], dtype=float)
    half = 0.5 * (hi - lo)
    rng = np.random.default_rng([int(seed), 13])
    out = []
    for p in getattr(eq_set, "pieces", ()):
        P = np.asarray(p.points, dtype=float)
        bases = [P[0]] if p.kind == "point" or len(P) == 1 else [P[0], P[len(P) // 2], P[-1]]
        if p.kind not in ("point",) and len(P) == 2:
            bases = [P[0], 0.5 * (P[0] + P[1]), P[1]]
        for zb in bases:
            if not np.all(np.isfinite(zb)):
                continue
            for r in radii:
                u = rng.standard_normal((n_directions, zb.size))
                u /= np.linalg.norm(u, axis=1, keepdims=True)
                out.extend(zb[None, :] + float(r) * u * half[None, :])
    return np.asarray(out, dtype=float).reshape(-1, lo.size)


@dataclass
class _Outcome:
    kind: str                        # rest | recurrent | undecided | flow_failed
    traj: Any = None
    rec: Recurrence | None = None
    t_total: float = 0.0
    final: np.ndarray | None = None
    reason: str = ""


def _follow(flow: Any, z0: np.ndarray, horizon: float, cap: float, *, transient_frac: float,
            vi: int, rec_tol: float, loose_tol: float, max_lag: int, rest_tol: float,
            eq_set: Any) -> _Outcome:
    """Simulate from z0 over ``horizon``, then continue from the end state (doubling the segment)
    until it rests or recurs or ``cap`` seconds in total; returns the outcome and the last segment."""
    z = np.asarray(z0, dtype=float)
    seg, total = float(horizon), 0.0
    rec = None
    while True:
        try:
            traj = flow.trajectory(z, seg)
        except (FlowError, RuntimeError, ValueError) as exc:
            return _Outcome("flow_failed", reason=str(exc), t_total=total)
        total += seg
        status = getattr(traj, "status", None)
        if _is_rest(flow, traj, rest_tol, eq_set):
            return _Outcome("rest", traj, t_total=total)
        rec = detect_recurrence(traj, t_from=transient_frac * seg, vi=vi, rec_tol=rec_tol, max_lag=max_lag)
        if rec.found or (rec.distance < loose_tol and rec.lag > 0):
            return _Outcome("recurrent", traj, rec, t_total=total)
        final = np.asarray(getattr(traj, "final_state", None) if getattr(traj, "final_state", None) is not None
                           else np.asarray(traj.z)[-1], dtype=float)
        if not _completed(status) or total >= cap * (1 - 1e-12) or not np.all(np.isfinite(final)):
            why = f"status {_status_name(status)}" if not _completed(status) else \
                f"neither rest nor recurrence within {total:g} s (cap {cap:g} s)"
            return _Outcome("undecided", traj, rec, t_total=total, final=final, reason=why)
        z = final
        seg = min(total, cap - total)


def _completed(status: Any) -> bool:
    try:
        return SimStatus.parse(status).completed
    except ValueError:
        return False


def _status_name(status: Any) -> str:
    try:
        return SimStatus.parse(status).value
    except ValueError:
        return str(status)


def search_cycles(flow: Any, box: tuple[Sequence[float], Sequence[float]], *, n_initial: int = 32,
                  horizon: float = 50.0, transient: float | None = None, seed: int = 0,
                  method: str = "sobol", rec_tol: float = 1e-3, loose_tol: float = 5e-2,
                  shoot_tol: float = 1e-8, dedup_tol: float = 1e-3, max_lag: int = 8,
                  rest_tol: float = 1e-8, extra_initial: Sequence[Sequence[float]] | None = None,
                  add_mirrors: bool = True, monodromy: str = "auto", param: float | None = None,
                  max_wall_s: float | None = None, min_size: float = 1e-6,
                  quiet: bool = True, equilibria: Any = "auto",
                  radii: Sequence[float] = EQUILIBRIUM_RADII, n_directions: int = 2,
                  perturbation: Any = "auto", perturbation_points: int = 8,
                  horizon_cap_factor: float = HORIZON_CAP_FACTOR) -> SearchResult:
    """Search for limit cycles of ``flow`` (see the module docstring).

    ``flow`` is a :class:`~workbench.verify.orbits.shooting.Flow` with ``trajectory(z0, t_end)`` (or a
    ``ClosedLoop``). Returns a :class:`SearchResult` with every distinct cycle found and what
    was searched. ``max_wall_s`` bounds the whole search (the rest of the initial states is then
    skipped and counted). Refined "orbits" smaller than ``min_size`` times the box are
    equilibria and counted as rest.

    equilibria
        ``"auto"``: the equilibrium set of a closed loop
        (:func:`~workbench.verify.equilibria.sets.compute_equilibria`), an ``EquilibriumSet``, or
        ``None`` (no starts around it). Its pieces get the ``equilibrium`` starts.
    radii, n_directions
        Displacements of the equilibrium starts (fractions of the box half-widths) and number
        of random directions per radius and base point.
    perturbation
        ``"auto"``: run :func:`~workbench.verify.equilibria.sets.perturbation_stability`
        (``perturbation_points`` states, radius 10⁻² state units, horizon ``horizon``) when there
        is an equilibrium set; a ``PerturbationStudy``; or ``None``. Escaped starts are followed.
    horizon_cap_factor
        A start that neither rests nor recurs is continued up to this multiple of ``horizon``.
    rest_tol
        Relative rest tolerance (times max(1, max |z|) of the trajectory).
    """
    from workbench.verify.orbits.shooting import as_flow

    flow = as_flow(flow)
    t0 = time.perf_counter()
    transient = 0.5 * horizon if transient is None else float(transient)
    tfrac = transient / horizon if horizon > 0 else 0.5
    lo = [float(v) for v in box[0]]
    hi = [float(v) for v in box[1]]
    nz = len(lo)
    loop = _loop_of(flow)
    eq_set = None
    equilibria_note = ""
    if isinstance(equilibria, str) and equilibria == "auto":
        if loop is not None:
            from workbench.verify.equilibria.sets import compute_equilibria

            try:
                eq_set = compute_equilibria(loop)
            except (ValueError, RuntimeError) as exc:
                eq_set = None
                equilibria_note = f"equilibrium set not computed: {exc}"
            if eq_set is not None and not eq_set.ok:
                equilibria_note = f"equilibrium set not computed: {eq_set.message}"
                eq_set = None
    elif equilibria is not None:
        eq_set = equilibria if getattr(equilibria, "ok", True) else None
    study = None
    if isinstance(perturbation, str) and perturbation == "auto":
        if (eq_set is not None and loop is not None and perturbation_points > 0 and not eq_set.is_empty
                and not _budget_expired()):
            from workbench.verify.equilibria.sets import perturbation_stability

            study = perturbation_stability(loop, eq_set, n_points=perturbation_points, t_end=horizon,
                                           seed=seed)
    elif perturbation is not None:
        study = perturbation
    groups: list[tuple[str, np.ndarray]] = []
    extras = np.asarray(extra_initial, dtype=float).reshape(-1, nz) if extra_initial is not None else np.zeros((0, nz))
    groups.append(("given", extras))
    pert_verdicts: list[str] = []
    if study is not None:
        esc = [fz for fz, v in zip(study.final_states, study.verdicts) if v != "returned"]
        pert_verdicts = [v for v in study.verdicts if v != "returned"]
        groups.append(("perturbation", np.asarray(esc, dtype=float).reshape(-1, nz)))
    eq_starts = np.zeros((0, nz))
    if eq_set is not None and not eq_set.is_empty and len(radii) and n_directions > 0:
        eq_starts = equilibrium_starts(eq_set, (lo, hi), radii=radii, n_directions=n_directions, seed=seed)
    groups.append(("equilibrium", eq_starts))
    if n_initial > 0 and (_budget_expired() or (max_wall_s is not None and time.perf_counter() - t0 > max_wall_s)):
        # out of time already: every start is skipped below, so its points are not computed
        groups.append(("box", np.zeros((n_initial, nz))))
    else:
        groups.append(("box", initial_states((lo, hi), n_initial, seed=seed, method=method) if n_initial > 0
                       else np.zeros((0, nz))))
    vi = int(getattr(flow, "section_index", 1))
    cap = float(horizon_cap_factor) * float(horizon)
    res = SearchResult((lo, hi), int(n_initial), float(horizon), transient, int(seed), method,
                       {"recurrence": rec_tol, "recurrence_loose": loose_tol, "shooting": shoot_tol,
                        "dedup": dedup_tol, "rest": rest_tol, "max_lag": max_lag},
                       param=param, extra_initial=int(extras.shape[0]),
                       origins={g: int(Z.shape[0]) for g, Z in groups}, horizon_cap=cap,
                       radii=tuple(float(r) for r in radii) if eq_starts.size else (),
                       n_directions=int(n_directions) if eq_starts.size else 0,
                       equilibrium_pieces=len(getattr(eq_set, "pieces", ()) or ()),
                       equilibrium_stability=study)
    if equilibria_note:
        res.failures.append(equilibria_note)
    out = {str(o): 0 for o in SearchOutcome}
    starts = [(g, z) for g, Z in groups for z in Z]
    n_pert_seen = 0

    def followup(origin: str, outcome: str) -> None:
        nonlocal n_pert_seen
        if origin == "perturbation" and n_pert_seen < len(pert_verdicts):
            res.perturbation_followup.append((pert_verdicts[n_pert_seen], outcome))
            n_pert_seen += 1
    box_size = float(np.max(np.asarray(hi) - np.asarray(lo))) or 1.0
    progress = None
    if not quiet:
        try:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(),
                                transient=True)
            progress.start()
            task = progress.add_task("limit-cycle search", total=len(starts))
        except Exception:  # pragma: no cover
            progress = None
    try:
        for i, (origin, z0) in enumerate(starts):
            if (max_wall_s is not None and time.perf_counter() - t0 > max_wall_s) or _budget_expired():
                out["skipped_wall_time"] += len(starts) - i
                break
            if progress is not None:
                progress.update(task, completed=i,
                                description=f"limit-cycle search: {len(res.cycles)} cycle(s)")
            oc = _follow(flow, z0, horizon, cap, transient_frac=tfrac, vi=vi, rec_tol=rec_tol,
                         loose_tol=loose_tol, max_lag=max_lag, rest_tol=rest_tol, eq_set=eq_set)
            if oc.t_total > horizon * (1 + 1e-12):
                out["extended"] += 1
            followup(origin, oc.kind)
            if oc.kind == "flow_failed":
                out["flow_failed"] += 1
                res.failures.append(f"initial state {i} ({origin}): flow failed: {oc.reason}")
                continue
            if oc.kind == "rest":
                out["rest"] += 1
                continue
            if oc.kind == "undecided" and _status_name(getattr(oc.traj, "status", None)) == SimStatus.WALL_TIME:
                out["cut_wall_time"] += 1       # stopped by the budget: not searched, not undecided
                res.undecided.append({"origin": origin, "initial_state": [float(x) for x in z0],
                                      "simulated_s": float(oc.t_total), "reason": oc.reason,
                                      "final_state": [float(x) for x in oc.final]})
                continue
            if oc.kind == "undecided":
                out["undecided"] += 1
                res.undecided.append({"origin": origin, "initial_state": [float(x) for x in z0],
                                      "simulated_s": float(oc.t_total), "reason": oc.reason,
                                      "final_state": [float(x) for x in oc.final]})
                continue
            traj, rec = oc.traj, oc.rec
            out["recurrent"] += 1
            # guess: the state of largest |v| in the last period
            t = np.asarray(traj.t, dtype=float)
            z = np.asarray(traj.z, dtype=float)
            sel = (t >= rec.t_end - rec.period) & (t <= rec.t_end)
            if not np.any(sel):
                sel = t >= t[-1] - rec.period
            last = z[sel]                    # the last period of the motion
            x0 = pick_phase_point(traj, rec.t_end - rec.period, rec.t_end, vi)
            if x0 is None:
                x0 = last[int(np.argmax(np.abs(last[:, vi])))]
            known = _known_before_shooting(x0, rec.period, res.cycles, max(10 * dedup_tol, rec_tol * 10),
                                           samples=last)
            if known is not None:
                res._hit(known, last)
                out["duplicate"] += 1
                continue
            try:
                orb = shoot(flow, x0, rec.period, tol=shoot_tol, monodromy=monodromy, param=param)
            except (ShootingError, FlowError, np.linalg.LinAlgError) as exc:
                out["shooting_failed"] += 1
                res.failures.append(f"initial state {i} ({origin}): shooting failed: {exc}")
                continue
            out["refined"] += 1
            if float(np.max(orb.max_state - orb.min_state)) < min_size * box_size:
                out["rest"] += 1        # an equilibrium (φ_T(x) = x trivially), not a cycle
                continue
            known = None
            for k, c in enumerate(res.cycles):
                if same_orbit(orb, c, dedup_tol) or same_orbit(c, orb, dedup_tol):
                    known = k
                    break
            if known is not None:
                res._hit(known, orb.samples)
                out["duplicate"] += 1
                continue
            out["new_cycle"] += 1
            res._add_cycle(orb, 1, False, origin)
            if add_mirrors and is_odd_flow(flow) and not orb.symmetric:
                mir = orb.mirror()
                if not any(same_orbit(mir, c, dedup_tol) for c in res.cycles):
                    res._add_cycle(mir, 0, True, origin + " (mirror image)")
    finally:
        if progress is not None:
            progress.stop()
    res.outcomes = out
    res.wall_time_s = time.perf_counter() - t0
    return res


def _known_before_shooting(x0: np.ndarray, period: float, cycles: Sequence[PeriodicOrbit],
                           tol: float, *, samples: np.ndarray | None = None) -> int | None:
    """Index of a known cycle the guess (x0, period) already lies on, else None: saves the
    shooting.  The period must agree within 5 % and either x0 lies within ``tol`` of the cycle's
    samples (relative to its size per state, times √n), or, for a member of a family of cycles,
    the last period of the motion (``samples``, through x0) is a translate of the cycle along its
    family directions within ``tol`` (the family half of the one rule of the same cycle,
    :func:`~workbench.verify.orbits.shooting.on_family`): a start that ends on another member of
    a known family is a hit of that family, not a new shooting."""
    from workbench.verify.orbits.shooting import on_family, point_to_polyline_distance

    x0 = np.asarray(x0, dtype=float)
    for k, c in enumerate(cycles):
        if c.samples is None or abs(c.period - period) > 0.05 * c.period:
            continue
        scale = np.maximum(np.asarray(c.max_abs, dtype=float), 1e-12)
        if point_to_polyline_distance(x0, c.samples, scale=scale) < tol * math.sqrt(c.n):
            return k
    if samples is None:
        return None
    pts = np.vstack([x0[None, :], np.asarray(samples, dtype=float).reshape(-1, x0.size)])
    for k, c in enumerate(cycles):
        if c.isolated or abs(c.period - period) > 0.05 * c.period:
            continue
        if on_family(c, x0, pts, tol):
            return k
    return None
