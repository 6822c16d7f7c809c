"""Input boundaries: gain-set JSON and ``--param`` strings.

Gain sets (``workbench.synthesis.gainset``, docstring): loading validates every field and raises
``GainSetError`` with one line naming the field; ``ensure_compatible`` refuses a gain set made
for another structure, plant size or plant. The fuzz seed is a real file written by
``workbench synthesize thesis-6.5-rotating-arm -o g.json`` (session fixture ``gainset_file``).
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.models.scenario import ScenarioError, parse_param_overrides
from workbench.synthesis.gainset import GainSet, GainSetError

from .conftest import assert_one_line, fuzz, time_limit
from .mutate import mutate, mutate_bytes

BOUND_S = 5.0


def _load_or_refuse(path, **kw) -> str:
    with time_limit(BOUND_S, "GainSet.load"):
        try:
            gs = GainSet.load(path, **kw)
        except GainSetError as exc:
            assert assert_one_line(exc).startswith("gain set")
            return "refused"
    # whatever loads is a consistent gain set: finite gains of the declared shapes, and it
    # survives a save/load round trip unchanged
    assert gs.structure in ("S1", "S2", "S3", "S4", "S5", "S6")
    for M in (gs.N, gs.L, gs.k):
        assert M is None or (M.ndim == 2 and np.all(np.isfinite(M)))
    again = GainSet.from_dict(json.loads(gs.to_json()))
    assert again.to_dict() == gs.to_dict()
    return "loaded"


def test_seed_file_loads(gainset_file):
    gs = GainSet.load(gainset_file, structure="S5", n=2, m=1, p=1, plant="rotating-arm-6.1")
    assert gs.certificate["passed"] is True


@fuzz(max_examples=400)
@given(data=st.data())
def test_mutated_gain_set_documents(data, gainset_file, tmp_path_factory):
    doc, _ = mutate(data, json.loads(gainset_file.read_text()))
    path = tmp_path_factory.getbasetemp() / "fuzz-gains.json"
    try:
        text = json.dumps(doc, allow_nan=True)
    except ValueError:  # e.g. an int too large for str(): write it by hand as a huge literal
        text = '{"format": "workbench.gainset", "n": ' + "9" * 5000 + "}"
    path.write_text(text)
    _load_or_refuse(path)


@fuzz(max_examples=300)
@given(data=st.data())
def test_mutated_gain_set_bytes(data, gainset_file, tmp_path_factory):
    raw = mutate_bytes(data, gainset_file.read_bytes())
    path = tmp_path_factory.getbasetemp() / "fuzz-gains-bytes.json"
    path.write_bytes(raw)
    _load_or_refuse(path)


HOSTILE = {
    # found by this suite (each escaped as a non-GainSetError before the fix):
    "non-utf8": b"\xff\xfe{}",                                        # UnicodeDecodeError
    "deep-array": b"[" * 100_000 + b"]" * 100_000,                    # RecursionError
    "int-5000-digits": b'{"n": ' + b"9" * 5000 + b"}",                # ValueError (int digit limit)
    "nan": b'{"format": NaN}',
    "empty": b"",
    "bom": b"\xef\xbb\xbf{}",
    "top-level-list": b"[]",
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_gain_set_files(case, tmp_path):
    path = tmp_path / "g.json"
    path.write_bytes(HOSTILE[case])
    assert _load_or_refuse(path) == "refused"


def test_field_level_regressions(gainset_file, tmp_path):
    # Found by this suite: ints beyond the double range raised OverflowError; strings and
    # booleans were silently converted to numbers by np.asarray ("1" → 1.0, true → 1.0); a key
    # with a newline produced a two-line message.
    base = json.loads(gainset_file.read_text())
    cases = {"lambda": [10 ** 400], "decay_rate": 10 ** 400, "solve_time_s": 10 ** 400,
             "N": [[10 ** 400, 1]], "L": [["100"], [80]], "k": [[True]], "a\nb": 1}
    for field, value in cases.items():
        doc = dict(base) | {field: value}
        path = tmp_path / "g.json"
        path.write_text(json.dumps(doc))
        with pytest.raises(GainSetError) as exc:
            GainSet.load(path)
        msg = assert_one_line(exc.value)
        assert msg.startswith(f"gain set field '{field.replace(chr(10), chr(92) + 'n')}'"), msg


@pytest.mark.parametrize("special", ["/dev/zero", "fifo", "dir", "missing"])
def test_special_paths(special, tmp_path):
    # found by this suite: /dev/zero was read without end and a FIFO blocked (hang)
    path = {"/dev/zero": "/dev/zero", "fifo": str(tmp_path / "p.json"), "dir": str(tmp_path),
            "missing": str(tmp_path / "none.json")}[special]
    if special == "fifo":
        os.mkfifo(path)
    if special == "/dev/zero" and not os.path.exists(path):
        pytest.skip("no /dev/zero")
    assert _load_or_refuse(path) == "refused"


@pytest.mark.parametrize("kw, field", [
    ({"structure": "S3"}, "structure"), ({"structure": "S4"}, "structure"), ({"n": 4}, "n"), ({"m": 2}, "m"),
    ({"p": 2}, "p"), ({"plant": "rotating-arm-4.1"}, "plant")])
def test_gain_set_for_another_structure_or_plant_is_refused(gainset_file, kw, field):
    # the file is for S5, n = 2, m = 1, p = 1, plant rotating-arm-6.1 (written by the fixture)
    with pytest.raises(GainSetError) as exc:
        GainSet.load(gainset_file, **kw)
    msg = assert_one_line(exc.value)
    assert msg.startswith(f"gain set field '{field}'") and "gains are for" in msg
    assert str(next(iter(kw.values()))) in msg  # names what was expected


# ---------------------------------------------------------------------------------- --param
PARAM_TEXT = st.one_of(
    st.text(max_size=30),
    st.builds(lambda k, v: f"{k}={v}",
              st.sampled_from(["J", "r", "alpha", "k", "", " J ", "1J", "J-1", "é", "a.b", "J=J", "__import__"]),
              st.one_of(st.sampled_from(["1", "-0", "1e308", "1e309", "-1e999", "nan", "NaN", "inf", "-inf",
                                         "0x10", "1_000", " 2.5 ", "", "1,5", "1/2", "١", "1e-400", "9" * 5000,
                                         "__import__('os')", "1\n", "True", "None"]),
                        st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=10))))


@fuzz(max_examples=600)
@given(items=st.lists(PARAM_TEXT, max_size=4))
def test_param_strings(items):
    with time_limit(BOUND_S, "parse_param_overrides"):
        try:
            out = parse_param_overrides(items)
        except ScenarioError as exc:
            assert assert_one_line(exc).startswith("--param")
            return
    for key, value in out.items():
        assert key.isidentifier() and isinstance(value, float) and math.isfinite(value)


@fuzz(max_examples=300)
@given(key=st.from_regex(r"\A[A-Za-z_][A-Za-z0-9_]{0,8}\Z"), value=st.floats(allow_nan=False, allow_infinity=False))
def test_param_round_trip(key, value):
    # repr of a finite double round-trips exactly (Python float repr is shortest-round-trip)
    assert parse_param_overrides([f"{key}={value!r}"]) == {key: value}
