"""Every exception that workbench raises on purpose, in one module.

Hand-written (no library code): one base class and two branches that say what the caller
should do. (python-control's ``control/exception.py`` defines its exceptions without a shared
base; here ``except WorkbenchError`` catches every error raised on purpose.)

::

    WorkbenchError
    ├── BudgetExhausted                the --wall-time budget ran out before the work it was for
    │                                  (start-up, synthesis): the CLI prints one line, exits 4
    ├── InputError (ValueError)        bad input: the CLI prints one line and exits 2
    │   ├── PlantError, ScenarioError, ExpressionError      (workbench.models)
    │   ├── NoFiniteSectorBound                             (a law without a finite λ [6.5])
    │   ├── GainSetError                                    (workbench.synthesis)
    │   ├── CompensatorError                                (sample-rate settings, export)
    │   ├── SweepError, MapError                            (workbench.sweep, workbench.maps)
    │   ├── OutputError (also an OSError)                   (workbench.io: cannot write -o)
    │   ├── DataError                                       (workbench.identify: a bad record)
    │   └── (raised directly by the CLI for bad options)
    └── NumericalError (RuntimeError)  a computation failed: reported as a verdict, or the CLI
        │                              prints the reason and exits 1
        ├── FlowError, ShootingError                        (periodic orbits)
        ├── ClusterLost                                     (workbench.sweep: the Dask cluster went away)
        ├── ContinuationError                               (continuation, tuning)
        │   └── HybridBVPError                              (hybrid BVP, fold curves)
        ├── IdentificationError                             (workbench.identify: no law fitted)
        └── SynthesisError (also a ValueError)              (no certified design; ``kind``)

:class:`SynthesisError` is the one class whose branch depends on its ``kind``: ``"input"``
(malformed matrices, options) is bad input, every other kind (structural refusal, infeasible
LMI, rejected certificate, solver crash) is a design that does not exist for this input. Its
:attr:`~WorkbenchError.exit_code` follows the kind; it derives from ``ValueError`` too, as it
always has.

The historical homes re-export the classes (``workbench.models.scenario.ScenarioError``,
``workbench.verify.orbits.shooting.FlowError``, ``workbench.synthesis.SynthesisError``, ...), so existing
imports keep working; new code imports from here.

Examples
--------
>>> from workbench.errors import InputError, NumericalError, ScenarioError, FlowError
>>> issubclass(ScenarioError, InputError) and issubclass(ScenarioError, ValueError)
True
>>> issubclass(FlowError, NumericalError) and issubclass(FlowError, RuntimeError)
True
>>> ScenarioError("bad key 'a\\nb'").exit_code, str(ScenarioError("bad key 'a\\nb'"))
(2, "bad key 'a\\\\nb'")
>>> SynthesisError("LMI infeasible", kind="infeasible").exit_code
1
"""
from __future__ import annotations

import math
import re
from typing import Any

__all__ = [
    "WorkbenchError", "InputError", "NumericalError", "BudgetExhausted", "EXIT_INCOMPLETE", "exit_code", "printable",
    "PlantError", "ScenarioError", "ExpressionError", "NoFiniteSectorBound", "GainSetError",
    "CompensatorError", "DataError", "IdentificationError",
    "SweepError", "MapError", "OutputError",
    "FlowError", "ShootingError", "ClusterLost", "SolverTimeLimit", "ContinuationError", "HybridBVPError", "SynthesisError", "STATUS_BY_KIND",
]

#: CLI exit status per branch (0 pass and 1 fail are verdicts; 3 is a bug).
EXIT_INPUT, EXIT_NUMERICAL, EXIT_INTERNAL = 2, 1, 3
#: CLI exit status of a result cut short by its wall-time budget (docs/cli.md "incomplete")
EXIT_INCOMPLETE = 4


#: control characters that a terminal interprets (C0 but tab and newline, DEL, C1, and the
#: Unicode bidirectional overrides that reorder what is shown)
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def printable(text: object, *, one_line: bool = False) -> str:
    r"""``text`` safe to write to a terminal: every control character (ESC, NUL, BEL, CR, C1,
    bidi overrides) written as a visible escape (``\x1b``, ``\u202e``), so a name or
    description cannot move the cursor, clear the screen, set the window title or hide a
    verdict. Tabs and newlines stay, unless ``one_line`` (then ``\n`` as well).

    Examples
    --------
    >>> printable("arm\x1b[2J\x1b]0;title\x07 ok")
    'arm\\x1b[2J\\x1b]0;title\\x07 ok'
    >>> printable("a\nb", one_line=True)
    'a\\nb'
    """
    out = _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}" if ord(m.group()) < 0x100
                       else f"\\u{ord(m.group()):04x}", str(text))
    return out.replace("\n", "\\n") if one_line else out


def _one_line(message: object) -> str:
    """The message on one line whatever it quotes (TOML keys and values may hold newlines), with
    every control character escaped (:func:`printable`)."""
    return printable(str(message).replace("\r", "\\r"), one_line=True)


class WorkbenchError(Exception):
    """Base class of every exception workbench raises on purpose.

    Catch this to handle any workbench failure; catch a branch (:class:`InputError`,
    :class:`NumericalError`) to tell bad input from a failed computation.

    Attributes
    ----------
    exit_code : int
        Status the CLI exits with when this error reaches it (2 bad input, 1 numerical).
    """

    exit_code: int = EXIT_INTERNAL


class InputError(WorkbenchError, ValueError):
    """Bad input: the message is one line and names the field and the value (CLI exit 2)."""

    exit_code = EXIT_INPUT

    def __init__(self, message: object = "", *args: Any) -> None:
        super().__init__(_one_line(message), *args)


class NumericalError(WorkbenchError, RuntimeError):
    """A computation failed on valid input (integration, Newton, continuation, solver).

    Library code reports it in a verdict where it can; the CLI prints the reason and exits 1.
    """

    exit_code = EXIT_NUMERICAL


class BudgetExhausted(WorkbenchError):
    """The wall-time budget was used up by an uninterruptible phase (the start-up: imports and
    loading or compiling the simulator; the synthesis: the LMI solves) before the work the
    phase was for: nothing is reported as a result. The CLI prints ``incomplete: <message>`` and
    exits 4 (under ``--json`` an object with ``status: "incomplete"``, ``phase``, ``reason`` and
    ``wall_time``).

    Attributes
    ----------
    phase : str
        The phase that ran out of time (``"start-up"``, ``"synthesis"``).
    wall_time : dict
        ``{budget_s, elapsed_s, status: "wall_time"}`` when the phase ended [s].
    """

    exit_code = EXIT_INCOMPLETE

    def __init__(self, message: object, *, phase: str, wall_time: dict[str, Any] | None = None) -> None:
        super().__init__(_one_line(message))
        self.phase = phase
        self.wall_time = dict(wall_time or {})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``status, phase, reason, wall_time``."""
        return {"status": "incomplete", "phase": self.phase, "reason": str(self), "wall_time": self.wall_time}


def exit_code(exc: BaseException) -> int | None:
    """CLI exit status for ``exc``: 2 bad input, 1 numerical failure, ``None`` if not ours.

    Examples
    --------
    >>> exit_code(ScenarioError("x")), exit_code(FlowError("y")), exit_code(KeyError("z"))
    (2, 1, None)
    """
    return exc.exit_code if isinstance(exc, WorkbenchError) else None


# ------------------------------------------------------------------------------ bad input
class PlantError(InputError):
    """A plant definition or parameter value is invalid (one-line message naming the field)."""


class ScenarioError(InputError):
    """A scenario is invalid; the message is one line naming the key and the value."""


class ExpressionError(InputError):
    """An expression in a scenario file is malformed or not allowed."""


class GainSetError(InputError):
    """Invalid or incompatible gain set; the message is one line and names the field."""


class CompensatorError(InputError):
    """A sample-rate setting (rate, encoder or DAC step, saturation, delay, discretisation) or a
    firmware-export option is invalid; the message is one line and names the field."""


class SweepError(InputError):
    """Invalid sweep input; the message is one line naming the bad item."""


class MapError(InputError):
    """Bad map input; the message is one line naming it."""


class OutputError(InputError, OSError):
    """An output file cannot be written; the message names the user's path (never a temp file).

    Also an ``OSError``, as it always was (the file system refused).
    """


class DataError(InputError):
    """A measured record cannot be used (missing column, NaN, time not increasing, too short, ...);
    the message is one line naming the file, the column and the value."""


class NoFiniteSectorBound(InputError):
    """No finite λ satisfies the incremental sector condition [6.5] for this law.

    Parameters
    ----------
    reason
        One-line human-readable reason (also available as the ``reason`` attribute).
    """

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


# ------------------------------------------------------------------------ numerical failure
class IdentificationError(NumericalError):
    """An identification failed numerically (no law could be fitted to the record)."""


class FlowError(NumericalError):
    """The flow could not be evaluated (integration failure, Zeno, repulsive sliding, ...)."""


class ShootingError(NumericalError):
    """Newton's method on the periodic-orbit equations did not converge.

    Attributes
    ----------
    residual, iterations, x, T
        Last residual norm, Newton iterations used, last iterate (state, period).
    """

    def __init__(self, msg: str, *, residual: float | None = None, iterations: int = 0,
                 x: Any = None, T: float | None = None):
        super().__init__(msg)
        self.residual = residual
        self.iterations = iterations
        self.x = x
        self.T = T


class ClusterLost(NumericalError):
    """A Dask cluster went away during a sweep (scheduler unreachable, or no worker left for
    ``workbench.sweep.CLUSTER_WAIT_S``): the CLI exits 1; the finished rows are kept for
    ``--resume``."""


class SolverTimeLimit(WorkbenchError):
    """The time limit given to the synthesis's convex solves
    (:func:`workbench.synthesis.time_limit.solver_time_limit`) was used up: the synthesis has no
    answer (neither a design nor a proof that none exists). :func:`workbench.pipeline.synthesize_and_verify`
    turns it into :class:`BudgetExhausted` naming the phase ``synthesis``."""

    exit_code = EXIT_INCOMPLETE


class ContinuationError(NumericalError):
    """Continuation or tuning could not start or continue (no orbit to start from, ...)."""


class HybridBVPError(ContinuationError):
    """The hybrid BVP could not be built or solved (unsupported mode, no convergence, ...)."""


#: JSON ``status`` reported for each :class:`SynthesisError` kind.
STATUS_BY_KIND: dict[str, str] = {
    "structural": "refused",      # a structural pre-check shows no design can exist
    "infeasible": "infeasible",   # the LMI has no solution for the requested options
    "certificate": "uncertified",  # the independent verification rejected the solver's answer
    "input": "invalid",           # malformed input (shapes, non-finite values, unknown options)
    "solver": "solver-error",     # the solver crashed or returned an unusable status
}


def _json_float(x: float) -> float | None:
    """Map non-finite floats to ``None`` so that the dict is strict JSON."""
    x = float(x)
    return x if math.isfinite(x) else None


class SynthesisError(NumericalError, ValueError):
    """Synthesis or certification failed; the message is one line and names the reason.

    Attributes
    ----------
    kind : str
        One of ``structural``, ``infeasible``, ``certificate``, ``input``, ``solver``
        (see :data:`STATUS_BY_KIND`).
    check : Check or None
        The failed check (:class:`workbench.synthesis.errors.Check`), when the failure is a
        named test.
    details : dict
        Extra JSON-ready information (solver status, bounds, ...).
    exit_code : int
        2 for ``kind == "input"`` (bad input), 1 otherwise (no design exists).
    """

    def __init__(self, message: str, *, kind: str = "infeasible", check: Any = None,
                 details: dict[str, Any] | None = None) -> None:
        message = " ".join(str(message).split())  # guarantee one line
        super().__init__(message)
        if kind not in STATUS_BY_KIND:
            raise ValueError(f"unknown SynthesisError kind {kind!r}")
        self.kind = kind
        self.check = check
        self.details = dict(details or {})

    @property
    def exit_code(self) -> int:  # type: ignore[override]
        return EXIT_INPUT if self.kind == "input" else EXIT_NUMERICAL

    @property
    def status(self) -> str:
        """JSON status word (``refused``, ``infeasible``, ``uncertified``, ...)."""
        return STATUS_BY_KIND[self.kind]

    @property
    def margin(self) -> float | None:
        """Signed margin of the failed check (``None`` without one)."""
        return None if self.check is None else self.check.margin

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``status, kind, reason, check, margin, details``."""
        return {
            "status": self.status,
            "kind": self.kind,
            "reason": str(self),
            "check": None if self.check is None else self.check.name,
            "margin": None if self.check is None else _json_float(self.check.margin),
            "details": self.details,
        }
