"""`workbench identify` / `workbench experiment`: JSON schema, bad input, and the path from a
record to a verdict (identify -> scenario TOML -> synthesize-and-verify)."""
from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest
from typer.testing import CliRunner

from workbench.cli import app
from workbench.models.friction import Coulomb
from tests.identify import synthetic as S

runner = CliRunner()


def _csv(path: pathlib.Path, rec, mutate=None) -> pathlib.Path:
    t, q, u, r = rec.t.copy(), rec.position.copy(), rec.force.copy(), rec.reference.copy()
    if mutate:
        t, q, u, r = mutate(t, q, u, r)
    rows = ["time,pos,volt,ref"] + [f"{a!r},{b!r},{c / 2.0!r},{d!r}" for a, b, c, d in zip(t.tolist(), q.tolist(), u.tolist(), r.tolist())]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def coulomb_record():
    law = Coulomb(Fc=S.TRUE["Fc"])
    return S.record(law, seed=3)


COLS = "t=time,position=pos,input=volt,reference=ref"


def test_identify_json_schema_and_scenario(tmp_path, coulomb_record):
    data = _csv(tmp_path / "rec.csv", coulomb_record)
    out = tmp_path / "out"
    res = runner.invoke(app, ["identify", str(data), "-o", str(out), "--json", "--columns", COLS,
                              "--input-gain", "2.0", "--law", "coulomb", "--loop", "kp=45,kv=88,delay=1",
                              "--scenario-out", str(tmp_path / "sc.toml")])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["law"] == "coulomb" and doc["requested_law"] == "coulomb"
    for name in ("J", "Fv", "Fc", "offset"):
        p = doc["parameters"][name]
        assert set(p) >= {"value", "low", "high", "unit", "identifiable"} and p["identifiable"]
        assert p["low"] < p["value"] < p["high"]
    # the true J and Fc lie within 10 % (a loose sanity bound: the coverage test checks intervals)
    assert abs(doc["parameters"]["J"]["value"] / S.TRUE["J"] - 1) < 0.1
    assert abs(doc["parameters"]["Fc"]["value"] / S.TRUE["Fc"] - 1) < 0.1
    assert doc["parameters"]["Fs"]["identifiable"] is False
    assert {"rms_residual", "hac_lags", "cutoff_hz", "v_min", "fallbacks"} <= set(doc["fit"])
    assert doc["data"]["samples"] == coulomb_record.n and doc["data"]["input_gain"] == 2.0
    # replay in the recorded loop (kv given per input unit: 88 * gain 2 = the simulated 176)
    assert doc["replay"]["status"] == "completed"
    assert doc["replay"]["rms_position_error"] < 0.1 * doc["replay"]["rms_position"]
    for f in ("identification.json", "scenario.toml", "friction_map.png", "residuals.png", "replay.png"):
        assert (out / f).is_file(), f
    assert (tmp_path / "sc.toml").read_text() == (out / "scenario.toml").read_text()


@pytest.mark.parametrize("mutate, columns, needle", [
    (None, "t=time,position=nope,input=volt", "column 'nope' for position not found"),
    (lambda t, q, u, r: (np.r_[t[:10], t[9], t[11:]], q, u, r), COLS, "t is not strictly increasing"),
    (lambda t, q, u, r: (t, np.r_[q[:5], np.nan, q[6:]], u, r), COLS, "position has a non-finite value"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, coulomb_record, mutate, columns, needle):
    data = _csv(tmp_path / "rec.csv", coulomb_record, mutate)
    out = tmp_path / "out"
    res = runner.invoke(app, ["identify", str(data), "-o", str(out), "--columns", columns])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.output
    assert not out.exists()


def test_identified_scenario_gets_a_verdict(tmp_path, coulomb_record):
    """identify -> scenario TOML -> synthesize-and-verify: a verdict (pass or fail), not an error."""
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import synthesize_and_verify

    data = _csv(tmp_path / "rec.csv", coulomb_record)
    sc_path = tmp_path / "sc.toml"
    res = runner.invoke(app, ["identify", str(data), "--columns", COLS, "--input-gain", "2",
                              "--scenario-out", str(sc_path)])
    assert res.exit_code == 0, res.output
    sc = load_scenario(sc_path)
    assert sc.structure == "S5"
    report = synthesize_and_verify(sc, quick=True)
    assert report.verdict in ("pass", "fail")


def test_experiment_writes_a_reference(tmp_path):
    out = tmp_path / "ref.csv"
    res = runner.invoke(app, ["experiment", "--speeds", "0.001:0.1:3", "-o", str(out), "--segment", "0.2",
                              "--dwell", "0.1", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["speeds"] == pytest.approx([0.001, 0.01, 0.1])
    arr = np.genfromtxt(out, delimiter=",", names=True)
    assert set(arr.dtype.names) == {"t", "reference", "velocity", "acceleration"}
    assert max(arr["velocity"]) == pytest.approx(0.1) and min(arr["velocity"]) == pytest.approx(-0.1)
    bad = runner.invoke(app, ["experiment", "--speeds", "-1,2", "-o", str(tmp_path / "x.csv")])
    assert bad.exit_code == 2 and not (tmp_path / "x.csv").exists()


def test_law_without_finite_sector_bound_says_what_to_do():
    """A Stribeck law with delta < 1 has no finite lambda (SPEC §1): the result says so and how to fix it."""
    from types import SimpleNamespace

    from workbench.identify.core import Parameter, _design_note

    vals = {"J": 1.0, "Fv": 0.1, "Fc": 1.0, "Fs": 1.5, "vs": 0.01, "delta": 0.6, "offset": 0.0}
    params = {k: Parameter(k, v, v, v, "", True) for k, v in vals.items()}
    note = _design_note(SimpleNamespace(law="stribeck-exp"), params)
    assert note["finite"] is False and "delta" in note["reason"] and "--delta 1" in note["what_to_do"]
    params["delta"] = Parameter("delta", 2.0, 2.0, 2.0, "", True)
    note = _design_note(SimpleNamespace(law="stribeck-exp"), params)
    # lambda = -rho(2) (Fs - Fc)/vs, rho(2) = sqrt(2) exp(-1/2) (SPEC §1)
    assert note["finite"] and abs(note["lambda"] + 2 ** 0.5 * 2.718281828459045 ** -0.5 * 0.5 / 0.01) < 1e-9


def test_output_error_refinement_does_not_worsen_the_simulation_error(coulomb_record):
    """--method output-error starts from IDIM-LS and minimises the simulated position error in the
    recorded loop: the final RMS error is at most the starting one (least squares from that start)."""
    from workbench.identify import identify
    from workbench.identify.output_error import refine_output_error

    short = type(coulomb_record)(t=coulomb_record.t[:1500], position=coulomb_record.position[:1500],
                                 force=coulomb_record.force[:1500], reference=coulomb_record.reference[:1500])
    res = identify(short, law="coulomb")
    oe = refine_output_error(res, S.LOOP, max_nfev=12)
    assert oe.fit["rms_position_error"] <= oe.fit["rms_position_error_idim"] + 1e-15
    assert oe.fit["method"].startswith("output error") and oe.law == "coulomb"
    for k in ("J", "Fv", "Fc", "offset"):
        p = oe.parameters[k]
        assert p.low <= p.value <= p.high
    assert abs(oe.value("J") / S.TRUE["J"] - 1) < 0.1 and abs(oe.value("Fc") / S.TRUE["Fc"] - 1) < 0.1


def test_reference_instrument_is_used_when_the_record_has_a_reference(coulomb_record):
    """With a reference column the acceleration is instrumented by the reference's; without one the
    fit is plain least squares; asking for the instrument without a reference is a one-line DataError."""
    from workbench.errors import DataError
    from workbench.identify import identify

    with_ref = identify(coulomb_record, law="coulomb")
    assert with_ref.fit["instrument"] == "reference" and with_ref.fit["method"].startswith("IDIM-IV")
    bare = type(coulomb_record)(t=coulomb_record.t, position=coulomb_record.position, force=coulomb_record.force)
    plain = identify(bare, law="coulomb")
    assert plain.fit["instrument"] == "none" and plain.fit["method"].startswith("IDIM-LS")
    # same data, different estimator: J differs (the instrument changes the solution), both near the truth
    # (10 %: several standard errors of J on this 4.6 s record)
    assert with_ref.value("J") != plain.value("J")
    for r in (with_ref, plain):
        assert abs(r.value("J") / S.TRUE["J"] - 1) < 0.1
    with pytest.raises(DataError, match="--instrument reference: the record has no reference column"):
        identify(bare, law="coulomb", instrument="reference")
