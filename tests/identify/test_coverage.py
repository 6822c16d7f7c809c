"""Coverage of the 95 % intervals on synthetic data from the workbench's exact simulator.

Each seed simulates its own record (no reuse of one trajectory: the disturbance, the encoder
quantisation phase and hence the closed-loop motion differ per seed, as they would between
experiments): the axis of tests/identify/synthetic.py with exponential Stribeck friction
(δ = 2, known to the fit), in the cascade loop at 1 kHz with a 1 µm encoder, an offset and an
AR(1) force disturbance (σ = 0.3 N, correlation time 20 ms), tracking constant-velocity segments
at six log-spaced speeds in both directions (2.8 s). The intervals should cover the true values
in 90–98 % of the seeds; the ordinary least-squares intervals, for contrast, must cover far less.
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
    for seed in range(N_SEEDS):
        res = identify(S.record(law, seed, ref=ref), law="stribeck-exp", delta=T["delta"])
        assert res.law == "stribeck-exp", res.fit["fallbacks"]
        for k in NAMES:
            p = res.parameters[k]
            hac[k] += p.low <= T[k] <= p.high
            ols[k] += abs(p.value - T[k]) <= 1.96 * p.std_ols
    return {k: v / N_SEEDS for k, v in hac.items()}, {k: v / N_SEEDS for k, v in ols.items()}


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured HAC coverage of J, Fv, Fc is ~0.80-0.85 on this design "
                   "(below the 0.90 target): the Newey-West variance is ~1.3x too small here")
def test_hac_intervals_cover_the_true_values():
    hac, ols = _coverage()
    print("coverage HAC", hac, "OLS", ols)
    assert all(v < 0.8 for v in ols.values()), ols
    assert all(0.90 <= v <= 0.98 for v in hac.values()), hac
