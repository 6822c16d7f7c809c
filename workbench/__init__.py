"""workbench: design and verification of friction compensation for positioning systems.

The nouns and verbs a notebook needs, imported on first use (``import workbench`` itself loads
nothing heavy):

scenarios and structures
    :func:`get_scenario`, :func:`load_scenario`, :func:`builtin_scenarios`, :class:`Scenario`,
    :data:`STRUCTURES`, :func:`get_structure`, :func:`get_plant`
synthesis
    :func:`synthesize`, :class:`GainSet`, :func:`synthesize_gains`
verification
    :func:`closed_loop`, :func:`initial_state`, :class:`ClosedLoop`, :func:`simulate`,
    :class:`Trajectory`, :func:`compute_equilibria`, :func:`steady_state_bound`
the main job and analyses
    :func:`synthesize_and_verify`, :func:`run_verification`, :class:`VerificationReport`,
    :func:`find_cycles`, :func:`bifurcate`, :func:`tune_parameter`, :func:`assert_verified`
sweeps (``workbench.sweep.sweep``) and their summaries
    :func:`robustness_summary`, :func:`plot_map`
errors
    :class:`WorkbenchError`, :class:`InputError`, :class:`NumericalError`

Examples
--------
The §7.5 inexact-compensation loop (S6) rests at an extremal equilibrium ±(α − 1)Fs/Kp:

>>> import workbench as wb
>>> sc = wb.get_scenario("thesis-7.5-inexact")
>>> sc.structure, wb.get_structure(sc.structure).merged
('S6', True)
>>> res = sc.resolve({"Kd": 0.8})
>>> loop = wb.closed_loop(res)
>>> tr = wb.simulate(loop, wb.initial_state(res), sc.t_end)
>>> str(tr.status), round(abs(float(tr.final_state[0])), 4)
('completed', 0.1001)
>>> eq = wb.compute_equilibria(loop)
>>> round(float(eq.bound), 4)
0.1001
"""
from workbench._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "get_scenario": "workbench.models.scenario", "load_scenario": "workbench.models.scenario",
    "builtin_scenarios": "workbench.models.scenario", "Scenario": "workbench.models.scenario",
    "STRUCTURES": "workbench.models.structures", "get_structure": "workbench.models.structures",
    "get_plant": "workbench.models.library",
    "synthesize": "workbench.synthesis.design", "GainSet": "workbench.synthesis.gainset",
    "closed_loop": "workbench.verify.simulation.assemble", "initial_state": "workbench.verify.simulation.assemble",
    "ClosedLoop": "workbench.verify.simulation.loop", "simulate": "workbench.verify.simulation.simulator",
    "Trajectory": "workbench.verify.simulation.trajectory", "compute_equilibria": "workbench.verify.equilibria.sets",
    "steady_state_bound": "workbench.verify.equilibria.sets",
    "synthesize_and_verify": "workbench.pipeline", "run_verification": "workbench.pipeline",
    "synthesize_gains": "workbench.pipeline", "VerificationReport": "workbench.pipeline",
    "find_cycles": "workbench.pipeline", "bifurcate": "workbench.pipeline",
    "tune_parameter": "workbench.pipeline", "assert_verified": "workbench.testing",
    "robustness_summary": "workbench.maps", "plot_map": "workbench.maps",
    "WorkbenchError": "workbench.errors", "InputError": "workbench.errors",
    "NumericalError": "workbench.errors",
}
__all__ = ["__version__", *_EXPORTS]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
