"""Stability maps and robustness summaries of sweep results (rows: :mod:`workbench.sweep`).

* :func:`plot_map` — a stability chart: a result column (e.g. the limit-cycle amplitude) over one
  or two swept parameters, e.g. over (r, alpha) for ``thesis-4.5-rotating-arm``. A full
  rectangular grid is drawn as cells (``pcolormesh``) with the limit-cycling region outlined,
  scattered points as a scatter plot; points that errored are marked ×. Several rows at one
  (x, y) (a grid combined with uncertainty samples) are aggregated (``agg``; ``verdict`` becomes the
  fraction of failing samples).
* :func:`robustness_summary` — for an uncertainty sweep: fraction of samples with limit cycling,
  the worst steady-state error and the worst cases of the other metrics (with the parameters where
  they occur), and which parameters drive the failures (rank statistic: the probability that a
  failing sample has a larger value of the parameter than a passing one, AUC; 0.5 = no influence).
* :func:`plot_robustness` — the summary as a figure: each uncertain parameter against a metric,
  coloured by verdict, and the driver strengths.

Every function takes a Parquet path, a :class:`pyarrow.Table` or a
:class:`~workbench.sweep.SweepResult`.
"""
from __future__ import annotations

import math
import os
import pathlib
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pyarrow as pa

from workbench.errors import MapError
from workbench.io import to_jsonable

__all__ = ["plot_map", "plot_robustness", "robustness_summary", "load", "metric_column", "ALIASES"]

#: Short names accepted for result columns.
ALIASES: dict[str, str] = {
    "amplitude": "max_amplitude", "cycles": "n_cycles", "stable_cycles": "n_stable_cycles",
    "bound": "ss_error_bound", "ss_bound": "ss_error_bound", "steady_state_error_bound": "ss_error_bound",
    "ss_error": "final_error", "error_final": "final_error", "time": "wall_time_s", "wall_time": "wall_time_s",
}
_LABELS = {
    "max_amplitude": "limit-cycle amplitude (position)", "n_cycles": "limit cycles found",
    "n_stable_cycles": "stable limit cycles", "period": "limit-cycle period [s]",
    "ss_error_bound": "steady-state error bound", "final_error": "|final position error|",
    "margin": "certificate margin", "decay_rate": "decay rate [1/s]", "wall_time_s": "wall time per point [s]",
    "verdict": "fraction failing", "fail_fraction": "fraction failing",
}
_VERDICT_COLORS = {"pass": "tab:green", "fail": "tab:red", "error": "tab:gray"}
_NON_PARAM = {"point_id", "index", "verdict", "n_cycles", "n_stable_cycles", "max_amplitude", "period",
              "ss_error_bound", "final_error", "certified", "margin", "decay_rate", "reasons", "error", "wall_time_s"}


# ------------------------------------------------------------------------------------------ loading
def load(results: Any) -> tuple[pa.Table, dict[str, Any]]:
    """``(table, sweep metadata)`` from a path, a table or a :class:`~workbench.sweep.SweepResult`."""
    from workbench.sweep import METADATA_KEY, SweepError, read_results

    if hasattr(results, "table") and isinstance(getattr(results, "table"), pa.Table):
        info = dict(getattr(results, "info", {}) or {})
        return results.table, info
    if isinstance(results, pa.Table):
        import json

        raw = (results.schema.metadata or {}).get(METADATA_KEY)
        return results, (json.loads(raw) if raw else {})
    if isinstance(results, (str, os.PathLike)):
        try:
            return read_results(results)
        except SweepError as exc:
            raise MapError(str(exc)) from None
    raise MapError(f"results: expected a Parquet path, a pyarrow.Table or a SweepResult, got {type(results).__name__}")


def _params(table: pa.Table, info: Mapping[str, Any]) -> list[str]:
    if info.get("params"):
        return [p for p in info["params"] if p in table.column_names]
    return [c for c in table.column_names if c not in _NON_PARAM and pa.types.is_floating(table.schema.field(c).type)]


def metric_column(table: pa.Table, name: str) -> str:
    """Resolve a column name or alias (:data:`ALIASES`); one-line error listing the columns."""
    if name in table.column_names:
        return name
    if name in ALIASES and ALIASES[name] in table.column_names:
        return ALIASES[name]
    if name == "fail_fraction":
        return "verdict"
    numeric = [c for c in table.column_names if c not in ("point_id", "reasons", "error")]
    raise MapError(f"column {name!r} is not in the results (columns: {', '.join(numeric)}; "
                   f"aliases: {', '.join(sorted(ALIASES))}, fail_fraction)")


def _floats(table: pa.Table, name: str) -> np.ndarray:
    col = table.column(name)
    vals = col.to_pylist()
    if pa.types.is_boolean(col.type):
        return np.array([np.nan if v is None else float(v) for v in vals])
    return np.array([np.nan if v is None else float(v) for v in vals], dtype=float)


def _jsonable(x: Any) -> Any:
    """The summary as JSON: NaN → null, ±inf → "inf"/"-inf"."""
    return to_jsonable(x, nonfinite="text")


# ------------------------------------------------------------------------------------------ summary
def _worst(table: pa.Table, params: Sequence[str], name: str, *, largest: bool = True,
           absolute: bool = False) -> dict[str, Any] | None:
    if name not in table.column_names:
        return None
    v = _floats(table, name)
    if absolute:
        v = np.abs(v)
    ok = ~np.isnan(v)
    if not ok.any():
        return None
    idx = np.flatnonzero(ok)
    j = int(idx[np.argmax(v[idx])] if largest else idx[np.argmin(v[idx])])
    row = table.slice(j, 1).to_pylist()[0]
    return {"value": float(v[j]), "point_id": row["point_id"], "point": {p: row[p] for p in params},
            "verdict": row["verdict"]}


def _auc(values: np.ndarray, fail: np.ndarray) -> float | None:
    from scipy.stats import rankdata

    n_f, n_p = int(fail.sum()), int((~fail).sum())
    if n_f == 0 or n_p == 0:
        return None
    ranks = rankdata(values)
    return float((ranks[fail].sum() - n_f * (n_f + 1) / 2.0) / (n_f * n_p))


def _pattern(reason: str) -> str:
    return re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", reason)


def robustness_summary(results: Any) -> dict[str, Any]:
    """Robustness of a design over an uncertainty (or grid) sweep: JSON-ready dict.

    Parameters
    ----------
    results
        Parquet path, :class:`pyarrow.Table` or :class:`~workbench.sweep.SweepResult`.

    Returns
    -------
    dict
        ``scenario``, ``task``, ``seed``, ``params``, ``n_points``, ``n_pass`` / ``n_fail`` /
        ``n_error`` and their fractions; ``n_limit_cycling`` and ``fraction_limit_cycling`` (points
        with at least one limit cycle, of the points that did not error); ``worst`` cases (value,
        point, point_id, verdict) of ``final_error`` (worst steady-state error), ``ss_error_bound``,
        ``max_amplitude``, ``margin`` (smallest) and ``decay_rate`` (smallest); ``drivers``: per
        parameter the AUC (probability that a failing point has the larger value), ``strength`` =
        |2·AUC − 1| (0: no influence, 1: the parameter separates pass and fail), ``direction``,
        the failure fraction below and above the parameter's median, sorted by strength;
        ``reasons`` (the most frequent failure reasons, numbers replaced by #) and ``errors``
        (most frequent error texts).
    """
    table, info = load(results)
    params = _params(table, info)
    verdicts = np.array(table.column("verdict").to_pylist(), dtype=object)
    n = int(table.num_rows)
    n_pass = int((verdicts == "pass").sum())
    n_fail = int((verdicts == "fail").sum())
    n_err = int((verdicts == "error").sum())
    valid = verdicts != "error"
    cycles = _floats(table, "n_cycles") if "n_cycles" in table.column_names else np.full(n, np.nan)
    cycling = valid & (np.nan_to_num(cycles, nan=0.0) > 0)
    n_valid = int(valid.sum())
    out: dict[str, Any] = {
        "scenario": info.get("scenario"), "task": info.get("task"), "seed": info.get("seed"),
        "uncertain": info.get("uncertain"), "grid": info.get("grid"), "params": params, "n_points": n,
        "n_pass": n_pass, "n_fail": n_fail, "n_error": n_err,
        "fraction_pass": n_pass / n if n else None, "fraction_fail": n_fail / n if n else None,
        "fraction_error": n_err / n if n else None,
        "n_limit_cycling": int(cycling.sum()),
        "fraction_limit_cycling": (int(cycling.sum()) / n_valid) if n_valid else None,
    }
    out["worst"] = {
        "final_error": _worst(table, params, "final_error", absolute=True),
        "ss_error_bound": _worst(table, params, "ss_error_bound"),
        "max_amplitude": _worst(table, params, "max_amplitude"),
        "margin": _worst(table, params, "margin", largest=False),
        "decay_rate": _worst(table, params, "decay_rate", largest=False),
    }
    out["worst_steady_state_error"] = (out["worst"]["final_error"] or {}).get("value")
    drivers = []
    fail = verdicts[valid] == "fail"
    for p in params:
        v = _floats(table, p)[valid]
        ok = np.isfinite(v)
        entry: dict[str, Any] = {"param": p, "range": [float(np.nanmin(v)), float(np.nanmax(v))] if ok.any() else None}
        auc = _auc(v[ok], fail[ok]) if ok.sum() > 1 else None
        entry["auc"] = auc
        entry["strength"] = abs(2 * auc - 1) if auc is not None else None
        entry["direction"] = (None if auc is None else "high values fail" if auc > 0.5
                              else "low values fail" if auc < 0.5 else "no influence")
        if ok.sum() > 1:
            med = float(np.median(v[ok]))
            lo, hi = v[ok] <= med, v[ok] > med
            entry["median"] = med
            entry["fail_fraction_low"] = float(fail[ok][lo].mean()) if lo.any() else None
            entry["fail_fraction_high"] = float(fail[ok][hi].mean()) if hi.any() else None
        drivers.append(entry)
    drivers.sort(key=lambda d: -(d["strength"] if d["strength"] is not None else -1.0))
    out["drivers"] = drivers
    if not n_fail or not n_pass:
        out["drivers_note"] = ("every valid point " + ("fails" if n_fail else "passes")
                               + ": no parameter separates pass from fail") if n_valid else "no valid points"
    reasons: Counter[str] = Counter()
    for r, v in zip(table.column("reasons").to_pylist(), verdicts):
        if v == "fail" and r:
            for part in str(r).split("; "):
                reasons[_pattern(part)] += 1
    out["reasons"] = [{"reason": k, "count": c} for k, c in reasons.most_common(5)]
    errors: Counter[str] = Counter()
    example: dict[str, str] = {}
    for e in table.column("error").to_pylist():
        if e:
            errors[_pattern(e)] += 1
            example.setdefault(_pattern(e), e)
    out["errors"] = [{"error": k, "count": c, "example": example[k]} for k, c in errors.most_common(5)]
    return _jsonable(out)


# ------------------------------------------------------------------------------------------ plots
def _aggregate(values: np.ndarray, how: str) -> float:
    v = values[~np.isnan(values)]
    if not v.size:
        return math.nan
    return float({"max": np.max, "min": np.min, "mean": np.mean, "median": np.median}[how](v))


def plot_map(results_path: Any, x: str, y: str | None, color: str, out_png: str | os.PathLike[str], *,
             agg: str = "max", title: str | None = None, log: bool = False) -> pathlib.Path:
    """Draw a stability map: ``color`` over the swept parameters ``x`` (and ``y``).

    Parameters
    ----------
    results_path
        Parquet file of a sweep (or a table / SweepResult).
    x, y
        Parameter columns; ``y=None`` draws ``color`` against ``x``.
    color
        A result column (``max_amplitude``, ``n_cycles``, ``ss_error_bound``, ``final_error``,
        ``margin``, ``decay_rate``, ``period``, ``wall_time_s``, a parameter), an alias
        (:data:`ALIASES`), or ``verdict`` / ``fail_fraction`` (fraction of failing rows).
    out_png
        Image written (atomically).
    agg
        How several rows at one point are combined: ``max`` (worst case, default), ``min``,
        ``mean`` or ``median``.
    title
        Figure title (default: scenario, task and the metric).
    log
        Logarithmic colour scale (positive values only).

    Returns
    -------
    pathlib.Path
        The image path.
    """
    from workbench import style

    table, info = load(results_path)
    if table.num_rows == 0:
        raise MapError("results: the file has no rows")
    if agg not in ("max", "min", "mean", "median"):
        raise MapError(f"agg: expected max, min, mean or median, got {agg!r}")
    xc = metric_column(table, x)
    yc = metric_column(table, y) if y is not None else None
    cc = metric_column(table, color)
    if xc == yc:
        raise MapError(f"--x and --y are the same column {xc!r}")
    for opt, col in (("--x", xc), ("--y", yc)):   # an axis is a number (verdict, point_id are not)
        if col is not None and not pa.types.is_floating(table.schema.field(col).type) \
                and not pa.types.is_integer(table.schema.field(col).type):
            swept = ", ".join(info.get("params", [])) or "none"
            raise MapError(f"{opt} {col!r}: not a numeric column (swept parameters: {swept})")
    verdicts = np.array(table.column("verdict").to_pylist(), dtype=object)
    err = verdicts == "error"
    if cc == "verdict":
        cvals = np.where(err, np.nan, (verdicts == "fail").astype(float))
        label = _LABELS["verdict"]
    else:
        field_type = table.schema.field(cc).type
        if not (pa.types.is_floating(field_type) or pa.types.is_integer(field_type) or pa.types.is_boolean(field_type)):
            raise MapError(f"--color {color!r}: column {cc!r} is not numeric (use verdict for pass/fail)")
        cvals = _floats(table, cc)
        label = _LABELS.get(cc, cc)
    xv = _floats(table, xc)
    yv = _floats(table, yc) if yc else np.zeros_like(xv)
    cells: dict[tuple[float, float], list[int]] = {}
    for i, key in enumerate(zip(xv.tolist(), yv.tolist())):
        cells.setdefault(key, []).append(i)
    keys = list(cells)
    cx = np.array([k[0] for k in keys])
    cy = np.array([k[1] for k in keys])
    cval = np.array([_aggregate(cvals[idx], "mean" if cc == "verdict" else agg) for idx in cells.values()])
    cerr = np.array([bool(err[idx].all()) for idx in cells.values()])
    ncyc = _floats(table, "n_cycles") if "n_cycles" in table.column_names else np.full(len(xv), np.nan)
    ccyc = np.array([bool(np.nan_to_num(ncyc[idx], nan=0.0).max() > 0) for idx in cells.values()])
    multi = any(len(v) > 1 for v in cells.values())
    if multi and cc != "verdict":
        label = f"{label} ({agg} over {max(len(v) for v in cells.values())} rows)"

    from matplotlib.colors import LogNorm

    fig, axes = style.new_figure(1, 1, width=6.4, height=4.8 if yc else 3.6)
    ax = axes[0][0]
    norm = None
    if log:
        pos = cval[np.isfinite(cval) & (cval > 0)]
        if not pos.size:
            raise MapError(f"--color {color!r}: no positive values for a logarithmic scale")
        norm = LogNorm(vmin=float(pos.min()), vmax=float(pos.max()))
        cval = np.where(cval > 0, cval, np.nan)
    cmap = "RdYlGn_r" if cc == "verdict" else "viridis"
    if yc is None:
        order = np.argsort(cx)
        ax.plot(cx[order], cval[order], "-", color="tab:blue", lw=1.2, zorder=1)
        worst = np.array(["fail" if (verdicts[idx] == "fail").any() else "pass" if (verdicts[idx] == "pass").any()
                          else "error" for idx in cells.values()], dtype=object)
        for v in ("pass", "fail"):
            m = worst == v
            if m.any():
                ax.scatter(cx[m], cval[m], color=_VERDICT_COLORS[v], s=18, zorder=2,
                           label=v if not multi else f"{v} (all rows)" if v == "pass" else f"{v} (some row)")
        if cerr.any():
            ax.scatter(cx[cerr], np.zeros(int(cerr.sum())), marker="x", color="k", s=24, zorder=3, label="error")
        if log:
            ax.set_yscale("log")
        ax.set_xlabel(xc)
        ax.set_ylabel(label)
        ax.legend(loc="best", fontsize=8)
    else:
        ux, uy = np.unique(cx), np.unique(cy)
        rectangular = len(keys) == len(ux) * len(uy) and len(ux) > 1 and len(uy) > 1
        if rectangular:
            Z = np.full((len(uy), len(ux)), np.nan)
            B = np.zeros((len(uy), len(ux)), dtype=bool)
            ix = np.searchsorted(ux, cx)
            iy = np.searchsorted(uy, cy)
            Z[iy, ix] = cval
            B[iy, ix] = ccyc
            mesh = ax.pcolormesh(_edges(ux), _edges(uy), np.ma.masked_invalid(Z), cmap=cmap, norm=norm,
                                 shading="flat", vmin=None if norm else (0.0 if cc == "verdict" else None),
                                 vmax=None if norm else (1.0 if cc == "verdict" else None))
            fig.colorbar(mesh, ax=ax, label=label)
            if B.any() and not B.all():
                _draw_region_boundary(ax, B, _edges(ux), _edges(uy))
        else:
            sc = ax.scatter(cx, cy, c=cval, cmap=cmap, norm=norm, s=28, edgecolors="none",
                            vmin=None if norm else (0.0 if cc == "verdict" else None),
                            vmax=None if norm else (1.0 if cc == "verdict" else None))
            fig.colorbar(sc, ax=ax, label=label)
        if cerr.any():
            ax.scatter(cx[cerr], cy[cerr], marker="x", color="k", s=26, label="error", zorder=3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel(xc)
        ax.set_ylabel(yc)
        ax.grid(False)
    what = "fraction failing" if cc == "verdict" else cc
    ax.set_title(title or f"{info.get('scenario', '')} · {info.get('task', '')}: {what}", fontsize=10)
    return style.save(fig, out_png)


def _draw_region_boundary(ax: Any, B: np.ndarray, xe: np.ndarray, ye: np.ndarray) -> None:
    """Outline the cells where ``B`` is true (the limit-cycling region) along the cell edges."""
    from matplotlib.collections import LineCollection

    segs = []
    ny, nx = B.shape
    for i in range(ny):
        for j in range(nx):
            if not B[i, j]:
                continue
            if j == 0 or not B[i, j - 1]:
                segs.append([(xe[j], ye[i]), (xe[j], ye[i + 1])])
            if j == nx - 1 or not B[i, j + 1]:
                segs.append([(xe[j + 1], ye[i]), (xe[j + 1], ye[i + 1])])
            if i == 0 or not B[i - 1, j]:
                segs.append([(xe[j], ye[i]), (xe[j + 1], ye[i])])
            if i == ny - 1 or not B[i + 1, j]:
                segs.append([(xe[j], ye[i + 1]), (xe[j + 1], ye[i + 1])])
    ax.add_collection(LineCollection(segs, colors="white", linewidths=1.6, label="limit-cycling region"))
    ax.add_collection(LineCollection(segs, colors="black", linewidths=0.7, linestyles="--"))


def _edges(u: np.ndarray) -> np.ndarray:
    if len(u) == 1:
        return np.array([u[0] - 0.5, u[0] + 0.5])
    mid = (u[1:] + u[:-1]) / 2.0
    return np.concatenate([[u[0] - (mid[0] - u[0])], mid, [u[-1] + (u[-1] - mid[-1])]])


def plot_robustness(results_path: Any, out_png: str | os.PathLike[str], *, metric: str | None = None,
                    max_params: int = 6) -> pathlib.Path:
    """Draw the robustness summary: each swept parameter against ``metric`` (coloured by verdict)
    and the driver strengths of :func:`robustness_summary`.

    Parameters
    ----------
    results_path
        Parquet file of a sweep (or a table / SweepResult).
    out_png
        Image written (atomically).
    metric
        Column on the vertical axes (default: ``max_amplitude`` when some point has a limit cycle,
        else ``final_error``, else ``margin``).
    max_params
        At most this many parameter panels (the strongest drivers first).
    """
    from workbench import style

    table, info = load(results_path)
    if table.num_rows == 0:
        raise MapError("results: the file has no rows")
    summary = robustness_summary(table if not info else _with_info(table, info))
    params = [d["param"] for d in summary["drivers"]][:max_params]
    if not params:
        raise MapError("results: no swept parameters to summarise")
    if metric is None:
        amps = _floats(table, "max_amplitude")
        if np.nan_to_num(amps, nan=0.0).max() > 0:
            metric = "max_amplitude"
        elif np.isfinite(_floats(table, "final_error")).any():
            metric = "final_error"
        else:
            metric = "margin"
    mc = metric_column(table, metric)
    mv = _floats(table, mc)
    if mc == "final_error":
        mv = np.abs(mv)
    verdicts = np.array(table.column("verdict").to_pylist(), dtype=object)
    n_pan = len(params) + 1
    cols = min(3, n_pan)
    rows = math.ceil(n_pan / cols)
    fig, axes = style.new_figure(rows, cols, width=3.3 * cols, height=2.8 * rows)
    flat = [a for r in axes for a in r]
    for ax, p in zip(flat, params):
        pv = _floats(table, p)
        for v, colr in _VERDICT_COLORS.items():
            m = verdicts == v
            if m.any():
                yy = np.where(np.isfinite(mv[m]), mv[m], 0.0)
                ax.scatter(pv[m], yy, s=10, color=colr, label=v, marker="x" if v == "error" else "o", alpha=0.8)
        ax.set_xlabel(p)
        ax.set_ylabel(_LABELS.get(mc, mc), fontsize=8)
    flat[0].legend(fontsize=7, loc="best")
    axb = flat[len(params)]
    strengths = [d["strength"] or 0.0 for d in summary["drivers"][:max_params]]
    axb.barh(range(len(params)), strengths, color=["tab:red" if (d.get("auc") or 0.5) > 0.5 else "tab:blue"
                                                    for d in summary["drivers"][:max_params]])
    axb.set_yticks(range(len(params)), params)
    axb.invert_yaxis()
    axb.set_xlim(0, 1)
    axb.set_xlabel("driver strength |2·AUC − 1|\n(red: high values fail, blue: low)", fontsize=8)
    for ax in flat[n_pan:]:
        ax.set_visible(False)
    frac = summary["fraction_limit_cycling"]
    worst = summary["worst_steady_state_error"]
    fig.suptitle(f"{summary.get('scenario') or ''} · {summary['n_points']} points: "
                 f"{summary['n_pass']} pass, {summary['n_fail']} fail, {summary['n_error']} error; "
                 f"limit cycling {0 if frac is None else 100 * frac:.0f} %; worst |e_ss| "
                 f"{'n/a' if worst is None else f'{worst:.3g}'}", fontsize=9)
    fig.tight_layout()
    return style.save(fig, out_png)


def _with_info(table: pa.Table, info: Mapping[str, Any]) -> pa.Table:
    import json

    from workbench.sweep import METADATA_KEY

    meta = dict(table.schema.metadata or {})
    meta[METADATA_KEY] = json.dumps(dict(info), default=str).encode()
    return table.replace_schema_metadata(meta)
