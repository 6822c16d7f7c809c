"""Benchmark: the verdict's limit-cycle search, warm.

Cases: the default scenario of ``workbench synthesize-and-verify`` (``thesis-6.5-rotating-arm``,
S5, synthesised gains) and Section 4.5 at r = 12 (``thesis-4.5-rotating-arm``, a small stable cycle
coexisting with an attracting rest point).

Ours: :func:`workbench.pipeline.search_for` as the verdict runs it (full mode: 32 box starts, the
scenario's own starts, the starts around the equilibrium set at 7 radii × 2 directions, the escaping
perturbation starts, adaptive horizon up to 8×).
Baseline: the box-only search in the same box with the same 32 box
starts and horizon — :func:`workbench.verify.orbits.search.search_cycles` with ``equilibria=None,
perturbation=None`` — measured in the same run. The ratio (baseline / ours, < 1 means ours costs
more) is the price of the stronger search; the accuracy column says what each found and the warm
wall and CPU time of the whole job (CPU time: the work, not the waiting on a shared machine —
the load average is printed) against the goals (default ``synthesize-and-verify`` < 3 s, r = 12
``verify`` < 10 s on 2 cores). Best of two runs each (shared machine); a first run of each (numba
cache, imports) is excluded.

Two entries split the default main job's work, CPU seconds, best of two:

* the ``simulate`` calls the job makes (replayed: the same loops, initial states, horizons and
  options) against the compiled kernel alone (the time spent inside ``_event_loop.run_chunk`` during those
  calls): what is left is the Python around the kernel per call. For scale, the accuracy column
  also gives what building one ``Event`` object per event (what ``simulate`` did before its
  events became an ``EventLog``) costs on the same trajectories;
* the whole in-process job (:func:`workbench.pipeline.synthesize_and_verify`) against the kernel
  time inside it: the ratio is the share of the work that is compiled integration.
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


class _KernelClock:
    """Wraps ``_event_loop.run_chunk`` (as ``simulator`` calls it) to add up the CPU time inside it."""

    def __init__(self) -> None:
        from workbench.verify.simulation import _event_loop as L

        self.K, self.orig, self.cpu, self.chunks = L, L.run_chunk, 0.0, 0

    def __enter__(self) -> "_KernelClock":
        orig = self.orig

        def timed(*args):
            t0 = time.process_time()
            out = orig(*args)
            self.cpu += time.process_time() - t0
            self.chunks += 1
            return out

        self.K.run_chunk = timed
        return self

    def __exit__(self, *exc) -> None:
        self.K.run_chunk = self.orig


def _main_job_split(default: str) -> list[dict]:
    import numpy as np

    from workbench.pipeline import synthesize_and_verify
    from workbench.verify.simulation import simulator as S
    from workbench.verify.simulation.trajectory import Event, EventKind

    calls: list[tuple] = []
    orig = S.simulate

    def record(loop, z0, t_end, **kw):
        calls.append((loop, np.array(z0, dtype=float), t_end, dict(kw)))
        return orig(loop, z0, t_end, **kw)

    S.simulate = record
    try:
        synthesize_and_verify(default, quick=False)
    finally:
        S.simulate = orig

    def replay():
        return [orig(loop, z0, t_end, **kw) for loop, z0, t_end, kw in calls]

    replay()
    best = (math.inf, math.inf, None)
    for _ in range(REPEATS):
        with _KernelClock() as kc:
            t0 = time.process_time()
            trajs = replay()
            dt = time.process_time() - t0
        if dt < best[0]:
            best = (dt, kc.cpu, trajs)
    t_sim, t_kernel, trajs = best
    n = len(calls)
    n_events = sum(len(tr.events) for tr in trajs)
    steps = sum(tr.stats["steps"] for tr in trajs)
    kinds = tuple(EventKind)
    t0 = time.process_time()
    for tr in trajs:
        ev = tr.events
        [Event(float(t), kinds[int(k)], z.copy(), int(a), int(b))
         for t, k, z, a, b in zip(ev.t, ev.kind_code, ev.z, ev.from_mode, ev.to_mode)]
    t_objects = time.process_time() - t0
    over = t_sim - t_kernel
    entries = [{
        "name": "main job: its simulate() calls (CPU)",
        "baseline": "the compiled kernel alone, same calls",
        "time_s": t_sim, "baseline_time_s": t_kernel, "ratio": t_kernel / t_sim,
        "accuracy": (f"{n} calls, {steps} steps, {n_events} events; Python around the kernel "
                     f"{1e3 * over / n:.2f} ms per call ({100 * over / t_sim:.0f} % of simulate); one "
                     f"Event object per event (simulate before the EventLog) would add "
                     f"{1e3 * t_objects / n:.1f} ms per call"),
    }]
    synthesize_and_verify(default, quick=False)
    best_job = (math.inf, math.inf)
    for _ in range(REPEATS):
        with _KernelClock() as kc:
            t0 = time.process_time()
            synthesize_and_verify(default, quick=False)
            dt = time.process_time() - t0
        if dt < best_job[0]:
            best_job = (dt, kc.cpu)
    t_job, t_job_kernel = best_job
    entries.append({
        "name": "main job: pipeline work, warm, in-process (CPU)",
        "baseline": "its compiled simulator kernel time",
        "time_s": t_job, "baseline_time_s": t_job_kernel, "ratio": t_job_kernel / t_job,
        "accuracy": (f"work {t_job:.2f} CPU-s, of which {t_job_kernel:.2f} s integration in {n} simulations "
                     f"({1e3 * t_job_kernel / n:.1f} ms each: {steps // n} steps, {n_events // n} events "
                     f"per run); the rest is synthesis (cvxpy), checks and the search's Python"),
    })
    return entries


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
            _case("verdict search: Section 4.5 at r = 12", "thesis-4.5-rotating-arm", {"r": 12.0}, r12, 10.0),
            *_main_job_split(default)]
