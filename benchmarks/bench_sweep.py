"""Benchmark: a 200-point sweep on 2 local Dask workers against the same sweep serial.

Case: ``thesis-7.5-inexact`` (rotating arm, S6 PD + over-compensation alpha = 1.2) at 200 values of
Kd in [0.02, 0.6], task ``simulate`` over a 300 s horizon (exact Filippov events, rtol 1e-10): a
limit cycle for small Kd (simulated for the whole horizon, the expensive points), rest for large Kd
(cheap) — an uneven per-point cost, which is what the automatic batching has to cope with.

Ours: :func:`workbench.sweep.sweep` on a ``distributed.LocalCluster(n_workers=2,
threads_per_worker=1, processes=True)``, automatic batching (≈ 0.5 s of work per task) and, as a
second entry, one point per task (``batch_size=1``) to show what batching buys.
Baseline: the same sweep with ``scheduler="serial"`` (no Dask) in this process.

Serial and distributed runs alternate, best of two each (CI machines are shared: a foreign
process competing for the two cores slows the two workers more than the one serial process, so
the per-point work on both sides is reported to make such contamination visible).
Excluded from the ratio and reported: cluster start-up, and a warm-up sweep of a few points on
the workers and in this process (imports, the compiled simulator's cache); both sides run the
same warm-up. Per-task overhead is reported two ways: the round trip of an empty task (median of
50, one at a time) and, from the sweep itself, (compute time × workers − time spent in points) /
tasks. Accuracy: the rows of the distributed and serial sweeps must be identical except
``wall_time_s``.
"""
from __future__ import annotations

import logging
import math
import os
import statistics
import time

SCENARIO = "thesis-7.5-inexact"
GRID = {"Kd": (0.02, 0.6, 200)}
OPTIONS = {"t_end": 300.0}
WORKERS = 2
REPEATS = 2          # serial and distributed alternate; the best of each counts (the machine may be shared)


def _noop(x: int) -> int:
    return x


def _round_trip(client, n: int = 50) -> float:
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        client.submit(_noop, i, pure=False).result()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run() -> list[dict]:
    from distributed import Client, LocalCluster

    from workbench.sweep import sweep

    common = dict(grid=GRID, task="simulate", options=OPTIONS, progress=False)
    warm = dict(grid={"Kd": (0.05, 0.5, 4)}, task="simulate", options={"t_end": 5.0}, progress=False)

    # warm-up on both sides (imports and the compiled simulator's cache), excluded
    sweep(SCENARIO, scheduler="serial", **warm)
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=WORKERS, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    t_start = time.perf_counter() - t0
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    t_serial = t_dist = math.inf
    try:
        sweep(SCENARIO, scheduler=client, **warm)
        rtt = _round_trip(client)
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            res = sweep(SCENARIO, scheduler="serial", **common)
            dt = time.perf_counter() - t0
            if dt < t_serial:
                t_serial, serial = dt, res
            t0 = time.perf_counter()
            res = sweep(SCENARIO, scheduler=client, **common)
            dt = time.perf_counter() - t0
            if dt < t_dist:
                t_dist, dist = dt, res
        t0 = time.perf_counter()
        single = sweep(SCENARIO, scheduler=client, batch_size=1, **common)
        t_single = time.perf_counter() - t0
    finally:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        client.close()
        cluster.close()

    same = dist.rows() == serial.rows()
    same_single = single.rows() == serial.rows()
    n_fail = sum(1 for r in serial.to_pylist() if r["verdict"] == "fail")
    n_err = serial.info["n_errors"]
    work = serial.info["point_time_s"]
    cores = os.cpu_count()

    def acc(res, identical: bool, t: float) -> str:
        info = res.info
        bs = info["batch_sizes"]
        return (f"rows identical to serial (except wall_time_s): {identical}; {len(res)} points "
                f"({n_fail} limit cycling, {n_err} errors); {info['n_tasks']} tasks, batch size "
                f"{bs['min']}-{bs['max']} (mean {bs['mean']:.1f}); per-task overhead: empty-task round trip "
                f"{1e3 * rtt:.1f} ms, in the sweep {1e3 * (info['overhead_per_task_s'] or 0):.1f} ms/task; "
                f"work in points {work:.2f} s serial / {info['point_time_s']:.2f} s on workers; cluster "
                f"start-up {t_start:.2f} s excluded; {cores} cores, load average {load:.1f} at start; "
                f"best of {REPEATS}; estimated speed-up at equal per-point cost (contention removed): "
                f"{(t_serial / t) * (info['point_time_s'] / work):.2f}x")

    return [
        {"name": f"sweep 200 pts, {WORKERS} local workers, auto batch", "baseline": "same sweep serial (no Dask)",
         "time_s": t_dist, "baseline_time_s": t_serial, "ratio": t_serial / t_dist,
         "accuracy": acc(dist, same, t_dist)},
        {"name": f"sweep 200 pts, {WORKERS} local workers, 1 pt/task", "baseline": "same sweep serial (no Dask)",
         "time_s": t_single, "baseline_time_s": t_serial, "ratio": t_serial / t_single,
         "accuracy": acc(single, same_single, t_single)},
    ]


if __name__ == "__main__":
    for e in run():
        print(e)
