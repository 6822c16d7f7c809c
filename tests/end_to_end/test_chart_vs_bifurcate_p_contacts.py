"""The p-contact design chart (method search-bisection) against ``bifurcate`` and against an
independent simulation, on the two-contact stage (S5, p = 2) along comp_scale at its k = 200 N/m.

The chart's boundary along one parameter is a bracket [a, b] where the limit-cycle search of
``workbench orbits`` changes from "none" (at a) to "cycles" (at b): here the grid 0.9, 1.2 of
comp_scale bisected 5 times, so b − a = 0.3/2⁵ ≈ 0.0094.

* Quick: at a every one of six starts (the scenario's two and four random ones) comes to rest
  within a 60 s exact simulation, and at b every one still slips periodically in the last 5 s
  (the cycle is a stick-slip of carriage 1 with period ≈ 1.3 s). Neither check uses the
  limit-cycle search, so the bracket holds the onset of cycling of the closed loop itself.
* Full tier (one p-contact bifurcation diagram: many CPU-minutes): the cycle branch that
  ``bifurcate`` continues down from comp_scale = 1.1 ends where it shrinks onto the equilibrium
  set, and that end (and its extrapolated collapse) lies in the chart's bracket. Carriage 2
  sticks through the whole cycle, so its cycles form a family shifted along its stuck position
  (multipliers 1 besides the trivial one); the search seeds several members and every branch
  is checked.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

import workbench as wb
from workbench.chart import scan_boundary
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.simulator import simulate

STAGE, K = "two-contact-stage-scenario", 200.0
LO, HI, BISECTIONS = 0.9, 1.2, 5
T_SIM, T_LATE = 60.0, 5.0


@pytest.fixture(scope="module")
def bracket():
    scan, notes, cut = scan_boundary(get_scenario(STAGE), {}, ("comp_scale", "k"), (LO, K), (HI, K),
                                     grid=(2, 1), bisections=BISECTIONS, quick=True, n_search=4)
    assert not cut and not notes, (cut, notes)
    assert len(scan.crossings) == 1, scan.crossings
    y, a, b, sign = scan.crossings[0]
    assert y == K and sign == 1                   # cycles above the bracket, none below
    assert b - a == pytest.approx((HI - LO) / 2 ** BISECTIONS, rel=1e-9)
    return a, b


def _starts() -> list[np.ndarray]:
    """The scenario's two initial states and four random ones (carriage positions ±5 cm,
    velocities ±0.2 m/s, observer error ±1 cm, ±5 cm/s)."""
    sc = get_scenario(STAGE)
    out = [np.array(list(ic.x0) + list(ic.xhat0), float) for ic in sc.initial]
    rng = np.random.default_rng(1)
    for _ in range(4):
        x = rng.uniform(-1, 1, 4) * [0.05, 0.05, 0.2, 0.2]
        out.append(np.concatenate([x, x + rng.uniform(-1, 1, 4) * [0.01, 0.01, 0.05, 0.05]]))
    return out


def _still_slipping(comp_scale: float) -> list[bool]:
    """For each start: whether the exact p-contact simulation over T_SIM still has events in its
    last T_LATE s (a stick-slip cycle of period ≈ 1.3 s has ~15 there; a trajectory at rest has
    none and ends with both carriages stuck, zero velocity)."""
    loop = wb.closed_loop(get_scenario(STAGE).resolve({"comp_scale": comp_scale, "k": K}))
    out = []
    for z0 in _starts():
        tr = simulate(loop, z0, T_SIM)
        assert tr.completed
        late = int(np.sum(np.asarray(tr.event_times()) > T_SIM - T_LATE))
        if not late:
            assert np.all(tr.final_state[2:4] == 0.0)    # at rest: both carriage velocities 0
        out.append(late > 0)
    return out


def test_chart_bracket_holds_the_simulated_onset_of_cycling(bracket):
    a, b = bracket
    assert _still_slipping(a) == [False] * 6, a
    assert _still_slipping(b) == [True] * 6, b


_COLLAPSE = re.compile(r"extrapolated collapse at comp_scale ≈ ([-+0-9.eE]+)")


@pytest.mark.full   # one p-contact bifurcation diagram: many CPU-minutes (the quick tier allows < 60 s)
def test_bifurcate_onset_lies_in_the_chart_bracket(bracket):
    """``bifurcate`` over [0.95, 1.25], seeded by one search at 1.1 (the override keeps the
    scenario's own comp_scale = 1 from being a second seed: 1 lies inside the bracket, where the
    search sees no cycle). The lowest comp_scale on any branch is the onset it reports: it must
    lie in [a, b + tol], and the collapse it extrapolates from the last three points in [a − tol,
    b + tol], with tol = b − a (the extrapolation is a quadratic fit of the parameter against
    the orbit's size over the last continuation steps, whose error is of the order of one step,
    itself below the bracket width near the collapse)."""
    a, b = bracket
    tol = b - a
    d = wb.bifurcate(STAGE, "comp_scale", 0.95, 1.25, {"comp_scale": 1.1, "k": K}, quick=True, n_seeds=1)
    assert not d.incomplete, d.incomplete_reasons
    spans = [br.param_span for br in d.branches if br.points]
    assert spans, d.notes
    onset = min(s[0] for s in spans)
    assert a <= onset <= b + tol, (onset, (a, b), spans)
    reasons = [str(r) for br in d.branches for r in br.stop_reasons.values()]
    collapses = [float(m.group(1)) for r in reasons for m in [_COLLAPSE.search(r)] if m]
    assert collapses, reasons
    assert any(a - tol <= c <= b + tol for c in collapses), (collapses, (a, b))
