"""One home for JSON conversion (workbench.io.to_jsonable / complex_pairs), used by the gain-set
file, the equilibrium and bifurcation reports and the sweep map summary."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from workbench.io import complex_pairs, from_complex_pairs, json_default, to_jsonable


def test_numpy_values_become_plain_python() -> None:
    out = to_jsonable({1: (np.int64(3), np.bool_(True), np.float32(0.5)), "a": np.eye(2)})
    assert out == {"1": [3, True, 0.5], "a": [[1.0, 0.0], [0.0, 1.0]]}
    assert type(out["1"][0]) is int and type(out["1"][1]) is bool and type(out["1"][2]) is float
    json.dumps(out, allow_nan=False)             # strict JSON: nothing NumPy left


@pytest.mark.parametrize("mode, nan, inf, ninf", [
    ("keep", "nan", math.inf, -math.inf), ("null", None, None, None), ("text", None, "inf", "-inf")])
def test_nonfinite_policies(mode, nan, inf, ninf) -> None:
    out = to_jsonable([np.nan, np.inf, -np.inf, 1.5], nonfinite=mode)
    assert (math.isnan(out[0]) if nan == "nan" else out[0] is nan)
    assert out[1:] == [inf, ninf, 1.5]


def test_complex_round_trip_keeps_values() -> None:
    w = np.array([1.0 + 0.0j, -0.3 + 0.4j, -0.3 - 0.4j])   # a Floquet spectrum with the trivial 1
    assert complex_pairs(w) == [[1.0, 0.0], [-0.3, 0.4], [-0.3, -0.4]]
    assert to_jsonable({"floquet": w})["floquet"] == complex_pairs(w)
    assert np.array_equal(from_complex_pairs(complex_pairs(w)), w)
    assert from_complex_pairs([]).shape == (0,)
    assert json.loads(json.dumps({"w": w}, default=json_default))["w"] == complex_pairs(w)


def test_strict_names_the_field_path() -> None:
    with pytest.raises(TypeError, match=r"params\.solver\.x: value of type object"):
        to_jsonable({"solver": {"x": object()}}, strict=True, name="params")
    assert to_jsonable({"x": object}, strict=False)["x"] is object      # lenient: passed through
