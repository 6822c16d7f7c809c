"""Benchmark: the compiled event-driven Filippov simulator against the thesis's own numerics.

Case: rotating arm (Table 4.1), structure S3 (SPEC §3, §7.3) with N = [−0.26, −0.06],
L = [2.3077, 1.4793], x(0) = [3.1, 0], x̂(0) = [3, 0], 100 s (the thesis's limit-cycling case).

Baseline: the switch model [2.13], [4.3] (η = 1e−5, stuck phase v̇ = −(Fv/J)·v) integrated with
SciPy ``solve_ivp`` (RK45, rtol = atol = 1e−9), right-hand side in plain Python — the thesis's
method re-implemented.  Its event times (v = 0 and x̂2 = 0 crossings) come from ``solve_ivp``
event functions in a second, untimed run; the timed baseline run has no event functions (the
faster of the two, so the ratio is conservative).

Ours: ``simulate(method="exact")`` at the baseline's tolerances (rtol = atol = 1e−9) and at our
defaults (rtol = 1e−10, atol = 1e−12), and, like for like, ``simulate(method="switch",
eta=1e-5, rtol=atol=1e-9)``.  Numba compile time is excluded (one warm-up call first); our times
are the best of five runs, the baseline's the best of two.

Accuracy: both results are compared with a reference (our exact method at rtol = 1e−13,
atol = 1e−15): max |Δ| of the final state and max |Δt| of the matched event times.  A further
entry runs ours at *matched accuracy*: the loosest tolerance (1e−5 … 1e−8) at which our errors
are still at most a tenth of the baseline's, with the same event sequence.
"""
from __future__ import annotations

import math
import time

import numpy as np

from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.simulator import simulate

J, FV, FC, FS, VS = 0.0260, 0.0710, 0.4195, 0.5005, 0.15
N = np.array([-0.26, -0.06])
L = np.array([2.3077, 1.4793])
Z0 = np.array([3.1, 0.0, 3.0, 0.0])
T_END = 100.0
ETA = 1e-5


def s3_loop() -> ClosedLoop:
    law = np.array([[1, FC, FS, VS, 2, 0], [1, FC, FS, VS, 2, 0]], dtype=float)
    A = np.array([[0, 1], [0, -FV / J]])
    B = np.array([0, 1 / J])
    C = np.array([1.0, 0])
    Az = np.block([[A, np.outer(B, N)], [np.outer(L, C), A - np.outer(L, C) + np.outer(B, N)]])
    b = np.r_[B, 0, 0]
    return ClosedLoop(Az, b, np.array([0, 1.0, 0, 0]), law, d=b.copy(),
                      g=np.array([0, 0, 0, 1.0]), h=np.zeros(4), compensation=law,
                      comp_scale=1.0, position_index=0, state_names=("x1", "x2", "xh1", "xh2"))


def _g(s: float) -> float:
    return FC + (FS - FC) * math.exp(-(s / VS) ** 2)


def _rhs_switch(t, z):
    """The thesis's switch model [4.3] for S3, plain Python."""
    x1, x2, xh1, xh2 = z
    w = xh2
    fh = _g(w) if w > 0 else (-_g(-w) if w < 0 else 0.0)
    u = N[0] * xh1 + N[1] * xh2 + fh
    v = x2
    if v > ETA:
        f = _g(v)
    elif v < -ETA:
        f = -_g(-v)
    else:
        fex = u                       # external force at rest [3.2]
        if abs(fex) <= FS:
            f = fex                   # stuck: J v' = -Fv v  [4.4], [4.5]
        else:
            f = FS if fex > 0 else -FS
    e = x1 - xh1
    return [x2, (u - FV * x2 - f) / J,
            xh2 + L[0] * e,
            (N[0] * xh1 + N[1] * xh2 - FV * xh2) / J + L[1] * e]


def _baseline(events: bool):
    from scipy.integrate import solve_ivp
    ev = None
    if events:
        ev = [lambda t, z: z[1], lambda t, z: z[3]]
    return solve_ivp(_rhs_switch, (0.0, T_END), Z0, method="RK45", rtol=1e-9, atol=1e-9,
                     events=ev)


def _match(ref_t: np.ndarray, t: np.ndarray) -> tuple[float, int]:
    """max |Δt| from each reference event time to the nearest time in t (and the count)."""
    if len(ref_t) == 0 or len(t) == 0:
        return float("nan"), 0
    idx = np.clip(np.searchsorted(t, ref_t), 1, len(t) - 1)
    d = np.minimum(np.abs(t[idx] - ref_t), np.abs(t[idx - 1] - ref_t))
    return float(np.max(d)), int(len(ref_t))


def _best_of(fn, n=5):
    best = float("inf")
    out = None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _accuracy(traj, ref) -> tuple[float, float, float]:
    """(final-state error, max event-time error of v = 0 crossings, of x̂2 = 0 crossings)."""
    err = float(np.max(np.abs(traj.final_state - ref.final_state)))
    dx, _ = _match(ref.event_times("crossing"), traj.event_times("crossing"))
    dw, _ = _match(ref.event_times("comp_crossing"), traj.event_times("comp_crossing"))
    return err, dx, dw


def run() -> list[dict]:
    loop = s3_loop()
    # warm-up: numba compile / cache load, excluded from the timings
    simulate(loop, Z0, 1.0)
    simulate(loop, Z0, 1.0, method="switch", eta=ETA)

    ref = simulate(loop, Z0, T_END, rtol=1e-13, atol=1e-15)
    n_x = len(ref.event_times("crossing"))
    n_w = len(ref.event_times("comp_crossing"))

    t_same, ours_same = _best_of(lambda: simulate(loop, Z0, T_END, rtol=1e-9, atol=1e-9))
    t_def, ours_def = _best_of(lambda: simulate(loop, Z0, T_END))
    t_sw, ours_sw = _best_of(lambda: simulate(loop, Z0, T_END, method="switch", eta=ETA,
                                              rtol=1e-9, atol=1e-9))
    t_base, base = _best_of(lambda: _baseline(events=False), n=2)
    base_ev = _baseline(events=True)               # untimed: the baseline's event times

    zb = base.y[:, -1]
    err_base = float(np.max(np.abs(zb - ref.final_state)))
    bt_x = np.sort(base_ev.t_events[0][base_ev.t_events[0] > 0])   # t = 0: the start on v = 0
    bt_w = np.sort(base_ev.t_events[1][base_ev.t_events[1] > 0])
    dt_base_x, _ = _match(ref.event_times("crossing"), bt_x)
    dt_base_w, _ = _match(ref.event_times("comp_crossing"), bt_w)
    base_acc = (f"scipy: final state {err_base:.1e}, event times {dt_base_x:.1e} s (v=0) / "
                f"{dt_base_w:.1e} s (xh2=0), {len(bt_x)}+{len(bt_w)} events")

    def exact_acc(traj, label):
        e, dx, dw = _accuracy(traj, ref)
        return (f"{label} vs reference (exact, rtol 1e-13; {n_x} v=0 + {n_w} xh2=0 crossings): "
                f"ours: final state max|dz| {e:.1e}, event times max|dt| {dx:.1e} s (v=0) / "
                f"{dw:.1e} s (xh2=0), {len(traj.events)} events; {base_acc}; ours - scipy final "
                f"state {np.max(np.abs(traj.final_state - zb)):.1e} (the switch model's own "
                f"error); numba compile excluded, best of 5 (scipy best of 2)")

    # matched accuracy: the loosest tolerance whose errors (final state and both kinds of event
    # times, against the reference) are still ten times smaller than the baseline's
    matched = None
    for tol in (1e-5, 1e-6, 1e-7, 1e-8):
        tr = simulate(loop, Z0, T_END, rtol=tol, atol=tol)
        e, dx, dw = _accuracy(tr, ref)
        if tr.status == "completed" and len(tr.events) == n_x + n_w and \
                e <= 0.1 * err_base and dx <= 0.1 * dt_base_x and dw <= 0.1 * dt_base_w:
            matched = tol
            break
    entries = []
    if matched is not None:
        t_m, ours_m = _best_of(lambda: simulate(loop, Z0, T_END, rtol=matched, atol=matched))
        entries.append(
            {"name": f"simulate exact Filippov S3 arm 100 s (matched accuracy, rtol=atol={matched:g})",
             "baseline": "solve_ivp RK45 switch eta=1e-5 rtol=atol=1e-9", "time_s": t_m,
             "baseline_time_s": t_base, "ratio": t_base / t_m,
             "accuracy": exact_acc(ours_m, "loosest tolerance with errors <= 1/10 of scipy's;")})
    e_sw = float(np.max(np.abs(ours_sw.final_state - zb)))
    return entries + [
        {"name": "simulate exact Filippov S3 arm 100 s (rtol=atol=1e-9)",
         "baseline": "solve_ivp RK45 switch eta=1e-5 rtol=atol=1e-9", "time_s": t_same,
         "baseline_time_s": t_base, "ratio": t_base / t_same,
         "accuracy": exact_acc(ours_same, "same tolerances;")},
        {"name": "simulate exact Filippov S3 arm 100 s (default rtol 1e-10, atol 1e-12)",
         "baseline": "solve_ivp RK45 switch eta=1e-5 rtol=atol=1e-9", "time_s": t_def,
         "baseline_time_s": t_base, "ratio": t_base / t_def,
         "accuracy": exact_acc(ours_def, "default tolerances;")},
        {"name": "simulate switch model (compiled DP45) S3 arm 100 s",
         "baseline": "solve_ivp RK45 switch eta=1e-5 rtol=atol=1e-9", "time_s": t_sw,
         "baseline_time_s": t_base, "ratio": t_base / t_sw,
         "accuracy": f"same model, eta and tolerances: final state max|dz| vs scipy {e_sw:.1e}; "
                     f"both vs the exact reference {err_base:.1e}; numba compile excluded"},
    ]


if __name__ == "__main__":
    for e in run():
        print(e)
