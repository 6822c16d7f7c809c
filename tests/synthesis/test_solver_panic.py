"""A Clarabel panic is a solver failure of the synthesis, not an escaping BaseException.

Clarabel's Rust core can panic on a badly scaled program (``PanicException: Eigval error:
Eigen(1)`` was seen on a random plant of tests/synthesis/test_random.py). The panic class
derives from BaseException, so it escaped every ``except cp.error.SolverError``. Here the solve
is replaced by one that panics the same way, and the synthesis must end in its own error.
"""
from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from workbench.synthesis import SynthesisError
from workbench.synthesis.kyp import synthesize_observer

#: the class pyo3 raises for a Rust panic: a BaseException named PanicException
PanicException = type("PanicException", (BaseException,), {})

# a 2-state mass with friction at the velocity, position measured: feasible when the solver works
A = np.array([[0.0, 1.0], [0.0, -1.0]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])
E = np.array([[0.0, 1.0]])


def test_the_plant_is_feasible_when_the_solver_works() -> None:
    d = synthesize_observer(A, B, C, E, 0.0, objective="feasible")
    assert d.decay_rate > 0


def test_a_panicking_solver_ends_in_a_synthesis_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def panic(self, *args, **kwargs):
        raise PanicException("Eigval error: Eigen(1)")

    monkeypatch.setattr(cp.Problem, "solve", panic)
    with pytest.raises(SynthesisError) as info:
        synthesize_observer(A, B, C, E, 0.0, objective="feasible")
    msg = str(info.value)
    assert msg and "\n" not in msg


def test_other_base_exceptions_still_pass_through(monkeypatch: pytest.MonkeyPatch) -> None:
    def interrupt(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cp.Problem, "solve", interrupt)
    with pytest.raises(KeyboardInterrupt):
        synthesize_observer(A, B, C, E, 0.0, objective="feasible")
