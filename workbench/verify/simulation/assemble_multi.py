"""The closed loops of a plant with p frictional contacts: a name kept for the p-contact part of
:mod:`workbench.verify.simulation.assemble`, where the assembly of every number of contacts
lives (``allocation``, ``compensation_columns``, ``multi_closed_loop``, ``scenario_loop``,
``MULTI_STRUCTURES``; SPEC §2, §3).
"""
from __future__ import annotations

from workbench.verify.simulation.assemble import (MULTI_STRUCTURES, allocation, compensation_columns,
                                                  multi_closed_loop, scenario_loop)

__all__ = ["MULTI_STRUCTURES", "multi_closed_loop", "allocation", "compensation_columns", "scenario_loop"]
