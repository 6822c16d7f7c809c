"""The forces a run applied, as plotted (plots.forces_along / ClosedLoop.forces_along).

Reference: the field the simulator stored with every point (``Trajectory.zdot``, the kernel's
ż in the mode it was in) must be A z − b F + d·(s·F̂) with exactly these forces; and after the
loop rests with its compensation held on w = 0 the compensation is s·clip(h·z) [6.11], not the
±s·F̂(0±) a sign(w) of the noise-level state would give (the force band the demo plot showed
before 2026-12-17).
"""
from __future__ import annotations

import numpy as np

from workbench.models.scenario import get_scenario
from workbench.plots import forces_along
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.simulator import simulate


def test_forces_reproduce_the_stored_field_and_the_held_rest_value() -> None:
    r = get_scenario("thesis-6.5-rotating-arm").resolve()
    loop = closed_loop(r)
    tr = simulate(loop, initial_state(r), 20.0)
    F, comp = forces_along(loop, tr)
    z = np.asarray(tr.z)
    field = z @ loop.A.T - np.outer(F, loop.b) + np.outer(comp, loop.d)
    # the same arithmetic as the kernel up to summation order: relative 1e-12 of the field size
    scale = np.max(np.abs(tr.zdot)) + 1.0
    assert np.max(np.abs(field - np.asarray(tr.zdot))) < 1e-12 * scale
    held = np.asarray(tr.modes) % 10 == K.COMP_ZERO
    assert held.any() and held[-1]                      # it rests with F̂ held on w = 0
    lo, hi = loop.comp_rest_interval()
    expected = loop.comp_scale * np.clip(z[held] @ loop.h, lo, hi)
    assert np.array_equal(comp[held], expected)
    assert abs(comp[-1]) < 1e-9                         # clip(h·z) at the origin
    # point by point the same as ClosedLoop.forces
    k = len(z) // 2
    assert (F[k], comp[k]) == loop.forces(z[k], int(tr.modes[k]))
