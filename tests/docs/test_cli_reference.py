"""The site's CLI reference is generated from the typer app: every command and every option
is on the page, with its help text."""
from __future__ import annotations

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_every_command_and_option_is_in_the_reference() -> None:
    import typer.main

    from workbench.cli import app

    spec = importlib.util.spec_from_file_location("cli_reference", ROOT / "docs" / "site" / "cli_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    page = mod.markdown()
    root = typer.main.get_command(app)
    for name, cmd in root.commands.items():
        section = page.split(f"## `workbench {name}`", 1)[1].split("\n## ", 1)[0]
        for p in cmd.params:
            if getattr(p, "param_type_name", "") == "option" and p.name != "help":
                assert f"`{p.opts[0]}`" in section, (name, p.opts)
                if getattr(p, "help", None):
                    assert " ".join(p.help.split())[:40].replace("|", "\\|") in section, (name, p.opts)
    assert "`--max-error`" in page.split("## `workbench verify`", 1)[1]
