"""The CLI reference page, generated from the typer app (so it never drifts from ``--help``).

``markdown()`` returns a Markdown page: one section per command with its help text, arguments
and options (flags, default, help). ``docs/site/build.py`` stages it as
``cli-reference.md``; ``python docs/site/cli_reference.py`` prints it.
"""
from __future__ import annotations

import sys


def _default(param) -> str:
    d = param.default
    if d is None or (isinstance(d, (list, tuple)) and not d) or callable(d):
        return ""
    return f"`{d}`"


def _cell(text: str) -> str:
    return " ".join(str(text or "").split()).replace("|", "\\|")


def markdown() -> str:
    import typer.main

    from workbench.cli import app

    root = typer.main.get_command(app)
    ctx = root.make_context("workbench", [], resilient_parsing=True)
    lines = ["# CLI reference", "",
             "Every command of `workbench` with its arguments and options, generated from the program "
             "itself (the same text as `workbench COMMAND --help`). Exit status, JSON outputs and "
             "schemas: [cli.md](docs/cli.md).", ""]
    for name, cmd in root.commands.items():
        sub = cmd.make_context(name, [], parent=ctx, resilient_parsing=True)
        usage = " ".join(cmd.collect_usage_pieces(sub))
        lines += [f"## `workbench {name}`", "", _cell(cmd.help or cmd.short_help or ""), "",
                  "```", f"workbench {name} {usage}".rstrip(), "```", ""]
        rows = []
        for p in cmd.params:
            if p.name == "help":
                continue
            is_option = getattr(p, "param_type_name", "") == "option"
            flags = ", ".join(f"`{o}`" for o in (list(p.opts) + list(getattr(p, "secondary_opts", []))))
            flags = flags if is_option else f"`{p.name.upper()}`"
            default = "flag" if getattr(p, "is_flag", False) else _default(p)
            rows.append(f"| {flags} | {default} | {_cell(getattr(p, 'help', '') or '')} |")
        if rows:
            lines += ["| argument / option | default | meaning |", "|---|---|---|", *rows, ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(markdown())
