"""Scenarios: plant + friction law + closed-loop structure + gains + design parameters (SPEC §7).

A scenario file is TOML (schema in ``docs/scenario-format.md``, one example per structure in
``examples/``). Gains may be numbers, restricted expressions of design and plant parameters
(:mod:`workbench.models.expressions`; a scenario file cannot run code), or a placement rule
(``{method = "place", poles = [[re, im], ...]}``) evaluated with python-control.

Structures (SPEC §3) and their gain keys:

| id | gains | compensation scale |
|---|---|---|
| S1 | ``Ky`` (1×m): u = Ky·y | — |
| S2 | ``N`` (1×n), ``K`` (n×m) observer gain | — |
| S3 | ``N`` (1×n), ``L`` (n×m) | ``scale`` (design parameter ``comp_scale``) |
| S4 | ``n1``, ``n2``, ``L`` (scalar), ``Fv_obs`` | ``r`` |
| S5 | ``N`` (1×n), ``L`` (n×m), ``k`` (p×m) | ``scale`` (design parameter ``comp_scale``) |
| S6 | ``Kp``, ``Kd`` | ``alpha`` |

Plants with p > 1 friction contacts (a custom plant with ``E`` of p rows, ``Bf`` and one law per
contact; or a library plant such as ``two-contact-stage``) take S1, S2, S3 and S5; S4 and S6 are
1-DOF structures.

Every validation error is one line naming the key and the value (:class:`ScenarioError`).
"""
from __future__ import annotations

import math
import os
import pathlib
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from workbench.errors import ScenarioError, printable
from workbench.io import short_repr as _short
import sympy as sp

from workbench.models import expressions as ex
from workbench.models.paths import builtin_scenario_paths
from workbench.models.friction import LAW_KIND_NAMES
from workbench.models.library import get_plant
from workbench.models.plant import FrictionalPlant, FrictionSpec, NumericPlant, PlantError
from workbench.models.structures import STRUCTURES, get_structure

__all__ = ["ScenarioError", "Scenario", "ResolvedScenario", "InitialCondition", "GainRule", "STRUCTURES",
           "as_scenario", "load_scenario", "parse_scenario", "builtin_scenarios", "get_scenario", "parse_param_overrides"]


#: Structure id → :class:`~workbench.models.structures.Structure` (the registry lives in
#: ``workbench.models.structures``; re-exported here for old imports).

_TOP_KEYS = {"name", "description", "reference", "structure", "t_end", "plant", "compensation", "design",
             "gains", "initial", "notes", "max_error"}
_PLANT_KEYS = {"library", "params", "A", "B", "C", "E", "Bf", "friction", "states", "outputs", "positive",
               "name"}
#: Structures with a p-contact form (workbench.verify.simulation.assemble).
MULTI_CONTACT_STRUCTURES = tuple(s.id for s in STRUCTURES.values() if s.multi_contact)
_FRICTION_KINDS = frozenset(LAW_KIND_NAMES)   # the law kinds of models.friction (LAW_KINDS + asymmetric)


@dataclass(frozen=True)
class GainRule:
    """A gain given by a linear design rule evaluated at resolve time.

    ``method`` is ``"place"`` or ``"acker"`` (poles as [re, im] pairs of expressions; a pair with
    im ≠ 0 stands for the conjugate pair) or ``"lqr"`` (``Q`` diagonal, ``R`` scalar); ``output``
    restricts an observer gain to one measured output (SPEC §6, Furuta: K ∈ R⁴ˣ¹).
    """

    method: str
    poles: tuple[tuple[sp.Expr, sp.Expr], ...] = ()
    output: int | None = None
    Q: tuple[sp.Expr, ...] = ()
    R: sp.Expr | None = None


@dataclass(frozen=True)
class InitialCondition:
    """Plant initial state ``x0`` and, where the structure has one, the observer's ``xhat0``."""

    x0: tuple[float, ...]
    xhat0: tuple[float, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """A verifiable design problem (SPEC §7).

    Attributes
    ----------
    name, description, reference
        Identification; ``reference`` names the thesis section.
    plant
        The :class:`FrictionalPlant` (parameter overrides already applied to its defaults).
    structure
        A structure id, a key of :data:`workbench.models.structures.STRUCTURES`.
    gains
        Gain key → parsed sympy expression (scalar), nested tuples of them, or :class:`GainRule`.
    design
        Design parameter → default value.
    initial
        Initial conditions to simulate from.
    t_end
        Simulation horizon [s].
    compensation
        Friction law used by the compensation F̂ (``None``: the plant's law).
    max_error
        Largest acceptable steady-state position error [units of the position state]: the
        verdict fails when the equilibrium-set bound (or a final error) exceeds it
        (``None``: no requirement).
    """

    name: str
    plant: FrictionalPlant
    structure: str
    gains: Mapping[str, Any]
    design: Mapping[str, float]
    initial: tuple[InitialCondition, ...]
    t_end: float = 30.0
    description: str = ""
    reference: str = ""
    compensation: FrictionSpec | None = None
    source: str = "<memory>"
    notes: str = ""
    compensations: tuple[FrictionSpec, ...] = ()
    max_error: float | None = None

    def __post_init__(self) -> None:
        # The Python route takes what a scenario file takes: plain numbers, strings of
        # expressions, (nested) lists, placement tables and [x0] lists are normalised to the
        # parsed forms (sympy expressions, tuples, GainRule, InitialCondition), the structure's
        # default gains and design parameters filled in, as parse_scenario does for TOML.
        if self.structure not in STRUCTURES:
            raise _fail(f"structure: unknown structure {_short(self.structure)} (choose from {', '.join(STRUCTURES)})")
        spec = get_structure(self.structure)
        design = dict(spec.default_design)
        for k, v in dict(self.design).items():
            design[k] = _finite(v, f"design.{k}")
        names = set(design) | set(self.plant.params)
        gains = {}
        for key, raw in (dict(spec.default_gains) | dict(self.gains)).items():
            if key not in spec.gains:
                raise _fail(f"gains.{key}: not a gain of structure {self.structure} (expected {', '.join(spec.gains)})")
            gains[key] = raw if _is_parsed_gain(raw) else _parse_gain(key, _plain(raw), names)
        xhat_len = spec.observer_size(self.plant.n)
        initial = tuple(ic if isinstance(ic, InitialCondition) else _initial_condition(ic, i, xhat_len)
                        for i, ic in enumerate(self.initial))
        object.__setattr__(self, "design", MappingProxyType(design))
        object.__setattr__(self, "gains", MappingProxyType(gains))
        object.__setattr__(self, "initial", initial)
        object.__setattr__(self, "t_end", _finite(self.t_end, "t_end"))
        if self.max_error is not None:
            e = _finite(self.max_error, "max_error")
            if not e > 0:
                raise _fail(f"max_error: expected a positive number, got {_short(self.max_error)}")
            object.__setattr__(self, "max_error", e)

    @property
    def synthesised_gains(self) -> tuple[str, ...]:
        """Gains the structure synthesises that this scenario leaves out (S5 without L, k): the
        main job fills them in; :meth:`resolve` needs them given otherwise."""
        spec = get_structure(self.structure)
        return tuple(k for k in SYNTHESISED_GAINS if spec.designable and k in spec.gains and k not in self.gains)

    @property
    def contacts(self) -> int:
        """Number of friction contacts p of the plant."""
        return 1 if self.plant.Bf is None else int(self.plant.Bf.shape[1])

    @property
    def scale_name(self) -> str | None:
        """Design parameter holding the compensation scale (comp_scale, r or alpha), if any."""
        key = STRUCTURES[self.structure].scale
        if key is None:
            return None
        expr = self.gains.get(key)
        if isinstance(expr, sp.Expr) and isinstance(expr, sp.Symbol) and expr.name in self.design:
            return expr.name
        return None

    def names(self) -> set[str]:
        """Every name a ``--param`` override may set: design and plant parameters."""
        return set(self.design) | set(self.plant.params)

    def resolve(self, overrides: Mapping[str, float] | None = None,
                gains: Mapping[str, Any] | None = None, *, partial: bool = False) -> "ResolvedScenario":
        """Evaluate the scenario at design/plant parameter ``overrides``.

        Parameters
        ----------
        overrides
            Name → value for design parameters or plant parameters.
        gains
            Gains that replace the scenario's own (e.g. from a synthesised gain set, or plain
            numbers); shapes are validated against the structure.
        partial
            Allow the synthesised gains the scenario leaves out (:attr:`synthesised_gains`) to
            stay missing (what synthesis needs: the plant and N); otherwise a missing gain is a
            :class:`ScenarioError` naming it.
        """
        overrides = dict(overrides or {})
        unknown = sorted(set(overrides) - self.names())
        if unknown:
            raise ScenarioError(f"param: unknown name {unknown[0]!r} for scenario {self.name} "
                                f"(design parameters: {', '.join(sorted(self.design)) or 'none'})")
        for k, v in overrides.items():
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not _isfinite(v):
                raise ScenarioError(f"param.{k}: expected a finite number, got {_short(v)}")
        design = {k: float(overrides.get(k, v)) for k, v in self.design.items()}
        plant_over = {k: float(v) for k, v in overrides.items() if k in self.plant.params and k not in self.design}
        try:
            num = self.plant.numeric(**plant_over)
        except (PlantError, ValueError) as exc:
            raise ScenarioError(str(exc)) from None
        values = dict(num.params) | design
        evaluated: dict[str, Any] = {}
        for key, spec in self.gains.items():
            evaluated[key] = _evaluate_gain(key, spec, values, num, self.structure)
        if gains:
            for key, value in gains.items():
                if key not in STRUCTURES[self.structure].gains:
                    raise ScenarioError(f"gains.{key}: not a gain of structure {self.structure}")
                evaluated[key] = _check_shape(key, np.asarray(value, dtype=float), STRUCTURES[self.structure].gains[key],
                                              num.n, num.C.shape[0], num.contacts)
        missing = [k for k in STRUCTURES[self.structure].gains if k not in evaluated]
        if missing and not partial:
            raise ScenarioError(f"gains.{missing[0]}: not given; structure {self.structure} synthesises "
                                f"{', '.join(missing)} (workbench synthesize-and-verify, or "
                                f"workbench verify --gains gains.json), or give them in [gains]")
        law = num.friction
        try:
            comp = self.compensation.build(values) if self.compensation is not None else law
            if self.compensations:        # one law per contact
                comps = tuple(spec.build(values) for spec in self.compensations)
            elif self.compensation is not None:
                comps = (comp,) * num.contacts
            else:                         # the plant's own laws
                comps = tuple(num.frictions)
        except (PlantError, ValueError) as exc:
            raise ScenarioError(f"compensation: {exc}") from None
        return ResolvedScenario(scenario=self, plant=num, design=MappingProxyType(design),
                                gains=MappingProxyType(evaluated), compensation=comp, compensations=comps)


@dataclass(frozen=True)
class ResolvedScenario:
    """A scenario evaluated at concrete parameter values: numeric plant and gains."""

    scenario: Scenario
    plant: NumericPlant
    design: Mapping[str, float]
    gains: Mapping[str, Any]
    compensation: Any
    compensations: tuple[Any, ...] = ()   # one law per contact (p contacts; for p = 1 (law,))

    @property
    def structure(self) -> str:
        return self.scenario.structure

    def initial_states(self) -> list[InitialCondition]:
        return list(self.scenario.initial)

    def gains_dict(self) -> dict[str, Any]:
        """JSON-ready gains."""
        return {k: (np.asarray(v).tolist() if not np.isscalar(v) else float(v)) for k, v in self.gains.items()}


# ----------------------------------------------------------------------------------- gains
def _check_shape(key: str, value: np.ndarray, kind: str, n: int, m: int, p: int = 1) -> Any:
    if not np.all(np.isfinite(value)):
        raise ScenarioError(f"gains.{key}: non-finite value {value.tolist()!r}")
    if kind == "scalar":
        if value.size != 1:
            raise ScenarioError(f"gains.{key}: expected a number, got shape {value.shape}")
        return float(value.reshape(()))
    if kind == "row_n":
        expected = (1, n)
    elif kind == "row_m":
        expected = (1, m)
    elif kind == "mat_pm":
        expected = (p, m)
    else:
        expected = (n, m)
    if value.size != expected[0] * expected[1]:
        raise ScenarioError(f"gains.{key}: expected shape {expected}, got {value.shape}")
    if value.ndim == 2 and value.shape != expected and not (expected[1] == 1 or expected[0] == 1):
        raise ScenarioError(f"gains.{key}: expected shape {expected}, got {value.shape}")
    return value.reshape(expected)


def _evaluate_gain(key: str, spec: Any, values: Mapping[str, float], plant: NumericPlant, structure: str) -> Any:
    kind = STRUCTURES[structure].gains[key]
    n, m, p = plant.n, plant.C.shape[0], plant.contacts
    if isinstance(spec, GainRule):
        return _check_shape(key, _apply_rule(key, spec, values, plant), kind, n, m, p)

    def ev(e: Any, path: str) -> Any:
        if isinstance(e, tuple):
            return [ev(x, f"{path}[{i}]") for i, x in enumerate(e)]
        try:
            return ex.evaluate(e, values, field=path)
        except ex.ExpressionError as exc:
            raise ScenarioError(str(exc)) from None

    values_ = ev(spec, f"gains.{key}")
    try:
        array = np.asarray(values_, dtype=float)
    except ValueError:  # ragged rows
        raise ScenarioError(f"gains.{key}: rows of different lengths") from None
    return _check_shape(key, array, kind, n, m, p)


def _apply_rule(key: str, rule: GainRule, values: Mapping[str, float], plant: NumericPlant) -> np.ndarray:
    import control

    def num(e: sp.Expr, path: str) -> float:
        try:
            return ex.evaluate(e, values, field=path)
        except ex.ExpressionError as exc:
            raise ScenarioError(str(exc)) from None

    poles: list[complex] = []
    for i, (re, im) in enumerate(rule.poles):
        r, j = num(re, f"gains.{key}.poles[{i}][0]"), num(im, f"gains.{key}.poles[{i}][1]")
        poles += [complex(r, j), complex(r, -j)] if j != 0 else [complex(r, 0)]
    observer = key in ("K", "L")
    A, B, C = plant.A, plant.B, plant.C
    if observer and rule.output is not None:
        if not 0 <= rule.output < C.shape[0]:
            raise ScenarioError(f"gains.{key}.output: {rule.output} is not a measured output index")
        C = C[rule.output:rule.output + 1, :]
    if observer and np.linalg.matrix_rank(control.obsv(A, C)) < plant.n:
        raise ScenarioError(f"gains.{key}: {rule.method} cannot set the observer: (C, A) is not observable "
                            f"with C = {C.tolist()} (a mode of A is invisible in every output)")
    try:
        if rule.method in ("place", "acker"):
            if len(poles) != plant.n:
                raise ScenarioError(f"gains.{key}.poles: {len(poles)} poles given, the plant has {plant.n} states")
            fn = control.place if rule.method == "place" else control.acker
            if observer:
                gain = np.atleast_2d(np.asarray(fn(A.T, C.T, poles), dtype=float)).T   # A − K C
            else:
                gain = -np.atleast_2d(np.asarray(fn(A, B, poles), dtype=float))  # A + B N (SPEC §3 signs)
        elif rule.method == "lqr":
            Q = np.diag([num(q, f"gains.{key}.Q[{i}]") for i, q in enumerate(rule.Q)])
            R = np.array([[num(rule.R, f"gains.{key}.R")]]) if rule.R is not None else np.eye(1)
            if observer:
                gain = np.asarray(control.lqr(A.T, C.T, Q, R * np.eye(C.shape[0]))[0], dtype=float).T
            else:
                gain = -np.asarray(control.lqr(A, B, Q, R)[0], dtype=float)
        else:
            raise ScenarioError(f"gains.{key}.method: unknown method {rule.method!r} (place, acker, lqr)")
    except ScenarioError:
        raise
    except Exception as exc:  # python-control raises several types; report them as one line
        raise ScenarioError(f"gains.{key}: {rule.method} failed ({str(exc).splitlines()[0]})") from None
    if observer and rule.output is not None:
        full = np.zeros((plant.n, plant.C.shape[0]))
        full[:, rule.output] = gain[:, 0]
        gain = full
    return gain


# ----------------------------------------------------------------------------------- parsing
def _fail(msg: str) -> ScenarioError:
    return ScenarioError(msg)


def _isfinite(value: int | float) -> bool:
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an int beyond the double range
        return False




def _finite(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not _isfinite(value):
        raise _fail(f"{path}: expected a finite number, got {_short(value)}")
    return float(value)


def _parse_matrix(raw: Any, path: str, names: Iterable[str], column: bool = False) -> sp.ImmutableMatrix:
    if not isinstance(raw, list) or not raw:
        raise _fail(f"{path}: expected a non-empty list of rows, got {_short(raw)}")
    rows = raw
    if not isinstance(raw[0], list):
        rows = [[x] for x in raw] if column else [raw]
    width = len(rows[0])
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != width:
            raise _fail(f"{path}: row {i} has a different length (rows must all have {width} entries)")
        out.append([ex.parse_expression(x, names, field=f"{path}[{i}][{j}]") for j, x in enumerate(row)])
    return sp.ImmutableMatrix(out)


def _parse_friction(raw: Any, path: str, params: Mapping[str, float]) -> FrictionSpec:
    if isinstance(raw, str):
        raw = {"law": raw}
    if not isinstance(raw, dict):
        raise _fail(f"{path}: expected a table, got {_short(raw)}")
    law = raw.get("law")
    if not isinstance(law, str) or law not in _FRICTION_KINDS:
        raise _fail(f"{path}.law: unknown friction law {_short(law)} (choose from {', '.join(sorted(_FRICTION_KINDS))})")
    if law == "asymmetric":
        extra = set(raw) - {"law", "positive", "negative"}
        if extra:
            raise _fail(f"{path}: unknown key {_short(sorted(extra)[0])}")
        for side in ("positive", "negative"):
            if side not in raw:
                raise _fail(f"{path}.{side}: missing branch of the asymmetric law")
        return FrictionSpec("asymmetric", positive=_parse_friction(raw["positive"], f"{path}.positive", params),
                            negative=_parse_friction(raw["negative"], f"{path}.negative", params))
    fields: dict[str, str | float] = {}
    for key, value in raw.items():
        if key == "law":
            continue
        if isinstance(value, str):
            if value not in params:
                raise _fail(f"{path}.{key}: unknown parameter {_short(value)}")
            fields[key] = value
        else:
            fields[key] = _finite(value, f"{path}.{key}")
    return FrictionSpec(law, fields)


def _parse_frictions(raw: Any, params: Mapping[str, float]) -> list[FrictionSpec]:
    """One law per contact: a table (one contact), an array of tables ``[[plant.friction]]`` or a
    table of tables keyed by contact name (``[plant.friction.guide1]``, in file order)."""
    if isinstance(raw, list):
        if not raw:
            raise _fail("plant.friction: empty list (one law per contact)")
        return [_parse_friction(r, f"plant.friction[{i}]", params) for i, r in enumerate(raw)]
    if isinstance(raw, dict) and "law" not in raw and raw and all(isinstance(v, dict) for v in raw.values()):
        return [_parse_friction(r, f"plant.friction.{k}", params) for k, r in raw.items()]
    return [_parse_friction(raw, "plant.friction", params)]


def _parse_plant(raw: Any) -> FrictionalPlant:
    if isinstance(raw, str):
        raw = {"library": raw}
    if not isinstance(raw, dict):
        raise _fail(f"plant: expected a table or a library name, got {_short(raw)}")
    extra = set(raw) - _PLANT_KEYS
    if extra:
        raise _fail(f"plant: unknown key {_short(sorted(extra)[0])}")
    over = raw.get("params", {})
    if not isinstance(over, dict):
        raise _fail(f"plant.params: expected a table, got {_short(over)}")
    for k in over:
        _ascii_name(k, f"plant.params.{k}")
    over = {k: _finite(v, f"plant.params.{k}") for k, v in over.items()}
    if "library" in raw:
        custom = set(raw) - {"library", "params"}
        if custom:
            raise _fail(f"plant.{sorted(custom)[0]}: not allowed together with plant.library")
        try:
            base = get_plant(raw["library"]) if isinstance(raw["library"], str) else None
        except ValueError as exc:
            raise _fail(str(exc)) from None
        if base is None:
            raise _fail(f"plant.library: expected a name, got {_short(raw['library'])}")
        unknown = sorted(set(over) - set(base.params))
        if unknown:
            raise _fail(f"plant.params.{unknown[0]}: not a parameter of {base.name}")
        try:
            import dataclasses
            plant = dataclasses.replace(base, params=dict(base.params) | over)
        except (PlantError, ValueError) as exc:
            raise _fail(str(exc)) from None
    else:
        for key in ("A", "B", "C", "E", "friction"):
            if key not in raw:
                raise _fail(f"plant.{key}: missing (a custom plant needs A, B, C, E, params and friction)")
        names = list(over)
        try:
            A = _parse_matrix(raw["A"], "plant.A", names)
            B = _parse_matrix(raw["B"], "plant.B", names, column=True)
            C = _parse_matrix(raw["C"], "plant.C", names)
            E = _parse_matrix(raw["E"], "plant.E", names)
            Bf = _parse_matrix(raw["Bf"], "plant.Bf", names, column=True) if "Bf" in raw else None
        except ex.ExpressionError as exc:
            raise _fail(str(exc)) from None
        laws = _parse_frictions(raw["friction"], over)
        p = E.shape[0]
        if p > 1 and Bf is None:
            raise _fail(f"plant.Bf: missing (E has {p} rows, one per contact: a plant with p = {p} contacts "
                        "needs Bf, n×p, the columns through which the contact forces act)")
        if Bf is not None and Bf.shape[1] != p:
            raise _fail(f"plant.Bf: {Bf.shape[1]} columns for the {p} contacts of E")
        if len(laws) != p:
            raise _fail(f"plant.friction: {len(laws)} friction law(s) for the {p} contact(s) of E")
        positive = raw.get("positive", [k for k in over if k == "J" or k.startswith("J") or k.startswith("m")])
        if not isinstance(positive, list) or not all(isinstance(p, str) and p in over for p in positive):
            raise _fail(f"plant.positive: expected a list of parameter names, got {_short(positive)}")
        states = raw.get("states", [])
        outputs = raw.get("outputs", [])
        if not isinstance(states, list) or not all(isinstance(s, str) for s in states):
            raise _fail(f"plant.states: expected a list of names, got {_short(states)}")
        if not isinstance(outputs, list) or not all(isinstance(s, str) for s in outputs):
            raise _fail(f"plant.outputs: expected a list of names, got {_short(outputs)}")
        for key, names in (("states", states), ("outputs", outputs)):
            bad = [i for i, s in enumerate(names) if not s.strip() or printable(s, one_line=True) != s]
            if bad:   # a newline or ESC would corrupt a CSV header or the terminal
                raise _fail(f"plant.{key}[{bad[0]}]: expected a name without control characters, got "
                            f"{_short(names[bad[0]])}")
        if states and len(states) != A.shape[0]:
            raise _fail(f"plant.states: {len(states)} names for {A.shape[0]} states")
        try:
            multi = dict(Bf=Bf, Ef=E, frictions=laws) if Bf is not None else {}
            plant = FrictionalPlant(name=str(raw.get("name", "custom")), A=A, B=B, C=C, E=E[0, :], params=over,
                                    friction=laws[0], state_names=tuple(states), output_names=tuple(outputs),
                                    positive=tuple(positive), **multi)
        except PlantError as exc:
            raise _fail(str(exc).replace("custom.", "plant.")) from None
    try:
        plant.numeric()  # validates physical values (J > 0, Fs ≥ Fc, vs > 0, δ > 0, ...)
    except (PlantError, ValueError) as exc:
        raise _fail(str(exc) if str(exc).startswith(("plant.", "plant:")) else f"plant: {exc}") from None
    return plant


#: Gains a designable structure's synthesis computes (S5: the observer gains, KYP LMI [6.18]); a
#: scenario may leave them out.
SYNTHESISED_GAINS = ("L", "k")


def _is_parsed_gain(x: Any) -> bool:
    """True for the parsed form of a gain: a GainRule, a sympy expression, tuples of them."""
    if isinstance(x, (GainRule, sp.Basic)):
        return True
    return isinstance(x, tuple) and bool(x) and all(_is_parsed_gain(y) for y in x)


def _plain(x: Any) -> Any:
    """A gain given in Python as the TOML parser would see it: arrays and tuples as lists,
    NumPy scalars as floats."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return [_plain(y) for y in x]
    if isinstance(x, list):
        return [_plain(y) for y in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def _initial_condition(raw: Any, i: int, xhat_len: int) -> InitialCondition:
    """An initial condition given as a list of numbers (x0; the observer starts at 0) or a dict
    ``{"x0": [...], "xhat0": [...]}``."""
    if isinstance(raw, Mapping):
        extra = set(raw) - {"x0", "xhat0"}
        if extra:
            raise _fail(f"initial[{i}]: unknown key {_short(sorted(extra)[0])}")
        x0, xh = raw.get("x0"), raw.get("xhat0", [0.0] * xhat_len)
    else:
        x0, xh = raw, [0.0] * xhat_len
    try:
        x0v = tuple(_finite(_plain(v), f"initial[{i}].x0") for v in np.asarray(x0, dtype=object).reshape(-1))
        xhv = tuple(_finite(_plain(v), f"initial[{i}].xhat0") for v in np.asarray(xh, dtype=object).reshape(-1))
    except (TypeError, ValueError):
        raise _fail(f"initial[{i}]: expected x0 as a list of numbers, got {_short(raw)}") from None
    return InitialCondition(x0v, xhv)


def _parse_gain(key: str, raw: Any, names: set[str]) -> Any:
    path = f"gains.{key}"
    try:
        if isinstance(raw, dict):
            extra = set(raw) - {"method", "poles", "output", "Q", "R"}
            if extra:
                raise _fail(f"{path}: unknown key {_short(sorted(extra)[0])}")
            method = raw.get("method")
            if method not in ("place", "acker", "lqr"):
                raise _fail(f"{path}.method: expected place, acker or lqr, got {_short(method)}")
            for part in ("poles", "Q"):
                if not isinstance(raw.get(part, []), list):
                    raise _fail(f"{path}.{part}: expected a list, got {_short(raw[part])}")
            poles = []
            for i, pole in enumerate(raw.get("poles", [])):
                if not isinstance(pole, list) or len(pole) != 2:
                    raise _fail(f"{path}.poles[{i}]: expected [re, im], got {_short(pole)}")
                poles.append((ex.parse_expression(pole[0], names, field=f"{path}.poles[{i}][0]"),
                              ex.parse_expression(pole[1], names, field=f"{path}.poles[{i}][1]")))
            if method in ("place", "acker") and not poles:
                raise _fail(f"{path}.poles: {method} needs poles")
            output = raw.get("output")
            if output is not None and (isinstance(output, bool) or not isinstance(output, int)):
                raise _fail(f"{path}.output: expected an output index, got {_short(output)}")
            Q = tuple(ex.parse_expression(q, names, field=f"{path}.Q[{i}]") for i, q in enumerate(raw.get("Q", [])))
            R = ex.parse_expression(raw["R"], names, field=f"{path}.R") if "R" in raw else None
            if method == "lqr" and not Q:
                raise _fail(f"{path}.Q: lqr needs the diagonal of Q")
            return GainRule(method=method, poles=tuple(poles), output=output, Q=Q, R=R)

        def walk(x: Any, p: str, depth: int = 0) -> Any:
            if isinstance(x, list):
                if not x:
                    raise _fail(f"{p}: empty list")
                if depth >= 2:
                    raise _fail(f"{p}: lists nested deeper than a matrix (rows of numbers)")
                return tuple(walk(y, f"{p}[{i}]", depth + 1) for i, y in enumerate(x))
            return ex.parse_expression(x, names, field=p)

        return walk(raw, path)
    except ex.ExpressionError as exc:
        raise _fail(str(exc)) from None


def parse_scenario(data: Mapping[str, Any], *, source: str = "<memory>", evaluate: bool = True) -> Scenario:
    """Build and validate a :class:`Scenario` from parsed TOML data.

    ``evaluate=False`` skips the evaluation of every gain at the defaults (pole placement and
    LQR rules import python-control, ~1 s): for listings of the built-in scenarios, whose gains
    the test suite evaluates."""
    if not isinstance(data, Mapping):
        raise _fail("scenario: expected a table at the top level")
    extra = set(data) - _TOP_KEYS
    if extra:
        raise _fail(f"{sorted(extra)[0]}: unknown key (allowed: {', '.join(sorted(_TOP_KEYS))})")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise _fail(f"name: expected a non-empty string, got {_short(name)}")
    structure = data.get("structure")
    if not isinstance(structure, str) or structure not in STRUCTURES:
        raise _fail(f"structure: unknown structure {_short(structure)} (choose from {', '.join(STRUCTURES)})")
    if "plant" not in data:
        raise _fail("plant: missing")
    plant = _parse_plant(data["plant"])
    spec = get_structure(structure)
    if spec.one_dof:
        num = plant.numeric()
        if num.n != 2 or not np.allclose(num.C, [[1, 0]]) or not np.allclose(num.E, [[0, 1]]):
            raise _fail(f"structure: {structure} needs a 1-DOF plant with x = [position, velocity], "
                        f"C = [1, 0], E = [0, 1] (plant {plant.name} has n = {num.n})")
    if plant.Bf is not None and plant.Bf.shape[1] > 1 and structure not in MULTI_CONTACT_STRUCTURES:
        raise _fail(f"structure: {structure} is a 1-DOF structure; plant {plant.name} has {plant.Bf.shape[1]} "
                    f"friction contacts (choose from {', '.join(MULTI_CONTACT_STRUCTURES)})")
    design_raw = data.get("design", {})
    if not isinstance(design_raw, dict):
        raise _fail(f"design: expected a table, got {_short(design_raw)}")
    design = dict(spec.default_design)
    for k, v in design_raw.items():
        if k in plant.params:
            raise _fail(f"design.{k}: name clashes with a plant parameter of {plant.name}")
        _ascii_name(k, f"design.{k}")
        if not k.isidentifier() or k in ex.ALLOWED_FUNCTIONS or k == "pi":
            raise _fail(f"design.{k}: not a valid parameter name")
        design[k] = _finite(v, f"design.{k}")
    names = set(design) | set(plant.params)
    gains_raw = data.get("gains", {})
    if not isinstance(gains_raw, dict):
        raise _fail(f"gains: expected a table, got {_short(gains_raw)}")
    allowed = spec.gains
    for key in gains_raw:
        if key not in allowed:
            raise _fail(f"gains.{key}: not a gain of structure {structure} (expected {', '.join(allowed)})")
    merged = dict(spec.default_gains) | dict(gains_raw)
    for key in allowed:
        if key not in merged and not (spec.designable and key in SYNTHESISED_GAINS):
            raise _fail(f"gains.{key}: missing (structure {structure} needs {', '.join(allowed)})")
    gains = {key: _parse_gain(key, merged[key], names) for key in allowed if key in merged}
    scale_key = spec.scale
    if scale_key is not None:
        scale_expr = gains[scale_key]
        if not (isinstance(scale_expr, sp.Symbol) and scale_expr.name in design):
            raise _fail(f"gains.{scale_key}: the compensation scale must be a design parameter "
                        f"(e.g. {scale_key} = \"{spec.default_gains.get(scale_key, scale_key)}\")")
    t_end = _finite(data.get("t_end", 30.0), "t_end")
    if not 0 < t_end <= 1e5:
        raise _fail(f"t_end: expected 0 < t_end <= 1e5 s, got {_short(t_end)}")
    initial_raw = data.get("initial", [])
    if not isinstance(initial_raw, list) or not initial_raw:
        raise _fail("initial: expected at least one [[initial]] table with x0")
    n = plant.n
    xhat_len = spec.observer_size(n)
    initial = []
    for i, ic in enumerate(initial_raw):
        if not isinstance(ic, dict):
            raise _fail(f"initial[{i}]: expected a table with x0, got {_short(ic)}")
        extra = set(ic) - {"x0", "xhat0"}
        if extra:
            raise _fail(f"initial[{i}]: unknown key {_short(sorted(extra)[0])}")
        x0 = ic.get("x0")
        if not isinstance(x0, list) or len(x0) != n:
            raise _fail(f"initial[{i}].x0: expected {n} numbers, got {_short(x0)}")
        x0v = tuple(_finite(v, f"initial[{i}].x0") for v in x0)
        xh = ic.get("xhat0", [0.0] * xhat_len)
        if xhat_len == 0 and "xhat0" in ic:
            raise _fail(f"initial[{i}].xhat0: structure {structure} has no observer")
        if not isinstance(xh, list) or len(xh) != xhat_len:
            raise _fail(f"initial[{i}].xhat0: expected {xhat_len} numbers, got {_short(xh)}")
        initial.append(InitialCondition(x0v, tuple(_finite(v, f"initial[{i}].xhat0") for v in xh)))
    comp = None
    comps: tuple[FrictionSpec, ...] = ()
    if "compensation" in data:
        if not spec.compensated:
            raise _fail(f"compensation: structure {structure} has no friction compensation")
        raw_comp = data["compensation"]
        p = 1 if plant.Bf is None else plant.Bf.shape[1]
        if isinstance(raw_comp, list):
            if len(raw_comp) != p:
                raise _fail(f"compensation: {len(raw_comp)} law(s) for the {p} contact(s) of {plant.name}")
            comps = tuple(_parse_friction(r, f"compensation[{i}]", plant.params) for i, r in enumerate(raw_comp))
            comp = comps[0]
        else:
            comp = _parse_friction(raw_comp, "compensation", plant.params)
    for key in ("description", "reference", "notes"):
        if key in data and not isinstance(data[key], str):
            raise _fail(f"{key}: expected a string, got {_short(data[key])}")
    scenario = Scenario(name=name, plant=plant, structure=structure, gains=MappingProxyType(gains),
                        design=MappingProxyType(design), initial=tuple(initial), t_end=t_end,
                        description=str(data.get("description", "")), reference=str(data.get("reference", "")),
                        compensation=comp, source=source, notes=str(data.get("notes", "")), compensations=comps,
                        max_error=data.get("max_error"))
    if evaluate:
        scenario.resolve(partial=True)  # evaluate every gain once at the defaults: errors surface at load time
    return scenario


def as_scenario(scenario: Any) -> Scenario:
    """The one "name, path or Scenario" coercion of the API: a :class:`Scenario` as it is, a
    built-in name or a TOML path (``str`` or ``os.PathLike``) loaded by :func:`load_scenario`.

    Raises
    ------
    ScenarioError
        For anything else (one line naming the type), or from :func:`load_scenario`.

    Examples
    --------
    >>> as_scenario("thesis-6.5-rotating-arm").structure
    'S5'
    >>> as_scenario(42)
    Traceback (most recent call last):
    ...
    workbench.errors.ScenarioError: scenario: expected a name, a path or a Scenario, got int
    """
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, os.PathLike):
        scenario = os.fspath(scenario)
    if not isinstance(scenario, str):
        raise ScenarioError(f"scenario: expected a name, a path or a Scenario, got {type(scenario).__name__}")
    return load_scenario(scenario)


def load_scenario(name_or_path: str | pathlib.Path) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path."""
    text_name = str(name_or_path)
    if text_name in _builtin_paths():
        return get_scenario(text_name)
    if not text_name.strip():
        raise ScenarioError(f"scenario: expected a built-in scenario name ({', '.join(builtin_scenarios())}) "
                            f"or a TOML file, got {text_name!r}")
    path = pathlib.Path(name_or_path)
    if not path.exists():
        raise ScenarioError(f"scenario: {text_name!r} is neither a built-in scenario "
                            f"({', '.join(builtin_scenarios())}) nor an existing file")
    if path.is_dir():
        raise ScenarioError(f"scenario: {text_name!r} is a directory, expected a TOML file")
    if not path.is_file():  # a FIFO would block, /dev/zero would never end
        raise ScenarioError(f"scenario: {text_name!r} is not a regular file, expected a TOML file")
    try:
        with path.open("rb") as fh:
            raw = fh.read(1_000_001)
        if len(raw) > 1_000_000:
            raise ScenarioError(f"scenario: {text_name!r} is larger than 1 MB")
        data = tomllib.loads(raw.decode("utf-8"))
    except ScenarioError:
        raise
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario: {text_name!r} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario: {text_name!r} is not valid TOML ({exc})") from None
    except RecursionError:
        raise ScenarioError(f"scenario: {text_name!r} is nested too deeply to be a scenario") from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        reason = "an integer with thousands of digits" if "integer string conversion" in str(exc) else exc
        raise ScenarioError(f"scenario: {text_name!r} is not valid TOML ({reason})") from None
    except OSError as exc:
        raise ScenarioError(f"scenario: cannot read {text_name!r} ({exc.strerror})") from None
    return parse_scenario(data, source=str(path))


def _builtin_paths() -> dict[str, Any]:
    return builtin_scenario_paths()


def builtin_scenarios() -> list[str]:
    """Names of the built-in scenarios (SPEC §7)."""
    return sorted(_builtin_paths())


def get_scenario(name: str, *, evaluate: bool = True) -> Scenario:
    """The built-in scenario called ``name`` (``evaluate``: see :func:`parse_scenario`)."""
    paths = _builtin_paths()
    if name not in paths:
        raise ScenarioError(f"scenario: unknown built-in {name!r} (choose from {', '.join(sorted(paths))})")
    data = tomllib.loads(paths[name].read_text(encoding="utf-8"))
    return parse_scenario(data, source=f"builtin:{name}", evaluate=evaluate)


def _ascii_name(name: str, field: str) -> None:
    """Refuse a non-ASCII parameter name (look-alikes such as ``𝐊d`` are never merged with
    ``Kd``), naming the character."""
    try:
        ex.check_name(name, field)
    except ex.ExpressionError as exc:
        if ex.non_ascii(name) is not None:
            raise ScenarioError(str(exc)) from None


def parse_param_overrides(items: Iterable[str] | None) -> dict[str, float]:
    """Parse ``--param NAME=VALUE`` strings; one-line error naming the bad item."""
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise ScenarioError(f"--param: expected NAME=VALUE, got {item!r}")
        key, _, value = item.partition("=")
        key = key.strip()
        _ascii_name(key, "--param")
        if not key.isidentifier():
            raise ScenarioError(f"--param: {key!r} is not a parameter name")
        try:
            number = float(value)
        except ValueError:
            raise ScenarioError(f"--param {key}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise ScenarioError(f"--param {key}: non-finite value {value!r}")
        out[key] = number
    return out
