"""The layering of docs/ARCHITECTURE.md, checked from the imports.

Every ``import`` / ``from … import`` in workbench/ counts, including the lazy ones inside
functions (a lazy import is still a dependency, only a later one). The picture:

    cli                                            (6)
    maps, chart, testing  →  sweep                 (5, application: maps and chart read sweeps)
    pipeline, report, plots, firmware, rate, pareto (4)
    synthesis        verify                        (3, side by side: neither imports the other;
                     orbits → equilibria → simulation → budget inside verify)
    models                                         (2)
    errors, io, style, _lazy, cache, deadline      (1, foundation)
"""
from __future__ import annotations

import ast
import pathlib

import pytest

import workbench

ROOT = pathlib.Path(workbench.__file__).parent

#: Layer of each top-level unit (a package counts as one unit); higher may import lower.
LAYERS = {
    "errors": 1, "io": 1, "style": 1, "_lazy": 1, "cache": 1, "deadline": 1,
    "models": 2,
    "synthesis": 3, "verify": 3,
    "report": 4, "pipeline": 4, "plots": 4, "firmware": 4, "rate": 4, "identify": 4, "pareto": 4,
    "sweep": 5, "maps": 5, "chart": 5, "testing": 5,
    "cli": 6,
    "__init__": 0,  # the package's lazy public face may name anything (module __getattr__)
}
SIDE_BY_SIDE = {("synthesis", "verify"), ("verify", "synthesis")}
#: Layers inside ``verify`` (its subpackages and the shared ``budget`` module); the package's
#: lazy public face (``verify/__init__``) may name anything.
VERIFY_LAYERS = {"budget": 0, "simulation": 1, "equilibria": 2, "orbits": 3}
#: Order inside the application layer 5: maps and chart read a sweep's results, not the reverse.
APPLICATION_ORDER = {"sweep": 0, "maps": 1, "chart": 1, "testing": 1}
#: Import cycles that exist today, each with the reason; the test fails when one disappears
#: (then delete it here) or a new one appears. None today: keep it that way.
KNOWN_CYCLES: set[frozenset[str]] = set()


def _module(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports() -> dict[str, set[str]]:
    """module → the workbench modules it imports (``from pkg import name`` counts as pkg.name
    when that is a module, else pkg)."""
    modules = {_module(p): p for p in ROOT.rglob("*.py")}
    out: dict[str, set[str]] = {}
    for mod, path in modules.items():
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.split(".")[0] == "workbench"}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                if base.split(".")[0] != "workbench":
                    continue
                for a in node.names:
                    if base == "workbench" and a.name == "__version__":
                        continue  # a constant of the package, not its public face
                    deps.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
        out[mod] = {d for d in deps if d in modules and d != mod}
    return out


def _unit(mod: str) -> str:
    parts = mod.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def test_every_unit_has_a_layer():
    units = {_unit(m) for m in _imports()}
    assert units <= set(LAYERS), f"put {sorted(units - set(LAYERS))} into LAYERS and docs/ARCHITECTURE.md"


def _upward_between_units(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for mod, deps in graph.items():
        for dep in deps:
            a, b = _unit(mod), _unit(dep)
            if a == "__init__" or a == b:
                continue
            if LAYERS[b] > LAYERS[a] or (a, b) in SIDE_BY_SIDE:
                bad.append(f"{mod} imports {dep}")
    return bad


def test_no_module_imports_one_above_it():
    bad = _upward_between_units(_imports())
    assert not bad, bad


def _verify_part(mod: str) -> str | None:
    parts = mod.split(".")
    if len(parts) < 3 or parts[1] != "verify":
        return None
    return parts[2]


def _upward_inside_verify(graph: dict[str, set[str]]) -> list[str]:
    bad = []
    for mod, deps in graph.items():
        a = _verify_part(mod)
        if a is None:
            continue
        for dep in deps:
            b = _verify_part(dep)
            if b is not None and a != b and VERIFY_LAYERS[b] > VERIFY_LAYERS[a]:
                bad.append(f"{mod} imports {dep}")
    return bad


def test_verify_subpackages_import_downwards():
    """simulation < equilibria < orbits (and budget below them): the p-contact flow, the
    equilibrium sets and the search each sit on the layer they use."""
    parts = {_verify_part(m) for m in _imports()} - {None}
    assert parts <= set(VERIFY_LAYERS), f"put {sorted(parts - set(VERIFY_LAYERS))} into VERIFY_LAYERS"
    bad = _upward_inside_verify(_imports())
    assert not bad, bad


def _against_application_order(graph: dict[str, set[str]]) -> list[str]:
    return [f"{mod} imports {dep}" for mod, deps in graph.items() for dep in deps
            if _unit(mod) in APPLICATION_ORDER and _unit(dep) in APPLICATION_ORDER and _unit(mod) != _unit(dep)
            and APPLICATION_ORDER[_unit(dep)] >= APPLICATION_ORDER[_unit(mod)]]


def test_application_layer_order():
    bad = _against_application_order(_imports())
    assert not bad, bad


@pytest.mark.parametrize("mod, dep, check", [
    # inside verify: each subpackage importing the one above it
    ("workbench.verify.simulation.loop", "workbench.verify.orbits.shooting", _upward_inside_verify),
    ("workbench.verify.simulation.multi", "workbench.verify.equilibria.sets", _upward_inside_verify),
    ("workbench.verify.equilibria.sets", "workbench.verify.orbits.search", _upward_inside_verify),
    ("workbench.verify.budget", "workbench.verify.simulation.simulator", _upward_inside_verify),
    # the application layer: sweep reading maps or chart
    ("workbench.sweep", "workbench.maps", _against_application_order),
    ("workbench.sweep", "workbench.chart", _against_application_order),
    # between units: models on verify, synthesis beside verify, pipeline on sweep
    ("workbench.models.scenario", "workbench.verify.simulation.loop", _upward_between_units),
    ("workbench.synthesis.kyp", "workbench.verify.simulation.loop", _upward_between_units),
    ("workbench.pipeline", "workbench.sweep", _upward_between_units),
])
def test_the_checks_fail_on_a_reversed_import(mod, dep, check):
    """The checks themselves: the real import graph plus one import that goes the wrong way is
    refused, naming that import (the graph as it is passes: the tests above)."""
    graph = {m: set(d) for m, d in _imports().items()}
    assert mod in graph and dep in graph and dep not in graph[mod]
    graph[mod].add(dep)
    assert check(graph) == [f"{mod} imports {dep}"]


def test_package_modules_do_not_import_the_top_level_face():
    """``from workbench import x`` inside the library would go through the lazy public face;
    ``__version__`` (a constant) and submodules (``from workbench import style``) are fine."""
    bad = [f"{m} imports workbench" for m, deps in _imports().items()
           if m != "workbench" and "workbench" in deps]
    assert not bad, bad


def _cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles_beyond_the_known_ones():
    graph = {m: {d for d in deps if _unit(d) != "__init__"} for m, deps in _imports().items()}
    found = set(_cycles(graph))
    assert found == KNOWN_CYCLES, {"new": [sorted(c) for c in found - KNOWN_CYCLES],
                                   "gone (delete from KNOWN_CYCLES)": [sorted(c) for c in KNOWN_CYCLES - found]}


def test_structure_ids_only_in_the_registry():
    """No ``"S1"`` … ``"S6"`` string outside models/structures.py: code asks the
    structure (``get_structure(id).designable`` ...). Docstrings may show them."""
    import re

    pattern = re.compile(r"^S[1-9]$")
    bad = []
    for path in ROOT.rglob("*.py"):
        if path.relative_to(ROOT).as_posix() == "models/structures.py":
            continue
        tree = ast.parse(path.read_text())
        docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                      if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                      and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str) and pattern.match(node.value)
                    and id(node) not in docstrings):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.value!r}")
    assert not bad, bad
