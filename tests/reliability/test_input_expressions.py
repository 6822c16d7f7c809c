"""Input boundaries: expressions in scenario files cannot execute code and are refused fast.

docs/scenario-format.md "Expressions": numbers, declared names, ``+ - * / **``, parentheses,
``pi`` and a short list of functions; the text is walked as a syntax tree, never evaluated. The
side-effect probe is a sentinel file that every hostile expression tries to create; the speed
probe a hard time bound per expression (a refusal is syntactic: ≪ 1 s; the bound of 2 s is
there to catch hangs such as exact big-integer towers, which this suite found).
"""
from __future__ import annotations

import copy
import math
import pathlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.models.expressions import ExpressionError, evaluate, parse_expression
from workbench.models.scenario import ScenarioError, load_scenario, parse_scenario
from workbench.verify.simulation.assemble import closed_loop

from .conftest import assert_one_line, builtin_scenario_data, fuzz, time_limit

NAMES = ("J", "Fv", "r", "alpha")
VALUES = {"J": 0.026, "Fv": 0.071, "r": 5.0, "alpha": 1.2}
BOUND_S = 2.0


def hostile(sentinel: pathlib.Path) -> list[str]:
    s = str(sentinel)
    return [
        f"__import__('os').system('touch {s}')",
        f"open('{s}', 'w')",
        f"exec(\"open('{s}','w')\")",
        f"eval(\"open('{s}','w')\")",
        f"(lambda: open('{s}', 'w'))()",
        f"[open('{s}', 'w') for _ in (1,)]",
        f"sqrt(open('{s}', 'w'))",
        f"sqrt(x=open('{s}', 'w'))",
        f"sqrt(*[open('{s}', 'w')])",
        f"f\"{{open('{s}', 'w')}}\"",
        f"J if open('{s}', 'w') else r",
        f"(_ := open('{s}', 'w'))",
        f"sqrt.__globals__['__builtins__']['open']('{s}', 'w')",
        "().__class__.__bases__[0].__subclasses__()",
        "J.__class__.__mro__",
        "exp.__module__",
        "pi.evalf.__globals__",
        "__builtins__",
        "globals()",
        "sympify('1')",
        "sp.Symbol('x')",
        "J.real",
        "J[0]",
        "{}",
        "'text'",
        "b'bytes'",
        "...",
        "None",
        "True",
        "1j",
        "J @ r",
        "J // r",
        "J % r",
        "J << 2",
        "~J",
        "not J",
        "J < r",
        "J and r",
        "J; r",
        "J\nr",
        "#",
        "",
        "   ",
        "\x00",
    ]


@pytest.fixture
def sentinel(tmp_path) -> pathlib.Path:
    return tmp_path / "SENTINEL_code_was_executed"


def test_hostile_expressions_are_refused_without_side_effects(sentinel):
    for text in hostile(sentinel):
        with time_limit(BOUND_S, repr(text)), pytest.raises(ExpressionError) as exc:
            e = parse_expression(text, NAMES, field="gains.N")
            evaluate(e, VALUES, field="gains.N")  # only reached if parsing (wrongly) accepted it
        assert assert_one_line(exc.value).startswith("gains.N")
        assert not sentinel.exists(), f"{text!r} executed code"


HUGE = [
    "9**9**9", "2**1000", "10**64**2", "((9**64)**64)**64", "(((9**64)**64)**64)**64",
    "((((((10**64)**64)**64)**64)**64)**64)", "(2**64)**64", "1e308*1e308", "exp(exp(exp(exp(1000))))",
    "exp(1000)", "2**sqrt(-1)", "2**log(0)", "J**-70", "10**1e10", "(-8)**(1/3)", "log(0)", "tan(pi/2)",
    "1/(J-J)", "0**-1", "sqrt(-1)", "1e400", "-1e400", "1" + "0" * 400, "(" * 100 + "1" + ")" * 100,
    "-" * 499 + "1", "+" * 499 + "1", "J" + "*J" * 249, "sqrt(" * 60 + "2" + ")" * 60, "x" * 501,
]


@pytest.mark.parametrize("text", HUGE, ids=lambda t: t[:30])
def test_huge_long_and_deep_expressions_are_fast(text):
    # Each either evaluates to a finite double or is refused in one line — within the bound.
    # Before the fix "(((9**64)**64)**64)**64" computed a ~1.7e7-digit integer (minutes / OOM),
    # "2**sqrt(-1)" raised TypeError and "exp(exp(exp(exp(1000))))" OverflowError.
    with time_limit(BOUND_S, repr(text[:40])):
        try:
            value = evaluate(parse_expression(text, NAMES, field="f"), VALUES, field="f")
        except ExpressionError as exc:
            assert_one_line(exc)
            return
    assert math.isfinite(value)


# ---------------------------------------------------------------------------------- fuzz
TOKENS = ["J", "Fv", "r", "alpha", "pi", "x", "1", "2", "0", "9", "64", "1e308", "0.5", ".", "e", "+", "-", "*",
          "/", "**", "(", ")", ",", "[", "]", "{", "}", "'", '"', ":", "=", "lambda", "_", "__", "import",
          "os", "sqrt", "exp", "log", "sin", "atan", "abs", "open", "eval", " ", "\n", "j", "if", "else",
          "for", "in", "@", "%", "~", "<", "!", ";", "\\", "#"]


@pytest.mark.filterwarnings("ignore::SyntaxWarning", "ignore::DeprecationWarning")  # from ast.parse
@fuzz(max_examples=600)
@given(parts=st.lists(st.sampled_from(TOKENS), max_size=80), raw=st.text(max_size=40))
def test_random_expressions_evaluate_or_refuse(parts, raw, tmp_path_factory):
    sentinel = tmp_path_factory.getbasetemp() / "SENTINEL_fuzz"
    for text in ("".join(parts), raw):
        with time_limit(BOUND_S, repr(text[:40])):
            try:
                value = evaluate(parse_expression(text, NAMES, field="f"), VALUES, field="f")
            except ExpressionError as exc:
                assert_one_line(exc)
            else:
                assert math.isfinite(value)
        assert not sentinel.exists()


def test_code_in_a_scenario_gain_does_not_run(sentinel):
    # the hostile texts as a gain of a scenario document
    base = builtin_scenario_data()["thesis-6.5-rotating-arm"]
    for text in hostile(sentinel)[:13]:
        doc = copy.deepcopy(base)
        doc["gains"]["N"] = [text, "n2"]
        with time_limit(10, "parse_scenario"), pytest.raises(ScenarioError) as exc:
            parse_scenario(doc)
        assert assert_one_line(exc.value).startswith("gains.N[0]")
        assert not sentinel.exists()


def test_parameter_names_reach_lambdify_safely(sentinel):
    # A custom plant's parameter *names* are free text and reach sympy.lambdify, which generates
    # Python source from names: invalid identifiers must become dummies, never pasted into code.
    s = str(sentinel)
    for name in (f"x): open('{s}', 'w'); (", f"__import__('os').system('touch {s}')", "lambda", "import",
                 "x y", "1x", "__builtins__"):
        doc = {"name": "inject", "structure": "S1", "t_end": 1.0,
               "plant": {"A": [["0", "1"], ["0", "0"]], "B": ["0", "1"], "C": [[1, 0]], "E": [[0, 1]],
                         "params": {name: 1.0, "Fc": 0.3}, "friction": {"law": "coulomb", "Fc": "Fc"}},
               "design": {"kp": 1.0}, "gains": {"Ky": ["-kp"]}, "initial": [{"x0": [1.0, 0.0]}]}
        with time_limit(10, "parse_scenario"):
            try:
                sc = parse_scenario(doc)
            except ScenarioError as exc:
                assert_one_line(exc)
            else:
                closed_loop(sc.resolve())
                sc.plant.numeric(**{name: 2.0})
        assert not sentinel.exists(), f"parameter name {name!r} executed code"


def test_expressions_from_a_toml_file(tmp_path, sentinel):
    text = (pathlib.Path(__file__).resolve().parents[2] / "workbench/models/library/scenarios/"
            "thesis-6.5-rotating-arm.toml").read_text()
    for expr in (f"__import__('os').system('touch {sentinel}')", "((9**64)**64)**64**2", "1" + "0" * 400):
        bad = text.replace('N = ["n1", "n2"]', f'N = ["{expr}", "n2"]')
        assert bad != text
        path = tmp_path / "hostile.toml"
        path.write_text(bad)
        with time_limit(10, "load_scenario"), pytest.raises(ScenarioError) as exc:
            load_scenario(str(path))
        assert assert_one_line(exc.value).startswith("gains.N[0]")
        assert not sentinel.exists()
