"""Fold-curve continuation on the hybrid BVP (thesis-4.5: the fold of the symmetric cycles)."""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop
from workbench.verify.orbits.fold_curve import fold_curve, seed_fold
from workbench.verify.orbits.shooting import ClosedLoopFlow, ShootingError, shoot
from workbench.verify.orbits.search import search_cycles

SC45 = "thesis-4.5-rotating-arm"
# SPEC §7.4 / thesis §4.5: at α = 1.2 the last fold of the cycles is at r = 17.736
R_FOLD_12 = 17.736


@pytest.fixture(scope="module")
def curve45():
    sc = get_scenario(SC45)

    def loop_of(p):
        return closed_loop(sc.resolve({"r": float(p[0]), "alpha": float(p[1])}))
    p0 = np.array([8.0, 1.2])
    res = search_cycles(ClosedLoopFlow(loop_of(p0)), ([-0.5, -2, -0.5, -2], [0.5, 2, 0.5, 2]), n_initial=4,
                        horizon=40.0)
    orb = [c for c in res.cycles if c.symmetric][0]
    lo, hi = [8.0, 1.16], [19.0, 1.26]       # a narrow α band keeps the test quick
    seed = seed_fold(loop_of, orb.point, orb.period, p0, lo, hi)
    return loop_of, seed, fold_curve(loop_of, seed, ("r", "alpha"))


def test_fold_curve_passes_through_the_thesis_fold(curve45):
    _, seed, curve = curve45
    assert seed["p"][1] == 1.2
    # the thesis value has 5 significant digits: half a unit of the last one
    assert abs(seed["p"][0] - R_FOLD_12) < 5e-4
    P = curve.params()
    assert len(P) >= 4
    assert all("left the parameter box" in r for r in curve.stop_reasons), curve.stop_reasons
    # the curve is monotone here: r falls as α grows, through (17.736, 1.2)
    r_at = np.interp(1.2, P[:, 1], P[:, 0]) if P[0, 1] < P[-1, 1] else np.interp(1.2, P[::-1, 1], P[::-1, 0])
    assert abs(r_at - R_FOLD_12) < 5e-4
    # at a fold the full monodromy has the trivial multiplier 1 twice (Jordan block: ~sqrt accuracy)
    for fp in curve.points:
        assert np.sum(np.abs(fp.multipliers - 1) < 1e-3) >= 2, fp.multipliers


def test_fold_curve_points_are_folds_by_shooting(curve45):
    """Independently of the BVP: at three other points of the curve, natural-parameter shooting
    in r at fixed α finds the cycle 1e-3 (relative) below the fold and none 1e-3 above."""
    loop_of, seed, curve = curve45
    others = [fp for fp in curve.points if abs(fp.params[1] - 1.2) > 1e-3
              and 1.16 <= fp.params[1] <= 1.26 and fp.params[0] <= 19.0]
    assert len(others) >= 3
    for fp in others[:: max(1, len(others) // 3)][:3]:
        r, a = fp.params
        below = shoot(ClosedLoopFlow(loop_of([r * (1 - 1e-3), a])), fp.point, fp.period, tol=1e-10)
        assert below.period == pytest.approx(fp.period, rel=0.05)
        with pytest.raises(ShootingError):
            shoot(ClosedLoopFlow(loop_of([r * (1 + 1e-3), a])), fp.point, fp.period, max_iter=15)
    # cycles exist on the side the seed branch came from (smaller r)
    k = len(curve.points) // 2
    assert curve.cycle_side[k][0] < 0


def test_flexible_servo_fold_at_the_thesis_value():
    """thesis-3.2 (SPEC §7.1, td = 0.03 s): the fold of the stick-slip cycles (two stick phases per
    period, so the BVP has stick segments with the stick reduction) is at Kc = 4.9845e-4."""
    sc = get_scenario("thesis-3.2-flexible-servo")

    def loop_of(p):
        return closed_loop(sc.resolve({"Kc": float(p[0]), "td": float(p[1])}))
    p0 = np.array([5e-4, 0.03])
    res = search_cycles(ClosedLoopFlow(loop_of(p0)), ([-8.0] * 4, [8.0] * 4), n_initial=4, horizon=400.0,
                        extra_initial=[[6.0, 6.0, 0.0, 0.0]])
    orb = [c for c in res.cycles if c.symmetric and c.stable][0]
    seed = seed_fold(loop_of, orb.point, orb.period, p0, [4e-4, 0.029], [5.6e-4, 0.031])
    assert seed["prob"].bvp.seq.stick_phases() == 2
    # the thesis value has 5 significant digits: half a unit of the last one
    assert abs(seed["p"][0] - 4.9845e-4) < 5e-9
    # the branch was followed to smaller Kc: cycles exist above the fold (cycling ends below it)
    assert seed["direction"] < 0
    # shooting: a cycle 1e-3 (relative) above the fold, none 1e-3 below
    X, p = seed["X"], seed["p"]
    x0, T = seed["prob"].bvp.states(X)[0], seed["prob"].bvp.period(X)
    above = shoot(ClosedLoopFlow(loop_of([p[0] * (1 + 1e-3), p[1]])), x0, T, tol=1e-10)
    assert above.stick_phases == 2
    with pytest.raises(ShootingError):
        shoot(ClosedLoopFlow(loop_of([p[0] * (1 - 1e-3), p[1]])), x0, T, max_iter=15)
