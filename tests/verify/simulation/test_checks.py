"""Trajectory checks on synthetic trajectory-like objects (anything with .t and .z).

Reference values are analytic properties of the synthetic signals (period 2π/ω, amplitude,
decay factor per period); tolerances are set by the sampling step h of the synthetic data
(linear interpolation of a crossing: O(h²·ω²) relative in time; sampled peak of a sinusoid:
1 − cos(ωh/2) ≤ h²ω²/8 relative in amplitude).
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from workbench.verify.simulation import checks as C
from workbench.verify.equilibria import sets as E

H = 0.01  # sampling step of the synthetic data [s]


def traj(t, *cols, **extra):
    return SimpleNamespace(t=np.asarray(t), z=np.column_stack(cols), **extra)


def test_sinusoid_is_oscillating():
    w, a = 2.0, 0.3
    t = np.arange(0, 40 + H, H)
    tr = traj(t, a * np.sin(w * t), a * w * np.cos(w * t))
    r = C.detect_oscillation(tr, position_index=0)
    assert r.oscillating and r.periodic, r.reason
    # crossing times by linear interpolation: error ≤ h²ω²/8·(1/ω) per crossing ≪ 1e-4
    assert r.period == pytest.approx(2 * math.pi / w, rel=1e-4)
    # sampled extremes of a sinusoid: relative error ≤ (hω)²/8 = 5e-5
    assert r.amplitude == pytest.approx(a * w, rel=1e-4)
    assert r.position_amplitude == pytest.approx(a, rel=1e-4)
    assert r.decay_ratio == pytest.approx(1.0, abs=1e-4)
    assert r.n_crossings >= 6  # 20 s window / π s period
    assert r.window == (pytest.approx(20.0, abs=H), pytest.approx(40.0, abs=1e-9))
    json.dumps(r.to_dict())


def test_decaying_exponential_is_not_oscillating():
    t = np.arange(0, 40 + H, H)
    tr = traj(t, np.exp(-t), -np.exp(-t))
    r = C.detect_oscillation(tr)
    assert not r.oscillating and r.n_crossings == 0


def test_damped_oscillation_is_not_oscillating():
    """x = e^{−0.2t} sin t: amplitude ratio per period e^{−0.4π} ≈ 0.285, far below 1 − 0.05."""
    t = np.arange(0, 40 + H, H)
    x = np.exp(-0.2 * t) * np.sin(t)
    v = np.gradient(x, t)
    r = C.detect_oscillation(traj(t, x, v), amp_tol=0.0)
    assert not r.oscillating
    assert "decays" in r.reason
    n_cycles = len(r.cycle_amplitudes) - 1
    # ratio of last to first cycle amplitude ≈ e^{−0.2·2π·n}; peaks shift slightly within a
    # cycle of a damped signal, so 10 % relative
    assert r.decay_ratio == pytest.approx(math.exp(-0.2 * 2 * math.pi * n_cycles), rel=0.1)


def test_stalled_trajectory_is_not_oscillating():
    """Oscillates (ω = 5 rad/s, ~8 cycles) until t = 10 s, then sticks (v ≡ 0, x frozen)."""
    t = np.arange(0, 40 + H, H)
    x = np.where(t < 10, np.sin(5 * t), np.sin(50.0))
    v = np.where(t < 10, 5 * np.cos(5 * t), 0.0)
    r = C.detect_oscillation(traj(t, x, v))
    assert not r.oscillating and r.n_crossings == 0
    # with the whole horizon analysed the crossings are seen, but they stopped long ago
    r = C.detect_oscillation(traj(t, x, v), tail=1.0)
    assert not r.oscillating and "stopped" in r.reason


def test_stick_slip_cycle_is_oscillating():
    """A stick-slip-like velocity (exactly 0 while |sin t| < 0.3): one crossing per cycle is
    counted when the stick stretch is left; period 2π."""
    t = np.arange(0, 60 + H, H)
    s = np.sin(t)
    v = np.where(np.abs(s) < 0.3, 0.0, s)
    x = np.cumsum(v) * H
    r = C.detect_oscillation(traj(t, x, v))
    assert r.oscillating, r.reason
    # the exit of a stick stretch is located to one sample: period error ≤ h
    assert r.period == pytest.approx(2 * math.pi, abs=2 * H)


def test_event_rounding_noise_is_not_a_crossing():
    """The simulator stores the state twice at an event; rounding can leave v = +3e-15 before
    and −4e-31 after a crossing (seen on the thesis-4.4 limit cycle). Such a pair inside the
    Schmitt band must not add crossings: the period stays 2π/ω (not half of it)."""
    w = 2.0
    t = np.arange(0, 40 + H, H)
    v = np.cos(w * t)
    # insert duplicated samples with sign noise at every downward zero of cos
    tz = (np.arange(0, 30) * 2 + 1) * math.pi / (2 * w)
    tz = tz[tz < 40]
    tt = np.concatenate([t, tz, tz, tz])
    vv = np.concatenate([v, np.full_like(tz, 3e-15), np.full_like(tz, -4e-31),
                         np.full_like(tz, 2e-15)])
    order = np.argsort(tt, kind="stable")
    r = C.detect_oscillation(traj(tt[order], np.sin(w * tt[order]) / w, vv[order]))
    assert r.oscillating
    assert r.period == pytest.approx(2 * math.pi / w, rel=1e-4)
    np.testing.assert_allclose(np.diff(r.crossing_times), 2 * math.pi / w, rtol=1e-4)


def test_section_row_and_transposed_z():
    """A row c selects the section signal c·z; z given as (nz, n) is accepted."""
    t = np.arange(0, 60 + H, H)
    z = np.vstack([np.sin(t), np.cos(t), np.zeros_like(t)])  # (3, n)
    r = C.detect_oscillation(SimpleNamespace(t=t, z=z), section=[0.0, 1.0, 0.0])
    assert r.oscillating and r.period == pytest.approx(2 * math.pi, rel=1e-4)
    r_idx = C.detect_oscillation(SimpleNamespace(t=t, z=z), section=1)
    assert r_idx.period == pytest.approx(r.period, rel=1e-12)


# --------------------------------------------------------------------------------------------
# converged_to_rest
# --------------------------------------------------------------------------------------------

FS41 = 0.5005
SET = E.pd_compensation_set(0.1, 0.8, FS41)  # [7.12]: |x| ≤ 1.001 rad, ẋ = 0


def _approach(target, t_end=20.0, tau=0.5, stick_at=None):
    t = np.arange(0, t_end + H, H)
    x0 = np.array([2.0, 0.5])
    z = target[None, :] + np.exp(-t / tau)[:, None] * (x0 - target)[None, :]
    if stick_at is not None:
        z[t >= stick_at] = target
    return SimpleNamespace(t=t, z=z, final_state=z[-1], status="done")


def test_converged_inside_set():
    tr = _approach(np.array([0.7, 0.0]), stick_at=15.0)
    rc = C.converged_to_rest(tr, SET, tol=1e-9)
    assert rc.converged and rc.at_rest and rc.in_set and rc.within_bound
    assert rc.position_error == pytest.approx(0.7, rel=1e-15)
    assert rc.bound == pytest.approx(0.2 * FS41 / 0.1, rel=1e-13)
    assert rc.contact_velocity == 0.0 and rc.status == "done"
    json.dumps(rc.to_dict())


def test_rest_outside_set_is_not_converged():
    tr = _approach(np.array([1.2, 0.0]), stick_at=15.0)
    rc = C.converged_to_rest(tr, SET, tol=1e-9)
    assert rc.at_rest and not rc.in_set and not rc.within_bound and not rc.converged
    assert rc.distance_to_set == pytest.approx(1.2 - 1.001, rel=1e-12)


def test_still_moving_is_not_at_rest():
    """Exponential approach with τ = 5 s over 20 s: still ~2 % of the initial offset away."""
    tr = _approach(np.array([0.7, 0.0]), tau=5.0)
    rc = C.converged_to_rest(tr, SET, tol=1e-6)
    assert not rc.at_rest and not rc.converged
    assert rc.stationarity > 1e-3


def test_without_set_only_rest_is_checked():
    tr = _approach(np.array([0.7, 0.0]), stick_at=15.0)
    rc = C.converged_to_rest(tr, None, tol=1e-9, velocity_row=[0, 1])
    assert rc.converged and math.isnan(rc.bound)


# --------------------------------------------------------------------------------------------
# verdicts on real simulations (workbench.verify.simulation.simulator; SPEC §7.6, §7.7)
# --------------------------------------------------------------------------------------------


def _simulated(name, z0=None, t_end=60.0, **overrides):
    from workbench.models import scenario as scen
    from workbench.verify.simulation import assemble as asm
    from workbench.verify.simulation import simulator as sim
    rs = scen.get_scenario(name).resolve(overrides)
    loop = asm.closed_loop(rs)
    z0 = asm.initial_state(rs) if z0 is None else np.asarray(z0, float)
    return loop, sim.simulate(loop, z0, t_end)


def test_s6_undercompensated_rests_inside_set():
    """α = 0.8, Kp = Kd = 0.1 from x = 2 (outside SE): ends at rest inside
    |x| ≤ (1 − α)Fs/Kp = 1.001 rad (SPEC §7.7, [7.12])."""
    loop, tr = _simulated("thesis-7.5-inexact", z0=[2.0, 0.0], t_end=100.0, alpha=0.8, Kp=0.1,
                          Kd=0.1)
    rc = C.converged_to_rest(tr, E.compute_equilibria(loop), tol=1e-6)
    assert rc.converged, rc.to_dict()
    assert abs(rc.position_error) <= 1.001 + 1e-6
    assert not C.detect_oscillation(tr, section=loop.c).oscillating


def test_s6_overcompensated_overdamped_reaches_extremal_equilibrium():
    """α = 1.2, Kp = 1, Kd = 0.8: ends at ±(α − 1)Fs/Kp = ±0.1001 rad to 1e-6 (SPEC §7.7)."""
    loop, tr = _simulated("thesis-7.5-inexact", t_end=60.0, alpha=1.2, Kp=1.0, Kd=0.8)
    rc = C.converged_to_rest(tr, E.compute_equilibria(loop), tol=1e-6)
    assert rc.converged
    assert abs(rc.position_error) == pytest.approx(0.2 * FS41, abs=1e-6)


def test_s6_overcompensated_underdamped_is_flagged_oscillating():
    """α = 1.2, Kp = 1, Kd = 0.2 ((Kd + Fv)² < 4 Kp J): a stable closed orbit (SPEC §7.7)."""
    loop, tr = _simulated("thesis-7.5-inexact", t_end=60.0, alpha=1.2, Kp=1.0, Kd=0.2)
    r = C.detect_oscillation(tr, section=loop.c, position_index=0)
    assert r.oscillating and r.periodic, r.reason
    assert not C.converged_to_rest(tr, E.compute_equilibria(loop), tol=1e-6).converged


def test_s5_with_and_without_compensation():
    """thesis-6.5 from x(0) = [−1.57, 0], x̂(0) = [−1.5, 0] (SPEC §7.6): zero error with the SPR
    compensation (1e-6 rad, the issue's criterion); without it the arm sticks inside its
    equilibrium set with an error within the computed bound (0.771 rad)."""
    loop, tr = _simulated("thesis-6.5-rotating-arm", t_end=20.0)
    rc = C.converged_to_rest(tr, E.compute_equilibria(loop), tol=1e-6)
    assert abs(rc.position_error) < 1e-6 and rc.at_rest
    loop0, tr0 = _simulated("thesis-6.5-rotating-arm", t_end=20.0, comp_scale=0.0)
    es0 = E.compute_equilibria(loop0)
    rc0 = C.converged_to_rest(tr0, es0, tol=1e-6)
    assert rc0.converged and 0 < abs(rc0.position_error) <= es0.bound


def test_the_period_median_is_numpys():
    """``checks._median`` (the median of the crossing periods without numpy.ma's import) equals
    ``np.median`` exactly on finite arrays of odd and even length (the reference: NumPy)."""
    from workbench.verify.simulation.checks import _median

    rng = np.random.default_rng(7)
    for n in range(1, 120):
        x = rng.normal(size=n) * rng.uniform(0.01, 100.0)
        assert _median(x) == float(np.median(x)), n
