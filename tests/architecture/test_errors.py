"""One error hierarchy: every workbench exception derives from WorkbenchError through
one of two branches, the historical import paths still work, and the CLI exits by branch."""
from __future__ import annotations

import importlib

import pytest
import typer

from workbench import errors
from workbench.cli import guarded

#: Every exception class workbench defines, with the module(s) that re-export it for old imports.
HOMES = {
    "PlantError": ["workbench.models.plant"],
    "ScenarioError": ["workbench.models.scenario"],
    "ExpressionError": ["workbench.models.expressions"],
    "NoFiniteSectorBound": ["workbench.models.friction"],
    "GainSetError": ["workbench.synthesis.gainset", "workbench.synthesis"],
    "SweepError": ["workbench.sweep"],
    "MapError": ["workbench.maps"],
    "InputError": ["workbench.cli"],
    "FlowError": ["workbench.verify.orbits.shooting"],
    "ShootingError": ["workbench.verify.orbits.shooting"],
    "ContinuationError": ["workbench.verify.orbits.continuation"],
    "SynthesisError": ["workbench.synthesis.errors", "workbench.synthesis"],
    "OutputError": ["workbench.io"],
    "HybridBVPError": ["workbench.verify.orbits.hybrid_bvp"],
}
INPUT = {"PlantError", "ScenarioError", "ExpressionError", "NoFiniteSectorBound", "GainSetError",
         "SweepError", "MapError", "InputError", "OutputError"}
NUMERICAL = {"FlowError", "ShootingError", "ContinuationError", "SynthesisError", "HybridBVPError"}


@pytest.mark.parametrize("name", sorted(HOMES))
def test_old_homes_re_export_the_one_class(name: str) -> None:
    cls = getattr(errors, name)
    for mod in HOMES[name]:
        assert getattr(importlib.import_module(mod), name) is cls, (mod, name)


@pytest.mark.parametrize("name", sorted(HOMES))
def test_each_class_sits_on_one_branch_and_keeps_its_builtin_base(name: str) -> None:
    cls = getattr(errors, name)
    assert issubclass(cls, errors.WorkbenchError)
    if name in INPUT:
        assert issubclass(cls, errors.InputError) and issubclass(cls, ValueError)
        assert not issubclass(cls, errors.NumericalError)
    else:
        assert name in NUMERICAL
        assert issubclass(cls, errors.NumericalError) and issubclass(cls, RuntimeError)
    assert cls.__doc__ and cls.__doc__.strip()


def test_no_other_exception_class_is_defined_in_workbench() -> None:
    """A new exception class belongs in workbench/errors.py (scan of the source, not a guess)."""
    import ast
    import pathlib

    root = pathlib.Path(errors.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        if path.name == "errors.py" and path.parent == root:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                bases = {getattr(b, "id", getattr(b, "attr", "")) for b in node.bases}
                if any(b.endswith(("Error", "Exception", "Warning")) or b == "NoFiniteSectorBound" for b in bases):
                    offenders.append(f"{path.relative_to(root)}:{node.lineno} {node.name}")
    assert not offenders, offenders


def _exit_status(exc: BaseException) -> int:
    @guarded
    def command() -> None:
        raise exc

    with pytest.raises(typer.Exit) as info:
        command()
    return info.value.exit_code


@pytest.mark.parametrize("exc, code", [
    (errors.ScenarioError("structure: 'S9' is not a structure"), 2),
    (errors.NoFiniteSectorBound("Stribeck law: jump at v = 0"), 2),
    (errors.SynthesisError("A: expected a square matrix", kind="input"), 2),
    (errors.SynthesisError("LMI infeasible", kind="infeasible"), 1),
    (errors.FlowError("Zeno at t = 1.2"), 1),
    (errors.ShootingError("Newton did not converge", residual=1e-3, iterations=30), 1),
    (errors.ContinuationError("no orbit to start from"), 1),
    (FileNotFoundError("no such file 'x.toml'"), 2),
    (ZeroDivisionError("a bug"), 3),
])
def test_cli_exit_status_follows_the_branch(exc: BaseException, code: int, capsys) -> None:
    assert _exit_status(exc) == code
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(exc).splitlines()[0] in err


def test_messages_stay_on_one_line() -> None:
    assert str(errors.ScenarioError("key 'a\nb'")) == "key 'a\\nb'"
    assert str(errors.SynthesisError("infeasible\n  for N")) == "infeasible for N"
    assert errors.NoFiniteSectorBound("jump").reason == "jump"
