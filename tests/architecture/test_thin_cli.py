"""The command line is thin: ``workbench/cli.py`` parses, calls one library function per
command and prints. Its workbench imports (module level and lazy ones inside functions alike)
are the pipeline, io, plots, errors and cache, plus the application modules that are each the
library function of their command (rate, firmware, chart, pareto, sweep, maps, identify.report) and the
shared option defaults (synthesis.defaults); never the rest of the layers below the pipeline
(models, synthesis, verify) nor the report's internals."""
from __future__ import annotations

import ast
import pathlib

import workbench

CLI = pathlib.Path(workbench.__file__).parent / "cli.py"

#: the modules the CLI may import from
ALLOWED = {"workbench.pipeline", "workbench.io", "workbench.plots", "workbench.errors", "workbench.cache",
           # one application module per command that is not the pipeline's
           "workbench.rate", "workbench.firmware", "workbench.chart", "workbench.pareto", "workbench.sweep",
           "workbench.maps",
           "workbench.identify.report",
           # the option defaults shared with the Python API (NumPy only): read when the CLI is
           # imported, so importing the pipeline there would slow every command's start-up
           "workbench.synthesis.defaults"}


def _cli_imports(source: str) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "workbench"}
        elif isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").split(".")[0] == "workbench"):
            out.add(node.module if not node.level else f"workbench.{node.module or ''}".rstrip("."))
    return out


def test_cli_imports_only_the_front_modules():
    extra = _cli_imports(CLI.read_text()) - ALLOWED
    assert not extra, f"cli.py reaches below the pipeline: {sorted(extra)} (call a pipeline function instead)"


def test_the_check_sees_lazy_and_relative_imports():
    # the check itself: an import inside a function and a relative one are both seen
    src = "def f():\n    from workbench.verify.budget import x\n    from .models import y\n"
    assert _cli_imports(src) == {"workbench.verify.budget", "workbench.models"}
