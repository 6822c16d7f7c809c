"""min-noise against min-gain on the laboratory arm's sampled, quantised loop (SPEC §6, §6.5).

Both designs at the main job's default decay of ``thesis-6.5-rotating-arm``; each is run as the
rig runs it (:func:`workbench.pareto.sampled_noise_rms`: 5 kHz, encoder 3.835e−5 rad, ZOH, exact
Filippov plant; deterministic — no random seed) for 10 s from the scenario's initial condition.
Reported, from the states at the sample instants after t = 0.5 s, moving (|w| > 0.01 rad/s) and
at rest: the RMS of the velocity-estimate error x̂₂ − x₂, of the compensation's velocity argument
error ŵ − w and of the friction mismatch F̂ − F, their ratios min-noise / min-gain (the goal
of ≥ 30 % lower, ratio ≤ 0.7, is stated against them), the simulated noise gain
RMS(ŵ − w)/RMS(y_q − y) while moving against the certified √J. ``time_s`` is the synthesis wall
time of min-noise, ``baseline_time_s`` that of min-gain (same run).
"""
from __future__ import annotations

import math
import time

Q = 3.835e-5
FS = 5000.0
KEYS = ("vel_moving", "vel_rest", "arg_moving", "arg_rest", "force_moving", "force_rest")


def _run(sc, objective: str, decay: float):
    from workbench.pareto import sampled_noise_rms
    from workbench.pipeline import synthesize_gains
    from workbench.synthesis.certificate import noise_rms

    t0 = time.perf_counter()
    syn = synthesize_gains(sc, objective=objective, decay=decay)
    t_syn = time.perf_counter() - t0
    gs = syn["gainset"]
    r = sampled_noise_rms(sc, {"N": syn["N"], "L": syn["L"], "k": syn["k"]}, sample_rate=FS, quantisation=Q,
                          t_end=10.0)
    p = sc.resolve().plant
    J = noise_rms(p.A, p.C, p.E, gs.L, gs.k, 1.0 / FS)["J"]
    out = {k: r[k] for k in KEYS + ("gain_moving", "n_moving", "n_rest", "status")}
    out.update(sqrtJ=math.sqrt(J), L=gs.L.ravel().tolist(), k=float(gs.k[0, 0]))
    return t_syn, out


def run() -> list[dict]:
    from workbench.models.scenario import get_scenario
    from workbench.pipeline import default_decay

    sc = get_scenario("thesis-6.5-rotating-arm")
    decay = default_decay(sc)
    t_n, n = _run(sc, "min-noise", decay)
    t_g, g = _run(sc, "min-gain", decay)
    ratios = {k: n[k] / g[k] for k in KEYS if n[k] and g[k]}
    reached = all(v <= 0.7 for v in ratios.values())
    acc = (f"decay {decay:.3g} 1/s; ratio min-noise/min-gain of RMS(x̂2−x2) moving {ratios['vel_moving']:.3f}, "
           f"rest {ratios['vel_rest']:.3f}; RMS(ŵ−w) moving {ratios['arg_moving']:.3f}, rest {ratios['arg_rest']:.3f}; "
           f"RMS(F̂−F) moving {ratios['force_moving']:.3f}, rest {ratios['force_rest']:.3f}; "
           f"goal ≤ 0.7 {'reached' if reached else 'NOT reached'} (k {n['k']:.5g} vs {g['k']:.5g}: both on the "
           f"floor ε + 95.75 of SPEC §4); simulated gain/√J moving {n['gain_moving'] / n['sqrtJ']:.3f} vs "
           f"{g['gain_moving'] / g['sqrtJ']:.3f} (√J {n['sqrtJ']:.5g} vs {g['sqrtJ']:.5g})")
    return [{"name": "min-noise vs min-gain, sampled 5 kHz quantised arm", "baseline": "min-gain, same decay",
             "time_s": t_n, "baseline_time_s": t_g, "ratio": t_g / t_n, "accuracy": acc,
             "rms_ratios": ratios, "goal_30pct_reached": reached,
             "min_noise": n, "min_gain": g, "decay": decay}]


if __name__ == "__main__":
    for e in run():
        print(e)
