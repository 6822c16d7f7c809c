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

from workbench.rate import rate_command, rate_limit, sampled_recurrence, verify_sampled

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
    assert "not done" in rep.search["shooting"]


def test_arm_at_70hz_hunts_and_the_verdict_names_the_cycle():
    rep = verify_sampled(ARM, sampling={"rate": 70.0, "encoder_step": Q}, n_search=0)
    assert rep.verdict == "fail"
    assert any(r.startswith("limit cycle of the sampled map") for r in rep.reasons), rep.reasons
    c = rep.cycles[0]
    assert c["amplitude_counts"] > 1.0 and not c["confirmed_by_shooting"]
    # the return seen in the event sequence (stick-to-slip at the same positions every 2.571 s)
    assert c["period_samples"] == 180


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
