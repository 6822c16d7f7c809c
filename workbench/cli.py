"""The ``workbench`` command line: a thin layer over the library.

Every command that takes a scenario accepts a built-in name or a TOML file and repeatable
``--param NAME=VALUE`` overrides. Bad input prints one line ``error: ...`` on stderr and exits
with status 2 (no traceback, nothing written); ``--json`` prints machine-readable output only.
"""
from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from functools import wraps
from typing import Any, Optional

import typer
import typer.core

from workbench.errors import EXIT_INCOMPLETE, BudgetExhausted, InputError, WorkbenchError, printable
from workbench.synthesis.defaults import DEFAULT_OBJECTIVE

EXIT_PASS, EXIT_FAIL, EXIT_INPUT = 0, 1, 2
#: a real command line (set by the app's main): its wall-time budget starts at the process's start,
#: so that imports and the simulator's compile count; otherwise when the command starts
_COMMAND_LINE = False

try:  # typer >= 0.20 vendors click as typer._click
    from typer._click import exceptions as _click_exc
except ImportError:  # pragma: no cover
    from click import exceptions as _click_exc


class _Group(typer.core.TyperGroup):
    """The command group: every usage error (bad option value, unknown option or command,
    missing argument) is one line ``error: ...`` on stderr with exit status 2, like every other
    bad input; ``--help`` and the bare command (help text) are unchanged."""

    def main(self, args: Any = None, prog_name: Optional[str] = None, complete_var: Optional[str] = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        if not standalone_mode:
            return super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                                standalone_mode=False, **extra)
        _on_signals(_interrupt)
        if args is None:   # a real command line: its --wall-time counts from the process's start
            global _COMMAND_LINE
            _COMMAND_LINE = True
        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                              standalone_mode=False, **extra)
        except _click_exc.NoArgsIsHelpError as exc:
            exc.show()
            _exit(exc.exit_code)
        except _click_exc.UsageError as exc:
            cmd = exc.ctx.command_path if exc.ctx is not None else "workbench"
            _echo(f"error: {_one_line(exc.format_message())} (see `{cmd} --help`)", err=True)
            _exit(EXIT_INPUT)
        except _click_exc.ClickException as exc:
            _echo(f"error: {_one_line(exc.format_message())}", err=True)
            _exit(exc.exit_code)
        except (typer.Abort, KeyboardInterrupt):
            _echo("error: interrupted", err=True)
            _exit(130)
        _exit(rv if isinstance(rv, int) else 0)


def _interrupt(signum: int, frame: Any) -> None:  # noqa: ARG001
    """SIGTERM and SIGHUP end a command like Ctrl-C: KeyboardInterrupt, so that every ``finally``
    and clean-up runs (temp files of an output set, folders it made), then exit 130."""
    raise KeyboardInterrupt


def _on_signals(handler: Any) -> None:
    import signal

    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            try:
                signal.signal(getattr(signal, name), signal.default_int_handler if (
                    name == "SIGINT" and handler is _interrupt) else handler)
            except (ValueError, OSError):   # not the main thread
                return


def _exit(code: Any) -> None:
    """Exit with ``code`` once the command is over: output flushed, and a signal that arrives
    while the interpreter shuts down (finalizers, atexit) ends it at once with status 130,
    instead of a KeyboardInterrupt traceback from a finalizer ("Exception ignored in ...")."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    _on_signals(lambda signum, frame: os._exit(130))
    if os.environ.get("WORKBENCH_TEST_COMMIT_PAUSE", "").startswith("exit:"):
        import atexit

        from workbench.io import _test_pause

        atexit.register(_test_pause, "exit")   # the test hook: pause while the interpreter shuts down
    sys.exit(code)


def _one_line(text: str) -> str:
    """The first non-empty line of a message (the CLI's errors are one line)."""
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    return lines[0] if lines else "(no message)"


app = typer.Typer(cls=_Group, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None,  # help texts are plain: "[s]" is a unit, not rich markup
                  help="Design and verify observer-based friction compensation (see README).")


def _console() -> Any:
    """A rich console that renders into a buffer (120 columns when stdout is not a terminal):
    the human-readable report is made before any output file is written and reaches stdout
    only through :func:`_flush`, after the files, so a failure while rendering leaves nothing
    behind. Emoji codes are off (a name may contain ``:smile:``); user-supplied text goes
    through :func:`_esc`."""
    import io
    import shutil

    from rich.console import Console

    tty = sys.stdout.isatty()
    return Console(file=io.StringIO(), force_terminal=tty, emoji=False,
                   width=shutil.get_terminal_size().columns if tty else 120)


def _flush(con: Any) -> None:
    """Write what :func:`_console` rendered to stdout (not on a terminal, where rich writes no
    escape sequences of its own, with every control character escaped as well)."""
    text = con.file.getvalue()
    sys.stdout.write(text if con.is_terminal else printable(text))
    sys.stdout.flush()


def _echo(text: Any, err: bool = False) -> None:
    """Print one message (stdout, or stderr with ``err``) with its control characters escaped
    (:func:`workbench.errors.printable`): a scenario name holding ESC sequences cannot clear the
    screen, set the window title or fake a verdict. Every plain print of this module goes here."""
    typer.echo(printable(text), err=err)


def _esc(value: Any) -> str:
    """``value`` (a name, description, path, message: anything the user supplied or a library
    message that may quote it) as literal text inside rich markup, its control characters
    escaped (:func:`workbench.errors.printable`)."""
    from rich.markup import escape

    return escape(printable(value))


def _family_words(cycle: dict) -> str:
    """The words "one of a k-parameter family of cycles, " for a cycle (JSON) that is not isolated."""
    return "" if cycle.get("isolated", True) else f"one of a {cycle.get('family_dimension')}-parameter family of cycles, "


def _add_row(table: Any, *cells: Any) -> None:
    """A table row of literal text (table cells are rich markup too)."""
    table.add_row(*(_esc(c) for c in cells))


#: the warnings recorded while a ``--json`` command runs (RuntimeWarnings of extreme gain sets:
#: overflow, invalid value, ...); they go into the JSON under "warnings" instead of leaking to
#: stderr (see :func:`guarded`)
_JSON_WARNINGS: list[list[Any]] = []


def _budget_info() -> Optional[dict[str, Any]]:
    """The wall-time budget of the command (:func:`workbench.pipeline.budget_info`)."""
    from workbench.pipeline import budget_info

    return budget_info()


def _exit_incomplete(reason: Optional[str]) -> None:
    """A result cut short: one line on stderr and exit :data:`EXIT_INCOMPLETE` (after the result
    itself was printed and written with status ``incomplete``)."""
    _echo(f"incomplete: {_one_line(reason or 'cut short by the wall-time budget')} "
               f"(--wall-time to change)", err=True)
    raise typer.Exit(EXIT_INCOMPLETE)


def _json_text(data: Any) -> str:
    if _JSON_WARNINGS and _JSON_WARNINGS[-1] and isinstance(data, dict):
        seen = dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in _JSON_WARNINGS[-1])
        data = {**data, "warnings": list(seen)}
    from workbench.io import json_default

    return json.dumps(data, indent=2, default=json_default)


def _print_json(data: Any) -> None:
    _echo(_json_text(data))


def _first_line(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


#: keyword of a command → (option, lowest, highest, integer): every count and every bounded
#: number of the CLI is checked here, before any work (README "Reliability")
_LIMITS: dict[str, tuple[str, float, float, bool]] = {
    "seed": ("--seed", 0, 2**32 - 1, True),
    "seeds": ("--seeds", 1, 1000, True),
    "n_initial": ("--n-initial", 1, 10000, True),
    "samples": ("--samples", 0, 100_000, True),
    "workers": ("--workers", 1, 64, True),
    "eta": ("--eta", 1e-12, 1.0, False),
    "decay": ("--decay", 1e-9, 1e6, False),
    "p_from": ("--from", -1e12, 1e12, False),
    "p_to": ("--to", -1e12, 1e12, False),
    "t_end": ("--t-end", 1e-9, 1e5, False),
    "wall_time": ("--wall-time", 0.1, 86400.0, False),
}


def _check_limits(kwargs: dict[str, Any]) -> None:
    import math

    for key, (opt, lo, hi, integer) in _LIMITS.items():
        v = kwargs.get(key)
        if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
            continue   # not given, or another command's option of that name (chart --from A,B)
        if not (math.isfinite(v) and lo <= v <= hi):
            kind = "an integer" if integer else "a number"
            raise InputError(f"{opt}: expected {kind} in [{lo:g}, {hi:g}], got {v!r}")


def guarded(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn errors into one line on stderr and an exit status by branch (workbench.errors).

    Bad input (:class:`~workbench.errors.InputError`, and ``ValueError``/``OSError``/``KeyError``
    from outside workbench: unreadable files, ...) exits 2; a numerical failure
    (:class:`~workbench.errors.NumericalError`: no certified design, shooting or continuation
    failed) exits 1 with the reason; anything else is a bug and exits 3. The counts and bounded
    numbers of :data:`_LIMITS` are checked first; under ``--json`` warnings (RuntimeWarnings of
    extreme gain sets) are recorded for the JSON instead of reaching stderr.
    """

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        import warnings

        try:
            _check_limits(kwargs)
            import time

            from workbench.pipeline import process_started, wall_time_budget

            started = process_started() if _COMMAND_LINE else time.perf_counter()
            if kwargs.get("wall_time") is not None:
                _preload(fn.__name__)   # inside the budget (started before it), never cut by it
            with wall_time_budget(kwargs.get("wall_time"), started=started):
                if not kwargs.get("json_out"):
                    return fn(*args, **kwargs)
                with warnings.catch_warnings(record=True) as caught:  # filled while fn runs
                    warnings.simplefilter("default")
                    _JSON_WARNINGS.append(caught)
                    try:
                        return fn(*args, **kwargs)
                    finally:
                        _JSON_WARNINGS.pop()
        except typer.Exit:
            raise
        except BudgetExhausted as exc:
            if kwargs.get("json_out"):
                _print_json(exc.to_dict())
            _exit_incomplete(str(exc))
        except WorkbenchError as exc:
            _echo(f"error: {_first_line(exc)}", err=True)
            raise typer.Exit(exc.exit_code) from None
        except (ValueError, OSError, KeyError) as exc:
            _echo(f"error: {_first_line(exc)}", err=True)
            raise typer.Exit(EXIT_INPUT) from None
        except KeyboardInterrupt:
            _echo("error: interrupted", err=True)
            raise typer.Exit(130) from None
        except Exception as exc:  # a bug, not bad input: still one line, distinct exit status
            _echo(f"internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}", err=True)
            raise typer.Exit(3) from None

    return wrapper


def _preload(command: str) -> None:
    """Start-up of a budgeted command (:func:`workbench.pipeline.preload`): imports and the
    compiled simulator loaded (or, once, compiled). It runs before the budget's deadline is set, so
    that it is never cut, and counts against the budget, which starts before it: the budget's
    elapsed time is the command's wall time (README "Reliability")."""
    from workbench.pipeline import preload

    preload(command)


def _load(scenario: str, params: Optional[list[str]]) -> tuple[Any, dict[str, float]]:
    from workbench.pipeline import load

    return load(scenario, params)


MaxErrorOpt = typer.Option(None, "--max-error", help="Largest acceptable steady-state error (position units): "
                                                     "the verdict fails when the error bound exceeds it "
                                                     "(default: the scenario's max_error, else none).")


def _max_error(value: Optional[float]) -> Optional[float]:
    import math

    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(f"--max-error: expected a positive number, got {value!r}")
    return value


ParamOpt = typer.Option(None, "--param", "-p", help="Override a design or plant parameter: NAME=VALUE (repeatable).")
JsonOpt = typer.Option(False, "--json", help="Print JSON only.")
QuietOpt = typer.Option(False, "--quiet", "-q", help="No progress display or report (exit status only).")
#: default wall-time budget of a command [s] (README "Reliability")
DEFAULT_WALL_S = 600.0
WallOpt = typer.Option(DEFAULT_WALL_S, "--wall-time", help="Wall-time budget [s] of every simulation, search and "
                       "continuation of this command together; when used up they stop with status wall_time.")
PolesHelp = ("Controller poles for --controller place, comma-separated (complex as -2+1j), "
             "one per plant state.")


@app.command()
@guarded
def plants(json_out: bool = JsonOpt) -> None:
    """List the library plants (SPEC §6)."""
    from workbench.pipeline import plant_listing

    rows = plant_listing()
    if json_out:
        _print_json(rows)
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="library plants")
    for col in ("name", "states", "description"):
        table.add_column(col)
    for r in rows:
        _add_row(table, r["name"], r["states"], r["description"])
    con = _console()
    con.print(table)
    _flush(con)


@app.command()
@guarded
def scenarios(json_out: bool = JsonOpt) -> None:
    """List the built-in scenarios (SPEC §7)."""
    from workbench.pipeline import scenario_listing

    rows = scenario_listing()
    if json_out:
        _print_json(rows)
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="built-in scenarios")
    for col in ("name", "structure", "plant", "design parameters", "reference"):
        table.add_column(col)
    for r in rows:
        _add_row(table, r["name"], r["structure"], r["plant"],
                 ", ".join(f"{k}={v:g}" for k, v in r["design"].items()), r["reference"])
    con = _console()
    con.print(table)
    _flush(con)


def describe_data(scenario: str, params: Optional[list[str]] = None) -> dict[str, Any]:
    """The JSON of ``workbench describe`` (:func:`workbench.pipeline.describe`)."""
    from workbench.pipeline import describe as describe_scenario

    return describe_scenario(scenario, params)


@app.command()
@guarded
def describe(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
             param: Optional[list[str]] = ParamOpt, json_out: bool = JsonOpt) -> None:
    """Print a scenario's matrices, friction law, λ and controllability/observability checks."""
    data = describe_data(scenario, param)
    if json_out:
        _print_json(data)
        return
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from workbench.pipeline import law_in_words

    con = _console()
    p = data["plant"]
    con.print(f"[bold]{_esc(data['scenario'])}[/bold] — {_esc(data['description'])}  ({_esc(data['reference'])})")
    con.print(f"structure {_esc(data['structure'])}: {_esc(data['structure_title'])}")
    con.print(f"plant {_esc(p['name'])}: {_esc(p['description'])}")
    for key in ("A", "B", "C", "E"):
        con.print(f"  {key} = {_esc(_fmt_matrix(p[key]))}")
    con.print(f"  friction: {_esc(law_in_words(p['friction']))}")
    sb = p["sector_bound"]
    if sb["finite"]:
        con.print(f"  sector bound λ = {sb['lambda']:.4f} (λ⁺ = {sb['lambda_plus']:.4f}, "
                  f"λ⁻ = {sb['lambda_minus']:.4f} of the Stribeck curve) [6.5]")
    else:
        con.print(f"  sector bound: none — {_esc(sb['reason'])}")
    for j, (law, sb_j) in enumerate(zip(p.get("frictions", ()), p.get("sector_bounds", ()))):
        lam_j = f"λ{j + 1} = {sb_j['lambda']:.4f}" if sb_j["finite"] else f"no λ{j + 1}: {sb_j['reason']}"
        con.print(f"  contact {j + 1}: {_esc(law_in_words(law))}, {_esc(lam_j)} [6.5]")
    if p.get("contacts", 1) > 1 and "pending" not in data["closed_loop"]:
        cl = data["closed_loop"]
        con.print(f"  closed loop (p = {cl['p']} contacts, z = {_esc(', '.join(cl['state_names']))}):")
        for key in ("A", "B", "C", "D", "G", "H"):
            if np.size(cl[key]):
                con.print(f"    {key} = {_esc(_fmt_matrix(cl[key]))}")
    con.print(f"  (A, B) controllable: {p['controllable']}   (C, A) observable: {p['observable']}")
    table = Table(title="design parameters and gains")
    table.add_column("name")
    table.add_column("value")
    for k, v in data["design"].items():
        _add_row(table, k, f"{v:g}")
    for k, v in data["gains"].items():
        _add_row(table, f"gain {k}", _fmt_matrix(v))
    for k in data.get("synthesised", ()):
        _add_row(table, f"gain {k}", "synthesised (synthesize-and-verify)")
    con.print(table)
    _flush(con)


def _fmt_matrix(m: Any) -> str:
    if isinstance(m, (int, float)):
        return f"{m:.6g}"
    return "[" + "; ".join(", ".join(f"{x:.6g}" for x in (row if isinstance(row, list) else [row])) for row in m) + "]"


def _gains_from_file(path: Optional[str], sc: Any) -> Optional[dict[str, Any]]:
    """Load a gain set and keep the gains the scenario's structure takes (refuses a mismatch)."""
    if path is None:
        return None
    from workbench.pipeline import gains_from_gainset

    return gains_from_gainset(path, sc)


def _progress_enabled(json_out: bool, quiet: bool) -> bool:
    return not (json_out or quiet) and sys.stderr.isatty()


@app.command()
@guarded
def simulate(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
             gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON replacing the scenario's gains."),
             param: Optional[list[str]] = ParamOpt,
             t_end: Optional[float] = typer.Option(None, "--t-end", help="Horizon [s] (default: the scenario's)."),
             x0: Optional[str] = typer.Option(None, "--x0", help="Plant initial state, comma-separated."),
             xhat0: Optional[str] = typer.Option(None, "--xhat0", help="Observer initial state, comma-separated."),
             method: str = typer.Option("exact", "--method", help="exact (Filippov events) | switch | arctan "
                                        "(regularisations) | sampled (5 kHz ZOH + encoder) | lugre (dynamic friction plant)"),
             eta: float = typer.Option(1e-5, "--eta", help="Switch-model band [velocity units] (method=switch)."),
             rate: Optional[float] = typer.Option(None, "--rate", help="Sample rate [Hz] of --method sampled (5000)."),
             encoder_step: Optional[float] = typer.Option(None, "--encoder-step", help="Encoder step [rad or m] of "
                                                          "--method sampled (default 3.835e-5, the lab's; 0: none)."),
             dac_step: float = typer.Option(0.0, "--dac-step", help="Command resolution (--method sampled)."),
             saturation: Optional[float] = typer.Option(None, "--saturation", help="|u| <= U (--method sampled)."),
             delay_samples: int = typer.Option(0, "--delay-samples", help="Delay [samples] (--method sampled)."),
             discretization: str = typer.Option("zoh", "--discretization", help="zoh | tustin | euler (--method sampled)."),
             output: Optional[str] = typer.Option(None, "-o", "--output", help="Write the trajectory (.csv or .npz)."),
             plot: Optional[str] = typer.Option(None, "--plot", help="Write a time-response PNG."),
             wall_time: float = WallOpt, json_out: bool = JsonOpt) -> None:
    """Simulate the closed loop (exact Filippov events by default) from one initial condition."""
    import numpy as np

    for path, exts in ((output, (".csv", ".npz")), (plot, (".png",))):
        if path is not None and not path.lower().endswith(exts):
            raise InputError(f"output file {path!r}: expected a name ending in {' or '.join(exts)}")
    from workbench.pipeline import simulate_scenario

    sampling = {"rate": rate, **_rate_options(encoder_step, dac_step, saturation, delay_samples, discretization)}
    result = simulate_scenario(scenario, param, gains, t_end=t_end, x0=x0, xhat0=xhat0, method=method, eta=eta,
                               sampling=sampling)
    setup, loop, contacts, horizon = result.setup, result.loop, result.setup.contacts, result.t_end
    tr, osc, sse, bound = result.trajectory, result.oscillation, result.steady_state_error, result.bound
    data = result.to_dict()
    cut = result.incomplete_reason          # a run cut by the budget: written and printed as incomplete
    from workbench.io import OutputSet

    outputs = OutputSet()
    if output:
        tr.check_output_size(output)
        outputs.add(output, lambda tmp: tr.save(tmp, loop.state_names, note=cut and f"incomplete: {cut}"))
        data["output"] = output
    if plot:
        from workbench.plots import plot_time_response

        title = f"{setup.name} ({tr.method})" + (" INCOMPLETE: cut by the wall-time budget" if cut else "")
        outputs.add(plot, lambda tmp: plot_time_response(loop, [tr], tmp, bound=bound, title=title))
        data["plot"] = plot
    if json_out:
        text = _json_text(data)
        outputs.commit()
        _echo(text)
        if cut:
            _exit_incomplete(cut)
        return
    con = _console()
    con.print(f"[bold]{_esc(setup.name)}[/bold]  method {tr.method}  ({_esc(tr.regularisation.get('name', ''))}); "
              f"status {tr.status}; {horizon:g} s in {tr.wall_time_s * 1e3:.1f} ms")
    con.print(_esc(f"  final state {np.array2string(tr.final_state, precision=6)}"))
    sse_text = (", ".join(f"{x:.6g}" for x in sse) + " (per output)") if contacts > 1 else f"{sse:.6g}"
    con.print(f"  steady-state error {sse_text} (equilibrium-set bound "
              f"{'n/a' if bound is None else f'{bound:.6g}'})")
    con.print(_esc(f"  events {', '.join(f'{k}={v}' for k, v in data['events'].items() if v)}"
                   + (f" (per contact {data['events_per_contact']})" if contacts > 1 else "")))
    con.print(f"  oscillating: {data['oscillating']}" + (f" (period ≈ {osc.period:.4g} s)" if osc.oscillating else ""))
    if cut:
        con.print(_esc(f"  INCOMPLETE: {cut}"))
    outputs.commit()
    _flush(con)
    if cut:
        _exit_incomplete(cut)


def _check_trajectory_size(path: str, tr: Any) -> None:
    """Refuse a trajectory file above the output-size limit before anything is written
    (:func:`workbench.pipeline.check_trajectory_size`)."""
    from workbench.pipeline import check_trajectory_size

    check_trajectory_size(path, tr)


def _write_trajectory(path: Any, tr: Any, names: Any) -> None:
    """Write the trajectory to ``path`` (:meth:`~workbench.verify.simulation.trajectory.Trajectory.save`)."""
    tr.save(path, names)


@app.command()
@guarded
def synthesize(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file (structure S5)."),
               objective: str = typer.Option(DEFAULT_OBJECTIVE, "--objective",
                                             help="min-gain | feasible | max-decay | min-noise (min-gain: the smallest "
                                                  "gains certifying --decay, default half the slowest controller rate)"),
               decay: Optional[float] = typer.Option(None, "--decay", help="Required observer decay rate ε [1/s]."),
               robust: Optional[float] = typer.Option(None, "--robust", help="Impose the LMI on a ±PCT % parameter box."),
               controller: str = typer.Option("scenario", "--controller", help="scenario | lqr | place | lmi"),
               poles: Optional[str] = typer.Option(None, "--poles", help=PolesHelp),
               solver: str = typer.Option("CLARABEL", "--solver", help="LMI solver: CLARABEL | SCS."),
               param: Optional[list[str]] = ParamOpt,
               output: Optional[str] = typer.Option(None, "-o", "--output", help="Write the gain set (JSON)."),
               json_out: bool = JsonOpt) -> None:
    """Synthesise SPR observer gains L, k (KYP LMI) with an independently checked certificate."""
    from workbench.pipeline import synthesize_gains

    inputs = _synthesis_inputs(scenario, param, frozen=robust is None)   # robust mode: the symbolic plant
    if robust is not None and not (0 < robust < 100):
        raise InputError(f"--robust: expected 0 < PCT < 100, got {robust!r}")
    if output is not None and not output.lower().endswith(".json"):
        raise InputError(f"-o: expected a .json file name, got {output!r}")
    result = synthesize_gains(inputs, objective=objective, decay=decay, robust_pct=robust, controller=controller,
                              controller_options=_controller_options(controller, poles, lambda: inputs.n),
                              solver=_solver(solver))
    gs = result.pop("gainset")
    from workbench.io import OutputSet

    outputs = OutputSet()
    if output:
        outputs.add(output, gs.save)
        result["output"] = output
    text = _json_text(result) if json_out else None
    con = None if json_out else _render_gainset(result)
    outputs.commit()
    if text is not None:
        _echo(text)
    else:
        _flush(con)


def _synthesis_inputs(scenario: str, params: Optional[list[str]], frozen: bool) -> Any:
    """:func:`workbench.pipeline.synthesis_inputs` of the scenario and ``--param`` items; when
    ``frozen`` (the plant as plain numbers) from the content-keyed cache (:mod:`workbench.cache`;
    key: the scenario's name or file bytes and the ``--param`` items as given), so that a warm
    ``synthesize`` imports no sympy. Errors are never cached."""
    from workbench.cache import cached
    from workbench.pipeline import scenario_cache_part, synthesis_inputs

    def build() -> Any:
        sc, overrides = _load(scenario, params)
        return synthesis_inputs(sc, overrides, frozen=frozen)

    part = scenario_cache_part(scenario) if frozen else None
    if part is None:
        return build()
    return cached("synthesize-setup", {"scenario": part, "params": list(params or [])}, build)


def _controller_options(controller: str, poles: Optional[str], states: Callable[[], int]) -> Optional[dict[str, Any]]:
    """``{"poles": [...]}`` for ``--controller place`` (which needs ``--poles``); ``states()``: the
    number of plant states (asked only for the message of a missing ``--poles``)."""
    import math

    if poles is None:
        if controller == "place":
            n = states()
            raise InputError(f"--controller place: give the {n} closed-loop poles with --poles, e.g. "
                             f"--poles {','.join(str(-(i + 2)) for i in range(n))}")
        return None
    if controller != "place":
        raise InputError(f"--poles: only used with --controller place (got --controller {controller})")
    try:
        vals = [complex(p.strip().replace("i", "j")) for p in poles.split(",") if p.strip()]
    except ValueError:
        raise InputError(f"--poles: expected comma-separated numbers (complex as -2+1j), got {poles!r}") from None
    if not vals or not all(math.isfinite(v.real) and math.isfinite(v.imag) for v in vals):
        raise InputError(f"--poles: expected finite numbers, got {poles!r}")
    return {"poles": vals}


def _solver(solver: str) -> str:
    s = solver.strip().upper()
    if s not in ("CLARABEL", "SCS"):
        raise InputError(f"--solver: expected CLARABEL or SCS, got {solver!r}")
    return s


def _render_gainset(result: dict[str, Any]) -> Any:
    from rich.table import Table

    con = _console()
    con.print(f"[bold green]{_esc(result['status'])}[/bold green] S5 gains for {_esc(result['scenario'])} "
              f"(solver {_esc(result['solver'])}, {result['solve_time_s'] * 1e3:.1f} ms)")
    con.print(_esc(f"  N = {_fmt_matrix(result['N'])}   L = {_fmt_matrix(result['L'])}   k = {_fmt_matrix(result['k'])}"))
    con.print(_esc(f"  λ = {result['lambda']}   certified decay rate {result['decay_rate']:.4g} 1/s"))
    cert = result.get("certificate", {})
    table = Table(title="certificate checks (independent of the solver)")
    for col in ("check", "passed", "value", "threshold", "detail"):
        table.add_column(col)
    for name, chk in cert.get("checks", {}).items():
        _add_row(table, name, chk.get("passed"), f"{chk.get('value', float('nan')):.4g}",
                 f"{chk.get('sense', '')} {chk.get('threshold', '')}", str(chk.get("detail", ""))[:70])
    con.print(table)
    bounds = result.get("params", {}).get("bounds")
    if bounds and bounds.get("active"):
        con.print(_esc(f"  active bounds: {', '.join(bounds['active'])} "
                       f"(k bound {bounds.get('k_bound')}: {bounds.get('k_bound_source')})"))
    return con


def _report_out(report: Any, out_dir: Optional[str], json_out: bool, quiet: bool) -> None:
    """Write report.json, gains.json and plots (all or nothing); print the report; exit 0 pass /
    1 fail. The report is rendered before any file is written."""
    import pathlib

    from workbench.io import OutputSet

    data = report.to_dict()
    data["wall_time"] = _budget_info()
    from workbench.io import OutputSet, write_json

    outputs = OutputSet()
    if out_dir:
        from workbench.io import write_json
        from workbench.plots import plot_phase_portrait, plot_time_response

        d = pathlib.Path(out_dir)
        if d.exists() and not d.is_dir():
            raise InputError(f"-o: {out_dir!r} exists and is not a directory")
        names = ("time_response.png", "phase_portrait.png", "gains.json", "report.json")
        e = report.extras
        data["files"] = {"report": str(d / "report.json"), "gains": str(d / "gains.json"),
                         "plots": {"time_response": str(d / names[0]), "phase_portrait": str(d / names[1])}}
        title = f"{report.scenario}: {report.verdict}"
        outputs.add(d / names[0], lambda tmp: plot_time_response(
            e["loop"], e["trajectories"], tmp, bound=report.steady_state_error_bound, title=title,
            plant=getattr(e.get("resolved"), "plant", None)))
        outputs.add(d / names[1], lambda tmp: plot_phase_portrait(
            e["loop"], e["trajectories"], tmp, bound=report.steady_state_error_bound,
            cycles=e.get("cycle_objects", ()), title=title))
        gains_json = report.verified_gain_set().to_dict()
        outputs.add(d / names[2], lambda tmp: write_json(tmp, gains_json))
        outputs.add(d / names[3], lambda tmp: write_json(tmp, data))
    text = _json_text(data) if json_out else None
    con = _render_report(data) if not (json_out or quiet) else None
    outputs.commit()
    if text is not None:
        _echo(text)
    elif con is not None:
        _flush(con)
    raise typer.Exit(EXIT_PASS if report.passed else EXIT_FAIL)


def _render_report(data: dict[str, Any]) -> Any:
    from rich.table import Table

    con = _console()
    colour = "green" if data["verdict"] == "pass" else "red"
    con.print(f"[bold]{_esc(data['scenario'])}[/bold] ({_esc(data['structure'])}): "
              f"verdict [bold {colour}]{_esc(data['verdict'])}[/]")
    for r in data["reasons"]:
        con.print(f"  - {_esc(r)}")
    synthesised = set((data.get("synthesis") or {}).get("synthesised") or ())
    t = Table(title="gains")
    t.add_column("gain")
    t.add_column("value")
    t.add_column("from")
    for k, v in data["gains"].items():
        _add_row(t, k, _fmt_matrix(v), "synthesised" if k in synthesised else "scenario")
    con.print(t)
    cert = data.get("certificate")
    if cert:
        ct = Table(title="certificate (checked independently of the solver)")
        for col in ("check", "passed", "value", "threshold"):
            ct.add_column(col)
        for name, chk in cert.get("checks", {}).items():
            _add_row(ct, name, chk.get("passed"), f"{chk.get('value', float('nan')):.4g}",
                     f"{chk.get('sense', '')} {chk.get('threshold', '')}")
        con.print(ct)
        if "reason" in cert:
            con.print(f"  certificate: {_esc(cert['reason'])}")
    if str(data["search"].get("kind", "")).startswith("sampled-data"):   # verify --rate
        from workbench.rate import report_lines

        for line in report_lines(data):
            con.print(_esc(line))
        return con
    bound = data.get("steady_state_error_bound")
    con.print(f"steady-state error bound (equilibrium set): {_esc(bound)}")
    tt = Table(title="simulations (exact Filippov events, no regularisation)")
    for col in ("x0", "xhat0", "t_end", "final error", "at rest", "in bound", "oscillating", "events"):
        tt.add_column(col)
    for tr in data["trajectories"]:
        _add_row(tt, tr["x0"], tr["xhat0"], f"{tr['t_end']:g}", f"{tr['final_error']:.3g}",
                 tr["at_rest"], tr["within_bound"], tr["oscillating"],
                 ", ".join(f"{k}={v}" for k, v in tr["events"].items() if v))
    con.print(tt)
    s = data["search"]
    org = s.get("origins", {})
    radii = s.get("equilibrium_radii_of_box") or []
    con.print(_esc(f"limit-cycle search: {s['n_initial']} {s['sampling']} initial states (+{s['extra_initial']} given) "
              f"in the box ±{[round(h, 4) for h in s['box']['hi']]}"
              + (f", {org.get('equilibrium', 0)} around the {s.get('equilibrium_pieces', 0)} piece(s) of the "
                 f"equilibrium set at radii {radii[0]:.0e}…{radii[-1]:g} of the box "
                 f"({s.get('equilibrium_directions', 0)} directions each)" if radii else "")
              + (f", {org.get('perturbation', 0)} escaped perturbation start(s) followed" if org.get("perturbation") else "")
              + f"; horizon {s['horizon']:g} s adaptive up to {s.get('horizon_cap', s['horizon']):g} s "
              f"(transient {s['transient']:g} s), seed {s['seed']}; outcomes {s['outcomes']}"))
    es = s.get("equilibrium_stability")
    if es:
        con.print(_esc(f"  equilibrium set under perturbation: {es.get('classification_after_followup') or es['classification']} ({es['n_returned']} of "
                       f"{es['n_points']} returned, radius {es['radius']:g}, horizon {es['t_end']:g} s, "
                       f"seed {es['seed']})"))
    con.print(f"  {len(data['cycles'])} limit cycle(s) found in this search" +
              ("" if data["cycles"] else " — 'none found' means none in this search, not a proof"))
    for c in data["cycles"]:
        con.print(_esc(f"  cycle: period {c['period']:.4g} s, amplitude {c['amplitude']:.4g}, "
                       f"{'stable' if c['stable'] else 'unstable'}, stick phases {c.get('stick_phases')}, "
                       f"{_family_words(c)}|multipliers| {[round(abs(complex(*m)), 4) for m in c.get('floquet', [])]}"))
    wc = data.get("without_compensation")
    if wc:
        con.print(_esc(f"without compensation ({wc['param']} = 0): final error {wc['final_error']:.4g}, "
                       f"steady-state bound {wc['steady_state_error_bound']}"))
    con.print(_esc("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in data["timings"].items())))
    if "files" in data:
        con.print(_esc(f"wrote {data['files']['report']}, {data['files']['gains']}, "
                       f"{', '.join(data['files']['plots'].values())}"))
    info = _budget_info()
    if info is not None and info["status"] == "wall_time":
        con.print(_esc(f"wall-time budget of {info['budget_s']:g} s used up after {info['elapsed_s']:.2f} s: the "
                       f"simulations and the search stopped early (status wall_time; --wall-time to change)"))
    return con





RateOpt = typer.Option(None, "--rate", help="Sample rate [Hz]: verify the sampled-data loop (discrete "
                       "observer and compensation, ZOH, exact Filippov plant) instead of the continuous one.")
EncoderOpt = typer.Option(0.0, "--encoder-step", help="Encoder step of the position outputs [rad or m] (0: none).")
DacOpt = typer.Option(0.0, "--dac-step", help="Command resolution [N m or N] (0: none).")
SatOpt = typer.Option(None, "--saturation", help="Command saturation |u| <= U [N m or N] (default: none).")
DelayOpt = typer.Option(0, "--delay-samples", help="Computation/transport delay [samples].")
DiscOpt = typer.Option("zoh", "--discretization", help="Observer discretisation: zoh | tustin | euler.")


def _rate_options(encoder_step: float, dac_step: float, saturation: Optional[float], delay_samples: int,
                  discretization: str) -> dict[str, Any]:
    """The DiscreteCompensator options of the --rate family (validated by the library)."""
    return {"encoder_step": encoder_step, "dac_step": dac_step,
            "saturation": float("inf") if saturation is None else saturation,
            "delay_samples": delay_samples, "discretization": discretization}


def _at_rate(rate: Optional[float], *options: Any) -> Optional[Callable[..., Any]]:
    """With --rate: the sampled-data verdict (workbench.rate.verify_sampled) to verify with."""
    if rate is None:
        return None
    from functools import partial

    from workbench.rate import verify_sampled

    return partial(verify_sampled, sampling={"rate": rate, **_rate_options(*options)})


@app.command("synthesize-and-verify")
@guarded
def synthesize_and_verify(
        scenario: str = typer.Argument("thesis-6.5-rotating-arm", help="Built-in scenario name or TOML file."),
        param: Optional[list[str]] = ParamOpt,
        objective: str = typer.Option(DEFAULT_OBJECTIVE, "--objective",
                                      help="feasible | max-decay | min-gain | min-noise (default: smallest gains for a "
                                           "decay of half the slowest controller rate)"),
        decay: Optional[float] = typer.Option(None, "--decay", help="Required observer decay rate [1/s]."),
        robust: Optional[float] = typer.Option(None, "--robust", help="Robust synthesis over a ±PCT % box."),
        controller: str = typer.Option("scenario", "--controller", help="scenario | lqr | place | lmi"),
        poles: Optional[str] = typer.Option(None, "--poles", help=PolesHelp),
        solver: str = typer.Option("CLARABEL", "--solver", help="LMI solver: CLARABEL | SCS."),
        out_dir: Optional[str] = typer.Option(None, "-o", "--output-dir", help="Write gains.json, report.json, plots."),
        seed: int = typer.Option(0, "--seed", help="Seed of the limit-cycle search."),
        rate: Optional[float] = RateOpt, encoder_step: float = EncoderOpt, dac_step: float = DacOpt,
        saturation: Optional[float] = SatOpt, delay_samples: int = DelayOpt, discretization: str = DiscOpt,
        max_error: Optional[float] = MaxErrorOpt,
        wall_time: float = WallOpt, json_out: bool = JsonOpt, quiet: bool = QuietOpt) -> None:
    """The main job: synthesise (S5) or take fixed gains, check the certificate, verify. Exit 0 pass, 1 fail, 2 bad input."""
    from workbench.pipeline import synthesize_and_verify as run

    sc, overrides = _load(scenario, param)
    at_rate = _at_rate(rate, encoder_step, dac_step, saturation, delay_samples, discretization)
    report = run(sc, overrides, objective=objective, decay=decay, robust_pct=robust, controller=controller,
                 controller_options=_controller_options(controller, poles, lambda: sc.plant.numeric().n),
                 solver=_solver(solver), seed=seed, progress=_progress_enabled(json_out, quiet), verify=at_rate,
                 max_error=_max_error(max_error))
    _report_out(report, out_dir, json_out, quiet)


@app.command()
@guarded
def verify(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
           gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON (default: the scenario's gains)."),
           param: Optional[list[str]] = ParamOpt,
           out_dir: Optional[str] = typer.Option(None, "-o", "--output-dir", help="Write report.json, gains.json, plots."),
           seed: int = typer.Option(0, "--seed", help="Seed of the limit-cycle search."),
           rate: Optional[float] = RateOpt, encoder_step: float = EncoderOpt, dac_step: float = DacOpt,
           saturation: Optional[float] = SatOpt, delay_samples: int = DelayOpt, discretization: str = DiscOpt,
           max_error: Optional[float] = MaxErrorOpt,
           wall_time: float = WallOpt, json_out: bool = JsonOpt, quiet: bool = QuietOpt) -> None:
    """Verify a stored gain set (the verification half of the main job). Exit 0 pass, 1 fail, 2 bad input."""
    from workbench.pipeline import run_verification

    run_verification = _at_rate(rate, encoder_step, dac_step, saturation, delay_samples,
                                discretization) or run_verification

    sc, overrides = _load(scenario, param)
    if gains:
        from workbench.pipeline import design_from_gainset

        overrides = design_from_gainset(gains, sc) | overrides   # --param wins over the file
    report = run_verification(sc, overrides, gains=_gains_from_file(gains, sc), seed=seed,
                              progress=_progress_enabled(json_out, quiet),
                              synthesis={"source": f"gain set {gains}" if gains else "scenario's gains"},
                              max_error=_max_error(max_error))
    _report_out(report, out_dir, json_out, quiet)


@app.command("rate")
@guarded
def rate_cmd(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
             gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON (default: the scenario's gains)."),
             rate_hi: float = typer.Option(5000.0, "--rate-hi", help="Fastest rate of the grid [Hz]."),
             rate_lo: float = typer.Option(20.0, "--rate-lo", help="Slowest rate of the grid [Hz]."),
             n_grid: int = typer.Option(8, "--grid", help="Rates on the geometric grid before bisection."),
             bisections: int = typer.Option(6, "--bisections", help="Bisections of the bracket."),
             horizon: Optional[float] = typer.Option(None, "--horizon", help="Horizon of every run [s]."),
             encoder_step: float = EncoderOpt, dac_step: float = DacOpt, saturation: Optional[float] = SatOpt,
             delay_samples: int = DelayOpt, discretization: str = DiscOpt,
             out_dir: Optional[str] = typer.Option(None, "-o", "--output-dir", help="Write rate.json and rate.png."),
             param: Optional[list[str]] = ParamOpt, wall_time: float = WallOpt, json_out: bool = JsonOpt) -> None:
    """The slowest sample rate (and coarsest encoder step) at which the sampled-data verdict passes (bisection)."""
    from workbench.rate import rate_command

    sc, overrides = _load(scenario, param)
    opts = _rate_options(encoder_step, dac_step, saturation, delay_samples, discretization)
    data = rate_command(sc, gains_path=gains, overrides=overrides, out_dir=out_dir, rate_hi=rate_hi,
                        rate_lo=rate_lo, n_grid=n_grid, bisections=bisections, t_end=horizon, **opts)
    if json_out:
        _print_json(data)
        return
    br = data["bracket_hz"]
    typer.echo(f"slowest passing rate: {data['rate_hz']} Hz" + (f" (bracket {br[0]:.4g}-{br[1]:.4g} Hz)" if br else ""))
    typer.echo(f"coarsest passing encoder step at {rate_hi:g} Hz: {data['encoder_step']}")
    for row in data["evaluated"]:
        typer.echo(f"  {row['rate_hz']:10.4g} Hz  step {row['encoder_step']:.4g}  {'pass' if row['passed'] else 'fail'}"
                   f"  final error {row['final_error_counts']}  cycle {row['cycle_amplitude_counts']}")


@app.command("export")
@guarded
def export_cmd(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
               gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON (default: the scenario's gains)."),
               rate: float = typer.Option(..., "--rate", help="Sample rate [Hz] of the controller."),
               out_dir: str = typer.Option(..., "-o", "--output-dir", help="Folder for <prefix>.h, <prefix>.c, README.md."),
               single: bool = typer.Option(False, "--float", help="Single precision (float) instead of double."),
               prefix: str = typer.Option("wb_comp", "--prefix", help="C identifier prefix and file name."),
               encoder_step: float = EncoderOpt, dac_step: float = DacOpt, saturation: Optional[float] = SatOpt,
               delay_samples: int = DelayOpt, discretization: str = DiscOpt,
               param: Optional[list[str]] = ParamOpt, json_out: bool = JsonOpt) -> None:
    """Write the design's observer and compensation at a sample rate as a C99 module (docs/firmware.md)."""
    from workbench.firmware import export_design

    sc, overrides = _load(scenario, param)
    out = export_design(sc, out_dir, rate=rate, gains=gains, overrides=overrides,
                        precision="float" if single else "double", prefix=prefix,
                        **_rate_options(encoder_step, dac_step, saturation, delay_samples, discretization))
    if json_out:
        _print_json(out)
    else:
        typer.echo(f"wrote {', '.join(out['files'])} ({out['precision']}, {out['sampling']['sample_rate_hz']:g} Hz)")


@app.command()
@guarded
def orbits(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
           gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON replacing the scenario's gains."),
           param: Optional[list[str]] = ParamOpt,
           n_initial: Optional[int] = typer.Option(None, "--n-initial", help="Space-filling initial states (default 32)."),
           seed: int = typer.Option(0, "--seed"), wall_time: float = WallOpt, json_out: bool = JsonOpt, quiet: bool = QuietOpt) -> None:
    """Search and refine all limit cycles (shooting, Floquet multipliers); says what was searched."""
    from workbench.pipeline import find_cycles

    sc, overrides = _load(scenario, param)
    if n_initial is not None and not 1 <= n_initial <= 10000:
        raise InputError(f"--n-initial: expected 1 … 10000, got {n_initial}")
    data = find_cycles(sc, overrides, seed=seed, n_search=n_initial, gains=_gains_from_file(gains, sc),
                       progress=_progress_enabled(json_out, quiet))
    data["wall_time"] = _budget_info()
    incomplete = data.get("status") == "incomplete"
    if json_out:
        _print_json(data)
        if incomplete:
            _exit_incomplete(data.get("incomplete_reason"))
        return
    con = _console()
    s = data["searched"]
    found = (f"INCOMPLETE search, {data['n_cycles']} limit cycle(s) found before it was cut short "
             if incomplete else f"{data['n_cycles']} limit cycle(s) found in this search ")
    con.print(f"[bold]{_esc(data['scenario'])}[/bold]: " + _esc(
              f"{found}"
              f"({s['n_initial']} {s['sampling']} initial states + {s['extra_initial']} given, box ±"
              f"{[round(h, 4) for h in s['box']['hi']]}, horizon {s['horizon']:g} s, seed {s['seed']}, "
              f"shooting tol {s['tolerances'].get('shooting')})"))
    con.print(_esc(f"  outcomes {data['outcomes']}; steady-state bound {data['steady_state_error_bound']}"))
    for c in data["cycles"]:
        con.print(_esc(f"  period {c['period']:.5g} s, amplitude {c['amplitude']:.5g}, "
                       f"{'stable' if c['stable'] else 'unstable'}, stick phases {c['stick_phases']}, "
                       f"{_family_words(c)}symmetric {c['symmetric']}, multipliers "
                       f"{[f'{complex(*m):.4g}' for m in c['floquet']]}"))
    con.print(f"  note: {_esc(data['note'])}")
    if incomplete:
        con.print(_esc(f"  incomplete: {data.get('incomplete_reason')}"))
    _flush(con)
    if incomplete:
        _exit_incomplete(data.get("incomplete_reason"))


@app.command()
@guarded
def bifurcate(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
              param_name: str = typer.Option(..., "--param-name", help="Design parameter to continue in."),
              p_from: float = typer.Option(..., "--from", help="Start of the parameter range."),
              p_to: float = typer.Option(..., "--to", help="End of the parameter range."),
              param: Optional[list[str]] = ParamOpt,
              gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON replacing the scenario's gains."),
              seeds: Optional[int] = typer.Option(None, "--seeds", help="Parameter values seeded by a search (default 7)."),
              output: Optional[str] = typer.Option(None, "-o", "--output", help="Write the diagram (JSON)."),
              plot: Optional[str] = typer.Option(None, "--plot", help="Write the diagram (PNG)."),
              seed: int = typer.Option(0, "--seed"), wall_time: float = WallOpt, json_out: bool = JsonOpt, quiet: bool = QuietOpt) -> None:
    """Continue limit cycles in a design parameter; detect, classify and locate bifurcations."""
    from workbench.pipeline import bifurcate as run
    from workbench.plots import plot_diagram

    sc, overrides = _load(scenario, param)
    for path, ext in ((output, ".json"), (plot, ".png")):
        if path is not None and not path.lower().endswith(ext):
            raise InputError(f"output file {path!r}: expected a name ending in {ext}")
    diagram = run(sc, param_name, p_from, p_to, overrides, seed=seed, n_seeds=seeds,
                  gains=_gains_from_file(gains, sc), progress=_progress_enabled(json_out, quiet))
    data = diagram.to_dict()
    data["scenario"] = sc.name
    data["wall_time"] = _budget_info()
    from workbench.io import OutputSet, write_json

    outputs = OutputSet()
    outputs.add(output, lambda tmp: write_json(tmp, data))
    outputs.add(plot, lambda tmp: plot_diagram(diagram, tmp, title=f"{sc.name}: limit cycles against {param_name}",
                                               state_names=sc.plant.state_names))
    text = _json_text(data) if json_out else (None if quiet else diagram.summary())
    outputs.commit()
    if text is not None:
        _echo(text)
    if diagram.incomplete:
        _exit_incomplete("; ".join(diagram.incomplete_reasons))


def _pair(opt: str, text: str, numeric: bool) -> list[Any]:
    parts = [t.strip() for t in str(text).split(",")]
    if len(parts) != 2 or not all(parts):
        raise InputError(f"{opt}: expected two comma-separated values, got {text!r}")
    if not numeric:
        return parts
    try:
        return [float(t) for t in parts]
    except ValueError:
        raise InputError(f"{opt}: expected two numbers, got {text!r}") from None


@app.command()
@guarded
def chart(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
          params: Optional[str] = typer.Option(None, "--params", help="Two design parameters NAME1,NAME2."),
          p_from: Optional[str] = typer.Option(None, "--from", help="Lower corner A1,A2 of the box."),
          p_to: Optional[str] = typer.Option(None, "--to", help="Upper corner B1,B2 of the box."),
          pareto: bool = typer.Option(False, "--pareto", help="The decay-noise front instead: certified min-noise "
                                      "designs over the decay (S5; --decays, --rate)."),
          decays: Optional[str] = typer.Option(None, "--decays", help="--pareto: decays E1,E2,... [1/s] (default: 7 around the main job's)."),
          rate: Optional[float] = typer.Option(None, "--rate", help="--pareto: the noise's sample rate [Hz] (default: h = 0.02/ω_ref, the synthesis default)."),
          param: Optional[list[str]] = ParamOpt,
          sweep: Optional[str] = typer.Option(None, "--sweep", help="Parquet of `workbench sweep` to overlay and compare."),
          gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON replacing the scenario's gains."),
          grid: Optional[str] = typer.Option(None, "--grid", help="p > 1 contacts: values N1,N2 of each parameter "
                                             "searched (default 5,3 with WORKBENCH_QUICK=1, else 9,5)."),
          output: Optional[str] = typer.Option(None, "-o", "--output", help="Write the chart (JSON)."),
          plot: Optional[str] = typer.Option(None, "--plot", help="Write the chart (PNG)."),
          seed: int = typer.Option(0, "--seed"), wall_time: float = WallOpt, json_out: bool = JsonOpt, quiet: bool = QuietOpt,
          verbose: bool = typer.Option(False, "--verbose", help="Also print every note of the searches and seeds.")) -> None:
    """Design chart: the fold curve of the limit cycles in two parameters (hybrid BVP continuation;
    for p > 1 contacts the bisected boundary of the limit-cycle search), or with --pareto the
    decay-noise front. Exit 0 a curve (point) traced, 1 none (one-line reason), 4 cut short by
    --wall-time."""
    import pathlib

    from workbench.chart import design_chart, plot_chart

    sc, overrides = _load(scenario, param)
    for path, ext in ((output, ".json"), (plot, ".png")):
        if path is not None and not path.lower().endswith(ext):
            raise InputError(f"output file {path!r}: expected a name ending in {ext}")
    if pareto:   # the decay-noise front (workbench.pareto)
        from workbench.pareto import decay_noise_chart, parse_decays, write_front

        front = decay_noise_chart(sc, overrides, decays=parse_decays(decays), sample_rate=rate)
        write_front(front, output, plot)
        if json_out or not quiet:
            _echo(_json_text(front.to_dict()) if json_out else front.summary())
        if not front.points:
            _echo(f"error: {_one_line(front.reason())}", err=True)
            raise typer.Exit(EXIT_FAIL)
        return
    for opt, val in (("--params", params), ("--from", p_from), ("--to", p_to)):
        if val is None:
            raise InputError(f"{opt}: required (or --pareto for the decay-noise front)")
    names = _pair("--params", params, False)
    lo, hi = _pair("--from", p_from, True), _pair("--to", p_to, True)
    n_grid = None if grid is None else [int(v) if float(v).is_integer() else v for v in _pair("--grid", grid, True)]
    if sweep is not None:   # the overlay's file is checked before the (long) continuation
        from workbench.chart import check_sweep_file

        check_sweep_file(sweep, names)
    show = _progress_enabled(json_out, quiet)
    result = design_chart(sc, names, lo, hi, overrides, sweep=sweep, seed=seed, gains=gains, grid=n_grid,
                          progress=(lambda m: _echo(m, err=True)) if show else None)
    data = result.to_dict()
    data["wall_time"] = _budget_info()
    from workbench.io import OutputSet, write_json

    outputs = OutputSet()
    outputs.add(output, lambda tmp: write_json(tmp, data))
    outputs.add(plot, lambda tmp: plot_chart(result, tmp))
    text = _json_text(data) if json_out else (None if quiet else result.summary(verbose=verbose))
    outputs.commit()
    if text is not None:
        _echo(text)
    if result.incomplete:
        _exit_incomplete("; ".join(result.incomplete_reasons))
    if not result.traced:
        _echo(f"error: {_one_line(result.reason())}", err=True)
        raise typer.Exit(EXIT_FAIL)


@app.command()
@guarded
def tune(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
         param_name: str = typer.Option(..., "--param-name", help="Design parameter to tune."),
         p_from: float = typer.Option(..., "--from", help="Start of the parameter range."),
         p_to: float = typer.Option(..., "--to", help="End of the parameter range."),
         margin: float = typer.Option(0.05, "--margin", help="Distance from the cycle/stability boundary (fraction of the range)."),
         param: Optional[list[str]] = ParamOpt, seed: int = typer.Option(0, "--seed"),
         wall_time: float = WallOpt, json_out: bool = JsonOpt, quiet: bool = QuietOpt) -> None:
    """Find the range without limit cycles and propose the value that minimises the steady-state bound."""
    from workbench.pipeline import tune_parameter

    sc, overrides = _load(scenario, param)
    if not 0 <= margin < 0.5:
        raise InputError(f"--margin: expected 0 <= margin < 0.5, got {margin!r}")
    result, diagram, linear = tune_parameter(sc, param_name, p_from, p_to, overrides, margin=margin, seed=seed,
                                             progress=_progress_enabled(json_out, quiet))
    data = result.to_dict()
    data.pop("diagram", None)
    data["linear_stability_intervals"] = [list(iv) for iv in linear]
    data["scenario"] = sc.name
    data["wall_time"] = _budget_info()
    if json_out:
        _print_json(data)
        if result.incomplete:
            _exit_incomplete("; ".join(result.incomplete_reasons))
        if data["proposed"] is None:
            raise typer.Exit(EXIT_FAIL)
        return
    _echo(f"{sc.name}: tuning {param_name} in [{p_from:g}, {p_to:g}]")
    if result.incomplete:
        _echo(f"  INCOMPLETE, {data['reason']}")
        _echo(f"  limit cycles found so far for {param_name} in {data['cycle_intervals'] or '(none yet)'}")
        _exit_incomplete("; ".join(result.incomplete_reasons))
    _echo(f"  linearly stable for {param_name} in {', '.join(f'[{a:.6g}, {b:.6g}]' for a, b in linear)}")
    _echo(f"  limit cycles for {param_name} in {data['cycle_intervals'] or 'none found'}")
    _echo(f"  no limit cycle found in {data['no_cycle_intervals']}")
    if data["proposed"] is None:
        _echo(f"  no proposal: {data['reason']}")
        raise typer.Exit(EXIT_FAIL)
    _echo(f"  proposed {param_name} = {data['proposed']:.6g} (steady-state bound {data['bound_at_proposed']:.4g}); "
               f"{data['reason']}")
    ver = data.get("verified") or {}
    if ver:
        _echo(f"  check at the proposal: {ver.get('n_cycles')} cycle(s) found by a fresh search of "
                   f"{ver.get('searched', {}).get('n_initial')} initial states")


@app.command("sweep")
@guarded
def sweep_cmd(scenario: str = typer.Argument(..., help="Built-in scenario name or TOML file."),
              grid: Optional[list[str]] = typer.Option(None, "--grid", help="NAME=START:STOP:COUNT (repeatable)."),
              samples: int = typer.Option(0, "--samples", help="Random samples of the uncertain parameters."),
              uncertain: Optional[list[str]] = typer.Option(None, "--uncertain", help="NAME=±PCT (repeatable)."),
              task: str = typer.Option("verify", "--task", help="verify | orbits | synthesize | simulate"),
              scheduler: Optional[str] = typer.Option(None, "--scheduler", help="tcp://HOST:PORT of a Dask scheduler, or 'serial'."),
              workers: Optional[int] = typer.Option(None, "--workers", help="Local cluster workers (default: min(2, cores))."),
              output: str = typer.Option("results.parquet", "-o", "--output", help="Parquet file for the rows."),
              resume: bool = typer.Option(False, "--resume", help="Skip points already in the output file "
                                          "(matched by parameter values; a changed grid is refused)."),
              extend: bool = typer.Option(False, "--extend", help="With --resume: the grid or samples changed; "
                                          "keep the file's rows and add the new points."),
              seed: int = typer.Option(0, "--seed"), param: Optional[list[str]] = ParamOpt,
              gains: Optional[str] = typer.Option(None, "--gains", help="Gain-set JSON replacing the scenario's "
                                                  "gains at every point (e.g. of `workbench synthesize -o`)."),
              json_out: bool = JsonOpt, quiet: bool = QuietOpt) -> None:
    """Sweep a grid and/or random samples of uncertain parameters on Dask; one Parquet row per point."""
    from workbench.sweep import parse_grids, parse_uncertainties, sweep

    sc, overrides = _load(scenario, param)
    if not output.lower().endswith(".parquet"):
        raise InputError(f"-o: expected a .parquet file name, got {output!r}")
    if samples < 0:
        raise InputError(f"--samples: expected >= 0, got {samples}")
    if extend and not resume:
        raise InputError("--extend: only with --resume (it extends an existing output file)")
    if workers is not None and workers < 1:
        raise InputError(f"--workers: expected >= 1, got {workers}")
    grids, unc = parse_grids(grid), parse_uncertainties(uncertain)
    if not grids and not samples:
        raise InputError("sweep: give at least one --grid or --samples N with --uncertain")
    result = sweep(sc, grid=grids or None, samples=samples, uncertain=unc or None, seed=seed, task=task,
                   scheduler=scheduler, workers=workers, output=output, resume=resume, extend=extend,
                   progress=_progress_enabled(json_out, quiet) or (not json_out and not quiet),
                   fixed=overrides or None, gains=gains)
    from workbench.maps import robustness_summary

    summary = robustness_summary(result)
    if json_out:
        _print_json({"output": str(result.path), "rows": result.table.num_rows, "summary": summary,
                     "info": result.info})
    elif not quiet:
        if result.info.get("resume"):
            _echo(result.info["resume"]["note"])
        _echo(f"wrote {result.path}: {result.table.num_rows} rows")
        if isinstance(summary, dict):
            for k, v in summary.items():
                _echo(f"  {k}: {v}")


@app.command("map")
@guarded
def map_cmd(results: str = typer.Argument(..., help="Parquet file written by `workbench sweep`."),
            x: str = typer.Option(..., "--x", help="Swept parameter on the x axis."),
            y: Optional[str] = typer.Option(None, "--y", help="Swept parameter on the y axis (none: 1-D plot)."),
            color: str = typer.Option("amplitude", "--color", help="Metric to colour by (e.g. amplitude, verdict, bound)."),
            output: str = typer.Option(..., "-o", "--output", help="PNG to write."),
            robustness: Optional[str] = typer.Option(None, "--robustness", help="Also write the robustness summary plot (PNG)."),
            json_out: bool = JsonOpt) -> None:
    """Stability map of a sweep (and the robustness summary of an uncertainty sweep)."""
    import pathlib

    from workbench.maps import plot_map, plot_robustness, robustness_summary

    if not pathlib.Path(results).is_file():
        raise InputError(f"results: {results!r} is not a file")
    for path in (output, robustness):
        if path is not None and not path.lower().endswith(".png"):
            raise InputError(f"output file {path!r}: expected a name ending in .png")
    from workbench.io import OutputSet
    from workbench.maps import load

    table = load(results)[0]   # read once (the sweep metadata stays in its schema)
    data = {"map": output, "summary": robustness_summary(table)}
    outputs = OutputSet()
    outputs.add(output, lambda tmp: plot_map(table, x, y, color, tmp))
    if robustness:
        outputs.add(robustness, lambda tmp: plot_robustness(table, tmp))
        data["robustness_plot"] = robustness
    if json_out:
        text = _json_text(data)
    else:
        text = "\n".join([f"wrote {output}" + (f" and {robustness}" if robustness else "")]
                         + [f"  {k}: {v}" for k, v in data["summary"].items()])
    outputs.commit()
    _echo(text)


@app.command()
@guarded
def identify(data: str = typer.Argument(..., help="Record: CSV with a header, or a MATLAB .mat file."),
             out_dir: Optional[str] = typer.Option(None, "-o", "--output-dir",
                                                   help="Write identification.json, plots (and scenario.toml)."),
             columns: Optional[str] = typer.Option(None, "--columns",
                                                   help="t=NAME,position=NAME,input=NAME[,reference=NAME]."),
             input_gain: str = typer.Option("1", "--input-gain",
                                            help="Force per unit of the recorded input (N/V), or a .mat variable name."),
             law: str = typer.Option("auto", "--law", help="auto | coulomb | asymmetric | stribeck-exp | stribeck-rational"),
             delta: Optional[str] = typer.Option(None, "--delta", help="Stribeck exponent: a number, or free (default)."),
             cutoff: Optional[float] = typer.Option(None, "--cutoff", help="Differentiation filter cutoff [Hz] (default: from the data)."),
             v_min: Optional[float] = typer.Option(None, "--v-min", help="Exclude |v| <= V_MIN (default: 5 sigma of the velocity noise)."),
             loop: Optional[str] = typer.Option(None, "--loop", help="Recorded loop for the replay: kp=,kv=[,delay=1,umax=,kff=]."),
             method: str = typer.Option("idim-ls", "--method",
                                        help="idim-ls (default) | output-error (refine on the simulation error; needs --loop)."),
             rotary: bool = typer.Option(False, "--rotary", help="Units rad, N m, kg m^2 instead of m, N, kg."),
             instrument: str = typer.Option("auto", "--instrument", help="auto (reference if recorded) | reference | none (plain LS)."),
             scenario_out: Optional[str] = typer.Option(None, "--scenario-out", help="Write the identified scenario (TOML)."),
             json_out: bool = JsonOpt) -> None:
    """Identify the axis and its friction law from measured data (IDIM-LS or reference-instrumented IDIM, 95 % autocorrelation-consistent intervals)."""
    from workbench.identify.report import run_identify

    text, outputs = run_identify(data, out_dir=out_dir, columns=columns, input_gain=input_gain, law=law, delta=delta,
                                 cutoff=cutoff, v_min=v_min, loop=loop, method=method, rotary=rotary,
                                 scenario_out=scenario_out, json_out=json_out, instrument=instrument)
    outputs.commit()
    typer.echo(text)


@app.command()
@guarded
def experiment(speeds: str = typer.Option(..., "--speeds", help="Plateau speeds: V1,V2,... or LO:HI:N (log-spaced)."),
               output: str = typer.Option(..., "-o", "--output", help="Reference CSV to write."),
               segment: float = typer.Option(1.0, "--segment", help="Duration of each constant-velocity plateau [s]."),
               dwell: float = typer.Option(0.5, "--dwell", help="Rest between segments [s]."),
               accel: Optional[float] = typer.Option(None, "--accel", help="Ramp acceleration (default: top speed in 0.1 s)."),
               rate: float = typer.Option(1000.0, "--rate", help="Sample rate [Hz]."),
               json_out: bool = JsonOpt) -> None:
    """Write a reference for identifying the Stribeck curve (constant-velocity segments both ways)."""
    from workbench.identify.report import run_experiment

    text, outputs = run_experiment(speeds, output, segment=segment, dwell=dwell, accel=accel, rate=rate,
                                   json_out=json_out)
    outputs.commit()
    typer.echo(text)


def main() -> None:  # pragma: no cover - console entry point alias
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
