"""Plant-level wrappers with duck-typed plants (no import of workbench.models)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from workbench.synthesis import SynthesisError
from workbench.synthesis.design import box_vertices, certify_plant_gains, synthesize, synthesize_reduced_order
from workbench.synthesis.gainset import GainSet

from .conftest import LAM61, ArmPlant, TwoContactPlant, independent_spr


def test_synthesize_arm_gainset_json(arm_plant, tmp_path):
    g = synthesize(arm_plant, objective="feasible")
    assert isinstance(g, GainSet) and g.structure == "S5" and g.plant == "arm-table-6.1"
    assert g.lam[0] == pytest.approx(LAM61)
    d = g.to_json_dict()
    for key in ("status", "N", "L", "k", "lambda", "decay_rate", "certificate", "solver", "solve_time_s"):
        assert key in d
    assert d["status"] == "certified" and d["certificate"]["passed"]
    assert "controller_hurwitz" in d["certificate"]["checks"]
    assert all("margin" in c for c in d["certificate"]["checks"].values())
    json.dumps(d, allow_nan=False)
    num = arm_plant.numeric()
    assert np.all(np.linalg.eigvals(num.A + num.B @ g.N).real < 0)
    h = GainSet.load(g.save(tmp_path / "g.json"), structure="S5", n=2)
    assert np.array_equal(h.N, g.N)


def test_synthesize_max_decay_and_params(arm_plant):
    f = synthesize(arm_plant, objective="feasible", params={"J": 0.03})
    m = synthesize(arm_plant, objective="max-decay", params={"J": 0.03}, controller="place",
                   controller_options={"poles": [-10, -12]})
    assert m.decay_rate > f.decay_rate
    assert m.params["bounds"]["active"] == ["k_bound"]
    assert m.params["overrides"] == {"J": 0.03}


def test_delta_below_one_refused_with_law_reason(arm_plant):
    with pytest.raises(SynthesisError) as ei:
        synthesize(arm_plant, params={"delta": 0.5})
    e = ei.value
    assert e.kind == "structural" and "sector bound" in str(e) and "δ = 0.5" in str(e)
    assert e.to_dict()["status"] == "refused"


def test_robust_box(arm_plant):
    g = synthesize(arm_plant, robust_pct=5.0, n_samples=6)
    assert g.params["n_vertices"] == 2 ** 9  # all parameters except delta
    assert "vertices" in g.certificate and g.certificate["samples"]["passed"]
    # independent re-check at a few random plants of the box
    rng = np.random.default_rng(7)
    base = arm_plant.params
    for _ in range(5):
        ov = {k: v * (1 + 0.05 * rng.uniform(-1, 1)) for k, v in base.items() if k != "delta"}
        num = arm_plant.numeric(**ov)
        lam = num.friction.sector_bound()
        hur, re, hf, _ = independent_spr(num.A, num.B, num.C, num.E, lam, g.L, g.k)
        assert hur and re > 0 and hf > 0
    with pytest.raises(SynthesisError, match="robust_params"):
        synthesize(arm_plant, robust_pct=5.0, robust_params=["nope"])


def test_two_contact_plant_gainset():
    g = synthesize(TwoContactPlant(), objective="feasible")
    assert g.p == 2 and g.k.shape == (2, 2) and g.L.shape == (4, 2) and len(g.lam) == 2
    assert g.certificate["passed"]


def test_certify_plant_gains_nominal_and_erratum(arm_plant):
    c = certify_plant_gains(arm_plant, [[100.0], [80.0]], 98.0)
    assert c.passed
    with pytest.raises(SynthesisError, match="spr_frequency"):
        certify_plant_gains(arm_plant, [[100.0], [80.0]], 120.0)


def test_reduced_order_gainset(arm_plant):
    g = synthesize_reduced_order(arm_plant, n1=0.4, n2=0.02, margin=0.1)
    Lc = (-LAM61 - 0.079) / 0.026
    assert g.structure == "S4" and g.L[0, 0] == pytest.approx(1.1 * Lc)
    assert g.N.tolist() == [[-0.4, -0.02]] and g.params["n1"] == 0.4
    with pytest.raises(SynthesisError):
        synthesize_reduced_order(TwoContactPlant(), n1=0.4, n2=0.02)


def test_box_vertices_default_names():
    v = box_vertices({"J": 1.0, "delta": 2.0, "zero": 0.0, "Fs": 2.0}, 10.0)
    assert len(v) == 4 and set(v[0]) == {"J", "Fs"}
    assert {round(x["J"], 12) for x in v} == {0.9, 1.1}
