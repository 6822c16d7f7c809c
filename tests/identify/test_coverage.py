"""Coverage of the 95 % intervals on synthetic data from the workbench's exact simulator.

Each seed simulates its own record (no reuse of one trajectory: the disturbance, the encoder
quantisation phase and hence the closed-loop motion differ per seed, as they would between
experiments): the axis of tests/identify/synthetic.py with exponential Stribeck friction
(δ = 2, known to the fit), in the cascade loop at 1 kHz with a 0.1 µm encoder, an offset and an
AR(1) force disturbance (σ = 0.3 N, correlation time 20 ms), tracking constant-velocity segments
at six log-spaced speeds in both directions, interleaved slow/fast (plateaus of 0.3 s, 5.2 s).
The record carries its reference, so the default fit instruments the acceleration by it (the
disturbance moves the measured acceleration; plain least squares biases J by about half a
standard error here). Slow (≈ 1 s per seed, ≈ 100 s in all: a simulation and a nonlinear fit per
seed). The intervals should cover the true values in 90–98 % of the seeds; the ordinary
least-squares intervals, for contrast, must cover far less.

The band is wide enough for a calibrated method and narrow enough to catch a miscalibrated one:
with exact 95 % intervals the count of 100 covering seeds is Binomial(100, 0.95), inside
[90, 98] with probability ≈ 0.95 per parameter (P(X ≤ 89) ≈ 0.01, P(X ≥ 99) ≈ 0.04); intervals
with standard errors 30 % too large (true coverage ≈ 0.989) fall above 98 with probability ≈ 0.7,
ones 25 % too small (≈ 0.86) below 90 with probability ≈ 0.85. The seeds are fixed (0–99), so the
test is deterministic.
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.identify import identify
from workbench.models.friction import ExponentialStribeck
from tests.identify import synthetic as S

N_SEEDS = 100
NAMES = ("J", "Fv", "Fc", "Fs", "vs", "offset")


def _coverage():
    T = S.TRUE
    law = ExponentialStribeck(Fc=T["Fc"], Fs=T["Fs"], vs=T["vs"], delta=T["delta"])
    ref = S.reference()
    hac = dict.fromkeys(NAMES, 0)
    ols = dict.fromkeys(NAMES, 0)
    fallbacks = 0
    for seed in range(N_SEEDS):
        res = identify(S.record(law, seed, ref=ref), law="stribeck-exp", delta=T["delta"])
        if res.law != "stribeck-exp":      # counted as a miss for every parameter
            fallbacks += 1
            continue
        for k in NAMES:
            p = res.parameters[k]
            hac[k] += p.low <= T[k] <= p.high
            ols[k] += abs(p.value - T[k]) <= 1.96 * p.std_ols
    return {k: v / N_SEEDS for k, v in hac.items()}, {k: v / N_SEEDS for k, v in ols.items()}, fallbacks


@pytest.fixture(scope="module")
def coverage():
    return _coverage()


@pytest.mark.slow
def test_hac_intervals_are_not_too_narrow(coverage):
    """At least 90 % of the seeds inside every 95 % interval, and the ordinary intervals far below."""
    hac, ols, fallbacks = coverage
    print("coverage HAC", hac, "OLS", ols, "fallbacks", fallbacks)
    assert all(v < 0.8 for v in ols.values()), ols
    assert all(v >= 0.90 for v in hac.values()), hac


@pytest.mark.slow
def test_hac_intervals_are_not_too_wide(coverage):
    hac, _, _ = coverage
    assert all(v <= 0.98 for v in hac.values()), hac
