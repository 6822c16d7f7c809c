"""The two-contact stage below its onset of cycling comes to rest, without chattering.

At comp_scale = 0.99, k = 200 N/m (below the chart's bracket of the onset of cycling, ≈ 1.0,
``tests/end_to_end/test_chart_vs_bifurcate_p_contacts.py``) carriage 1 comes to rest with its
held force at the static level Fs = 1.5 N, the end of its rest interval, while the held force
still creeps up by ~3e−11 N/s.  A hold rule whose exit test is stricter than its hold test (a
band on arrival, the exact inequality on exit) released and re-held that contact twenty to
forty times a second at a state frozen to the integration accuracy: ~4800 events in 120 s,
~210 in the last 5 s.  The one hold rule (``_kernels.hold_margins``: the same margins hold a
value and release it, with the band of what the integration resolves in it) rests.

Reference (independent of the hold rule): a trajectory that comes to rest has no event once at
rest and ends with both carriage velocities exactly 0 (held contacts are projected onto v = 0).
The approach to rest of these starts is a few crossings and stick-slip transitions per
carriage (8–15 events over the whole run with the unit encoding's earlier band-in, band-out
rule); the bound of 40 events in 120 s (one every 3 s) allows for a different but finite
approach and is two orders of magnitude below the chatter.
"""
from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.simulator import simulate

STAGE, K = "two-contact-stage-scenario", 200.0
T_END = 120.0        # s: long enough that a creep of 3e−11 N/s would cross a band of 100·rtol·Fs
MAX_EVENTS = 40      # over the whole run (module docstring)
T_QUIET = 60.0       # s: no event after this time


def _starts() -> list[np.ndarray]:
    """The scenario's two initial states and two random ones (as the chart test draws them)."""
    sc = get_scenario(STAGE)
    out = [np.array(list(ic.x0) + list(ic.xhat0), float) for ic in sc.initial]
    rng = np.random.default_rng(1)
    for _ in range(2):
        x = rng.uniform(-1, 1, 4) * [0.05, 0.05, 0.2, 0.2]
        out.append(np.concatenate([x, x + rng.uniform(-1, 1, 4) * [0.01, 0.01, 0.05, 0.05]]))
    return out


@pytest.mark.parametrize("i", range(4))
def test_stage_below_onset_rests_without_chatter(i: int) -> None:
    loop = wb.closed_loop(get_scenario(STAGE).resolve({"comp_scale": 0.99, "k": K}))
    tr = simulate(loop, _starts()[i], T_END)
    assert tr.completed, tr.status
    times = np.asarray(tr.event_times())
    assert len(times) <= MAX_EVENTS, (len(times), np.diff(times[-5:]))
    assert not np.any(times > T_QUIET), times[times > T_QUIET][:10]
    assert np.all(tr.final_state[2:4] == 0.0)        # both carriages at rest
