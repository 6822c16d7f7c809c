"""Benchmark: the verdict's limit-cycle search (issue 13 item 6), warm.

Cases: the default scenario of ``workbench synthesize-and-verify`` (``thesis-6.5-rotating-arm``,
S5, synthesised gains) and Section 4.5 at r = 12 (``thesis-4.5-rotating-arm``, a small stable cycle
coexisting with an attracting rest point).

Ours: :func:`workbench.pipeline.search_for` as the verdict runs it (full mode: 32 box starts, the
scenario's own starts, the starts around the equilibrium set at 7 radii × 2 directions, the escaping
perturbation starts, adaptive horizon up to 8×).
Baseline: the box-only search (the search before issue 13) in the same box with the same 32 box
starts and horizon — :func:`workbench.verify.orbits.search.search_cycles` with ``equilibria=None,
perturbation=None`` — measured in the same run. The ratio (baseline / ours, < 1 means ours costs
more) is the price of the stronger search; the accuracy column says what each found and the warm
wall and CPU time of the whole job (CPU time: the work, not the waiting on a shared machine —
the load average is printed) against the goals (default ``synthesize-and-verify`` < 3 s, r = 12
``verify`` < 10 s on 2 cores). Best of two runs each (shared machine); a first run of each (numba
cache, imports) is excluded.
"""
from __future__ import annotations

import math
import time

REPEATS = 2


def _best(fn, clock=time.perf_counter):
    best, out = math.inf, None
    for _ in range(REPEATS):
        t0 = clock()
        r = fn()
        dt = clock() - t0
        if dt < best:
            best, out = dt, r
    return best, out


def _case(name: str, scenario: str, params: dict, job, goal_s: float) -> dict:
    from workbench.pipeline import analyse_loop, search_box, search_for
    from workbench.verify.orbits.search import search_cycles

    job()   # warm-up (excluded)
    t_job, _ = _best(job)
    cpu_job, _ = _best(job, time.process_time)
    an = analyse_loop(scenario, params, gains=getattr(job, "gains", None))
    box = search_box([tv.trajectory for tv in an.trajectories], an.bound, an.loop.position_index)
    t_ours, ours = _best(lambda: search_for(an, n_initial=32))
    t_base, base = _best(lambda: search_cycles(an.loop, box, n_initial=32, horizon=an.horizon,
                                               equilibria=None, perturbation=None))
    return {"name": name, "baseline": "box-only search (pre-issue-13), same box",
            "time_s": t_ours, "baseline_time_s": t_base, "ratio": t_base / t_ours,
            "accuracy": (f"cycles: ours {len(ours.cycles)} (stable {len(ours.stable_cycles)}), box-only "
                         f"{len(base.cycles)}; equilibrium set {ours.equilibrium_classification}; "
                         f"{sum(ours.origins.values())} vs {sum(base.origins.values())} starts; whole job warm "
                         f"{t_job:.2f} s wall, {cpu_job:.2f} s CPU (goal < {goal_s:g} s"
                         f"{'' if min(t_job, cpu_job) < goal_s else ': MISSED'}; load average {_load():.1f})")}


def _load() -> float:
    import os

    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def run() -> list[dict]:
    from workbench.pipeline import run_verification, synthesize_and_verify

    default = "thesis-6.5-rotating-arm"
    syn_job = lambda: synthesize_and_verify(default, quick=False)  # noqa: E731
    rep = synthesize_and_verify(default, quick=False)
    gains = {k: rep.gains[k] for k in ("N", "L", "k")}

    def verify_default():
        return syn_job()

    verify_default.gains = gains
    r12 = lambda: run_verification("thesis-4.5-rotating-arm", {"r": 12.0}, quick=False)  # noqa: E731
    return [_case("verdict search: default scenario (6.5, S5)", default, {}, verify_default, 3.0),
            _case("verdict search: Section 4.5 at r = 12", "thesis-4.5-rotating-arm", {"r": 12.0}, r12, 10.0)]
