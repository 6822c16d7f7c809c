"""workbench.chart: the chart's side of a fold curve and its comparison with a sweep map."""
from __future__ import annotations

import numpy as np

from workbench.chart import DesignChart, compare_with_sweep, plot_chart
from workbench.sweep import sweep
from workbench.verify.orbits.fold_curve import FoldCurve, FoldPoint


def _line(r0: float) -> FoldCurve:
    """A straight 'fold curve' r = r0 − 10(α − 1.2) with cycles at smaller r."""
    c = FoldCurve(param_names=("r", "alpha"))
    for a in np.linspace(1.0, 1.45, 10):
        c.points.append(FoldPoint((r0 - 10 * (a - 1.2), float(a)), 1.0, np.zeros(4), np.ones(4), 0, ()))
    n = np.array([-1.0 / 7, -10.0 / 0.35])          # −∇r in box-scaled units (box 7 × 0.35)
    n /= np.linalg.norm(n)
    c.cycle_side = [tuple(n)] * len(c.points)
    return c


def _truth(sc, overrides, *, seed, quick):
    """A fake sweep task whose cycling region is known exactly: r < 16 − 10(α − 1.2)."""
    r, a = overrides["r"], overrides["alpha"]
    return {"verdict": "fail" if r < 16.0 - 10 * (a - 1.2) else "pass"}


def test_chart_side_and_sweep_comparison(tmp_path):
    path = tmp_path / "sw.parquet"
    sweep("thesis-4.5-rotating-arm", grid={"r": (12.0, 19.0, 12), "alpha": (1.05, 1.4, 12)}, task_fn=_truth,
          scheduler="serial", output=path, progress=False)
    ch = DesignChart("thesis-4.5-rotating-arm", ("r", "alpha"), (12.0, 1.05), (19.0, 1.4), [_line(16.0)])
    assert ch.side(13.0, 1.2) > 0 and ch.side(18.5, 1.2) < 0
    good = compare_with_sweep(ch, str(path))
    assert good["n_cells"] == 144 and good["n_differ_far"] == 0
    # a curve shifted by 2 in r (≈ 3 cells): the cells in between differ and are far
    ch_bad = DesignChart("thesis-4.5-rotating-arm", ("r", "alpha"), (12.0, 1.05), (19.0, 1.4), [_line(18.0)])
    bad = compare_with_sweep(ch_bad, str(path))
    assert bad["n_differ_far"] > 0
    assert all(d["sweep_verdict"] == "pass" and d["chart_cycles"] for d in bad["differ"])
    ch.sweep = good
    out = plot_chart(ch, tmp_path / "c.png", overlays=[("a limit", np.array([13.0, 14.0]), np.array([1.1, 1.3]))])
    assert out.stat().st_size > 0
