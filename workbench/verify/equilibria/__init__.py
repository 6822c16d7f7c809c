"""Equilibrium sets: closed forms per structure and the general computation (``sets``),
p contacts (``multi``).

Public names are imported lazily from their modules."""
from workbench._lazy import lazy_exports

_EXPORTS = {
    'EquilibriaStatus': 'workbench.verify.equilibria.sets',
    'signed_force': 'workbench.verify.equilibria.sets',
    'rest_interval_from_kernel': 'workbench.verify.equilibria.sets',
    'min_branch_slope': 'workbench.verify.equilibria.sets',
    'EquilibriumPiece': 'workbench.verify.equilibria.sets',
    'EquilibriumSet': 'workbench.verify.equilibria.sets',
    'flexible_servo_set': 'workbench.verify.equilibria.sets',
    'observer_feedback_set': 'workbench.verify.equilibria.sets',
    'full_order_observer_set': 'workbench.verify.equilibria.sets',
    'reduced_order_observer_set': 'workbench.verify.equilibria.sets',
    'spr_design_set': 'workbench.verify.equilibria.sets',
    'pd_compensation_set': 'workbench.verify.equilibria.sets',
    'compute_equilibria': 'workbench.verify.equilibria.sets',
    'steady_state_bound': 'workbench.verify.equilibria.sets',
    'steady_state_report': 'workbench.verify.equilibria.sets',
    'THESIS_5_5': 'workbench.verify.equilibria.sets',
    's4_critical_gains': 'workbench.verify.equilibria.sets',
    's4_bound_vs_L': 'workbench.verify.equilibria.sets',
    'PerturbationStudy': 'workbench.verify.equilibria.sets',
    'perturbation_stability': 'workbench.verify.equilibria.sets',
    'MultiEquilibriumBox': 'workbench.verify.equilibria.multi',
    'multi_equilibria': 'workbench.verify.equilibria.multi',
    'branch_range': 'workbench.verify.equilibria.multi',
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
