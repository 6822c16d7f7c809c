"""Equilibrium sets of closed loops with p frictional contacts and their steady-state error box.

For the loop of :class:`~workbench.verify.simulation.loop.ClosedLoop` (p contacts),

    ż = A z − B F + s D F̂,     C z = 0 (every contact at rest),

an equilibrium is a state z with forces F ∈ ∏ᵢ [−Fsᵢ⁻, Fsᵢ⁺] (every contact's force in its rest
interval, SPEC §1) and compensation values F̂ⱼ = F̂ⱼ(gⱼ·z) for gⱼ·z ≠ 0, F̂ⱼ = clip(hⱼ·z) at
gⱼ·z = 0.  In the unknowns (z, F, F̂) this is linear except for the graphs of the F̂ⱼ.

* **Without compensation** (S1, S2, or s = 0) the set is the polytope {z : A z = B F, C z = 0,
  F ∈ box}: the bound of every output row o (max and min of o·z) is an LP (``scipy.optimize.
  linprog``, HiGHS), and the result is **exact** (``exact = True``).  For one contact it is the
  closed forms of :mod:`workbench.verify.equilibria.sets` ([3.5], [3.10]–[3.13]).
* **With compensation** the graph of each F̂ⱼ is replaced by its sign-wise hull: for every
  pattern of signs of the gⱼ·z (> 0, < 0, = 0; 3^q patterns) F̂ⱼ lies in the range of that branch
  ([inf g⁺, sup g⁺], its mirror, or the clip range at 0), linear constraints again; the union of
  the 3^q polytopes contains the equilibrium set, so the bound is an **outer bound**
  (``exact = False``).  For a certified S5 design the set is the origin (Theorem 6.4.2 with the
  diagonal multiplier of SPEC §4, p contacts); the pipeline reports that separately.

The answer is a box: for every output row its interval over the set (``intervals``) and
``bound`` = the largest |o·z|.  ``inf`` when an LP is unbounded (a free direction moves an
output), ``nan`` when no equilibrium exists.
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linprog

from workbench.models.friction import kernel_kind
from workbench.verify.simulation.aot import kernels as _kernels
from workbench.verify.simulation.loop import ClosedLoop

K = _kernels()          # the kernels' constants, from the compiled module when built (aot.kernels)
KM = _kernels("units")  # the p-contact unit encoding's, the same way

__all__ = ["MultiEquilibriumBox", "multi_equilibria", "branch_range"]


def branch_range(L: np.ndarray, r: int) -> tuple[float, float]:
    """(inf, sup) of the branch g of row r of a law over s > 0 (SPEC §1 laws: between FC and FS
    for the Stribeck shapes, FC for Coulomb, below FS for the square-root law: the kind's
    ``g_range`` of :data:`workbench.models.friction.KERNEL_KINDS`; sup = inf with a viscous term
    FV > 0, inf = −inf with FV < 0). An unknown kind raises ``ValueError``."""
    row = np.asarray(L[r], dtype=float)
    fv = row[K.FV]
    lo, hi = kernel_kind(row[K.KIND]).g_range(row)   # the kind's range of g − FV·s (models.friction)
    if fv > 0:
        hi = math.inf
    elif fv < 0:
        lo = -math.inf
    return lo, hi


@dataclass(frozen=True)
class MultiEquilibriumBox:
    """The box of the outputs over the equilibrium set of a p-contact loop (module docstring)."""

    intervals: np.ndarray          # (r, 2): min, max of every output row over the set
    rows: np.ndarray               # (r, nz)
    exact: bool
    patterns_feasible: int
    patterns_total: int
    n_lp: int
    force_box: np.ndarray          # (p, 2): the contacts' rest intervals used
    wall_time_s: float
    notes: tuple[str, ...] = field(default=())

    @property
    def bound(self) -> float:
        """Steady-state error bound: max |o·z| over the set and the rows."""
        if not np.all(np.isfinite(self.intervals)) and self.patterns_feasible:
            return math.inf
        if self.patterns_feasible == 0:
            return math.nan
        return float(np.max(np.abs(self.intervals)))

    def to_dict(self) -> dict[str, Any]:
        def num(x: float) -> float | str:
            return float(x) if math.isfinite(x) else str(x)
        return {"equilibrium_bound": num(self.bound),
                "intervals": [[num(a), num(b)] for a, b in self.intervals],
                "exact": self.exact, "method": ("exact polytope (LP)" if self.exact else
                                                 "outer bound: sign-wise hull of every F̂ (LPs)"),
                "patterns_feasible": self.patterns_feasible,
                "patterns_total": self.patterns_total, "n_lp": self.n_lp,
                "rest_intervals": self.force_box.tolist(), "wall_time_s": self.wall_time_s,
                "notes": list(self.notes)}


def multi_equilibria(loop: ClosedLoop, rows: np.ndarray | None = None) -> MultiEquilibriumBox:
    """The output box over the equilibrium set of ``loop`` (module docstring).

    Parameters
    ----------
    loop : ClosedLoop
    rows : (r, nz) array, optional
        Output rows (default: the unit row of ``loop.position_index``).
    """
    t0 = time.perf_counter()
    nz, p = loop.nz, loop.p
    O = (np.eye(nz)[[loop.position_index]] if rows is None
         else np.atleast_2d(np.asarray(rows, float)))
    UP = loop.kernel_data_multi()[7]
    active = [j for j in range(loop.q) if UP[p + j, KM.UP_TYPE] != KM.OFF]
    q = len(active)
    s = loop.comp_scale
    nv = nz + p + q
    # equalities: A z − B F + s D F̂ = 0, C z = 0
    Aeq = np.zeros((nz + p, nv))
    Aeq[:nz, :nz] = loop.A
    Aeq[:nz, nz:nz + p] = -loop.B
    for a, j in enumerate(active):
        Aeq[:nz, nz + p + a] = s * loop.D[:, j]
    Aeq[nz:, :nz] = loop.C
    beq = np.zeros(nz + p)
    fbox = loop.rest_intervals()
    base_bounds = [(None, None)] * nz + [(float(lo), float(hi)) for lo, hi in fbox]
    lo_out = np.full(len(O), np.inf)
    hi_out = np.full(len(O), -np.inf)
    n_lp = 0
    feasible = 0
    patterns = list(itertools.product((1, -1, 0), repeat=q))
    for pat in patterns:
        bounds = list(base_bounds)
        Aub, bub = [], []
        Ae, be = [Aeq], [beq]
        for a, (j, sg) in enumerate(zip(active, pat)):
            L = loop.compensations[j]
            g = np.zeros(nv)
            g[:nz] = loop.G[j]
            if sg == 0:
                Ae.append(g[None])
                be.append(np.zeros(1))
                bounds.append((-L[1, K.FS], L[0, K.FS]))
            else:
                Aub.append(-sg * g)   # sg·(g·z) ≥ 0
                bub.append(0.0)
                r = 0 if sg > 0 else 1
                lo, hi = branch_range(L, r)
                b = (lo, hi) if sg > 0 else (-hi, -lo)
                bounds.append(tuple(None if not math.isfinite(x) else float(x) for x in b))
        kw: dict[str, Any] = dict(A_eq=np.vstack(Ae), b_eq=np.concatenate(be), bounds=bounds,
                                  method="highs")
        if Aub:
            kw.update(A_ub=np.array(Aub), b_ub=np.array(bub))
        ok = False
        for i, o in enumerate(O):
            cvec = np.zeros(nv)
            cvec[:nz] = o
            for sign in (1.0, -1.0):
                res = linprog(sign * cvec, **kw)
                n_lp += 1
                if res.status == 2:      # infeasible pattern
                    break
                ok = True
                if res.status == 3:      # unbounded
                    val = -math.inf
                else:
                    val = float(res.fun)
                if sign > 0:
                    lo_out[i] = min(lo_out[i], val)
                else:
                    hi_out[i] = max(hi_out[i], -val)
            if not ok:
                break
        feasible += ok
    notes = []
    if q:
        notes.append("compensation graphs relaxed to their sign-wise ranges: an outer bound")
    return MultiEquilibriumBox(intervals=np.column_stack([lo_out, hi_out]), rows=O,
                               exact=(q == 0), patterns_feasible=feasible,
                               patterns_total=len(patterns), n_lp=n_lp, force_box=fbox,
                               wall_time_s=time.perf_counter() - t0, notes=tuple(notes))
