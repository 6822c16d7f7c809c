"""The restricted expression parser: accepts arithmetic of declared names, refuses code."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.models.expressions import ExpressionError, evaluate, parse_expression

NAMES = {"J", "Fv", "r", "alpha"}


def test_arithmetic_and_functions() -> None:
    e = parse_expression("-J*r**2 + sqrt(4)*Fv/2 - (alpha - 1)", NAMES)
    value = evaluate(e, {"J": 0.026, "Fv": 0.071, "r": 5.0, "alpha": 1.2})
    assert value == pytest.approx(-0.026 * 25 + 0.071 - 0.2, rel=1e-14)
    assert evaluate(parse_expression("pi", NAMES), {}) == pytest.approx(math.pi)


@pytest.mark.parametrize("text", [
    "__import__('os').system('echo pwned')",
    "open('/etc/passwd')",
    "J.__class__",
    "[x for x in (1, 2)]",
    "lambda: 1",
    "J if r else Fv",
    "'text'",
    "J[0]",
    "eval('1')",
    "exec('import os')",
    "sqrt(J, r)",
    "sqrt(x=J)",
    "1 < 2",
    "J; import os",
    "(lambda f: f)(1)",
    "r ** 1000",
    "()",
    "",
])
def test_hostile_or_malformed_is_refused(text: str) -> None:
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, NAMES, field="gains.N[0]")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("gains.N[0]")


def test_undeclared_name_is_named() -> None:
    with pytest.raises(ExpressionError, match="undeclared name 'mass'"):
        parse_expression("mass * 2", NAMES)


def test_complex_result_is_refused() -> None:
    with pytest.raises(ExpressionError, match="not a finite real"):
        evaluate(parse_expression("sqrt(J - 1)", NAMES), {"J": 0.5})


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.text(max_size=40))
def test_random_text_parses_or_fails_cleanly(text: str) -> None:
    try:
        parse_expression(text, NAMES)
    except ExpressionError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(0.01, 10.0), st.floats(-5.0, 5.0))
def test_compiled_evaluation_matches_sympy_evalf(J: float, r: float) -> None:
    # The fast (lambdified) evaluator must agree with sympy's own evalf to rounding.
    from workbench.models.expressions import _evaluate_symbolic

    e = parse_expression("-J*r**2 + sqrt(J)*exp(-abs(r)) + atan(r)/J - log(J)", NAMES)
    values = {"J": J, "r": r}
    assert evaluate(e, values) == pytest.approx(_evaluate_symbolic(e, values), rel=1e-12, abs=1e-12)
