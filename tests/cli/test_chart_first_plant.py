"""`workbench chart` on a user's own axis (examples/s5-linear-axis.toml: 2.5 kg, viscous
4 N·s/m, Coulomb 3 N rising to 3.6 N at rest on a Gaussian Stribeck curve, position measured,
PD with the synthesised SPR observer): it either traces the fold curve in (Fc, Kd) or says in
one line why not, inside its wall-time budget of a minute."""
from __future__ import annotations

import json
import pathlib
import time

from .test_cli import run

ROOT = pathlib.Path(__file__).resolve().parents[2]
AXIS = str(ROOT / "examples" / "s5-linear-axis.toml")


def test_chart_on_the_first_plant_answers_within_a_minute(tmp_path: pathlib.Path) -> None:
    gains = tmp_path / "g.json"
    p = run("synthesize", AXIS, "-o", str(gains), "--json")      # L, k synthesised: chart takes --gains
    assert p.returncode == 0, p.stderr
    out, png = tmp_path / "c.json", tmp_path / "c.png"
    t0 = time.perf_counter()
    p = run("chart", AXIS, "--gains", str(gains), "--params", "Fc,Kd", "--from", "2.5,15", "--to", "3.4,45",
            "--wall-time", "60", "-o", str(out), "--plot", str(png), "--json")
    wall = time.perf_counter() - t0
    assert p.returncode in (0, 1), p.stderr                     # a curve, or none with its reason
    data = json.loads(p.stdout)
    assert data["wall_time"]["budget_s"] == 60
    # the chart's own work stays inside its budget (the process adds start-up: imports, the
    # compiled simulator's load, which on a loaded 2-core machine can take tens of seconds)
    assert data["wall_time"]["elapsed_s"] <= 60 and data["wall_time"]["status"] == "ok", data["wall_time"]
    assert wall < 240, wall
    assert out.exists() and png.stat().st_size > 0
    if p.returncode == 1:
        (line,) = p.stderr.strip().splitlines()                  # one line that says why
        assert line.startswith("error: no fold curve traced: ") and "searches" in line, line
        assert not data["curves"]
    else:
        assert data["curves"]
