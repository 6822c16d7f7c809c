"""min-noise against min-gain at the same decay on the rig's sampled, quantised loop (SPEC §6, §6.5).

The run (workbench.pareto.sampled_noise_rms): thesis-6.5-rotating-arm, both designs at the main
job's default decay (5.99 1/s), 5 kHz ZOH, encoder step 3.835e-5 rad, exact Filippov plant,
10 s from the scenario's first initial condition, samples after 0.5 s; deterministic (no random
input, so no seed). Measured (min-noise / min-gain), with the compiled sampled driver (default)
and, in brackets, the Python-driven one (engine="kernel"; the same steps, round-off apart):

    RMS(ŵ − w)    moving 1.244e-3 / 1.212e-3 rad/s (ratio 1.03 [1.03]), at rest 1.20 [1.06]
    RMS(x̂₂ − x₂)  moving 5.41e-4 / 3.19e-4 rad/s   (1.70 [1.70]),       at rest 1.08 [1.12]
    RMS(F̂ − F)    moving 2.02e-3 / 1.97e-3 N·m     (1.02 [1.02]),       at rest 0.76 [0.96]
    simulated gain RMS(ŵ − w)/RMS(y_q − y) while moving 112.1 / 109.7 against √J 102.26 / 102.32

While moving the two engines agree to 1e-7 in every ratio. At rest they do not: there the
quantised loop creeps in micro stick–slip (docs/firmware.md) whose individual slips are decided by
round-off (an encoder reading on a step edge, the branch of F̂ at ŵ ≈ 0), so the at-rest ratios
are known only to the spread of the two engines, and the bands below cover it.

The issue's goal — min-noise ≥ 30 % lower than min-gain — is NOT reached, and cannot be on this
plant: every design with certified decay ε has k > ε + 95.75 1/s (SPEC §4, closed form; see
tests/synthesis/test_min_noise.py), both designs sit on that floor (k = 101.85 for both), so the
direct term k·n, which is ≥ 99 % of J, is the same; the observer's share h‖G_sp‖₂² that min-noise
lowers is about 1 % of J. The velocity-estimate error while moving is dominated by the friction
mismatch driving the error dynamics (left out of J), where min-gain's larger l₂ helps.
"""
from __future__ import annotations

import math

import pytest

from workbench.models.scenario import get_scenario
from workbench.pareto import sampled_noise_rms
from workbench.pipeline import default_decay, synthesize_gains
from workbench.synthesis.certificate import noise_rms

KMIN = 95.75     # (|λ| − Fv)/J of Table 6.1, SPEC §4 (tests/synthesis/test_min_noise.py computes it)


@pytest.fixture(scope="module")
def runs():
    sc = get_scenario("thesis-6.5-rotating-arm")
    plant = sc.resolve().plant
    decay = default_decay(sc)
    out = {}
    for obj in ("min-noise", "min-gain"):
        s = synthesize_gains(sc, objective=obj, decay=decay)
        p = s["gainset"]
        J = noise_rms(plant.A, plant.C, plant.E, p.L, p.k, 2e-4)["J"]   # at the run's h = 1/5000 s
        rms = sampled_noise_rms(sc, {"N": s["N"], "L": s["L"], "k": s["k"]}, sample_rate=5000.0,
                                quantisation=3.835e-5, t_end=10.0)
        out[obj] = {"rms": rms, "k": float(p.k[0, 0]), "sqrtJ": math.sqrt(J), "decay": decay}
    return out


def test_both_runs_complete_and_the_simulated_gain_is_within_2x_of_the_bound(runs):
    for r in runs.values():
        assert r["rms"]["status"] == "completed" and r["rms"]["n_moving"] > 500
        # the check: simulated RMS gain within 2x of √J (measured 1.10 and 1.07)
        assert 0.5 <= r["rms"]["gain_moving"] / r["sqrtJ"] <= 2.0


def test_both_designs_sit_on_the_closed_form_floor_of_k(runs):
    # the reason no design at this decay can be much quieter: k > ε + 95.75 and J ≥ k²
    for r in runs.values():
        assert r["decay"] + KMIN < r["k"] < 1.01 * (r["decay"] + KMIN) + 1.0
    assert runs["min-noise"]["k"] == pytest.approx(runs["min-gain"]["k"], rel=1e-3)
    assert runs["min-noise"]["sqrtJ"] <= runs["min-gain"]["sqrtJ"] * (1 + 1e-6)


@pytest.mark.parametrize("key,lo,hi", [
    # measured ratio min-noise / min-gain (module docstring). Moving: the measured value ± about
    # 10 % (both engines agree to 1e-7). At rest: the span of the two engines' values ± about
    # 10 %, since round-off decides the micro stick-slip there
    ("arg_moving", 0.90, 1.15), ("arg_rest", 0.95, 1.32),
    ("vel_moving", 1.40, 2.00), ("vel_rest", 0.95, 1.25),
    ("force_moving", 0.90, 1.15), ("force_rest", 0.65, 1.07),
])
def test_measured_ratio_min_noise_over_min_gain(runs, key, lo, hi):
    ratio = runs["min-noise"]["rms"][key] / runs["min-gain"]["rms"][key]
    assert lo <= ratio <= hi, ratio
    # the issue's ≥ 30 % reduction is not reached on this plant (module docstring: the k floor)
    assert ratio > 0.7
