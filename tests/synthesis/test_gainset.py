"""GainSet: immutable, versioned JSON, validation with one-line errors, no pickle."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from workbench.synthesis.gainset import FORMAT, FORMAT_VERSION, GainSet, GainSetError


def _gs(**kw):
    base = dict(structure="S5", n=2, m=1, p=1, N=[[-8.0, -0.9]], L=[[100.0], [80.0]], k=[[98.0]],
                lam=(-2.568,), lam_design=(-2.568,), decay_rate=1.99,
                params={"objective": "feasible", "x": np.float64(1.5), "arr": np.arange(3)},
                certificate={"passed": True, "checks": {"M_hurwitz": {"value": 0.1, "margin": float("inf")}}},
                solver="CLARABEL", solver_status="optimal", solve_time_s=0.004, plant="arm",
                state_names=("q", "qdot"))
    base.update(kw)
    return GainSet(**base)


def test_roundtrip_and_immutability(tmp_path):
    g = _gs()
    with pytest.raises(Exception):
        g.structure = "S4"  # frozen
    with pytest.raises(ValueError):
        g.L[0, 0] = 1.0  # read-only arrays
    path = g.save(tmp_path / "gains.json")
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]  # temp file renamed away
    text = path.read_text()
    d = json.loads(text)  # strict JSON (inf became null)
    assert d["format"] == FORMAT and d["format_version"] == FORMAT_VERSION
    assert d["certificate"]["checks"]["M_hurwitz"]["margin"] is None
    h = GainSet.load(path)
    assert h.structure == "S5" and np.array_equal(h.L, g.L) and np.array_equal(h.k, g.k)
    assert h.params["arr"] == [0, 1, 2] and h.created == g.created and h.package_version == g.package_version
    assert g.to_json_dict()["status"] == "certified"
    assert b"pickle" not in path.read_bytes()


def test_validation_messages_name_the_field(tmp_path):
    good = _gs().to_dict()
    cases = {
        "L": dict(good, L=[[1.0, 2.0]]),
        "k": dict(good, k=[[1.0], [2.0]]),
        "format_version": dict(good, format_version=99),
        "structure": dict(good, structure="S9"),
        "n": dict(good, n=0),
        "lambda": dict(good, **{"lambda": [1.0, 2.0]}),
        "decay_rate": dict(good, decay_rate="fast"),
        "created": dict(good, created="yesterday"),
        "bogus": dict(good, bogus=1),
    }
    for field, d in cases.items():
        p = tmp_path / f"{field}.json"
        p.write_text(json.dumps(d))
        with pytest.raises(GainSetError) as ei:
            GainSet.load(p)
        msg = str(ei.value)
        assert f"'{field}'" in msg and "\n" not in msg, msg
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(good).replace("-0.9", "NaN"))
    with pytest.raises(GainSetError):
        GainSet.load(bad)
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(GainSetError, match="invalid JSON"):
        GainSet.load(broken)


def test_refuses_other_structure_or_dimension(tmp_path):
    p = _gs().save(tmp_path / "g.json")
    with pytest.raises(GainSetError, match="'structure'"):
        GainSet.load(p, structure="S4")
    with pytest.raises(GainSetError, match="'n'"):
        GainSet.load(p, n=4)
    GainSet.load(p, structure="S5", n=2, m=1, p=1)


def test_s4_shape_rules():
    g = GainSet(structure="S4", n=2, m=1, p=1, N=[[-0.4, -0.02]], L=[[95.0]], lam=(-2.536,))
    assert g.L.shape == (1, 1)
    with pytest.raises(GainSetError):
        GainSet(structure="S4", n=2, m=1, p=1, L=[[95.0], [1.0]])
    with pytest.raises(GainSetError, match="S5 needs"):
        GainSet(structure="S5", n=2, m=1, p=1, L=[[1.0], [2.0]])
