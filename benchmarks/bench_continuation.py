"""Continuation vs brute force: the bifurcation diagram of ``thesis-4.5-rotating-arm`` against the
controller pole distance r ∈ [2.5, 19] (all branches, stable and unstable, with branch switching)
against a brute-force sweep that simulates the scenario's initial state to steady state at each
of 200 values of r and records whether (and with what amplitude) it keeps oscillating.

Both run here, in the same process; the compiled simulator is warmed up first (numba JIT time is
not charged to either side). Falls back to a self-built relay-oscillator family when the scenario
machinery is not importable.
"""
from __future__ import annotations

import math
import time

import numpy as np

N_SWEEP = 200
R_RANGE = (2.5, 19.0)


def _amplitude_interp(branch_pts, r):
    """max x1 on a branch at parameter r (linear interpolation between neighbours), or None."""
    best = None
    for a, b in zip(branch_pts[:-1], branch_pts[1:]):
        if min(a.param, b.param) <= r <= max(a.param, b.param) and a.stable and b.stable:
            w = 0.0 if b.param == a.param else (r - a.param) / (b.param - a.param)
            v = a.max_abs[0] + w * (b.max_abs[0] - a.max_abs[0])
            best = v if best is None else best
    return best


def _thesis_45():
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import initial_state, loop_factory
    from workbench.verify.orbits.continuation import ContinuationSettings, bifurcation_diagram
    from workbench.verify.orbits.shooting import ClosedLoopFlow
    from workbench.verify.orbits.search import detect_recurrence
    from workbench.verify.simulation.simulator import simulate

    sc = get_scenario("thesis-4.5-rotating-arm")
    fac = loop_factory(sc, "r")
    z0 = initial_state(sc.resolve())
    simulate(fac(5.0), z0, 1.0, sensitivity=True)          # JIT warm-up, not timed

    # --- continuation: seeds from a small search at three values of r, then the diagram ----
    t0 = time.perf_counter()
    box = ([-0.5, -2.0, -0.5, -2.0], [0.5, 2.0, 0.5, 2.0])
    diagram = bifurcation_diagram(
        fac, R_RANGE, param_name="r", seed_params=[2.5, 3.5, 5.0, 8.0], search_box=box,
        search_kwargs={"n_initial": 8, "horizon": 40.0, "extra_initial": [z0]}, quiet=True,
        settings=ContinuationSettings(max_steps=300, max_direction_s=5.0))
    t_cont = time.perf_counter() - t0

    # --- brute force: simulate the scenario's initial state to steady state at 200 r ------
    t0 = time.perf_counter()
    rs = np.linspace(*R_RANGE, N_SWEEP)
    t_end = 60.0
    brute = []
    for r in rs:
        loop = fac(float(r))
        tr = simulate(loop, z0, t_end)
        rec = detect_recurrence(tr, t_from=0.6 * t_end, vi=ClosedLoopFlow(loop).section_index, rec_tol=1e-3)
        tail = np.asarray(tr.z)[np.asarray(tr.t) >= 0.8 * t_end]
        osc = bool(rec.found) and tail.size and float(np.ptp(tail[:, 0])) > 1e-6
        brute.append((float(r), osc, float(np.max(np.abs(tail[:, 0]))) if osc else 0.0))
    t_brute = time.perf_counter() - t0

    # --- compare ----------------------------------------------------------------------------
    folds = [b.param for b in diagram.bifurcations if b.type == "fold"]
    last_cycle_cont = max(b.param_span[1] for b in diagram.branches) if diagram.branches else float("nan")
    osc_rs = [r for r, o, _ in brute if o]
    last_cycle_brute = max(osc_rs) if osc_rs else float("nan")
    errs, unmatched = [], []
    for r, o, amp in brute:
        if not o:
            continue
        cand = [_amplitude_interp(b.points, r) for b in diagram.branches]
        cand = [c for c in cand if c is not None]
        e = min((abs(c - amp) / amp for c in cand), default=float("inf"))
        if e < 3e-2:
            errs.append(e)
        else:
            unmatched.append(r)
    n_unstable_pts = sum(1 for b in diagram.branches for p in b.points if not p.stable)
    n_unstable_branch_segments = sum(
        1 for b in diagram.branches for a, c in zip(b.points[:-1], b.points[1:]) if a.stable and not c.stable)
    kinds = sorted({b.type for b in diagram.bifurcations})
    accuracy = (
        f"{len(diagram.branches)} branches ({sum(b.kind == 'asymmetric' for b in diagram.branches)} asymmetric), "
        f"bifurcations {kinds}; cycles end at r = {last_cycle_cont:.4f} (fold(s) at "
        f"{', '.join(f'{f:.4f}' for f in folds) or 'none'}); brute force oscillates up to r = {last_cycle_brute:.4f} "
        f"(grid {np.diff(rs)[0]:.3f}); {len(errs)}/{len(osc_rs)} oscillating runs lie on a computed stable "
        f"branch (max rel. amplitude difference {(max(errs) if errs else float('nan')):.1e})"
        + (f", {len(unmatched)} do not (r ∈ [{min(unmatched):.3f}, {max(unmatched):.3f}])" if unmatched else "")
        + "; "
        f"brute force misses all {n_unstable_pts} unstable branch points "
        f"({n_unstable_branch_segments} unstable segments) and every cycle not reached from x(0)")
    return [{
        "name": "continuation: thesis-4.5 diagram r∈[2.5,19]",
        "baseline": f"brute-force sweep ({N_SWEEP} sims × {t_end:.0f} s)",
        "time_s": t_cont, "baseline_time_s": t_brute, "ratio": t_brute / t_cont,
        "accuracy": accuracy,
        "details": {"target_time_s": 20.0, "within_target": t_cont < 20.0,
                    "diagram": diagram.summary(), "notes": diagram.notes},
    }]


def _relay_family():
    """Fallback: ẍ + cẋ + x = a·sign(ẋ), continuation in c against simulation to steady state."""
    from workbench.verify.orbits.continuation import continue_orbit
    from workbench.verify.orbits.shooting import SwitchedODEFlow, shoot

    a = 0.3

    def fam(c):
        A = np.array([[0.0, 1.0], [-1.0, -c]])
        return SwitchedODEFlow(lambda z: A @ z + np.array([0.0, a]), lambda z: A @ z - np.array([0.0, a]),
                               lambda z: z[1], 2, grad_h=lambda z: np.array([0.0, 1.0]),
                               jac_plus=lambda z: A, jac_minus=lambda z: A, odd=True, rtol=1e-10)

    def truth(c):
        z = c / 2
        q = math.exp(-z * math.pi / math.sqrt(1 - z * z))
        return a * (1 + q) / (1 - q)

    t0 = time.perf_counter()
    orb = shoot(fam(0.2), [truth(0.2), 0.0], 2 * math.pi)
    br, _, _ = continue_orbit(fam, orb, 0.2, (0.1, 0.8))
    t_cont = time.perf_counter() - t0
    t0 = time.perf_counter()
    errs = []
    for c in np.linspace(0.1, 0.8, N_SWEEP // 10):
        tr = fam(float(c)).trajectory(np.array([2.0, 0.0]), 80.0)
        amp = float(np.max(np.abs(tr.z[tr.t > 60.0, 0])))
        errs.append(abs(amp - truth(c)) / truth(c))
    t_brute = time.perf_counter() - t0
    err_cont = max(abs(p.max_abs[0] - truth(p.param)) / truth(p.param) for p in br.points)
    return [{"name": "continuation: relay oscillator c∈[0.1,0.8]",
             "baseline": f"brute-force sweep ({N_SWEEP // 10} sims)", "time_s": t_cont,
             "baseline_time_s": t_brute, "ratio": t_brute / t_cont,
             "accuracy": f"amplitude error vs closed form: continuation {err_cont:.1e}, brute force {max(errs):.1e}"}]


def run() -> list[dict]:
    try:
        import workbench.verify.simulation.assemble  # noqa: F401
        import workbench.verify.simulation.simulator  # noqa: F401
        from workbench.models.scenario import get_scenario

        get_scenario("thesis-4.5-rotating-arm")
    except Exception:  # the scenario machinery is not there: self-built system
        return _relay_family()
    return _thesis_45()


if __name__ == "__main__":
    for e in run():
        print(e["name"], f"{e['time_s']:.2f} s vs {e['baseline_time_s']:.2f} s, ratio {e['ratio']:.1f}")
        print("  ", e["accuracy"])
        if "details" in e:
            print(e["details"]["diagram"])
