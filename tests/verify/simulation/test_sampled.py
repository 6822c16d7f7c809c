"""Sampled-data simulation (workbench.verify.simulation.sampled): discrete controller, ZOH, quantisation,
exact plant friction (SPEC §6 laboratory set-up).

Reference values are the exact continuous Filippov simulation of the same scenario
(workbench.verify.simulation.simulator) and closed-form facts (a stuck body with |u| < Fs does not move).
Tolerances are stated next to each assertion with the reason (ZOH is a first-order hold of the
control, so trajectory differences to the continuous loop scale with T = 1/f_s).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from workbench.models.scenario import builtin_scenarios, get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.assemble_multi import scenario_loop
from workbench.verify.simulation.sampled import (ENCODER_RESOLUTION, continuous_equivalent, controller_form,
                                      discretise, plant_loop, simulate_sampled)
from workbench.verify.simulation.simulator import simulate

ARM = "thesis-6.5-rotating-arm"
Q = ENCODER_RESOLUTION




# ------------------------------------------------------------------------------- equations
@pytest.mark.parametrize("name", builtin_scenarios())
def test_discrete_controller_is_the_assembled_loop_in_the_limit(name):
    """T → 0 with exact measurements the generic controller form is assemble.py's closed loop
    (same A, b, c, d, g; h for S3–S5 — S6 is merged there and needs no value at v = 0); for p
    contacts the loop of assemble_multi (A, B, C, D, G, H)."""
    r = get_scenario(name).resolve()
    ce = continuous_equivalent(controller_form(r), r.plant)
    if r.plant.contacts > 1:   # p contacts: the p-contact ClosedLoop of assemble (its A … H)
        loop = scenario_loop(r)
        keys = ["A", "B", "C", "D", "G", "H"]
    else:
        loop = closed_loop(r)
        keys = ["A", "b", "c", "d", "g"] + (["h"] if r.structure != "S6" else [])
    for k in keys:
        ref = getattr(loop, k)
        scale = max(1.0, float(np.max(np.abs(ref))))
        assert np.max(np.abs(ce[k] - ref)) <= 1e-12 * scale, (name, k)


def test_discretisations_match_expm_to_their_order(arm):
    r, _ = arm
    form = controller_form(r)
    for T in (1e-3, 1e-4):
        zoh = discretise(form, T, "zoh")
        assert np.allclose(zoh.Phi, scipy.linalg.expm(form.Fo * T), rtol=0, atol=1e-13)
        # local errors: Euler O(T²), Tustin O(T³) (‖Fo‖T ≈ 0.4 and 0.04 here)
        nF = np.linalg.norm(form.Fo, 2) * T
        eu = discretise(form, T, "euler")
        tu = discretise(form, T, "tustin")
        assert np.linalg.norm(eu.Phi - zoh.Phi, 2) <= nF ** 2
        assert np.linalg.norm(tu.Phi - zoh.Phi, 2) <= nF ** 3


def test_velocity_output_of_flexible_servo_is_a_difference():
    r = get_scenario("thesis-3.2-flexible-servo").resolve()
    form = controller_form(r)
    assert list(form.deriv_of) == [-1, 0]          # link velocity = d/dt link position
    tr = simulate_sampled(r, initial_state(r), 0.2)
    reg = tr.regularisation
    assert reg["quantised_outputs"] == ["link pos [rad]"]
    assert "backward difference" in next(iter(reg["velocity_outputs"].values()))
    assert tr.completed


# ------------------------------------------------------------------------------- arguments
@pytest.mark.parametrize("kwargs, name", [
    ({"sample_rate": 0.0}, "sample_rate"), ({"sample_rate": -5000.0}, "sample_rate"),
    ({"sample_rate": math.nan}, "sample_rate"), ({"quantisation": -1e-5}, "quantisation"),
    ({"quantisation": [-1e-5]}, "quantisation"), ({"delay_samples": -1}, "delay_samples"),
    ({"delay_samples": 0.5}, "delay_samples"), ({"observer": "bilinear"}, "observer"),
    ({"velocity_outputs": "tacho"}, "velocity_outputs"), ({"engine": "gpu"}, "engine"),
])
def test_bad_arguments_are_one_line_value_errors(arm, kwargs, name):
    r, z0 = arm
    with pytest.raises(ValueError) as exc:
        simulate_sampled(r, z0, 0.01, **kwargs)
    msg = str(exc.value)
    assert msg.startswith(name + ":") and "\n" not in msg


def test_bad_initial_state_and_horizon(arm):
    r, z0 = arm
    with pytest.raises(ValueError, match="^z0:"):
        simulate_sampled(r, z0[:3], 0.01)
    with pytest.raises(ValueError, match="^t_end:"):
        simulate_sampled(r, z0, -1.0)


# ------------------------------------------------------------------------------- physics
def test_body_at_rest_with_small_input_stays_at_rest():
    """S6 with α = 0: u = −Kp·q_meas is constant while the measured position does not change;
    with |u| = 0.45 < Fs = 0.5005 the stuck arm must not move at all (exactly), quantised or not."""
    r = get_scenario("thesis-7.5-inexact").resolve({"alpha": 0.0, "Kp": 1.0, "Kd": 0.2})
    for q in (0.0, Q):
        tr = simulate_sampled(r, [0.45, 0.0], 1.0, quantisation=q)
        assert tr.completed
        assert np.all(tr.z[:, 0] == 0.45) and np.all(tr.z[:, 1] == 0.0)
        assert tr.events == []
        u = tr.stats["u"]
        assert np.all(u == u[0]) and abs(u[0]) < 0.5005
        assert tr.stats["samples_at_rest_skipped"] == tr.stats["samples"] - 2   # first, last


def test_converges_to_continuous_exact_as_rate_increases(arm, arm_exact):
    """No quantisation, rates 1, 5, 20 kHz: the ZOH loop tends to the continuous exact one.

    Measured (10 s): max |Δangle| = 6.6e-3, 1.1e-3, 2.4e-4 rad, i.e. ≈ 5–7·T rad/s (first order
    in T as a zero-order hold should be).  Final errors: with the exact stick-leaving rule
    (before it, 1.2e-8 and 1.4e-9 rad were stuck inside the simulator's force band)
    the runs end at the set-point to 3e-12 rad (1 kHz, still creeping) and ≈ 1e-16 rad.  Asserted: strict decrease
    of Δ, first-order bound Δ ≤ 10·T, ratio per step ≤ 0.35 (O(T) predicts 0.2 for ×5 and 0.25
    for ×4), final errors decreasing or all below 1e-10 rad (creep and round-off, far below any
    steady-state bound), and the 20 kHz run within 1e-6 rad of the set-point like the
    continuous loop.
    """
    r, z0 = arm
    tt = np.linspace(0.0, 10.0, 2001)
    xe = arm_exact.at(tt)[:, 0]
    diffs, finals = [], []
    for fs in (1000.0, 5000.0, 20000.0):
        tr = simulate_sampled(r, z0, 10.0, sample_rate=fs, quantisation=0.0)
        assert tr.completed and tr.method == "sampled"
        d = float(np.max(np.abs(tr.at(tt)[:, 0] - xe)))
        diffs.append(d)
        finals.append(abs(tr.final_state[0]))
        assert d <= 10.0 / fs
    assert diffs[1] < 0.35 * diffs[0] and diffs[2] < 0.35 * diffs[1]
    assert (finals[0] > finals[1] > finals[2]) or max(finals) < 1e-10
    assert finals[2] < 1e-6 and abs(arm_exact.final_state[0]) < 1e-6


def test_lab_setting_ends_within_two_quantisation_steps(arm):
    """5 kHz, encoder quantisation 3.835e-5 rad (SPEC §6), 20 s.

    The loop cannot resolve positions inside one encoder cell; it comes to rest pinned at a
    rounding threshold e = ±(j + ½)·q of the mid-tread quantiser, where the reading toggles and
    the torque alternates between about −Fs⁻ and +Fs⁺ with position ripple ≈ 1e-5·q (a
    quantisation-induced hunting at rest).  Before that it may hunt in a stick-slip cycle of up
    to ≈ 15 q for several seconds.  In 16 perturbed runs (|Δx0| ≤ 1e-3 rad) every one ended at
    j ∈ {0, 1} by t = 15 s, so we assert |e| ≤ 2q on [15, 20] s and a final error within 1e-3·q
    of a half-integer multiple of q.
    """
    r, z0 = arm
    tr = simulate_sampled(r, z0, 20.0)
    assert tr.completed
    assert tr.regularisation["quantisation"] == [Q]
    late = tr.t >= 15.0
    assert np.max(np.abs(tr.z[late, 0])) <= 2 * Q
    e = tr.final_state[0] / Q
    assert abs(e) <= 2.0
    assert abs((e - 0.5) - round(e - 0.5)) <= 1e-3


def test_uncompensated_loop_stalls_like_the_continuous_one(arm):
    """comp_scale = 0: the continuous exact loop sticks once at e = −0.36249 rad (inside its
    equilibrium set); the sampled one must stall too, with an error differing by O(T): measured
    1.7e-3, 3.4e-4, 8.4e-5 rad at 1, 5, 20 kHz; asserted ≤ 1e-3 rad at 5 kHz with the encoder."""
    r0 = get_scenario(ARM).resolve({"comp_scale": 0})
    _, z0 = arm
    ref = simulate(closed_loop(r0), z0, 10.0)
    tr = simulate_sampled(r0, z0, 10.0)
    assert tr.completed
    assert tr.final_state[1] == 0.0 and tr.final_mode // 10 == 0          # stuck
    assert tr.event_counts()["slip_to_stick"] == ref.event_counts()["slip_to_stick"] == 1
    assert abs(tr.final_state[0] - ref.final_state[0]) <= 1e-3
    assert abs(ref.final_state[0]) > 0.3                                   # it is a real stall


def test_overcompensated_s6_reaches_the_extremal_equilibrium():
    """S6, α = 1.2, Kp = 1, Kd = 0.8 from 0.5 rad: the continuous loop ends at the extremal
    equilibrium −(α − 1)Fs/Kp ≈ −0.1001 [7.12]; the sampled loop with an exact velocity
    measurement (and the at-zero rule clip(−Kp q)) must end there too (to 1e-3 rad)."""
    r = get_scenario("thesis-7.5-inexact").resolve({"alpha": 1.2, "Kp": 1.0, "Kd": 0.8})
    ref = simulate(closed_loop(r), [0.5, 0.0], 10.0)
    tr = simulate_sampled(r, [0.5, 0.0], 10.0, quantisation=0.0, velocity_outputs="exact")
    assert abs(ref.final_state[0] + 0.2 * 0.5005) < 1e-3
    assert abs(tr.final_state[0] - ref.final_state[0]) < 1e-3


# ------------------------------------------------------------------------------- engine, layout
def test_fast_kernel_engine_matches_public_simulate(arm):
    r, z0 = arm
    a = simulate_sampled(r, z0, 0.5, quantisation=0.0, engine="kernel")
    b = simulate_sampled(r, z0, 0.5, quantisation=0.0, engine="simulate")
    assert a.stats["engine"] == "kernel" and b.stats["engine"] == "simulate"
    assert np.allclose(a.final_state, b.final_state, rtol=1e-9, atol=1e-10)
    assert np.allclose(a.stats["u"], b.stats["u"], rtol=1e-9, atol=1e-10)
    assert a.event_counts() == b.event_counts()


def test_trajectory_layout_and_report():
    r = get_scenario("thesis-5.5-reduced-order").resolve()
    z0 = initial_state(r)
    tr = simulate_sampled(r, z0, 0.2, delay_samples=1, observer="tustin")
    assert tr.completed and tr.z.shape[1] == 3 == len(z0)
    assert np.all(np.diff(tr.t) >= 0) and tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(0.2)
    assert np.array_equal(tr.final_state, tr.z[-1])
    assert tr.z[0, 2] == z0[2]                                  # displayed estimate q̂̇(0)
    reg = tr.regularisation
    assert reg["sample_rate_hz"] == 5000.0 and reg["hold"] == "zero-order"
    assert "exact" in reg["friction"] and reg["delay_samples"] == 1
    assert reg["observer_discretisation"].startswith("bilinear")
    assert len(tr.stats["u"]) == tr.stats["samples"] == 1001
    assert tr.stats["u"][0] == 0.0                              # nothing applied before t_1
    # the observer column is piecewise constant between sample instants
    ts = tr.stats["sample_times"]
    k = np.searchsorted(ts, tr.t, side="right") - 1
    inner = (tr.t > ts[k]) & (k + 1 < len(ts))
    assert np.all(tr.zdot[:, 2] == 0.0)
    for i in np.where(inner)[0][:200]:
        j = np.searchsorted(tr.t, ts[k[i]], side="right") - 1
        assert tr.z[i, 2] == tr.z[j, 2]


def test_plant_loop_holds_the_input():
    r = get_scenario(ARM).resolve()
    pl = plant_loop(r.plant)
    assert pl.nz == 3 and np.all(pl.A[2] == 0) and pl.b[2] == 0 and pl.c[2] == 0
    tr = simulate(pl, [0.0, 0.0, 0.3], 0.5)          # |u| < Fs⁺ = 0.57: exact rest
    assert np.all(tr.z[:, :2] == 0.0) and np.all(tr.z[:, 2] == 0.3)
