"""Models, the bottom layer: friction laws and their kernel encoding, frictional plants, the
plant library, scenarios and the closed-loop structures S1–S6 (SPEC §1–§3, §6–§7).

Imported lazily (``import workbench.models`` loads neither sympy nor the library).

Examples
--------
>>> from workbench.models import ExponentialStribeck, get_scenario
>>> ExponentialStribeck(Fc=0.4195, Fs=0.5005, vs=0.15, delta=2.0).rest_interval()
(-0.5005, 0.5005)
>>> get_scenario("thesis-6.5-rotating-arm").structure
'S5'
"""
from workbench._lazy import lazy_exports

_EXPORTS = {
    **{name: "workbench.models.friction" for name in (
        "FrictionLaw", "Viscous", "Coulomb", "CoulombStatic", "ExponentialStribeck", "RationalStribeck",
        "SqrtStribeck", "Asymmetric", "ScaledLaw", "LuGre", "law_from_spec", "law_from_dict", "asymmetric",
        "branch_force", "branch_slope", "kernel_force", "kernel_rest_interval", "NoFiniteSectorBound")},
    **{name: "workbench.models.plant" for name in ("FrictionalPlant", "NumericPlant", "FrictionSpec",
                                                    "PlantError")},
    **{name: "workbench.models.library" for name in ("get_plant", "plant_names")},
    **{name: "workbench.models.scenario" for name in (
        "Scenario", "ResolvedScenario", "InitialCondition", "load_scenario", "parse_scenario",
        "get_scenario", "builtin_scenarios", "parse_param_overrides", "ScenarioError")},
    **{name: "workbench.models.structures" for name in ("Structure", "STRUCTURES", "get_structure",
                                                         "register_aspect")},
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
