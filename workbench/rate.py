"""Verification at the sample rate: the verdict of the sampled-data loop, and the slowest rate
(coarsest encoder) at which it still passes.

:func:`verify_sampled` is ``workbench verify --rate HZ`` (and ``synthesize-and-verify --rate``):
the design's :class:`~workbench.verify.simulation.sampled.DiscreteCompensator` (discrete
observer and compensation, encoder, delay, DAC, saturation) against the exact Filippov plant
between samples (:func:`~workbench.verify.simulation.sampled.simulate_sampled`).  The verdict is
``pass`` only if

1. the design's own checks hold (certificate where the structure has one, linear part Hurwitz:
   :func:`workbench.pipeline.structure_checks`, the same as the continuous verdict);
2. every run — from the scenario's initial conditions and from ``n_search`` space-filling
   starts in the box of the continuous verdict's search (:func:`workbench.report.search_box`,
   :func:`workbench.verify.orbits.search.initial_states`) — completes its horizon and, over its
   last half, is **at rest to the encoder's resolution**: the true position moves by less than
   one encoder count peak to peak, so the reading takes at most two adjacent values (a loop
   that sticks next to an encoder edge may keep flipping the reading there: it cannot be told
   from rest by the encoder and moves by far less than a count);
3. where it rests, the position error is inside the **bound in counts**: the continuous loop's
   equilibrium-set bound b ([6.13], :func:`workbench.pipeline.equilibria_of`) in counts plus
   ``count_allowance`` counts (default 2: the reading's ±½ count, and a rest next to the edge of
   the next count, where the controller sees one count more than the rest set allows).  This
   allowance is a stated tolerance of the verdict, not a derived bound: the quantised loop's rest
   positions are decided by its dynamics (the compensation at the differenced velocity kicks a
   stuck plant loose), and no closed form is known here.

A run that keeps moving by a count or more is searched for a **cycle of the sampled map** by
recurrence: the closed-loop state at the sample instants (plant state and observer estimate)
returning, for two whole periods, to within ``rec_tol`` (relative to each component's range in
the window) of its value P samples earlier.  A cycle found is named in the reasons (period,
amplitude in counts, the start it came from) and handed to **shooting on the sampled map**
(:func:`confirm_sampled_cycle`): Newton on the P-sample return map from the recurrence's state,
with the Jacobian (whose eigenvalues are the cycle's multipliers) by central differences.  The
map is piecewise smooth: encoder edges, stick/slip switches and the branch of F̂ at w = 0 cut it
into pieces, and the shooting is done only where every perturbed run keeps the readings, modes
and event count of the nominal one (the report says where it is not).  A quantised plant without
position stiffness (the arm) has a multiplier 1: a shift of the position inside one encoder count
is not seen by the controller; Newton leaves that direction alone, and a residual along it that
will not go is reported as the drift per return (a near-cycle that creeps across counts, not a
fixed point of the map).  A cycle whose period is not a whole number of samples (the unquantised
loop's kind) is no fixed point of any P-sample map either; its shooting stalls the same way.  A
run that is still moving at the horizon (with or without a return) is run again up to
``HORIZON_CAP_FACTOR`` × the horizon and judged again on the last half of that run, so a start
that creeps in by stick-slip steps (and may pass near an earlier state on the way) is not
called a cycle; still moving without a return, it is ``undecided`` and fails.

:func:`rate_limit` (``workbench rate``) bisects on the sample period (and on the encoder step)
between a passing and a failing value and plots the final error / cycle amplitude in counts
against the rate.  The verdict need not be monotone in the rate (a loop can hunt at one rate and
rest at a slower one); the bisection reports the bracket it converged to and the grid it
started from, so such a case is visible.

Examples
--------
>>> from workbench.rate import verify_sampled
>>> rep = verify_sampled("thesis-6.5-rotating-arm", sampling={"rate": 5000.0,
...                      "encoder_step": 3.835e-5}, n_search=0, t_end=2.0)   # doctest: +SKIP
>>> rep.verdict                                                             # doctest: +SKIP
'pass'
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.errors import CompensatorError

__all__ = ["verify_sampled", "sampled_run_verdict", "sampled_recurrence", "shoot_map", "confirm_sampled_cycle",
           "rate_limit", "RateLimit",
           "plot_rate_limit", "rate_command", "report_lines", "COUNT_ALLOWANCE", "REC_TOL"]

COUNT_ALLOWANCE = 2.0
"""Counts added to the continuous bound for the sampled loop's rest (module docstring, item 3)."""
REC_TOL = 1e-3
"""Relative tolerance of the sampled-map recurrence (the continuous search's ``rec_tol``)."""
HORIZON_CAP_FACTOR = 3.0
"""A run still moving at the horizon is run again up to this × the horizon."""


# ============================================================================ one run
def _sample_states(tr: Any, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, states) of a sampled run at its sample instants, after each controller update
    (every sample instant is stored twice: the last stored point at t_k)."""
    n = int(tr.stats["samples"])
    ts = np.arange(n) * T
    idx = np.searchsorted(tr.t, ts + 1e-9 * T, side="right") - 1
    idx = np.clip(idx, 0, len(tr.t) - 1)
    return ts, np.asarray(tr.z)[idx]


def sampled_recurrence(states: np.ndarray, *, position_index: int = 0, min_motion: float = 0.0,
                       rec_tol: float = REC_TOL, candidates: int = 200) -> tuple[int, int] | None:
    """A return of the sampled state sequence near an earlier state while not at rest.

    For each of the last ``candidates`` samples k (latest first), the most recent earlier sample
    j whose state is within ``rec_tol`` × the range of each component over the sequence, such
    that the position moved by more than ``min_motion`` between j and k (peak to peak): the
    first ``(j, k)`` found, or None.  The return time (k − j)·T is the cycle's period when the
    sampled map is periodic, a recurrence time otherwise.

    Examples
    --------
    >>> import numpy as np
    >>> s = np.tile(np.array([[0.0], [1.0], [3.0]]), (20, 1))
    >>> sampled_recurrence(s, min_motion=0.5)
    (56, 59)
    """
    S = np.asarray(states, dtype=float)
    n = len(S)
    if n < 3:
        return None
    scale = np.ptp(S, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    pos = S[:, position_index]
    for k in range(n - 1, max(1, n - 1 - candidates), -1):
        close = np.all(np.abs(S[:k - 1] - S[k]) <= rec_tol * scale, axis=1)
        for j in np.flatnonzero(close)[::-1]:
            if np.ptp(pos[j:k + 1]) > min_motion:
                return int(j), int(k)
    return None


def sampled_run_verdict(comp: Any, tr: Any, *, bound: float | None, position_index: int = 0,
                        label: str = "run", count_allowance: float = COUNT_ALLOWANCE,
                        rec_tol: float = REC_TOL, shoot: bool = True,
                        controller: Any = None) -> tuple[list[str], dict[str, Any], dict[str, Any] | None]:
    """The verdict rule of one sampled run (module docstring, items 2–3).

    With ``shoot`` a cycle found by recurrence is handed to :func:`confirm_sampled_cycle`
    (shooting on its return map; ``controller`` as for :func:`simulate_sampled`) and the result
    joins the cycle (``shooting``, ``confirmed_by_shooting``) and its reason.

    Returns
    -------
    (reasons, entry, cycle)
        ``entry`` is the JSON row of the report (final error in units and counts, band over the
        last half, at rest to the encoder's resolution, status); ``cycle`` a JSON-ready cycle of
        the sampled map, or None.
    """
    q = float(next((s for s in comp.encoder_step if s > 0), 0.0))
    T = comp.T
    ts, S = _sample_states(tr, T)
    t_end = float(tr.t[-1])
    late = ts >= 0.5 * t_end
    Sl = S[late]
    pos = Sl[:, position_index] if len(Sl) else np.asarray(tr.z)[-1:, position_index]
    p2p = float(np.ptp(pos)) if len(pos) else 0.0
    err = float(tr.final_state[position_index])
    n_plant = comp.system.n
    if q > 0:
        readings = np.unique(np.floor(pos / q + 0.5))
        at_rest = p2p < q and len(readings) <= 2 and (len(readings) < 2 or np.ptp(readings) <= 1)
    else:
        vel = Sl[:, :n_plant] if len(Sl) else np.zeros((1, n_plant))
        at_rest = bool(np.ptp(vel, axis=0).max() <= 1e-9 * max(1.0, float(np.max(np.abs(vel)))))
        readings = np.array([])
    unit = q if q > 0 else None
    b_counts = None if (bound is None or unit is None) else math.floor(bound / q) + count_allowance
    reasons: list[str] = []
    cycle = None
    if not tr.completed:
        reasons.append(f"{label} stopped early: {tr.status}")
    elif at_rest:
        if bound is not None:
            limit = bound + count_allowance * q if q > 0 else bound + 1e-6
            if abs(err) > limit:
                what = (f"{abs(err) / q:.3g} counts, outside the bound {b_counts:g} counts"
                        if q > 0 else f"{abs(err):.4g}, outside the bound {bound:.4g}")
                reasons.append(f"{label} came to rest at {what}")
    else:
        rec = sampled_recurrence(Sl, position_index=position_index, rec_tol=rec_tol,
                                 min_motion=q if q > 0 else rec_tol * max(p2p, 1e-300))
        amp = p2p / q if q > 0 else p2p
        amp_txt = f"{amp:.3g} counts ({p2p:.3g} in position)" if q > 0 else f"{p2p:.3g} in position"
        if rec is not None:
            j, k = rec
            P = k - j
            a_cyc = float(np.ptp(Sl[j:k + 1, position_index]))
            amp = a_cyc / q if q > 0 else a_cyc
            amp_txt = f"{amp:.3g} counts ({a_cyc:.3g} in position)" if q > 0 else f"{a_cyc:.3g} in position"
            cycle = {"period": P * T, "period_samples": int(P), "amplitude": a_cyc,
                     "amplitude_counts": amp if q > 0 else None, "found_from": label,
                     "found_by": f"return of the sampled state within rel. tol {rec_tol:g} after moving "
                                 f"by more than {'one count' if q > 0 else 'the tolerance'}",
                     "t_return": float(ts[late][k]) if late.any() else None}
            if shoot:
                # start the return map where the plant slips fastest (a stuck state at a sample
                # lies on the stick/slip boundary, where the map is not smooth); another phase of
                # the same cycle has the same multipliers
                i0 = j + int(np.argmax(np.abs(np.diff(Sl[j:k + 1, position_index]))))
                sh = confirm_sampled_cycle(comp, Sl[i0], P, scale=np.ptp(Sl[j:k + 1], axis=0),
                                           position_index=position_index, controller=controller)
                sh["start_sample_phase"] = int(i0 - j)
            else:
                sh = {"done": False, "confirmed": False, "note": "not done (shoot=False)"}
            cycle |= {"confirmed_by_shooting": bool(sh["confirmed"]), "shooting_note": sh["note"],
                      "shooting": sh}
            reasons.append(f"limit cycle of the sampled map: return time {P * T:.4g} s ({P} samples), "
                           f"amplitude {amp_txt}, found by recurrence from {label}; shooting: {sh['note']}")
        else:
            reasons.append(f"{label} undecided: keeps moving by {amp_txt} over the last half of "
                           f"{t_end:g} s without returning to an earlier sampled state (rel. tol {rec_tol:g})")
    outcome = ("stopped" if not tr.completed else ("rest" if at_rest and not reasons else
               ("outside_bound" if at_rest else ("cycle" if cycle is not None else "undecided"))))
    entry = {"outcome": outcome, "t_end": t_end, "status": str(tr.status),
             "final_state": [float(x) for x in tr.final_state],
             "final_error": err, "final_error_counts": err / q if q > 0 else None,
             "late_band": [float(pos.min()), float(pos.max())] if len(pos) else None,
             "late_band_counts": [float(pos.min()) / q, float(pos.max()) / q] if (q > 0 and len(pos)) else None,
             "readings_late": [int(r) for r in readings[:8]] if q > 0 else None,
             "at_rest_to_encoder_resolution": bool(at_rest), "events": tr.event_counts(),
             "method": tr.method, "regularisation": tr.regularisation, "wall_time_s": tr.wall_time_s}
    return reasons, entry, cycle


# ============================================================================ shooting on the map
def shoot_map(step: Any, z0: Any, *, scale: Any, rel_step: float = 1e-6, tol: float = 1e-9,
              max_iter: int = 8, neutral_tol: float = 1e-3) -> dict[str, Any]:
    """Newton's method on the fixed-point equation G(z) = F(z) − z of a return map F, with the
    Jacobian (the multipliers) by central finite differences, checked for smoothness.

    ``step(z)`` returns ``(F(z), signature)``: the image and a hashable description of the
    discrete events on the way (for the sampled loop: the encoder reading and the plant's
    friction mode at every sample, the number of friction events).  The map counts as smooth at
    z when every perturbed image z ± hᵢeᵢ (hᵢ = ``rel_step``·scaleᵢ) has the signature of z: no
    reading, mode or event changes within the perturbation, so F is a composition of flows of
    fixed structure there and its Jacobian is the difference quotient.  Each Newton step solves
    (J − I) Δz = −G(z) in the least-squares sense with singular values below ``neutral_tol``
    (of the scaled J − I) dropped, so a neutral direction (a multiplier 1: e.g. the position inside one
    encoder count of a plant without stiffness, which the controller cannot see) is left alone
    instead of blowing the step up.

    Parameters
    ----------
    step
        The return map with its signature (above).
    z0
        Initial guess (the recurrence's state).
    scale
        Per-component scale (> 0) of the residual and of the difference steps (the orbit's range).
    rel_step
        Relative difference step.
    tol
        Convergence: max |G(z)ᵢ| / scaleᵢ ≤ ``tol``.
    max_iter
        Newton iterations at most; the iteration also stops when the residual no longer halves.
    neutral_tol
        Cut of the singular values of the scaled J − I, and |μ − 1| below which a multiplier is
        called neutral.

    Returns
    -------
    dict
        ``smooth`` (every Jacobian seen was a clean difference quotient), ``converged``,
        ``iterations``, ``residual_rel`` (max |G|/scale at the last point), ``residual`` (G
        there), ``z`` (the last point), ``multipliers`` (eigenvalues of J, [re, im] pairs, by
        decreasing modulus), ``n_neutral`` (multipliers within ``neutral_tol`` of 1),
        ``residual_off_neutral_rel`` (max scaled residual outside the neutral directions: what
        Newton can remove), ``residual_neutral`` (the residual along them: the shift per return
        no step removes) and ``nonsmooth_component`` (index whose perturbation changed the
        signature, or None).

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.5, 0.1], [0.0, -0.3]]); b = np.array([1.0, 2.0])
    >>> out = shoot_map(lambda z: (A @ z + b, ()), np.zeros(2), scale=np.ones(2))
    >>> out["converged"], np.allclose(out["z"], np.linalg.solve(np.eye(2) - A, b))
    (True, True)
    """
    z = np.array(z0, dtype=float).reshape(-1)
    sc = np.where(np.asarray(scale, dtype=float) > 0, np.asarray(scale, dtype=float), 1.0)
    nz = len(z)
    out: dict[str, Any] = {"smooth": True, "converged": False, "iterations": 0, "nonsmooth_component": None,
                           "multipliers": None, "n_neutral": None}
    prev_res = math.inf
    for it in range(max_iter + 1):
        Fz, sig = step(z)
        r = np.asarray(Fz, dtype=float) - z
        res = float(np.max(np.abs(r) / sc))
        out.update(iterations=it, residual_rel=res, residual=[float(v) for v in r], z=[float(v) for v in z])
        J = np.empty((nz, nz))
        for i in range(nz):
            h = rel_step * sc[i]
            e = np.zeros(nz)
            e[i] = h
            Fp, sp = step(z + e)
            Fm, sm = step(z - e)
            if sp != sig or sm != sig:
                out.update(smooth=False, nonsmooth_component=i)
                return out
            J[:, i] = (np.asarray(Fp, dtype=float) - np.asarray(Fm, dtype=float)) / (2 * h)
        mu = np.linalg.eigvals(J)
        mu = mu[np.argsort(-np.abs(mu))]
        out["multipliers"] = [[float(m.real), float(m.imag)] for m in mu]
        out["n_neutral"] = int(np.sum(np.abs(mu - 1.0) <= neutral_tol))
        # Newton in scaled coordinates, neutral directions dropped: the part of the residual
        # outside the range of J − I (along a neutral direction) is what no step can remove
        Js = (J - np.eye(nz)) * sc[None, :] / sc[:, None]
        U, sv, _ = np.linalg.svd(Js)
        Un = U[:, sv <= neutral_tol]
        rs = r / sc
        r_null = Un @ (Un.T @ rs)
        res_off = float(np.max(np.abs(rs - r_null)))
        out.update(residual_off_neutral_rel=res_off, residual_neutral=[float(v) for v in r_null * sc])
        if res <= tol:
            out["converged"] = True
            return out
        if res_off <= tol or it == max_iter or res_off > 0.5 * prev_res:
            return out   # converged up to the neutral directions, out of iterations, or stalled
        prev_res = res_off
        keep = sv > neutral_tol
        _, _, Vt = np.linalg.svd(Js)
        dzs = Vt[keep].T @ ((U[:, keep].T @ -rs) / sv[keep])
        z = z + dzs * sc
    return out


def _return_map(comp: Any, n_samples: int, controller: Any, position_index: int) -> Any:
    """The n-sample return map of the sampled loop on the closed-loop state at a sample instant
    (after the update), with its signature (encoder reading and mode at every sample, number of
    friction events), run at tight tolerances (rtol 1e-12, atol 1e-14) for the difference
    quotients of :func:`shoot_map`."""
    from workbench.verify.simulation.sampled import simulate_sampled

    q = float(next((s for s in comp.encoder_step if s > 0), 0.0))
    T = comp.T
    engine = "compiled" if controller is None else "auto"

    def step(z: np.ndarray) -> tuple[np.ndarray, tuple]:
        tr = simulate_sampled(comp, z, n_samples * T, controller=controller, engine=engine,
                              rtol=1e-12, atol=1e-14)
        if not tr.completed:
            return np.full(len(z), np.nan), ("stopped", str(tr.status))
        ts, S = _sample_states(tr, T)
        idx = np.clip(np.searchsorted(tr.t, ts + 1e-9 * T, side="right") - 1, 0, len(tr.t) - 1)
        reads = tuple(np.floor(S[:, position_index] / q + 0.5).astype(np.int64)) if q > 0 else ()
        return np.asarray(tr.final_state, dtype=float), (reads, tuple(np.asarray(tr.modes)[idx]),
                                                          len(tr.events))
    return step


def confirm_sampled_cycle(comp: Any, z: Any, n_samples: int, *, scale: Any, position_index: int = 0,
                          controller: Any = None) -> dict[str, Any]:
    """Shooting on the ``n_samples``-sample return map of the sampled loop from a recurrence's
    state (:func:`shoot_map`), JSON-ready, with a one-line ``note``.

    The map's state is the closed-loop state at a sample instant (plant state and observer
    estimate): a run restarted from it repeats the loop exactly when the command is applied at
    once (no delay line) and no velocity is differenced (no previous reading); otherwise the
    shooting is not done and the note says why.  ``confirmed`` is True when Newton converges to
    a fixed point on a smooth piece of the map.  A neutral multiplier with a residual that will
    not go (the orbit returns shifted along the neutral direction) is reported as the drift per
    return, in counts for the position.
    """
    q = float(next((s for s in comp.encoder_step if s > 0), 0.0))
    base = {"confirmed": False, "period_samples": int(n_samples)}
    if comp.delay_samples or (comp.velocity_outputs == "difference" and np.any(comp.form.deriv_of >= 0)):
        why = "a delay line" if comp.delay_samples else "the previous reading (differenced velocity)"
        return base | {"done": False, "note": f"not done: the sampled map's state includes {why}, which a "
                                              "restart from the closed-loop state does not carry"}
    out = shoot_map(_return_map(comp, n_samples, controller, position_index), z, scale=scale)
    mu = out["multipliers"]
    mods = ", ".join(f"{math.hypot(*m):.3g}" for m in mu) if mu else None
    res = base | {"done": True, "smooth": out["smooth"], "converged": out["converged"],
                  "confirmed": bool(out["smooth"] and out["converged"]), "newton_iterations": out["iterations"],
                  "residual_rel": out.get("residual_rel"), "state": out.get("z"),
                  "residual_off_neutral_rel": out.get("residual_off_neutral_rel"), "multipliers": mu, "n_neutral": out["n_neutral"],
                  "method": "Newton on the return map, Jacobian by central differences (rel. step 1e-6, "
                            "rtol 1e-12), singular values of the scaled J - I below 1e-3 dropped"}
    if not out["smooth"]:
        res["note"] = (f"not confirmed: the map is not smooth on this orbit (a perturbation of component "
                       f"{out['nonsmooth_component']} by 1e-6 of its range changes an encoder reading, a "
                       "friction mode or an event count)")
    elif out["converged"]:
        res["note"] = (f"confirmed by shooting: fixed point of the {n_samples}-sample map, residual "
                       f"{out['residual_rel']:.2g} (rel.), multipliers |mu| {mods}")
    else:
        drift = float(out["residual_neutral"][position_index]) if out.get("residual_neutral") \
            else float(out["residual"][position_index])
        res["drift_per_return"] = drift
        res["drift_counts_per_return"] = drift / q if q > 0 else None
        dtxt = f"{drift / q:.2g} counts" if q > 0 else f"{drift:.2g}"
        res["note"] = (f"not confirmed: the map is smooth there (multipliers |mu| {mods}; "
                       f"{out['n_neutral']} neutral) but Newton stalls at residual {out['residual_rel']:.2g} "
                       f"(rel.; {out.get('residual_off_neutral_rel', math.nan):.2g} off the neutral "
                       f"directions): no fixed point of the {n_samples}-sample map near this return, the orbit "
                       f"comes back shifted by {dtxt} in position (a near-cycle that creeps along a neutral "
                       "direction, or a cycle whose period is not a whole number of samples)")
    return res


# ============================================================================ the verdict
def verify_sampled(scenario: Any, overrides: Mapping[str, float] | None = None, *,
                   sampling: Mapping[str, Any], gains: Mapping[str, Any] | None = None,
                   quick: bool | None = None, seed: int = 0, progress: bool = False,
                   t_end: float | None = None, n_search: int | None = None,
                   synthesis: Mapping[str, Any] | None = None,
                   count_allowance: float = COUNT_ALLOWANCE, rec_tol: float = REC_TOL,
                   controller: Any = None, max_error: float | None = None, shoot: bool = True) -> Any:
    """The verdict of the sampled-data loop (module docstring).

    Parameters
    ----------
    scenario, overrides, gains
        As :func:`workbench.pipeline.run_verification`.
    max_error
        As :func:`workbench.pipeline.run_verification` (the requirement joins the verdict through
        :func:`workbench.pipeline.error_requirement`).
    sampling
        ``rate`` [Hz] and the other
        :meth:`~workbench.verify.simulation.sampled.DiscreteCompensator.from_system` options
        (``encoder_step``, ``dac_step``, ``saturation``, ``delay_samples``, ``discretization``).
    quick
        2 search starts instead of 8 (default from ``WORKBENCH_QUICK``).
    n_search
        Number of space-filling search starts (overrides ``quick``).
    t_end
        Horizon of every run [s] (default: the scenario's).
    controller
        Passed to :func:`simulate_sampled` (e.g. the compiled C step).
    shoot
        Confirm every cycle found by shooting on its return map (:func:`confirm_sampled_cycle`).

    Returns
    -------
    workbench.report.VerificationReport
        ``search`` says what was searched (starts, horizon, sampling set-up, tolerances, the
        bound in counts); ``cycles`` the cycles of the sampled map.
    """
    from workbench.pipeline import _as_scenario, equilibria_of, quick_mode, structure_checks
    from workbench.report import VerificationReport, search_box
    from workbench.verify.orbits.search import initial_states
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.sampled import DiscreteCompensator, sampled_system, simulate_sampled

    t_start = time.perf_counter()
    sampling = dict(sampling)
    if "rate" not in sampling:
        raise CompensatorError("rate: the sampled-data verdict needs a sample rate [Hz]")
    rate = sampling.pop("rate")
    sc = _as_scenario(scenario)
    quick = quick_mode() if quick is None else quick
    overrides = dict(overrides or {})
    res = sc.resolve(overrides, gains=gains)
    comp = DiscreteCompensator.from_system(sampled_system(res), rate, **sampling)
    horizon = float(t_end or sc.t_end)
    timings: dict[str, float] = {}
    reasons: list[str] = []
    checks, certificate, why = structure_checks(res)
    reasons += why
    loop = closed_loop(res)
    t0 = time.perf_counter()
    eq, bound, eq_report, why = equilibria_of(loop)
    reasons += why
    timings["equilibria_s"] = time.perf_counter() - t0
    pi = loop.position_index
    q = float(next((s for s in comp.encoder_step if s > 0), 0.0))

    t0 = time.perf_counter()
    starts = [(f"trajectory {i} from x0={list(ic.x0)}", initial_state(res, i)) for i, ic in enumerate(sc.initial)]
    engine = "compiled" if controller is None else "auto"   # the numba driver for the Python step
    runs = [simulate_sampled(comp, z0, horizon, controller=controller, engine=engine) for _, z0 in starts]
    n_s = n_search if n_search is not None else (2 if quick else 8)
    box = search_box(runs, bound, pi)
    if n_s > 0:
        for j, z0 in enumerate(initial_states(box, n_s, seed=seed)):
            starts.append((f"search start {j}", np.asarray(z0, dtype=float)))
            runs.append(simulate_sampled(comp, z0, horizon, controller=controller, engine=engine))
    timings["simulation_s"] = time.perf_counter() - t0
    entries, cycles = [], []
    cap = HORIZON_CAP_FACTOR * horizon
    n_followed = 0
    for i, ((label, z0), tr) in enumerate(zip(starts, runs)):
        why, entry, cyc = sampled_run_verdict(comp, tr, bound=bound, position_index=pi, label=label,
                                              count_allowance=count_allowance, rec_tol=rec_tol, shoot=False)
        if entry["outcome"] in ("undecided", "cycle"):   # still moving: follow it longer (a return
            # seen once during a slow transient is not a cycle; a cycle persists over the cap)
            t0 = time.perf_counter()
            tr = runs[i] = simulate_sampled(comp, z0, cap, controller=controller, engine=engine)
            n_followed += 1
            why, entry, cyc = sampled_run_verdict(comp, tr, bound=bound, position_index=pi, label=label,
                                                  count_allowance=count_allowance, rec_tol=rec_tol,
                                                  shoot=shoot, controller=controller)
            entry["followed_up_to"] = cap
            timings["simulation_s"] += time.perf_counter() - t0
        reasons += why
        entries.append(entry)
        if cyc is not None:
            same = [c for c in cycles if c["period_samples"] == cyc["period_samples"]
                    and abs(c["amplitude"] - cyc["amplitude"]) <= 0.01 * max(c["amplitude"], 1e-300)]
            if same:   # the same cycle from another start: one entry, every start named
                same[0]["also_from"] = same[0].get("also_from", []) + [label]
            else:
                cycles.append(cyc)
    b_counts = None if (bound is None or q <= 0) else math.floor(bound / q) + count_allowance
    search = {"kind": "sampled-data loop: runs from the scenario's starts and space-filling search starts, "
                      "recurrence of the sampled map",
              "starts": [lbl for lbl, _ in starts], "n_search_starts": int(n_s), "seed": int(seed),
              "box": {"lo": box[0], "hi": box[1]}, "horizon": horizon, "horizon_cap": cap,
              "n_followed_up": n_followed,
              "window": "last half of the run (runs still moving at the horizon are run again up to "
                        "horizon_cap)",
              "sampling": comp.describe(), "recurrence_tol": rec_tol,
              "rest_rule": "at rest to the encoder's resolution: position moves < 1 count peak to peak "
                           "(at most two adjacent readings) over the last half",
              "bound_counts": b_counts, "count_allowance": count_allowance,
              "continuous_bound": bound,
              "shooting": ("every cycle found: Newton on its return map (P samples) from the recurrence's "
                           "state, Jacobian and multipliers by central differences (rel. step 1e-6, rtol 1e-12), "
                           "done where the map is smooth (no encoder reading, friction mode or event count "
                           "changes under the perturbations); the cycle's 'shooting' entry has the result"
                           if shoot else "not done (shoot=False)"),
              "integration": {"method": "exact Filippov events between samples (no regularisation)",
                              "rtol": 1e-10, "atol": 1e-12}}
    timings["total_s"] = time.perf_counter() - t_start
    eq_report = dict(eq_report) | {"bound_counts": b_counts, "encoder_step": q or None}
    report = VerificationReport(
        scenario=sc.name, structure=sc.structure, params=dict(res.design),
        verdict="pass" if not reasons else "fail", reasons=tuple(reasons), gains=res.gains_dict(),
        certificate=certificate, checks=checks, cycles=tuple(cycles), steady_state_error_bound=bound,
        equilibrium_set=eq_report, trajectories=tuple(entries), search=search, timings=timings,
        synthesis=synthesis, comparison=None,
        loop=loop, resolved=res, equilibria=eq, runs=tuple(runs), compensator=comp)
    limit = sc.max_error if max_error is None else max_error
    if limit is None:
        return report
    from workbench.pipeline import error_requirement

    return error_requirement(report, limit)


def report_lines(data: Mapping[str, Any]) -> list[str]:
    """The text summary of a sampled-data report (``report.to_dict()``) that the CLI prints."""
    s = data["search"]
    sp = s["sampling"]
    enc = sp.get("encoder_step") or []
    out = [f"sampled-data loop at {sp['sample_rate_hz']:g} Hz ({sp['discretization']}, delay "
           f"{sp['delay_samples']} sample(s), encoder {enc or 'none'}, DAC step {sp['dac_step']:g}, "
           f"saturation {sp['saturation'] if sp['saturation'] is not None else 'none'}); plant exact "
           "(Filippov events between samples)",
           f"continuous equilibrium-set bound {s['continuous_bound']}; bound in counts "
           f"{s['bound_counts']} (floor(b/q) + {s['count_allowance']:g} counts allowance)"]
    for lbl, t in zip(s["starts"], data["trajectories"]):
        fe = t["final_error_counts"]
        band = t["late_band_counts"]
        out.append(f"  {lbl}: {t['outcome']}, final error "
                   + (f"{fe:.3g} counts" if fe is not None else f"{t['final_error']:.4g}")
                   + (f", last-half band [{band[0]:.3g}, {band[1]:.3g}] counts" if band else "")
                   + (f" (followed up to {t['followed_up_to']:g} s)" if "followed_up_to" in t else ""))
    out.append(f"searched: {len(s['starts'])} run(s) ({s['n_search_starts']} space-filling starts, seed "
               f"{s['seed']}), horizon {s['horizon']:g} s (cap {s['horizon_cap']:g} s), window {s['window']}; "
               f"recurrence tol {s['recurrence_tol']:g}; shooting {s['shooting']}")
    out.append(f"{len(data['cycles'])} cycle(s) of the sampled map found"
               + ("" if data["cycles"] else " — 'none found' means none in these runs, not a proof"))
    out.append("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in data["timings"].items()))
    if "files" in data:
        out.append(f"wrote {data['files']['report']}, {data['files']['gains']}, "
                   f"{', '.join(data['files']['plots'].values())}")
    return out


# ============================================================================ the slowest rate
@dataclass(frozen=True)
class RateLimit:
    """Result of :func:`rate_limit`.

    Attributes
    ----------
    rate_hz
        Slowest passing rate found (the passing end of the final bracket) [Hz].
    bracket_hz
        (failing, passing) rates of the final bracket [Hz].
    encoder_step
        Coarsest passing encoder step at the scenario's reference rate (None if not searched).
    encoder_bracket
        (passing, failing) encoder steps of the final bracket.
    grid
        Rows ``{"rate_hz", "passed", "final_error_counts", "cycle_amplitude_counts", "reasons"}`` of
        every rate evaluated (grid and bisection).
    """

    rate_hz: float | None
    bracket_hz: tuple[float, float] | None
    encoder_step: float | None
    encoder_bracket: tuple[float, float] | None
    grid: tuple[Mapping[str, Any], ...]
    settings: Mapping[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"rate_hz": self.rate_hz, "bracket_hz": None if self.bracket_hz is None else list(self.bracket_hz),
                "encoder_step": self.encoder_step,
                "encoder_bracket": None if self.encoder_bracket is None else list(self.encoder_bracket), "evaluated": [dict(g) for g in self.grid],
                "settings": dict(self.settings)}


def _row(rate: float, rep: Any, q: float) -> dict[str, Any]:
    errs = [abs(t["final_error"]) for t in rep.trajectories]
    amps = [c["amplitude"] for c in rep.cycles]
    return {"rate_hz": rate, "encoder_step": q, "passed": rep.passed,
            "final_error_counts": (max(errs) / q) if (errs and q > 0) else (max(errs) if errs else None),
            "cycle_amplitude_counts": (max(amps) / q if q > 0 else max(amps)) if amps else 0.0,
            "reasons": list(rep.reasons)}


def rate_limit(scenario: Any, overrides: Mapping[str, float] | None = None, *,
               gains: Mapping[str, Any] | None = None, rate_hi: float = 5000.0, rate_lo: float = 20.0,
               n_grid: int = 8, bisections: int = 6, encoder_step: float = 0.0,
               encoder_search: bool = True, t_end: float | None = None, n_search: int = 0,
               **sampling: Any) -> RateLimit:
    """The slowest sample rate (and coarsest encoder step) at which :func:`verify_sampled` passes.

    A geometric grid of ``n_grid`` rates from ``rate_hi`` down to ``rate_lo``; from the fastest
    passing rate down to the first failing one, ``bisections`` geometric bisections of the
    bracket.  Then, at ``rate_hi``, the encoder step is bisected between ``encoder_step`` (or
    the smallest positive step tried) and the first failing step of ×4 increments.  Each
    evaluation is the full sampled verdict with ``n_search`` search starts (default 0: the
    scenario's starts; the search starts are the same points at every rate, one box).
    The cycles found are not shot (``shoot=False``): only the pass/fail and the amplitude in
    counts are used here; ``workbench verify --rate`` at a rate of interest confirms them.

    Returns
    -------
    RateLimit
    """
    from workbench.errors import InputError

    for name, v in (("rate_hi", rate_hi), ("rate_lo", rate_lo)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name}: must be a finite number > 0 [Hz], got {v!r}")
    if rate_lo >= rate_hi:
        raise InputError(f"rate_lo: must be below rate_hi={rate_hi:g}, got {rate_lo!r}")
    rows: list[dict[str, Any]] = []
    seen: dict[tuple[float, float], bool] = {}

    def run(rate: float, q: float) -> bool:
        if (rate, q) not in seen:
            rep = verify_sampled(scenario, overrides, gains=gains, t_end=t_end, n_search=n_search,
                                 sampling={"rate": rate, "encoder_step": q, **sampling}, shoot=False)
            rows.append(_row(rate, rep, q))
            seen[(rate, q)] = rep.passed
        return seen[(rate, q)]

    def bisect(good: float, bad: float, passes: Any) -> tuple[float, float]:
        """Geometric bisection of (passing, failing) values."""
        for _ in range(bisections):
            mid = math.sqrt(good * bad)
            good, bad = (mid, bad) if passes(mid) else (good, mid)
        return good, bad

    passing, failing = None, None
    for r in np.geomspace(rate_hi, rate_lo, n_grid):
        if run(float(r), encoder_step):
            passing = float(r)
        else:
            failing = float(r)
            break
    bracket = None
    if passing is not None and failing is not None:
        passing, failing = bisect(passing, failing, lambda f: run(f, encoder_step))
        bracket = (failing, passing)
    enc, enc_bracket = None, None
    if encoder_search and run(rate_hi, encoder_step):
        good = encoder_step if encoder_step > 0 else 1e-6
        bad = None
        for _ in range(8):
            if not run(rate_hi, good * 4.0):
                bad = good * 4.0
                break
            good *= 4.0
        if bad is not None:
            enc_bracket = bisect(good, bad, lambda q: run(rate_hi, q))
            good = enc_bracket[0]
        enc = good
    settings = {"rate_hi": rate_hi, "rate_lo": rate_lo, "n_grid": n_grid, "bisections": bisections,
                "encoder_step": encoder_step, "n_search": n_search, "t_end": t_end, **sampling,
                "note": "bisection assumes the verdict changes once in the bracket; 'evaluated' lists "
                        "every rate tried (a non-monotone verdict shows there)"}
    return RateLimit(passing, bracket, enc, enc_bracket, tuple(rows), settings)


def plot_rate_limit(result: RateLimit, path: Any) -> Any:
    """Final error and cycle amplitude [counts] against the sample rate (log axis); filled
    markers pass, open ones fail; the slowest passing rate is marked.

    Returns the written path.
    """
    from workbench import style

    rows = [r for r in result.grid if r["encoder_step"] == result.settings.get("encoder_step", 0.0)]
    fig, ax = style.new_figure(1, 1, height=3.6)
    ax = ax[0, 0]
    rates = np.array([r["rate_hz"] for r in rows])
    order = np.argsort(rates)
    for key, lab, col in (("final_error_counts", "largest final error", style.COLORS[0]),
                          ("cycle_amplitude_counts", "cycle amplitude (peak to peak)", style.COLORS[1])):
        vals = np.array([np.nan if r[key] is None else r[key] for r in rows], dtype=float)
        ok = np.array([r["passed"] for r in rows])
        ax.plot(rates[order], vals[order], color=col, lw=1.0, label=lab)
        ax.scatter(rates[ok], vals[ok], color=col, s=18, zorder=3)
        ax.scatter(rates[~ok], vals[~ok], facecolors="none", edgecolors=col, s=24, zorder=3)
    if result.rate_hz is not None:
        ax.axvline(result.rate_hz, color="0.4", ls="--", lw=0.8,
                   label=f"slowest passing rate {result.rate_hz:.4g} Hz")
    ax.set_xscale("log")
    q = result.settings.get("encoder_step", 0.0)
    ax.set_xlabel("sample rate [Hz]")
    ax.set_ylabel("encoder counts" if q else "position")
    ax.set_title("sampled-data verdict against the rate (filled: pass, open: fail)")
    ax.legend(loc="best", fontsize=8)
    return style.save(fig, path)


def rate_command(scenario: Any, *, gains_path: Any = None, overrides: Mapping[str, float] | None = None,
                 out_dir: Any = None, **kwargs: Any) -> dict[str, Any]:
    """``workbench rate``: :func:`rate_limit` of the scenario with a gain-set file's gains; with
    ``out_dir`` writes ``rate.json`` and ``rate.png`` (all or nothing).  Returns the JSON data."""
    import pathlib

    from workbench.io import OutputSet, write_json
    from workbench.pipeline import _as_scenario, design_from_gainset, gains_from_gainset

    sc = _as_scenario(scenario)
    over = dict(overrides or {})
    gains = None
    if gains_path is not None:
        over = design_from_gainset(gains_path, sc) | over
        gains = gains_from_gainset(gains_path, sc)
    result = rate_limit(sc, over, gains=gains, **kwargs)
    data = {"scenario": sc.name, "gains": f"gain set {gains_path}" if gains_path else "scenario's gains",
            **result.to_dict()}
    if out_dir is not None:
        d = pathlib.Path(out_dir)
        data["files"] = {"json": str(d / "rate.json"), "figure": str(d / "rate.png")}
        out = OutputSet()
        out.add(d / "rate.png", lambda tmp: plot_rate_limit(result, tmp))
        out.add(d / "rate.json", lambda tmp: write_json(tmp, data))
        out.commit()
    return data
