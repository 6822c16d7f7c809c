"""Benchmark: the compiled sampled-data driver against the Python-driven sampled engine.

Cases: the §6.5 rotating arm (Table 6.1 gains, ``thesis-6.5-rotating-arm``) and the two-contact
stage (``two-contact-stage-scenario``, p = 2 contacts, two inputs) at 5 kHz with the scenario's
encoder (the laboratory's 3.835e-5 by default, SPEC §6), 10 s from the scenario's initial
condition: 50 001 controller updates with the exact Filippov plant between samples.

Baseline: ``simulate_sampled(engine="kernel")`` — the per-sample update in Python around the
compiled plant kernel.  Ours: ``engine="compiled"`` — the per-sample update and the kernel calls
in one numba loop.  Warm (compile excluded, one warm-up call each); best of three runs.

Accuracy: without quantisation and with a 2-sample delay (no discontinuity of the loop is met:
no encoder, and w does not pass through 0 at rest), the commands of the two engines agree to
round-off over the 10 s; with the encoder the runs agree to round-off up to the first encoder
reading that flips (the quantiser is discontinuous), reported as the time of that sample.
"""
from __future__ import annotations

import time

import numpy as np

from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import initial_state
from workbench.verify.simulation.sampled import ENCODER_RESOLUTION, DiscreteCompensator, simulate_sampled

T_END = 10.0


def _best_of(fn, n=3):
    best, out = float("inf"), None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _first_difference(a, b, tol=1e-9):
    ua, ub = np.asarray(a.stats["u"]), np.asarray(b.stats["u"])
    d = np.abs(ua - ub) / np.max(np.abs(ub))
    i = int(np.argmax(d > tol)) if np.any(d > tol) else None
    return (float(d.max()) if i is None else float(d[:i].max())), i


CASES = (("thesis-6.5-rotating-arm", "arm 6.5"), ("two-contact-stage-scenario", "two-contact stage"))


def run() -> list[dict]:
    return [row for name, label in CASES for row in _case(name, label)]


def _case(name: str, label: str) -> list[dict]:
    r = get_scenario(name).resolve()
    z0 = initial_state(r)
    enc = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=ENCODER_RESOLUTION)
    smooth = DiscreteCompensator.from_design(r, rate=5000.0, delay_samples=2)
    for dc in (enc, smooth):   # warm-up: compile / cache load excluded
        simulate_sampled(dc, z0, 0.01, engine="compiled")
        simulate_sampled(dc, z0, 0.01, engine="kernel")
    t_c, ours = _best_of(lambda: simulate_sampled(enc, z0, T_END, engine="compiled"))
    t_p, base = _best_of(lambda: simulate_sampled(enc, z0, T_END, engine="kernel"))
    before, i = _first_difference(ours, base)
    s_ours = simulate_sampled(smooth, z0, T_END, engine="compiled")
    s_base = simulate_sampled(smooth, z0, T_END, engine="kernel")
    s_err, s_i = _first_difference(s_ours, s_base)
    return [{
        "name": f"simulate_sampled {label}, 5 kHz, encoder {ENCODER_RESOLUTION:g}, 10 s (compiled driver)",
        "baseline": "simulate_sampled engine='kernel' (per-sample update in Python)",
        "time_s": t_c, "baseline_time_s": t_p, "ratio": t_p / t_c,
        "accuracy": (f"with the encoder: commands agree to {before:.1e} relative "
                     + (f"over the {T_END:g} s" if i is None else
                        f"up to sample {i} (t = {i / 5000.0:g} s, where a reading flips)")
                     + "; no encoder, "
                     f"2-sample delay: {s_err:.1e} relative over {T_END:g} s"
                     + ("" if s_i is None else f" up to sample {s_i}")
                     + f", events {s_ours.event_counts() == s_base.event_counts() and 'identical' or 'differ'}"),
    }]


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
