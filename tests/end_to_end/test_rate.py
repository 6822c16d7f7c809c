"""Verification at the sample rate (workbench.rate): the sampled-data verdict of the §6.5 arm.

References: the thesis's laboratory set-up (SPEC §6: 5 kHz, encoder 3.835e-5 rad) and the
continuous loop's equilibrium-set bound of this design (0: the continuous loop comes to rest at
the origin).  At 5 kHz the sampled loop comes to rest (to the encoder's resolution) within the
stated bound in counts; at 70 Hz it hunts: the sampled state returns after 180 samples
(2.571 s) having moved by about 5 counts — found with ``workbench rate`` / the rate grid of
docs/firmware.md, and re-found here by the recurrence rule, so the test fails if the rule stops
seeing it.
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from workbench.rate import (confirm_sampled_cycle, rate_command, rate_limit, sampled_recurrence, shoot_map,
                            verify_sampled)

ARM = "thesis-6.5-rotating-arm"
Q = 3.835e-5
BIN = pathlib.Path(sys.executable).with_name("workbench")
ENV = {**os.environ, "WORKBENCH_QUICK": "1", "MPLBACKEND": "Agg"}


def test_arm_at_5khz_with_the_encoder_passes_with_the_bound_in_counts():
    rep = verify_sampled(ARM, sampling={"rate": 5000.0, "encoder_step": Q}, n_search=0)
    assert rep.verdict == "pass", rep.reasons
    # bound in counts: floor(b/q) + the stated allowance of 2 counts (b = 0 for this design)
    assert rep.steady_state_error_bound == pytest.approx(0.0, abs=1e-12)
    assert rep.search["bound_counts"] == 2.0
    t = rep.trajectories[0]
    assert t["at_rest_to_encoder_resolution"] and abs(t["final_error_counts"]) <= 2.0
    assert rep.search["sampling"]["sample_rate_hz"] == 5000.0
    assert rep.search["sampling"]["encoder_step"] == [Q]
    assert rep.search["shooting"].startswith("every cycle found: Newton") and not rep.cycles


def test_arm_at_70hz_hunts_and_the_verdict_names_the_cycle():
    rep = verify_sampled(ARM, sampling={"rate": 70.0, "encoder_step": Q}, n_search=0)
    assert rep.verdict == "fail"
    assert any(r.startswith("limit cycle of the sampled map") for r in rep.reasons), rep.reasons
    c = rep.cycles[0]
    assert c["amplitude_counts"] > 1.0
    # the return seen in the event sequence (stick-to-slip at the same positions every 2.571 s)
    assert c["period_samples"] == 180
    # shooting on the 180-sample map: smooth there (the perturbed runs keep every reading and
    # mode). The arm's plant has no position stiffness (A's position column is zero) and the
    # controller sees counts only, so a shift of the position inside a count is carried through
    # the period unchanged: one multiplier is exactly 1 (to the difference quotient's accuracy,
    # ~1e-5 here; the neutral cut is 1e-3); the others are ≪ 1 (the stick phases forget the state).
    sh = c["shooting"]
    assert sh["done"] and sh["smooth"], sh["note"]
    mods = sorted(np.hypot(*np.array(sh["multipliers"]).T))
    assert sh["n_neutral"] == 1 and abs(mods[-1] - 1.0) < 1e-3 and mods[-2] < 1e-2
    # Newton removes the residual off the neutral direction; along it the orbit returns shifted
    # by ~1e-10 rad (3e-6 counts) per period — the same at rtol 1e-11 … 1e-13 (checked when this
    # test was written), so a drift of the orbit, not integration noise: no exact fixed point, and
    # the shooting says so instead of calling the near-cycle confirmed
    assert sh["residual_off_neutral_rel"] < 1e-6
    assert not c["confirmed_by_shooting"] and 0 < abs(sh["drift_counts_per_return"]) < 1e-3
    assert "shooting: not confirmed: the map is smooth there" in rep.reasons[0]


def test_cli_verify_at_a_rate_reports_the_cycle_and_exits_1(tmp_path):
    proc = subprocess.run([str(BIN), "verify", ARM, "--rate", "70", "--encoder-step", str(Q), "--json"],
                          capture_output=True, text=True, timeout=600, env=ENV)
    assert proc.returncode == 1, proc.stderr
    data = json.loads(proc.stdout)
    assert any("limit cycle of the sampled map" in r for r in data["reasons"])
    assert data["search"]["sampling"]["sample_rate_hz"] == 70.0
    bad = subprocess.run([str(BIN), "verify", ARM, "--rate", "-5"], capture_output=True, text=True,
                         timeout=300, env=ENV)
    assert bad.returncode == 2 and bad.stderr.startswith("error: rate:")


def test_recurrence_needs_motion():
    """A state that stays put is rest, not a cycle; a sequence that moves and returns is one."""
    still = np.zeros((50, 3))
    assert sampled_recurrence(still, min_motion=0.1) is None
    t = np.arange(60)
    ring = np.c_[np.cos(2 * np.pi * t / 12), np.sin(2 * np.pi * t / 12)]
    j, k = sampled_recurrence(ring, min_motion=0.5)
    assert k - j == 12


def test_rate_limit_brackets_the_change_of_verdict(tmp_path):
    res = rate_limit(ARM, rate_hi=200.0, rate_lo=70.0, n_grid=2, bisections=2, encoder_step=Q,
                     encoder_search=False)
    lo, hi = res.bracket_hz
    assert 70.0 <= lo < hi <= 200.0 and res.rate_hz == hi
    verdict = {row["rate_hz"]: row["passed"] for row in res.grid}
    assert verdict[hi] and not verdict[lo]
    data = rate_command(ARM, out_dir=tmp_path / "rate", rate_hi=200.0, rate_lo=70.0, n_grid=2,
                        bisections=1, encoder_step=Q, encoder_search=False)
    assert (tmp_path / "rate" / "rate.png").stat().st_size > 0
    assert json.loads((tmp_path / "rate" / "rate.json").read_text())["bracket_hz"] == data["bracket_hz"]


def test_cli_synthesize_and_verify_at_a_rate_gives_the_sampled_verdict():
    proc = subprocess.run([str(BIN), "synthesize-and-verify", ARM, "--rate", "100", "--encoder-step", str(Q),
                           "--json"], capture_output=True, text=True, timeout=900, env=ENV)
    assert proc.returncode in (0, 1), proc.stderr
    data = json.loads(proc.stdout)
    assert data["search"]["kind"].startswith("sampled-data")
    assert data["search"]["sampling"]["sample_rate_hz"] == 100.0
    assert data["synthesis"]["source"].startswith("KYP LMI")
    assert (data["verdict"] == "pass") == (not data["reasons"])


def test_cli_rate_reports_the_bracket_and_writes_the_figure(tmp_path):
    out = tmp_path / "r"
    proc = subprocess.run([str(BIN), "rate", ARM, "--rate-hi", "200", "--rate-lo", "70", "--grid", "2",
                           "--bisections", "1", "--encoder-step", str(Q), "-o", str(out), "--json"],
                          capture_output=True, text=True, timeout=900, env=ENV)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    lo, hi = data["bracket_hz"]
    assert 70.0 <= lo < hi <= 200.0 and data["rate_hz"] == hi
    assert data["encoder_step"] is not None and data["encoder_step"] >= Q
    assert (out / "rate.png").exists() and (out / "rate.json").exists()
    bad = subprocess.run([str(BIN), "rate", ARM, "--rate-hi", "50", "--rate-lo", "100"],
                         capture_output=True, text=True, timeout=300, env=ENV)
    assert bad.returncode == 2 and bad.stderr.startswith("error: rate_lo:")


def test_shoot_map_finds_the_fixed_point_and_multipliers_of_a_linear_map():
    """F(z) = A z + b: fixed point (I − A)⁻¹ b and multipliers eig(A) (closed form); Newton on
    an affine map converges in one step (difference quotients of an affine map are exact up to
    round-off, hence the 1e-9 tolerances)."""
    A = np.array([[0.5, 0.2, 0.0], [-0.1, 0.3, 0.0], [0.0, 0.0, -0.4]])
    b = np.array([1.0, -2.0, 0.5])
    out = shoot_map(lambda z: (A @ z + b, ()), np.zeros(3), scale=np.ones(3))
    assert out["smooth"] and out["converged"] and out["iterations"] == 1
    assert np.allclose(out["z"], np.linalg.solve(np.eye(3) - A, b), atol=1e-9)
    mu = np.array([complex(*m) for m in out["multipliers"]])
    assert np.allclose(np.sort_complex(mu), np.sort_complex(np.linalg.eigvals(A)), atol=1e-9)
    assert out["n_neutral"] == 0
    # a multiplier close to 1 (0.998: |μ − 1| = 2e-3, above the neutral cut 1e-3) next to a large
    # one (−3) is still solved for: the cut is on the singular values themselves, not relative
    # to the largest
    A2 = np.diag([0.998, -3.0])
    out2 = shoot_map(lambda z: (A2 @ z + np.array([1e-3, 1.0]), ()), np.zeros(2), scale=np.ones(2))
    assert out2["converged"] and np.allclose(out2["z"], [0.5, 0.25], atol=1e-9)


def test_shoot_map_reports_a_neutral_drift_and_a_non_smooth_map():
    """F(z) = (z₀ + d, z₁/2): multiplier 1 along z₀ with a shift d per return that no Newton
    step removes (no fixed point), the other component converges; a map whose signature changes
    inside the difference step is reported as not smooth."""
    d = 1e-4
    out = shoot_map(lambda z: (np.array([z[0] + d, 0.5 * z[1]]), ()), np.array([0.0, 1.0]), scale=np.ones(2))
    assert out["smooth"] and not out["converged"] and out["n_neutral"] == 1
    assert out["residual_neutral"][0] == pytest.approx(d, rel=1e-6)
    assert out["residual_off_neutral_rel"] < 1e-9
    kink = shoot_map(lambda z: (np.abs(z), bool(z[0] > 0)), np.array([0.0, 1.0]), scale=np.ones(2))
    assert not kink["smooth"] and kink["nonsmooth_component"] == 0


def test_shooting_is_not_done_with_a_delay_line():
    """With a computation delay the map's state holds the delay line, which a restart from the
    closed-loop state does not carry: the shooting says so instead of shooting another map."""
    from workbench.verify.simulation.sampled import DiscreteCompensator

    dc = DiscreteCompensator.from_design(ARM, rate=70.0, encoder_step=Q, delay_samples=1)
    out = confirm_sampled_cycle(dc, np.zeros(4), 10, scale=np.ones(4))
    assert not out["done"] and not out["confirmed"] and "delay line" in out["note"]


def test_two_contact_stage_gets_the_sampled_verdict():
    """p = 2 contacts (two-contact-stage-scenario: both carriage positions measured, one
    actuator): the sampled verdict runs on the p-contact sampled loop (MultiRun plant between
    samples) instead of refusing. At 1 kHz with a 1e-5 m encoder the first start comes to rest
    to the encoder's resolution inside the bound in counts (floor(b/q) + 2, b the continuous
    equilibrium-set bound [6.13] of this design)."""
    q = 1e-5
    rep = verify_sampled("two-contact-stage-scenario", sampling={"rate": 1000.0, "encoder_step": q},
                         n_search=0, t_end=5.0, shoot=False)
    b = rep.steady_state_error_bound
    assert b is not None and rep.search["bound_counts"] == np.floor(b / q) + 2.0
    assert "2 contacts" in rep.trajectories[0]["regularisation"]["friction"]
    t0 = rep.trajectories[0]
    assert t0["outcome"] == "rest" and abs(t0["final_error_counts"]) <= rep.search["bound_counts"]
    assert rep.search["sampling"]["sample_rate_hz"] == 1000.0


def test_cli_simulate_sampled_takes_the_rate_and_the_encoder():
    """``simulate --method sampled`` at the rate and encoder given (default: 5 kHz and the lab
    encoder); --rate without --method sampled, or a bad rate, is a one-line input error."""
    proc = subprocess.run([str(BIN), "simulate", ARM, "--method", "sampled", "--rate", "2000",
                           "--encoder-step", "1e-4", "--t-end", "1", "--json"],
                          capture_output=True, text=True, timeout=600, env=ENV)
    assert proc.returncode == 0, proc.stderr
    reg = json.loads(proc.stdout)["regularisation"]
    assert reg["sample_rate_hz"] == 2000.0 and reg["quantisation"] == [1e-4]
    dflt = subprocess.run([str(BIN), "simulate", ARM, "--method", "sampled", "--t-end", "0.1", "--json"],
                          capture_output=True, text=True, timeout=600, env=ENV)
    reg = json.loads(dflt.stdout)["regularisation"]
    assert reg["sample_rate_hz"] == 5000.0 and reg["quantisation"] == [Q]
    for args in (["--rate", "100"], ["--method", "sampled", "--rate", "0"]):
        bad = subprocess.run([str(BIN), "simulate", ARM, *args], capture_output=True, text=True, timeout=300, env=ENV)
        assert bad.returncode == 2 and bad.stderr.startswith("error: ") and "Traceback" not in bad.stderr
