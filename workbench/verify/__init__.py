"""Verification, beside synthesis on top of the models: the closed loop every structure reduces
to, its exact Filippov simulation (compiled), equilibrium sets, periodic orbits (shooting,
Floquet multipliers, search, continuation, bifurcation diagrams, hybrid BVP), sampled-data and
LuGre simulation (SPEC §3–§7).

Imported lazily. Subpackages: ``simulation``, ``equilibria``, ``orbits``.

Examples
--------
A body on a spring with Coulomb friction (unit mass and stiffness, Fc = 0.5) released from
x = 2: every half swing loses 2Fc (2 → −1 → 0), and at x = 0, inside the dead band |x| ≤ Fc
(the equilibrium bound), it sticks for good:

>>> import numpy as np
>>> from workbench.models import Coulomb
>>> from workbench.verify import ClosedLoop, compute_equilibria
>>> from workbench import simulate
>>> loop = ClosedLoop(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([0.0, 1.0]),
...                   np.array([0.0, 1.0]), Coulomb(0.5).kernel_params())
>>> tr = simulate(loop, [2.0, 0.0], 20.0)
>>> round(abs(float(tr.final_state[0])), 9), round(float(compute_equilibria(loop).bound), 9)
(0.0, 0.5)
"""
from workbench._lazy import lazy_exports

_EXPORTS = {
    **{name: "workbench.verify.simulation.loop" for name in ("ClosedLoop", "mode_name", "mode_code")},
    **{name: "workbench.verify.simulation.assemble" for name in ("symbolic_closed_loop", "initial_state",
                                                       "loop_factory", "SymbolicLoop")},
    "flow": "workbench.verify.simulation.simulator",
    "simulate": "workbench.verify.simulation.simulator",
    "closed_loop": "workbench.verify.simulation.assemble",
    **{name: "workbench.verify.simulation.trajectory" for name in ("Trajectory", "Event", "SimStatus", "EventKind", "Mode")},
    **{name: "workbench.verify.simulation.checks" for name in ("detect_oscillation", "converged_to_rest")},
    **{name: "workbench.verify.equilibria.sets" for name in ("compute_equilibria", "EquilibriumSet",
                                                         "EquilibriumPiece", "steady_state_bound")},
    **{name: "workbench.verify.orbits.shooting" for name in ("shoot", "floquet", "monodromy", "PeriodicOrbit",
                                                     "ClosedLoopFlow", "as_flow", "Flow")},
    **{name: "workbench.verify.orbits.search" for name in ("search_cycles", "SearchResult")},
    **{name: "workbench.verify.orbits.continuation" for name in ("continue_orbit", "bifurcation_diagram",
                                                           "tune", "TuningResult")},
    "BifurcationDiagram": "workbench.verify.orbits.bifurcation",
    "simulate_sampled": "workbench.verify.simulation.sampled",
    "simulate_lugre": "workbench.verify.simulation.lugre",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
