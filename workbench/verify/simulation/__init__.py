"""The closed loop and its simulation: the one normal form ``ClosedLoop`` (``loop``),
its assembly from a scenario (``assemble``, ``assemble_multi``), the compiled Filippov
simulator (``_kernels``, ``_kernels_multi``, ``simulator``), trajectories and their
checks (``trajectory``, ``checks``), p contacts (``multi``), sampled-data and LuGre
runs (``sampled``, ``lugre``).

Public names are imported lazily from their modules."""
from workbench._lazy import lazy_exports

_EXPORTS = {
    'ClosedLoop': 'workbench.verify.simulation.loop',
    'mode_code': 'workbench.verify.simulation.loop',
    'mode_name': 'workbench.verify.simulation.loop',
    'FRICTION_MODES': 'workbench.verify.simulation.loop',
    'COMP_MODES': 'workbench.verify.simulation.loop',
    'simulate': 'workbench.verify.simulation.simulator',
    'flow': 'workbench.verify.simulation.simulator',
    'METHODS': 'workbench.verify.simulation.simulator',
    'Event': 'workbench.verify.simulation.trajectory',
    'Trajectory': 'workbench.verify.simulation.trajectory',
    'EVENT_KINDS': 'workbench.verify.simulation.trajectory',
    'SimStatus': 'workbench.verify.simulation.trajectory',
    'EventKind': 'workbench.verify.simulation.trajectory',
    'Mode': 'workbench.verify.simulation.trajectory',
    'simulate_sampled': 'workbench.verify.simulation.sampled',
    'plant_loop': 'workbench.verify.simulation.sampled',
    'controller_form': 'workbench.verify.simulation.sampled',
    'discretise': 'workbench.verify.simulation.sampled',
    'ControllerForm': 'workbench.verify.simulation.sampled',
    'DiscreteController': 'workbench.verify.simulation.sampled',
    'continuous_equivalent': 'workbench.verify.simulation.sampled',
    'OBSERVER_METHODS': 'workbench.verify.simulation.sampled',
    'ENCODER_RESOLUTION': 'workbench.verify.simulation.sampled',
    'LAB_SAMPLE_RATE': 'workbench.verify.simulation.sampled',
    'simulate_lugre': 'workbench.verify.simulation.lugre',
    'lugre_model': 'workbench.verify.simulation.lugre',
    'law_from_kernel': 'workbench.verify.simulation.lugre',
    'default_sigmas': 'workbench.verify.simulation.lugre',
    'MultiClosedLoop': 'workbench.verify.simulation.multi',
    'ContactEvent': 'workbench.verify.simulation.multi',
    'simulate_multi': 'workbench.verify.simulation.multi',
    'flow_multi': 'workbench.verify.simulation.multi',
    'mode_names': 'workbench.verify.simulation.multi',
    'stack_loops': 'workbench.verify.simulation.multi',
    'MultiLoopFlow': 'workbench.verify.simulation.multi',
    'unit_modes': 'workbench.verify.simulation.multi',
    'SymbolicLoop': 'workbench.verify.simulation.assemble',
    'symbolic_closed_loop': 'workbench.verify.simulation.assemble',
    'closed_loop': 'workbench.verify.simulation.assemble',
    'loop_factory': 'workbench.verify.simulation.assemble',
    'initial_state': 'workbench.verify.simulation.assemble',
    'state_names': 'workbench.verify.simulation.assemble',
    'MULTI_STRUCTURES': 'workbench.verify.simulation.assemble_multi',
    'multi_closed_loop': 'workbench.verify.simulation.assemble_multi',
    'allocation': 'workbench.verify.simulation.assemble_multi',
    'scenario_loop': 'workbench.verify.simulation.assemble_multi',
    'RestCheck': 'workbench.verify.simulation.checks',
    'OscillationResult': 'workbench.verify.simulation.checks',
    'trajectory_arrays': 'workbench.verify.simulation.checks',
    'converged_to_rest': 'workbench.verify.simulation.checks',
    'detect_oscillation': 'workbench.verify.simulation.checks',
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
