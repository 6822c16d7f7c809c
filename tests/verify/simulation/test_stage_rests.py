"""The two-contact stage below its onset of cycling comes to rest, without chattering.

At comp_scale = 0.99, k = 200 N/m (below the chart's bracket of the onset of cycling, ≈ 1.0,
``tests/end_to_end/test_chart_vs_bifurcate_p_contacts.py``) carriage 1 comes to rest with its
held force at the static level Fs = 1.5 N, the end of its rest interval; evaluated on the
integrated state it wanders by ~1e−10 N about Fs (integration noise; the band of what the
integration resolves in it is 2.5e−9 to 1.2e−8 N for these starts).  A hold rule whose exit
test is stricter than its hold test (a band on arrival, the exact inequality on exit) released
and re-held that contact twenty to forty times a second at a state frozen to the integration
accuracy: ~4800 events in 120 s, ~210 in the last 5 s.  The one hold rule
(``_kernels.hold_margins``: the same margins hold a value and release it, with the band of what
the integration resolves in it) rests: 8–15 events, none after 6 s, also over 600 s.

Reference (independent of the hold rule): a trajectory that comes to rest has no event once at
rest and ends with both carriage velocities exactly 0 (held contacts are projected onto v = 0).
The approach to rest of these starts is a few crossings and stick-slip transitions per
carriage (8–15 events, also with the unit encoding's earlier rule of a band of 100·rtol on
arrival and on exit); the bound of 40 events in 120 s (one every 3 s) allows for a different but
finite approach and is two orders of magnitude below the chatter.
"""
from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.simulator import simulate

# the six starts of the chart test (the scenario's two initial states and four random ones)
from tests.end_to_end.test_chart_vs_bifurcate_p_contacts import _starts

STAGE, K = "two-contact-stage-scenario", 200.0
T_END = 120.0        # s: the horizon over which the chatter made ~4800 events
MAX_EVENTS = 40      # over the whole run (module docstring)
T_QUIET = 60.0       # s: no event after this time


@pytest.mark.parametrize("i", range(6))
def test_stage_below_onset_rests_without_chatter(i: int) -> None:
    loop = wb.closed_loop(get_scenario(STAGE).resolve({"comp_scale": 0.99, "k": K}))
    tr = simulate(loop, _starts()[i], T_END)
    assert tr.completed, tr.status
    times = np.asarray(tr.event_times())
    assert len(times) <= MAX_EVENTS, (len(times), np.diff(times[-5:]))
    assert not np.any(times > T_QUIET), times[times > T_QUIET][:10]
    assert np.all(tr.final_state[2:4] == 0.0)        # both carriages at rest
