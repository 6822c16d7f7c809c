"""Benchmark: the p-contact simulator against the 1-contact simulator, events per second.

Baseline: the 1-contact kernel (``workbench.verify.simulation.simulator``) on the limit-cycling S3 arm of
``bench_simulate`` (Table 4.1, 100 s, rtol = 1e−10, atol = 1e−12), which agrees with nosnoc.

Ours (``workbench.verify.simulation.multi.simulate_multi``, same tolerances):

* ``p=1 through the p-contact kernel``: the same loop, so the ratio is the price of generality;
* ``p=2, two decoupled arms``: the arm twice as one p = 2 loop against two 1-contact runs (the
  same events); accuracy = max |Δ| of the final states against the two 1-contact runs;
* ``p=2, coupled stage``: the two-contact-stage S5 loop overcompensated (comp_scale = 1.3, a
  stick-slip cycle with joint stick solves) for 100 s, compared per event with the baseline.

Times are the best of five runs after a warm-up call (compile excluded); ``time_s`` and
``baseline_time_s`` are per event for the last entry, so ``ratio`` is (our events/s)/(theirs).
"""
from __future__ import annotations

import time

import numpy as np

from benchmarks.bench_simulate import T_END, Z0, s3_loop
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.multi import simulate_multi, stack_loops
from workbench.verify.simulation.simulator import simulate


def _best(fn, n: int = 5):
    out, best = None, np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def run() -> list[dict]:
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.assemble_multi import scenario_loop

    loop = s3_loop()
    one = ClosedLoop.from_closed_loop(loop)
    pair = stack_loops(one, one)
    z2 = np.r_[Z0, Z0]
    simulate(loop, Z0, 1.0)
    simulate_multi(pair, z2, 1.0)
    ref, t_ref = _best(lambda: simulate(loop, Z0, T_END))
    n_ref = len(ref.events)
    ev_s_ref = n_ref / t_ref
    entries = []

    got, t1 = _best(lambda: simulate_multi(one, Z0, T_END))
    entries.append({
        "name": "p=1 loop through the p-contact kernel", "baseline": "1-contact kernel",
        "time_s": t1, "baseline_time_s": t_ref, "ratio": t_ref / t1,
        "accuracy": f"{len(got.events)} vs {n_ref} events, max|Δz_end| "
                    f"{np.max(np.abs(got.final_state - ref.final_state)):.1e}; "
                    f"{len(got.events) / t1:.3g} vs {ev_s_ref:.3g} events/s"})

    got, t2 = _best(lambda: simulate_multi(pair, z2, T_END))
    err = max(np.max(np.abs(got.final_state[:4] - ref.final_state)),
              np.max(np.abs(got.final_state[4:] - ref.final_state)))
    entries.append({
        "name": "p=2, two decoupled arms", "baseline": "two 1-contact runs",
        "time_s": t2, "baseline_time_s": 2 * t_ref, "ratio": 2 * t_ref / t2,
        "accuracy": f"{len(got.events)} vs {2 * n_ref} events, max|Δz_end| {err:.1e}; "
                    f"{len(got.events) / t2:.3g} vs {ev_s_ref:.3g} events/s"})

    r = get_scenario("two-contact-stage-scenario").resolve({"comp_scale": 1.3})
    stage = scenario_loop(r)
    zs = initial_state(r, 0)
    simulate_multi(stage, zs, 1.0)
    got, t3 = _best(lambda: simulate_multi(stage, zs, T_END))
    n3 = len(got.events)
    entries.append({
        "name": "p=2, coupled stage (S5, stick-slip cycle)", "baseline": "1-contact kernel, per event",
        "time_s": t3 / n3, "baseline_time_s": t_ref / n_ref, "ratio": (t_ref / n_ref) / (t3 / n3),
        "accuracy": f"{n3} events in {t3:.3f} s ({n3 / t3:.3g} events/s) vs {ev_s_ref:.3g} events/s; "
                    f"status {got.status}"})
    return entries
