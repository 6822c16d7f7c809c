"""Listings of the library plants and the built-in scenarios, without sympy when cached.

``workbench plants`` and ``workbench scenarios`` show a few facts per entry (states,
description; structure, plant, design parameters, reference). Building them means building
every plant symbolically (the Furuta pendulum from its Lagrangian, about 1.5 s) and parsing
every scenario: the rows are kept in the content-keyed cache of :mod:`workbench.cache` (they
change only with the code and the built-in files, which are part of its key), so a warm listing
imports neither sympy nor the plant library. This module imports nothing heavy itself.
"""
from __future__ import annotations

from typing import Any

from workbench.cache import cached

__all__ = ["plant_listing", "scenario_listing"]


def plant_listing() -> list[dict[str, Any]]:
    """One row per library plant (SPEC §6): ``name``, ``states`` (n), ``description``."""
    return cached("plants", [], _plant_rows)


def _plant_rows() -> list[dict[str, Any]]:
    from workbench.models.library import get_plant, plant_names

    rows = []
    for name in plant_names():
        plant = get_plant(name)
        rows.append({"name": name, "states": plant.n, "description": plant.description})
    return rows


def scenario_listing() -> list[dict[str, Any]]:
    """One row per built-in scenario (SPEC §7): ``name``, ``structure``, ``plant`` (its name),
    ``design`` (parameter → default) and ``reference``."""
    return cached("scenarios", [], _scenario_rows)


def _scenario_rows() -> list[dict[str, Any]]:
    from workbench.models.scenario import builtin_scenarios, get_scenario

    rows = []
    for name in builtin_scenarios():
        sc = get_scenario(name, evaluate=False)   # a listing: no gain evaluation (python-control)
        rows.append({"name": name, "structure": sc.structure, "plant": sc.plant.name,
                     "design": dict(sc.design), "reference": sc.reference})
    return rows
