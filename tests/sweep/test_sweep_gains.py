"""``sweep --gains G.json``: a synthesised design is swept without pasting its gains into the
TOML. examples/s5-design.toml gives only N; its observer gains L, k come from a gain set."""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from workbench.errors import SweepError
from workbench.pipeline import analyse_loop, synthesize_gains
from workbench.sweep import sweep

ROOT = pathlib.Path(__file__).resolve().parents[2]
S5 = str(ROOT / "examples" / "s5-design.toml")


@pytest.fixture(scope="module")
def gain_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("gains") / "g.json"
    synthesize_gains(S5)["gainset"].save(path)
    return path


def test_a_gain_set_is_swept_with_its_gains(gain_file, tmp_path):
    out = tmp_path / "r.parquet"
    result = sweep(S5, grid={"comp_scale": (0.8, 1.0, 2)}, task="simulate", options={"t_end": 2.0},
                   scheduler="serial", output=out, progress=False, gains=gain_file)
    rows = result.table.to_pylist()
    assert [r["comp_scale"] for r in rows] == [0.8, 1.0]
    assert all(r["error"] is None for r in rows), [r["error"] for r in rows]
    # the same point computed directly with the file's gains: the same doubles (one code path,
    # same tolerances), so equality is exact
    from workbench.pipeline import gains_from_gainset
    from workbench.models.scenario import load_scenario

    sc = load_scenario(S5)
    import dataclasses

    direct = analyse_loop(dataclasses.replace(sc, gains={**sc.gains, **gains_from_gainset(gain_file, sc)}),
                          {"comp_scale": 0.8}, horizon=2.0)
    assert rows[0]["final_error"] == max(abs(tv.final_error) for tv in direct.trajectories)
    meta = json.loads(pq.read_schema(out).metadata[b"workbench.sweep"])
    L = json.loads(gain_file.read_text())["L"]
    np.testing.assert_array_equal(np.ravel(meta["gains"]["L"]), np.ravel(L))


def test_resume_refuses_other_gains(gain_file, tmp_path):
    out = tmp_path / "r.parquet"
    sweep(S5, grid={"comp_scale": (0.9, 1.0, 2)}, task="simulate", options={"t_end": 1.0},
          scheduler="serial", output=out, progress=False, gains=gain_file)
    other = tmp_path / "other.json"
    data = json.loads(gain_file.read_text())
    data["k"] = (2 * np.asarray(data["k"], dtype=float)).tolist()
    other.write_text(json.dumps(data))
    with pytest.raises(SweepError, match="gains"):
        sweep(S5, grid={"comp_scale": (0.9, 1.0, 2)}, task="simulate", options={"t_end": 1.0},
              scheduler="serial", output=out, progress=False, gains=other, resume=True)


def test_cli_sweep_takes_gains_and_refuses_another_structure(gain_file, tmp_path):
    out = tmp_path / "c.parquet"
    env = os.environ | {"WORKBENCH_QUICK": "1"}
    cmd = [sys.executable, "-m", "workbench.cli", "sweep", S5, "--grid", "comp_scale=1:1:1", "--task", "simulate",
           "--scheduler", "serial", "-o", str(out), "--json"]
    proc = subprocess.run(cmd + ["--gains", str(gain_file)], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = pq.read_table(out).to_pylist()
    assert rows[0]["error"] is None and rows[0]["verdict"] in ("pass", "fail")
    # a gain set of another structure is one line naming the problem, exit 2, nothing written
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**json.loads(gain_file.read_text()), "structure": "S6"}))
    out2 = tmp_path / "d.parquet"
    proc = subprocess.run(cmd[:-3] + ["-o", str(out2), "--gains", str(bad)], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "structure" in proc.stderr and not out2.exists()
