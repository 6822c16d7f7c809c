"""Answers that stay true under faults and hostile input, and nothing lost.

The comparison "without compensation" really runs at scale 0; huge integers in a gain set are
one-line input errors; sampled runs keep the trajectory cap; control characters in user text
never reach the terminal; sweep resume keeps every finished row; unclear messages are clear.
The caches under faults: test_cache_faults.py.
"""
from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from .conftest import cli

ARM = "thesis-6.5-rotating-arm"
INEXACT = "thesis-7.5-inexact"


# ------------------------------------------------------------- "without compensation" is s = 0
def test_without_compensation_ignores_the_gain_files_scale(gainset_file, tmp_path):
    """A gain file that stores ``params.gains.scale = 1`` (as ``synthesize-and-verify -o``
    writes it): the comparison "without compensation" must still run at scale 0.

    Reference: the compensated analysis of the same gains with the scale gain set to 0
    explicitly (by definition the loop without compensation, another code path). Same loop,
    same initial state, same simulator: equal to round-off (1e-9 absolute against a final error
    of about 0.07; the bug gave the compensated loop's error, ≈ 1e-12)."""
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import analyse_loop, gains_from_gainset

    data = json.loads(gainset_file.read_text())
    data["params"]["gains"] = {"scale": 1.0}
    path = tmp_path / "g.json"
    path.write_text(json.dumps(data))
    sc = load_scenario(ARM)
    gains = gains_from_gainset(path, sc)
    assert float(gains["scale"]) == 1.0
    ref = analyse_loop(sc, gains={**gains, "scale": 0.0}).trajectories[0].final_error
    compensated = analyse_loop(sc, gains=gains).trajectories[0].final_error
    got = analyse_loop(sc, gains=gains, compensation=False).trajectories[0].final_error
    assert abs(ref) > 0.01 and abs(compensated) < 1e-6, (ref, compensated)
    assert got == pytest.approx(ref, abs=1e-9)


# ------------------------------------------------------------------ huge integers in inputs
BIG = "1" * 401


def _gainset_with(gainset_file, tmp_path, path: tuple[str, ...], digits: int = 401) -> pathlib.Path:
    data = json.loads(gainset_file.read_text())
    data.setdefault("params", {}).setdefault("gains", {"scale": 1.0})
    data["params"].setdefault("design", {"comp_scale": 1.0})
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = "@BIG@"
    out = tmp_path / ("big-" + "-".join(path) + ".json")
    out.write_text(json.dumps(data).replace('"@BIG@"', "1" * digits))
    return out


@pytest.mark.parametrize("path", [("params", "gains", "scale"), ("params", "design", "comp_scale"),
                                  ("n",), ("m",), ("p",), ("decay_rate",), ("lambda",)],
                         ids=lambda p: ".".join(p))
def test_a_401_digit_integer_in_a_gain_set_is_a_one_line_error_naming_the_field(gainset_file, tmp_path, path):
    """``float()`` of a 401-digit integer overflows: the loader must refuse it as bad input
    (GainSetError, one line, the field named), not crash with OverflowError."""
    from workbench.errors import GainSetError
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import design_from_gainset, gains_from_gainset

    from .conftest import assert_one_line

    f = _gainset_with(gainset_file, tmp_path, path)
    sc = load_scenario(ARM)
    with pytest.raises(GainSetError) as info:
        gains_from_gainset(f, sc)
        design_from_gainset(f, sc)
    msg = assert_one_line(info.value)
    assert path[-1] in msg and "set_int_max_str_digits" not in msg and len(msg) < 300, msg


def test_huge_integers_exit_2_at_the_cli_without_the_python_hint(gainset_file, tmp_path):
    """The CLI: a 401-digit ``params.gains.scale`` → exit 2, one line naming it; a 5000-digit
    integer (beyond Python's 4300-digit conversion limit) in a gain set or a scenario → exit 2
    without the suggestion of ``sys.set_int_max_str_digits`` (advice for a programmer)."""
    from workbench.models.scenario import _builtin_paths

    f = _gainset_with(gainset_file, tmp_path, ("params", "gains", "scale"))
    proc = cli("verify", ARM, "--gains", str(f), "--json")
    assert proc.returncode == 2 and "params.gains.scale" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    f = _gainset_with(gainset_file, tmp_path, ("N",), digits=5000)
    toml = tmp_path / "s.toml"
    toml.write_text(_builtin_paths()[ARM].read_text().replace("n1 = -8.0", "n1 = " + "1" * 5000))
    for args in (("simulate", ARM, "--gains", str(f)), ("describe", str(toml))):
        proc = cli(*args)
        assert proc.returncode == 2, proc.stderr
        assert "set_int_max_str_digits" not in proc.stderr and len(proc.stderr) < 300, proc.stderr


# ------------------------------------------------------------ sampled runs keep the point cap
def test_a_sampled_run_keeps_the_trajectory_point_cap_and_every_event(monkeypatch):
    """The sampled-data simulator stores a few points per sample (5 kHz): over a long horizon
    the record must be thinned like the exact simulator's (at most MAX_POINTS points, every
    event kept, the same final state). The cap is lowered to 2000 so that a 2 s run (10 000
    samples) crosses it several times; the per-sample record (inputs, observer states) is bounded
    by the sample cap instead (next test)."""
    from workbench.models.scenario import load_scenario
    from workbench.verify.simulation import sampled
    from workbench.verify.simulation.assemble import initial_state

    res = load_scenario(INEXACT).resolve()
    z0 = initial_state(res, 0)
    ref = sampled.simulate_sampled(res, z0, 2.0)
    monkeypatch.setattr(sampled, "MAX_POINTS", 2000)
    got = sampled.simulate_sampled(res, z0, 2.0)
    assert len(ref.t) > 4 * 2000                                   # the cap really applies
    assert len(got.t) <= 2000 + 2
    assert np.all(np.diff(got.t) >= 0) and got.t[0] == 0.0 and got.t[-1] == pytest.approx(2.0)
    assert [(e.t, e.kind) for e in got.events] == [(e.t, e.kind) for e in ref.events]
    np.testing.assert_array_equal(got.final_state, ref.final_state)   # same run, only fewer points stored
    kept = np.searchsorted(ref.t, got.t)                           # every stored point is one of ref's
    np.testing.assert_array_equal(ref.z[kept], got.z)


def test_cli_sampled_long_horizon_does_not_run_out_of_memory():
    """``simulate thesis-7.5-inexact --method sampled --t-end 1e5`` (5·10^8 samples): was exit 3
    ``MemoryError: Unable to allocate 3.73 GiB``; now refused at once with one line naming t_end,
    the rate and the sample cap of a sampled run (exit 2, nothing allocated)."""
    proc = cli("simulate", INEXACT, "--method", "sampled", "--t-end", "1e5", "--wall-time", "3", "--json")
    assert proc.returncode == 2, proc.stderr
    assert "MemoryError" not in proc.stderr and "internal error" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "t_end" in lines[0] and "5e+08 samples" in lines[0], proc.stderr
    # a run within the cap goes on as before
    proc = cli("simulate", INEXACT, "--method", "sampled", "--t-end", "20", "--wall-time", "60", "--json")
    assert proc.returncode in (0, 1), proc.stderr
    assert json.loads(proc.stdout)["status"] in ("wall_time", "completed")


# ------------------------------------------------------------------------ terminal injection
HOSTILE_NAME = "arm\u001b[2J\u001b[H\u001b]0;pwned\u0007 \u001b[32mPASS\u001b[0m\u0000\u009b\u202e"
HOSTILE_DESC = "desc \u001b[8mhidden\u001b[0m \u0008\u0008 \u000d verdict: pass"


def _hostile_scenario(tmp_path: pathlib.Path) -> pathlib.Path:
    from workbench.models.scenario import _builtin_paths

    lines = []
    for ln in _builtin_paths()[ARM].read_text().splitlines():
        if ln.startswith("name = "):
            ln = "name = " + json.dumps(HOSTILE_NAME)
        elif ln.startswith("description = "):
            ln = "description = " + json.dumps(HOSTILE_DESC)
        lines.append(ln)
    path = tmp_path / "hostile.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _controls(text: str) -> list[str]:
    import re

    return re.findall("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e]", text)


@pytest.mark.parametrize("args", [("describe", "{f}"), ("simulate", "{f}", "--t-end", "0.5"),
                                  ("simulate", "{f}", "-p", "\u001b]0;x\u0007n1=1"),
                                  ("sweep", "{f}", "--grid", "k=90:100:2", "--task", "simulate",
                                   "--scheduler", "serial", "-o", "{d}/r.parquet")],
                         ids=["describe", "simulate", "error-message", "sweep"])
def test_control_sequences_in_user_text_never_reach_the_terminal(tmp_path, args):
    """A shared scenario file whose name and description hold clear-screen, cursor, OSC-title,
    colour, NUL, C1 and bidi characters: every printed line has them escaped (visible as
    ``\\x1b``), on stdout and stderr, in reports and in error messages."""
    f = _hostile_scenario(tmp_path)
    proc = cli(*(a.format(f=f, d=tmp_path) for a in args), cwd=tmp_path)
    assert proc.returncode in (0, 1, 2), proc.stderr
    assert not _controls(proc.stdout) and not _controls(proc.stderr), (proc.stdout[-500:], proc.stderr[-500:])
    if args[0] == "describe":
        assert "\\x1b[2J" in proc.stdout and "\\x07" in proc.stdout     # shown, not interpreted


# --------------------------------------------------------- sweep input refused before any work
_MASS = """
name = "mass"
structure = "S1"
t_end = 1.0
[plant]
params = { m = 1.0, Fv = 0.5 }
A = [[0, 1], [0, "-Fv/m"]]
B = [0, "1/m"]
C = [[1, 0]]
E = [0, 1]
states = [%s, "v"]
[plant.friction]
law = "coulomb"
Fc = 0.1
[gains]
Ky = [-1.0]
[[initial]]
x0 = [0.5, 0]
"""


@pytest.mark.parametrize("name", ["x\\nt,x,v,mode", "x\\r", "x\\u001b[2J", "x\\u0000", " "])
def test_a_state_name_with_a_control_character_is_refused(tmp_path, name):
    """A newline in a state name would start a new row of the trajectory CSV's header (and ESC
    reach the terminal): refused by the loader with the field named."""
    from workbench.errors import ScenarioError
    from workbench.models.scenario import load_scenario

    from .conftest import assert_one_line

    f = tmp_path / "mass.toml"
    f.write_text(_MASS % json.dumps(json.loads(f'"{name}"')))
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert "plant.states[0]" in assert_one_line(info.value)
    f.write_text(_MASS % '"x"')
    assert load_scenario(f).plant.state_names[0] == "x"           # a plain name still loads


def test_a_p_contact_sweep_writes_real_rows_not_error_rows(tmp_path):
    """A p-contact sweep once wrote all-error rows with exit 0; sweep now handles p contacts
    (tests/end_to_end/test_commands_every_p.py checks the rows' values): every row is a verdict, none
    an error."""
    import pyarrow.parquet as pq

    proc = cli("sweep", "two-contact-stage-scenario", "--grid", "comp_scale=0:1:2", "--scheduler", "serial",
               "--task", "simulate", "-o", "r.parquet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = pq.read_table(tmp_path / "r.parquet").to_pylist()
    assert len(rows) == 2 and not any(r["error"] for r in rows), rows
    assert all(r["verdict"] in ("pass", "fail") for r in rows), rows


# ------------------------------------------------------------------- sweep --resume keeps rows
def _sweep(grid: str, out: pathlib.Path, resume: bool = False):
    from workbench.sweep import parse_grids, sweep

    return sweep(ARM, grid=parse_grids([grid]), task="simulate", scheduler="serial", output=str(out),
                 resume=resume, progress=False)


def test_resume_keeps_every_finished_row_and_redoes_the_rest(tmp_path):
    """A partial file (rows 1 and 4 of a 6-point sweep, as an interrupted run leaves it; and a
    sweep whose 6 points are one design point, ``k=90:90:6``, whose partial file held 1 row):
    resume keeps every file row, computes exactly the missing points, says what it found, and
    ends with one row per point, each row of the file unchanged."""
    import pyarrow.parquet as pq

    for grid, keep in (("k=90:100:6", [1, 4]), ("k=90:90:6", [2])):
        full = tmp_path / "full.parquet"
        ref = _sweep(grid, full).table
        part = tmp_path / "part.parquet"
        pq.write_table(ref.take(keep), part)
        got = _sweep(grid, part, resume=True)
        assert got.table.num_rows == 6 and sorted(got.table.column("index").to_pylist()) == list(range(6))
        assert got.info["n_skipped"] == len(keep) and got.info["n_computed"] == 6 - len(keep)
        assert f"holds {len(keep)} of the 6 points" in got.info["resume"]["note"]
        kept = {r["point_id"]: r["final_error"] for r in ref.take(keep).to_pylist()}
        rows = {r["point_id"]: r["final_error"] for r in got.table.to_pylist()}
        assert all(rows.get(pid) == v for pid, v in kept.items())   # the file's rows, as they were
        assert pq.read_table(part).num_rows == 6                       # and the file holds them all


def test_resume_with_a_repeated_row_keeps_one_and_says_so(tmp_path):
    """A file that holds one design point twice (a concatenation of two partial files): resume
    keeps one row, drops the repeat, says so, and computes the rest (was refused as "not a file
    this version wrote")."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    full = tmp_path / "full.parquet"
    ref = _sweep("k=90:100:6", full).table
    part = tmp_path / "dup.parquet"
    pq.write_table(pa.concat_tables([ref.take([0, 1]), ref.take([1])]), part)
    got = _sweep("k=90:100:6", part, resume=True)
    assert got.table.num_rows == 6 and got.info["n_computed"] == 4
    assert got.info["resume"]["duplicates_dropped"] == 1 and "one kept" in got.info["resume"]["note"]


# ------------------------------------------------------------------------- unclear messages
def test_unclear_messages_are_clear(tmp_path):
    """``describe ""`` named "is a directory"; ``map --x verdict`` said "could not convert string
    to float: 'pass'"; ``chart --sweep`` on an unrelated file was refused only after the chart
    was computed. Each is now one line naming the argument, exit 2; the chart's check comes
    before any continuation (well under the 30 s a chart takes)."""
    import time

    ref = tmp_path / "r.parquet"
    _sweep("k=90:100:2", ref)
    proc = cli("describe", "")
    assert proc.returncode == 2 and "directory" not in proc.stderr and "built-in scenario name" in proc.stderr
    proc = cli("map", str(ref), "--x", "verdict", "-o", str(tmp_path / "m.png"))
    assert proc.returncode == 2 and "--x 'verdict': not a numeric column" in proc.stderr, proc.stderr
    assert not (tmp_path / "m.png").exists()
    t0 = time.perf_counter()
    proc = cli("chart", INEXACT, "--params", "Kp,Kd", "--from", "0.5,0.1", "--to", "2,0.4", "--sweep", str(ref))
    assert proc.returncode == 2 and "has no column 'Kp'" in proc.stderr, proc.stderr
    assert time.perf_counter() - t0 < 25


def test_quiet_distributed_sweep_prints_nothing(tmp_path):
    """``sweep -q`` on a local Dask cluster whose points overflow (comp_scale = −1e300): exit 0,
    the rows written, and not a line on stderr (no worker RuntimeWarnings or distributed log
    lines: the rows say what happened)."""
    proc = cli("sweep", ARM, "--grid", "k=90:100:2", "--grid", "comp_scale=-1e300:1:2", "--task", "simulate",
               "--workers", "1", "-q", "-o", "q.parquet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr[-1000:]
    assert (tmp_path / "q.parquet").is_file()


def test_a_plant_error_is_prefixed_once(tmp_path):
    """E·B = 0 (the friction does not oppose its velocity) read "plant: plant: ..."."""
    from workbench.errors import ScenarioError
    from workbench.models.scenario import load_scenario

    f = tmp_path / "eb.toml"
    f.write_text((_MASS % '"x"').replace("E = [0, 1]", "E = [1, 0]").replace("C = [[1, 0]]", "C = [[1, 0]]"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert "E·B = 0" in str(info.value) and "plant: plant:" not in str(info.value), str(info.value)
