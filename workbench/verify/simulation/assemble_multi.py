"""The closed loops S1, S2, S3, S5 of a plant with p frictional contacts (SPEC §2, §3), numerically.

Plant ``ẋ = A x − B_f F(E_f x) + B u``, ``y = C x`` (B: n×1 input, B_f: n×p, E_f: p×n).  The
observer of S3/S5 carries the compensation through the friction columns, so the observer error
keeps the form [6.13] whatever the actuator can reach:

    x̂' = A x̂ + B u − s·B_f F̂(ŵ) + L(y − C x̂),      u = N x̂ + s·Γ F̂(ŵ),

with the allocation Γ = B⁺B_f (least squares; Γⱼ = βⱼ where the contact is actuated,
B_f,ⱼ = βⱼ·B, and 0 where it is not).  Then ė = (A − LC)e − B_f[F(E_f x) − s F̂(ŵ)] as in [6.13],
and z = [x, x̂] has the compensation columns dⱼ = [BΓⱼ; BΓⱼ − B_f,ⱼ] (for p = 1, B_f = B: d = [B; 0],
the 1-contact loop of :mod:`workbench.verify.simulation.assemble`).  ŵ = E_f x̂ (S3) or
E_f x̂ + k(y − C x̂) (S5, k: p×m), and at ŵⱼ = 0 the value clip(hⱼ·z) with hⱼ = [0, (B_f⁺ B N)ⱼ]
(for p = 1: N x̂, [6.11]; any value in the rest interval is admissible, Remark 6.3.1).

| structure | z | loop |
|---|---|---|
| S1 | x | u = Ky C x [3.3] |
| S2 | [x, x̂] | u = N x̂, x̂' = A x̂ + B u + K(y − C x̂) [3.10]–[3.12] |
| S3 | [x, x̂] | as above with ŵ = E_f x̂ [4.7]–[4.11] |
| S5 | [x, x̂] | as above with ŵ = E_f x̂ + k(y − C x̂) [6.10]–[6.13] |

S4 and S6 are 1-DOF structures (one contact by construction) and have no p-contact form.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from workbench.errors import ScenarioError
from workbench.models.structures import STRUCTURES, get_structure, rest_gain

from workbench.verify.simulation.multi import MultiClosedLoop

__all__ = ["MULTI_STRUCTURES", "multi_closed_loop", "allocation", "compensation_columns", "scenario_loop"]

MULTI_STRUCTURES = tuple(s.id for s in STRUCTURES.values() if s.multi_contact)


def allocation(B: np.ndarray, Bf: np.ndarray) -> np.ndarray:
    """Γ = B⁺B_f (1×p for one input): the share of every contact's compensation the actuator
    applies (module docstring)."""
    G, *_ = np.linalg.lstsq(np.asarray(B, float), np.asarray(Bf, float), rcond=None)
    G[np.abs(G) < 1e-12 * max(1.0, float(np.max(np.abs(G))))] = 0.0
    return G


def compensation_columns(B: np.ndarray, Bf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Γ, BΓ, BΓ − B_f): the allocation, the compensation the actuator applies to the plant and
    the part it cannot apply, which the observer carries (module docstring; zero for one contact)."""
    B = np.asarray(B, float).reshape(np.shape(Bf)[0], -1)
    Gam = allocation(B, Bf)
    BG = B @ Gam
    return Gam, BG, BG - np.asarray(Bf, float)


def multi_closed_loop(num: Any, structure: str, gains: Mapping[str, Any], *,
                      compensations: Sequence[np.ndarray] | None = None, scale: float = 1.0,
                      state_names: Sequence[str] = ()) -> MultiClosedLoop:
    """The :class:`MultiClosedLoop` of ``structure`` for a numeric plant ``num`` (attributes
    A, B, C, Bf, Ef, frictions as :class:`workbench.models.plant.NumericPlant`).

    gains: S1 ``Ky`` (1×m); S2 ``N`` (1×n), ``K`` (n×m); S3 ``N``, ``L``; S5 ``N``, ``L``,
    ``k`` (p×m).  ``compensations``: the p compensation laws' kernel params (default: the plant's
    laws); ``scale``: the compensation scale s.
    """
    A = np.asarray(num.A, float)
    B = np.asarray(num.B, float).reshape(A.shape[0], -1)
    C = np.atleast_2d(np.asarray(num.C, float))
    Bf = np.asarray(num.Bf, float).reshape(A.shape[0], -1)
    Ef = np.atleast_2d(np.asarray(num.Ef, float))
    n, m, p = A.shape[0], C.shape[0], Bf.shape[1]
    laws = np.array([law.kernel_params() for law in num.frictions]).reshape(p, 2, 6)
    if structure not in MULTI_STRUCTURES:
        raise ScenarioError(f"structure: {structure} has no p-contact form (choose from "
                         f"{', '.join(MULTI_STRUCTURES)})")

    def gain(key: str, shape: tuple[int, int]) -> np.ndarray:
        if key not in gains:
            raise ValueError(f"gains.{key}: missing (structure {structure})")
        g = np.asarray(gains[key], float)
        if g.size != shape[0] * shape[1]:
            raise ValueError(f"gains.{key}: shape {g.shape}, expected {shape}")
        return g.reshape(shape)

    st = get_structure(structure)
    if not st.full_observer:  # output feedback u = Ky y
        Ky = gain("Ky", (1, m))
        return MultiClosedLoop(A=A + B @ Ky @ C, B=Bf, C=Ef, frictions=laws,
                               state_names=tuple(state_names))
    N = gain("N", (1, n))
    Lk = gain(st.observer_gain, (n, m))
    Acl = np.block([[A, B @ N], [Lk @ C, A + B @ N - Lk @ C]])
    Bz = np.vstack([Bf, np.zeros((n, p))])
    Cz = np.hstack([Ef, np.zeros((p, n))])
    if not st.compensated:
        return MultiClosedLoop(A=Acl, B=Bz, C=Cz, frictions=laws, state_names=tuple(state_names))
    _, plant_cols, observer_cols = compensation_columns(B, Bf)
    D = np.vstack([plant_cols, observer_cols])
    if st.compensation == "estimated":  # F̂ at the estimated velocity Ef x̂
        G = np.hstack([np.zeros((p, n)), Ef])
        H = np.zeros((p, 2 * n))
    else:  # the SPR structure: F̂ at Ef x̂ + k(y − C x̂)
        k = gain("k", (p, m))
        G = np.hstack([k @ C, Ef - k @ C])
        H = np.hstack([np.zeros((p, n)), rest_gain(B, Bf, N)])
    comps = laws if compensations is None else np.array(compensations, float).reshape(p, 2, 6)
    return MultiClosedLoop(A=Acl, B=Bz, C=Cz, frictions=laws, D=D, G=G, H=H, compensations=comps,
                           comp_scale=float(scale), state_names=tuple(state_names))


def scenario_loop(resolved: Any) -> MultiClosedLoop:
    """The :class:`MultiClosedLoop` of a resolved scenario (any number of contacts; structures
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
