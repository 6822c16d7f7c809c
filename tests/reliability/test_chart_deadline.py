"""``chart``'s fold continuation keeps the wall-time budget at a fine grain: the seeding's
bisection of the turning point, the fold's location and the start of each half of the fold
curve look at the budget (each evaluation of the fold system takes a good part of a second on
a busy machine), so a chart cut anywhere stops within budget + 10 % and says it is incomplete.

Library calls of :func:`workbench.chart.design_chart` under
:func:`workbench.verify.budget.wall_time_budget` on the command-line test's chart (the §4.5
arm in (r, alpha)), with budgets that end in the searches, the seeding and the fold curve.
"""
from __future__ import annotations

import time

import pytest

#: budget + 10 % as the README promises, plus 0.3 s for the one fold-system evaluation (or
#: simulation chunk) under way at the deadline on a loaded 2-core machine
SLACK, EXTRA_S = 1.10, 0.3


@pytest.mark.parametrize("budget", [3.0, 6.0, 9.0])
def test_chart_cut_anywhere_keeps_its_budget(budget):
    from workbench import pipeline
    from workbench.chart import design_chart
    from workbench.verify.budget import wall_time_budget

    sc, _ = pipeline.load("thesis-4.5-rotating-arm", None)
    pipeline.preload("chart")
    t0 = time.perf_counter()
    with wall_time_budget(budget):
        chart = design_chart(sc, ("r", "alpha"), (12.0, 1.17), (19.0, 1.23))
    took = time.perf_counter() - t0
    assert took <= SLACK * budget + EXTRA_S, (took, budget, chart.incomplete_reasons)
    # the uncut chart takes far longer than these budgets: each one is cut, and says so
    assert chart.incomplete_reasons, (took, budget)
    assert all("wall_time" in r or "search" in r for r in chart.incomplete_reasons), chart.incomplete_reasons
