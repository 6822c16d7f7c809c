"""Restricted arithmetic expressions for scenario files.

Gains in a scenario may be written as expressions of design parameters and plant parameters,
e.g. ``N = ["-J*r**2", "Fv - J*r"]`` (SPEC §7.4). Scenario files are data, never code: the text
is tokenised by :func:`ast.parse` in ``eval`` *mode* (which only builds a syntax tree and runs
nothing) and the tree is walked by hand, accepting numbers, declared names, ``+ - * / **``,
unary signs, parentheses and a short whitelist of functions. Anything else (attribute access,
subscripts, calls to other names, strings, lambdas, comprehensions, ...) is refused with a
one-line error. ``eval``, ``sympify`` and ``parse_expr`` are never called on raw text.

The result is a :class:`sympy.Expr` built node by node from the accepted tree, so expressions
can be substituted symbolically (closed-loop assembly) or evaluated numerically.
"""
from __future__ import annotations

import ast
import math
import unicodedata
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import sympy as sp

from workbench.errors import ExpressionError

__all__ = ["ExpressionError", "parse_expression", "evaluate", "ALLOWED_FUNCTIONS", "check_name", "non_ascii"]

#: Functions a scenario expression may call (name → sympy function).
ALLOWED_FUNCTIONS: dict[str, sp.Function] = {
    "sqrt": sp.sqrt,
    "exp": sp.exp,
    "log": sp.log,
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "atan": sp.atan,
    "abs": sp.Abs,
}
_CONSTANTS = {"pi": sp.pi}
_MAX_LENGTH = 500
_MAX_DEPTH = 40
#: Largest |log10| of a constant sub-expression: beyond it the number is no finite double
#: anyway. Checked *before* a constant power a ** b is built, because exact big-integer powers
#: of powers would hang ((((9**64)**64)**64)**64 has ~1.7e7 digits), and after every other
#: constant operation (sympy's evalf of such constants can lose all accuracy).
_MAX_LOG10 = 308.0


def non_ascii(text: str) -> str | None:
    """A description of the first non-ASCII character of ``text`` (None if all ASCII).

    Names are ASCII only: Python's parser NFKC-normalises identifiers, so ``𝐊d`` would be read
    as ``Kd`` and ``ｓｑｒｔ`` as ``sqrt``; look-alike names are refused instead of merged."""
    for i, ch in enumerate(text):
        if ord(ch) > 127:
            return (f"non-ASCII character {ch!r} (U+{ord(ch):04X} {unicodedata.name(ch, 'unnamed')}) at "
                    f"position {i + 1}; names and expressions are ASCII only")
    return None


def check_name(name: str, field: str) -> str:
    """``name`` if it is an ASCII identifier; otherwise an :class:`ExpressionError` naming
    ``field`` and the offending character."""
    why = non_ascii(name)
    if why is not None:
        raise ExpressionError(f"{field}: {name!r} has a {why}")
    if not name.isidentifier():
        raise ExpressionError(f"{field}: {name!r} is not a valid name (letters, digits, _)")
    return name


def parse_expression(text: str | float | int, names: Iterable[str], *, field: str = "expression") -> sp.Expr:
    """Parse ``text`` into a sympy expression over the declared ``names``.

    Parameters
    ----------
    text
        The expression text, or a plain number.
    names
        Declared names (design and plant parameters) that may appear.
    field
        The scenario key being parsed, used in error messages.

    Raises
    ------
    ExpressionError
        One line naming ``field`` and the offending text.
    """
    if isinstance(text, bool):
        raise ExpressionError(f"{field}: expected a number or an expression, got {text!r}")
    if isinstance(text, (int, float)):
        if not _finite_number(text):
            what = repr(text) if isinstance(text, float) else "(an integer beyond the double range)"
            raise ExpressionError(f"{field}: non-finite number {what}")
        return sp.Float(float(text)) if isinstance(text, float) else sp.Integer(int(text))
    if not isinstance(text, str):
        raise ExpressionError(f"{field}: expected a number or an expression string, got {type(text).__name__}")
    if len(text) > _MAX_LENGTH:
        raise ExpressionError(f"{field}: expression longer than {_MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError(f"{field}: empty expression")
    why = non_ascii(text)
    if why is not None:
        raise ExpressionError(f"{field}: {why}, in {text!r}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError) as exc:
        raise ExpressionError(f"{field}: cannot parse {text!r} ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    declared = {n: sp.Symbol(n, real=True) for n in names}
    return _Walker(declared, field, text).visit(tree.body, 0)


class _Walker:
    def __init__(self, declared: Mapping[str, sp.Symbol], field: str, text: str) -> None:
        self.declared = declared
        self.field = field
        self.text = text

    def fail(self, why: str) -> ExpressionError:
        return ExpressionError(f"{self.field}: {why} in {self.text!r}")

    def in_range(self, value: sp.Expr) -> sp.Expr:
        """A constant result must be zero or within the double range (|log10| ≤ _MAX_LOG10)."""
        if value.is_number and not value.is_zero and _log10_abs(value) > _MAX_LOG10:
            raise self.fail(f"number out of range (beyond 1e±{_MAX_LOG10:.0f})")
        return value

    def visit(self, node: ast.AST, depth: int) -> sp.Expr:
        if depth > _MAX_DEPTH:
            raise self.fail("expression nested too deeply")
        if isinstance(node, ast.Constant):
            value = node.value
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(f"constant {value!r} is not a number")
            if not _finite_number(value):
                raise self.fail("non-finite number")
            return sp.Integer(value) if isinstance(value, int) else sp.Float(value)
        if isinstance(node, ast.Name):
            if node.id in self.declared:
                return self.declared[node.id]
            if node.id in _CONSTANTS:
                return _CONSTANTS[node.id]
            raise self.fail(f"undeclared name {node.id!r}")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            operand = self.visit(node.operand, depth + 1)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.BinOp):
            left = self.visit(node.left, depth + 1)
            right = self.visit(node.right, depth + 1)
            if isinstance(node.op, ast.Add):
                return self.in_range(left + right)
            if isinstance(node.op, ast.Sub):
                return self.in_range(left - right)
            if isinstance(node.op, ast.Mult):
                return self.in_range(left * right)
            if isinstance(node.op, ast.Div):
                if right.is_zero:
                    raise self.fail("division by zero")
                return self.in_range(left / right)
            if isinstance(node.op, ast.Pow):
                if right.is_number:
                    try:
                        r = complex(right)
                    except (TypeError, ValueError, OverflowError):
                        raise self.fail("exponent is not a finite number") from None
                    if not (math.isfinite(r.real) and math.isfinite(r.imag)):
                        raise self.fail("exponent is not a finite number")
                    if abs(r) > 64:
                        raise self.fail("exponent larger than 64")
                    if left.is_number and not left.is_zero and abs(r) * _log10_abs(left) > _MAX_LOG10:
                        raise self.fail(f"number out of range (|a**b| beyond 1e±{_MAX_LOG10:.0f})")
                return self.in_range(left**right)
            raise self.fail(f"operator {type(node.op).__name__} is not allowed")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in ALLOWED_FUNCTIONS:
                name = node.func.id if isinstance(node.func, ast.Name) else type(node.func).__name__
                raise self.fail(f"call to {name!r} is not allowed (allowed: {', '.join(sorted(ALLOWED_FUNCTIONS))})")
            if node.keywords or len(node.args) != 1:
                raise self.fail(f"{node.func.id} takes exactly one positional argument")
            return self.in_range(ALLOWED_FUNCTIONS[node.func.id](self.visit(node.args[0], depth + 1)))
        raise self.fail(f"{type(node).__name__} is not allowed")


def _finite_number(value: int | float) -> bool:
    """A finite double (an int beyond 1e308 is not)."""
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _log10_abs(x: sp.Expr) -> float:
    """|log10 |x|| of a sympy number (inf when it cannot be evaluated)."""
    try:
        v = complex(sp.log(sp.Abs(x), 10).evalf(15))
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        return math.inf
    return abs(v.real) if math.isfinite(v.real) else math.inf


_COMPILED: dict[sp.Expr, tuple[Any, tuple[str, ...]]] = {}



def lambdify_numpy(args: Any, expr: Any, *, cse: bool = False) -> Any:
    """``sympy.lambdify(args, expr)`` as NumPy code: the one place the workbench lambdifies.

    ``modules=[np]`` (the module, not ``"numpy"``): the same printer and code, without sympy's
    ``from numpy import *``, which imports numpy.f2py/ma/random/testing (~0.1 s per process).
    ``cse``: common subexpressions computed once (the closed-loop matrices).

    Examples
    --------
    >>> x = sp.Symbol("x", real=True)
    >>> lambdify_numpy([x], 2 * x)(3.0)
    6.0
    """
    return sp.lambdify(args, expr, modules=[np], cse=cse)


def evaluate(expr: sp.Expr, values: Mapping[str, float], *, field: str = "expression") -> float:
    """Evaluate a parsed expression numerically; one-line error if it is not a finite real.

    The expression is lambdified once (cached by expression) and evaluated with complex
    arithmetic (NumPy complex128), so ``sqrt`` of a negative number is reported instead of raising.
    """
    if expr.is_number:
        try:
            value = complex(expr)
        except (TypeError, ValueError, OverflowError, ZeroDivisionError) as exc:
            raise ExpressionError(f"{field}: cannot evaluate ({exc})") from None
        return _finite_real(value, field)
    entry = _COMPILED.get(expr)
    if entry is None:
        names = tuple(sorted(s.name for s in expr.free_symbols))
        fn = lambdify_numpy([sp.Symbol(n, real=True) for n in names], expr)
        entry = (fn, names)
        if len(_COMPILED) < 10_000:
            _COMPILED[expr] = entry
    fn, names = entry
    missing = [n for n in names if n not in values]
    if missing:
        raise ExpressionError(f"{field}: no value for {', '.join(missing)}")
    try:
        with np.errstate(all="ignore"):
            result = complex(fn(*[np.complex128(values[n]) for n in names]))
    except (ZeroDivisionError, OverflowError, ValueError) as exc:
        raise ExpressionError(f"{field}: cannot evaluate ({exc})") from None
    return _finite_real(result, field)


def _finite_real(result: complex, field: str) -> float:
    if abs(result.imag) > 1e-12 * max(1.0, abs(result.real)) or not math.isfinite(result.real):
        raise ExpressionError(f"{field}: evaluates to {result!r}, not a finite real number")
    return float(result.real)


def _evaluate_symbolic(expr: sp.Expr, values: Mapping[str, float], *, field: str = "expression") -> float:
    """Reference evaluation with sympy's evalf (used by tests to cross-check :func:`evaluate`)."""
    subs = {sym: values[sym.name] for sym in expr.free_symbols if sym.name in values}
    missing = sorted(sym.name for sym in expr.free_symbols if sym.name not in values)
    if missing:
        raise ExpressionError(f"{field}: no value for {', '.join(missing)}")
    try:
        result = complex(expr.evalf(subs=subs))
    except (TypeError, ValueError, ZeroDivisionError) as exc:
        raise ExpressionError(f"{field}: cannot evaluate ({exc})") from None
    if abs(result.imag) > 1e-12 * max(1.0, abs(result.real)) or not math.isfinite(result.real):
        raise ExpressionError(f"{field}: evaluates to {result!r}, not a finite real number")
    return float(result.real)
