"""The verification half of the main job for plants with p > 1 friction contacts (issue 15).

Same report and verdict rule as :func:`workbench.pipeline.run_verification` (SPEC §7, GUIDE
"every verdict says what it searched"), on the p-contact loop of
:func:`workbench.verify.simulation.assemble_multi.scenario_loop`:

1. checks: the linear part of the closed loop Hurwitz; A + BN Hurwitz (S2, S3, S5); for S5 the
   independent SPR/KYP certificate with the diagonal multiplier (SPEC §4, p contacts);
2. the equilibrium box of the measured outputs (:mod:`workbench.verify.equilibria.multi`:
   exact polytope without compensation, outer bound with it) — the steady-state error bound;
3. the scenario's initial conditions simulated exactly
   (:func:`~workbench.verify.simulation.multi.simulate_multi`): each must end at rest inside the bound and must not keep oscillating
   (Poincaré sections at every contact's velocity);
4. the limit-cycle search (:func:`workbench.verify.orbits.search.search_cycles` through
   :class:`~workbench.verify.simulation.multi.MultiLoopFlow`: shooting with the saltation monodromy).

With an unactuated contact (B_f,ⱼ not in the range of B) the compensation of that contact acts in
the observer only: the observer error is still GES under the certificate, but the plant can rest
anywhere the contact's friction holds it — which is what the equilibrium box measures.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.models.structures import get_structure

__all__ = ["run_verification_multi", "equilibria_multi", "simulate_scenario_multi",
           "multi_trajectory_verdict", "MultiTrajectoryVerdict", "MULTI_METHODS", "search_multi",
           "find_cycles_multi"]


def _checks(res: Any, loop: Any) -> tuple[dict[str, Any], dict[str, Any] | None, list[str]]:
    from workbench.report import certificate_check, linear_checks

    checks, reasons = linear_checks(loop.A, res)
    checks["contacts"] = int(loop.p)
    plant, g = res.plant, res.gains
    st = get_structure(res.structure)
    if st.full_observer and st.compensated:
        from workbench.verify.simulation.assemble_multi import allocation

        gam = allocation(plant.B, plant.Bf)
        matched = [bool(np.allclose(plant.B @ gam[:, [j]], plant.Bf[:, [j]])) for j in range(loop.p)]
        checks["actuated_contacts"] = matched
    certificate = None
    if st.designable:   # the diagonal multiplier over the p sector bounds (SPEC §4)
        from workbench.synthesis.design import certify_plant_gains

        certificate, why = certificate_check(lambda: certify_plant_gains(plant, g["L"], g["k"]))
        reasons += why
    return checks, certificate, reasons


def _at_rest(loop: Any, tr: Any, rows: np.ndarray, bound: float, tol: float) -> tuple[bool, bool]:
    from workbench.verify.simulation.multi import unit_modes

    z = tr.final_state
    v = loop.C @ z
    f = loop.vector_field(z, unit_modes(tr.final_mode, loop))
    rest = bool(np.all(np.abs(v) <= tol) and np.max(np.abs(f)) <= 1e3 * tol)
    err = float(np.max(np.abs(rows @ z)))
    within = bool(math.isfinite(bound) and err <= bound * (1 + 1e-6) + 1e-9)
    return rest, within


def equilibria_multi(res: Any, loop: Any) -> tuple[Any, float, dict[str, Any], list[str]]:
    """The equilibrium box of the measured outputs y = C x (:mod:`workbench.verify.equilibria.multi`)
    with its bound, JSON report and failure reasons: ``(box, bound, report, reasons)``."""
    from workbench.verify.equilibria.multi import multi_equilibria

    box = multi_equilibria(loop, loop.output_rows)
    bound = float(box.bound)
    report = box.to_dict() | {"outputs": list(res.plant.output_names)}
    why = [] if math.isfinite(bound) else [f"equilibrium set unbounded or empty in the outputs (bound {bound})"]
    return box, bound, report, why


#: methods of the p-contact simulations (``exact``/``switch``: simulate_multi; ``sampled``:
#: the sampled-data simulation at the laboratory rate with ZOH and encoder)
MULTI_METHODS = ("exact", "switch", "sampled")


def simulate_scenario_multi(res: Any, loop: Any, z0: Any, horizon: float, *, method: str = "exact",
                            eta: float = 1e-5) -> Any:
    """One p-contact simulation of a resolved scenario: exact Filippov events or the switch model
    (:func:`~workbench.verify.simulation.multi.simulate_multi`), or the sampled-data loop
    (:func:`~workbench.verify.simulation.sampled.simulate_sampled`, 5 kHz ZOH, encoder)."""
    from workbench.report import SIM_ATOL, SIM_RTOL

    if method == "sampled":
        from workbench.verify.simulation.sampled import simulate_sampled

        return simulate_sampled(res, z0, horizon)
    if method not in MULTI_METHODS:
        raise ValueError(f"method: {method!r} handles one contact; for {loop.p} contacts use "
                         f"{', '.join(MULTI_METHODS)}")
    from workbench.verify.simulation.multi import simulate_multi

    return simulate_multi(loop, z0, horizon, method=method, eta=eta, rtol=SIM_RTOL, atol=SIM_ATOL)


@dataclass(frozen=True, eq=False)
class MultiTrajectoryVerdict:
    """One p-contact trajectory judged by the rest/bound rule (:func:`multi_trajectory_verdict`).

    Attributes
    ----------
    trajectory
        The :class:`~workbench.verify.simulation.trajectory.Trajectory`.
    oscillation
        The first oscillating contact's :class:`~workbench.verify.simulation.checks.OscillationResult`
        (contact 1's when none oscillates); ``oscillations`` has one per contact.
    final_outputs
        The measured outputs y = C x at the end [position units], one per output.
    reasons, entry
        Why it fails (empty: passed); its JSON row of report.json ``trajectories``.
    """

    index: int
    trajectory: Any
    oscillation: Any
    oscillations: tuple[Any, ...]
    final_outputs: tuple[float, ...]
    reasons: tuple[str, ...]
    entry: Mapping[str, Any]

    @property
    def passed(self) -> bool:
        return not self.reasons


def multi_trajectory_verdict(loop: Any, tr: Any, bound: float, *, index: int = 0, x0: Any = None,
                             xhat0: Any = None, horizon: float | None = None,
                             tol: float = 1e-8) -> MultiTrajectoryVerdict:
    """The rest/bound rule of a p-contact trajectory: fails when the run stopped early, when it
    keeps oscillating (a Poincaré section at every contact's velocity, ``detect_oscillation``)
    or when it does not end at rest (every contact velocity within ``tol`` and a vanishing
    field) with the outputs inside the equilibrium bound."""
    from workbench.report import finite_or_none
    from workbench.verify.simulation.checks import detect_oscillation

    label = f"trajectory {index}" + (f" from x0={list(x0)}" if x0 is not None else "")
    rows = loop.output_rows
    rest, within = _at_rest(loop, tr, rows, bound, tol)
    osc = tuple(detect_oscillation(tr, section=loop.C[j]) for j in range(loop.p))
    first = next((o for o in osc if o.oscillating), osc[0])
    oscillating = bool(first.oscillating)
    period = float(first.period) if oscillating else math.nan
    err = [float(x) for x in rows @ tr.final_state]
    horizon = float(horizon if horizon is not None else tr.t[-1] - tr.t[0])
    reasons: list[str] = []
    if not tr.completed:
        reasons.append(f"{label} stopped early: {tr.status}")
    if oscillating:
        reasons.append(f"{label} keeps oscillating (period ≈ {period:.4g} s)")
    elif not (rest and within):
        reasons.append(f"{label} did not end at rest inside the steady-state bound {bound:.4g} "
                       f"(final outputs {err}, at rest: {rest})")
    contact_of = [getattr(e, "contact", 0) for e in tr.events]
    entry = {
        "x0": None if x0 is None else list(x0), "xhat0": None if xhat0 is None else list(xhat0),
        "t_end": horizon, "status": str(tr.status),
        "final_state": [float(x) for x in tr.final_state],
        "final_error": float(max(err, key=abs)), "final_outputs": err,
        "at_rest": rest, "within_bound": within, "converged": rest and within,
        "oscillating": oscillating, "oscillation_period": finite_or_none(period),
        "oscillating_per_contact": [bool(o.oscillating) for o in osc],
        "events": tr.event_counts(),
        "events_per_contact": [sum(1 for c in contact_of if c == j) for j in range(loop.p)],
        "method": tr.method, "regularisation": tr.regularisation, "wall_time_s": tr.wall_time_s}
    return MultiTrajectoryVerdict(index, tr, first, osc, tuple(err), tuple(reasons), entry)


def search_multi(loop: Any, trajs: Any, bound: float, starts: Any, *, horizon: float, n_initial: int,
                 seed: int = 0, progress: bool = False, max_wall_s: float = 600.0) -> Any:
    """The limit-cycle search of a p-contact loop (:func:`workbench.verify.orbits.search.search_cycles`
    through :class:`~workbench.verify.simulation.multi.MultiLoopFlow`: shooting with the saltation
    monodromy of every contact's surfaces, Floquet multipliers); the box from the trajectories and
    the bound, ``starts`` as given initial states.  The 1-contact equilibrium-set tools
    (perturbation test) do not apply."""
    from workbench.report import SIM_ATOL, SIM_RTOL, search_box
    from workbench.verify.orbits.search import search_cycles
    from workbench.verify.simulation.multi import MultiLoopFlow

    sbox = search_box(trajs, bound, loop.position_index)
    flow = MultiLoopFlow(loop, rtol=SIM_RTOL, atol=SIM_ATOL)
    return search_cycles(flow, sbox, n_initial=n_initial, horizon=horizon, seed=seed,
                         extra_initial=list(starts), quiet=not progress, max_wall_s=max_wall_s,
                         equilibria=None, perturbation=None)


def find_cycles_multi(sc: Any, res: Any, *, n_initial: int, seed: int = 0, progress: bool = False,
                      max_wall_s: float = 300.0) -> dict[str, Any]:
    """``workbench orbits`` for p contacts: the scenario's initial conditions simulated exactly,
    then :func:`search_multi`; the JSON of :func:`workbench.pipeline.find_cycles`."""
    from workbench.report import finite_or_none
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.assemble_multi import scenario_loop

    loop = scenario_loop(res)
    bound = equilibria_multi(res, loop)[1]
    horizon = float(sc.t_end)
    starts = [initial_state(res, i) for i in range(len(sc.initial))]
    trajs = [simulate_scenario_multi(res, loop, z0, horizon) for z0 in starts]
    out = search_multi(loop, trajs, bound, starts, horizon=horizon, n_initial=n_initial, seed=seed,
                       progress=progress, max_wall_s=max_wall_s).to_dict()
    out |= {"scenario": sc.name, "params": dict(res.design), "contacts": int(loop.p),
            "steady_state_error_bound": finite_or_none(bound)}
    return out


def run_verification_multi(sc: Any, res: Any, *, quick: bool, seed: int, progress: bool,
                           horizon: float, n_search: int | None,
                           synthesis: Mapping[str, Any] | None) -> Any:
    """Verify the p-contact loop of a resolved scenario (module docstring); returns a
    :class:`workbench.report.VerificationReport`."""
    from workbench.report import SIM_ATOL, SIM_RTOL, VerificationReport
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.assemble_multi import scenario_loop

    timings: dict[str, float] = {}
    t_start = time.perf_counter()
    loop = scenario_loop(res)
    t0 = time.perf_counter()
    checks, certificate, reasons = _checks(res, loop)
    timings["checks_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    box, bound, eq_report, why = equilibria_multi(res, loop)
    reasons += why
    timings["equilibria_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    starts = [initial_state(res, i) for i in range(len(sc.initial))]
    verdicts = [multi_trajectory_verdict(loop, simulate_scenario_multi(res, loop, z0, horizon), bound,
                                         index=i, x0=ic.x0, xhat0=ic.xhat0, horizon=horizon)
                for i, (ic, z0) in enumerate(zip(sc.initial, starts))]
    trajs = [v.trajectory for v in verdicts]
    traj_reports = [dict(v.entry) for v in verdicts]
    for v in verdicts:
        reasons += list(v.reasons)
    timings["simulation_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    n_init = n_search if n_search is not None else (8 if quick else 32)
    search = search_multi(loop, trajs, bound, starts, horizon=horizon, n_initial=n_init, seed=seed,
                          progress=progress, max_wall_s=120.0 if quick else 600.0)
    sd = search.to_dict()
    cycles = tuple(sd["cycles"])
    for c in cycles:
        reasons.append(f"limit cycle found: period {c['period']:.4g} s, amplitude {c['amplitude']:.4g}, "
                       f"{'stable' if c['stable'] else 'unstable'}, {c.get('stick_phases', 0)} stick phase(s)")
    if search.incomplete:   # starts skipped or stopped by the budget: nothing may pass on them
        reasons.append(f"search incomplete: {search.incomplete_reason}")
    timings["search_s"] = time.perf_counter() - t0
    search_info = dict(sd["searched"]) | {
        "outcomes": sd["outcomes"], "note": sd["note"], "failures": sd["failures"],
        "integration": {"method": f"exact Filippov events, {loop.p} contacts (no regularisation)",
                        "rtol": SIM_RTOL, "atol": SIM_ATOL}}
    timings["total_s"] = time.perf_counter() - t_start
    return VerificationReport(
        scenario=sc.name, structure=sc.structure, params=dict(res.design),
        verdict="pass" if not reasons else "fail", reasons=tuple(reasons), gains=res.gains_dict(),
        certificate=certificate, checks=checks, cycles=cycles, steady_state_error_bound=bound,
        equilibrium_set=eq_report, trajectories=tuple(traj_reports), search=search_info,
        timings=timings, synthesis=synthesis, comparison=None,
        extras={"trajectories": trajs, "loop": loop, "resolved": res, "equilibrium_set": box,
                "cycle_objects": tuple(search.cycles)})
