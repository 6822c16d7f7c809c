"""Where the built-in scenario files are: the one home of that folder, importing nothing heavy
(the scenario loader, the listings of :mod:`workbench.models.catalog` and the cache keys of the
CLI all ask here)."""
from __future__ import annotations

import pathlib

__all__ = ["SCENARIO_FOLDER", "builtin_scenario_paths"]

#: folder of the built-in scenario files (``<name>.toml``)
SCENARIO_FOLDER = pathlib.Path(__file__).resolve().parent / "library" / "scenarios"


def builtin_scenario_paths() -> dict[str, pathlib.Path]:
    """Built-in scenario name → its TOML file (SPEC §7)."""
    return {p.name[:-5]: p for p in SCENARIO_FOLDER.iterdir() if p.name.endswith(".toml")}
