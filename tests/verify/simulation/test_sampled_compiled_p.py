"""The compiled sampled-data driver for p contacts (``simulate_sampled(engine="compiled")`` on
the two-contact stage: two contacts on one input, and on a stacked pair of one-contact systems:
two contacts, two inputs; the unit encoding of the event loop) against
the Python-driven engine (``"kernel"``: the per-sample update in Python around a resumed
``MultiRun``).

Both run the same steps in the same order; the compiled one writes the matrix products as loops
where the Python loop uses BLAS, so they agree to round-off (1e-12 relative to the largest
command: a few ulps per product and sample, not accumulated by the contracting observer) until a
discontinuity of the loop is decided by such a difference (an encoder reading at an edge, the
branch of F̂ at w ≈ 0).  Without an encoder nothing of that kind is met on the stage's run, so
the whole run must agree; the event sequence (kinds, contacts, times) too.
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import initial_state
from workbench.verify.simulation.sampled import (DiscreteCompensator, sampled_system, simulate_sampled,
                                                 stack_sampled)

from .test_sampled_compiled import _pair

STAGE = "two-contact-stage-scenario"


@pytest.fixture(scope="module")
def stage():
    r = get_scenario(STAGE).resolve()
    return r, initial_state(r)


@pytest.mark.parametrize("kw", [dict(encoder_step=0.0),
                                dict(encoder_step=0.0, delay_samples=2, discretization="tustin")],
                         ids=["zoh", "tustin, 2-sample delay"])
def test_the_compiled_driver_reproduces_the_python_loop_for_two_contacts(stage, kw):
    r, z0 = stage
    dc = DiscreteCompensator.from_design(r, rate=5000.0, **kw)
    a, b = _pair(dc, z0, 2.0)
    ua, ub = np.asarray(a.stats["u"]), np.asarray(b.stats["u"])
    assert ua.shape == ub.shape == (10001,)            # the stage's one input, every sample
    assert np.max(np.abs(ua - ub)) <= 1e-12 * np.max(np.abs(ub))
    assert a.event_counts() == b.event_counts()
    assert a.event_counts()["slip_to_stick"] > 10      # the run sticks and slips: events are met
    assert [(e.kind, e.contact, e.compensation) for e in a.events] == \
        [(e.kind, e.contact, e.compensation) for e in b.events]
    ta = np.array([e.t for e in a.events])
    tb = np.array([e.t for e in b.events])
    assert np.max(np.abs(ta - tb)) <= 1e-9             # event times: the root finder's tolerance
    assert a.stats["samples_at_rest_skipped"] == b.stats["samples_at_rest_skipped"]
    assert np.allclose(a.final_state, b.final_state, rtol=1e-9, atol=1e-12)
    assert a.final_mode == b.final_mode


def test_auto_runs_p_contacts_on_the_compiled_driver(stage):
    r, z0 = stage
    tr = simulate_sampled(r, z0, 0.05)
    assert tr.stats["engine"] == "compiled"
    assert "compiled driver" in tr.stats["engine_note"]


def test_the_compiled_driver_skips_the_samples_at_rest_like_the_python_loop(stage):
    # the lab set-up (encoder on): the stage comes to rest, and from then on every sample is
    # skipped by the rest test (both contacts held, forces strictly inside, field zero)
    r, z0 = stage
    dc = DiscreteCompensator.from_design(r, rate=5000.0)
    a, b = _pair(dc, z0, 3.0)
    assert a.stats["samples_at_rest_skipped"] > 0
    assert a.stats["samples_at_rest_skipped"] == b.stats["samples_at_rest_skipped"]
    assert a.status == b.status


def test_two_inputs_and_a_delay_line_on_the_compiled_driver():
    # the §6.5 arm and the flexible servo sampled together (stack_sampled): two held inputs,
    # each with its own delay line entries, one p = 2 plant
    ra, rb = (get_scenario(n).resolve() for n in ("thesis-6.5-rotating-arm", "thesis-3.2-flexible-servo"))
    za, zb = initial_state(ra), initial_state(rb)
    a, b = sampled_system(ra), sampled_system(rb)
    pair = stack_sampled(a, b)
    assert pair.form.r == 2
    z0 = np.r_[za[:a.n], zb[:b.n], za[a.n:], zb[b.n:]]
    dc = DiscreteCompensator.from_system(pair, 2000.0, encoder_step=0.0, delay_samples=3)
    x, y = _pair(dc, z0, 3.0)
    ux, uy = np.asarray(x.stats["u"]), np.asarray(y.stats["u"])
    assert ux.shape == uy.shape == (6001, 2)
    assert np.max(np.abs(ux - uy)) <= 1e-12 * np.max(np.abs(uy))
    assert np.all(ux[:3] == 0.0)                       # the delay line starts empty
    assert [(e.kind, e.contact) for e in x.events] == [(e.kind, e.contact) for e in y.events]
    assert any(e.contact == 1 and str(e.kind) == "slip_to_stick" for e in x.events)
    assert np.allclose(x.final_state, y.final_state, rtol=1e-9, atol=1e-12)
