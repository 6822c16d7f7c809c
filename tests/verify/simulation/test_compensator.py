"""DiscreteCompensator: the one object the sampled loop runs (workbench.verify.simulation.sampled).

References: the discretisation of :func:`discretise` (the same formulas, so equality is exact),
the sampled simulator called with the equivalent keyword settings (the same loop, so the runs
are bit-identical), and closed forms for the DAC and the saturation (a clipped / rounded value).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.errors import CompensatorError, InputError
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import initial_state
from workbench.verify.simulation.sampled import (ENCODER_RESOLUTION, DiscreteCompensator, controller_form,
                                                 discretise, simulate_sampled)

ARM = "thesis-6.5-rotating-arm"
STAGE = "two-contact-stage-scenario"


@pytest.mark.parametrize("method", ["zoh", "tustin", "euler"])
def test_from_design_is_the_discretised_controller_form(arm, method):
    r, _ = arm
    dc = DiscreteCompensator.from_design(r, rate=2000.0, discretization=method)
    ref = discretise(controller_form(r), 1 / 2000.0, method)
    assert dc.T == 1 / 2000.0 and dc.rate == pytest.approx(2000.0, rel=1e-15)
    for k in ("Phi", "Gamma_u", "Gamma_y", "Gamma_c"):
        assert np.array_equal(getattr(dc, k), getattr(ref, k)), k
    # from a scenario name with the scenario's own gains: the same object as from the resolved one
    dc2 = DiscreteCompensator.from_design(ARM, rate=2000.0, discretization=method)
    assert np.array_equal(dc2.Phi, dc.Phi)


def test_p_contact_design_has_one_compensation_row_per_contact():
    r = get_scenario(STAGE).resolve()
    dc = DiscreteCompensator.from_design(r, rate=1000.0, encoder_step=1e-6)
    assert dc.form.q == r.plant.contacts == 2
    assert dc.system.p == 2
    M = dc.stacked()
    assert M.shape[1] == dc.form.nxi + dc.form.m_ext


def test_simulator_runs_the_compensator_bit_identically_to_the_keyword_form(arm):
    """The keyword API builds the same DiscreteCompensator: both calls are the same loop."""
    r, z0 = arm
    dc = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=ENCODER_RESOLUTION,
                                         delay_samples=1, discretization="tustin")
    a = simulate_sampled(dc, z0, 0.5)
    b = simulate_sampled(r, z0, 0.5, sample_rate=5000.0, quantisation=ENCODER_RESOLUTION,
                         delay_samples=1, observer="tustin")
    assert np.array_equal(a.stats["u"], b.stats["u"])
    assert np.array_equal(a.z, b.z) and np.array_equal(a.t, b.t)


def test_saturation_and_dac_step_shape_the_command(arm):
    r, z0 = arm
    free = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=ENCODER_RESOLUTION)
    tr0 = simulate_sampled(free, z0, 0.2)
    u0 = float(tr0.stats["u"][0])
    sat = 0.5 * abs(u0)                 # half the first unsaturated command: it must clip
    dac = 1e-3                          # 1 mN·m DAC resolution
    dc = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=ENCODER_RESOLUTION,
                                         saturation=sat, dac_step=dac)
    tr = simulate_sampled(dc, z0, 0.2)
    u = np.asarray(tr.stats["u"])
    assert np.max(np.abs(u)) <= sat
    assert float(u[0]) == math.copysign(sat, u0)          # closed form: clip(u0, ±sat)
    unclipped = np.abs(u) < sat
    # every unclipped command is an integer number of DAC steps (to the round-off of k·δ)
    assert np.allclose(u[unclipped] / dac, np.round(u[unclipped] / dac), rtol=0, atol=1e-9)
    assert tr.regularisation["saturation"] == sat and tr.regularisation["dac_step"] == dac


@pytest.mark.parametrize("field,kw", [
    ("rate", {"rate": 0.0}), ("rate", {"rate": float("nan")}), ("rate", {"rate": "5k"}),
    ("dac_step", {"dac_step": -1.0}), ("saturation", {"saturation": 0.0}),
    ("delay_samples", {"delay_samples": 1.5}), ("discretization", {"discretization": "rk4"}),
    ("encoder_step", {"encoder_step": [1e-5, 1e-5, 1e-5]}), ("encoder_step", {"encoder_step": -1e-5}),
    ("velocity_outputs", {"velocity_outputs": "tacho"}),
])
def test_bad_settings_name_the_field(arm, field, kw):
    r, _ = arm
    kw = {"rate": 5000.0} | kw
    with pytest.raises(CompensatorError) as exc:
        DiscreteCompensator.from_design(r, **kw)
    msg = str(exc.value)
    assert msg.startswith(f"{field}:") and "\n" not in msg
    assert isinstance(exc.value, InputError) and exc.value.exit_code == 2


def test_runner_reset_displays_the_observer_estimate(arm):
    """ξ_0 is chosen so that the observer columns at the first sample are the given estimate."""
    r, z0 = arm
    dc = DiscreteCompensator.from_design(r, rate=5000.0)
    run = dc.runner()
    y0 = dc.measure(z0[:2])
    run.reset(y0, z0[2:])
    run.step(y0)
    assert np.allclose(run.z_obs, z0[2:], rtol=0, atol=1e-14)
    simulate_sampled(dc, initial_state(r), 0.01)   # and the loop runs
