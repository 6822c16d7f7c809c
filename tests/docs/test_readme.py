"""The README's promises: its Quick start holds exactly the two set-up commands, every command of
its CLI example exists, and its Python example runs and verifies (a new user copies these)."""
from __future__ import annotations

import os
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, re.M | re.S)
    assert m, f"README has no section {title!r}"
    return m.group(1)


def _blocks(text: str, lang: str = "") -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.M | re.S)


def test_quick_start_has_the_two_commands_and_activation() -> None:
    quick = _section("Quick start")
    blocks = _blocks(quick)
    commands = [ln.split("#")[0].strip() for ln in blocks[0].splitlines() if ln.strip()]
    assert commands == ["make demo", "make test"]
    assert ". .venv/bin/activate" in quick
    make = (ROOT / "Makefile").read_text()
    for target in ("demo", "test", "test-all", "docs", "bench", "lock"):
        assert re.search(rf"^{target}:", make, re.M), target
        if target not in ("demo", "test"):
            assert f"make {target}" in quick, target


def test_cli_example_uses_existing_commands_and_files() -> None:
    from workbench.cli import app
    import typer.main

    names = set(typer.main.get_command(app).commands)
    lines = [ln for ln in _blocks(_section("From the command line"))[0].splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    assert 5 <= len(lines) <= 12
    for ln in lines:
        words = ln.split("#")[0].split()
        assert words[0] == "workbench" and words[1] in names, ln
        for w in words[2:]:
            if w.startswith("examples/"):
                assert (ROOT / w).is_file(), w


def test_structures_table_lists_every_structure_with_its_gains() -> None:
    from workbench.models.structures import STRUCTURES

    table = _section("Closed-loop structures (SPEC §3)")
    for sid, spec in STRUCTURES.items():
        row = next(ln for ln in table.splitlines() if ln.startswith(f"| {sid} |"))
        for gain in spec.gains:
            assert f"`{gain}`" in row, (sid, gain)


def test_friction_table_lists_every_law() -> None:
    from workbench.models.scenario import _FRICTION_KINDS

    table = _section("Friction laws (SPEC §1, `[plant.friction]`)")
    assert {re.match(r"\| `([a-z-]+)`", ln).group(1) for ln in table.splitlines()
            if re.match(r"\| `[a-z-]+`", ln)} == set(_FRICTION_KINDS)


def test_python_example_runs_and_passes(tmp_path: pathlib.Path) -> None:
    code = _blocks(_section("From Python"), "python")[0]
    assert len(code.splitlines()) <= 16
    env = os.environ | {"MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split()[0] == "pass", p.stdout
    assert (tmp_path / "axis-gains.json").is_file()
