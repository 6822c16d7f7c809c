"""Assemble the closed loop of a scenario, symbolically, into the one form the simulator knows.

Every structure S1–S6 of SPEC §3 reduces to (docs/ARCHITECTURE.md)

    ż = A z − b·F(c·z) + d·s·F̂(g·z),      F̂(0) = clip(h·z, rest interval),

with the true friction F at the contact velocity v = c·z and the compensation F̂ at the velocity
estimate w = g·z. The matrices are built here from the plant's sympy matrices and gain symbols
(:func:`symbolic_closed_loop`; each structure's matrices are its
:meth:`workbench.models.structures.Structure.symbolic`), so the closed loop of a structure is derived once, can be printed
and differentiated, and is lambdified into a fast numeric constructor; the mode vector fields and
their Jacobians follow from this form (A − b F'(v) c + d s F̂'(w) g in slip, the projection
(I − b c/(c b)) in stick), which :mod:`workbench.verify.simulation.simulator` evaluates in compiled code.

| structure | z | closed loop |
|---|---|---|
| S1 | x | u = Ky C x [3.3] |
| S2 | [x, x̂] | u = N x̂, x̂' = A x̂ + B u + K(y − C x̂) [3.10]–[3.12] |
| S3 | [x, x̂] | u = N x̂ + s F̂(E x̂), x̂' = (A − LC + BN) x̂ + LC x [4.7]–[4.11] |
| S4 | [q, q̇, q̂̇] | u = −n1 q − n2 q̂̇ + r F̂(q̂̇), q̂̇' = −(Fv/J) q̂̇ + uc/J + L(q̇ − q̂̇) [5.4]–[5.10] |
| S5 | [x, x̂] | u = N x̂ + s F̂(E x̂ + k(y − C x̂), N x̂), x̂' = (A + BN) x̂ + L(y − C x̂) [6.10]–[6.13] |
| S6 | x | u = −Kp x − Kd ẋ + α F̂(ẋ): merged law F − αF̂ convexified [7.9], [7.10] |

For p friction contacts (structures S1, S2, S3, S5) the same loop has p contact columns and p
compensation rows, ż = A z − B·F(C z) + s·D·F̂(G z): the structure's one construction, whose
symbolic evaluation (:func:`symbolic_closed_loop`) has p columns ``b``, ``d`` and p rows ``c``,
``g``, ``h`` and whose numeric evaluation (``Structure.numeric_loop``) the p-contact loop is built
from (:func:`multi_closed_loop`, :func:`scenario_loop`; the section "p frictional contacts"
below); :func:`closed_loop` gives the one form or the other from the plant's number of contacts.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from workbench.cache import cached
from workbench.cache import enabled as cache_enabled
from workbench.models.scenario import ResolvedScenario, Scenario
from workbench.models.expressions import lambdify_numpy
from workbench.models.structures import STRUCTURES, allocation, compensation_columns, get_structure
from workbench.models.validate import check_count, check_resolved

if TYPE_CHECKING:
    from workbench.verify.simulation.loop import ClosedLoop

__all__ = ["SymbolicLoop", "symbolic_closed_loop", "closed_loop", "one_contact_loop", "loop_factory", "initial_state",
           "state_names", "MULTI_STRUCTURES", "multi_closed_loop", "allocation", "compensation_columns", "scenario_loop"]


@dataclass(frozen=True)
class SymbolicLoop:
    """The closed loop of one structure in plant-parameter and gain symbols."""

    structure: str
    A: sp.ImmutableMatrix
    b: sp.ImmutableMatrix
    c: sp.ImmutableMatrix
    d: sp.ImmutableMatrix
    g: sp.ImmutableMatrix
    h: sp.ImmutableMatrix
    gain_symbols: Mapping[str, sp.Matrix]
    merged: bool
    state_names: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        """Strings of the symbolic matrices (for ``describe --json``)."""
        return {k: [[str(e) for e in row] for row in getattr(self, k).tolist()] for k in ("A", "b", "c", "d", "g", "h")}


def state_names(scenario: Scenario) -> tuple[str, ...]:
    """Names of the closed-loop state z of the scenario's structure."""
    return get_structure(scenario.structure).state_names(scenario.plant.state_names)


def symbolic_closed_loop(scenario: Scenario) -> SymbolicLoop:
    """Derive the closed loop of ``scenario`` symbolically (SPEC §2, §3; table in the module
    docstring): for a plant of p contacts ``b``, ``d`` have p columns and ``c``, ``g``, ``h`` p rows.

    Examples
    --------
    >>> from workbench.models.scenario import get_scenario
    >>> loop = symbolic_closed_loop(get_scenario("two-contact-stage-scenario"))
    >>> loop.b.shape, loop.g.shape
    ((8, 2), (2, 8))
    """
    pl = scenario.plant
    return _symbolic(scenario.structure, pl.A, pl.B, pl.C, pl.E, state_names(scenario), *_friction_port(pl))


def _friction_port(plant: Any) -> tuple[sp.ImmutableMatrix | None, sp.ImmutableMatrix | None]:
    """The plant's friction columns and contact rows (B_f, E_f), or (None, None) for the
    1-contact port B_f = B, E_f = E (the loop's default)."""
    Bf, Ef = getattr(plant, "Bf", None), getattr(plant, "Ef", None)
    if Bf is None or (Bf.shape == plant.B.shape and Bf == plant.B and Ef.shape == plant.E.shape and Ef == plant.E):
        return None, None
    return Bf, Ef


@lru_cache(maxsize=64)
def _symbolic(structure: str, A: sp.ImmutableMatrix, B: sp.ImmutableMatrix, C: sp.ImmutableMatrix,
              E: sp.ImmutableMatrix, names: tuple[str, ...], Bf: sp.ImmutableMatrix | None = None,
              Ef: sp.ImmutableMatrix | None = None) -> SymbolicLoop:
    A, B, C, E = (sp.Matrix(M) for M in (A, B, C, E))
    Bf, Ef = (None, None) if Bf is None else (sp.Matrix(Bf), sp.Matrix(Ef))
    Acl, b, c, d, g, h, gains, merged = get_structure(structure).symbolic(A, B, C, E, Bf, Ef)
    im = sp.ImmutableMatrix
    return SymbolicLoop(structure=structure, A=im(Acl), b=im(b), c=im(c), d=im(d), g=im(g), h=im(h),
                        gain_symbols=gains, merged=merged, state_names=names)


@lru_cache(maxsize=64)
def _lambdified(structure: str, A: sp.ImmutableMatrix, B: sp.ImmutableMatrix, C: sp.ImmutableMatrix,
                E: sp.ImmutableMatrix, names: tuple[str, ...], params: tuple[str, ...],
                *port: sp.ImmutableMatrix | None) -> tuple[Callable, list[sp.Symbol]]:
    loop = _symbolic(structure, A, B, C, E, names, *port)
    gain_syms = [s for M in loop.gain_symbols.values() for s in M]
    plant_syms = [sp.Symbol(p, real=True) for p in params]
    args = plant_syms + gain_syms
    fn = lambdify_numpy(args, [loop.A, loop.b, loop.c, loop.d, loop.g, loop.h], cse=True)
    return fn, gain_syms


def closed_loop(resolved: ResolvedScenario) -> Any:
    """The numeric closed loop of a resolved scenario, for any number of friction contacts: the
    :class:`~workbench.verify.simulation.loop.ClosedLoop` of one contact, or for p > 1 the
    p-contact :class:`~workbench.verify.simulation.loop.ClosedLoop` of :func:`scenario_loop`
    (S1, S2, S3, S5).

    Examples
    --------
    >>> from workbench.models.scenario import get_scenario
    >>> closed_loop(get_scenario("two-contact-stage-scenario").resolve()).p
    2
    """
    from workbench.verify.simulation.loop import ClosedLoop

    sc = check_resolved(resolved).scenario
    if resolved.plant.contacts > 1:
        return scenario_loop(resolved)
    plant = sc.plant
    params = tuple(plant.params)
    fn, gain_shapes, merged = _numeric_form(sc.structure, plant.A, plant.B, plant.C, plant.E, state_names(sc),
                                            params, *_friction_port(plant))
    values: list[float] = [resolved.plant.params[p] for p in params]
    for key, shape in gain_shapes:
        value = np.atleast_2d(np.asarray(resolved.gains[key], dtype=float))
        if value.shape != shape:
            value = value.reshape(shape)
        values += list(value.ravel())
    A, b, c, d, g, h = (np.atleast_2d(np.asarray(x, dtype=float)) for x in fn(*values))
    scale_key = get_structure(sc.structure).scale
    scale = float(resolved.gains[scale_key]) if scale_key else 0.0
    return ClosedLoop(
        A=A, b=b.ravel(), c=c.ravel(), friction=resolved.plant.friction.kernel_params(),
        d=d.ravel(), g=g.ravel(), h=h.ravel(), compensation=resolved.compensation.kernel_params(),
        comp_scale=scale, merged=merged, position_index=0, state_names=state_names(sc))


@lru_cache(maxsize=64)
def _numeric_form(structure: str, A: sp.ImmutableMatrix, B: sp.ImmutableMatrix, C: sp.ImmutableMatrix,
                  E: sp.ImmutableMatrix, names: tuple[str, ...], params: tuple[str, ...],
                  *port: sp.ImmutableMatrix | None) -> tuple[Callable, tuple[tuple[str, tuple[int, int]], ...], bool]:
    """``(fn, gain_shapes, merged)``: the lambdified closed-loop matrices ``fn(*plant values, *gain
    entries)``, the gains in argument order with their shapes, and whether the loop is merged.

    The source code lambdify generates is kept in the content-keyed cache (workbench.cache; key:
    the structure and the plant's symbolic matrices, state and parameter names; ``port``: the
    friction columns and contact rows when they are not the 1-contact port B, E), so a warm
    process compiles that same code instead of deriving the loop and lambdifying it again; the
    function is the same code, so its numbers are the same bit for bit."""
    parts = {"structure": structure, "plant": [sp.srepr(M) for M in (A, B, C, E)], "names": list(names),
             "params": list(params)}
    if any(M is not None for M in port):
        parts["port"] = [sp.srepr(M) for M in port]
    entry = cached("closed-loop", parts, lambda: _lambdified_source(structure, A, B, C, E, names, params, *port)) \
        if cache_enabled() else None
    if entry is None:     # no cache, or code that needs more than numpy: lambdify's own function
        fn, _ = _lambdified(structure, A, B, C, E, names, params, *port)
        loop = _symbolic(structure, A, B, C, E, names, *port)
        return fn, tuple((k, tuple(M.shape)) for k, M in loop.gain_symbols.items()), loop.merged
    source, gain_shapes, merged = entry
    return _compile_numpy_function(source), tuple((k, tuple(sh)) for k, sh in gain_shapes), merged


def _compile_numpy_function(source: str) -> Callable:
    """The function ``_lambdifygenerated`` of lambdify's ``source``, in numpy's namespace (the
    namespace lambdify gives it with ``modules=[np]``)."""
    namespace = dict(vars(np))
    exec(compile(source, "<workbench closed loop>", "exec"), namespace)  # noqa: S102 - code lambdify wrote
    return namespace["_lambdifygenerated"]


def _lambdified_source(structure: str, A: sp.ImmutableMatrix, B: sp.ImmutableMatrix, C: sp.ImmutableMatrix,
                       E: sp.ImmutableMatrix, names: tuple[str, ...], params: tuple[str, ...],
                       *port: sp.ImmutableMatrix | None) -> tuple[Any, ...] | None:
    """(lambdify's source of the loop matrices, [(gain, shape)], merged) for the cache; None when
    that code needs more than numpy's namespace and the builtins."""
    import builtins
    import inspect

    fn, _ = _lambdified(structure, A, B, C, E, names, params, *port)
    source = inspect.getsource(fn)
    code = compile(source, "<workbench closed loop>", "exec")
    known = set(vars(np)) | set(vars(builtins))
    bodies = [c for c in code.co_consts if inspect.iscode(c)]   # the function's code (the module only defines it)
    if fn.__name__ != "_lambdifygenerated" or set(code.co_names) != {fn.__name__} or len(bodies) != 1 \
            or any(inspect.iscode(c) for c in bodies[0].co_consts) or not set(bodies[0].co_names) <= known:
        return None
    loop = _symbolic(structure, A, B, C, E, names, *port)
    return source, [[k, list(M.shape)] for k, M in loop.gain_symbols.items()], bool(loop.merged)


def one_contact_loop(resolved: ResolvedScenario, analysis: str) -> "ClosedLoop":
    """:func:`closed_loop` for an analysis that handles one friction contact only (``analysis``
    names it in the error): a ``ValueError`` naming the plant and its p for p > 1."""
    if resolved.plant.contacts > 1:
        sc = resolved.scenario
        raise ValueError(f"plant: {sc.plant.name} has {resolved.plant.contacts} friction contacts; {analysis} "
                         "handles one contact (p contacts: describe, simulate, orbits, synthesize, verify, "
                         "synthesize-and-verify; in Python closed_loop, simulate, find_cycles, run_verification)")
    return closed_loop(resolved)


def initial_state(resolved: ResolvedScenario, index: int = 0) -> np.ndarray:
    """The closed-loop initial state z0 of the scenario's ``index``-th initial condition."""
    ic = check_resolved(resolved).scenario.initial[check_count("index", index, lo=0, hi=len(resolved.scenario.initial) - 1)]
    return np.array(list(ic.x0) + list(ic.xhat0), dtype=float)


def loop_factory(scenario: Scenario, name: str, base: Mapping[str, float] | None = None,
                 gains: Mapping[str, Any] | None = None, *, contacts: str = "one") -> Callable[[float], "ClosedLoop"]:
    """``p ↦ ClosedLoop`` with design (or plant) parameter ``name`` set to ``p`` (for continuation).

    ``contacts="one"`` refuses a p-contact scenario (:func:`one_contact_loop`, for the analyses
    of one contact); ``"any"`` gives its p-contact loop (:func:`closed_loop`)."""
    base = dict(base or {})
    if name not in scenario.names():
        raise ValueError(f"param-name: {name!r} is not a design or plant parameter of {scenario.name}")
    if contacts not in ("one", "any"):
        raise ValueError(f"contacts: expected 'one' or 'any', got {contacts!r}")

    def factory(p: float) -> "ClosedLoop":
        res = scenario.resolve(base | {name: float(p)}, gains=gains)
        return closed_loop(res) if contacts == "any" else one_contact_loop(res, "this continuation")

    return factory


# ----------------------------------------------------------------------------------------------
# p frictional contacts (SPEC §2, §3): the numeric closed loops S1, S2, S3, S5
# ----------------------------------------------------------------------------------------------
#
# Plant ẋ = A x − B_f F(E_f x) + B u, y = C x (B: n×1 input, B_f: n×p, E_f: p×n). The linear
# part of the loop (the observer carrying the compensation through the friction columns, the
# allocation Γ = B⁺B_f, the rest rows h = B_f⁺BN) is the structure's own construction evaluated
# in NumPy (:meth:`workbench.models.structures.Structure.numeric_loop`, the numeric value of
# :func:`symbolic_closed_loop`; also used by ``workbench.synthesis.lti.closed_loop_ss``); here
# the friction laws are attached. S4 and S6 are
# 1-DOF structures (one contact by construction) and have no p-contact form.

MULTI_STRUCTURES = tuple(s.id for s in STRUCTURES.values() if s.multi_contact)


def multi_closed_loop(num: Any, structure: str, gains: Mapping[str, Any], *,
                      compensations: Sequence[np.ndarray] | None = None, scale: float = 1.0,
                      state_names: Sequence[str] = ()) -> "ClosedLoop":
    """The p-contact :class:`~workbench.verify.simulation.loop.ClosedLoop` of ``structure`` for a numeric plant ``num`` (attributes
    A, B, C, Bf, Ef, frictions as :class:`workbench.models.plant.NumericPlant`).

    gains: S1 ``Ky`` (1×m); S2 ``N`` (1×n), ``K`` (n×m); S3 ``N``, ``L``; S5 ``N``, ``L``,
    ``k`` (p×m).  ``compensations``: the p compensation laws' kernel params (default: the plant's
    laws); ``scale``: the compensation scale s.
    """
    from workbench.verify.simulation.loop import ClosedLoop

    A = np.asarray(num.A, float)
    Bf = np.asarray(num.Bf, float).reshape(A.shape[0], -1)
    p = Bf.shape[1]
    laws = np.array([law.kernel_params() for law in num.frictions]).reshape(p, 2, 6)
    M = get_structure(structure).numeric_loop(A, num.B, num.C, Bf, num.Ef, gains)
    if M.D is None:
        return ClosedLoop(A=M.A, B=M.B, C=M.C, frictions=laws, state_names=tuple(state_names))
    comps = laws if compensations is None else np.array(compensations, float).reshape(p, 2, 6)
    return ClosedLoop(A=M.A, B=M.B, C=M.C, frictions=laws, D=M.D, G=M.G, H=M.H, compensations=comps,
                      comp_scale=float(scale), state_names=tuple(state_names))


def scenario_loop(resolved: Any) -> "ClosedLoop":
    """The p-contact :class:`~workbench.verify.simulation.loop.ClosedLoop` of a resolved scenario (any number of contacts; structures
    S1, S2, S3, S5), with the compensation laws of ``resolved.compensations``."""
    sc = resolved.scenario
    comps = getattr(resolved, "compensations", ()) or (resolved.compensation,)
    scale = float(resolved.gains["scale"]) if "scale" in resolved.gains else 0.0
    loop = multi_closed_loop(resolved.plant, sc.structure, resolved.gains,
                             compensations=[c.kernel_params() for c in comps], scale=scale,
                             state_names=get_structure(sc.structure).state_names(sc.plant.state_names))
    C = np.atleast_2d(np.asarray(resolved.plant.C, float))
    rows = np.zeros((C.shape[0], loop.nz))
    rows[:, :C.shape[1]] = C
    return replace(loop, output_rows=rows)
