"""``--help`` shows the units written in the option help texts.

Help texts carry units in brackets ("Wall-time budget [s]", "[rad or m]"). Rendered as rich
markup, a bracketed word is taken for a style tag and silently dropped, so the units vanished
from ``--help`` while the generated docs page still showed them.
"""
from __future__ import annotations

import re

import pytest
from typer.testing import CliRunner

from workbench.cli import app


@pytest.mark.parametrize("command, expected", [
    ("simulate", ["Horizon [s]", "Encoder step [rad or m]", "Delay [samples]", "Wall-time budget [s]"]),
    ("verify", ["Wall-time budget [s]"]),
])
def test_help_keeps_the_bracketed_units(command: str, expected: list[str]) -> None:
    result = CliRunner().invoke(app, [command, "--help"], terminal_width=200)
    assert result.exit_code == 0, result.output
    text = re.sub(r"\s+", " ", result.output)  # the help is wrapped: compare on one line
    for phrase in expected:
        assert phrase in text, f"{phrase!r} missing from `workbench {command} --help`"
