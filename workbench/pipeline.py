"""The main job: synthesise gains, check the certificate, verify on the exact Filippov loop.

This module sits on top of the three layers (models → synthesis → verify) like the CLI, and is
what ``workbench synthesize-and-verify``, ``workbench verify``, the sweeps and
:func:`workbench.testing.assert_verified` call. A verdict is ``pass`` only if

1. the certificate holds, where the structure has one (S5: the SPR/KYP certificate of
   Theorem 6.4.1 checked independently, and A + BN Hurwitz, Theorem 6.4.2), and the linear part
   of the closed loop is Hurwitz for every structure;
2. no limit cycle was found by the search (space-filling initial states in a box scaled from
   the simulated trajectories and the equilibrium set, recurrence detection, shooting) — "no
   limit cycle" always means "none found in this search", and the report says what was searched;
3. every trajectory from the scenario's initial conditions ends at rest inside the
   steady-state error bound computed from the equilibrium set.

Reasons are collected for every failed condition; the report records the horizon, initial
conditions, tolerances and the (absence of) regularisation used.
"""
from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.models.structures import S4, STRUCTURES, get_structure, register_aspect
from workbench.errors import InputError, ScenarioError
from workbench.models.validate import (check_gains, check_limits, check_number, check_range,
                                         check_scenario_arg, is_finite_number)
from workbench.report import (SIM_ATOL, SIM_RTOL, Verdict, VerificationReport, certificate_check, check_dict,
                              finite_or_none, linear_checks, search_box)
from workbench.synthesis.defaults import DEFAULT_OBJECTIVE, default_decay_rate
from workbench.synthesis.plant_data import PlantData

if TYPE_CHECKING:   # the scenario module imports sympy: loaded on first use (a warm CLI simulate has none)
    from workbench.models.scenario import ResolvedScenario, Scenario

__all__ = ["Verdict", "SearchOutcome", "VerificationReport", "TrajectoryVerdict", "LoopAnalysis",
           "scenario_closed_loop", "analyse_loop", "trajectory_verdict", "equilibria_of", "simulate_loop",
           "search_for", "search_reasons", "SEARCH_WALL_S", "MULTI_METHODS", "run_verification", "synthesize_and_verify", "synthesize_gains",
           "find_cycles", "default_decay", "error_requirement", "SynthesisInputs", "synthesis_inputs", "gains_from_gainset", "design_from_gainset", "quick_mode", "bifurcate", "tune_parameter",
           "linear_stability_range", "search_box", "structure_checks",
           "load", "resolve", "describe", "law_in_words", "plant_listing", "scenario_listing", "SimulateSetup",
           "with_gain_set", "simulate_setup", "SimulationResult", "SIMULATE_METHODS", "simulate_scenario", "check_trajectory_size", "budget_info",
           "wall_time_budget", "process_started", "preload"]

def __getattr__(name: str) -> Any:
    if name == "SearchOutcome":   # the search's outcome counters, without importing the search up front
        from workbench.verify.orbits.search import SearchOutcome

        return SearchOutcome
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


REST_TOL = 1e-6          # final-state tolerance against the equilibrium set [state units]


def quick_mode() -> bool:
    """True when ``WORKBENCH_QUICK`` is set (CI): coarser searches, same checks."""
    return os.environ.get("WORKBENCH_QUICK", "") not in ("", "0", "false", "no")


def gains_from_gainset(path: Any, scenario: Scenario) -> dict[str, Any]:
    """The gains of a gain-set JSON file that the scenario's structure takes.

    The file must be for the same structure and plant size (refused otherwise, with the reason).
    ``N``, ``L``, ``k`` come from their fields; gains the format has no field for (S1 ``Ky``,
    S2 ``K``, S4 ``n1``/``n2``/``L``, S6 ``Kp``/``Kd``, compensation scales) from
    ``params["gains"]`` as written by ``workbench synthesize-and-verify -o`` and the notebooks;
    an S2 observer gain stored in ``L`` is read as ``K``.
    """
    from workbench.synthesis.gainset import GainSet

    gs = path if isinstance(path, GainSet) else None
    num = scenario.plant.numeric()
    if gs is None:
        gs = GainSet.load(path, structure=scenario.structure, n=num.n, m=num.C.shape[0], plant=scenario.plant.name)
    else:
        gs.ensure_compatible(structure=scenario.structure, n=num.n, m=num.C.shape[0])
    st = get_structure(scenario.structure)
    keys = st.gains
    out: dict[str, Any] = {}
    stored = gs.params.get("gains") if isinstance(gs.params, Mapping) else None
    if isinstance(stored, Mapping):
        out.update({k: _stored_numbers(v, f"params.gains.{k}", path) for k, v in stored.items() if k in keys})
    for k in ("N", "L", "k"):
        if getattr(gs, k) is not None:
            target = st.observer_gain if (k == "L" and st.observer_gain) else k
            if target in keys and not (st.reduced_order and k != "L"):
                out[target] = getattr(gs, k)
    if not out:
        raise ValueError(f"gains: {path} holds no gains for structure {scenario.structure}")
    return out


def gains_argument(gains: Any, scenario: Scenario) -> Mapping[str, Any] | None:
    """The ``gains`` argument of an entry point: a mapping as given, or the gains of a gain-set
    file path (:func:`gains_from_gainset`); anything else is an InputError."""
    return gains_from_gainset(gains, scenario) if isinstance(check_gains(gains), (str, os.PathLike)) else gains


def with_gain_set(scenario: str | Scenario, gains: Any) -> tuple[Scenario, dict[str, Any], dict[str, float]]:
    """``(scenario, gains, design)``: the scenario with the gains of a gain set (a JSON file or
    a :class:`~workbench.synthesis.gainset.GainSet`: :func:`gains_from_gainset`, refused for
    another structure or plant size) in place of its own, those gains, and the design
    parameters the set records (:func:`design_from_gainset`), for the commands that take the
    scenario itself (``sweep``, ``chart``).

    Examples
    --------
    >>> sc, gains, design = with_gain_set("examples/s5-design.toml", "gains.json")   # doctest: +SKIP
    >>> sc.synthesised_gains                                                          # doctest: +SKIP
    ()
    """
    sc = _as_scenario(scenario)
    replaced = gains_from_gainset(gains, sc)
    design = design_from_gainset(gains, sc)
    return dataclasses.replace(sc, gains={**sc.gains, **replaced}), replaced, design


def design_from_gainset(path: Any, scenario: Scenario) -> dict[str, float]:
    """Design parameters recorded in a gain set (``params["design"]``) that the scenario declares."""
    from workbench.synthesis.gainset import GainSet

    gs = path if isinstance(path, GainSet) else GainSet.load(path)
    stored = gs.params.get("design") if isinstance(gs.params, Mapping) else None
    if not isinstance(stored, Mapping):
        return {}
    return {k: float(_stored_numbers(v, f"params.design.{k}", path)) for k, v in stored.items()
            if k in scenario.design and isinstance(v, (int, float)) and not isinstance(v, bool)}


def _stored_numbers(value: Any, field: str, path: Any) -> Any:
    """A number or nested list of numbers read from a gain set's ``params``; a string or a
    non-finite entry (JSON ``1e999`` reads as inf) is refused with a message naming the field."""
    from workbench.io import short_repr

    leaves = list(value) if isinstance(value, (list, tuple)) else [value]
    flat: list[Any] = []
    while leaves:
        x = leaves.pop()
        if isinstance(x, (list, tuple)):
            leaves.extend(x)
        else:
            flat.append(x)
    ok = bool(flat) and all(is_finite_number(x) for x in flat)   # (an int beyond 1.8e308 is not)
    if not ok:
        from workbench.errors import GainSetError

        raise GainSetError(f"gain set field '{field}' of {path}: expected finite numbers, got {short_repr(value)}")
    return value


def _as_scenario(scenario: str | Scenario) -> Scenario:
    """:func:`workbench.models.scenario.as_scenario` (the one name-or-Scenario coercion)."""
    from workbench.models.scenario import as_scenario

    check_scenario_arg(scenario)
    return as_scenario(scenario)


# ---------------------------------------------------------------------------------- the loop
def scenario_closed_loop(res: ResolvedScenario) -> Any:
    """The :class:`~workbench.verify.simulation.loop.ClosedLoop` of a resolved scenario, for any
    number of friction contacts (:func:`~workbench.verify.simulation.assemble.closed_loop`; p > 1:
    :func:`~workbench.verify.simulation.assemble.scenario_loop`, S1, S2, S3, S5)."""
    from workbench.verify.simulation.assemble import closed_loop

    return closed_loop(res)


def _contacts(loop: Any) -> int:
    """Number of friction contacts of a loop (``ClosedLoop.p``; 1 for a loop-like object without it)."""
    return int(getattr(loop, "p", 1))


# ---------------------------------------------------------------------------------- checks
def _critical_gain_checks(res: ResolvedScenario) -> dict[str, Any]:
    """S4's checks: the critical observer gain Lc = (−λ − Fv)/J [5.18], whether L > Lc, and the
    uniqueness condition [5.11] (registered on the structure as its ``"verification_checks"``)."""
    from workbench.synthesis.reduced import critical_observer_gain, uniqueness_condition

    plant, g = res.plant, res.gains
    J = 1.0 / plant.B[1, 0]
    lam = plant.friction.sector_bound(include_viscous=False)
    Fv = g["Fv_obs"]
    Lc = critical_observer_gain(J, Fv, lam)
    uc = uniqueness_condition(g["L"], g["n1"], g["r"], J, Fv, lam)
    return {"critical_observer_gain": Lc, "above_critical_gain": bool(g["L"] > Lc),
            "uniqueness_condition_5_11": check_dict(uc)}


register_aspect(S4, "verification_checks", _critical_gain_checks)


def structure_checks(res: ResolvedScenario) -> tuple[dict[str, Any], dict[str, Any] | None, list[str]]:
    """Linear checks, the independent SPR/KYP certificate of given gains where the structure is
    designable (S5; for p contacts with the diagonal multiplier of SPEC §4) and the checks the
    structure registered under ``"verification_checks"`` (S4: the critical observer gain).

    Returns ``(checks, certificate, reasons)``; ``reasons`` lists failed conditions.
    """
    loop = scenario_closed_loop(res)
    checks, reasons = linear_checks(loop.A, res)
    plant, g = res.plant, res.gains
    p = _contacts(loop)
    st = get_structure(res.structure)
    if p > 1:
        checks["contacts"] = p
        if st.full_observer and st.compensated:
            from workbench.verify.simulation.assemble import allocation

            gam = allocation(plant.B, plant.Bf)
            checks["actuated_contacts"] = [bool(np.allclose(plant.B @ gam[:, [j]], plant.Bf[:, [j]]))
                                           for j in range(p)]
    certificate = None
    if st.designable:
        if p > 1:
            from workbench.synthesis.design import certify_plant_gains

            certify = lambda: certify_plant_gains(plant, g["L"], g["k"])   # noqa: E731
        else:
            from workbench.synthesis.kyp import certify_observer

            certify = lambda: certify_observer(   # noqa: E731
                plant.A, plant.B, plant.C, plant.E, plant.friction.sector_bound(), g["L"], g["k"])
        certificate, why = certificate_check(certify)
        reasons += why
    extra = st.aspect("verification_checks")
    if extra is not None:
        checks.update(extra(res))
    return checks, certificate, reasons


# ---------------------------------------------------------------------------------- one analysis path
@dataclass(frozen=True, eq=False)
class TrajectoryVerdict:
    """One simulated trajectory judged by the one rest/bound rule (:func:`trajectory_verdict`).

    Attributes
    ----------
    trajectory
        The :class:`~workbench.verify.simulation.trajectory.Trajectory`.
    rest
        The ``RestCheck`` of one contact against its equilibrium set (None for p contacts or
        without a set).
    oscillation
        The :class:`~workbench.verify.simulation.checks.OscillationResult` (p contacts: the first
        oscillating contact's, contact 1's when none oscillates; ``oscillations`` has one per
        contact).
    final_error
        The controlled position's error at the end (p contacts: the largest output error).
    final_outputs
        p contacts: the measured outputs y = C x at the end [position units].
    reasons, entry
        Why it fails (empty: passed); its JSON row of report.json ``trajectories``.
    """

    index: int
    trajectory: Any
    rest: Any
    oscillation: Any
    final_error: float
    reasons: tuple[str, ...]
    entry: Mapping[str, Any]
    oscillations: tuple[Any, ...] = ()
    final_outputs: tuple[float, ...] = ()

    @property
    def passed(self) -> bool:
        return not self.reasons


@dataclass(frozen=True, eq=False)
class LoopAnalysis:
    """resolve → closed loop → equilibria → simulate → trajectory verdicts (:func:`analyse_loop`)."""

    resolved: ResolvedScenario
    loop: Any                      # ClosedLoop (p ≥ 1 contacts)
    equilibrium_set: Any           # EquilibriumSet (status ok), MultiEquilibriumBox, or None
    bound: float | None
    equilibrium_report: Mapping[str, Any]
    trajectories: tuple[TrajectoryVerdict, ...]
    reasons: tuple[str, ...]       # equilibrium-set failure + every trajectory's reasons
    horizon: float
    timings: Mapping[str, float]


def equilibria_of(loop: Any, output_names: Any = None) -> tuple[Any, float | None, dict[str, Any], list[str]]:
    """The equilibrium set of a loop with its bound, JSON report and failure reasons:
    ``(eq_set or None, bound or None, report, reasons)``.

    One contact: :func:`~workbench.verify.equilibria.sets.compute_equilibria`. p contacts: the box
    of the measured outputs (:func:`~workbench.verify.equilibria.multi.multi_equilibria`: exact
    polytope without compensation, outer bound with it), its report naming ``output_names``.
    """
    if _contacts(loop) > 1:
        from workbench.verify.equilibria.multi import multi_equilibria

        box = multi_equilibria(loop, loop.output_rows)
        bound = float(box.bound)
        report = box.to_dict() | ({"outputs": list(output_names)} if output_names is not None else {})
        why = [] if math.isfinite(bound) else [f"equilibrium set unbounded or empty in the outputs (bound {bound})"]
        return box, bound, report, why
    from workbench.verify.equilibria.sets import compute_equilibria, steady_state_report

    try:
        eq = compute_equilibria(loop)
    except (ValueError, RuntimeError) as exc:
        return None, None, {"error": str(exc)}, [f"equilibrium set could not be computed: {exc}"]
    if not eq.ok:
        return None, None, {"error": eq.message, "status": str(eq.status)}, \
            [f"equilibrium set could not be computed: {eq.message}"]
    return eq, float(eq.bound), steady_state_report(loop, eq_set=eq), []


def trajectory_verdict(loop: Any, tr: Any, eq: Any, *, index: int = 0, label: str | None = None,
                       x0: Any = None, xhat0: Any = None, horizon: float | None = None) -> TrajectoryVerdict:
    """The one rest/bound rule of a simulated trajectory.

    Fails when the run stopped early, when it keeps oscillating
    (:func:`~workbench.verify.simulation.checks.detect_oscillation` on the contact-velocity
    section v = c·z; p contacts: a section at every contact's velocity), or when it does not end
    at rest inside the equilibrium set's bound: one contact
    :func:`~workbench.verify.simulation.checks.converged_to_rest` (distance and bound tolerance
    ``REST_TOL`` state units, no test without a set); p contacts every contact velocity within
    1e−8 and a vanishing field, with the outputs inside the bound (``eq``: the equilibrium box,
    or its bound as a number).
    """
    if _contacts(loop) > 1:
        return _multi_trajectory_verdict(loop, tr, eq, index=index, label=label, x0=x0, xhat0=xhat0,
                                         horizon=horizon)
    from workbench.verify.simulation.checks import converged_to_rest, detect_oscillation
    from workbench.verify.simulation.trajectory import SimStatus

    label = label or f"trajectory {index}"
    rest = converged_to_rest(tr, eq, tol=REST_TOL) if eq is not None else None
    osc = detect_oscillation(tr, section=np.asarray(loop.c, dtype=float), position_index=loop.position_index)
    err = float(tr.final_state[loop.position_index])
    status = SimStatus.parse(tr.status)
    reasons: list[str] = []
    if not status.completed:
        reasons.append(f"{label} stopped early: {status}")
    if osc.oscillating:
        reasons.append(f"{label} keeps oscillating (period ≈ {osc.period:.4g} s over the last half of "
                       f"{float(tr.t[-1] - tr.t[0]):g} s)")
    elif rest is not None and not rest.converged:
        reasons.append(f"{label} did not end at rest inside the steady-state bound {float(eq.bound):.4g} "
                       f"(final error {err:.4g}, at rest: {rest.at_rest})")
    entry = {
        **({"x0": list(x0)} if x0 is not None else {}), **({"xhat0": list(xhat0)} if xhat0 is not None else {}),
        "t_end": float(tr.t[-1]), "status": str(status),
        "final_state": [float(x) for x in tr.final_state], "final_error": err,
        "at_rest": bool(rest.at_rest) if rest else None,
        "within_bound": bool(rest.within_bound) if rest else None,
        "converged": bool(rest.converged) if rest else None,
        "oscillating": bool(osc.oscillating),
        "oscillation_period": finite_or_none(float(osc.period)),
        "events": tr.event_counts(), "method": tr.method, "regularisation": tr.regularisation,
        "wall_time_s": tr.wall_time_s,
    }
    return TrajectoryVerdict(index, tr, rest, osc, err, tuple(reasons), entry)


#: the rest tolerance of a p-contact trajectory: every contact velocity |C z| [state units/s]
MULTI_REST_TOL = 1e-8


def _multi_motion(loop: Any, tr: Any) -> tuple[float, float]:
    """``(speed, stationarity)`` of a p-contact trajectory's final state: the largest contact
    velocity max |C z| and the largest entry of the vector field there, max |ż| (state units/s)."""
    from workbench.verify.simulation.multi import unit_modes

    z = tr.final_state
    f = loop.vector_field_multi(z, unit_modes(tr.final_mode, loop))
    return float(np.max(np.abs(loop.C @ z))), float(np.max(np.abs(f)))


def _multi_trajectory_verdict(loop: Any, tr: Any, eq: Any, *, index: int, label: str | None, x0: Any,
                              xhat0: Any, horizon: float | None, tol: float = MULTI_REST_TOL) -> TrajectoryVerdict:
    """:func:`trajectory_verdict` of a p-contact trajectory."""
    from workbench.verify.simulation.checks import detect_oscillation

    bound = math.nan if eq is None else float(eq.bound if hasattr(eq, "bound") else eq)
    label = label or f"trajectory {index}" + (f" from x0={list(x0)}" if x0 is not None else "")
    rows = loop.output_rows
    z = tr.final_state
    speed, stationarity = _multi_motion(loop, tr)
    rest = bool(speed <= tol and stationarity <= 1e3 * tol)
    err = [float(x) for x in rows @ z]
    within = bool(math.isfinite(bound) and max(abs(e) for e in err) <= bound * (1 + 1e-6) + 1e-9)
    osc = tuple(detect_oscillation(tr, section=loop.C[j], position_index=loop.position_index)
                for j in range(loop.p))
    first = next((o for o in osc if o.oscillating), osc[0])
    oscillating = bool(first.oscillating)
    period = float(first.period) if oscillating else math.nan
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
    return TrajectoryVerdict(index, tr, None, first, float(max(err, key=abs)), tuple(reasons), entry,
                             oscillations=osc, final_outputs=tuple(err))


def analyse_loop(scenario: str | Scenario, overrides: Mapping[str, float] | None = None, *,
                 gains: Mapping[str, Any] | None = None, horizon: float | None = None,
                 compensation: bool = True, initial: Any = None, method: str = "exact",
                 rtol: float = SIM_RTOL, atol: float = SIM_ATOL, **sim_kwargs: Any) -> LoopAnalysis:
    """The one analysis path, for any number of contacts: resolve → closed loop
    (:func:`scenario_closed_loop`) → equilibria (:func:`equilibria_of`) → simulate → trajectory
    verdicts (:func:`trajectory_verdict`).

    Called by the verification, the limit-cycle search, the sweeps and the CLI's ``simulate``.

    Parameters
    ----------
    compensation
        False: the same loop with the compensation scale set to 0 (the comparison "without
        compensation"; scenarios without a scale ignore it).
    initial
        Closed-loop initial states (rows); default every initial condition of the scenario.
    method
        ``exact`` | ``switch`` | ``arctan`` (:func:`workbench.verify.simulation.simulator.simulate`),
        ``sampled`` or ``lugre`` (their simulators, from the resolved scenario); p contacts: every
        method of :data:`MULTI_METHODS` (the regularisations per contact).
    """
    from workbench.verify.simulation.assemble import initial_state

    t_all = time.perf_counter()
    sc = _as_scenario(scenario)
    over = dict(overrides or {})
    if not compensation and sc.scale_name is not None:
        over[sc.scale_name] = 0.0
    if not compensation and gains and get_structure(sc.structure).scale in gains:   # a gain file's scale
        gains = {**gains, get_structure(sc.structure).scale: 0.0}                  # would override it
    res = sc.resolve(over, gains=gains)
    loop = scenario_closed_loop(res)
    T = float(horizon if horizon is not None else sc.t_end)
    t0 = time.perf_counter()
    eq, bound, eq_report, reasons = equilibria_of(loop, res.plant.output_names)
    t_eq = time.perf_counter() - t0
    t0 = time.perf_counter()
    if initial is None:
        z0s = [initial_state(res, i) for i in range(len(sc.initial))]
        ics = list(sc.initial)
    else:
        z0s = [np.asarray(z, dtype=float) for z in np.atleast_2d(np.asarray(initial, dtype=float))]
        ics = [None] * len(z0s)
    verdicts = []
    for i, (z0, ic) in enumerate(zip(z0s, ics)):
        label = f"trajectory {i} from x0={list(ic.x0)}" if ic is not None else f"trajectory {i}"
        tv = _verdict_at_rest_horizon(
            lambda T_, z0=z0: simulate_loop(res, loop, z0, T_, method=method, rtol=rtol, atol=atol, **sim_kwargs),
            lambda tr, i=i, label=label, ic=ic: trajectory_verdict(
                loop, tr, eq, index=i, label=label, x0=None if ic is None else ic.x0,
                xhat0=None if ic is None else ic.xhat0), loop, T)
        verdicts.append(tv)
        reasons += list(tv.reasons)
    return LoopAnalysis(res, loop, eq, bound, eq_report, tuple(verdicts), tuple(reasons), T,
                        {"equilibria_s": t_eq, "simulation_s": time.perf_counter() - t0,
                         "total_s": time.perf_counter() - t_all})


def _verdict_at_rest_horizon(simulate: Any, verdict: Any, loop: Any, T: float) -> TrajectoryVerdict:
    """The trajectory verdict over the scenario's horizon T, or over the longer horizon a slowly
    converging loop needs (:func:`workbench.verify.simulation.horizon.extend_until_rest`; the
    entry's ``horizon_extension`` says which)."""
    from workbench.verify.simulation.horizon import extend_until_rest
    from workbench.verify.simulation.trajectory import SimStatus

    multi = _contacts(loop) > 1

    def judge(tr: Any) -> tuple[bool, bool, TrajectoryVerdict]:
        tv = verdict(tr)
        going = not tv.oscillation.oscillating and SimStatus.parse(tr.status).completed
        if multi:    # p contacts: not yet at rest (a loop at rest outside the bound has stalled)
            moving = going and not tv.entry["at_rest"]
        else:
            r = tv.rest
            moving = going and r is not None and not r.converged and not r.at_rest
        return tv.passed, moving, tv

    first = simulate(T)
    passed, moving, tv0 = judge(first)
    if passed or not moving:
        return tv0
    if multi:
        motion: float | None = max(_multi_motion(loop, first))
        tol = MULTI_REST_TOL
    else:
        r = tv0.rest
        motion = None if r is None else max(float(r.stationarity), abs(float(r.contact_velocity or 0.0)))
        tol = REST_TOL
    rate = -float(np.max(np.linalg.eigvals(np.asarray(loop.A, dtype=float)).real))
    ext = extend_until_rest(simulate, judge, first, T, rate=rate, motion=motion, tol=tol)
    if not ext.extended:
        return tv0
    tv = ext.judged
    return dataclasses.replace(tv, entry=dict(tv.entry) | {"horizon_extension": ext.to_dict()})


#: methods of the p-contact simulations (``exact``/``switch``:
#: :func:`~workbench.verify.simulation.multi.simulate_multi`; ``sampled``: the sampled-data loop;
#: ``lugre``: the LuGre plant, one bristle state per contact)
MULTI_METHODS = ("exact", "switch", "arctan", "sampled", "lugre")


def simulate_loop(res: ResolvedScenario | None, loop: Any, z0: Any, T: float, *, method: str = "exact",
                  rtol: float = SIM_RTOL, atol: float = SIM_ATOL, **kw: Any) -> Any:
    """One simulation of a scenario's loop from ``z0`` over ``T`` [s] by ``method``: exact
    Filippov events or a regularisation (one contact:
    :func:`~workbench.verify.simulation.simulator.simulate`; p contacts ``exact``/``switch``:
    :func:`~workbench.verify.simulation.multi.simulate_multi`), or, from the resolved scenario
    ``res``, the sampled-data loop or the LuGre plant (one bristle state per contact).  For ``sampled``,
    ``sampling={"rate": HZ, ...}`` (the
    :meth:`~workbench.verify.simulation.sampled.DiscreteCompensator.from_system` options; an
    ``encoder_step`` of None is the laboratory encoder) sets the rate and quantisation; without
    it, 5 kHz with the laboratory encoder (SPEC §6)."""
    if method == "sampled":
        from workbench.verify.simulation.sampled import (ENCODER_RESOLUTION, LAB_SAMPLE_RATE, DiscreteCompensator,
                                                         sampled_system, simulate_sampled)

        opts = dict(kw.get("sampling") or {})
        rate = opts.pop("rate", None)
        if opts.get("encoder_step", None) is None:
            opts["encoder_step"] = ENCODER_RESOLUTION
        comp = DiscreteCompensator.from_system(sampled_system(res), LAB_SAMPLE_RATE if rate is None else rate,
                                               **opts)
        return simulate_sampled(comp, z0, T)
    if method == "lugre":
        from workbench.verify.simulation.lugre import simulate_lugre

        return simulate_lugre(res, z0, T)
    p = _contacts(loop)
    if p > 1:
        if method not in MULTI_METHODS:
            raise ValueError(f"method: {method!r} handles one contact; for {p} contacts use "
                             f"{', '.join(MULTI_METHODS)}")
        from workbench.verify.simulation.multi import simulate_multi

        return simulate_multi(loop, z0, T, method=method, rtol=rtol, atol=atol,
                              **{k: v for k, v in kw.items() if k == "eta"})
    from workbench.verify.simulation.simulator import simulate

    return simulate(loop, z0, T, method=method, rtol=rtol, atol=atol, **kw)


_simulate = simulate_loop      # the name the CLI and older code call


#: wall-clock cap of the verdict's limit-cycle search [s], for every number of contacts (starts
#: beyond it are counted as skipped, and a skipped start makes the verdict fail: nothing is
#: silently dropped)
SEARCH_WALL_S = 300.0


def search_reasons(search: Any) -> list[str]:
    """The verdict rule of a limit-cycle search, for every number of contacts: every cycle found,
    a perturbation test of the equilibrium set that is not ``attracting``, and starts that were
    neither at rest nor recurrent up to the horizon cap (``undecided``) or were skipped, each give
    a reason to fail."""
    from workbench.verify.orbits.search import SearchOutcome

    out: list[str] = []
    for k, c in enumerate(search.cycles):
        orig = ""
        if k < len(search.cycle_origins):
            orig = f", found from the '{search.cycle_origins[k]}' starts"
        fam = "" if getattr(c, "isolated", True) else \
            f", one of a {len(c.family_indices)}-parameter family of cycles ({search.hits[k]} start(s) on it)"
        out.append(f"limit cycle found: period {c.period:.4g} s, amplitude {c.amplitude:.4g}, "
                   f"{'stable' if c.stable else 'unstable'}, {c.stick_phases} stick phase(s){fam}{orig}")
    cls = search.equilibrium_classification
    st = search.equilibrium_stability
    if cls is not None and cls != "attracting":
        n_und = sum(1 for v, o in search.perturbation_followup
                    if v == "undecided" and o != SearchOutcome.REST)
        out.append(f"equilibrium set {'unstable' if cls == 'unstable' else 'undecided'} under perturbation "
                   f"({st.n_escaped} of {len(st.verdicts)} perturbed starts of radius {st.radius:g} escaped, "
                   f"{n_und} still undecided after following them up to {search.horizon_cap:g} s; "
                   f"test horizon {st.t_end:g} s)")
    n_und = search.n_undecided
    if n_und:
        out.append(f"{n_und} search start(s) undecided: neither at rest nor recurrent within the horizon cap "
                   f"{search.horizon_cap:g} s")
    if search.incomplete:
        out.append(f"search incomplete: {search.incomplete_reason}")
    return out


def refuse_stiff(res: ResolvedScenario, horizon: float, n_runs: int) -> None:
    """Refuse at once a loop whose exact simulations cannot fit the time left.

    The least cost of one run (:func:`~workbench.verify.simulation.simulator.estimate_cost`: the
    fastest mode of the loop against the explicit step limit, at the measured cost of a step)
    times ``n_runs`` (the verification's trajectories, comparison and search starts) is compared
    with the wall-time budget left (or :data:`SEARCH_WALL_S` without one); above it a
    :class:`~workbench.errors.FlowError` names the mode, the steps and the time, instead of
    spending the whole budget on a verdict that could only say ``wall_time``.
    """
    from workbench.errors import FlowError
    from workbench.verify.budget import remaining
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.simulator import estimate_cost

    loop = closed_loop(res)
    est = estimate_cost(loop, horizon, initial_state(res, 0))
    left = remaining()
    limit = left if math.isfinite(left) else SEARCH_WALL_S
    if est.seconds * n_runs > limit:
        raise FlowError(f"stiff loop: {est.describe()} per run; the {n_runs} runs of the verification need "
                        f"≈ {est.seconds * n_runs:.3g} s, more than the {limit:.3g} s "
                        f"{'left of the wall-time budget' if math.isfinite(left) else 'of the search cap'} "
                        f"(gains too large? check the gain set's L and k)")


# ---------------------------------------------------------------------------------- verification
def run_verification(scenario: str | Scenario, overrides: Mapping[str, float] | None = None, *,
                     gains: Mapping[str, Any] | None = None, quick: bool | None = None, seed: int = 0,
                     progress: bool = False, t_end: float | None = None,
                     n_search: int | None = None, synthesis: Mapping[str, Any] | None = None,
                     max_error: float | None = None) -> VerificationReport:
    """Verify a scenario's closed loop (its own gains, or ``gains`` replacing them), for any number
    of friction contacts: one rule, one report.

    Parameters
    ----------
    scenario
        A :class:`Scenario` or a built-in name / TOML path.
    overrides
        Design or plant parameter values.
    gains
        Gains replacing the scenario's, plain numbers or arrays by key (e.g. ``{"N": [-8, -0.9]}``,
        or ``gains_from_gainset("gains.json", scenario)`` for a stored gain set).
    quick
        Coarser limit-cycle search (8 instead of 32 initial states); default from
        ``WORKBENCH_QUICK``.
    seed
        Seed of the space-filling search.
    t_end
        Simulation horizon [s] (default: the scenario's).
    max_error
        Largest acceptable steady-state error (default: the scenario's ``max_error``; None: no
        requirement); see :func:`workbench.pipeline.error_requirement`.
    """
    sc = _as_scenario(scenario)
    limit = sc.max_error if max_error is None else max_error
    report = _run_verification(sc, overrides, gains=gains, quick=quick, seed=seed, progress=progress, t_end=t_end,
                               n_search=n_search, synthesis=synthesis)
    return report if limit is None else error_requirement(report, limit)


def error_requirement(report: VerificationReport, max_error: float) -> VerificationReport:
    """The report with the steady-state error requirement |e| ≤ ``max_error`` in its verdict.

    The requirement holds when the equilibrium-set bound (the largest rest error of the loop,
    every contact for p contacts) and every trajectory's final error are within ``max_error``;
    otherwise the verdict is ``fail`` with the reason naming both numbers. The outcome is in
    ``checks["max_error"]``.

    Examples
    --------
    A bound of 0.1 rad against a requirement of 0.05 rad fails, naming both.
    """
    if not (isinstance(max_error, (int, float)) and math.isfinite(max_error) and max_error > 0):
        raise ScenarioError(f"max_error: expected a positive number, got {max_error!r}")
    bounds = report.steady_state_error_bound
    bound_values = [float(b) for b in np.ravel([bounds])] if bounds is not None else []
    finals = [abs(float(e)) for tr in report.trajectories for e in np.ravel([tr.get("final_error", 0.0)])
              if e is not None]
    worst_bound = max(bound_values, default=float("nan"))
    worst_final = max(finals, default=float("nan"))
    reasons = []
    if bound_values and not worst_bound <= max_error:
        reasons.append(f"steady-state error bound {worst_bound:.4g} exceeds max_error {max_error:.4g} "
                       f"(the equilibrium set allows rest errors up to the bound)")
    if finals and not worst_final <= max_error:
        reasons.append(f"final error {worst_final:.4g} exceeds max_error {max_error:.4g}")
    check = {"passed": not reasons, "max_error": float(max_error),
             "bound": worst_bound if bound_values else None, "final_error": worst_final if finals else None}
    return dataclasses.replace(report, verdict="fail" if (reasons or report.verdict != "pass") else "pass",
                               reasons=tuple(report.reasons) + tuple(reasons),
                               checks={**dict(report.checks), "max_error": check})


def _run_verification(sc: Scenario, overrides: Mapping[str, float] | None = None, *,
                      gains: Mapping[str, Any] | None = None, quick: bool | None = None, seed: int = 0,
                      progress: bool = False, t_end: float | None = None,
                      n_search: int | None = None, synthesis: Mapping[str, Any] | None = None) -> VerificationReport:
    timings: dict[str, float] = {}
    t_start = time.perf_counter()
    quick = quick_mode() if quick is None else quick
    overrides = dict(overrides or {})
    check_limits(seed=seed, n_search=n_search); gains = gains_argument(gains, sc)  # noqa: E702 - as the CLI
    res = sc.resolve(overrides, gains=gains)
    if t_end is not None:   # the CLI's rule: a finite horizon > 0, named in the error
        from workbench.errors import InputError
        from workbench.verify.simulation.trajectory import check_horizon

        if check_horizon(0.0, t_end)[1] <= 0:
            raise InputError(f"t_end: expected a finite horizon > 0 [s], got {t_end!r}")
    horizon = float(t_end or sc.t_end)
    n_init = n_search if n_search is not None else (8 if quick else 32)
    refuse_stiff(res, horizon, 2 * len(sc.initial) + 1 + n_init)
    reasons: list[str] = []

    t0 = time.perf_counter()
    checks, certificate, why = structure_checks(res)
    reasons += why
    timings["checks_s"] = time.perf_counter() - t0

    an = analyse_loop(sc, overrides, gains=gains, horizon=horizon)
    loop, eq, bound, eq_report = an.loop, an.equilibrium_set, an.bound, dict(an.equilibrium_report)
    reasons += list(an.reasons)
    timings["equilibria_s"] = an.timings["equilibria_s"]
    timings["simulation_s"] = an.timings["simulation_s"]
    traj_reports = [dict(tv.entry) for tv in an.trajectories]

    comparison = _without_compensation(sc, overrides, gains, horizon)

    t0 = time.perf_counter()
    search = search_for(an, n_initial=n_init, seed=seed, progress=progress, max_wall_s=SEARCH_WALL_S)
    sd = search.to_dict()
    cycles = tuple(sd["cycles"])
    reasons += search_reasons(search)
    timings["search_s"] = time.perf_counter() - t0
    p = _contacts(loop)
    method = "exact Filippov events (no regularisation)" if p == 1 else \
        f"exact Filippov events, {p} contacts (no regularisation)"
    search_info = dict(sd["searched"]) | {"outcomes": sd["outcomes"], "note": sd["note"],
                                           "integration": {"method": method, "rtol": SIM_RTOL, "atol": SIM_ATOL},
                                           "failures": sd["failures"], "undecided": sd["undecided"],
                                           "equilibrium_stability": sd["equilibrium_stability"]}
    timings["total_s"] = time.perf_counter() - t_start
    return VerificationReport(
        scenario=sc.name, structure=sc.structure, params=dict(res.design), verdict=Verdict.of(reasons),
        reasons=tuple(reasons), gains=res.gains_dict(), certificate=certificate, checks=checks,
        cycles=cycles, steady_state_error_bound=bound, equilibrium_set=eq_report,
        trajectories=tuple(traj_reports), search=search_info, timings=timings, synthesis=synthesis,
        comparison=comparison, loop=loop, resolved=res, trajectory_verdicts=an.trajectories,
        equilibria=eq, orbits=tuple(search.cycles))


def _without_compensation(sc: Scenario, overrides: Mapping[str, float], gains: Mapping[str, Any] | None,
                          horizon: float) -> dict[str, Any] | None:
    """The same loop at compensation scale 0 from the first initial condition (not part of the
    verdict): :func:`analyse_loop` with ``compensation=False``."""
    from workbench.verify.simulation.assemble import initial_state

    name = sc.scale_name
    if name is None or float(overrides.get(name, sc.design[name])) == 0.0:
        return None
    z0 = initial_state(sc.resolve(dict(overrides), gains=gains), 0)
    an = analyse_loop(sc, overrides, gains=gains, horizon=horizon, compensation=False, initial=[z0])
    tv = an.trajectories[0]
    return {"param": name, "value": 0.0, "final_error": tv.final_error,
            "steady_state_error_bound": finite_or_none(an.bound), "status": str(tv.trajectory.status),
            "note": "the same loop without friction compensation, first initial condition (not part of the verdict)"}


def search_for(an: LoopAnalysis, *, n_initial: int, seed: int = 0, progress: bool = False,
               horizon: float | None = None, param: float | None = None, **kw: Any) -> Any:
    """The limit-cycle search of an analysed loop (box from its trajectories and bound, its
    initial states as given starts, its equilibrium set):
    :func:`workbench.verify.orbits.search.search_cycles`. A p-contact loop is searched through
    :class:`~workbench.verify.simulation.multi.MultiLoopFlow` (shooting with the saltation
    monodromy of every contact's surfaces); its equilibrium box has no perturbation test."""
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.orbits.search import search_cycles

    res, loop = an.resolved, an.loop
    trajs = [tv.trajectory for tv in an.trajectories]
    box = search_box(trajs, an.bound, loop.position_index)
    z0s = [initial_state(res, i) for i in range(len(res.scenario.initial))]
    flow: Any = loop
    equilibria = an.equilibrium_set
    if _contacts(loop) > 1:
        from workbench.verify.simulation.multi import MultiLoopFlow

        flow = MultiLoopFlow(loop, rtol=SIM_RTOL, atol=SIM_ATOL)
        equilibria = None
        kw.setdefault("perturbation", None)
    return search_cycles(flow, box, n_initial=n_initial, horizon=float(horizon or an.horizon), seed=seed,
                         extra_initial=z0s, quiet=not progress, param=param, equilibria=equilibria, **kw)


def find_cycles(scenario: str | Scenario, overrides: Mapping[str, float] | None = None, *,
                quick: bool | None = None, seed: int = 0, n_search: int | None = None,
                progress: bool = False, gains: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Search and refine all limit cycles of a scenario, for any number of contacts
    (``workbench orbits``): :func:`analyse_loop`, then :func:`search_for`."""
    sc = _as_scenario(scenario)
    quick = quick_mode() if quick is None else quick
    check_limits(seed=seed, n_search=n_search); gains = gains_argument(gains, sc)  # noqa: E702 - as the CLI
    n_init = n_search if n_search is not None else (8 if quick else 32)
    an = analyse_loop(sc, overrides, gains=gains)
    result = search_for(an, n_initial=n_init, seed=seed, progress=progress, max_wall_s=SEARCH_WALL_S)
    out = result.to_dict()
    out["scenario"] = sc.name
    out["params"] = dict(an.resolved.design)
    if _contacts(an.loop) > 1:
        out["contacts"] = _contacts(an.loop)
    out["steady_state_error_bound"] = finite_or_none(an.bound)
    return out


# ---------------------------------------------------------------------------------- synthesis
@dataclass(frozen=True)
class SynthesisInputs:
    """What :func:`synthesize_gains` takes from a scenario: its name and structure, the plant
    (symbolic, or :class:`~workbench.synthesis.plant_data.PlantData` when ``frozen``: plain
    numbers, what the CLI caches), the scenario's controller gain N (None when its structure has
    none) and the plant-parameter overrides."""

    scenario: str
    structure: str
    plant: Any
    N: Any
    overrides: Mapping[str, float]
    plant_name: str

    @property
    def n(self) -> int:
        """Number of plant states."""
        return int(self.plant.n if isinstance(self.plant, PlantData) else self.plant.numeric().n)


def synthesis_inputs(scenario: str | Scenario, overrides: Mapping[str, float] | None = None, *,
                     frozen: bool = False) -> SynthesisInputs:
    """The :class:`SynthesisInputs` of a scenario at ``overrides`` (``frozen``: the plant as plain
    numbers at these overrides; robust mode needs the symbolic plant)."""
    sc = _as_scenario(scenario)
    overrides = dict(overrides or {})
    res = sc.resolve(overrides, partial=True)
    plant_over = {k: v for k, v in overrides.items() if k in sc.plant.params and k not in sc.design}
    N = np.asarray(res.gains["N"], dtype=float) if "N" in res.gains else None
    return SynthesisInputs(sc.name, sc.structure, PlantData.of(sc.plant, plant_over) if frozen else sc.plant, N,
                           plant_over, sc.plant.name)


def synthesize_gains(scenario: str | Scenario | SynthesisInputs, overrides: Mapping[str, float] | None = None, *,
                     objective: str = DEFAULT_OBJECTIVE, decay: float | None = None, robust_pct: float | None = None,
                     controller: str = "scenario", controller_options: Mapping[str, Any] | None = None,
                     solver: str = "CLARABEL") -> dict[str, Any]:
    """Synthesise the S5 gains: (L, k) by the KYP LMI [6.18], N from the scenario or designed.

    ``scenario`` may also be its :class:`SynthesisInputs` (then ``overrides`` is ignored: they are
    in it). ``controller_options`` go to the controller design (``poles`` for ``"place"``,
    ``Q``/``R`` for ``"lqr"``); ``solver`` is CLARABEL or SCS.

    ``controller="scenario"`` keeps the scenario's N (certainty equivalence, Remark 6.4.1: any
    Hurwitz A + BN combines with the observer design); ``"lqr"``, ``"place"`` or ``"lmi"`` design
    it. The defaults are the CLI's (``workbench synthesize``, ``synthesize-and-verify``): the
    ``min-gain`` objective at the decay of :func:`default_decay` when ``decay`` is None, the
    scenario's N. Returns the gain set's JSON (``status``, ``N``, ``L``, ``k``, ``lambda``, ``decay_rate``,
    ``certificate``, ``solver``, ``solve_time_s``, ...) with the :class:`GainSet` under
    ``"gainset"`` (not JSON). Raises :class:`workbench.synthesis.errors.SynthesisError` naming
    the failed condition when no certified design exists.
    """
    from workbench.synthesis.design import synthesize
    from workbench.synthesis.errors import SynthesisError

    inp = scenario if isinstance(scenario, SynthesisInputs) else synthesis_inputs(scenario, overrides)
    if not get_structure(inp.structure).designable:
        designed = ", ".join(s.id for s in STRUCTURES.values() if s.designable)
        raise SynthesisError(f"structure: synthesis designs the {designed} structure; scenario {inp.scenario} is "
                             f"{inp.structure} (verify its fixed gains with `workbench verify`)", kind="input")
    ctrl: Any = inp.N if controller == "scenario" else controller
    gs = synthesize(inp.plant, objective=objective, decay=decay, robust_pct=robust_pct, params=inp.overrides,
                    controller=ctrl, controller_options=controller_options, solver=solver,
                    plant_name=inp.plant_name)
    out = gs.to_json_dict()
    out["controller"] = controller
    out["scenario"] = inp.scenario
    out["gainset"] = gs
    return out


def default_decay(scenario: str | Scenario, overrides: Mapping[str, float] | None = None) -> float:
    """Default observer decay for the main job: half the slowest controller rate, 0.5·min|Re λ(A + BN)| [1/s],
    and at most half the decay the plant's fixed modes allow (the antiresonance zeros of a
    two-mass drive: :func:`workbench.synthesis.kyp.decay_bound`); the main job then says so.

    The observer error then dies out at least about as fast as the controlled transient, and the
    ``min-gain`` objective keeps the gains as small as that allows (SPEC §4: the attainable decay is
    unbounded unless the gains are bounded, so a decay target plus gain minimisation is the
    well-posed form of "a good observer").
    """
    res = _as_scenario(scenario).resolve(dict(overrides or {}), partial=True)
    return min(default_decay_rate(res.plant.A, res.plant.B, res.gains["N"]), 0.5 * _fixed_mode_bound(res.plant).bound)


def _fixed_mode_bound(plant: Any) -> Any:
    """The decay no observer of this plant exceeds (:func:`workbench.synthesis.kyp.decay_bound`)."""
    from workbench.synthesis.kyp import decay_bound

    Bf, Ef = getattr(plant, "Bf", None), getattr(plant, "Ef", None)
    return decay_bound(plant.A, plant.B if Bf is None else Bf, plant.C, plant.E if Ef is None else Ef)


def synthesize_and_verify(scenario: str | Scenario, overrides: Mapping[str, float] | None = None, *,
                          objective: str = DEFAULT_OBJECTIVE, decay: float | None = None,
                          robust_pct: float | None = None, controller: str = "scenario",
                          controller_options: Mapping[str, Any] | None = None, solver: str = "CLARABEL",
                          quick: bool | None = None, seed: int = 0, progress: bool = False,
                          verify: Any = None, max_error: float | None = None) -> VerificationReport:
    """The main job: synthesise (S5) or take the scenario's fixed gains, then verify
    (``verify``: a function with :func:`run_verification`'s signature replacing it, e.g. the
    sampled-data verdict of ``workbench.rate.verify_sampled`` at a sample rate; ``max_error``: as
    in :func:`run_verification`). Under a wall-time budget the start-up before the call ends
    with a check, and the synthesis's LMI solves get the time left as the solver's time limit
    (:func:`workbench.synthesis.time_limit.solver_time_limit`): when either used the budget up,
    :class:`workbench.errors.BudgetExhausted` names the phase and nothing is verified."""
    from workbench.verify.budget import check_phase

    sc = _as_scenario(scenario)
    synthesis = None
    gains = None
    if get_structure(sc.structure).designable:
        check_phase("start-up", "the synthesis")
        t0 = time.perf_counter()
        note = None
        if decay is None and objective in ("min-gain", "min-noise"):
            decay = default_decay(sc, overrides)
            fm = _fixed_mode_bound(sc.resolve(dict(overrides or {}), partial=True).plant)
            if decay >= 0.5 * fm.bound * (1 - 1e-12):
                note = (f"default decay target backed off to {decay:.4g} 1/s, half the bound {fm.bound:.4g} 1/s "
                        f"set by the plant's fixed mode(s) {fm.describe()}")
        from workbench.errors import SolverTimeLimit
        from workbench.synthesis.time_limit import solver_time_limit
        from workbench.verify.budget import remaining

        try:   # the solves stop at the budget's deadline: a cut synthesis is incomplete, never "infeasible"
            with solver_time_limit(remaining()):
                syn = synthesize_gains(sc, overrides, objective=objective, decay=decay, robust_pct=robust_pct,
                                       controller=controller, controller_options=controller_options, solver=solver)
        except SolverTimeLimit:
            check_phase("synthesis", "the verification", cut=True)
        if note:
            syn["notes"] = list(syn.get("notes") or []) + [note]
        gains = {"N": syn["N"], "L": syn["L"], "k": syn["k"]}
        synthesis = {k: v for k, v in syn.items() if k != "gainset"}
        synthesis["wall_time_s"] = time.perf_counter() - t0
        synthesis["source"] = "KYP LMI (Clarabel), certificate checked independently"
        # which gains came from the synthesis (and which of the scenario's own they replaced)
        synthesis["synthesised"] = ["L", "k"] + ([] if controller == "scenario" else ["N"])
        given = [k for k in synthesis["synthesised"] if k in sc.gains]
        if given:
            synthesis["replaced"] = given
        check_phase("synthesis", "the verification")
    else:
        synthesis = {"source": f"scenario's fixed gains (structure {sc.structure} has no synthesis)"}
        check_phase("start-up", "the verification")
    report = (verify or run_verification)(sc, overrides, gains=gains, quick=quick, seed=seed,
                                          progress=progress, synthesis=synthesis, max_error=max_error)
    if gains is not None:
        report = dataclasses.replace(report, synthesised_gain_set=syn["gainset"])
    return report


# ---------------------------------------------------------------------------------- bifurcation
def linear_stability_range(scenario: str | Scenario, param_name: str, lo: float, hi: float,
                           overrides: Mapping[str, float] | None = None, n_grid: int = 201) -> list[tuple[float, float]]:
    """Sub-intervals of [lo, hi] where the linear part of the closed loop is Hurwitz (grid + bisection)."""
    from workbench.verify.simulation.assemble import closed_loop

    sc = _as_scenario(scenario)
    base = dict(overrides or {})

    def stable(p: float) -> bool:
        loop = closed_loop(sc.resolve(base | {param_name: float(p)}))
        return bool(np.linalg.eigvals(loop.A).real.max() < 0)

    grid = np.linspace(lo, hi, n_grid)
    flags = [stable(p) for p in grid]
    out: list[tuple[float, float]] = []
    start = grid[0] if flags[0] else None

    def edge(a: float, b: float, fa: bool) -> float:
        for _ in range(50):
            m = 0.5 * (a + b)
            if stable(m) == fa:
                a = m
            else:
                b = m
        return 0.5 * (a + b)

    for i in range(1, len(grid)):
        if flags[i] != flags[i - 1]:
            x = edge(grid[i - 1], grid[i], flags[i - 1])
            if flags[i]:
                start = x
            else:
                out.append((float(start), float(x)))
                start = None
    if start is not None:
        out.append((float(start), float(grid[-1])))
    return out


def bifurcate(scenario: str | Scenario, param_name: str, lo: float, hi: float,
              overrides: Mapping[str, float] | None = None, *, quick: bool | None = None, seed: int = 0,
              n_seeds: int | None = None, progress: bool = False, gains: Mapping[str, Any] | None = None,
              equilibrium_points: int | None = None, extra_seeds: tuple[float, ...] = ()) -> Any:
    """Bifurcation diagram of the scenario's limit cycles against a design parameter (SPEC §5).

    Branches are seeded by limit-cycle searches at ``n_seeds`` parameter values (boxes scaled from
    simulations at each value), continued by pseudo-arclength both ways with bifurcation detection,
    location and branch switching (:func:`workbench.verify.orbits.continuation.bifurcation_diagram`).
    The stability of the equilibrium set is checked by perturbation at ``equilibrium_points``
    parameter values. A scenario with p > 1 friction contacts is continued through its
    ``MultiLoopFlow`` (the saltation monodromy of every contact's surfaces); its equilibrium box
    has no perturbation test (``equilibrium_points`` is ignored, the diagram's notes say so).
    Returns a :class:`~workbench.verify.orbits.bifurcation.BifurcationDiagram`.
    """
    from workbench.verify.simulation.assemble import loop_factory
    from workbench.verify.orbits.continuation import bifurcation_diagram
    from workbench.verify.equilibria.sets import perturbation_stability

    sc = _as_scenario(scenario)
    quick = quick_mode() if quick is None else quick
    base = dict(overrides or {})
    if param_name not in sc.names():
        raise InputError(f"param-name: {param_name!r} is not a design or plant parameter of {sc.name} "
                         f"(design parameters: {', '.join(sorted(sc.design))})")
    (lo, hi), gains = check_range(param_name, lo, hi), gains_argument(gains, sc); check_limits(seed=seed, n_seeds=n_seeds)  # noqa: E702,E501
    sc.resolve(base | {param_name: lo}, gains=gains)
    sc.resolve(base | {param_name: hi}, gains=gains)
    factory = loop_factory(sc, param_name, base, gains=gains, contacts="any")
    multi = len(sc.plant.frictions) > 1
    n_seeds = n_seeds if n_seeds is not None else (3 if quick else 7)
    seeds = list(np.linspace(lo, hi, n_seeds + 2)[1:-1]) if n_seeds > 0 else []
    default = sc.design.get(param_name, sc.plant.params.get(param_name))
    if default is not None and lo < default < hi and param_name not in base:
        seeds.append(float(default))        # the scenario's own design point is always searched
    seeds = sorted(set(seeds) | {float(p) for p in extra_seeds if lo <= p <= hi})

    def box(p: float) -> tuple[list[float], list[float]]:
        an = analyse_loop(sc, base | {param_name: p}, gains=gains)
        return search_box([tv.trajectory for tv in an.trajectories], an.bound, an.loop.position_index)

    n_eq = equilibrium_points if equilibrium_points is not None else (3 if quick else 7)
    search_kwargs: dict[str, Any] = {"n_initial": 8 if quick else 16, "horizon": sc.t_end, "seed": seed}
    if multi:   # p contacts: the equilibrium box has no perturbation test (as in the verdict's search)
        n_eq = 0
        search_kwargs |= {"equilibria": None, "perturbation": None}

    def eq_stability(p: float) -> Any:
        return perturbation_stability(factory(p), n_points=4 if quick else 8, t_end=sc.t_end, seed=seed)

    diagram = bifurcation_diagram(
        factory, (lo, hi), param_name=param_name, seed_params=seeds, search_box=box,
        search_kwargs=search_kwargs,
        equilibrium_stability=eq_stability if n_eq > 0 else None, n_equilibrium=max(n_eq, 1),
        quiet=not progress)
    if multi:
        diagram.notes.append(f"{len(sc.plant.frictions)} friction contacts: branches continued through the "
                             "p-contact flow (MultiLoopFlow); no perturbation test of the equilibrium set")
    return diagram


def tune_parameter(scenario: str | Scenario, param_name: str, lo: float, hi: float,
                   overrides: Mapping[str, float] | None = None, *, margin: float = 0.05,
                   quick: bool | None = None, seed: int = 0, progress: bool = False) -> Any:
    """Automatic tuning (beyond the thesis): the cycle-free range inside the linear-stability range,
    and the value with a ``margin`` (fraction of the range) that minimises the steady-state bound.

    The proposal is checked by a fresh limit-cycle search (a cycle it finds seeds the next
    bifurcation diagram, at most four rounds).

    Parameters
    ----------
    scenario
        Built-in name, TOML path or :class:`~workbench.models.scenario.Scenario`.
    param_name, lo, hi
        The design (or plant) parameter and the range searched.
    overrides
        Other parameter values.
    margin
        Distance kept from the ends of the cycle-free range, as a fraction of its width.

    Returns
    -------
    tuple
        ``(result, diagram, linear)``: the :class:`~workbench.verify.orbits.continuation.TuningResult`
        (``proposed``, ``verified``, ...), the last bifurcation diagram it was read from, and the
        linear-stability intervals of ``param_name`` in ``[lo, hi]``.

    The steady-state bound along the range is the one of :func:`equilibria_of`: the position
    error over the equilibrium set for one contact, and for p > 1 friction contacts the largest
    measured-output error over the p-contact equilibrium box (the verdict's bound); the cycle
    search and the diagram are those of :func:`find_cycles` and :func:`bifurcate` for that p.

    Raises
    ------
    ValueError
        When the linear part is Hurwitz nowhere in ``[lo, hi]``.

    Examples
    --------
    >>> result, diagram, linear = tune_parameter("two-contact-stage-scenario", "comp_scale",
    ...                                          0.5, 1.5, quick=True)   # doctest: +SKIP
    """
    from workbench.verify.simulation.assemble import loop_factory
    from workbench.verify.orbits.continuation import tune

    sc = _as_scenario(scenario)
    base = dict(overrides or {})
    (lo, hi), margin = check_range(param_name, lo, hi), check_number("margin", margin, lo=0.0, hi=0.5, open_hi=True)  # noqa: E501
    linear = linear_stability_range(sc, param_name, lo, hi, base)
    if not linear:
        raise InputError(f"tune: the linear part is not Hurwitz anywhere in {param_name} ∈ [{lo}, {hi}]")
    widest = max(linear, key=lambda iv: iv[1] - iv[0])
    factory = loop_factory(sc, param_name, base, contacts="any")

    def bound(p: float) -> float:
        try:
            b = equilibria_of(factory(p))[1]
        except (ValueError, RuntimeError):
            return math.inf
        # None or nan: no set computed (status unsupported, or an empty p-contact box)
        return math.inf if b is None or math.isnan(b) else float(b)

    def check(p: float) -> dict[str, Any]:
        return find_cycles(sc, base | {param_name: p}, quick=quick, seed=seed + 1)

    # A fresh search at the proposal is the check; a cycle it finds seeds the next diagram, until
    # the proposal survives its own check (at most 4 rounds).
    extra: list[float] = []
    for _ in range(4):
        diagram = bifurcate(sc, param_name, lo, hi, base, quick=quick, seed=seed, progress=progress,
                            equilibrium_points=0, extra_seeds=tuple(extra))
        result = tune(diagram, linear_range=widest, bound_fn=bound, margin=margin, verify=check)
        if result.proposed is None or not (result.verified or {}).get("n_cycles"):
            break
        extra.append(float(result.proposed))
    return result, diagram, linear


# ------------------------------------------------------------------ what the commands take
def load(scenario: str | Scenario, params: Any = None) -> tuple[Scenario, dict[str, float]]:
    """``(scenario, overrides)``: a built-in name, a TOML file or a
    :class:`~workbench.models.scenario.Scenario`, and the ``NAME=VALUE`` items of ``params``
    (the CLI's ``--param``) as numbers, validated against the scenario before any work starts.

    Examples
    --------
    >>> sc, overrides = load("thesis-6.5-rotating-arm", ["comp_scale=0.8"])
    >>> sc.name, overrides
    ('thesis-6.5-rotating-arm', {'comp_scale': 0.8})
    """
    from workbench.models.scenario import load_scenario, parse_param_overrides

    sc = scenario if not isinstance(scenario, str) else load_scenario(scenario)
    overrides = parse_param_overrides(params)
    sc.resolve(overrides, partial=True)  # validates the names and values before any work starts
    return sc, overrides


def scenario_cache_part(scenario: str) -> list[str] | None:
    """What a scenario argument contributes to a cache key (:mod:`workbench.cache`): a built-in
    name (its file is one of the package's sources), or the path as given with the SHA-256 of
    the file's bytes; None when it is neither (no cache: the loader reports the problem)."""
    from workbench.cache import file_part
    from workbench.models.paths import builtin_scenario_paths

    if scenario in builtin_scenario_paths():   # built-in names win over files, as in load_scenario
        return ["builtin", scenario]
    part = file_part(scenario)
    return None if part is None else ["file", *part]


def describe(scenario: str, params: Any = None) -> dict[str, Any]:
    """The data of ``workbench describe`` (schema ``workbench.describe/1``, docs/cli.md): the
    scenario's plant matrices, friction law(s), sector bounds λ [6.5], design parameters,
    gains, controllability/observability and the closed loop.

    Kept in the content-keyed cache of :mod:`workbench.cache` (key: the scenario's name or
    file bytes and the ``params`` items as given), so a warm call imports no sympy.

    Examples
    --------
    >>> d = describe("thesis-6.5-rotating-arm")
    >>> d["schema"], d["structure"]
    ('workbench.describe/1', 'S5')
    """
    from workbench.cache import cached

    part = scenario_cache_part(scenario)
    if part is None:
        return _describe_data(scenario, params)
    return cached("describe", {"scenario": part, "params": list(params or [])},
                  lambda: _describe_data(scenario, params))


def _describe_data(scenario: str, params: Any = None) -> dict[str, Any]:
    sc, overrides = load(scenario, params)
    res = sc.resolve(overrides, partial=True)
    plant = sc.plant.describe(**{k: v for k, v in overrides.items() if k in sc.plant.params and k not in sc.design})
    sector = plant["sector_bound"]
    return {
        "schema": "workbench.describe/1",
        "scenario": sc.name,
        "source": sc.source,
        "description": sc.description,
        "reference": sc.reference,
        "structure": sc.structure,
        "structure_title": get_structure(sc.structure).title,
        "design": dict(res.design),
        "gains": res.gains_dict(),
        "synthesised": list(sc.synthesised_gains),
        "compensation": res.compensation.describe() if get_structure(sc.structure).compensated else None,
        "lambda": sector.get("lambda"),
        "lambda_plus": sector.get("lambda_plus"),
        "lambda_minus": sector.get("lambda_minus"),
        "plant": plant,
        "closed_loop": _closed_loop_data(sc, res),
        "initial": [{"x0": list(ic.x0), "xhat0": list(ic.xhat0)} for ic in sc.initial],
        "t_end": sc.t_end,
    }


def _closed_loop_data(sc: Scenario, res: ResolvedScenario) -> dict[str, Any]:
    """Symbolic closed loop (one contact) or the numeric p-contact loop."""
    if res.plant.contacts > 1:
        from workbench.verify.simulation.assemble_multi import scenario_loop

        if sc.synthesised_gains:       # the numeric loop needs every gain
            return {"contacts": res.plant.contacts, "pending": list(sc.synthesised_gains)}

        return {"contacts": res.plant.contacts, **scenario_loop(res).describe()}
    from workbench.verify.simulation.assemble import symbolic_closed_loop

    return symbolic_closed_loop(sc).as_dict()


def law_in_words(desc: Mapping[str, Any]) -> str:
    """A friction law's description in words (:func:`workbench.models.friction.law_in_words`)."""
    from workbench.models.friction import law_in_words as words

    return words(desc)


def plant_listing() -> list[dict[str, Any]]:
    """The library plants (:func:`workbench.models.catalog.plant_listing`)."""
    from workbench.models.catalog import plant_listing as listing

    return listing()


def scenario_listing() -> list[dict[str, Any]]:
    """The built-in scenarios (:func:`workbench.models.catalog.scenario_listing`)."""
    from workbench.models.catalog import scenario_listing as listing

    return listing()


@dataclass(frozen=True)
class SimulateSetup:
    """What a simulation of a scenario takes from it, as numbers (no sympy object): the numeric
    closed loop, its default initial state and horizon and the labels it prints. Kept in the
    content-keyed cache (:func:`simulate_setup`), so that a warm ``workbench simulate`` neither
    parses the scenario nor imports sympy."""

    name: str
    structure: str
    design: dict[str, float]
    n: int                 # plant states
    contacts: int          # friction contacts p
    loop: Any              # ClosedLoop (p ≥ 1 contacts)
    z0: Any                # closed-loop initial state of the scenario's first initial condition
    t_end: float           # the scenario's horizon [s]
    bound: float | None = None   # p > 1: the equilibrium box's bound of the outputs (a function of
    #                              the loop alone; its LP needs scipy.optimize, ≈ 0.45 s of import)


def resolve(scenario: str, params: Any = None, gains: Any = None) -> tuple[Scenario, ResolvedScenario]:
    """``(scenario, resolved scenario)`` with the ``params`` overrides and the gain-set file
    ``gains`` (its gains replace the scenario's: :func:`gains_from_gainset`)."""
    sc, overrides = load(scenario, params)
    return sc, sc.resolve(overrides, gains=None if gains is None else gains_from_gainset(gains, sc))


def _build_simulate_setup(scenario: str, params: Any, gains: Any) -> SimulateSetup:
    from workbench.verify.simulation.assemble import initial_state

    sc, res = resolve(scenario, params, gains)
    loop = scenario_closed_loop(res)
    # p > 1: the equilibrium box's bound of the outputs (a function of the loop alone)
    bound: float | None = equilibria_of(loop)[1] if res.plant.contacts > 1 else None
    return SimulateSetup(sc.name, sc.structure, dict(res.design), res.plant.n, res.plant.contacts, loop,
                         initial_state(res, 0), float(sc.t_end), bound)


def simulate_setup(scenario: str, params: Any = None, gains: Any = None) -> SimulateSetup:
    """The :class:`SimulateSetup` of a scenario from the content-keyed cache
    (:mod:`workbench.cache`; key: the scenario's name or file bytes, the ``params`` items as
    given and the bytes of the ``gains`` file); built without the cache when a file cannot be
    keyed (the real code path then reports the problem). Errors are never cached."""
    from workbench.cache import cached, file_part

    part = scenario_cache_part(scenario)
    gains_part = None if gains is None else file_part(gains)
    if part is None or (gains is not None and gains_part is None):
        return _build_simulate_setup(scenario, params, gains)
    return cached("simulate-setup", {"scenario": part, "params": list(params or []), "gains": gains_part},
                  lambda: _build_simulate_setup(scenario, params, gains))


#: the methods of :func:`simulate_scenario`
SIMULATE_METHODS = ("exact", "switch", "arctan", "sampled", "lugre")


@dataclass(frozen=True)
class SimulationResult:
    """One simulation of a scenario (:func:`simulate_scenario`): the set-up, the initial state
    ``z0``, the horizon ``t_end`` [s], the :class:`TrajectoryVerdict` (``trajectory``,
    ``oscillation``, per-contact entries), the steady-state error (the final position error;
    per output for p contacts), the equilibrium-set bound and the wall-time budget's state at
    the end. ``to_dict()`` is the JSON of ``workbench simulate`` (docs/cli.md)."""

    setup: SimulateSetup
    z0: Any
    t_end: float
    verdict: TrajectoryVerdict
    steady_state_error: Any
    bound: float | None
    budget: dict[str, Any] | None = None

    @property
    def trajectory(self) -> Any:
        return self.verdict.trajectory

    @property
    def oscillation(self) -> Any:
        return self.verdict.oscillation

    @property
    def loop(self) -> Any:
        return self.setup.loop

    @property
    def incomplete_reason(self) -> str | None:
        """Why the trajectory stops short of the horizon because the wall-time budget (or the
        simulator's own time limit) was used up: ``"wall_time: the run's budget (B s) used up at
        t = X s of the T s horizon"``; None for a run that was not cut by time."""
        tr = self.trajectory
        if str(tr.status) != "wall_time":
            return None
        from workbench.verify.budget import used_up

        reached = float(tr.t[-1]) if len(tr.t) else 0.0
        return used_up() + f"at t = {reached:.6g} s of the {float(self.t_end):g} s horizon"

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``workbench simulate`` (without the ``output``/``plot`` file names): a run
        cut by the budget has ``status`` ``incomplete`` (the trajectory's own status
        ``wall_time`` is ``trajectory_status``) and says why in ``incomplete_reason`` (None when
        the run was not cut)."""
        tr, osc, contacts = self.trajectory, self.oscillation, self.setup.contacts
        data = {
            "scenario": self.setup.name, "params": dict(self.setup.design), "x0": np.asarray(self.z0).tolist(),
            "t_end": self.t_end, "final_state": [float(x) for x in tr.final_state],
            "steady_state_error": self.steady_state_error,
            "equilibrium_bound": self.bound, "events": tr.event_counts(), "oscillating": bool(osc.oscillating),
            "oscillation_period": float(osc.period) if np.isfinite(osc.period) else None,
            "status": str(tr.status), "method": tr.method, "regularisation": tr.regularisation,
            "wall_time_s": float(tr.wall_time_s), "state_names": list(self.loop.state_names),
            "wall_time": self.budget, "trajectory_status": str(tr.status),
            "incomplete_reason": self.incomplete_reason,
        }
        if data["incomplete_reason"] is not None:
            data["status"] = "incomplete"
        if contacts > 1:   # per contact where one contact has a scalar
            data |= {k: self.verdict.entry[k] for k in ("events_per_contact", "oscillating_per_contact",
                                                        "final_outputs")}
            data["contacts"] = contacts
        return data


def check_trajectory_size(path: Any, tr: Any) -> None:
    """Refuse (InputError) a trajectory file ``path`` above the output-size limit before it is
    written (:meth:`~workbench.verify.simulation.trajectory.Trajectory.check_output_size`; any
    object with ``t`` and ``z`` arrays)."""
    from workbench.verify.simulation.trajectory import Trajectory

    Trajectory.check_output_size(tr, path)


def budget_info() -> dict[str, Any] | None:
    """The wall-time budget of the running command as the JSON outputs report it
    (:func:`workbench.verify.budget.info`: ``budget_s``, ``elapsed_s``, ``start_up_s``, ``status``
    ``wall_time`` when the work stopped early); None without a budget."""
    from workbench.verify.budget import info

    return info()


def process_started() -> float:
    """The ``time.perf_counter()`` reading at which this process started
    (:func:`workbench.verify.budget.process_started`), where a command line's budget starts."""
    from workbench.verify.budget import process_started as started

    return started()


def wall_time_budget(seconds: float | None, *, started: float | None = None) -> Any:
    """The context of a wall-time budget of ``seconds`` [s] for every simulation, search and
    continuation inside it, counted from ``started`` (a ``time.perf_counter`` value; default:
    now) (:func:`workbench.verify.budget.wall_time_budget`)."""
    from workbench.verify.budget import wall_time_budget as budget

    return budget(seconds, started=started)


def _state_vector(name: str, value: Any, n: int) -> np.ndarray:
    """``n`` finite numbers from comma-separated text or a sequence (InputError naming ``name``)."""
    if isinstance(value, str):
        try:
            vals = [float(x) for x in value.replace(" ", "").split(",") if x]
        except ValueError:
            raise InputError(f"{name}: expected {n} comma-separated numbers, got {value!r}") from None
    else:
        vals = [float(x) for x in np.ravel(np.asarray(value, dtype=float))]
    if len(vals) != n or not all(np.isfinite(vals)):
        raise InputError(f"{name}: expected {n} finite comma-separated numbers, got {value!r}")
    return np.array(vals)


def simulate_scenario(scenario: str, params: Any = None, gains: Any = None, *, t_end: float | None = None,
                      x0: Any = None, xhat0: Any = None, method: str = "exact", eta: float = 1e-5,
                      sampling: dict[str, Any] | None = None) -> SimulationResult:
    """Simulate a scenario's closed loop from one initial condition (``workbench simulate``).

    Parameters
    ----------
    scenario : str
        Built-in scenario name or TOML file.
    params : list of str, optional
        ``NAME=VALUE`` overrides of design or plant parameters.
    gains : path, optional
        Gain-set JSON replacing the scenario's gains.
    t_end : float, optional
        Horizon [s], ``0 < t_end <= 1e5`` (default: the scenario's).
    x0, xhat0 : str or sequence of float, optional
        Plant and observer initial states (comma-separated text or numbers; default: the
        scenario's first initial condition).
    method : str
        ``exact`` (Filippov events), ``switch`` or ``arctan`` (regularisations), ``sampled``
        (ZOH controller + encoder) or ``lugre`` (dynamic friction plant); p contacts:
        :data:`MULTI_METHODS`.
    eta : float
        Switch-model band [velocity units] of the regularisations.
    sampling : dict, optional
        ``method="sampled"`` only: ``{"rate": HZ, "encoder_step": ..., ...}`` (the options of
        :meth:`~workbench.verify.simulation.sampled.DiscreteCompensator.from_system`; default
        5 kHz with the laboratory encoder, SPEC §6).

    Returns
    -------
    SimulationResult
        Tolerances ``SIM_RTOL``/``SIM_ATOL``; the verdict of the trajectory against the
        equilibrium set [6.13].

    Examples
    --------
    >>> r = simulate_scenario("thesis-6.5-rotating-arm", t_end=1.0)     # doctest: +SKIP
    >>> r.to_dict()["status"]                                             # doctest: +SKIP
    'completed'
    """
    setup = simulate_setup(scenario, params, gains)
    loop, contacts, n = setup.loop, setup.contacts, setup.n
    z0 = np.array(setup.z0, dtype=float)
    if x0 is not None:
        z0[:n] = _state_vector("--x0", x0, n)
    if xhat0 is not None:
        m = len(z0) - n
        if m == 0:
            raise InputError(f"--xhat0: structure {setup.structure} has no observer")
        z0[n:] = _state_vector("--xhat0", xhat0, m)
    horizon = float(t_end if t_end is not None else setup.t_end)
    if not (horizon > 0 and horizon <= 1e5):
        raise InputError(f"--t-end: expected 0 < T <= 1e5 s, got {horizon!r}")
    if method not in SIMULATE_METHODS:
        raise InputError(f"--method: expected exact, switch, sampled, lugre or arctan, got {method!r}")
    # the sampled-data and LuGre simulators take the resolved scenario (sympy: never cached)
    res = resolve(scenario, params, gains)[1] if method in ("sampled", "lugre") else None
    if contacts > 1 and method not in MULTI_METHODS:
        raise InputError(f"--method: {method} handles one contact; for {contacts} contacts use "
                         f"{', '.join(MULTI_METHODS)}")
    kw: dict[str, Any] = {"eta": eta} if method in ("exact", "switch", "arctan") else {}
    if method == "sampled":
        kw = {"sampling": dict(sampling or {})}
    elif sampling and any(v is not None for k, v in sampling.items() if k in ("rate", "encoder_step")):
        raise InputError(f"--rate/--encoder-step: only with --method sampled, got --method {method}")
    tr = simulate_loop(res, loop, z0, horizon, method=method, rtol=SIM_RTOL, atol=SIM_ATOL, **kw)
    if contacts > 1:
        bound = setup.bound
        tv = trajectory_verdict(loop, tr, bound, horizon=horizon)
        sse: Any = list(tv.final_outputs)
    else:
        eq, bound = equilibria_of(loop)[:2]
        tv = trajectory_verdict(loop, tr, eq)
        sse = float(tv.trajectory.final_state[loop.position_index])
    return SimulationResult(setup, z0, horizon, tv, sse, bound, budget_info())


def preload(command: str) -> None:
    """Start-up of a budgeted command: import what the budgeted work of ``command`` (the CLI's
    command function name) uses and load (or, once, compile) the compiled simulator
    (:func:`workbench.verify.simulation.simulator.warm_up`). Run before the budget's deadline is
    set, so that it is never cut; the budget counts it (``wall_time.start_up_s``)."""
    from workbench.verify.simulation.simulator import warm_up

    if command != "simulate":
        # (no scipy.stats: the search's Sobol points come from workbench.cache when warm)
        import workbench.synthesis.certificate  # noqa: F401
        import workbench.verify.equilibria.sets  # noqa: F401
    if command == "synthesize_and_verify":   # it parses the scenario (sympy) and solves LMIs (cvxpy) in any case
        import cvxpy  # noqa: F401  (the LMI's modelling layer: seconds of imports, not work)

        import workbench.models.scenario  # noqa: F401

        import workbench.synthesis.kyp  # noqa: F401
    warm_up()
