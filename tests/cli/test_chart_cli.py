"""`workbench chart`: bad input is one line with exit 2; a narrow chart through the thesis fold."""
from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from .test_cli import run


@pytest.mark.parametrize("args,needle", [
    (["--params", "r", "--from", "12,1.1", "--to", "19,1.3"], "--params"),
    (["--params", "r,nope", "--from", "12,1.1", "--to", "19,1.3"], "'nope'"),
    (["--params", "r,alpha", "--from", "12,x", "--to", "19,1.3"], "--from"),
    (["--params", "r,alpha", "--from", "19,1.1", "--to", "12,1.3"], "from < to"),
    (["--params", "r,alpha", "--from", "12,1.1", "--to", "19,1.3", "-o", "chart.txt"], "chart.txt"),
    (["--params", "r,alpha", "--from", "12,1.1", "--to", "19,1.3", "--sweep", "missing.parquet"], "--sweep"),
])
def test_chart_bad_input_is_one_line_exit_2(args, needle) -> None:
    p = run("chart", "thesis-4.5-rotating-arm", *args)
    assert p.returncode == 2, p.stderr
    assert needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_chart_json_through_the_thesis_fold(tmp_path: pathlib.Path) -> None:
    out, png = tmp_path / "c.json", tmp_path / "c.png"
    p = run("chart", "thesis-4.5-rotating-arm", "--params", "r,alpha", "--from", "12,1.17",
            "--to", "19,1.23", "-o", str(out), "--plot", str(png), "--json")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data == json.loads(out.read_text())
    assert png.stat().st_size > 0
    (curve,) = data["curves"]
    P = np.array([q["params"] for q in curve["points"]])
    order = np.argsort(P[:, 1])
    # thesis §4.5: the fold at α = 1.2 is at r = 17.736 (half a unit of the last digit)
    assert abs(np.interp(1.2, P[order, 1], P[order, 0]) - 17.736) < 5e-4
    assert curve["cycle_side"][len(P) // 2][0] < 0          # cycles at smaller r
    assert data["search"]["seeds"] and data["search"]["what"]
