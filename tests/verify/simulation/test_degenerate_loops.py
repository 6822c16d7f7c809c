"""Degenerate loops: the exact simulator resolves them or stops at once, never spins.

Found on 2026-12-17: a loop with g = c and d = b (a relay compensation at the measured velocity,
not merged) started at rest gave NaN Filippov forces in (stick, w = 0 sliding) — the two
constraints c·ż = 0 and g·ż = 0 are one condition, so the 2×2 system for (F, Fh) is singular —
and the kernel then rejected NaN steps until the wall-time limit.
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models.friction import Coulomb
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation._event_loop import run_chunk
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.simulator import simulate

A = np.array([[0.0, 1.0], [-1.0, -1.0]])
V = np.array([0.0, 1.0])
ROW = Coulomb(0.1).kernel_params()


def test_dependent_stick_and_sliding_constraints_break_away_like_the_net_force() -> None:
    """g = c, d = b: at rest only F − Fh is fixed.  At z = (1, 0) the spring pulls with
    c·A z = −1, more than friction (0.1) and the compensation relay (s·0.1 = 0.05) can hold
    together, so the mass must slip at once (negative velocity), then settle."""
    loop = ClosedLoop(A=A, b=V, c=V, d=V, g=V, friction=ROW, compensation=ROW, comp_scale=0.5)
    tr = simulate(loop, [1.0, 0.0], 1e-3, max_wall_s=10.0)
    assert str(tr.status) == "completed"
    # slip⁻ from t = 0: v̇ = −1 + 0.1 − 0.05 = −0.95, so v(1 ms) ≈ −0.95e-3; the damping and the
    # spring change v̇ by O(t) = 1e-3 relative over the millisecond, hence rel = 2e-3
    assert tr.final_state[1] == pytest.approx(-0.95e-3, rel=2e-3)
    # held: |c·A z| = 0.01 < 0.1 — the friction takes it all, the state stays put
    held = simulate(loop, [0.01, 0.0], 1.0, max_wall_s=10.0)
    assert str(held.status) == "completed"
    assert np.allclose(held.final_state, [0.01, 0.0], atol=1e-12)


def test_the_same_loop_merged_or_with_another_estimate_runs() -> None:
    merged = ClosedLoop(A=A, b=V, c=V, friction=ROW, compensation=ROW, comp_scale=0.5, merged=True)
    tr = simulate(merged, [1.0, 0.0], 5.0)
    assert str(tr.status) == "completed"
    # g·d = 0 (the compensation does not enter the estimate's derivative): always determined
    other = ClosedLoop(A=A, b=V, c=V, d=V, g=np.array([1.0, 0.0]), friction=ROW,
                       compensation=ROW, comp_scale=0.5)
    assert str(simulate(other, [1.0, 0.0], 5.0).status) == "completed"


def test_a_nan_field_stops_the_kernel_at_once() -> None:
    """A NaN in the packed loop makes the first step size NaN: the compiled loop must return
    ``nonfinite`` instead of rejecting NaN steps until its step budget runs out."""
    loop = ClosedLoop(A=A, b=V, c=V, friction=ROW)
    P = np.array(loop.packed(method=K.METHOD_EXACT, rtol=1e-10, atol=1e-12, eta=1e-5, eps=1e4,
                             kappa=loop.default_kappa(), z_scale=1.0))
    P[1, 0] = np.nan
    nz = 2
    y = np.array([1.0, 0.5])
    st = np.array([0.0, 0.0])
    ist = np.zeros(K.NIST, dtype=np.int64)
    modes = np.array([K.SLIP_POS, K.COMP_NONE], dtype=np.int64)
    cap = 64
    status, n_p, n_e = run_chunk(
        P, y, modes, st, ist, np.zeros((K.ZENO_RINGS, K.ZENO_RING + 1)),
        np.full(K.ZENO_RINGS, -np.inf), 1.0, 1e-10,
        1e-12, None, 1, 100_000, 100, 1e-9, 1.0,
        np.empty(cap), np.empty((cap, nz)), np.empty((cap, nz)), np.empty(cap, dtype=np.int64),
        np.empty(cap), np.empty(cap, dtype=np.int64), np.empty((cap, nz)),
        np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), None)
    assert status == K.ST_NONFINITE
    assert ist[K.I_NSTEP] <= 1          # stopped before (or at) its first step, not 100 000 later


def test_compensation_is_held_on_w_zero_when_the_loop_rests() -> None:
    """The main job's certified design (thesis-6.5, S5: g·d = 0) settles at the origin, where
    w = g·z decays below what the integration resolves.  The exact Filippov solution does nothing
    more; before the rest rule (held F̂ = clip(h·z) [6.11] when |ẇ| ≤ wtol·max(1, ‖A‖∞)) the kernel
    flipped F̂ on integration noise and made ~160 stick/slip pairs and ~115 compensation
    crossings in 20 s, most of them after 5 s at |z| ~ 1e-15."""
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import closed_loop, initial_state

    r = get_scenario("thesis-6.5-rotating-arm").resolve()
    loop = closed_loop(r)
    tr = simulate(loop, initial_state(r), 20.0)
    assert str(tr.status) == "completed"
    late = [e for e in tr.events if e.t > 10.0]
    assert late == []                                  # nothing happens at rest
    assert len(tr.events) < 60                         # the settling itself: 26 events on 2026-12-17
    assert np.max(np.abs(tr.final_state)) < 1e-9       # at the origin (the design's equilibrium)
