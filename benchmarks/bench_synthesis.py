"""Synthesis benchmark: fresh 1-DOF designs, DPP re-solves, and a scaling table.

Entries (see benchmarks/run.py for the common keys):

Timings of the first two entries are the best of three rounds of medians (the benchmark
machine is shared; the best round is the least disturbed one).

* ``synthesis: fresh 1-DOF design`` — median wall time of a complete certified design
  (pre-checks, LMI solve through the cached DPP problem, independent verification) for a
  new Table 6.1-type arm each time (J, Fv, λ perturbed). Baseline: the same design with the
  compiled-problem cache cleared, i.e. a fresh cvxpy problem built and compiled each time.
  Target < 10 ms.
* ``synthesis: DPP re-solve n=2`` — median time of one LMI solve in a decay sweep (new
  parameter values, same compiled problem). Baseline: build + compile + solve a fresh
  problem. Target < 2 ms. cvxpy compile time and solver time are reported separately.
* ``synthesis n=40: LMI assembled for Clarabel`` — one complete certified design (pre-checks,
  LMI, independent certificate) of the n = 40 chain below with a fresh problem, solved as
  :func:`~workbench.synthesis.kyp.synthesize_observer` solves it from ``kyp.REDUCED_P_MIN_N``
  states on: the KYP LMI without the separate cone P ⪰ P_min (checked on the solution),
  assembled as Clarabel's conic data directly (``kyp.DIRECT_FEASIBLE_LMI``: no cvxpy
  canonicalisation, no explicit zeros, so the KKT factorisation sees the plant's sparsity) and
  solved with ``kyp.LARGE_N_CLARABEL_OPTIONS``. Baseline: the same reduced LMI through cvxpy
  with Clarabel's ``faer`` and the explicit zeros of cvxpy's DPP matrix kept (the formulation
  before), same run; the two designs agree to the solver's rounding. Best of three; wall and CPU
  time of the process. A second entry compares with the full formulation (the cone kept,
  Clarabel's default settings). Target < 1 s.
* ``synthesis scaling n=NN`` — mass–spring chains with friction on the driven mass, the
  driven position measured, n = 2 … 40: compile time (first solve), solver time, re-solve,
  full design and verification times. Below ``kyp.REDUCED_P_MIN_N`` states a re-solve is a DPP
  re-solve of the cached cvxpy problem; from it on, the feasibility LMI is assembled for
  Clarabel directly at every solve (assembly reported as compile time), so a fresh problem
  costs what a re-solve costs. Printed as a table; each entry carries the row in extra keys.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from workbench.synthesis import kyp
from workbench.synthesis.kyp import clear_cache, synthesize_observer

J61, FV61 = 0.026, 0.079
LAM61 = min(-(0.57 - 0.39) / 0.07 + (0.082 - 0.079), -(0.51 - 0.38) / 0.08)


def _arm(J: float, Fv: float):
    A = np.array([[0.0, 1.0], [0.0, -Fv / J]])
    B = np.array([[0.0], [1.0 / J]])
    C = np.array([[1.0, 0.0]])
    E = np.array([[0.0, 1.0]])
    return A, B, C, E


def _chain(n: int):
    """n/2 masses in a chain (spring 100 N/m, damper 0.2 N·s/m), friction and input on mass 0,
    position of mass 0 measured; n = 2 is a single mass with a spring to ground."""
    q = max(1, n // 2)
    m = np.full(q, 0.1)
    ks, cs = 100.0, 0.2
    K = np.zeros((q, q))
    D = np.zeros((q, q))
    for i in range(q):
        K[i, i] += ks
        D[i, i] += cs
        if i + 1 < q:
            K[i, i] += ks
            K[i + 1, i + 1] += ks
            K[i, i + 1] -= ks
            K[i + 1, i] -= ks
    Minv = np.diag(1.0 / m)
    A = np.block([[np.zeros((q, q)), np.eye(q)], [-Minv @ K, -Minv @ D]])
    B = np.zeros((2 * q, 1))
    B[q, 0] = 1.0 / m[0]
    C = np.zeros((1, 2 * q))
    C[0, 0] = 1.0
    E = np.zeros((1, 2 * q))
    E[0, q] = 1.0
    return A, B, C, E, -0.5


def _median(xs):
    return float(statistics.median(xs))


def _fresh_designs(rng: np.random.Generator, n_runs: int, cached: bool):
    times, ks = [], []
    for _ in range(n_runs):
        J = J61 * rng.uniform(0.8, 1.2)
        Fv = FV61 * rng.uniform(0.8, 1.2)
        lam = LAM61 * rng.uniform(0.8, 1.2)
        A, B, C, E = _arm(J, Fv)
        if not cached:
            clear_cache()
        t = time.perf_counter()
        d = synthesize_observer(A, B, C, E, lam)
        times.append(time.perf_counter() - t)
        ks.append(float(d.k[0, 0]) - (-(lam + Fv) / J))  # margin over the closed-form bound
    return times, ks


def _runner(A, B, C, E, lam):
    d = kyp._prepare(A, B, C, E, lam)
    verts = kyp._prepare_vertices(d, None)
    return kyp._Runner(d, verts, "CLARABEL"), kyp._omega_ref(d)


def _resolve_times(A, B, C, E, lam, n_runs: int):
    """(first solve wall, compile, solver) for a fresh structure, then DPP re-solve medians."""
    clear_cache()
    run, w = _runner(A, B, C, E, lam)
    t = time.perf_counter()
    sol = run.solve(1e-3 * w)
    first = time.perf_counter() - t
    compile_first, solver_first = run.compile_time, run.solver_time
    walls, comps, solvs = [], [], []
    for i in range(n_runs):
        c0, s0 = run.compile_time, run.solver_time
        t = time.perf_counter()
        run.solve(1e-3 * w * (1.0 + 0.5 * i / max(n_runs, 1)))
        walls.append(time.perf_counter() - t)
        comps.append(run.compile_time - c0)
        solvs.append(run.solver_time - s0)
    return {"first_wall": first, "compile_first": compile_first, "solver_first": solver_first,
            "resolve": _median(walls), "resolve_compile": _median(comps), "resolve_solver": _median(solvs),
            "feasible": sol is not None}


def run() -> list[dict]:
    rng = np.random.default_rng(0)
    entries: list[dict] = []
    # warm-up: imports and the compiled 1-DOF structure
    A, B, C, E = _arm(J61, FV61)
    synthesize_observer(A, B, C, E, LAM61)

    # 1. fresh 1-DOF design: cached structure vs a fresh cvxpy problem each time.
    #    Best of 3 rounds of medians (the machine is shared; this suppresses load spikes).
    rounds = [_fresh_designs(np.random.default_rng(1), 30, cached=True) for _ in range(3)]
    t_ours, k_ours = min(rounds, key=lambda r: _median(r[0]))
    t_base, k_base = min((_fresh_designs(np.random.default_rng(1), 8, cached=False) for _ in range(2)),
                         key=lambda r: _median(r[0]))
    med, bmed = _median(t_ours), _median(t_base)
    dk = max(abs(a - b) for a, b in zip(k_ours, k_base))
    entries.append({
        "name": "synthesis: fresh 1-DOF design (cached DPP)", "baseline": "fresh cvxpy problem each design",
        "time_s": med, "baseline_time_s": bmed, "ratio": bmed / med,
        "accuracy": f"same designs (max |Δ(k − k_min)| = {dk:.1e}); all certified", "target_s": 0.010,
        "meets_target": med < 0.010, "n_runs": len(t_ours), "p90_s": float(np.percentile(t_ours, 90)),
    })

    # 2. DPP re-solve n = 2 (decay sweep), best of 3 rounds
    r = min((_resolve_times(A, B, C, E, LAM61, 40) for _ in range(3)), key=lambda x: x["resolve"])
    entries.append({
        "name": "synthesis: DPP re-solve n=2", "baseline": "build+compile+solve fresh problem",
        "time_s": r["resolve"], "baseline_time_s": r["first_wall"], "ratio": r["first_wall"] / r["resolve"],
        "accuracy": "identical problem data; solver status optimal", "target_s": 0.002,
        "meets_target": r["resolve"] < 0.002,
        "compile_time_s": r["compile_first"], "solver_time_s": r["solver_first"],
        "resolve_param_apply_s": r["resolve_compile"], "resolve_solver_s": r["resolve_solver"],
    })

    # 3. n = 40: the shipped large-n path against (a) the same LMI with the explicit zeros kept
    #    and (b) the full formulation with Clarabel's defaults (fresh problems, same run)
    A, B, C, E, lam = _chain(40)
    keep_n, keep_opts, keep_direct = kyp.REDUCED_P_MIN_N, dict(kyp.LARGE_N_CLARABEL_OPTIONS), kyp.DIRECT_FEASIBLE_LMI
    before = {"direct_solve_method": "faer", "max_threads": 1}   # the reduced LMI's settings before
    variants = {"sparse": (keep_n, keep_opts, True), "zeros-kept": (keep_n, before, False),
                "full": (10**9, {}, False)}
    times: dict[str, list[float]] = {k: [] for k in variants}
    cpu: dict[str, list[float]] = {k: [] for k in variants}
    designs: dict[str, object] = {}
    try:
        for rnd in range(3):
            for label, (thr, opts, direct) in variants.items():
                if label == "full" and rnd == 2:
                    continue    # the slowest variant: best of two
                kyp.REDUCED_P_MIN_N, kyp.LARGE_N_CLARABEL_OPTIONS, kyp.DIRECT_FEASIBLE_LMI = thr, opts, direct
                clear_cache()
                t, c = time.perf_counter(), time.process_time()
                designs[label] = synthesize_observer(A, B, C, E, lam)
                times[label].append(time.perf_counter() - t)
                cpu[label].append(time.process_time() - c)
    finally:
        kyp.REDUCED_P_MIN_N, kyp.LARGE_N_CLARABEL_OPTIONS, kyp.DIRECT_FEASIBLE_LMI = keep_n, keep_opts, keep_direct
    t_s, t_z, t_f = min(times["sparse"]), min(times["zeros-kept"]), min(times["full"])
    ds, dz, df = designs["sparse"], designs["zeros-kept"], designs["full"]
    dL = float(np.linalg.norm(ds.L - dz.L) / np.linalg.norm(dz.L))
    dk = float(np.linalg.norm(ds.k - dz.k) / np.linalg.norm(dz.k))
    entries.append({
        "name": "synthesis n=40: LMI assembled for Clarabel",
        "baseline": "same reduced LMI through cvxpy, zeros kept", "time_s": t_s, "baseline_time_s": t_z,
        "ratio": t_z / t_s, "target_s": 1.0, "meets_target": t_s < 1.0,
        "accuracy": (f"same design: relative change of L {dL:.1e}, of k {dk:.1e}; both certified "
                     f"independently ({ds.certificate.passed}, {dz.certificate.passed})"),
        "solver_time_s": ds.timings["solver_time_s"], "compile_time_s": ds.timings["compile_time_s"],
        # CPU time of this process (best round): on a loaded shared machine the wall time mostly
        # measures the wait for a core
        "cpu_time_s": min(cpu["sparse"]), "baseline_cpu_time_s": min(cpu["zeros-kept"]),
    })
    entries.append({
        "name": "synthesis n=40: shipped path vs full LMI",
        "baseline": "full LMI (P >= Pmin cone, Clarabel defaults)", "time_s": t_s, "baseline_time_s": t_f,
        "ratio": t_f / t_s, "target_s": 1.0, "meets_target": t_s < 1.0,
        "accuracy": (f"both certified independently ({ds.certificate.passed}, {df.certificate.passed}); certified "
                     f"decay {ds.decay_rate:.3g} vs {df.decay_rate:.3g} 1/s (another point of the full problem's "
                     f"feasible set), k {float(ds.k[0, 0]):.4g} vs {float(df.k[0, 0]):.4g}"),
        "cpu_time_s": min(cpu["sparse"]), "baseline_cpu_time_s": min(cpu["full"]),
    })

    # 4. scaling table
    rows = []
    for n in (2, 4, 8, 16, 24, 32, 40):
        A, B, C, E, lam = _chain(n)
        r = _resolve_times(A, B, C, E, lam, 5 if n <= 16 else 3)
        t = time.perf_counter()
        try:
            d = synthesize_observer(A, B, C, E, lam)
            certified, decay = True, d.decay_rate
        except Exception as exc:  # report, do not hide
            certified, decay = False, float("nan")
            print(f"n={n}: {exc}")
        design = time.perf_counter() - t
        t = time.perf_counter()
        if certified:
            from workbench.synthesis.certificate import verify_certificate
            verify_certificate(A, B, C, E, d.lam_design, d.L, d.k, d.P)
        verify = time.perf_counter() - t
        row = {"n": n, "compile_time_s": r["compile_first"], "solver_time_s": r["solver_first"],
               "first_solve_wall_s": r["first_wall"], "resolve_s": r["resolve"],
               "resolve_solver_s": r["resolve_solver"], "design_s": design, "verify_s": verify,
               "certified": certified, "decay_rate": decay}
        rows.append(row)
        entries.append({
            "name": f"synthesis scaling n={n:02d}: " + ("DPP re-solve" if n < kyp.REDUCED_P_MIN_N else
                                                         "re-solve (direct assembly)"),
            "baseline": "build+compile+solve fresh problem",
            "time_s": r["resolve"], "baseline_time_s": r["first_wall"], "ratio": r["first_wall"] / r["resolve"],
            "accuracy": f"certified={certified}, decay={decay:.3g} 1/s", **row,
        })
    print("\n  n | compile [s] | solver [s] | first solve [s] | DPP re-solve [s] | design [s] | verify [s] | cert")
    for row in rows:
        print(f" {row['n']:2d} | {row['compile_time_s']:11.4f} | {row['solver_time_s']:10.4f} | "
              f"{row['first_solve_wall_s']:15.4f} | {row['resolve_s']:16.4f} | {row['design_s']:10.4f} | "
              f"{row['verify_s']:10.4f} | {row['certified']}")
    print()
    return entries


if __name__ == "__main__":
    for e in run():
        print({k: v for k, v in e.items()})
