"""Input boundaries: the scenario loader (docs/scenario-format.md).

Contract under test: every input either loads, or raises a ``ValueError`` (``ScenarioError``
for file-level problems) with a one-line message ``field: reason``; nothing else escapes,
nothing hangs (a hard time bound per example), and a loaded scenario assembles into the closed
loop or is refused the same way.
"""
from __future__ import annotations

import os
import pathlib
import tomllib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.models.scenario import ScenarioError, load_scenario, parse_scenario
from workbench.verify.simulation.assemble import closed_loop

from .conftest import assert_one_line, builtin_scenario_data, builtin_scenario_text, fuzz, time_limit
from .mutate import TOML_ATOMS, mutate, mutate_bytes

SEEDS = builtin_scenario_data()
TEXTS = builtin_scenario_text()
#: one scenario must parse in well under this (the slowest built-in, the Furuta pendulum with its
#: sympy Lagrangian and place(), takes ~0.5 s on first use); a hang is anything beyond it
PARSE_BOUND_S = 20.0


def _load_or_refuse(fn, *args) -> str:
    """Run a loader under the time bound; 'loaded' or 'refused' (asserting the message)."""
    with time_limit(PARSE_BOUND_S, f"{fn.__name__}"):
        try:
            sc = fn(*args)
        except ValueError as exc:
            assert_one_line(exc)
            return "refused"
        try:
            if sc.synthesised_gains:   # S5 leaving L, k to the synthesis: nothing to assemble yet
                sc.resolve(partial=True)
                return "loaded"
            res = sc.resolve()
            if res.plant.contacts > 1:   # p contacts assemble to a p-contact ClosedLoop
                from workbench.verify.simulation.assemble_multi import scenario_loop
                scenario_loop(res)
            else:
                closed_loop(res)
        except ValueError as exc:  # a scenario that loads but cannot be assembled: still one line
            assert_one_line(exc)
            return "refused-at-assembly"
    return "loaded"


@fuzz(max_examples=400)
@given(name=st.sampled_from(sorted(SEEDS)), data=st.data())
def test_mutated_scenario_dicts_load_or_refuse_in_one_line(name, data):
    doc, _ = mutate(data, SEEDS[name])
    _load_or_refuse(parse_scenario, doc)


@fuzz(max_examples=150)
@given(name=st.sampled_from(sorted(SEEDS)), data=st.data())
def test_mutated_scenario_dicts_with_toml_values(name, data):
    # the same, restricted to values TOML can carry (no None), so every input is a possible file
    doc, _ = mutate(data, SEEDS[name], junk=TOML_ATOMS)
    _load_or_refuse(parse_scenario, doc)


@fuzz(max_examples=300)
@given(name=st.sampled_from(sorted(TEXTS)), data=st.data())
def test_mutated_toml_bytes_load_or_refuse(name, data, tmp_path_factory):
    raw = mutate_bytes(data, TEXTS[name].encode("utf-8"))
    path = tmp_path_factory.getbasetemp() / "fuzz-scenario.toml"
    path.write_bytes(raw)
    outcome = _load_or_refuse(load_scenario, str(path))
    if outcome == "refused":
        return
    # anything that loads was valid TOML in the first place
    tomllib.loads(raw.decode("utf-8"))


@fuzz(max_examples=100)
@given(raw=st.binary(max_size=400))
def test_random_bytes_are_refused(raw, tmp_path_factory):
    path = tmp_path_factory.getbasetemp() / "random.toml"
    path.write_bytes(raw)
    assert _load_or_refuse(load_scenario, str(path)) == "refused"  # no scenario without name/plant


# ----------------------------------------------------------------------------- file-level cases
def _deep(n: int) -> str:
    return "a = " + "[" * n + "1" + "]" * n + "\n"


FILE_CASES = {
    # found by this suite: RecursionError escaped from tomllib (exit 3 "internal error" in the CLI)
    "deeply-nested-array": _deep(3000),
    "deeply-nested-table": "a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n",
    # found by this suite: ValueError from int() (Python's 4300-digit limit) escaped unwrapped
    "integer-with-5000-digits": 'name = "x"\nt_end = ' + "9" * 5000 + "\n",
    # found by this suite: OverflowError from float() of a 400-digit integer
    "integer-beyond-double-range": TEXTS["thesis-6.5-rotating-arm"].replace("t_end = 10.0", "t_end = 1" + "0" * 400),
    "empty": "",
    "bom": "\ufeff" + TEXTS["thesis-6.5-rotating-arm"],
    "nul-bytes": "\x00" * 64,
    "crlf-is-fine": TEXTS["thesis-6.5-rotating-arm"].replace("\n", "\r\n"),
    "nan-horizon": TEXTS["thesis-6.5-rotating-arm"].replace("t_end = 10.0", "t_end = nan"),
    "inf-gain": TEXTS["thesis-6.5-rotating-arm"].replace("k = 98.0", "k = inf"),
    "newline-in-key": TEXTS["thesis-6.5-rotating-arm"].replace("[design]", '[design]\n"a\\nb" = 1.0'),
    "duplicate-key": TEXTS["thesis-6.5-rotating-arm"] + "\nname = \"again\"\n",
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_hostile_files(case, tmp_path):
    path = tmp_path / f"{case}.toml"
    path.write_bytes(FILE_CASES[case].encode("utf-8", "surrogatepass"))
    outcome = _load_or_refuse(load_scenario, str(path))
    assert outcome == ("loaded" if case == "crlf-is-fine" else "refused")


def test_directory_missing_file_non_utf8_and_oversize(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    # a Latin-1 "é" (0xE9) is not UTF-8
    (tmp_path / "latin1.toml").write_bytes(TEXTS["thesis-6.5-rotating-arm"].encode("utf-8")
                                           .replace(b"Rotating", b"Rotat\xe9ng"))
    (tmp_path / "big.toml").write_bytes(b"# " + b"x" * 1_000_100 + b"\n")
    expect = {"dir.toml": "is a directory", "missing.toml": "neither a built-in scenario",
              "latin1.toml": "not UTF-8", "big.toml": "larger than 1 MB"}
    for name, why in expect.items():
        with time_limit(5, name), pytest.raises(ScenarioError) as exc:
            load_scenario(str(tmp_path / name))
        msg = assert_one_line(exc.value)
        assert why in msg and msg.count("scenario:") == 1, msg


@pytest.mark.parametrize("special", ["/dev/zero", "fifo"])
def test_special_files_do_not_hang(special, tmp_path):
    # found by this suite: load_scenario read the whole file before the 1 MB check, so
    # /dev/zero never returned and a FIFO without a writer blocked forever
    path = special
    if special == "fifo":
        path = str(tmp_path / "pipe.toml")
        os.mkfifo(path)
    elif not os.path.exists(special):
        pytest.skip("no /dev/zero")
    with time_limit(5, f"load_scenario({special})"), pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert "not a regular file" in assert_one_line(exc.value)


def test_unreadable_file(tmp_path):
    path = tmp_path / "secret.toml"
    path.write_text(TEXTS["thesis-6.5-rotating-arm"])
    path.chmod(0)
    if os.access(path, os.R_OK):
        pytest.skip("running as root: permissions are not enforced")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(path))
    assert "cannot read" in assert_one_line(exc.value)


# ----------------------------------------------------------------------------- regressions
def test_regression_huge_integers_and_nested_gains():
    # each was an OverflowError / RecursionError / TypeError before the fix (kept as found)
    base = SEEDS["thesis-6.5-rotating-arm"]
    cases = []
    d = tomllib.loads(TEXTS["thesis-6.5-rotating-arm"]); d["t_end"] = 10 ** 400; cases.append((d, "t_end"))
    d = tomllib.loads(TEXTS["thesis-6.5-rotating-arm"]); d["plant"]["params"] = {"J": 10 ** 400}
    cases.append((d, "plant.params.J"))
    d = tomllib.loads(TEXTS["thesis-6.5-rotating-arm"]); d["design"]["k"] = 10 ** 5000
    cases.append((d, "design.k"))
    d = tomllib.loads(TEXTS["thesis-4.4-rotating-arm"]); d["gains"]["L"] = {"method": "place", "poles": 5}
    cases.append((d, "gains.L.poles"))
    d = tomllib.loads(TEXTS["thesis-4.4-rotating-arm"]); d["gains"]["N"] = {"method": "lqr", "Q": 5}
    cases.append((d, "gains.N.Q"))
    v: object = "n1"
    for _ in range(2000):
        v = [v]
    d = tomllib.loads(TEXTS["thesis-6.5-rotating-arm"]); d["gains"]["N"] = v; cases.append((d, "gains.N"))
    d = tomllib.loads(TEXTS["thesis-6.5-rotating-arm"]); d["gains"]["N"] = [["n1"], ["n1", "n2"]]
    cases.append((d, "gains.N"))
    d = tomllib.loads(TEXTS["thesis-6.5-rotating-arm"]); d["design"]["a\nb"] = 1.0; cases.append((d, "design.a"))
    assert base == SEEDS["thesis-6.5-rotating-arm"]
    for doc, field in cases:
        with time_limit(10, field), pytest.raises(ScenarioError) as exc:
            parse_scenario(doc)
        assert assert_one_line(exc.value).startswith(field), (field, str(exc.value))


def test_every_builtin_and_example_loads():
    # the fuzzers start from valid documents: make sure they are
    for name in SEEDS:
        assert _load_or_refuse(load_scenario, name) == "loaded"
    examples = pathlib.Path(__file__).resolve().parents[2] / "examples"
    for path in sorted(examples.glob("*.toml")):
        assert _load_or_refuse(load_scenario, str(path)) == "loaded", path.name


EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize("example,C,field,value", [
    # S3, observer by pole placement: C = [[0, 0]] was reported as "gains.L: place failed (at least
    # one of the requested pole is repeated more than rank(B) times)"
    ("s3-custom-plant", [[0, 0]], "stage.C", "[[0, 0]]"),
    ("s5-numeric-plant", [[0, 0]], "arm-numeric.C", "[[0, 0]]"),     # S5: an observable-mode refusal
    ("s3-custom-plant", [[1, 0], [0, 0]], "stage.C", "[[1, 0], [0, 0]]"),   # one output of two
])
def test_a_zero_output_matrix_is_refused_naming_the_field_and_the_value(example, C, field, value):
    doc = tomllib.loads((EXAMPLES / f"{example}.toml").read_text())
    doc["plant"]["C"] = C
    if len(C) > 1:
        doc["plant"].pop("outputs", None)      # one name per output, or none
    with pytest.raises(ValueError) as exc:
        sc = parse_scenario(doc)
        if sc.synthesised_gains:
            sc.resolve(partial=True)
        else:
            closed_loop(sc.resolve())
    msg = assert_one_line(exc.value)
    assert msg.startswith(f"{field}: {value} has the zero row"), msg
    assert "rank(B)" not in msg and "place failed" not in msg


def test_an_unobservable_output_is_refused_as_such():
    """C = [[0, 1]] (rate only) on the S3 stage: the position is invisible, so no observer gain
    places the poles; the refusal says so instead of python-control's rank(B) message."""
    doc = tomllib.loads((EXAMPLES / "s3-custom-plant.toml").read_text())
    doc["plant"]["C"] = [[0, 1]]
    with pytest.raises(ValueError) as exc:
        closed_loop(parse_scenario(doc).resolve())
    msg = assert_one_line(exc.value)
    assert msg.startswith("gains.") and "not observable" in msg and "[[0.0, 1.0]]" in msg, msg
