"""Design charts: the curve in a plane of two design parameters where limit cycling ends.

Pipeline level (uses ``workbench.verify`` and the scenario models; the CLI's ``workbench chart``
is a thin wrapper around :func:`design_chart`). The maths is in
:mod:`workbench.verify.orbits.hybrid_bvp` (the periodic orbit as a multi-segment hybrid BVP, CasADi) and
:mod:`workbench.verify.orbits.fold_curve` (the fold-extended BVP continued in two parameters).

What one chart searches (reported in ``search``): limit cycles are sought by
:func:`workbench.verify.orbits.search.search_cycles` at a few values of the first parameter with the
second at its scenario value (or the middle of the range); every cycle found seeds a
one-parameter BVP continuation in the first parameter to its fold, and the fold is continued in
both parameters until it leaves the box. "No limit cycle" on the shaded side means: none of the
branches found by this search, continued to its fold; other branches (with their own folds) are
not excluded — the optional sweep overlay is the independent check.

For p > 1 friction contacts the hybrid BVP (one contact's stick/slip modes) does not apply; the
chart is then traced by :func:`scan_boundary` (method ``"search-bisection"``): at a grid of values
of the second parameter, the limit-cycle search of ``workbench orbits``
(:func:`workbench.pipeline.find_cycles`, the p-contact flow) classifies a grid of values of the
first parameter as ``cycles`` / ``none`` / ``undecided``, and every change between ``cycles`` and
``none`` along the first parameter is bisected. The boundary is where that search's answer
changes, known to the final bracket's width; it is no fold continuation (a branch the search does
not reach is not seen).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

__all__ = ["DesignChart", "BoundaryScan", "design_chart", "scan_boundary", "compare_with_sweep", "plot_chart",
           "param_label"]

#: The chart methods: the fold continuation (one contact) and the bisected search (p contacts).
METHODS = {"fold-continuation": "hybrid BVP of the cycles continued to their fold, the fold continued in both parameters",
           "search-bisection": "limit-cycle search (find_cycles, the p-contact flow) on a grid of the first parameter "
                               "at each value of the second, every change between cycles and none bisected"}


#: The states of a scanned point: the search found a cycle / found none and decided every start /
#: left a start undecided (or was cut short) / could not run there.
SCAN_STATES = ("cycles", "none", "undecided", "error")
_SIDE = {"cycles": 1.0, "none": -1.0, "undecided": 0.0, "error": 0.0}


@dataclass(frozen=True)
class BoundaryScan:
    """The chart of a p-contact scenario: the search's answer at points of the box, and the
    bisected places where it changes (method ``"search-bisection"``).

    Attributes
    ----------
    param_names
        (first, second) parameter; the scan runs along the first at each value of the second.
    slices
        The values of the second parameter scanned [its units].
    points
        Every point searched: ``(p1, p2, state, n_cycles)`` with ``state`` one of
        ``SCAN_STATES`` (``"cycles"``, ``"none"``, ``"undecided"``, ``"error"``).
    crossings
        ``(p2, a, b, cycle_dir)``: at ``p2`` the search says ``cycles`` at one end of ``[a, b]``
        and ``none`` at the other (``cycle_dir`` +1: cycles at ``b``, −1: at ``a``); the
        boundary lies in ``[a, b]`` (the last bracket of the bisection).
    settings
        What was searched: the grid sizes, the bisection steps and the search's ``n_search``,
        ``seed`` and quick flag.

    Examples
    --------
    >>> scan = BoundaryScan(("comp_scale", "k"), (200.0,), ((0.9, 200.0, "none", 0),
    ...                     (1.1, 200.0, "cycles", 1)), ((200.0, 0.9, 1.1, 1),), {})
    >>> scan.boundary_points().tolist(), float(scan.side(1.05, 200.0))
    ([[1.0, 200.0]], 1.0)
    """

    param_names: tuple[str, str]
    slices: tuple[float, ...]
    points: tuple[tuple[float, float, str, int], ...]
    crossings: tuple[tuple[float, float, float, int], ...]
    settings: Mapping[str, Any]

    def boundary_points(self) -> np.ndarray:
        """(N, 2): the middle of every crossing's bracket and its p2."""
        return np.array([[0.5 * (a + b), y] for y, a, b, _ in self.crossings], float).reshape(-1, 2)

    def curves(self) -> list[np.ndarray]:
        """The crossings joined across neighbouring slices: the k-th crossing (by p1) of a slice
        is joined to the k-th of the next when both slices have as many crossings in the same
        directions; other crossings stay single points. A list of (m, 2) arrays."""
        by = [sorted([c for c in self.crossings if c[0] == y], key=lambda c: c[1]) for y in self.slices]
        out: list[list[list[float]]] = []
        open_: list[list[list[float]]] = []
        prev: list[tuple] = []
        for cs in by:
            if prev and len(cs) == len(prev) and all(a[3] == b[3] for a, b in zip(prev, cs)):
                for k, c in enumerate(cs):
                    open_[k].append([0.5 * (c[1] + c[2]), c[0]])
            else:
                out += open_
                open_ = [[[0.5 * (c[1] + c[2]), c[0]]] for c in cs]
            prev = cs
        out += open_
        return [np.asarray(c, float) for c in out]

    def side(self, p1: Any, p2: Any) -> np.ndarray:
        """+1 where the scan says cycles, −1 none, 0 undecided: the state of the nearest point
        searched on the nearest slice (so a bisected crossing splits at its bracket's middle)."""
        p1, p2 = np.broadcast_arrays(np.asarray(p1, float), np.asarray(p2, float))
        out = np.zeros(p1.shape)
        if not self.points:
            return out
        ys = np.asarray(self.slices, float)
        flat1, flat2, res = p1.ravel(), p2.ravel(), out.ravel()
        rows = {y: sorted((q[0], q[2]) for q in self.points if q[1] == y) for y in self.slices}
        for i in range(flat1.size):
            y = float(ys[int(np.argmin(np.abs(ys - flat2[i])))])
            pts = rows[y]
            if not pts:
                continue
            x = np.asarray([q[0] for q in pts])
            res[i] = _SIDE[pts[int(np.argmin(np.abs(x - flat1[i])))][1]]
        return res.reshape(p1.shape)

    def to_dict(self) -> dict[str, Any]:
        n1, n2 = self.param_names
        return {"slices": {"param": n2, "values": [float(v) for v in self.slices]},
                "points": [{n1: float(a), n2: float(b), "state": st, "n_cycles": int(k)}
                           for a, b, st, k in self.points],
                "crossings": [{n2: float(y), "bracket": [float(a), float(b)], "at": 0.5 * (a + b),
                               "half_width": 0.5 * (b - a), "cycles_at": "upper" if d > 0 else "lower"}
                              for y, a, b, d in self.crossings],
                "settings": dict(self.settings)}


def _classify(out: Mapping[str, Any]) -> str:
    """The state of a point from the search's result dict (:func:`workbench.pipeline.find_cycles`):
    the verdict's rule (``search_reasons``): a cycle is ``cycles``; an undecided, skipped or cut
    start, or a recurrent start whose shooting failed, is ``undecided``; else ``none``."""
    if int(out.get("n_cycles", 0)) > 0:
        return "cycles"
    oc = out.get("outcomes", {})
    if out.get("status") == "incomplete" or any(int(oc.get(k, 0)) for k in (
            "undecided", "skipped_wall_time", "cut_wall_time", "shooting_failed", "flow_failed")):
        return "undecided"
    return "none"


def scan_boundary(sc: Any, base: Mapping[str, float], names: Sequence[str], lo: Sequence[float],
                  hi: Sequence[float], *, grid: tuple[int, int], bisections: int, quick: bool,
                  seed: int = 0, n_search: int | None = None,
                  progress: Callable[[str], None] | None = None) -> tuple[BoundaryScan, list[str], list[str]]:
    """The boundary of the limit-cycle search's answer in the box, for any number of contacts.

    At ``grid[1]`` values of the second parameter (evenly spaced, ends included) the search of
    :func:`workbench.pipeline.find_cycles` runs at ``grid[0]`` values of the first; every
    neighbouring pair with ``cycles`` at one end and ``none`` at the other is bisected
    ``bisections`` times (an ``undecided`` midpoint stops that bisection). Stops when the run's
    wall-time budget is used up.

    Returns
    -------
    tuple
        ``(scan, notes, incomplete_reasons)``: the :class:`BoundaryScan`, notes on points that
        could not be searched, and what the budget (or a search's own wall cap) left undone.

    Examples
    --------
    >>> from workbench.models.scenario import get_scenario
    >>> scan, notes, cut = scan_boundary(get_scenario("two-contact-stage-scenario"), {},
    ...     ("comp_scale", "k"), (0.9, 180.0), (1.2, 220.0), grid=(3, 2), bisections=2,
    ...     quick=True)   # doctest: +SKIP
    """
    from workbench.errors import WorkbenchError
    from workbench.pipeline import find_cycles
    from workbench.verify.budget import expired, used_up_before

    n1, n2 = names
    g1, g2 = int(grid[0]), int(grid[1])
    points: list[tuple[float, float, str, int]] = []
    crossings: list[tuple[float, float, float, int]] = []
    notes: list[str] = []
    cut: list[str] = []
    slices = tuple(float(v) for v in np.linspace(lo[1], hi[1], g2)) if g2 > 1 else (0.5 * (lo[1] + hi[1]),)
    xs = [float(v) for v in np.linspace(lo[0], hi[0], g1)]

    def state(p1: float, p2: float) -> str:
        try:
            out = find_cycles(sc, dict(base) | {n1: p1, n2: p2}, quick=quick, seed=seed, n_search=n_search)
        except (WorkbenchError, ValueError, ArithmeticError) as exc:
            notes.append(f"{n1} = {p1:.6g}, {n2} = {p2:.6g}: {str(exc).splitlines()[0]}")
            points.append((p1, p2, "error", 0))
            return "error"
        st = _classify(out)
        if out.get("status") == "incomplete":
            cut.append(f"search at {n1} = {p1:.6g}, {n2} = {p2:.6g}: {out.get('incomplete_reason')}")
        points.append((p1, p2, st, int(out.get("n_cycles", 0))))
        if progress:
            progress(f"search at {n1} = {p1:.6g}, {n2} = {p2:.6g}: {st} ({int(out.get('n_cycles', 0))} cycle(s))")
        return st

    for j, y in enumerate(slices):
        row: list[tuple[float, str]] = []
        for i, x in enumerate(xs):
            if expired():
                cut.append(used_up_before("the searches", n1, xs[i:]) + f", {n2} = {y:.6g}"
                           + (f" (and {len(slices) - j - 1} later value(s) of {n2})" if j + 1 < len(slices) else ""))
                break
            row.append((x, state(x, y)))
        if cut and expired():
            break
        for (a, sa), (b, sb) in zip(row[:-1], row[1:]):
            if {sa, sb} != {"cycles", "none"}:
                continue
            for _ in range(int(bisections)):
                if expired():
                    cut.append(used_up_before("bisecting", n1, [0.5 * (a + b)]) + f", {n2} = {y:.6g}")
                    break
                m = 0.5 * (a + b)
                sm = state(m, y)
                if sm == sa:
                    a = m
                elif sm == sb:
                    b = m
                else:
                    notes.append(f"bisection at {n2} = {y:.6g} stopped at {n1} = {m:.6g}: the search is {sm} there")
                    break
            crossings.append((y, a, b, 1 if sb == "cycles" else -1))
    settings = {"grid": [g1, g2], "bisections": int(bisections), "n_search": n_search, "seed": int(seed),
                "quick": bool(quick), "search": "find_cycles (workbench orbits)"}
    return BoundaryScan((n1, n2), slices, tuple(points), tuple(crossings), settings), notes, cut


@dataclass
class DesignChart:
    scenario: str
    param_names: tuple[str, str]
    lo: tuple[float, float]
    hi: tuple[float, float]
    curves: list[Any] = field(default_factory=list)      # verify.fold_curve.FoldCurve
    search: dict[str, Any] = field(default_factory=dict)
    sweep: dict[str, Any] | None = None
    wall_time_s: float = 0.0
    incomplete_reasons: list[str] = field(default_factory=list)
    method: str = "fold-continuation"    # a key of METHODS
    scan: BoundaryScan | None = None     # the p-contact chart (method "search-bisection")
    units: tuple[str, str] = ("", "")    # axis labels with units (param_label)

    @property
    def incomplete(self) -> bool:
        """Whether a wall-time limit cut a search or the continuation short: a missing curve (or
        a curve that ends inside the box) then says nothing about cycles."""
        return bool(self.incomplete_reasons)

    @property
    def traced(self) -> bool:
        """Whether a boundary was traced: a fold curve, or a bisected crossing of the scan."""
        return bool(self.curves) or bool(self.scan is not None and self.scan.crossings)

    @property
    def status(self) -> str:
        """``"incomplete"`` (cut short), ``"traced"`` (at least one fold curve, or one crossing of
        the p-contact scan) or ``"no_curve"``."""
        return "incomplete" if self.incomplete else ("traced" if self.traced else "no_curve")

    def reason(self) -> str:
        """One line: why there is no curve or why the chart is incomplete (empty when complete
        with a curve)."""
        if self.incomplete:
            return "chart incomplete: " + "; ".join(self.incomplete_reasons)
        if self.scan is not None:
            if self.scan.crossings:
                return ""
            states = sorted({q[2] for q in self.scan.points})
            return (f"no boundary traced: the search says {' / '.join(states) or 'nothing'} at all "
                    f"{len(self.scan.points)} point(s) searched, no change between cycles and none")
        if not self.curves:
            notes = self.search.get("notes", [])
            n_cyc = sum(int(sd.get("cycles", 0)) for sd in self.search.get("seeds", []))
            if not n_cyc:
                return (f"no fold curve traced: no limit cycle found by the searches at "
                        f"{len(self.search.get('seeds', []))} point(s)")
            return (f"no fold curve traced: {n_cyc} cycle(s) found but none continued to a fold in the box"
                    + (f" ({len(notes)} note(s): --verbose, or search.notes of the JSON)" if notes else ""))
        return ""

    def side(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """+1 where the chart says cycles exist, −1 where none (of the traced branches), 0 when
        no curve was traced. Vectorised over points; the side of the nearest curve segment."""
        if self.scan is not None:
            return self.scan.side(p1, p2)
        p1, p2 = np.broadcast_arrays(np.asarray(p1, float), np.asarray(p2, float))
        out = np.zeros(p1.shape)
        if not self.curves:
            return out
        lo, w = np.asarray(self.lo), np.asarray(self.hi) - np.asarray(self.lo)
        Q = np.stack([(p1.ravel() - lo[0]) / w[0], (p2.ravel() - lo[1]) / w[1]], axis=1)
        best = np.full(Q.shape[0], np.inf)
        sgn = np.zeros(Q.shape[0])
        for c in self.curves:
            P = (c.params() - lo) / w
            S = np.asarray(c.cycle_side, float)
            if len(P) < 2:
                continue
            for k in range(len(P) - 1):
                a, b = P[k], P[k + 1]
                ab = b - a
                L2 = float(ab @ ab) or 1e-300
                t = np.clip(((Q - a) @ ab) / L2, 0.0, 1.0)
                proj = a + t[:, None] * ab
                d = np.linalg.norm(Q - proj, axis=1)
                n = S[k] * (1 - t[:, None]) + S[k + 1] * t[:, None]
                s = np.sign(np.einsum("ij,ij->i", Q - proj, n))
                # beyond the ends of the curve use the normal through the end point
                upd = d < best
                best[upd] = d[upd]
                sgn[upd] = np.where(s[upd] == 0, 1.0, s[upd])
        out = sgn.reshape(p1.shape)
        return out

    def to_dict(self) -> dict[str, Any]:
        d = {"scenario": self.scenario, "status": self.status, "reason": self.reason(),
             "incomplete_reasons": list(self.incomplete_reasons), "params": list(self.param_names),
             "from": list(self.lo), "to": list(self.hi),
             "method": self.method, "method_description": METHODS[self.method],
             "axis_labels": list(self.units),
             "curves": [c.to_dict() for c in self.curves], "search": self.search,
             "wall_time_s": self.wall_time_s}
        if self.scan is not None:
            d["boundary"] = self.scan.to_dict()
        if self.sweep is not None:
            d["sweep_comparison"] = self.sweep
        return d

    def summary(self, verbose: bool = False) -> str:
        """The chart in a few lines; ``verbose`` adds every note of the searches and seeds."""
        lines = [f"{self.scenario}: design chart in ({self.param_names[0]}, {self.param_names[1]}) "
                 f"over [{self.lo[0]:g}, {self.hi[0]:g}] × [{self.lo[1]:g}, {self.hi[1]:g}]"]
        lines.append(f"  method: {self.method} ({METHODS[self.method]})")
        if self.reason():
            lines.append(f"  {self.reason()}")
        if self.scan is not None:
            n1, n2 = self.param_names
            counts = {st: sum(1 for q in self.scan.points if q[2] == st) for st in SCAN_STATES}
            lines.append(f"  {len(self.scan.points)} point(s) searched at {len(self.scan.slices)} value(s) of {n2}: "
                         + ", ".join(f"{k} {v}" for k, v in counts.items() if v))
            for y, a, b, d in self.scan.crossings:
                lines.append(f"    {n2} = {y:.6g}: boundary at {n1} = {0.5 * (a + b):.6g} ± {0.5 * (b - a):.2g} "
                             f"(cycles {'above' if d > 0 else 'below'})")
        if verbose:
            lines += [f"  note: {n}" for n in self.search.get("notes", [])]
        for i, c in enumerate(self.curves):
            P = c.params()
            lines.append(f"  curve {i} ({c.kind}): {len(P)} points, {self.param_names[0]} from {P[:, 0].min():.6g} "
                         f"to {P[:, 0].max():.6g}, {self.param_names[1]} from {P[:, 1].min():.6g} to {P[:, 1].max():.6g}")
            for r in c.stop_reasons:
                lines.append(f"    end: {r}")
            for mc in c.mode_changes:
                lines.append(f"    mode sequence changed at {mc['params']}: {mc['action']}")
        if self.sweep is not None:
            s = self.sweep
            lines.append(f"  sweep: {s['n_cells']} cells, {s['n_differ']} differ from the chart, "
                         f"{s['n_differ_far']} of them farther than one cell from the curve")
        lines.append(f"  wall time {self.wall_time_s:.1f} s")
        return "\n".join(lines)


def _search_box(sc: Any, res: Any, loop: Any) -> tuple[list[float], list[float], list[np.ndarray]]:
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.simulator import simulate

    ext, finals = None, []
    for i in range(len(sc.initial)):
        tr = simulate(loop, initial_state(res, i), sc.t_end)
        m = np.max(np.abs(tr.z), axis=0)
        ext = m if ext is None else np.maximum(ext, m)
        finals.append(np.asarray(tr.final_state, float))
    ext = np.maximum(1.2 * ext, 1e-6)
    return list(-ext), list(ext), finals


def design_chart(scenario: Any, params: Sequence[str], lo: Sequence[float], hi: Sequence[float],
                 overrides: Mapping[str, float] | None = None, *, sweep: str | None = None,
                 quick: bool | None = None, seed: int = 0, seeds: Sequence[float] | None = None,
                 progress: Callable[[str], None] | None = None, settings: Any = None,
                 gains: Any = None, grid: Sequence[int] | None = None, bisections: int | None = None,
                 n_search: int | None = None) -> DesignChart:
    """Trace the fold curves of the scenario's limit cycles in the (params[0], params[1]) box.

    For a scenario with p > 1 friction contacts the fold continuation (the hybrid BVP of
    :mod:`workbench.verify.orbits.hybrid_bvp`, written for one contact's modes and guards) does
    not apply: the chart is then the bisected boundary of the limit-cycle search
    (:func:`scan_boundary`, method ``"search-bisection"``) with ``grid`` = (values of the first,
    values of the second parameter; default (5, 3) quick, (9, 5) otherwise), ``bisections``
    steps per crossing (default 3 quick, 5 otherwise) and ``n_search`` starts per search (the
    default of :func:`workbench.pipeline.find_cycles`). ``seeds`` and ``settings`` are those of
    the fold continuation and are not used there.

    ``seeds``: values of the first parameter where cycles are sought first (then a few inside the
    box, the scenario's value and just outside the box). ``gains``: a gain-set JSON file or
    GainSet whose gains replace the scenario's (:func:`workbench.pipeline.with_gain_set`; its
    recorded design parameters apply unless charted or overridden). Raises ``ValueError`` (one
    line naming the option) for bad names or ranges, and an ``InputError`` for a scenario with
    bad ``grid`` / ``bisections`` / ``n_search`` values.

    Examples
    --------
    >>> chart = design_chart("two-contact-stage-scenario", ("comp_scale", "k"), (0.9, 180.0),
    ...                      (1.2, 220.0), quick=True, grid=(3, 2), bisections=2)  # doctest: +SKIP
    >>> chart.method, chart.status                                                  # doctest: +SKIP
    ('search-bisection', 'traced')
    """
    from workbench.errors import InputError
    from workbench.pipeline import _as_scenario, quick_mode
    from workbench.verify.simulation.assemble import one_contact_loop
    from workbench.verify.orbits.fold_curve import ChartSettings, fold_curve, seed_fold
    from workbench.verify.orbits.hybrid_bvp import HybridBVPError
    from workbench.verify.orbits.shooting import ClosedLoopFlow
    from workbench.verify.orbits.search import search_cycles
    from workbench.verify.budget import expired as _budget_expired, used_up as _used_up, used_up_before

    t0 = time.perf_counter()
    sc = _as_scenario(scenario)
    quick = quick_mode() if quick is None else quick
    base = dict(overrides or {})
    if gains is not None:
        from workbench.pipeline import with_gain_set

        sc, _, design = with_gain_set(sc, gains)
        base = {k: v for k, v in design.items() if k not in params} | base
    if len(params) != 2 or len(lo) != 2 or len(hi) != 2:
        raise ValueError("--params/--from/--to: give exactly two comma-separated values each")
    n1, n2 = (str(p) for p in params)
    for n in (n1, n2):
        if n not in sc.names():
            raise ValueError(f"--params: {n!r} is not a design or plant parameter of {sc.name} "
                             f"(design parameters: {', '.join(sorted(sc.design))})")
    if n1 == n2:
        raise ValueError(f"--params: the two parameters must differ, got {n1!r} twice")
    lo = tuple(float(v) for v in lo)
    hi = tuple(float(v) for v in hi)
    for j in range(2):
        if not (math.isfinite(lo[j]) and math.isfinite(hi[j]) and lo[j] < hi[j]):
            raise ValueError(f"--from/--to: expected finite ranges with from < to, got "
                             f"{params[j]} in [{lo[j]}, {hi[j]}]")
    sc.resolve(base | {n1: lo[0], n2: lo[1]})
    sc.resolve(base | {n1: hi[0], n2: hi[1]})
    if sc.contacts > 1:
        return _scan_chart(sc, base, (n1, n2), lo, hi, quick=quick, seed=seed, progress=progress,
                           grid=grid, bisections=bisections, n_search=n_search, sweep=sweep, t0=t0)
    if grid is not None or bisections is not None or n_search is not None:
        raise InputError("--grid (grid, bisections, n_search): options of the p-contact chart (search-bisection); "
                         f"{sc.name} has one friction contact and is charted by fold continuation")

    def loop_of(p: np.ndarray) -> Any:
        return one_contact_loop(sc.resolve(base | {n1: float(p[0]), n2: float(p[1])}), "chart")

    # quick mode (CI, notebooks): coarser steps along the curve, same corrector tolerances
    s = settings or (ChartSettings(ds=0.08, ds_max=0.15) if quick else ChartSettings())
    default2 = sc.design.get(n2, sc.plant.params.get(n2))
    p2 = float(default2) if default2 is not None and lo[1] <= default2 <= hi[1] else 0.5 * (lo[1] + hi[1])
    w1 = hi[0] - lo[0]
    default1 = sc.design.get(n1, sc.plant.params.get(n1))
    # first the given seeds, then inside the box, then the scenario's value and just outside
    cands = [float(v) for v in (seeds or ())] + list(np.linspace(lo[0], hi[0], 3 if quick else 5))
    if default1 is not None:
        cands.append(float(default1))
    cands += [lo[0] - 0.5 * w1, hi[0] + 0.5 * w1]
    cands = list(dict.fromkeys(cands))
    notes: list[str] = []
    searched: list[dict] = []
    chart = DesignChart(sc.name, (n1, n2), lo, hi, units=(param_label(sc, n1), param_label(sc, n2)))
    seed_info = None
    for k, p1 in enumerate(cands):
        if _budget_expired():
            chart.incomplete_reasons.append(used_up_before("the searches", n1, cands[k:]))
            break
        try:
            res = sc.resolve(base | {n1: p1, n2: p2})
            loop = one_contact_loop(res, "chart")
        except ValueError as exc:
            notes.append(f"{n1} = {p1:g}: {exc}")
            continue
        blo, bhi, finals = _search_box(sc, res, loop)
        horizon = min(float(sc.t_end), 60.0)
        found = search_cycles(ClosedLoopFlow(loop), (blo, bhi), n_initial=4 if quick else 8,
                              horizon=horizon, seed=seed, extra_initial=finals)
        searched.append({n1: p1, n2: p2, "box": [blo, bhi], "horizon": horizon,
                         "cycles": len(found.cycles), "status": found.status})
        if found.incomplete:
            chart.incomplete_reasons.append(f"search at {n1} = {p1:.6g}: {found.incomplete_reason}")
        if progress:
            progress(f"search at {n1} = {p1:.6g}, {n2} = {p2:.6g}: {len(found.cycles)} cycle(s)")
        for orb in found.cycles:
            blo1, bhi1 = min(lo[0], p1), max(hi[0], p1)
            try:
                info = seed_fold(loop_of, orb.point, orb.period, [p1, p2], [blo1, lo[1]],
                                 [bhi1, hi[1]], s, progress=progress)
            except Exception as exc:  # noqa: BLE001 - recorded
                notes.append(f"cycle at {n1} = {p1:g} (period {orb.period:.4g}): {str(exc).splitlines()[0]}")
                if _budget_expired():
                    chart.incomplete_reasons.append(
                        _used_up() + f"while seeking the fold of the cycle at {n1} = {p1:.6g}")
                    break
                continue
            notes += info["log"]
            if np.all(info["p"] >= np.asarray(lo)) and np.all(info["p"] <= np.asarray(hi)):
                seed_info = info
                break
            notes.append(f"cycle at {n1} = {p1:g}: its fold at {[float(v) for v in info['p']]} lies outside the box")
        if seed_info is not None:
            break
    if seed_info is not None:
        prob = seed_info["prob"]
        prob.lo, prob.hi = np.asarray(lo, float), np.asarray(hi, float)
        prob.width = prob.hi - prob.lo
        curve = fold_curve(loop_of, seed_info, (n1, n2), s, progress=progress)
        chart.curves.append(curve)
        chart.incomplete_reasons += [f"fold curve, {r}" for r in curve.stop_reasons if "wall_time" in r]
    elif not notes and not chart.incomplete_reasons:
        notes.append("no limit cycle found by the searches")
    chart.search = {"seeds": searched, "notes": notes, "settings": s.to_dict(),
                    "what": "cycles sought by search_cycles at the listed points, each continued as a "
                            "hybrid BVP in the first parameter to its fold, the fold continued in both"}
    if sweep is not None:
        chart.sweep = compare_with_sweep(chart, sweep)
    chart.wall_time_s = time.perf_counter() - t0
    return chart


def param_label(sc: Any, name: str) -> str:
    """An axis label with the parameter's unit: the plant's ``units`` entry, ``[1]`` for the
    dimensionless compensation scale, else ``"(units of the model)"``.

    Examples
    --------
    >>> from workbench.models.scenario import get_scenario
    >>> sc = get_scenario("two-contact-stage-scenario")
    >>> param_label(sc, "k"), param_label(sc, "comp_scale")
    ('k [N/m]', 'comp_scale [1]')
    """
    unit = dict(sc.plant.units).get(name)
    if unit is None and name == "comp_scale":
        unit = "1"
    return f"{name} [{unit}]" if unit else f"{name} (units of the model)"


def _scan_chart(sc: Any, base: dict, names: tuple[str, str], lo: tuple[float, float],
                hi: tuple[float, float], *, quick: bool, seed: int, progress: Any, grid: Any,
                bisections: Any, n_search: Any, sweep: str | None, t0: float) -> DesignChart:
    """The chart of a p-contact scenario by :func:`scan_boundary` (see :func:`design_chart`)."""
    from workbench.errors import InputError
    from workbench.models.validate import check_limits

    g = tuple(grid) if grid is not None else ((5, 3) if quick else (9, 5))
    if len(g) != 2 or not all(isinstance(v, (int, np.integer)) and 2 <= v <= 101 for v in g):
        raise InputError(f"--grid: expected two integers in [2, 101] (values of each parameter), got {grid!r}")
    nb = (3 if quick else 5) if bisections is None else bisections
    if not isinstance(nb, (int, np.integer)) or not 0 <= nb <= 30:
        raise InputError(f"bisections: expected an integer in [0, 30], got {bisections!r}")
    check_limits(seed=seed, n_search=n_search)
    scan, notes, cut = scan_boundary(sc, base, names, lo, hi, grid=(int(g[0]), int(g[1])), bisections=int(nb),
                                     quick=quick, seed=seed, n_search=n_search, progress=progress)
    chart = DesignChart(sc.name, names, lo, hi, method="search-bisection", scan=scan,
                        units=(param_label(sc, names[0]), param_label(sc, names[1])))
    chart.incomplete_reasons += cut
    chart.search = {"notes": notes, "settings": dict(scan.settings), "contacts": int(sc.contacts),
                    "what": f"{sc.contacts} friction contacts: " + METHODS["search-bisection"]
                            + "; the boundary is where that search's answer changes (bracket half-width "
                              "in boundary.crossings), not a fold continuation: cycles the search does not "
                              "reach are not seen"}
    if sweep is not None:
        chart.sweep = compare_with_sweep(chart, sweep)
    chart.wall_time_s = time.perf_counter() - t0
    return chart


def check_sweep_file(path: str, names: Sequence[str]) -> Any:
    """The table of a sweep's Parquet file that holds the columns ``names`` and ``verdict``;
    a missing, unreadable or unrelated file is a one-line :class:`~workbench.errors.SweepError`
    (checked before a chart is computed)."""
    import pathlib

    from workbench.errors import SweepError
    from workbench.sweep import read_results

    if not pathlib.Path(path).is_file():
        raise SweepError(f"--sweep: {path!r} is not a file")
    table, _meta = read_results(path)
    cols = table.column_names
    for n in (*names, "verdict"):
        if n not in cols:
            raise SweepError(f"--sweep: {path!r} has no column {n!r} (columns: {', '.join(cols)})")
    return table


def compare_with_sweep(chart: DesignChart, path: str) -> dict[str, Any]:
    """Compare the chart with a grid sweep (Parquet of ``workbench sweep``): a cell's verdict
    'fail' (cycles) against the chart's side. A differing cell is 'near' when a curve passes
    within one grid cell of it (|Δp₁| ≤ Δ₁ and |Δp₂| ≤ Δ₂)."""
    n1, n2 = chart.param_names
    table = check_sweep_file(path, (n1, n2))
    x = np.asarray(table.column(n1).to_numpy(), float)
    y = np.asarray(table.column(n2).to_numpy(), float)
    verdict = [str(v) for v in table.column("verdict").to_pylist()]
    ux, uy = np.unique(x), np.unique(y)
    dx = float(np.min(np.diff(ux))) if ux.size > 1 else chart.hi[0] - chart.lo[0]
    dy = float(np.min(np.diff(uy))) if uy.size > 1 else chart.hi[1] - chart.lo[1]
    side = chart.side(x, y)
    polylines = [c.params() for c in chart.curves] + (chart.scan.curves() if chart.scan is not None else [])
    P = np.vstack(polylines) if polylines else np.zeros((0, 2))
    # densify the curve so that "within one cell" is tested against the polyline
    dense = []
    for Q in polylines:
        for a, b in zip(Q[:-1], Q[1:]):
            dense.append(a + np.linspace(0, 1, 20)[:, None] * (b - a))
    Dn = np.vstack(dense) if dense else P
    differ, far = [], []
    for i in range(x.size):
        if verdict[i] not in ("pass", "fail"):
            continue
        cyc = verdict[i] == "fail"
        if side[i] == 0 or cyc == (side[i] > 0):
            continue
        near = bool(Dn.size) and bool(np.any((np.abs(Dn[:, 0] - x[i]) <= dx * (1 + 1e-9))
                                           & (np.abs(Dn[:, 1] - y[i]) <= dy * (1 + 1e-9))))
        rec = {n1: float(x[i]), n2: float(y[i]), "sweep_verdict": verdict[i], "chart_cycles": bool(side[i] > 0)}
        differ.append(rec)
        if not near:
            far.append(rec)
    return {"path": str(path), "n_cells": int(x.size), "grid": [int(ux.size), int(uy.size)],
            "cell": [dx, dy], "n_differ": len(differ), "n_differ_far": len(far),
            "differ": differ, "differ_far": far, "cells": {"x": x.tolist(), "y": y.tolist(), "verdict": verdict}}


def plot_chart(chart: DesignChart, path: Any, *, title: str | None = None,
               overlays: Sequence[tuple[str, np.ndarray, np.ndarray]] = ()) -> Any:
    """The chart in the house style: fold curves (red), the side without limit cycles of the traced
    branches shaded, mode-sequence changes marked, an optional sweep map and extra curves
    (``overlays``: (label, x, y), e.g. a Routh–Hurwitz limit)."""
    from workbench import style

    fig, axes = style.new_figure(width=6.4, height=4.6)
    ax = axes[0, 0]
    n1, n2 = chart.param_names
    gx = np.linspace(chart.lo[0], chart.hi[0], 240)
    gy = np.linspace(chart.lo[1], chart.hi[1], 240)
    GX, GY = np.meshgrid(gx, gy)
    if chart.traced:
        S = chart.side(GX, GY)
        ax.contourf(GX, GY, (S < 0).astype(float), levels=[0.5, 1.5], colors=["tab:green"], alpha=0.18)
        ax.plot([], [], color="tab:green", alpha=0.3, lw=8,
                label="no limit cycle (traced branches)" if chart.scan is None else "no cycle found by the search")
    if chart.sweep is not None:
        cells = chart.sweep["cells"]
        cx, cy, cv = np.asarray(cells["x"]), np.asarray(cells["y"]), np.asarray(cells["verdict"])
        for v, mk, col, lab in (("fail", "x", "tab:gray", "sweep: cycle found"),
                                ("pass", ".", "tab:blue", "sweep: none found")):
            sel = cv == v
            if np.any(sel):
                ax.scatter(cx[sel], cy[sel], marker=mk, s=10, color=col, lw=0.7, label=lab)
    for i, c in enumerate(chart.curves):
        P = c.params()
        ax.plot(P[:, 0], P[:, 1], color=style.BIFURCATION_MARKERS["fold"]["color"], lw=1.8,
                label="fold of cycles" if i == 0 else None)
        for mc in c.mode_changes:
            ax.plot(mc["params"][0], mc["params"][1], **style.BIFURCATION_MARKERS["discontinuous"],
                    ms=9, ls="none", label="mode sequence change")
    if chart.scan is not None:
        marks = {"cycles": ("x", "tab:red", "search: cycle found"), "none": (".", "tab:green", "search: none found"),
                 "undecided": ("^", "tab:orange", "search: undecided"), "error": ("s", "k", "search: not run")}
        for st, (mk, col, lab) in marks.items():
            pts = np.asarray([(q[0], q[1]) for q in chart.scan.points if q[2] == st], float).reshape(-1, 2)
            if len(pts):
                ax.scatter(pts[:, 0], pts[:, 1], marker=mk, s=14, color=col, lw=0.8, label=lab, zorder=3,
                           clip_on=False)
        for i, Q in enumerate(chart.scan.curves()):
            ax.plot(Q[:, 0], Q[:, 1], color=style.BIFURCATION_MARKERS["fold"]["color"], lw=1.8, marker="|",
                    ms=10, label="boundary (bisected search)" if i == 0 else None)
        B = chart.scan.crossings
        if B:
            ax.errorbar([0.5 * (a + b) for _, a, b, _ in B], [y for y, *_ in B],
                        xerr=[0.5 * (b - a) for _, a, b, _ in B], fmt="none", ecolor="k", lw=0.8, capsize=3)
    for label, x, y in overlays:
        ax.plot(x, y, color="k", lw=1.0, ls=":", label=label)
    if chart.reason():     # no curve, or cut short: say so on the figure (an empty plot is no answer)
        import textwrap

        ax.text(0.5, 0.5, textwrap.fill(chart.reason(), 60), transform=ax.transAxes, ha="center",
                va="center", fontsize=8, color="tab:red",
                bbox={"facecolor": "white", "edgecolor": "tab:red", "alpha": 0.9})
    ax.set_xlim(chart.lo[0], chart.hi[0])
    ax.set_ylim(chart.lo[1], chart.hi[1])
    ax.set_xlabel(chart.units[0] or f"{n1} (units of the model)")
    ax.set_ylabel(chart.units[1] or f"{n2} (units of the model)")
    ax.set_title(title or f"{chart.scenario}: design chart ({chart.method})")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    return style.save(fig, path)
