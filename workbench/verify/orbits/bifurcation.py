"""Bifurcation diagrams of periodic orbits: data types, JSON export and a thesis-style plot.

A :class:`BifurcationDiagram` holds the branches of periodic orbits computed by
:mod:`workbench.verify.orbits.continuation` against one design parameter, and the bifurcation points
located on them (SPEC §5, "Bifurcations of periodic orbits"). JSON layout (``to_dict``)::

    {"param_name": ..., "param_range": [a, b],
     "branches": [{"id", "kind", "mirror_of", "stop_reasons", "points": [
          {"param", "period", "amplitude", "max_abs", "min_state", "max_state",
           "floquet": [[re, im], ...], "stable", "stick_phases", "symmetric"}, ...]}, ...],
     "bifurcations": [{"type", "param", "branch", "period", "amplitude", "floquet",
                       "tolerance", "details", "switched_to"}, ...],
     "equilibrium_stability": [{"param", ...}, ...], "settings": {...}}

The plot follows the thesis: the parameter on the abscissa, max of the first state on the
ordinate, stable orbits solid, unstable dashed, bifurcation points marked by type.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from workbench.io import complex_pairs, from_complex_pairs, to_jsonable

__all__ = ["BranchPoint", "Branch", "BifurcationPoint", "BifurcationDiagram", "plot_diagram",
           "BIFURCATION_TYPES"]

#: the classification vocabulary (SPEC §5)
BIFURCATION_TYPES = (
    "fold",                # multiplier +1 with a turning point in the parameter
    "period_doubling",     # multiplier −1
    "neimark_sacker",      # complex pair crosses the unit circle
    "symmetry_breaking",   # +1 on a symmetric orbit without a turning point (half map at −1)
    "branch_point",        # +1 without a turning point on a non-symmetric branch
    "discontinuous",       # event structure changes (stick/slide phase appears or vanishes)
    "stability_change",    # stability changed but no smooth test function located it
)


@dataclass
class BranchPoint:
    param: float
    period: float
    point: np.ndarray
    multipliers: np.ndarray
    stable: bool
    max_abs: np.ndarray
    min_state: np.ndarray
    max_state: np.ndarray
    stick_phases: int
    symmetric: bool
    trivial_error: float = float("nan")
    half_multipliers: np.ndarray | None = None
    signature: tuple = ()
    tangent_param: float = float("nan")
    family_dimension: int = 0      # > 0: a member of a family of cycles (its multipliers 1 are not deciding)
    family_directions: np.ndarray | None = None

    @property
    def amplitude(self) -> float:
        """max |z₀| over the orbit; for a member of a family of cycles the member-independent size
        (:func:`~workbench.verify.orbits.shooting.family_amplitude`)."""
        if not self.family_dimension or self.family_directions is None:
            return float(self.max_abs[0])
        from workbench.verify.orbits.shooting import family_amplitude   # (the orbits' rule)

        return family_amplitude(self.max_abs, self.min_state, self.max_state, self.family_directions)

    def mirrored(self) -> "BranchPoint":
        return BranchPoint(self.param, self.period, -self.point, self.multipliers, self.stable,
                           self.max_abs, -self.max_state, -self.min_state, self.stick_phases,
                           self.symmetric, self.trivial_error, self.half_multipliers,
                           self.signature, self.tangent_param, self.family_dimension,
                           None if self.family_directions is None else -self.family_directions)

    def to_dict(self) -> dict:
        d = {
            "param": float(self.param),
            "period": float(self.period),
            "amplitude": self.amplitude,
            "max_x1": float(self.max_state[0]),
            "max_abs": [float(v) for v in self.max_abs],
            "min_state": [float(v) for v in self.min_state],
            "max_state": [float(v) for v in self.max_state],
            "point": [float(v) for v in self.point],
            "floquet": complex_pairs(self.multipliers),
            "stable": bool(self.stable),
            "stick_phases": int(self.stick_phases),
            "symmetric": bool(self.symmetric),
            "trivial_error": float(self.trivial_error),
        }
        if self.half_multipliers is not None:
            d["half_period_multipliers"] = complex_pairs(self.half_multipliers)
        if self.family_dimension:
            d["family_dimension"] = int(self.family_dimension)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "BranchPoint":
        hm = d.get("half_period_multipliers")
        return cls(float(d["param"]), float(d["period"]), np.asarray(d.get("point", []), float),
                   from_complex_pairs(d.get("floquet", [])), bool(d["stable"]),
                   np.asarray(d["max_abs"], float), np.asarray(d.get("min_state", [-v for v in d["max_abs"]]), float),
                   np.asarray(d.get("max_state", d["max_abs"]), float), int(d.get("stick_phases", 0)),
                   bool(d.get("symmetric", False)), float(d.get("trivial_error", float("nan"))),
                   None if hm is None else from_complex_pairs(hm),
                   family_dimension=int(d.get("family_dimension", 0)))


@dataclass
class Branch:
    """One branch of periodic orbits, points ordered along the arclength."""

    id: int
    kind: str                      # 'symmetric' | 'asymmetric' | 'periodic'
    points: list[BranchPoint] = field(default_factory=list)
    stop_reasons: dict = field(default_factory=dict)
    mirror_of: int | None = None
    origin: str = ""               # e.g. 'start orbit at r=5' or 'switched at symmetry_breaking r=...'
    meta: dict = field(default_factory=dict)

    @property
    def params(self) -> np.ndarray:
        return np.array([p.param for p in self.points])

    @property
    def param_span(self) -> tuple[float, float]:
        ps = self.params
        return (float(ps.min()), float(ps.max())) if ps.size else (float("nan"), float("nan"))

    def mirrored(self, new_id: int) -> "Branch":
        return Branch(new_id, self.kind, [p.mirrored() for p in self.points], dict(self.stop_reasons),
                      mirror_of=self.id, origin=f"mirror image (z → −z) of branch {self.id}",
                      meta=dict(self.meta))

    def to_dict(self) -> dict:
        return {"id": self.id, "kind": self.kind, "mirror_of": self.mirror_of, "origin": self.origin,
                "stop_reasons": dict(self.stop_reasons), "meta": to_jsonable(self.meta),
                "param_span": list(self.param_span),
                "points": [p.to_dict() for p in self.points]}

    @classmethod
    def from_dict(cls, d: dict) -> "Branch":
        return cls(int(d["id"]), str(d["kind"]), [BranchPoint.from_dict(p) for p in d["points"]],
                   dict(d.get("stop_reasons", {})), d.get("mirror_of"), str(d.get("origin", "")),
                   dict(d.get("meta", {})))


@dataclass
class BifurcationPoint:
    type: str
    param: float
    branch: int
    period: float = float("nan")
    amplitude: float = float("nan")
    point: np.ndarray | None = None
    multipliers: np.ndarray | None = None
    tolerance: float = float("nan")
    details: dict = field(default_factory=dict)
    switched_to: list[int] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"type": self.type, "param": float(self.param), "branch": int(self.branch),
                "period": float(self.period), "amplitude": float(self.amplitude),
                "point": None if self.point is None else [float(v) for v in self.point],
                "floquet": None if self.multipliers is None else complex_pairs(self.multipliers),
                "tolerance": float(self.tolerance), "details": to_jsonable(self.details),
                "switched_to": list(self.switched_to)}

    @classmethod
    def from_dict(cls, d: dict) -> "BifurcationPoint":
        return cls(str(d["type"]), float(d["param"]), int(d["branch"]), float(d.get("period", np.nan)),
                   float(d.get("amplitude", np.nan)),
                   None if d.get("point") is None else np.asarray(d["point"], float),
                   None if d.get("floquet") is None else from_complex_pairs(d["floquet"]),
                   float(d.get("tolerance", np.nan)), dict(d.get("details", {})),
                   list(d.get("switched_to", [])))


@dataclass
class BifurcationDiagram:
    param_name: str
    param_range: tuple[float, float]
    branches: list[Branch] = field(default_factory=list)
    bifurcations: list[BifurcationPoint] = field(default_factory=list)
    equilibrium_stability: list[dict] = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    wall_time_s: float = float("nan")
    notes: list[str] = field(default_factory=list)
    incomplete_reasons: list[str] = field(default_factory=list)

    @property
    def incomplete(self) -> bool:
        """Whether the computation was cut short (a wall-time limit stopped a search, a branch or
        the branch switching): branches may be missing or end early, so the parameter ranges
        without a branch are *not searched*, not cycle-free."""
        return bool(self.incomplete_reasons)

    @property
    def status(self) -> str:
        """``"complete"`` or ``"incomplete"``."""
        return "incomplete" if self.incomplete else "complete"

    def branch(self, bid: int) -> Branch:
        for b in self.branches:
            if b.id == bid:
                return b
        raise KeyError(bid)

    def of_type(self, kind: str) -> list[BifurcationPoint]:
        return [b for b in self.bifurcations if b.type == kind]

    def cycle_param_intervals(self) -> list[tuple[float, float]]:
        """Union of the parameter spans of all branches (where some limit cycle was found)."""
        spans = sorted(b.param_span for b in self.branches if b.points)
        out: list[list[float]] = []
        for a, b in spans:
            if out and a <= out[-1][1]:
                out[-1][1] = max(out[-1][1], b)
            else:
                out.append([a, b])
        return [(a, b) for a, b in out]

    def to_dict(self) -> dict:
        return {"param_name": self.param_name, "param_range": [float(v) for v in self.param_range],
                "status": self.status, "incomplete_reasons": list(self.incomplete_reasons),
                "branches": [b.to_dict() for b in self.branches],
                "bifurcations": [b.to_dict() for b in self.bifurcations],
                "cycle_param_intervals": [list(iv) for iv in self.cycle_param_intervals()],
                "equilibrium_stability": to_jsonable(self.equilibrium_stability),
                "settings": to_jsonable(self.settings), "wall_time_s": float(self.wall_time_s),
                "notes": list(self.notes)}

    def to_json(self, path: str | Path | None = None, **kw) -> str:
        text = json.dumps(self.to_dict(), indent=kw.pop("indent", 2), **kw)
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_dict(cls, d: dict) -> "BifurcationDiagram":
        return cls(str(d["param_name"]), tuple(d["param_range"]),
                   [Branch.from_dict(b) for b in d.get("branches", [])],
                   [BifurcationPoint.from_dict(b) for b in d.get("bifurcations", [])],
                   list(d.get("equilibrium_stability", [])), dict(d.get("settings", {})),
                   float(d.get("wall_time_s", np.nan)), list(d.get("notes", [])),
                   list(d.get("incomplete_reasons", [])))

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> "BifurcationDiagram":
        p = Path(str(text_or_path))
        text = p.read_text() if p.exists() else str(text_or_path)
        return cls.from_dict(json.loads(text))

    def plot(self, path: str | Path | None = None, **kw):
        return plot_diagram(self, path, **kw)

    def summary(self) -> str:
        lines = [f"bifurcation diagram in {self.param_name} ∈ [{self.param_range[0]:g}, {self.param_range[1]:g}]"
                 + (": INCOMPLETE (cut short; ranges without a branch were not fully searched)" if self.incomplete else "")]
        lines += [f"  incomplete: {r}" for r in self.incomplete_reasons]
        for b in self.branches:
            lo, hi = b.param_span
            ns = sum(p.stable for p in b.points)
            lines.append(f"  branch {b.id} ({b.kind}{'' if b.mirror_of is None else f', mirror of {b.mirror_of}'}):"
                         f" {len(b.points)} points, {self.param_name} ∈ [{lo:.6g}, {hi:.6g}], {ns} stable;"
                         f" stops: {b.stop_reasons}")
            fam = b.meta.get("family") or {}
            if fam.get("dimension"):
                lines.append(f"    a family of cycles (dimension {fam['dimension']}), continued by {fam['member']};"
                             f" its multipliers 1 do not count for stability or bifurcations")
        for bp in self.bifurcations:
            lines.append(f"  {bp.type} at {self.param_name} = {bp.param:.8g} (branch {bp.branch},"
                         f" T = {bp.period:.6g}, amp = {bp.amplitude:.6g}, ±{bp.tolerance:.1e})")
        return "\n".join(lines)


_MARKERS = {"fold": ("o", "tab:red"), "period_doubling": ("s", "tab:purple"),
            "neimark_sacker": ("D", "tab:brown"), "symmetry_breaking": ("^", "tab:green"),
            "branch_point": ("v", "tab:olive"), "discontinuous": ("X", "black"),
            "stability_change": ("*", "tab:gray")}
_COLORS = {"symmetric": "tab:blue", "asymmetric": "tab:orange", "periodic": "tab:blue"}
#: branch colours: distinct from each other and from the bifurcation markers above
_BRANCH_COLORS = ("tab:blue", "tab:orange", "tab:cyan", "tab:pink", "navy", "darkgoldenrod", "teal", "indigo")


def plot_diagram(diagram: BifurcationDiagram, path: str | Path | None = None, *,
                 y: str | int = "max_x1", ax=None, title: str | None = None,
                 state_label: str | None = None, param_label: str | None = None, dpi: int = 150,
                 figsize=(8.2, 4.5)):
    """Thesis-style plot: stable solid, unstable dashed, bifurcations marked by type; every
    branch in its own colour, named in the legend, which sits outside the axes (never over the
    data).

    ``y``: 'max_x1' (max of the first state; the thesis's ordinate), 'amplitude' (max |x1|),
    'period' [s], or an int state index (max of that state). ``state_label`` names that state
    with its unit (e.g. ``"position [m]"``), ``param_label`` the parameter with its unit; without
    them the axes say "(units of the model)". Uses the Agg canvas (no pyplot state), so it works
    headless. Returns the matplotlib Figure; writes ``path`` when given.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = None
    if ax is None:
        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(111)
    else:
        fig = ax.figure

    def yval(p: BranchPoint) -> float:
        if y == "period":
            return p.period
        if y == "amplitude":
            return p.amplitude
        if y == "max_x1":
            return float(p.max_state[0])
        return float(p.max_state[int(y)])

    branch_handles = []
    drawn = [br for br in diagram.branches if br.points]
    for j, br in enumerate(drawn):
        # one colour per branch (the marker colours of the bifurcation types are not reused)
        color = _BRANCH_COLORS[j % len(_BRANCH_COLORS)] if len(drawn) > 1 else _COLORS.get(br.kind, "tab:blue")
        branch_handles.append(Line2D([], [], color=color, lw=1.6, label=f"branch {br.id} ({br.kind}"
                                     + ("" if br.mirror_of is None else f", mirror of {br.mirror_of}") + ")"))
        xs = np.array([p.param for p in br.points])
        ys = np.array([yval(p) for p in br.points])
        st = np.array([p.stable for p in br.points])
        # draw runs of equal stability, joined at the switching index
        start = 0
        for k in range(1, len(xs) + 1):
            if k == len(xs) or st[k] != st[start]:
                seg = slice(start, min(k + 1, len(xs)))
                ax.plot(xs[seg], ys[seg], color=color, lw=1.6,
                        ls="-" if st[start] else "--")
                start = k
    for bp in diagram.bifurcations:
        m, c = _MARKERS.get(bp.type, ("*", "k"))
        try:
            br = diagram.branch(bp.branch)
            pts = br.points
            # y at the bifurcation: interpolate on the branch by nearest point in param
            if y == "period":
                yy = bp.period
            else:
                k = int(np.argmin([abs(p.param - bp.param) for p in pts]))
                yy = yval(pts[k]) if y != "amplitude" else bp.amplitude
                if y == "max_x1" and bp.point is not None and "max_x1" in bp.details:
                    yy = float(bp.details["max_x1"])
        except KeyError:
            yy = bp.amplitude
        ax.plot([bp.param], [yy], marker=m, color=c, ms=7, ls="none", mec="k", mew=0.6)
    handles = branch_handles + [Line2D([], [], color="k", ls="-", label="stable"),
                                Line2D([], [], color="k", ls="--", label="unstable")]
    seen = sorted({bp.type for bp in diagram.bifurcations})
    for t in seen:
        m, c = _MARKERS.get(t, ("*", "k"))
        handles.append(Line2D([], [], marker=m, color=c, ls="none", mec="k", label=t.replace("_", " ")))
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.set_xlabel(param_label or f"{diagram.param_name} (units of the model)")
    state = state_label or f"{'x1' if y in ('max_x1', 'amplitude', 'period') else f'x{int(y) + 1}'} (units of the model)"
    if y == "period":
        ax.set_ylabel("period T [s]")
    elif y == "amplitude":
        ax.set_ylabel(f"max |{state}|" if "[" not in state else f"max |{state.split(' [')[0]}| [{state.split(' [', 1)[1]}")
    else:
        ax.set_ylabel(f"max {state}")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    if path is not None and fig is not None:
        fig.savefig(str(path), dpi=dpi, bbox_inches="tight")
    return fig
