"""The compiled sampled-data driver (``simulate_sampled(engine="compiled")``,
workbench.verify.simulation._sampled_kernel) against the Python-driven engine (``"kernel"``).

Both run the same steps in the same order; the compiled one writes the small matrix products as
loops where the Python loop uses BLAS, so they agree to round-off (1e-12 relative to the largest
command: a few ulps per product, not accumulated by the contracting observer) — until a
discontinuity of the loop is decided by such a round-off difference: an encoder reading at an
edge, or the branch of F̂ when w passes within round-off of 0 at rest.  The tests check the
agreement up to the first such sample and that the first difference is one of those jumps.
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models.scenario import get_scenario
from workbench.rate import _sample_states
from workbench.verify.simulation.assemble import initial_state
from workbench.verify.simulation.sampled import ENCODER_RESOLUTION, DiscreteCompensator, simulate_sampled

ARM = "thesis-6.5-rotating-arm"


@pytest.fixture(scope="module")
def arm():
    r = get_scenario(ARM).resolve()
    return r, initial_state(r)


def _pair(dc, z0, t_end):
    a = simulate_sampled(dc, z0, t_end, engine="compiled")
    b = simulate_sampled(dc, z0, t_end, engine="kernel")
    assert a.stats["engine"] == "compiled"
    assert b.stats["engine"] in ("kernel", "kernel (p contacts)")
    return a, b


def test_smooth_case_agrees_to_round_off_over_10_s(arm):
    """No encoder, a 2-sample delay: w never sits at 0 and no reading is quantised."""
    r, z0 = arm
    dc = DiscreteCompensator.from_design(r, rate=5000.0, delay_samples=2, discretization="tustin")
    a, b = _pair(dc, z0, 10.0)
    ua, ub = np.asarray(a.stats["u"]), np.asarray(b.stats["u"])
    assert ua.shape == ub.shape == (50001,)
    assert np.max(np.abs(ua - ub)) <= 1e-12 * np.max(np.abs(ub))
    assert a.event_counts() == b.event_counts()
    assert a.stats["samples_at_rest_skipped"] == b.stats["samples_at_rest_skipped"]
    assert np.allclose(a.final_state, b.final_state, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("q", [0.0, ENCODER_RESOLUTION])
def test_runs_agree_until_a_discontinuity_decides_differently(arm, q):
    r, z0 = arm
    dc = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=q)
    a, b = _pair(dc, z0, 10.0)
    ua, ub = np.asarray(a.stats["u"]), np.asarray(b.stats["u"])
    d = np.abs(ua - ub) / np.max(np.abs(ub))
    i = int(np.argmax(d > 1e-9)) if np.any(d > 1e-9) else len(d)
    assert np.max(d[:i]) <= 1e-12
    if i == len(d):
        return
    if q == 0.0:
        # the branch of F̂ at w = 0: clip(h) to one end of the rest interval or the other
        lo, hi = dc.rest_interval
        assert abs(abs(ua[i] - ub[i]) - (hi[0] - lo[0])) <= 1e-9 or abs(abs(ua[i] - ub[i]) - hi[0]) <= 1e-9 \
            or abs(ua[i] - ub[i]) >= 0.5 * min(hi[0], -lo[0])
    else:
        # an encoder reading: with equal commands up to i − 1 the two plants can only have drifted
        # apart by less than a count (a stick/slip or rest decision at its threshold, hidden by the
        # quantiser); the first different command comes from a reading that differs at i − 1 or i
        _, Sa = _sample_states(a, dc.T)
        _, Sb = _sample_states(b, dc.T)
        reading = lambda S, j: int(np.floor(S[j, 0] / q + 0.5))  # noqa: E731
        assert any(reading(Sa, j) != reading(Sb, j) for j in (i - 1, i)), i


def test_compiled_driver_runs_a_quantised_run_to_its_end(arm):
    """2 s with the encoder: every sample done, the last sample instant stored (timings are in
    benchmarks/bench_sampled.py)."""
    r, z0 = arm
    dc = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=ENCODER_RESOLUTION)
    tr = simulate_sampled(dc, z0, 2.0, engine="compiled")
    assert tr.completed and tr.stats["samples"] == 10001 and tr.stats["engine"] == "compiled"
    assert tr.t[-1] == pytest.approx(2.0, abs=1e-12)


def test_auto_is_the_compiled_driver_where_it_applies(arm):
    """The default engine runs the compiled driver for one contact and the Python controller,
    with the commands of ``engine="compiled"`` bit for bit (the same code path), and the
    Python-driven loop when a ``controller=`` is given."""
    r, z0 = arm
    dc = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=ENCODER_RESOLUTION)
    a = simulate_sampled(dc, z0, 0.5)
    c = simulate_sampled(dc, z0, 0.5, engine="compiled")
    assert a.stats["engine"] == "compiled"
    assert np.array_equal(np.asarray(a.stats["u"]), np.asarray(c.stats["u"]))
    k = simulate_sampled(dc, z0, 0.5, controller=lambda comp: comp.runner())
    assert k.stats["engine"] == "kernel"
