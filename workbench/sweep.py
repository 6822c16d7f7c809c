"""Parameter sweeps on Dask: stability maps and robustness studies (thesis §8.2).

A sweep evaluates one analysis (``task``) at many parameter points of a scenario:

* **grid points** — the Cartesian product of ``grid = {NAME: (START, STOP, COUNT)}`` (linearly
  spaced, the first name varies slowest), e.g. the (r, alpha) plane of ``thesis-4.5-rotating-arm``;
* **uncertainty samples** — ``samples`` points drawn with a seeded :func:`numpy.random.default_rng`
  uniformly in ``nominal·(1 ± PCT)`` for every ``uncertain = {NAME: PCT}`` (relative fraction,
  0.1 = ±10 %), around the scenario's nominal value of that plant or design parameter;
* both together: every grid point is combined with the same ``samples`` draws (common random
  numbers), which gives a robustness map over the grid.

Every point gets a stable id ``"<index>-<hash>"`` (index in the sweep, 12 hex digits of the SHA-1
of the exact parameter values). ``resume=True`` identifies the points already in the output file
by their parameter values (the design point, to 12 significant digits), never by position; a
changed grid / sample set is refused with what changed, unless ``extend=True`` (CLI
``--extend``), which keeps the file's rows (re-indexed in the new sweep) and computes the new
points — provided every point of the file is a point of the new sweep.

Limits: at most ``MAX_POINTS`` points per sweep (refused before anything is allocated, the
limit named); the points are generated lazily, so the memory before the rows come back does not
grow with the grid size.

Tasks (``task=``) and what one row records:

==============  ================================================================================
``verify``      :func:`workbench.pipeline.run_verification` (certificate, limit-cycle search,
                steady-state bound; ``verdict`` pass/fail with its reasons)
``orbits``      :func:`workbench.pipeline.find_cycles` (``verdict`` = "fail" iff a cycle was found)
``synthesize``  :func:`workbench.pipeline.synthesize_gains` (``verdict`` = "pass" iff certified)
``simulate``    simulate the scenario's initial conditions only and test for sustained
                oscillation (:func:`workbench.verify.simulation.checks.detect_oscillation`) — the cheap
                screening task (and the benchmark's workload)
==============  ================================================================================

Rows (Parquet, one per point, sorted by index): ``point_id``, ``index``, the swept parameters
(float64, named as in the scenario), then :data:`RESULT_FIELDS`: ``verdict`` ("pass", "fail" or
"error"), ``n_cycles``, ``n_stable_cycles``, ``max_amplitude`` (largest cycle amplitude in the
controlled position; 0 when none), ``period`` (of that cycle), ``ss_error_bound`` (steady-state
error bound from the equilibrium set), ``final_error`` (largest |position error| at the end of the
simulated trajectories), ``certified``, ``margin`` (certificate margin: the certificate's ``margin``
if it has one, else the normalised SPR frequency margin of its ``spr_frequency`` check),
``decay_rate``, ``reasons`` (``"; "``-joined), ``error`` (one line, for a failed point) and
``wall_time_s``. A failing point is recorded, never fatal. The sweep's inputs (scenario, task,
seed, grid, uncertainty, fixed overrides, task options) are stored in the Parquet schema metadata
under ``workbench.sweep``.

Execution: ``scheduler=None`` starts a :class:`distributed.LocalCluster` (``workers`` processes,
default ``min(2, cores)``, one thread each) and closes it afterwards; ``scheduler="tcp://HOST:PORT"``
(or a :class:`distributed.Client`) submits to an existing cluster; ``scheduler="serial"`` runs in
this process without Dask (the baseline, and for debugging). Points are batched into Dask tasks:
a round trip costs ≈ 12 ms, so once the first results give the cost of a point, each task carries
≈ :data:`TARGET_TASK_S` of work (fewer near the end, so that the workers finish together);
``batch_size`` fixes the batch size instead. At most two tasks per worker are in flight.

Results are written atomically (a temp file in the same folder, then a rename) after completed
batches (throttled so that writing stays below ≈ 10 % of the run) and at the end; ``resume``
merges the rows of the existing file with the new ones. A killed run therefore keeps every point
finished before its last write.

Determinism: a point's row depends only on the scenario, the point's parameters, the task, its
options and ``seed`` (passed to the task's own search), never on the batching, the worker or the
scheduler; rows are identical between runs except :data:`TIMING_COLUMNS`.

Scripts that call :func:`sweep` with the default local cluster need the usual
``if __name__ == "__main__":`` guard (the workers are spawned processes).
"""
from __future__ import annotations

import hashlib
import importlib
import itertools
import json
import logging
import math
import os
import pathlib
import signal
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from workbench.errors import ClusterLost, SweepError, printable

if TYPE_CHECKING:
    from workbench.models.scenario import Scenario

__all__ = ["sweep", "SweepResult", "SweepError", "parse_grid", "parse_grids", "parse_uncertain",
           "parse_uncertainties", "make_points", "point_id", "read_results", "certificate_margin", "TASKS",
           "RESULT_FIELDS", "TIMING_COLUMNS", "METADATA_KEY", "TARGET_TASK_S"]

#: Parquet schema-metadata key holding the sweep's inputs (JSON).
METADATA_KEY = b"workbench.sweep"
#: Work per Dask task the automatic batching aims at [s] (round trip ≈ 12 ms).
TARGET_TASK_S = 0.5
#: Columns that differ between otherwise identical runs.
TIMING_COLUMNS: tuple[str, ...] = ("wall_time_s",)
#: Result columns after the parameters (name, Arrow type).
RESULT_FIELDS: tuple[tuple[str, pa.DataType], ...] = (
    ("verdict", pa.string()),
    ("n_cycles", pa.int64()),
    ("n_stable_cycles", pa.int64()),
    ("max_amplitude", pa.float64()),
    ("period", pa.float64()),
    ("ss_error_bound", pa.float64()),
    ("final_error", pa.float64()),
    ("certified", pa.bool_()),
    ("margin", pa.float64()),
    ("decay_rate", pa.float64()),
    ("reasons", pa.string()),
    ("error", pa.string()),
    ("wall_time_s", pa.float64()),
)
_ID_FIELDS: tuple[tuple[str, pa.DataType], ...] = (("point_id", pa.string()), ("index", pa.int64()))
_RESERVED = {n for n, _ in _ID_FIELDS} | {n for n, _ in RESULT_FIELDS}
_VERDICTS = ("pass", "fail", "error")
_SCHEMA_VERSION = "workbench.sweep/1"


# ====================================================================================== parsing
def _number(text: str, what: str, item: str, opt: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"{opt} {item!r}: {what} {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise SweepError(f"{opt} {item!r}: {what} {text.strip()!r} is not finite")
    return value


def _name(text: str, item: str, opt: str, form: str) -> str:
    name = text.strip()
    if not name:
        raise SweepError(f"{opt} {item!r}: expected {form} (the name is empty)")
    from workbench.models.expressions import ExpressionError, check_name

    try:
        return check_name(name, f"{opt} {item!r}")   # ASCII identifiers only, naming the character
    except ExpressionError as exc:
        raise SweepError(str(exc).replace("is not a valid name", "is not a parameter name")) from None


def parse_grid(item: str) -> tuple[str, tuple[float, float, int]]:
    """Parse one ``--grid NAME=START:STOP:COUNT`` item.

    Parameters
    ----------
    item
        e.g. ``"Kd=0.05:0.6:12"`` (``COUNT`` linearly spaced values from START to STOP inclusive).

    Returns
    -------
    (name, (start, stop, count))

    Raises
    ------
    SweepError
        One line naming the item, e.g. ``--grid 'Kd=0:1': expected NAME=START:STOP:COUNT``.
    """
    form = "NAME=START:STOP:COUNT"
    if not isinstance(item, str) or "=" not in item:
        raise SweepError(f"--grid {item!r}: expected {form}")
    key, _, spec = item.partition("=")
    name = _name(key, item, "--grid", form)
    parts = spec.split(":")
    if len(parts) != 3:
        raise SweepError(f"--grid {item!r}: expected {form} (got {len(parts)} field(s) after '=')")
    start = _number(parts[0], "START", item, "--grid")
    stop = _number(parts[1], "STOP", item, "--grid")
    try:
        count = int(parts[2].strip())
    except ValueError:
        raise SweepError(f"--grid {item!r}: COUNT {parts[2].strip()!r} is not a whole number") from None
    if count < 1:
        raise SweepError(f"--grid {item!r}: COUNT must be at least 1, got {count}")
    if count == 1 and start != stop:
        raise SweepError(f"--grid {item!r}: COUNT 1 needs START = STOP")
    return name, (start, stop, count)


def parse_uncertain(item: str) -> tuple[str, float]:
    """Parse one ``--uncertain NAME=±PCT`` item (also ``NAME=PCT``, ``NAME=+-PCT``, ``NAME=PCT%``).

    Returns
    -------
    (name, fraction)
        ``fraction = PCT / 100`` (the relative half-width of the uniform range).

    Raises
    ------
    SweepError
        One line naming the item; PCT must satisfy 0 ≤ PCT < 100.
    """
    form = "NAME=±PCT"
    if not isinstance(item, str) or "=" not in item:
        raise SweepError(f"--uncertain {item!r}: expected {form}")
    key, _, spec = item.partition("=")
    name = _name(key, item, "--uncertain", form)
    text = spec.strip()
    for prefix in ("±", "+/-", "+-"):
        if text.startswith(prefix):
            text = text[len(prefix):].strip()
            break
    if text.endswith("%"):
        text = text[:-1].strip()
    if not text:
        raise SweepError(f"--uncertain {item!r}: expected {form} (no percentage given)")
    pct = _number(text, "PCT", item, "--uncertain")
    if not 0.0 <= pct < 100.0:
        raise SweepError(f"--uncertain {item!r}: PCT must be in [0, 100), got {pct:g}")
    return name, pct / 100.0


def parse_grids(items: Iterable[str] | None) -> dict[str, tuple[float, float, int]]:
    """Parse repeated ``--grid`` items into the ``grid`` argument of :func:`sweep` (no duplicates)."""
    out: dict[str, tuple[float, float, int]] = {}
    for item in items or []:
        name, spec = parse_grid(item)
        if name in out:
            raise SweepError(f"--grid {item!r}: {name} is given twice")
        out[name] = spec
    return out


def parse_uncertainties(items: Iterable[str] | None) -> dict[str, float]:
    """Parse repeated ``--uncertain`` items into the ``uncertain`` argument of :func:`sweep`."""
    out: dict[str, float] = {}
    for item in items or []:
        name, frac = parse_uncertain(item)
        if name in out:
            raise SweepError(f"--uncertain {item!r}: {name} is given twice")
        out[name] = frac
    return out


# ====================================================================================== points
def _point_hash(params: Mapping[str, float]) -> str:
    text = json.dumps({k: float(v).hex() for k, v in sorted(params.items())}, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:12]


#: largest number of points of one sweep (grid points × samples); README "Reliability"
MAX_POINTS = 1_000_000


def design_key(params: Mapping[str, float]) -> tuple:
    """The design point of a row: names and values to 12 significant digits (the same point of
    two grids, e.g. 0.25 of linspace(0.1, 0.4, 3) and of linspace(0.1, 0.4, 5), may differ in the
    last bit)."""
    return tuple(sorted((k, f"{float(v):.12g}") for k, v in params.items()))


def point_id(index: int, params: Mapping[str, float]) -> str:
    """The stable id of a point: ``"<index>-<12 hex digits of the parameters' hash>"``."""
    return f"{int(index)}-{_point_hash(params)}"


def _nominal(scenario: "Scenario", name: str, fixed: Mapping[str, float]) -> float:
    if name in fixed:
        return float(fixed[name])
    if name in scenario.design:
        return float(scenario.design[name])
    return float(scenario.plant.params[name])


def _check_names(scenario: "Scenario", names: Iterable[str], what: str) -> None:
    known = scenario.names()
    for name in names:
        if name not in known:
            raise SweepError(
                f"{what}: unknown parameter {name!r} for scenario {scenario.name} (design: "
                f"{', '.join(sorted(scenario.design)) or 'none'}; plant: {', '.join(sorted(scenario.plant.params))})")
        if name in _RESERVED:
            raise SweepError(f"{what}: parameter name {name!r} clashes with a result column")


def make_points(scenario: "str | Scenario", *, grid: Mapping[str, tuple[float, float, int]] | None = None,
                samples: int = 0, uncertain: Mapping[str, float] | None = None, seed: int = 0,
                fixed: Mapping[str, float] | None = None) -> list[dict[str, float]]:
    """The parameter points of a sweep, in sweep order (see the module docstring).

    Parameters
    ----------
    scenario
        Scenario or built-in name / TOML path (the nominal values of ``uncertain`` come from it,
        or from ``fixed`` where given there).
    grid, samples, uncertain, seed, fixed
        As for :func:`sweep`.

    Returns
    -------
    list of dict
        One ``{name: value}`` per point: the grid names in their order, then the uncertain
        names sorted. A sweep with neither grid nor samples has one point, ``{}`` (the nominal).

    Raises
    ------
    SweepError
        Unknown names, a name both gridded and uncertain or fixed, samples without ``uncertain``
        (or the reverse), a relative range around a zero nominal value.
    """
    return list(iter_points(scenario, grid=grid, samples=samples, uncertain=uncertain, seed=seed, fixed=fixed))


def _check_point_spec(sc: "Scenario", grid: Mapping[str, Any], samples: Any, uncertain: Mapping[str, Any],
                      fixed: Mapping[str, Any]) -> None:
    _check_names(sc, grid, "grid")
    _check_names(sc, uncertain, "uncertain")
    _check_names(sc, fixed, "fixed")
    for name in grid:
        if name in uncertain:
            raise SweepError(f"grid: {name} is both gridded and uncertain")
        if name in fixed:
            raise SweepError(f"grid: {name} is both gridded and fixed")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise SweepError(f"samples: expected a whole number ≥ 0, got {samples!r}")
    if samples and not uncertain:
        raise SweepError("samples: random samples need at least one --uncertain NAME=±PCT")
    if uncertain and not samples:
        raise SweepError("uncertain: give the number of random samples (--samples N)")


def count_points(grid: Mapping[str, tuple[float, float, int]] | None, samples: int) -> int:
    """Number of points of a sweep (grid points × max(1, samples)), checked against
    ``MAX_POINTS`` before anything is allocated."""
    n = max(1, int(samples))
    for name, spec in dict(grid or {}).items():
        try:
            count = int(spec[2])
        except (TypeError, ValueError, IndexError):
            raise SweepError(f"grid: {name} needs (START, STOP, COUNT), got {spec!r}") from None
        n *= max(count, 0)
    if n > MAX_POINTS:
        raise SweepError(f"grid: {n} points (grid × samples) is above the limit of {MAX_POINTS:,} points per "
                         f"sweep; split the sweep or use fewer values")
    return n


def iter_points(scenario: "str | Scenario", *, grid: Mapping[str, tuple[float, float, int]] | None = None,
                samples: int = 0, uncertain: Mapping[str, float] | None = None, seed: int = 0,
                fixed: Mapping[str, float] | None = None) -> Iterator[dict[str, float]]:
    """:func:`make_points` as an iterator (the points of a large grid are never all in memory);
    every check runs when it is called, before the first point."""
    sc = _as_scenario(scenario)
    grid = dict(grid or {})
    uncertain = dict(uncertain or {})
    fixed = dict(fixed or {})
    _check_point_spec(sc, grid, samples, uncertain, fixed)
    count_points(grid, samples)
    axes: list[tuple[str, np.ndarray]] = []
    for name, spec in grid.items():
        try:
            start, stop, count = spec
            start, stop, count = float(start), float(stop), int(count)
        except (TypeError, ValueError):
            raise SweepError(f"grid: {name} needs (START, STOP, COUNT), got {spec!r}") from None
        if count < 1 or not (math.isfinite(start) and math.isfinite(stop)):
            raise SweepError(f"grid: {name} needs finite START, STOP and COUNT ≥ 1, got {spec!r}")
        axes.append((name, np.linspace(start, stop, count)))
    draws: list[dict[str, float]] = [{}]
    if samples:
        names = sorted(uncertain)
        nominal = {}
        for name in names:
            frac = float(uncertain[name])
            if not (math.isfinite(frac) and 0.0 <= frac < 1.0):
                raise SweepError(f"uncertain: {name} needs a relative half-width in [0, 1), got {uncertain[name]!r}")
            nominal[name] = _nominal(sc, name, fixed)
            if nominal[name] == 0.0 and frac > 0.0:
                raise SweepError(f"uncertain: {name} has nominal value 0, a relative ± range around it is empty")
        rng = np.random.default_rng(seed)
        u = rng.uniform(-1.0, 1.0, size=(int(samples), len(names)))
        draws = [{name: float(nominal[name] * (1.0 + float(uncertain[name]) * u[i, j]))
                  for j, name in enumerate(names)} for i in range(int(samples))]
    return _points(axes, draws)


def _points(axes: Sequence[tuple[str, np.ndarray]], draws: Sequence[dict[str, float]]) -> Iterator[dict[str, float]]:
    for combo in itertools.product(*[vals for _, vals in axes]):
        base = {name: float(v) for (name, _), v in zip(axes, combo)}
        for d in draws:
            yield base | d


# ====================================================================================== tasks
def _as_scenario(scenario: "str | Scenario") -> "Scenario":
    from workbench.models.scenario import ScenarioError, as_scenario

    try:
        return as_scenario(scenario)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None


def _float_or_none(x: Any) -> float | None:
    if x is None:
        return None
    if isinstance(x, str):
        low = x.strip().lower()
        if low in ("inf", "+inf", "infinity"):
            return math.inf
        if low == "-inf":
            return -math.inf
        try:
            return float(low)
        except ValueError:
            return None
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def certificate_margin(cert: Mapping[str, Any] | None) -> float | None:
    """The certificate margin recorded in a sweep row (see the module docstring)."""
    if not cert:
        return None
    if cert.get("margin") is not None:
        return _float_or_none(cert["margin"])
    checks = cert.get("checks")
    if isinstance(checks, Mapping):
        spr = checks.get("spr_frequency")
        if isinstance(spr, Mapping):
            return _float_or_none(spr.get("margin", spr.get("value")))
    return None


def _cycle_fields(cycles: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    cycles = list(cycles or [])
    if not cycles:
        return {"n_cycles": 0, "n_stable_cycles": 0, "max_amplitude": 0.0, "period": None}
    big = max(cycles, key=lambda c: float(c.get("amplitude", 0.0) or 0.0))
    return {"n_cycles": len(cycles), "n_stable_cycles": sum(1 for c in cycles if c.get("stable")),
            "max_amplitude": _float_or_none(big.get("amplitude")), "period": _float_or_none(big.get("period"))}


def _cert_fields(cert: Mapping[str, Any] | None) -> dict[str, Any]:
    if not cert:
        return {"certified": None, "margin": None, "decay_rate": None}
    passed = cert.get("passed")
    return {"certified": None if passed is None else bool(passed), "margin": certificate_margin(cert),
            "decay_rate": _float_or_none(cert.get("decay_rate"))}


def _task_verify(scenario: "Scenario", overrides: Mapping[str, float], *, seed: int, quick: bool,
                 **options: Any) -> dict[str, Any]:
    """``verify``: :func:`workbench.pipeline.run_verification` (options: ``t_end``, ``n_search``)."""
    from workbench.pipeline import run_verification

    d = run_verification(scenario, dict(overrides), quick=quick, seed=seed, progress=False, **options).to_dict()
    finals = [abs(float(t["final_error"])) for t in d.get("trajectories", []) if t.get("final_error") is not None]
    return {"verdict": d["verdict"], **_cycle_fields(d.get("cycles", [])),
            "ss_error_bound": _float_or_none(d.get("steady_state_error_bound")),
            "final_error": max(finals) if finals else None, **_cert_fields(d.get("certificate")),
            "reasons": list(d.get("reasons", []))}


def _task_orbits(scenario: "Scenario", overrides: Mapping[str, float], *, seed: int, quick: bool,
                 **options: Any) -> dict[str, Any]:
    """``orbits``: :func:`workbench.pipeline.find_cycles` (option: ``n_search``)."""
    from workbench.pipeline import find_cycles

    d = find_cycles(scenario, dict(overrides), quick=quick, seed=seed, **options)
    cyc = _cycle_fields(d.get("cycles", []))
    reasons = [f"limit cycle: period {c['period']:.4g} s, amplitude {c['amplitude']:.4g}, "
               f"{'stable' if c.get('stable') else 'unstable'}" for c in d.get("cycles", [])]
    reasons += [f"search failure: {f}" for f in d.get("failures", [])[:3]]
    return {"verdict": "fail" if cyc["n_cycles"] else "pass", **cyc,
            "ss_error_bound": _float_or_none(d.get("steady_state_error_bound")), "reasons": reasons}


def _task_synthesize(scenario: "Scenario", overrides: Mapping[str, float], *, seed: int, quick: bool,
                     **options: Any) -> dict[str, Any]:
    """``synthesize``: :func:`workbench.pipeline.synthesize_gains` (options: ``objective``, ``decay``,
    ``robust_pct``, ``controller``). An infeasible or refused design is a "fail", bad input an error."""
    from workbench.pipeline import synthesize_gains
    from workbench.synthesis.errors import SynthesisError

    try:
        d = synthesize_gains(scenario, dict(overrides), **options)
    except SynthesisError as exc:
        if getattr(exc, "kind", None) == "input":
            raise
        return {"verdict": "fail", "certified": False, "reasons": [str(exc).splitlines()[0] if str(exc) else
                                                                   type(exc).__name__]}
    cert = d.get("certificate")
    fields = _cert_fields(cert if isinstance(cert, Mapping) else None)
    ok = d.get("status") == "certified" and fields["certified"] is not False
    reasons = [] if ok else [f"synthesis status {d.get('status')!r}"]
    if fields["decay_rate"] is None:
        fields["decay_rate"] = _float_or_none(d.get("decay_rate"))
    return {"verdict": "pass" if ok else "fail", **fields, "reasons": reasons}


def _task_simulate(scenario: "Scenario", overrides: Mapping[str, float], *, seed: int, quick: bool,
                   t_end: float | None = None, method: str = "exact", rtol: float = 1e-10,
                   atol: float = 1e-12) -> dict[str, Any]:
    """``simulate``: the scenario's initial conditions only (no search, no certificate), through
    the one analysis path :func:`workbench.pipeline.analyse_loop`.

    ``n_cycles`` counts the trajectories that end in sustained oscillation (each is an attracting
    cycle reached; two may be the same cycle), ``max_amplitude`` is the largest oscillation
    amplitude of the controlled position. Pass iff every trajectory passes the one rest/bound rule
    (:func:`workbench.pipeline.trajectory_verdict`: completed, not oscillating, at rest inside the
    equilibrium set when it is known)."""
    from workbench.pipeline import analyse_loop

    an = analyse_loop(scenario, dict(overrides), horizon=t_end, method=method, rtol=rtol, atol=atol)
    bound = an.bound
    reasons = list(an.reasons)
    n_osc, amp, period, final = 0, 0.0, None, 0.0
    for tv in an.trajectories:
        final = max(final, abs(tv.final_error))
        if tv.oscillation.oscillating:
            n_osc += 1
            a = float(tv.oscillation.position_amplitude)
            if a > amp or period is None:
                amp, period = a, float(tv.oscillation.period)
    return {"verdict": "fail" if reasons else "pass", "n_cycles": n_osc, "n_stable_cycles": n_osc,
            "max_amplitude": amp, "period": period, "ss_error_bound": bound, "final_error": final,
            "reasons": reasons}


#: Task name → adapter ``fn(scenario, overrides, *, seed, quick, **options) -> dict``.
TASKS: dict[str, Callable[..., dict[str, Any]]] = {
    "verify": _task_verify, "orbits": _task_orbits, "synthesize": _task_synthesize, "simulate": _task_simulate,
}
_TASK_OPTIONS = {"verify": {"t_end", "n_search"}, "orbits": {"n_search"},
                 "synthesize": {"objective", "decay", "robust_pct", "controller"},
                 "simulate": {"t_end", "method", "rtol", "atol"}}


# ====================================================================================== workers
_SCENARIO_CACHE: dict[tuple[str, str], Any] = {}


def _scenario_spec(sc: "Scenario", given: Any) -> tuple:
    """How a worker rebuilds the scenario: built-in name, TOML text (the file may not exist on a
    remote worker), or the pickled object (cloudpickle: Scenario holds mapping proxies)."""
    if isinstance(given, (str, os.PathLike)):
        text = os.fspath(given)
        from workbench.models.scenario import builtin_scenarios

        if text in builtin_scenarios():
            return ("builtin", text)
        path = pathlib.Path(text)
        data = path.read_text(encoding="utf-8")
        return ("toml", hashlib.sha1(data.encode()).hexdigest(), data, str(path))
    import cloudpickle

    blob = cloudpickle.dumps(sc)
    return ("pickle", hashlib.sha1(blob).hexdigest(), blob)


def _scenario_from_spec(spec: tuple) -> "Scenario":
    key = (spec[0], spec[1])
    sc = _SCENARIO_CACHE.get(key)
    if sc is None:
        if spec[0] == "builtin":
            from workbench.models.scenario import get_scenario

            sc = get_scenario(spec[1])
        elif spec[0] == "toml":
            import tomllib

            from workbench.models.scenario import parse_scenario

            sc = parse_scenario(tomllib.loads(spec[2]), source=spec[3])
        else:
            import cloudpickle

            sc = cloudpickle.loads(spec[2])
        if len(_SCENARIO_CACHE) > 16:
            _SCENARIO_CACHE.clear()
        _SCENARIO_CACHE[key] = sc
    return sc


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    first = text.splitlines()[0] if text else ""
    msg = f"{type(exc).__name__}: {first}" if first else type(exc).__name__
    return msg[:500]


def _clean(value: Any, kind: pa.DataType) -> Any:
    if value is None:
        return None
    if pa.types.is_string(kind):
        if isinstance(value, (list, tuple)):
            value = "; ".join(str(v) for v in value)
        value = str(value)
        return value or None
    if pa.types.is_boolean(kind):
        return bool(value)
    if pa.types.is_integer(kind):
        return int(value)
    return _float_or_none(value)


def _error_row(message: str) -> dict[str, Any]:
    row: dict[str, Any] = {name: None for name, _ in RESULT_FIELDS}
    row["verdict"] = "error"
    row["error"] = message
    return row


def _result_row(result: Any) -> dict[str, Any]:
    if not isinstance(result, Mapping):
        raise TypeError(f"task returned {type(result).__name__}, expected a dict")
    verdict = result.get("verdict")
    if verdict not in ("pass", "fail"):
        raise ValueError(f"task returned verdict {verdict!r}, expected 'pass' or 'fail'")
    row = {name: _clean(result.get(name), kind) for name, kind in RESULT_FIELDS}
    row["error"] = None
    return row


def _run_point(sc: "Scenario", fn: Callable[..., dict[str, Any]], params: Mapping[str, float],
               fixed: Mapping[str, float], seed: int, quick: bool, options: Mapping[str, Any]) -> dict[str, Any]:
    import warnings

    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():   # a point's overflow shows in its row, not as stderr lines
            warnings.simplefilter("ignore", RuntimeWarning)
            row = _result_row(fn(sc, dict(fixed) | dict(params), seed=seed, quick=quick, **options))
    except Exception as exc:  # a failing point is recorded, never fatal
        row = _error_row(_one_line(exc))
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _run_batch(spec: tuple, task: str, task_fn: Callable[..., dict[str, Any]] | None,
               batch: Sequence[tuple[int, str, dict[str, float]]], fixed: Mapping[str, float], seed: int,
               quick: bool, options: Mapping[str, Any]) -> list[tuple[int, str, dict[str, float], dict[str, Any]]]:
    """Run one batch of points (this is the Dask task): ``[(index, id, params, result row)]``."""
    try:
        sc = _scenario_from_spec(spec)
    except Exception as exc:
        msg = f"scenario could not be loaded on the worker: {_one_line(exc)}"
        return [(i, pid, p, _error_row(msg) | {"wall_time_s": 0.0}) for i, pid, p in batch]
    fn = task_fn if task_fn is not None else TASKS[task]
    return [(i, pid, p, _run_point(sc, fn, p, fixed, seed, quick, options)) for i, pid, p in batch]


_WARM_MODULES = {
    "verify": ("workbench.pipeline", "workbench.verify.simulation.checks", "workbench.verify.equilibria.sets",
               "workbench.verify.orbits.search", "workbench.verify.orbits.shooting", "workbench.synthesis.kyp", "scipy.stats"),
    "orbits": ("workbench.pipeline", "workbench.verify.equilibria.sets", "workbench.verify.orbits.search",
               "workbench.verify.orbits.shooting", "scipy.stats"),
    "synthesize": ("workbench.pipeline", "workbench.synthesis.kyp", "workbench.synthesis.gainset"),
    "simulate": ("workbench.verify.simulation.checks", "workbench.verify.equilibria.sets"),
}


def _warm_up(spec: tuple, task: str) -> float:
    """Load the scenario, import the task's modules and load the compiled simulator in this process
    (so that the first point of a worker does not pay for it); returns the seconds spent."""
    t0 = time.perf_counter()
    sc = _scenario_from_spec(spec)
    for name in _WARM_MODULES.get(task, ()):
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    if task in ("verify", "orbits", "simulate"):
        try:
            from workbench.verify.simulation.assemble import closed_loop, initial_state
            from workbench.verify.simulation.simulator import warm_up

            res = sc.resolve()
            loop = closed_loop(res)
            warm_up(loop, initial_state(res, 0), 1e-3)
            from workbench.verify.equilibria.sets import compute_equilibria

            compute_equilibria(loop)
        except Exception:  # the sweep itself reports what goes wrong
            pass
    return time.perf_counter() - t0


# ====================================================================================== storage
def _schema(params: Sequence[str], metadata: Mapping[str, Any]) -> pa.Schema:
    fields = [pa.field(n, t) for n, t in _ID_FIELDS] + [pa.field(p, pa.float64()) for p in params]
    fields += [pa.field(n, t) for n, t in RESULT_FIELDS]
    return pa.schema(fields, metadata={METADATA_KEY: json.dumps(dict(metadata), default=str).encode()})


def read_results(path: str | os.PathLike[str]) -> tuple[pa.Table, dict[str, Any]]:
    """Read a sweep's Parquet file: ``(table, sweep metadata)`` (metadata ``{}`` if absent)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise SweepError(f"results: {str(path)!r} does not exist")
    try:
        table = pq.read_table(path)
        meta = (table.schema.metadata or {}).get(METADATA_KEY)
        table.validate(full=True)   # corrupt data pages and invalid UTF-8 are found here, by name
        for col in table.columns:   # ... or here (strings are decoded lazily otherwise)
            if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
                col.to_pylist()
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise SweepError(f"results: {str(path)!r} is not a readable Parquet file ({_one_line(exc)})") from None
    try:
        info = json.loads(meta) if meta else {}
    except ValueError:
        info = {}
    return table, info


def _temp_of(path: pathlib.Path, pid: int) -> pathlib.Path:
    """The temp file a sweep of process ``pid`` writes ``path`` through (same folder, hidden)."""
    return path.with_name(f".{path.name}.{pid}.tmp")


def _remove_stale_temps(path: pathlib.Path) -> list[pathlib.Path]:
    """Remove the temp files of ``path`` left by sweeps whose process is gone (killed by SIGKILL
    or the machine's end: no handler ran); a temp file of a live process is kept. Only names of
    :func:`_temp_of`'s pattern are touched. Returns the files removed."""
    import re

    from workbench.io import process_gone

    pattern = re.compile(re.escape(f".{path.name}.") + r"([0-9]+)\.tmp")
    removed = []
    try:
        entries = list(path.parent.iterdir()) if path.parent.is_dir() else []
    except OSError:
        return removed
    for entry in entries:
        m = pattern.fullmatch(entry.name)
        if m is None or not process_gone(int(m.group(1))):
            continue                     # running (or not ours to judge: see process_gone)
        try:
            if entry.is_file() and not entry.is_symlink():
                entry.unlink()
                removed.append(entry)
        except OSError:
            pass
    return removed


class _Store:
    """Rows collected so far (old file rows + new rows), written atomically: each flush writes a
    temp file and renames it over the file with SIGINT/SIGTERM/SIGHUP held
    (:func:`workbench.io.signals_held`), so a signal at any point leaves the previous file or the
    new one and no temp file; temp files of killed earlier sweeps of the same file are removed
    when the store opens."""

    def __init__(self, path: pathlib.Path | None, schema: pa.Schema, old: pa.Table | None,
                 min_interval_s: float | None) -> None:
        if path is not None:
            _remove_stale_temps(path)
        self.path = path
        self.schema = schema
        self.old = old
        self.chunks: list[pa.Table] = []
        self.pending: list[dict[str, Any]] = []
        self.dirty = False
        self.last_write = -math.inf
        self.write_cost = 0.0
        self.min_interval_s = min_interval_s
        self.n_writes = 0

    def add(self, rows: Iterable[dict[str, Any]]) -> None:
        self.pending.extend(rows)
        self.dirty = True

    def new_rows(self) -> pa.Table:
        """The rows computed in this run (no file rows)."""
        if self.pending:
            self.chunks.append(pa.Table.from_pylist(self.pending, schema=self.schema))
            self.pending = []
        if len(self.chunks) > 1:
            self.chunks = [pa.concat_tables(self.chunks)]
        return self.chunks[0] if self.chunks else self.schema.empty_table()

    def table(self) -> pa.Table:
        """File rows (when resuming) and new rows, sorted by index."""
        new = self.new_rows()
        table = pa.concat_tables([self.old, new]) if self.old is not None and self.old.num_rows else new
        return table.sort_by([("index", "ascending"), ("point_id", "ascending")]).replace_schema_metadata(
            self.schema.metadata)

    def maybe_flush(self) -> None:
        if self.path is None or not self.dirty:
            return
        interval = self.min_interval_s if self.min_interval_s is not None else max(0.25, 10.0 * self.write_cost)
        if time.perf_counter() - self.last_write >= interval:
            self.flush()

    def flush(self) -> None:
        if self.path is None or not self.dirty:
            return
        t0 = time.perf_counter()
        table = self.table()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _temp_of(self.path, os.getpid())
        from workbench.io import _test_pause, signals_held

        with signals_held():     # a signal is delivered after the rename (or the clean-up)
            try:
                try:
                    pq.write_table(table, tmp)
                    _test_pause("sweep-flush")
                    os.replace(tmp, self.path)
                except OSError as exc:   # name the user's path, never the temp file
                    from workbench.errors import OutputError

                    why = (getattr(exc, "strerror", None) or str(exc)).replace(str(tmp), str(self.path))
                    raise OutputError(f"{self.path}: cannot write ({why})") from None
            except BaseException:
                try:
                    tmp.unlink()
                except OSError:
                    pass
                raise
            self.dirty = False
        self.n_writes += 1
        self.last_write = time.perf_counter()
        self.write_cost = self.last_write - t0


class _Todo:
    """The points still to compute: an iterator with a known length (a deque's interface)."""

    def __init__(self, it: Iterator[tuple], n: int) -> None:
        self._it, self._n = it, int(n)

    def __len__(self) -> int:
        return self._n

    def __bool__(self) -> bool:
        return self._n > 0

    def __iter__(self) -> "_Todo":
        return self

    def __next__(self) -> tuple:
        item = next(self._it)
        self._n -= 1
        return item

    popleft = __next__


def _reindex_resumed(old: pa.Table, params: Sequence[str], points: Iterator[dict[str, float]],
                     path: pathlib.Path, extend: bool) -> tuple[pa.Table, set[int], dict[str, Any]]:
    """Match the file's rows to this sweep's points by design point; give them this sweep's
    index and id. Returns the matched rows, the indices of the points they cover (every other
    point is computed) and what was found (``note``: one line for the user).

    A design point the sweep holds several times (e.g. ``k=90:90:6``) is matched as often as
    the sweep holds it: each file row covers one of those points, in index order. A file row
    beyond that (the same point stored twice) is dropped, one kept, and the note says so. Every
    file row must be a point of this sweep (a changed grid that drops points is refused)."""
    cols = {k: old.column(k).to_pylist() for k in params}
    old_index = old.column("index").to_pylist()
    keys = [design_key({k: cols[k][r] for k in params}) for r in range(old.num_rows)]
    rows_of: dict[tuple, list[int]] = {}
    for r in sorted(range(old.num_rows), key=lambda r: (old_index[r] if old_index[r] is not None else 0, r)):
        rows_of.setdefault(keys[r], []).append(r)
    index = [0] * old.num_rows
    ids = [""] * old.num_rows
    by_id = {pid: r for r, pid in enumerate(old.column("point_id").to_pylist())}
    done: set[int] = set()
    seen: set[tuple] = set()
    rest: list[tuple[int, str, tuple]] = []     # points not matched by their id
    n_points = 0
    for i, p in enumerate(points):    # first the rows of the same point id (index and values)
        n_points += 1
        key, pid = design_key(p), point_id(i, p)
        seen.add(key)
        r = by_id.get(pid)
        if r is not None and keys[r] == key and not ids[r]:
            index[r], ids[r] = i, pid
            done.add(i)
        else:
            rest.append((i, pid, key))
    for key in rows_of:
        rows_of[key] = [r for r in rows_of[key] if not ids[r]]
    for i, pid, key in rest:          # then by design point (a grid extended or reordered)
        free = rows_of.get(key)
        if free:
            r = free.pop(0)
            index[r], ids[r] = i, pid
            done.add(i)
    unmatched = [r for r in range(old.num_rows) if not ids[r]]
    foreign = [r for r in unmatched if keys[r] not in seen]
    if foreign:
        missing = keys[foreign[0]]
        raise SweepError(f"resume: {len(foreign)} of the {old.num_rows} points in {str(path)!r} are not "
                         f"points of this sweep (e.g. {', '.join(f'{k}={v}' for k, v in missing)})"
                         + ("" if extend else "; the grid changed")
                         + ": use a new output file (--extend only adds points to a file's grid)")
    keep = [r for r in range(old.num_rows) if ids[r]]
    old = old.set_column(old.schema.get_field_index("point_id"), "point_id", pa.array(ids, pa.string()))
    old = old.set_column(old.schema.get_field_index("index"), "index", pa.array(index, pa.int64()))
    if unmatched:
        old = old.take(pa.array(keep, pa.int64()))
    note = (f"resume: {str(path)!r} holds {len(done)} of the {n_points} points of this sweep; "
            f"computing the other {n_points - len(done)}")
    if unmatched:
        note += (f"; {len(unmatched)} row(s) repeat a point already in the file (e.g. "
                 f"{', '.join(f'{k}={v}' for k, v in keys[unmatched[0]])}): one kept, the repeats dropped")
    found = {"rows_in_file": int(len(keys)), "points_found": len(done), "points_to_compute": n_points - len(done),
             "duplicates_dropped": len(unmatched), "note": note}
    return old, done, found


def _load_for_resume(path: pathlib.Path, schema: pa.Schema, meta: Mapping[str, Any],
                     extend: bool = False) -> pa.Table | None:
    if not path.exists():
        return None
    table, info = read_results(path)
    if info.get("schema") != _SCHEMA_VERSION:
        raise SweepError(f"resume: {str(path)!r} was not written by workbench sweep")
    for key in ("scenario", "task", "seed", "quick", "fixed", "options", "gains"):
        if info.get(key) != meta.get(key):
            raise SweepError(f"resume: {str(path)!r} was written with {key} = {info.get(key)!r}, this sweep has "
                             f"{meta.get(key)!r} (use a new output file or drop --resume)")
    if list(info.get("params", [])) != list(meta["params"]):
        raise SweepError(f"resume: {str(path)!r} sweeps {info.get('params')!r}, this sweep sweeps "
                         f"{list(meta['params'])!r}")
    changed = [k for k in ("grid", "samples", "uncertain") if info.get(k) != meta.get(k)]
    if changed and not extend:
        what = "; ".join(f"{k} {_fmt_spec(info.get(k))} in the file, {_fmt_spec(meta.get(k))} now" for k in changed)
        raise SweepError(f"resume: {str(path)!r} was written for another set of points ({what}); use --extend to "
                         f"keep its rows and add this sweep's new points, or a new output file")
    missing = [n for n in schema.names if n not in table.column_names]
    if missing:
        raise SweepError(f"resume: {str(path)!r} lacks column {missing[0]!r}")
    return table.select(schema.names).cast(schema)


# ====================================================================================== result
@dataclass
class SweepResult:
    """The rows of a sweep (a :class:`pyarrow.Table`) and how they were computed.

    Attributes
    ----------
    table
        One row per point (file rows included when resumed), sorted by ``index``.
    path
        The Parquet file written, or ``None``.
    params
        The swept parameter columns.
    info
        Scenario, task, seed, scheduler, workers, points (total / computed / skipped / errors),
        tasks and batch sizes, ``startup_s`` (cluster start and worker warm-up), ``compute_s``
        (first submission to last result), ``overhead_per_task_s`` (estimate: worker time not
        spent in points, per task), file writes.
    """

    table: pa.Table
    path: pathlib.Path | None
    params: tuple[str, ...]
    info: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return self.table.num_rows

    @property
    def columns(self) -> list[str]:
        return list(self.table.column_names)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.column(name)

    def column(self, name: str) -> np.ndarray:
        """A column as a NumPy array (nulls → NaN for numbers, ``None`` for text)."""
        if name not in self.table.column_names:
            raise KeyError(f"no column {name!r} (columns: {', '.join(self.table.column_names)})")
        col = self.table.column(name)
        if pa.types.is_floating(col.type) or pa.types.is_integer(col.type):
            return np.array([np.nan if v is None else v for v in col.to_pylist()], dtype=float) \
                if col.null_count else col.to_numpy()
        return np.array(col.to_pylist(), dtype=object)

    def to_pylist(self) -> list[dict[str, Any]]:
        return self.table.to_pylist()

    def to_pydict(self) -> dict[str, list[Any]]:
        return self.table.to_pydict()

    def to_pandas(self) -> Any:
        """A pandas DataFrame (needs pandas, which workbench does not depend on)."""
        return self.table.to_pandas()

    def rows(self, *, timings: bool = False) -> list[dict[str, Any]]:
        """Rows as dicts; without the :data:`TIMING_COLUMNS` unless ``timings`` (for comparisons)."""
        drop = () if timings else TIMING_COLUMNS
        return [{k: v for k, v in r.items() if k not in drop} for r in self.table.to_pylist()]

    def __repr__(self) -> str:
        n = self.table.num_rows
        counts = {v: 0 for v in _VERDICTS}
        for v in self.table.column("verdict").to_pylist():
            counts[v] = counts.get(v, 0) + 1
        where = f", path={str(self.path)!r}" if self.path else ""
        return (f"SweepResult({self.info.get('scenario')!r}, task={self.info.get('task')!r}, {n} rows: "
                f"{counts['pass']} pass, {counts['fail']} fail, {counts['error']} error; "
                f"params={list(self.params)}{where})")

    def _repr_html_(self) -> str:  # pragma: no cover - notebooks
        head = self.table.slice(0, 20).to_pylist()
        cols = self.table.column_names
        cells = "".join("<tr>" + "".join(f"<td>{_fmt_cell(r[c])}</td>" for c in cols) + "</tr>" for r in head)
        return (f"<p>{self!r}</p><table><tr>{''.join(f'<th>{c}</th>' for c in cols)}</tr>{cells}</table>"
                + ("<p>…</p>" if self.table.num_rows > 20 else ""))


def _fmt_cell(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


# ====================================================================================== driver
class _Progress:
    def __init__(self, enabled: bool, total: int, label: str) -> None:
        self.bar = None
        from rich.markup import escape

        self.errors = 0
        self.label = escape(printable(label))   # a scenario name: literal text, no control characters
        self.enabled, self.total = enabled, total

    def start(self) -> None:
        if self.enabled and self.total and self.bar is None:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), TimeRemainingColumn(), console=Console(stderr=True),
                                transient=False)
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=self.total)

    def advance(self, rows: Sequence[dict[str, Any]]) -> None:
        self.errors += sum(1 for r in rows if r.get("verdict") == "error")
        if self.bar is not None:
            desc = self.label + (f" ({self.errors} error{'s' if self.errors != 1 else ''})" if self.errors else "")
            self.bar.update(self.task, advance=len(rows), description=desc)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


class _ClusterShutdownFilter(logging.Filter):
    """Drops asyncio's "Task exception was never retrieved" record for a task of the Dask client
    that ended with :class:`distributed.client.AllExit`: the client closes with the cluster gone,
    and its pending gathers end that way. The record is logged whenever the task is collected,
    possibly after the sweep returned or at interpreter exit, so the filter stays installed;
    every other asyncio record passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not (exc is not None and type(exc).__name__ == "AllExit"
                    and type(exc).__module__.startswith("distributed"))


def _drop_cluster_shutdown_tasks() -> None:
    """Installs :class:`_ClusterShutdownFilter` on the ``asyncio`` logger once per process."""
    log = logging.getLogger("asyncio")
    if not any(isinstance(f, _ClusterShutdownFilter) for f in log.filters):
        log.addFilter(_ClusterShutdownFilter())


class _QuietLogs:
    """While ``on``: the ``distributed`` loggers of this process (each one: distributed sets
    levels per logger) print nothing below CRITICAL. A lost worker, a retried task or a lost
    scheduler is reported in the rows, the info and :class:`ClusterLost`, not as log lines and
    tracebacks on stderr."""

    def __init__(self, on: bool) -> None:
        import distributed  # noqa: F401 - its loggers exist once it is imported

        if on:
            _drop_cluster_shutdown_tasks()
        names = ["distributed"] + [n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]
        self.saved = [(logging.getLogger(n), logging.getLogger(n).level) for n in names] if on else []
        for log, _ in self.saved:
            log.setLevel(logging.CRITICAL)

    def restore(self) -> None:
        for log, level in self.saved:
            log.setLevel(level)


def _connect(scheduler: Any, workers: int | None, quiet: bool = False) -> tuple[Any, Any, str, float]:
    """``(client, cluster or None, description, startup seconds)``; ``quiet``: the local
    cluster's processes log nothing below CRITICAL."""
    from distributed import Client

    t0 = time.perf_counter()
    if scheduler is not None and hasattr(scheduler, "submit") and hasattr(scheduler, "scheduler_info"):
        return scheduler, None, f"client {getattr(scheduler, 'scheduler', None) and scheduler.scheduler.address}", 0.0
    if scheduler in (None, "", "local"):
        from distributed import LocalCluster

        n = workers if workers is not None else min(2, os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.CRITICAL if quiet else logging.ERROR)
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
        return client, cluster, f"LocalCluster({n} workers)", time.perf_counter() - t0
    address = str(scheduler)
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"scheduler: cannot connect to {address!r} ({_one_line(exc)})") from None
    try:
        client.wait_for_workers(max(1, workers or 1), timeout=60)
    except (TimeoutError, Exception) as exc:  # distributed raises its own TimeoutError type
        client.close()
        raise SweepError(f"scheduler: no workers at {address!r} within 60 s ({_one_line(exc)})") from None
    return client, None, address, time.perf_counter() - t0


def _batch_size(fixed: int | None, remaining: int, n_workers: int, point_times: Sequence[float]) -> int:
    if fixed is not None:
        return max(1, min(int(fixed), remaining))
    if not point_times:
        return 1
    t = statistics.fmean(point_times[-100:])      # a batch's duration is a sum: the mean is the estimate
    size = int(round(TARGET_TASK_S / t)) if t > 0 else 1000
    cap = math.ceil(remaining / (2 * n_workers))   # two more rounds at least: the workers end together
    return max(1, min(size, cap, remaining, 1000))


#: seconds a sweep waits for a cluster that has lost its scheduler connection or every worker
#: before it stops with :class:`ClusterLost` (the rows finished so far are in the output file:
#: ``--resume`` continues); ``WORKBENCH_CLUSTER_WAIT_S`` overrides it
CLUSTER_WAIT_S = 60.0


def _cluster_wait_s() -> float:
    try:
        v = float(os.environ.get("WORKBENCH_CLUSTER_WAIT_S", CLUSTER_WAIT_S))
    except ValueError:
        return CLUSTER_WAIT_S
    return v if math.isfinite(v) and v > 0 else CLUSTER_WAIT_S


def _cluster_alive(client: Any) -> bool:
    """The client is connected and the scheduler has at least one worker (one request to the
    scheduler: callers run it under :class:`_Watchdog`, which bounds it)."""
    try:
        if getattr(client, "status", "running") != "running":
            return False
        info = client.scheduler_info(n_workers=0)   # the totals only: no per-worker records
        return bool(info.get("n_workers", len(info.get("workers") or ())))
    except ClusterLost:   # the watchdog's: never taken for an answer
        raise
    except TypeError:    # a client without the n_workers argument
        try:
            return bool(client.scheduler_info().get("workers"))
        except ClusterLost:
            raise
        except Exception:  # noqa: BLE001 - a client that cannot even say: gone
            return False
    except Exception:  # noqa: BLE001 - a client that cannot even say: gone
        return False


#: the states of a Dask future whose outcome is known (its result or exception returns at once)
_FUTURE_DONE = ("finished", "error", "cancelled")

#: seconds one fetch of a result (or an exception) from the cluster waits before the sweep looks
#: at the future and the cluster again (a result whose worker was lost is never waited on forever)
_FETCH_S = 1.0

#: seconds beyond the cluster wait that one call into the cluster may stay blocked before the
#: watchdog gives the cluster up
_WATCHDOG_GRACE_S = 10.0

_LOST_HINT = "the finished rows are kept: run again with --resume"


class _Watchdog:
    """Bound every call of the sweep's main loop into the cluster, whatever it is blocked on.

    Each call runs in ``with dog.call(what):``. A thread of the watchdog checks five times a
    second; a call still blocked after ``limit_s`` raises :class:`ClusterLost` in the main thread
    (through ``SIGUSR1`` sent to the main thread by :func:`signal.pthread_kill`, to a handler
    installed for the sweep: a lock or an event wait is interrupted by it). Only armed when the sweep runs
    in the main thread of a POSIX process whose ``SIGUSR1`` has its default action; elsewhere the
    calls are bounded by their own timeouts only.
    """

    def __init__(self, limit_s: float) -> None:
        self.limit_s = limit_s
        self.what: str | None = None
        self.since: float | None = None
        self.fired = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._old: Any = None
        sig = getattr(signal, "SIGUSR1", None)
        if sig is None or not hasattr(signal, "pthread_kill") or threading.current_thread() is not threading.main_thread() \
                or signal.getsignal(sig) != signal.SIG_DFL:
            return
        self._old = signal.signal(sig, self._on_signal)
        self._thread = threading.Thread(target=self._watch, name="workbench-sweep-watchdog", daemon=True)
        self._thread.start()

    def _on_signal(self, signum: int, frame: Any) -> None:
        if self.since is not None and self.fired:
            what, self.since, self.fired = self.what, None, False
            raise ClusterLost(f"scheduler: the Dask cluster does not answer ({what} blocked for "
                              f"{self.limit_s:g} s); {_LOST_HINT}")
        self.fired = False    # the call returned meanwhile: nothing is blocked

    def _watch(self) -> None:
        main = threading.main_thread().ident
        while not self._stop.wait(0.2):
            since = self.since
            if since is not None and not self.fired and time.monotonic() - since > self.limit_s:
                self.fired = True
                signal.pthread_kill(main, signal.SIGUSR1)

    class _Call:
        def __init__(self, dog: "_Watchdog", what: str) -> None:
            self.dog, self.what = dog, what

        def __enter__(self) -> None:
            self.dog.what, self.dog.since = self.what, time.monotonic()

        def __exit__(self, *exc: Any) -> None:
            self.dog.since = None

    def call(self, what: str) -> "_Watchdog._Call":
        """A context manager around one call into the cluster named ``what``."""
        return _Watchdog._Call(self, what)

    def close(self) -> None:
        self.since = None
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
            signal.signal(signal.SIGUSR1, self._old)
            self._thread = None


def _run_distributed(client: Any, spec: tuple, task: str, task_fn: Any, todo: list, fixed: dict, seed: int,
                     quick: bool, options: dict, batch_size: int | None, on_rows: Callable[[list], None],
                     stats: dict[str, Any]) -> None:
    from distributed import as_completed

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    stats["workers"] = n_workers
    pending = todo if isinstance(todo, _Todo) else deque(todo)
    singles: deque = deque()        # points of a failed batch, retried one per task
    in_flight: dict[Any, tuple[list, bool]] = {}
    times: list[float] = []
    sizes: list[int] = []
    ac = as_completed()
    t_first = time.perf_counter()

    def submit() -> None:
        while (pending or singles) and len(in_flight) < 2 * n_workers:
            if singles:
                batch, single = [singles.popleft()], True
            else:
                n = _batch_size(batch_size, len(pending), n_workers, times)
                batch, single = [pending.popleft() for _ in range(n)], False
            fut = client.submit(_run_batch, spec, task, task_fn, batch, fixed, seed, quick, options, pure=False,
                                retries=1)   # a batch on a worker that was lost runs again
            in_flight[fut] = (batch, single)
            sizes.append(len(batch))
            ac.add(fut)

    wait_s, lost_since = _cluster_wait_s(), None
    dog = _Watchdog(wait_s + _WATCHDOG_GRACE_S)

    requeued: list[Any] = []    # futures as_completed gave back while not done (lost with their worker)

    def check_cluster() -> None:
        """Note whether the cluster has a scheduler and a worker; ClusterLost once it has had
        none for wait_s."""
        nonlocal lost_since
        with dog.call("asking the scheduler for its workers"):
            alive = _cluster_alive(client)
        if alive:
            lost_since = None
        elif lost_since is None:
            lost_since = time.monotonic()
        elif time.monotonic() - lost_since > wait_s:
            raise ClusterLost(f"scheduler: the Dask cluster is gone (no scheduler connection or no "
                              f"worker for {wait_s:g} s); {_LOST_HINT}")

    def fetch(fut: Any) -> tuple[str, Any] | None:
        """``(status, result or exception)`` of a done future; None when it went back to ``lost``
        or ``pending`` meanwhile (its worker was lost with its result: the scheduler runs it
        again): it is waited on again. A fetch waits _FETCH_S at most (twice as long each time,
        up to wait_s), then the future and the cluster are looked at again."""
        timeout = _FETCH_S
        while True:
            status = fut.status
            if status not in _FUTURE_DONE:
                return None
            if status == "cancelled":
                return status, None
            try:
                with dog.call("fetching a result"):
                    value = fut.result(timeout=timeout) if status == "finished" else fut.exception(timeout=timeout)
                return status, value
            except TimeoutError:   # a slow transfer, or a result lost with its worker
                if fut.status not in _FUTURE_DONE:
                    return None
                check_cluster()
                timeout = min(2 * timeout, wait_s)
            except OSError as exc:   # the scheduler went away while sending it
                raise ClusterLost(f"scheduler: connection to the Dask cluster lost ({_one_line(exc)}); "
                                  f"{_LOST_HINT}") from None

    def finished() -> Iterator[tuple[Any, str, Any]]:
        """``(future, status, result or exception)`` as the futures complete (finished, error or
        cancelled); a future handed back while its worker was lost (status ``lost`` or
        ``pending``: the scheduler runs it again on another worker) is waited on again, never
        waited on for its result; a cluster without scheduler or workers for wait_s raises
        ClusterLost (never a hang)."""
        nonlocal lost_since
        while in_flight:
            batch = ac.next_batch(block=False) if not ac.is_empty() else []
            batch += [f for f in requeued if f.status in _FUTURE_DONE]
            requeued[:] = [f for f in requeued if f.status not in _FUTURE_DONE]
            n_done = 0
            for f in batch:
                got = fetch(f) if f.status in _FUTURE_DONE else None
                if got is None:
                    if f not in requeued:
                        requeued.append(f)
                    continue
                n_done += 1
                lost_since = None
                yield f, *got
            if not n_done:
                check_cluster()
                time.sleep(0.05)

    try:
        submit()
        for fut, status, value in finished():
            batch, single = in_flight.pop(fut)
            if status == "finished":
                times.extend(r["wall_time_s"] for *_, r in value)
                on_rows(value)
            elif status == "cancelled":
                raise ClusterLost("scheduler: a sweep task was cancelled (the scheduler or its workers went "
                                  f"away); {_LOST_HINT}")
            else:
                if len(batch) > 1 and not single:
                    singles.extend(batch)        # isolate the point that brings its worker down
                else:
                    msg = f"task failed on the cluster: {_one_line(value)}"
                    on_rows([(i, pid, p, _error_row(msg) | {"wall_time_s": 0.0}) for i, pid, p in batch])
            fut.release()
            with dog.call("submitting a task"):
                submit()
    except ClusterLost:
        lost_since = lost_since if lost_since is not None else time.monotonic()   # nothing to cancel
        raise
    finally:
        dog.close()
        if in_flight:
            try:
                if lost_since is None:
                    client.cancel(list(in_flight))
            except Exception:  # noqa: BLE001 - a lost scheduler cannot cancel: nothing runs anyway
                pass
        stats["compute_s"] = time.perf_counter() - t_first
        stats["n_tasks"] = len(sizes)
        stats["batch_sizes"] = {"min": min(sizes) if sizes else 0, "max": max(sizes) if sizes else 0,
                                "mean": (sum(sizes) / len(sizes)) if sizes else 0.0}


def sweep(scenario: "str | Scenario", *, grid: dict[str, tuple[float, float, int]] | None = None,
          samples: int = 0, uncertain: dict[str, float] | None = None, seed: int = 0, task: str = "verify",
          scheduler: Any = None, workers: int | None = None, output: str | os.PathLike[str] | None = None,
          resume: bool = False, extend: bool = False, progress: bool = True, batch_size: int | None = None,
          fixed: dict[str, float] | None = None, quick: bool | None = None, options: dict[str, Any] | None = None,
          task_fn: Callable[..., dict[str, Any]] | None = None, gains: Any = None,
          _flush_interval_s: float | None = None) -> SweepResult:
    """Run ``task`` at every point of a grid and/or of an uncertainty sample; rows to Parquet.

    Parameters
    ----------
    scenario
        Built-in scenario name, TOML path, or a :class:`~workbench.models.scenario.Scenario`.
    grid
        ``{NAME: (START, STOP, COUNT)}``: Cartesian product of linearly spaced values.
    samples
        Number of random samples of the ``uncertain`` parameters (per grid point).
    uncertain
        ``{NAME: fraction}``: uniform in ``nominal·(1 ± fraction)`` (0.1 = ±10 %).
    seed
        Seed of the samples and of every point's search (the rows are reproducible).
    task
        ``"verify"``, ``"orbits"``, ``"synthesize"`` or ``"simulate"`` (module docstring).
    scheduler
        ``None`` / ``"local"``: a new local cluster; ``"serial"``: no Dask; ``"tcp://HOST:PORT"``:
        an existing scheduler; or a :class:`distributed.Client`.
    workers
        Worker processes of the local cluster (default ``min(2, cores)``); with an address, the
        number of workers to wait for (default 1).
    output
        Parquet file (written atomically, incrementally; without ``resume`` an existing file is
        replaced); ``None`` keeps the rows in memory only.
    resume
        Keep the rows of an existing ``output`` and compute only the missing points (the file must
        come from the same scenario, task, seed, quick, fixed overrides and options). Points are
        matched by their parameter values; a file of another grid or sample set is refused,
        naming what changed, unless ``extend``.
    extend
        With ``resume``: the grid or samples may differ from the file's; the file's rows are kept
        (re-indexed in this sweep) and the new points computed. Every point of the file must be
        a point of this sweep (e.g. a grid refined from 3 to 5 values).
    progress
        Show a progress bar (rich, on stderr).
    batch_size
        Points per Dask task (default: automatic, ≈ :data:`TARGET_TASK_S` of work per task).
    fixed
        Overrides applied at every point (not swept; e.g. ``{"alpha": 1.5}``).
    quick
        Coarser limit-cycle search in ``verify`` / ``orbits`` (8 instead of 32 initial states);
        ``None``: from the ``WORKBENCH_QUICK`` environment variable (as the pipeline does).
    options
        Extra keyword arguments of the task (``t_end``, ``n_search`` for verify; ``n_search`` for
        orbits; ``objective``, ``decay``, ``robust_pct``, ``controller`` for synthesize; ``t_end``,
        ``method``, ``rtol``, ``atol`` for simulate).
    task_fn
        Private hook (tests, benchmarks): a picklable ``fn(scenario, overrides, *, seed, quick,
        **options) -> dict`` with the keys of :data:`RESULT_FIELDS` (``verdict`` required) used
        instead of the named task.
    gains
        A gain-set JSON file (``workbench synthesize -o``, ``synthesize-and-verify -o``'s
        ``gains.json``) or :class:`~workbench.synthesis.gainset.GainSet` whose gains replace the
        scenario's at every point (:func:`workbench.pipeline.gains_from_gainset`: same structure
        and plant size, refused otherwise); the design parameters it records are fixed at every
        point unless swept or given in ``fixed``. The gains are part of the file's metadata, so
        ``resume`` refuses a file swept with other gains.

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepError
        Bad input (one line naming it), before anything is computed or written.
    """
    t_start = time.perf_counter()
    if task not in TASKS:
        raise SweepError(f"task: unknown task {task!r} (choose from {', '.join(TASKS)})")
    options = dict(options or {})
    if task_fn is None:
        bad = sorted(set(options) - _TASK_OPTIONS[task])
        if bad:
            raise SweepError(f"options: task {task} has no option {bad[0]!r} "
                             f"(options: {', '.join(sorted(_TASK_OPTIONS[task]))})")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SweepError(f"workers: expected a whole number ≥ 1, got {workers!r}")
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1):
        raise SweepError(f"batch_size: expected a whole number ≥ 1, got {batch_size!r}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise SweepError(f"seed: expected a whole number ≥ 0, got {seed!r}")
    seed = int(seed)
    if quick is None:
        try:
            from workbench.pipeline import quick_mode

            quick = quick_mode()
        except ImportError:
            quick = False
    quick = bool(quick)
    sc = _as_scenario(scenario)
    gains_meta = None
    if gains is not None:
        from workbench.pipeline import with_gain_set

        sc, replaced, design = with_gain_set(sc, gains)
        scenario = sc   # the workers rebuild this scenario (pickled), not the file's
        swept = set(grid or {}) | set(uncertain or {})
        fixed = {k: v for k, v in design.items() if k not in swept} | dict(fixed or {})
        gains_meta = {k: np.asarray(v, dtype=float).tolist() for k, v in sorted(replaced.items())}
    fixed = {k: float(v) for k, v in (fixed or {}).items()}
    for k, v in fixed.items():
        if not math.isfinite(v):
            raise SweepError(f"fixed: {k} = {v!r} is not finite")
    grid = dict(grid or {})
    uncertain = {k: float(v) for k, v in (uncertain or {}).items()}
    def points() -> Iterator[dict[str, float]]:   # lazily, as often as needed (O(1) memory)
        return iter_points(sc, grid=grid, samples=samples, uncertain=uncertain, seed=seed, fixed=fixed)

    points()   # every check of the grid and samples (names, counts, MAX_POINTS) before any work
    n_points = count_points(grid, samples)
    params = tuple(list(grid) + sorted(uncertain))
    path = pathlib.Path(output) if output is not None else None
    if resume and path is None:
        raise SweepError("resume: needs an output file (-o results.parquet)")
    if path is not None and path.exists() and path.is_dir():
        raise SweepError(f"output: {str(path)!r} is a directory")
    meta = {"schema": _SCHEMA_VERSION, "scenario": sc.name, "source": sc.source, "task": task, "seed": seed,
            "quick": bool(quick), "fixed": fixed, "options": json.loads(json.dumps(options, default=str)),
            "params": list(params), "grid": {k: list(v) for k, v in grid.items()}, "samples": int(samples),
            "uncertain": uncertain, **({} if gains_meta is None else {"gains": gains_meta}), "custom_task": None if task_fn is None else
            f"{getattr(task_fn, '__module__', '?')}.{getattr(task_fn, '__qualname__', '?')}"}
    schema = _schema(params, meta)
    old = _load_for_resume(path, schema, meta, extend) if (resume and path is not None) else None
    done: set[int] = set()
    resumed: dict[str, Any] | None = None
    if old is not None:
        old, done, resumed = _reindex_resumed(old, params, points(), path, extend)
    todo = _Todo(((i, point_id(i, p), p) for i, p in enumerate(points()) if i not in done),
                 n_points - len(done))
    store = _Store(path, schema, old, _flush_interval_s)
    spec = _scenario_spec(sc, scenario)
    stats: dict[str, Any] = {"n_points": n_points, "n_skipped": len(done), "n_computed": 0,
                             "startup_s": 0.0, "compute_s": 0.0, "n_tasks": 0, "workers": 1, "resume": resumed}

    def on_rows(out: list) -> None:
        rows = [{"point_id": pid, "index": i, **p, **r} for i, pid, p, r in out]
        store.add(rows)
        stats["n_computed"] += len(rows)
        bar.advance(rows)
        store.maybe_flush()

    bar = _Progress(progress, len(todo), f"{task} {sc.name}")
    sched_name = "serial"
    try:
        if not todo:
            pass
        elif scheduler == "serial":
            t0 = time.perf_counter()
            _warm_up(spec, task)
            stats["startup_s"] = time.perf_counter() - t0
            fn = task_fn if task_fn is not None else TASKS[task]
            bar.start()
            t_first = time.perf_counter()
            try:
                for i, pid, p in todo:
                    row = _run_point(_scenario_from_spec(spec), fn, p, fixed, seed, quick, options)
                    on_rows([(i, pid, p, row)])
            finally:
                stats["compute_s"] = time.perf_counter() - t_first
                stats["n_tasks"] = stats["n_computed"]
        else:
            quiet_logs = _QuietLogs(True)   # the rows and ClusterLost say what the cluster did
            try:
                client, cluster, sched_name, startup = _connect(scheduler, workers, quiet=not progress)
            except BaseException:
                quiet_logs.restore()
                raise
            try:
                t0 = time.perf_counter()
                try:
                    client.run(_warm_up, spec, task)
                except Exception:  # e.g. a worker without workbench: its tasks record the error
                    pass
                stats["startup_s"] = startup + time.perf_counter() - t0
                bar.start()
                _run_distributed(client, spec, task, task_fn, todo, fixed, seed, quick, options, batch_size,
                                 on_rows, stats)
            finally:
                if cluster is not None or client is not scheduler:
                    _close_quietly(client, cluster)
                quiet_logs.restore()
    finally:
        bar.close()
        store.flush()
    table = store.table()
    point_time = float(sum(w or 0.0 for w in store.new_rows().column("wall_time_s").to_pylist()))
    overhead = None
    if stats["n_tasks"] and sched_name != "serial":
        overhead = max(0.0, (stats["compute_s"] * stats["workers"] - point_time) / stats["n_tasks"])
    info = dict(meta) | stats | {
        "scheduler": sched_name, "n_errors": sum(1 for v in table.column("verdict").to_pylist() if v == "error"),
        "point_time_s": point_time, "overhead_per_task_s": overhead, "n_writes": store.n_writes,
        "wall_time_s": time.perf_counter() - t_start}
    return SweepResult(table=table, path=path, params=params, info=info)


def _fmt_spec(v: Any) -> str:
    if isinstance(v, Mapping):
        return ", ".join(f"{k}={':'.join(f'{x:g}' if isinstance(x, float) else str(x) for x in val)}"
                         if isinstance(val, (list, tuple)) else f"{k}={val}" for k, val in v.items()) or "none"
    return str(v)


def _close_quietly(client: Any, cluster: Any) -> None:
    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.CRITICAL)   # shutdown chatter (closed comms, retired workers) is not news
    try:
        try:
            client.close(timeout=10)
        except Exception:
            pass
        if cluster is not None:
            try:
                cluster.close(timeout=10)
            except Exception:
                pass
    finally:
        log.setLevel(level)
