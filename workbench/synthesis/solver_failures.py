"""A solver that panics fails like a solver that reports an error.

Clarabel is written in Rust; an internal failure there (e.g. ``Eigval error`` in its PSD cone
on a badly scaled random plant) reaches Python as ``pyo3_runtime.PanicException``, which derives
from :class:`BaseException`, not :class:`Exception`. cvxpy passes it through, so without this
guard it escapes every ``except cp.error.SolverError`` of the synthesis and ends a CLI command
with a traceback instead of the synthesis's "solver failed" error. The class lives in a module
that cannot be imported (``pyo3_runtime``), so it is recognised by its name.
"""
from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["is_solver_panic", "panics_as_solver_errors"]


def is_solver_panic(exc: BaseException) -> bool:
    """True for the panic of a Rust solver extension (``pyo3_runtime.PanicException``).

    Examples
    --------
    >>> is_solver_panic(ValueError("x")), is_solver_panic(type("PanicException", (BaseException,), {})())
    (False, True)
    """
    return type(exc).__name__ == "PanicException"


@contextlib.contextmanager
def panics_as_solver_errors() -> Iterator[None]:
    """Run a cvxpy solve; a solver panic is raised again as ``cvxpy.error.SolverError`` (with
    the panic's message), so the caller's solver-failure path handles it. Anything else passes
    through unchanged.

    Examples
    --------
    >>> import cvxpy as cp
    >>> Panic = type("PanicException", (BaseException,), {})
    >>> try:
    ...     with panics_as_solver_errors():
    ...         raise Panic("Eigval error: Eigen(1)")
    ... except cp.error.SolverError as exc:
    ...     print(exc)
    the solver panicked: Eigval error: Eigen(1)
    """
    try:
        yield
    except BaseException as exc:
        if not is_solver_panic(exc):
            raise
        import cvxpy as cp
        raise cp.error.SolverError(f"the solver panicked: {exc}") from None
