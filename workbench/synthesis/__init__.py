"""Synthesis: SPR/KYP observer gains and Hurwitz controller gains with checked certificates.

Hand-written on top of library code: cvxpy + Clarabel/SCS (LMIs), python-control (place,
LQR), sympy (closed-form rules), NumPy/SciPy (verification); each module docstring states
which parts are ours and which are the libraries'.

Public API (imported lazily, so ``import workbench.synthesis`` does not load cvxpy/sympy):

NumPy level
    :func:`synthesize_observer`, :func:`certify_observer`, :func:`structural_checks`,
    :class:`ObserverDesign` (``kyp``); :func:`verify_certificate`, :class:`Certificate`
    (``certificate``); :func:`place_controller`, :func:`lqr_controller`,
    :func:`lmi_controller`, :func:`check_controller`, :func:`design_controller`,
    :class:`ControllerDesign` (``controller``); :func:`critical_observer_gain`,
    :func:`uniqueness_condition`, :func:`design_reduced_order` (``reduced``).
Plant level
    :func:`synthesize`, :func:`synthesize_reduced_order`, :func:`certify_plant_gains`,
    :func:`box_vertices` (``design``) → :class:`GainSet` (``gainset``).
python-control
    :func:`spr_transfer`, :func:`observer_ss`, :func:`closed_loop_ss` (``lti``; also methods of
    :class:`GainSet`); :func:`is_spr` (``passivity``: strict positive realness of a
    StateSpace/TransferFunction by a scaled KYP LMI, with its margin).
Closed-form rules (sympy)
    ``workbench.synthesis.rules``.
Errors
    :class:`SynthesisError` (a ``ValueError``; ``.to_dict()`` is the JSON error object),
    :class:`GainSetError`, :class:`Check`.
"""
from __future__ import annotations

import importlib
from typing import Any

from .errors import Check, SynthesisError  # light, no heavy imports

_LAZY = {
    "synthesize_observer": "kyp", "certify_observer": "kyp", "structural_checks": "kyp",
    "ObserverDesign": "kyp", "clear_cache": "kyp", "OBJECTIVES": "kyp",
    "verify_certificate": "certificate", "Certificate": "certificate",
    "place_controller": "controller", "lqr_controller": "controller", "lmi_controller": "controller",
    "check_controller": "controller", "design_controller": "controller", "ControllerDesign": "controller",
    "critical_observer_gain": "reduced", "uniqueness_condition": "reduced", "design_reduced_order": "reduced",
    "ReducedOrderDesign": "reduced",
    "synthesize": "design", "synthesize_reduced_order": "design", "certify_plant_gains": "design",
    "box_vertices": "design",
    "GainSet": "gainset", "GainSetError": "gainset",
    "spr_transfer": "lti", "observer_ss": "lti", "closed_loop_ss": "lti",
    "is_spr": "passivity", "SPRResult": "passivity",
    "decay_bound": "kyp", "DecayBound": "kyp", "UnitScaling": "kyp",
    "decay_noise_front": "kyp", "ParetoPoint": "kyp",
}

__all__ = ["Check", "SynthesisError", *_LAZY]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'workbench.synthesis' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value
