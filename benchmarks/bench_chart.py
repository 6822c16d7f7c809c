"""Benchmark: the (r, α) design chart of thesis-4.5 against the 30 × 30 sweep it replaces.

Case: ``thesis-4.5-rotating-arm``, r ∈ [12, 19], α ∈ [1.05, 1.4] (S3 with controller poles at
distance r and observer poles α times faster, SPEC §7.4).

Ours: :func:`workbench.chart.design_chart` — cycle searches at a few r (α = 1.2), a one-parameter
hybrid-BVP continuation to the fold, the fold continued in (r, α) across the box (full search,
``quick=False``).
Baseline: :func:`workbench.sweep.sweep` over the 30 × 30 grid with task ``orbits`` (the limit-cycle
search at every point, ``quick=False``) serial in this process — the map a designer would
otherwise compute to see where cycling ends. ``BENCH_CHART_GRID`` (default 30) sets its size.

Accuracy: :func:`workbench.chart.compare_with_sweep` — grid cells whose sweep verdict differs
from the chart, and how many of those lie farther than one cell from the fold curve (the sweep's
search can miss cycles with small basins: those cells are reported, not hidden).
Excluded from both times: a warm-up (imports, the compiled simulator's cache, CasADi).
"""
from __future__ import annotations

import os
import tempfile
import time

SCENARIO = "thesis-4.5-rotating-arm"
BOX = ((12.0, 1.05), (19.0, 1.4))


def run() -> list[dict]:
    from workbench.chart import compare_with_sweep, design_chart
    from workbench.sweep import sweep

    n = int(os.environ.get("BENCH_CHART_GRID", "30"))
    grid = {"r": (BOX[0][0], BOX[1][0], n), "alpha": (BOX[0][1], BOX[1][1], n)}
    # warm-up (excluded): the simulator cache, CasADi, sympy lambdification
    sweep(SCENARIO, grid={"r": (12.0, 13.0, 2), "alpha": (1.2, 1.2, 1)}, task="orbits", scheduler="serial",
          progress=False, quick=True)
    t0 = time.perf_counter()
    chart = design_chart(SCENARIO, ("r", "alpha"), BOX[0], BOX[1], quick=False)
    t_chart = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "sweep.parquet")
        t0 = time.perf_counter()
        sweep(SCENARIO, grid=grid, task="orbits", scheduler="serial", output=path, progress=False, quick=False)
        t_sweep = time.perf_counter() - t0
        cmp = compare_with_sweep(chart, path)
    pts = sum(len(c.points) for c in chart.curves)
    return [{
        "name": f"design chart (r, alpha), {pts} fold points",
        "baseline": f"sweep {n}x{n} task orbits (serial)",
        "time_s": t_chart, "baseline_time_s": t_sweep, "ratio": t_sweep / t_chart,
        "accuracy": (f"{cmp['n_differ']} of {cmp['n_cells']} cells differ, {cmp['n_differ_far']} farther "
                     f"than one cell from the curve"),
        "differ_far": cmp["differ_far"][:20],
    }]
