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
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

__all__ = ["DesignChart", "design_chart", "compare_with_sweep", "plot_chart"]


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

    @property
    def incomplete(self) -> bool:
        """Whether a wall-time limit cut a search or the continuation short: a missing curve (or
        a curve that ends inside the box) then says nothing about cycles."""
        return bool(self.incomplete_reasons)

    @property
    def status(self) -> str:
        """``"incomplete"`` (cut short), ``"traced"`` (at least one fold curve) or ``"no_curve"``."""
        return "incomplete" if self.incomplete else ("traced" if self.curves else "no_curve")

    def reason(self) -> str:
        """One line: why there is no curve or why the chart is incomplete (empty when complete
        with a curve)."""
        if self.incomplete:
            return "chart incomplete: " + "; ".join(self.incomplete_reasons)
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
             "curves": [c.to_dict() for c in self.curves], "search": self.search,
             "wall_time_s": self.wall_time_s}
        if self.sweep is not None:
            d["sweep_comparison"] = self.sweep
        return d

    def summary(self, verbose: bool = False) -> str:
        """The chart in a few lines; ``verbose`` adds every note of the searches and seeds."""
        lines = [f"{self.scenario}: design chart in ({self.param_names[0]}, {self.param_names[1]}) "
                 f"over [{self.lo[0]:g}, {self.hi[0]:g}] × [{self.lo[1]:g}, {self.hi[1]:g}]"]
        if self.reason():
            lines.append(f"  {self.reason()}")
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
                 gains: Any = None) -> DesignChart:
    """Trace the fold curves of the scenario's limit cycles in the (params[0], params[1]) box.

    ``seeds``: values of the first parameter where cycles are sought first (then a few inside the
    box, the scenario's value and just outside the box). ``gains``: a gain-set JSON file or
    GainSet whose gains replace the scenario's (:func:`workbench.pipeline.with_gain_set`; its
    recorded design parameters apply unless charted or overridden). Raises ``ValueError`` (one
    line naming the option) for bad names or ranges, and an ``InputError`` for a scenario with
    p > 1 friction contacts: the fold continuation (:mod:`workbench.verify.orbits.hybrid_bvp`) is
    written for the modes and guards of one contact; a grid sweep and its map cover p contacts.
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
    if sc.contacts > 1:
        raise InputError(f"scenario: {sc.name} has {sc.contacts} friction contacts; the chart's fold curve is "
                         "the hybrid BVP of one contact's stick/slip modes (for p contacts: sweep --grid "
                         "over both parameters, then map)")
    lo = tuple(float(v) for v in lo)
    hi = tuple(float(v) for v in hi)
    for j in range(2):
        if not (math.isfinite(lo[j]) and math.isfinite(hi[j]) and lo[j] < hi[j]):
            raise ValueError(f"--from/--to: expected finite ranges with from < to, got "
                             f"{params[j]} in [{lo[j]}, {hi[j]}]")
    sc.resolve(base | {n1: lo[0], n2: lo[1]})
    sc.resolve(base | {n1: hi[0], n2: hi[1]})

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
    chart = DesignChart(sc.name, (n1, n2), lo, hi)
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
    P = np.vstack([c.params() for c in chart.curves]) if chart.curves else np.zeros((0, 2))
    # densify the curve so that "within one cell" is tested against the polyline
    dense = []
    for c in chart.curves:
        Q = c.params()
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
    if chart.curves:
        S = chart.side(GX, GY)
        ax.contourf(GX, GY, (S < 0).astype(float), levels=[0.5, 1.5], colors=["tab:green"], alpha=0.18)
        ax.plot([], [], color="tab:green", alpha=0.3, lw=8, label="no limit cycle (traced branches)")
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
    for label, x, y in overlays:
        ax.plot(x, y, color="k", lw=1.0, ls=":", label=label)
    if chart.reason():     # no curve, or cut short: say so on the figure (an empty plot is no answer)
        import textwrap

        ax.text(0.5, 0.5, textwrap.fill(chart.reason(), 60), transform=ax.transAxes, ha="center",
                va="center", fontsize=8, color="tab:red",
                bbox={"facecolor": "white", "edgecolor": "tab:red", "alpha": 0.9})
    ax.set_xlim(chart.lo[0], chart.hi[0])
    ax.set_ylim(chart.lo[1], chart.hi[1])
    ax.set_xlabel(n1)
    ax.set_ylabel(n2)
    ax.set_title(title or f"{chart.scenario}: design chart")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    return style.save(fig, path)
