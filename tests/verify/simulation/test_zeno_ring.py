"""One Zeno ring rule for every number of contacts: a ring per unit, in both encodings.

The twisting relay of ``tests/reliability/test_zeno.py`` (v̇ = −Fc·sign(v) − a·sign(x)) is one
contact and one compensation: its events alternate between the two units (v = 0 of the contact,
x = 0 of the compensation) and accumulate at the time T* derived there by hand.  The scalar
path (``simulate``) and the unit encoding of the same loop (``simulate_multi``) count them on
the same rings, one per unit (``_event_loop._unit_of``), so they detect and resolve the
accumulation at the same event; with one ring for all events of the contact against one per
unit, the scalar path would see the 64 events of its ring after half as many of either unit.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests.reliability.test_zeno import twisting, twisting_times
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.multi import simulate_multi
from workbench.verify.simulation.simulator import simulate

# zeno_window 1e−5 s: the window of the per-contact test of the unit encoding (test_multi), in
# which the accumulation of the relay (a = 2, Fc = 1, x0 = 1) is detected near T*.
WINDOW = 1e-5


def test_scalar_path_and_unit_encoding_detect_the_accumulation_at_the_same_event() -> None:
    loop = twisting(2.0, 1.0)
    _, T = twisting_times(1.0, 2.0, 1.0)
    one = simulate(loop, [1.0, 0.0], 10.0, zeno_window=WINDOW, max_wall_s=20.0)
    uni = simulate_multi(ClosedLoop.from_closed_loop(loop), [1.0, 0.0], 10.0, zeno_window=WINDOW,
                         max_wall_s=20.0)
    assert str(one.status) == str(uni.status)
    z1 = [e.t for e in one.events if str(e.kind) == "zeno"]
    zu = [e.t for e in uni.events if str(e.kind) == "zeno"]
    assert z1 and len(z1) == len(zu)
    # the same event sequence up to the first Zeno record: same number of events before it
    n1 = next(i for i, e in enumerate(one.events) if str(e.kind) == "zeno")
    nu = next(i for i, e in enumerate(uni.events) if str(e.kind) == "zeno")
    assert n1 == nu, (n1, nu)
    # both near the hand-derived accumulation time (the ring fills within a window of it)
    assert z1[0] == pytest.approx(T, abs=1e-3) and zu[0] == pytest.approx(z1[0], abs=1e-9)
    assert [str(e.kind) for e in one.events][:n1 + 1] == [str(e.kind) for e in uni.events][:nu + 1]
