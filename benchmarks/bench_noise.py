"""min-noise against min-gain on the laboratory arm's sampled, quantised loop (SPEC §6, §6.5).

Both designs at the main job's default decay of ``thesis-6.5-rotating-arm``; each is run as the
rig runs it (:func:`workbench.verify.simulation.sampled.simulate_sampled`: 5 kHz, encoder
3.835e−5 rad, ZOH, exact Filippov plant; deterministic — no random seed) for 10 s from the
scenario's initial condition. Reported, from the states at the 50 000 sample instants after
t = 0.5 s: the RMS of the velocity-estimate error x̂₂ − x₂ and of the compensation's velocity
argument error ŵ − w (ŵ = x̂₂ + k(y_q − x̂₁), y_q the quantised angle), while moving
(|x₂| > 0.01 rad/s) and at rest, and the certified bounds √J of the two designs. ``time_s`` is
the synthesis wall time of min-noise, ``baseline_time_s`` that of min-gain (same run).
"""
from __future__ import annotations

import time

import numpy as np

Q = 3.835e-5
FS = 5000.0


def _run(sc, objective: str, decay: float):
    from workbench.pipeline import synthesize_gains
    from workbench.synthesis.certificate import noise_rms
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.sampled import simulate_sampled

    t0 = time.perf_counter()
    syn = synthesize_gains(sc, objective=objective, decay=decay)
    t_syn = time.perf_counter() - t0
    g = {"N": syn["N"], "L": syn["L"], "k": syn["k"]}
    res = sc.resolve({}, gains=g)
    tr = simulate_sampled(res, initial_state(res, 0), 10.0, sample_rate=FS, quantisation=Q)
    ts = np.arange(0.5, 10.0, 1.0 / FS)
    z = tr.at(ts)
    k = float(np.ravel(syn["k"])[0])
    yq = Q * np.floor(z[:, 0] / Q + 0.5)
    w_hat = z[:, 3] + k * (yq - z[:, 2])
    ev, ew = z[:, 3] - z[:, 1], w_hat - z[:, 1]
    moving = np.abs(z[:, 1]) > 1e-2
    rms = lambda x, m: float(np.sqrt(np.mean(x[m] ** 2))) if np.any(m) else float("nan")  # noqa: E731
    A, C, E = res.plant.A, res.plant.C, res.plant.E
    J = noise_rms(A, C, E, np.asarray(syn["L"], float), np.asarray(syn["k"], float), 1.0 / FS)["J"]
    return t_syn, {"vel_moving": rms(ev, moving), "vel_rest": rms(ev, ~moving), "arg_moving": rms(ew, moving),
                   "arg_rest": rms(ew, ~moving), "sqrtJ": float(np.sqrt(J)), "L": np.ravel(syn["L"]).tolist(),
                   "k": k, "status": str(tr.status)}


def run() -> list[dict]:
    from workbench.models.scenario import get_scenario
    from workbench.pipeline import default_decay

    sc = get_scenario("thesis-6.5-rotating-arm")
    decay = default_decay(sc)
    t_n, n = _run(sc, "min-noise", decay)
    t_g, g = _run(sc, "min-gain", decay)
    acc = (f"decay {decay:.3g} 1/s; RMS(x̂2−x2) moving {n['vel_moving']:.3g} vs {g['vel_moving']:.3g}, rest "
           f"{n['vel_rest']:.3g} vs {g['vel_rest']:.3g}; RMS(ŵ−w) moving {n['arg_moving']:.3g} vs "
           f"{g['arg_moving']:.3g}, rest {n['arg_rest']:.3g} vs {g['arg_rest']:.3g} rad/s; √J {n['sqrtJ']:.4g} vs "
           f"{g['sqrtJ']:.4g} (min-noise vs min-gain)")
    return [{"name": "min-noise vs min-gain, sampled 5 kHz quantised arm", "baseline": "min-gain, same decay",
             "time_s": t_n, "baseline_time_s": t_g, "ratio": t_g / t_n, "accuracy": acc,
             "min_noise": n, "min_gain": g, "decay": decay}]


if __name__ == "__main__":
    for e in run():
        print(e)
