"""The hybrid (multi-segment) BVP of periodic orbits against shooting (orbits.py)."""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models.scenario import get_scenario
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.assemble import closed_loop
from workbench.verify.orbits.hybrid_bvp import LoopStructure, _branch_expr, hybrid_orbit, loop_data
from workbench.verify.orbits.shooting import ClosedLoopFlow, shoot
from workbench.verify.orbits.search import search_cycles

# SPEC §7.3 (thesis §4.4, Table 4.3): the pole sets of the thesis-4.4 scenario that cycle
TABLE_43 = {
    "set1": {},
    "set2": {"po_re": -6.519, "po_im": 1.260},
    "set3": {"pc_re": -7.0, "pc_im": 3.0, "po_re": -12.0, "po_im": 4.0},
}


def _table43_cycle(overrides):
    loop = closed_loop(get_scenario("thesis-4.4-rotating-arm").resolve(overrides))
    res = search_cycles(ClosedLoopFlow(loop), ([-4, -4, -4, -4], [4, 4, 4, 4]), n_initial=4,
                        horizon=60.0, extra_initial=[[3.1, 0.0, 3.0, 0.0]])
    assert res.cycles, res.to_dict()
    # refined tightly so that the comparison measures the BVP, not the shooting tolerance
    fl = ClosedLoopFlow(loop, rtol=1e-12, atol=1e-14)
    return loop, [shoot(fl, c.point, c.period, tol=1e-12) for c in res.cycles]


@pytest.mark.parametrize("name", sorted(TABLE_43))
def test_bvp_floquet_multipliers_equal_shootings_on_table_43_cycles(name):
    loop, orbits = _table43_cycle(TABLE_43[name])
    for orb in orbits:
        for half in ((True, False) if orb.symmetric else (False,)):
            ho = hybrid_orbit(loop, orb.point, orb.period, half=half)
            assert ho.bvp.seq.half is half
            # same orbit: period and the starting state lies on the shooting orbit
            assert ho.period == pytest.approx(orb.period, rel=1e-8)
            sh = np.sort_complex(orb.multipliers)
            bv = np.sort_complex(ho.multipliers)
            # the acceptance tolerance (RK4 end-state error ≤ 1e-12 per segment)
            assert np.max(np.abs(sh - bv)) < 1e-6, (sh, bv)
            assert abs(ho.multipliers[np.argmin(np.abs(ho.multipliers - 1))] - 1) < 1e-6
            # the solution is a true Filippov orbit: no guard is crossed inside a segment
            assert ho.bvp.inside_margin(ho.X, ho.D) > 0


def test_mode_sequence_of_a_point_sitting_on_its_first_event(monkeypatch):
    """A BVP start state lies on a switching surface; whether the simulation from it records that
    event at t ≈ 0 (and again one period later) is decided by rounding. Both records give the
    same segments (the duplicate at the end of the period is dropped)."""
    import dataclasses

    from workbench.verify.orbits.hybrid_bvp import mode_sequence
    from workbench.verify.simulation import simulator

    loop, orbits = _table43_cycle(TABLE_43["set1"])
    orb = orbits[0]
    real = simulator.simulate
    plain, _, _ = mode_sequence(loop, orb.point, orb.period, half=False)
    tr = real(loop, orb.point, orb.period, rtol=1e-11, atol=1e-13)
    first = tr.events[0]
    # start on the first event's state; the record then ends with that event one period later
    start = np.asarray(first.z)

    def with_event_at_start(lp, z0, t_end, **kw):
        out = real(lp, z0, t_end, **kw)
        last = out.events[-1]
        assert abs(last.t - t_end) < 1e-6 * t_end and last.kind == first.kind
        return dataclasses.replace(out, events=[dataclasses.replace(last, t=1e-15), *out.events])

    monkeypatch.setattr(simulator, "simulate", with_event_at_start)
    seq, xs, durs = mode_sequence(loop, start, orb.period, half=False)
    assert seq.m == plain.m and len(durs) == plain.m
    assert durs.sum() == pytest.approx(orb.period, rel=1e-9)
    k = [s.mode for s in plain.segments].index(seq.segments[0].mode)
    assert seq.segments == plain.segments[k:] + plain.segments[:k]   # the same cycle of segments


def test_casadi_branch_twin_agrees_with_the_kernel():
    import casadi as ca
    s = ca.SX.sym("s")
    rows = [[0, 0.4, 0.5, 0.1, 1, 0.02], [1, 0.4195, 0.5005, 0.15, 2, 0.071], [2, 0.39, 0.57, 0.07, 1, 0.0],
            [1, 0.38, 0.51, 0.08, 1.0, 0.079], [2, 0.3, 0.5, 0.2, 2.0, 0.01]]
    for row in rows:
        kind, fc, fs, vs, dl, fv = row
        f = ca.Function("g", [s], [_branch_expr(ca, kind, dl, fc, fs, vs, fv, s)])
        L = np.array([row, row], dtype=float)
        for sv in (1e-6, 0.01, 0.1, 0.5, 2.0):
            assert float(f(sv)) == pytest.approx(K.branch_g(L, 0, sv), rel=1e-14, abs=1e-15)


def test_loop_data_layout():
    loop = closed_loop(get_scenario("thesis-4.4-rotating-arm").resolve({}))
    st = LoopStructure.of(loop)
    D = loop_data(loop)
    assert D.size == st.n_data
    assert np.array_equal(D[:16].reshape(4, 4), loop.A)
    assert st.gd_zero and st.has_comp and not st.merged
