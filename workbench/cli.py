"""The ``workbench`` command line: a thin layer over the library.

Every command that takes a scenario accepts a built-in name or a TOML file and repeatable
``--param NAME=VALUE`` overrides. Bad input prints one line ``error: ...`` on stderr and exits
with status 2 (no traceback, nothing written); ``--json`` prints machine-readable output only.
"""
from __future__ import annotations

import json
import sys
from collections.abc import Callable
from functools import wraps
from typing import Any, Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Design and verify observer-based friction compensation (see README).")

EXIT_PASS, EXIT_FAIL, EXIT_INPUT = 0, 1, 2


class InputError(ValueError):
    """Invalid user input detected by the CLI itself."""


def _print_json(data: Any) -> None:
    typer.echo(json.dumps(data, indent=2, default=_json_default))


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def guarded(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn library errors into one line on stderr and exit status 2."""

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except (ValueError, OSError, KeyError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            typer.echo(f"error: {msg}", err=True)
            raise typer.Exit(EXIT_INPUT) from None
        except KeyboardInterrupt:
            typer.echo("error: interrupted", err=True)
            raise typer.Exit(130) from None
        except Exception as exc:  # a bug, not bad input: still one line, distinct exit status
            typer.echo(f"internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}", err=True)
            raise typer.Exit(3) from None

    return wrapper


def _load(scenario: str, params: Optional[list[str]]) -> tuple[Any, dict[str, float]]:
    from workbench.models.scenario import load_scenario, parse_param_overrides

    sc = load_scenario(scenario)
    overrides = parse_param_overrides(params)
    sc.resolve(overrides)  # validates the names and values before any work starts
    return sc, overrides


ParamOpt = typer.Option(None, "--param", "-p", help="Override a design or plant parameter: NAME=VALUE (repeatable).")
JsonOpt = typer.Option(False, "--json", help="Print JSON only.")


@app.command()
@guarded
def plants(json_out: bool = JsonOpt) -> None:
    """List the library plants (SPEC §6)."""
    from workbench.models.library import get_plant, plant_names

    rows = [{"name": n, "states": get_plant(n).n, "description": get_plant(n).description} for n in plant_names()]
    if json_out:
        _print_json(rows)
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="library plants")
    for col in ("name", "states", "description"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["name"], str(r["states"]), r["description"])
    Console().print(table)


@app.command()
@guarded
def scenarios(json_out: bool = JsonOpt) -> None:
    """List the built-in scenarios (SPEC §7)."""
    from workbench.models.scenario import builtin_scenarios, get_scenario

    rows = []
    for name in builtin_scenarios():
        sc = get_scenario(name)
        rows.append({"name": name, "structure": sc.structure, "plant": sc.plant.name,
                     "design": dict(sc.design), "reference": sc.reference})
    if json_out:
        _print_json(rows)
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="built-in scenarios")
    for col in ("name", "structure", "plant", "design parameters", "reference"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["name"], r["structure"], r["plant"],
                      ", ".join(f"{k}={v:g}" for k, v in r["design"].items()), r["reference"])
    Console().print(table)


def describe_data(scenario: str, params: Optional[list[str]] = None) -> dict[str, Any]:
    """The JSON of ``workbench describe`` (schema in docs/cli.md)."""
    from workbench.models.scenario import STRUCTURES
    from workbench.verify.assemble import symbolic_closed_loop

    sc, overrides = _load(scenario, params)
    res = sc.resolve(overrides)
    plant = sc.plant.describe(**{k: v for k, v in overrides.items() if k in sc.plant.params and k not in sc.design})
    sector = plant["sector_bound"]
    return {
        "schema": "workbench.describe/1",
        "scenario": sc.name,
        "source": sc.source,
        "description": sc.description,
        "reference": sc.reference,
        "structure": sc.structure,
        "structure_title": STRUCTURES[sc.structure]["title"],
        "design": dict(res.design),
        "gains": res.gains_dict(),
        "compensation": res.compensation.describe() if STRUCTURES[sc.structure]["scale"] else None,
        "lambda": sector.get("lambda"),
        "lambda_plus": sector.get("lambda_plus"),
        "lambda_minus": sector.get("lambda_minus"),
        "plant": plant,
        "closed_loop": symbolic_closed_loop(sc).as_dict(),
        "initial": [{"x0": list(ic.x0), "xhat0": list(ic.xhat0)} for ic in sc.initial],
        "t_end": sc.t_end,
    }


@app.command()
@guarded
def describe(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
             param: Optional[list[str]] = ParamOpt, json_out: bool = JsonOpt) -> None:
    """Print a scenario's matrices, friction law, λ and controllability/observability checks."""
    data = describe_data(scenario, param)
    if json_out:
        _print_json(data)
        return
    from rich.console import Console
    from rich.table import Table

    con = Console()
    p = data["plant"]
    con.print(f"[bold]{data['scenario']}[/bold] — {data['description']}  ({data['reference']})")
    con.print(f"structure {data['structure']}: {data['structure_title']}")
    con.print(f"plant {p['name']}: {p['description']}")
    for key in ("A", "B", "C", "E"):
        con.print(f"  {key} = {_fmt_matrix(p[key])}")
    con.print(f"  friction: {p['friction'].get('name', p['friction'])}")
    sb = p["sector_bound"]
    if sb["finite"]:
        con.print(f"  sector bound λ = {sb['lambda']:.4f} (λ⁺ = {sb['lambda_plus']:.4f}, "
                  f"λ⁻ = {sb['lambda_minus']:.4f} of the Stribeck curve) [6.5]")
    else:
        con.print(f"  sector bound: none — {sb['reason']}")
    con.print(f"  (A, B) controllable: {p['controllable']}   (C, A) observable: {p['observable']}")
    table = Table(title="design parameters and gains")
    table.add_column("name")
    table.add_column("value")
    for k, v in data["design"].items():
        table.add_row(k, f"{v:g}")
    for k, v in data["gains"].items():
        table.add_row(f"gain {k}", _fmt_matrix(v))
    con.print(table)


def _fmt_matrix(m: Any) -> str:
    if isinstance(m, (int, float)):
        return f"{m:.6g}"
    return "[" + "; ".join(", ".join(f"{x:.6g}" for x in (row if isinstance(row, list) else [row])) for row in m) + "]"


def main() -> None:  # pragma: no cover - console entry point alias
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
