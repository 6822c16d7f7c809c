"""The design chart's fold against the one-parameter `bifurcate`, thesis-4.5.

Slow (one shooting-based bifurcation diagram per α, minutes each): at three values of α other than
the thesis's 1.2, the fold of the symmetric cycles located on the hybrid BVP (one-parameter BVP
continuation in r to the turning point, then the fold-extended Newton) and the fold that
:func:`workbench.pipeline.bifurcate` locates by pseudo-arclength shooting agree within 1e-3
relative (the issue's tolerance; they agree to ~1e-6 in practice).
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models.scenario import get_scenario
from workbench.pipeline import bifurcate
from workbench.verify.simulation.assemble import closed_loop
from workbench.verify.orbits.fold_curve import seed_fold
from workbench.verify.orbits.hybrid_bvp import hybrid_orbit, loop_data
from workbench.verify.orbits.shooting import ClosedLoopFlow
from workbench.verify.orbits.search import search_cycles

SC = "thesis-4.5-rotating-arm"


@pytest.fixture(scope="module")
def start_orbit():
    sc = get_scenario(SC)

    def loop_of(p):
        return closed_loop(sc.resolve({"r": float(p[0]), "alpha": float(p[1])}))
    res = search_cycles(ClosedLoopFlow(loop_of([8.0, 1.2])), ([-0.5, -2, -0.5, -2], [0.5, 2, 0.5, 2]),
                        n_initial=4, horizon=40.0)
    orb = [c for c in res.cycles if c.symmetric][0]
    return loop_of, orb


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [1.15, 1.3, 1.38])
def test_chart_fold_equals_bifurcate_fold(start_orbit, alpha):
    loop_of, orb = start_orbit
    ho = hybrid_orbit(loop_of([8.0, 1.2]), orb.point, orb.period)
    X = ho.X
    for a in np.linspace(1.2, alpha, 8)[1:]:          # the stable cycle at r = 8, continued in α
        X = ho.bvp.solve(X, loop_data(loop_of([8.0, a])))
    seed = seed_fold(loop_of, ho.bvp.states(X)[0], ho.bvp.period(X), [8.0, alpha], [8.0, 1.0], [19.5, 1.5])
    r_bvp = float(seed["p"][0])
    diagram = bifurcate(SC, "r", 8.0, 19.0, {"alpha": alpha}, quick=True)
    folds = [b.param for b in diagram.of_type("fold")]
    assert folds, diagram.summary()
    r_bif = min(folds, key=lambda r: abs(r - r_bvp))
    assert abs(r_bif - r_bvp) < 1e-3 * r_bvp, (r_bvp, folds)
