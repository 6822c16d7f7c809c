"""Assemble the closed loop of a scenario, symbolically, into the one form the simulator knows.

Every structure S1–S6 of SPEC §3 reduces to (docs/ARCHITECTURE.md)

    ż = A z − b·F(c·z) + d·s·F̂(g·z),      F̂(0) = clip(h·z, rest interval),

with the true friction F at the contact velocity v = c·z and the compensation F̂ at the velocity
estimate w = g·z. The matrices are built here from the plant's sympy matrices and gain symbols
(:func:`symbolic_closed_loop`), so the closed loop of a structure is derived once, can be printed
and differentiated, and is lambdified into a fast numeric constructor; the mode vector fields and
their Jacobians follow from this form (A − b F'(v) c + d s F̂'(w) g in slip, the projection
(I − b c/(c b)) in stick), which :mod:`workbench.verify.simulate` evaluates in compiled code.

| structure | z | closed loop |
|---|---|---|
| S1 | x | u = Ky C x [3.3] |
| S2 | [x, x̂] | u = N x̂, x̂' = A x̂ + B u + K(y − C x̂) [3.10]–[3.12] |
| S3 | [x, x̂] | u = N x̂ + s F̂(E x̂), x̂' = (A − LC + BN) x̂ + LC x [4.7]–[4.11] |
| S4 | [q, q̇, q̂̇] | u = −n1 q − n2 q̂̇ + r F̂(q̂̇), q̂̇' = −(Fv/J) q̂̇ + uc/J + L(q̇ − q̂̇) [5.4]–[5.10] |
| S5 | [x, x̂] | u = N x̂ + s F̂(E x̂ + k(y − C x̂), N x̂), x̂' = (A + BN) x̂ + L(y − C x̂) [6.10]–[6.13] |
| S6 | x | u = −Kp x − Kd ẋ + α F̂(ẋ): merged law F − αF̂ convexified [7.9], [7.10] |
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from workbench.models.scenario import ResolvedScenario, Scenario

if TYPE_CHECKING:
    from workbench.verify.closed_loop import ClosedLoop

__all__ = ["SymbolicLoop", "symbolic_closed_loop", "closed_loop", "loop_factory", "initial_state",
           "state_names"]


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


def _gsym(name: str, rows: int, cols: int) -> sp.Matrix:
    return sp.Matrix(rows, cols, lambda i, j: sp.Symbol(f"{name}_{i}_{j}", real=True))


def state_names(scenario: Scenario) -> tuple[str, ...]:
    """Names of the closed-loop state z of the scenario's structure."""
    plant = scenario.plant
    x = list(plant.state_names)
    if scenario.structure in ("S2", "S3", "S5"):
        return tuple(x + [f"est. {s}" for s in x])
    if scenario.structure == "S4":
        return tuple(x + ["est. rate [rad/s]"])
    return tuple(x)


def symbolic_closed_loop(scenario: Scenario) -> SymbolicLoop:
    """Derive the closed loop of ``scenario`` symbolically (SPEC §3; table in the module docstring)."""
    return _symbolic(scenario.structure, scenario.plant.A, scenario.plant.B, scenario.plant.C, scenario.plant.E,
                     state_names(scenario))


@lru_cache(maxsize=64)
def _symbolic(structure: str, A: sp.ImmutableMatrix, B: sp.ImmutableMatrix, C: sp.ImmutableMatrix,
              E: sp.ImmutableMatrix, names: tuple[str, ...]) -> SymbolicLoop:
    n, m = A.shape[0], C.shape[0]
    A, B, C, E = (sp.Matrix(M) for M in (A, B, C, E))
    Zn, Z1 = sp.zeros(n, n), sp.zeros(n, 1)
    merged = False
    if structure == "S1":
        Ky = _gsym("Ky", 1, m)
        Acl, b, c = A + B * Ky * C, B, E
        d, g, h = sp.zeros(n, 1), sp.zeros(1, n), sp.zeros(1, n)
        gains = {"Ky": Ky}
    elif structure in ("S2", "S3", "S5"):
        N = _gsym("N", 1, n)
        Lk = _gsym("K" if structure == "S2" else "L", n, m)
        Acl = sp.Matrix(sp.BlockMatrix([[A, B * N], [Lk * C, A + B * N - Lk * C]]))
        b = sp.Matrix(sp.BlockMatrix([[B], [Z1]]))
        c = sp.Matrix(sp.BlockMatrix([[E, sp.zeros(1, n)]]))
        gains = {"N": N, ("K" if structure == "S2" else "L"): Lk}
        if structure == "S2":
            d, g, h = sp.zeros(2 * n, 1), sp.zeros(1, 2 * n), sp.zeros(1, 2 * n)
        elif structure == "S3":
            d = b
            g = sp.Matrix(sp.BlockMatrix([[sp.zeros(1, n), E]]))
            h = sp.zeros(1, 2 * n)
        else:
            k = _gsym("k", 1, m)
            gains["k"] = k
            d = b
            g = sp.Matrix(sp.BlockMatrix([[k * C, E - k * C]]))
            h = sp.Matrix(sp.BlockMatrix([[sp.zeros(1, n), N]]))
        del Zn
    elif structure == "S4":
        n1, n2, Lr, Fvo = sp.symbols("n1_0_0 n2_0_0 L_0_0 Fv_obs_0_0", real=True)
        J = 1 / B[1, 0]
        uc = sp.Matrix([[-n1, 0, -n2]])
        top = sp.Matrix(sp.BlockMatrix([[A, Z1]])) + B * uc
        obs = sp.Matrix([[-n1 / J, Lr, -Fvo / J - n2 / J - Lr]])
        Acl = sp.Matrix(sp.BlockMatrix([[top], [obs]]))
        b = sp.Matrix([[B[0, 0]], [B[1, 0]], [0]])
        c = sp.Matrix([[0, 1, 0]])
        d = b
        g = sp.Matrix([[0, 0, 1]])
        h = sp.zeros(1, 3)
        gains = {"n1": sp.Matrix([[n1]]), "n2": sp.Matrix([[n2]]), "L": sp.Matrix([[Lr]]),
                 "Fv_obs": sp.Matrix([[Fvo]])}
    elif structure == "S6":
        Kp, Kd = sp.symbols("Kp_0_0 Kd_0_0", real=True)
        Acl = A + B * sp.Matrix([[-Kp, -Kd]])
        b, c = B, E
        d, g, h = B, E, sp.zeros(1, 2)
        merged = True
        gains = {"Kp": sp.Matrix([[Kp]]), "Kd": sp.Matrix([[Kd]])}
    else:
        raise ValueError(f"structure: unknown structure {structure!r}")
    im = sp.ImmutableMatrix
    return SymbolicLoop(structure=structure, A=im(Acl), b=im(b), c=im(c), d=im(d), g=im(g), h=im(h),
                        gain_symbols=gains, merged=merged, state_names=names)


@lru_cache(maxsize=64)
def _lambdified(structure: str, A: sp.ImmutableMatrix, B: sp.ImmutableMatrix, C: sp.ImmutableMatrix,
                E: sp.ImmutableMatrix, names: tuple[str, ...], params: tuple[str, ...]) -> tuple[Callable, list[sp.Symbol]]:
    loop = _symbolic(structure, A, B, C, E, names)
    gain_syms = [s for M in loop.gain_symbols.values() for s in M]
    plant_syms = [sp.Symbol(p, real=True) for p in params]
    args = plant_syms + gain_syms
    # modules=[np] (the module, not "numpy"): the same printer and code, without sympy's
    # `from numpy import *`, which imports numpy.f2py/ma/random/testing (~0.1 s per process)
    fn = sp.lambdify(args, [loop.A, loop.b, loop.c, loop.d, loop.g, loop.h], modules=[np], cse=True)
    return fn, gain_syms


def closed_loop(resolved: ResolvedScenario) -> "ClosedLoop":
    """The numeric :class:`ClosedLoop` of a resolved scenario."""
    from workbench.verify.closed_loop import ClosedLoop

    sc = resolved.scenario
    if resolved.plant.contacts > 1:
        raise ValueError(f"closed_loop: plant {sc.plant.name} has {resolved.plant.contacts} friction contacts; "
                         "its loop is a MultiClosedLoop (workbench.verify.assemble_multi.scenario_loop)")
    plant = sc.plant
    params = tuple(plant.params)
    fn, gain_syms = _lambdified(sc.structure, plant.A, plant.B, plant.C, plant.E, state_names(sc), params)
    loop_sym = _symbolic(sc.structure, plant.A, plant.B, plant.C, plant.E, state_names(sc))
    values: list[float] = [resolved.plant.params[p] for p in params]
    for key, M in loop_sym.gain_symbols.items():
        value = np.atleast_2d(np.asarray(resolved.gains[key], dtype=float))
        if value.shape != M.shape:
            value = value.reshape(M.shape)
        values += list(value.ravel())
    A, b, c, d, g, h = (np.atleast_2d(np.asarray(x, dtype=float)) for x in fn(*values))
    scale_key = {"S3": "scale", "S5": "scale", "S4": "r", "S6": "alpha"}.get(sc.structure)
    scale = float(resolved.gains[scale_key]) if scale_key else 0.0
    return ClosedLoop(
        A=A, b=b.ravel(), c=c.ravel(), friction=resolved.plant.friction.kernel_params(),
        d=d.ravel(), g=g.ravel(), h=h.ravel(), compensation=resolved.compensation.kernel_params(),
        comp_scale=scale, merged=loop_sym.merged, position_index=0, state_names=state_names(sc))


def initial_state(resolved: ResolvedScenario, index: int = 0) -> np.ndarray:
    """The closed-loop initial state z0 of the scenario's ``index``-th initial condition."""
    ic = resolved.scenario.initial[index]
    return np.array(list(ic.x0) + list(ic.xhat0), dtype=float)


def loop_factory(scenario: Scenario, name: str, base: Mapping[str, float] | None = None,
                 gains: Mapping[str, Any] | None = None) -> Callable[[float], "ClosedLoop"]:
    """``p ↦ ClosedLoop`` with design (or plant) parameter ``name`` set to ``p`` (for continuation)."""
    base = dict(base or {})
    if name not in scenario.names():
        raise ValueError(f"param-name: {name!r} is not a design or plant parameter of {scenario.name}")

    def factory(p: float) -> "ClosedLoop":
        return closed_loop(scenario.resolve(base | {name: float(p)}, gains=gains))

    return factory
