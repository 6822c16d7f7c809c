"""Sweeps on Dask: parsing, points, rows, Parquet + resume, local and external clusters,
maps and the robustness summary.

The stub tasks below are module-level functions (picklable); the counting ones run with
``scheduler="serial"`` so that their call counters live in this process. Real end-to-end runs use
``task="simulate"`` and ``task="verify"`` (quick) on ``thesis-7.5-inexact`` and
``thesis-6.5-rotating-arm``.
"""
from __future__ import annotations

import os
import pathlib
import signal
import socket
import subprocess
import sys
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from workbench.maps import MapError, plot_map, plot_robustness, robustness_summary
from workbench.sweep import (METADATA_KEY, RESULT_FIELDS, TIMING_COLUMNS, SweepError, SweepResult, make_points,
                             parse_grid, parse_grids, parse_uncertain, parse_uncertainties, point_id, read_results,
                             sweep)

ROOT = pathlib.Path(__file__).resolve().parents[2]
ARM = "thesis-7.5-inexact"          # S6, rotating arm: limit cycles for small Kd (alpha = 1.2)
SPR = "thesis-6.5-rotating-arm"      # S5, the Table 6.1/6.2 design


# ------------------------------------------------------------------------------------------ stubs
CALLS: list[dict[str, float]] = []


def stub_task(scenario: Any, overrides: dict[str, float], *, seed: int, quick: bool, **options: Any) -> dict:
    """Deterministic fake analysis: fails (with a 'cycle') when Kd < 0.3, raises when Kd > 0.85."""
    CALLS.append(dict(overrides))
    kd = overrides.get("Kd", scenario.design["Kd"])
    if kd > 0.85:
        raise ValueError(f"stub cannot handle Kd = {kd:.3g}\nsecond line is dropped")
    amp = max(0.0, 0.3 - kd) + 0.01 * overrides.get("alpha", 1.0) + 1e-3 * seed
    cyc = kd < 0.3
    return {"verdict": "fail" if cyc else "pass", "n_cycles": int(cyc), "n_stable_cycles": int(cyc),
            "max_amplitude": amp if cyc else 0.0, "period": 2.0 if cyc else None, "ss_error_bound": 0.1,
            "final_error": 0.05, "reasons": ["stub cycle", "second"] if cyc else [], "certified": None}


def stop_after_task(scenario: Any, overrides: dict[str, float], *, seed: int, quick: bool, **options: Any) -> dict:
    """Like stub_task, but the run is 'killed' (SystemExit) at call number STOP_AT + 1."""
    if len(CALLS) >= STOP_AT[0]:
        raise SystemExit("killed")
    return stub_task(scenario, overrides, seed=seed, quick=quick)


STOP_AT = [0]


def hard_exit_task(scenario: Any, overrides: dict[str, float], *, seed: int, quick: bool, **options: Any) -> dict:
    """For the subprocess test: the process dies (os._exit, no clean-up) at call EXIT_AT + 1."""
    if len(CALLS) >= int(os.environ["WB_SWEEP_EXIT_AT"]):
        os._exit(3)
    return stub_task(scenario, overrides, seed=seed, quick=quick)


def uncertain_task(scenario: Any, overrides: dict[str, float], *, seed: int, quick: bool, **options: Any) -> dict:
    """Fails exactly when J is above its nominal value 0.026 (so J drives the failures)."""
    CALLS.append(dict(overrides))
    bad = overrides["J"] > 0.026
    return {"verdict": "fail" if bad else "pass", "n_cycles": int(bad), "max_amplitude": 0.1 if bad else 0.0,
            "final_error": 0.01 + overrides["Fs"], "ss_error_bound": 0.1}


def _strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.fixture(autouse=True)
def _reset_calls():
    CALLS.clear()
    yield
    CALLS.clear()


# ------------------------------------------------------------------------------------------ parsing
def test_parse_grid_and_uncertain():
    assert parse_grid("Kd=0.05:0.6:12") == ("Kd", (0.05, 0.6, 12))
    assert parse_grid(" alpha = 1 : 1 : 1 ") == ("alpha", (1.0, 1.0, 1))
    assert parse_grids(["r=1:10:4", "alpha=1:3:5"]) == {"r": (1.0, 10.0, 4), "alpha": (1.0, 3.0, 5)}
    for text, frac in [("J=±10", 0.10), ("J=10", 0.10), ("J=+-5%", 0.05), ("Fs=±12.5%", 0.125), ("Fs=+/-0", 0.0)]:
        name, got = parse_uncertain(text)
        assert name == text.split("=")[0] and got == pytest.approx(frac)
    assert parse_uncertainties(["J=±10", "Fs=20"]) == {"J": pytest.approx(0.1), "Fs": pytest.approx(0.2)}


@pytest.mark.parametrize("item, needle", [
    ("Kd", "expected NAME=START:STOP:COUNT"), ("Kd=0:1", "expected NAME=START:STOP:COUNT"),
    ("Kd=a:1:3", "START 'a' is not a number"), ("Kd=0:nan:3", "not finite"), ("Kd=0:1:0", "at least 1"),
    ("Kd=0:1:2.5", "not a whole number"), ("=0:1:3", "name is empty"), ("1x=0:1:2", "not a parameter name"),
    ("Kd=0:1:1", "COUNT 1 needs START = STOP"),
])
def test_bad_grid_is_one_line(item, needle):
    with pytest.raises(SweepError) as info:
        parse_grid(item)
    msg = str(info.value)
    assert "\n" not in msg and repr(item) in msg and needle in msg


@pytest.mark.parametrize("item, needle", [
    ("J", "expected NAME=±PCT"), ("J=", "no percentage"), ("J=±", "no percentage"), ("J=abc", "not a number"),
    ("J=150", "[0, 100)"), ("J=-5", "[0, 100)"), ("=5", "name is empty"),
])
def test_bad_uncertain_is_one_line(item, needle):
    with pytest.raises(SweepError) as info:
        parse_uncertain(item)
    msg = str(info.value)
    assert "\n" not in msg and repr(item) in msg and needle in msg


def test_duplicates_are_rejected():
    with pytest.raises(SweepError, match="given twice"):
        parse_grids(["Kd=0:1:2", "Kd=0:2:2"])
    with pytest.raises(SweepError, match="given twice"):
        parse_uncertainties(["J=1", "J=2"])


# ------------------------------------------------------------------------------------------ points
def test_grid_points_cartesian_and_ids():
    pts = make_points(ARM, grid={"Kd": (0.1, 0.3, 3), "alpha": (1.0, 2.0, 2)})
    assert [tuple(p.values()) for p in pts] == [(0.1, 1.0), (0.1, 2.0), (0.2, 1.0), (0.2, 2.0), (0.3, 1.0), (0.3, 2.0)]
    ids = [point_id(i, p) for i, p in enumerate(pts)]
    assert len(set(ids)) == 6 and ids == [point_id(i, p) for i, p in enumerate(make_points(ARM, grid={
        "Kd": (0.1, 0.3, 3), "alpha": (1.0, 2.0, 2)}))]
    assert point_id(0, {"Kd": 0.1}) != point_id(0, {"Kd": float(np.nextafter(0.1, 1.0))})
    assert make_points(ARM) == [{}]


def test_uncertainty_samples_seeded_and_in_range():
    unc = {"J": 0.2, "Fs": 0.1}
    a = make_points(ARM, samples=200, uncertain=unc, seed=3)
    assert a == make_points(ARM, samples=200, uncertain=unc, seed=3)
    assert a != make_points(ARM, samples=200, uncertain=unc, seed=4)
    J = np.array([p["J"] for p in a])
    Fs = np.array([p["Fs"] for p in a])
    assert J.min() >= 0.026 * 0.8 and J.max() <= 0.026 * 1.2 and J.max() - J.min() > 0.026 * 0.3
    assert Fs.min() >= 0.5005 * 0.9 and Fs.max() <= 0.5005 * 1.1
    # fixed values move the nominal; grid x samples reuses the same draws at every grid point
    b = make_points(ARM, samples=5, uncertain={"J": 0.1}, fixed={"J": 0.05}, seed=0)
    assert all(0.045 <= p["J"] <= 0.055 for p in b)
    c = make_points(ARM, grid={"Kd": (0.1, 0.2, 2)}, samples=3, uncertain={"J": 0.1}, seed=0)
    assert len(c) == 6 and [p["J"] for p in c[:3]] == [p["J"] for p in c[3:]]


@pytest.mark.parametrize("kwargs, needle", [
    ({"grid": {"Kdd": (0, 1, 2)}}, "unknown parameter 'Kdd'"),
    ({"grid": {"Kd": (0, 1, 2)}, "samples": 2, "uncertain": {"Kd": 0.1}}, "both gridded and uncertain"),
    ({"samples": 4}, "need at least one --uncertain"),
    ({"uncertain": {"J": 0.1}}, "--samples N"),
    ({"samples": 2, "uncertain": {"J": 0.1}, "fixed": {"J": 0.0}}, "nominal value 0"),
    ({"samples": 2, "uncertain": {"J": 1.5}}, "[0, 1)"),
])
def test_bad_points_are_one_line(kwargs, needle):
    with pytest.raises(SweepError) as info:
        make_points(ARM, **kwargs)
    assert "\n" not in str(info.value) and needle in str(info.value)


def test_bad_sweep_arguments():
    with pytest.raises(SweepError, match="unknown task"):
        sweep(ARM, task="dance", scheduler="serial", progress=False)
    with pytest.raises(SweepError, match="has no option 'horizon'"):
        sweep(ARM, task="simulate", options={"horizon": 3}, scheduler="serial", progress=False)
    with pytest.raises(SweepError, match="needs an output file"):
        sweep(ARM, resume=True, scheduler="serial", progress=False)
    with pytest.raises(SweepError, match="neither a built-in"):
        sweep("no-such-scenario", scheduler="serial", progress=False)


# ------------------------------------------------------------------------------------------ rows + file
def test_serial_rows_errors_and_parquet(tmp_path):
    out = tmp_path / "rows.parquet"
    res = sweep(ARM, grid={"Kd": (0.1, 0.9, 5), "alpha": (1.0, 1.5, 2)}, task_fn=stub_task, scheduler="serial",
                output=out, progress=False, seed=2, fixed={"Kp": 1.5})
    assert isinstance(res, SweepResult) and len(res) == 10 and len(CALLS) == 10
    assert all(c["Kp"] == 1.5 for c in CALLS)               # fixed overrides reach every point
    assert res.columns == ["point_id", "index", "Kd", "alpha"] + [n for n, _ in RESULT_FIELDS]
    rows = res.to_pylist()
    assert [r["index"] for r in rows] == list(range(10))
    by_kd = {(r["Kd"], r["alpha"]): r for r in rows}
    r = by_kd[(0.1, 1.0)]
    assert r["verdict"] == "fail" and r["n_cycles"] == 1 and r["reasons"] == "stub cycle; second"
    assert r["max_amplitude"] == pytest.approx(0.2 + 0.01 + 0.002) and r["certified"] is None and r["error"] is None
    bad = by_kd[(0.9, 1.5)]
    assert bad["verdict"] == "error" and bad["error"] == "ValueError: stub cannot handle Kd = 0.9"
    assert bad["n_cycles"] is None and bad["wall_time_s"] >= 0
    ok = by_kd[(0.5, 1.0)]
    assert ok["verdict"] == "pass" and ok["max_amplitude"] == 0.0 and ok["period"] is None and ok["reasons"] is None
    assert res.info["n_errors"] == 2 and res.info["n_computed"] == 10 and res.info["scheduler"] == "serial"
    # the file: same rows, the sweep's inputs in the schema metadata
    table, meta = read_results(out)
    assert _strip(table.to_pylist()) == _strip(rows)
    assert meta["scenario"] == ARM and meta["seed"] == 2 and meta["params"] == ["Kd", "alpha"]
    assert meta["fixed"] == {"Kp": 1.5} and METADATA_KEY in pq.read_schema(out).metadata
    assert not list(tmp_path.glob(".*.tmp"))                 # atomic write left no temp file
    np.testing.assert_allclose(res["Kd"], [0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.7, 0.7, 0.9, 0.9])


def test_resume_after_killed_run_does_not_recompute(tmp_path):
    out = tmp_path / "resume.parquet"
    grid = {"Kd": (0.1, 0.8, 8), "alpha": (1.0, 2.0, 2)}
    STOP_AT[0] = 5
    with pytest.raises(SystemExit):
        sweep(ARM, grid=grid, task_fn=stop_after_task, scheduler="serial", output=out, progress=False)
    partial, _ = read_results(out)
    assert partial.num_rows == 5                              # the finished points survived the kill
    CALLS.clear()
    res = sweep(ARM, grid=grid, task_fn=stub_task, scheduler="serial", output=out, resume=True, progress=False)
    assert len(CALLS) == 16 - 5                               # only the missing points ran
    assert res.info["n_skipped"] == 5 and res.info["n_computed"] == 11 and len(res) == 16
    CALLS.clear()
    fresh = sweep(ARM, grid=grid, task_fn=stub_task, scheduler="serial", progress=False)
    assert _strip(res.to_pylist()) == _strip(fresh.to_pylist())
    assert _strip(read_results(out)[0].to_pylist()) == _strip(fresh.to_pylist())
    CALLS.clear()
    again = sweep(ARM, grid=grid, task_fn=stub_task, scheduler="serial", output=out, resume=True, progress=False)
    assert CALLS == [] and len(again) == 16                   # nothing left to do
    with pytest.raises(SweepError, match="seed = 0.*this sweep has 1"):
        sweep(ARM, grid=grid, task_fn=stub_task, scheduler="serial", output=out, resume=True, seed=1, progress=False)
    with pytest.raises(SweepError, match="sweeps \\['Kd', 'alpha'\\]"):
        sweep(ARM, grid={"Kd": (0.1, 0.8, 8)}, task_fn=stub_task, scheduler="serial", output=out, resume=True,
              progress=False)


def test_resume_after_hard_kill_in_subprocess(tmp_path):
    """The process dies without clean-up (os._exit) after 4 points: the file holds those 4 points."""
    out = tmp_path / "hard.parquet"
    code = (
        "import sys; sys.path.insert(0, {root!r})\n"
        "from tests.sweep.test_sweep import hard_exit_task\n"
        "from workbench.sweep import sweep\n"
        "sweep({arm!r}, grid={{'Kd': (0.1, 0.8, 8)}}, task_fn=hard_exit_task, scheduler='serial',\n"
        "      output={out!r}, progress=False, _flush_interval_s=0.0)\n"
    ).format(root=str(ROOT), arm=ARM, out=str(out))
    env = dict(os.environ, WB_SWEEP_EXIT_AT="4")
    proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3, proc.stderr[-2000:]
    partial, _ = read_results(out)
    assert sorted(partial.column("index").to_pylist()) == [0, 1, 2, 3]
    res = sweep(ARM, grid={"Kd": (0.1, 0.8, 8)}, task_fn=stub_task, scheduler="serial", output=out, resume=True,
                progress=False)
    assert len(CALLS) == 4 and len(res) == 8 and res.info["n_skipped"] == 4


def test_scenario_file_and_object(tmp_path):
    from importlib import resources

    from workbench.models.scenario import load_scenario

    text = (resources.files("workbench.models.library") / "scenarios" / f"{ARM}.toml").read_text()
    path = tmp_path / "my-arm.toml"
    path.write_text(text.replace('name = "thesis-7.5-inexact"', 'name = "my-arm"'))
    a = sweep(str(path), grid={"Kd": (0.1, 0.5, 3)}, task_fn=stub_task, scheduler="serial", progress=False)
    b = sweep(load_scenario(ARM), grid={"Kd": (0.1, 0.5, 3)}, task_fn=stub_task, scheduler="serial", progress=False)
    assert a.info["scenario"] == "my-arm" and a.info["source"] == str(path)
    assert a.rows() == b.rows()


def test_batch_sizes_follow_the_cost_of_a_point():
    from workbench.sweep import TARGET_TASK_S, _batch_size

    assert _batch_size(None, 100, 2, []) == 1                      # nothing measured yet: one point
    assert _batch_size(None, 1000, 2, [0.01] * 10) == round(TARGET_TASK_S / 0.01)
    assert _batch_size(None, 40, 2, [0.01] * 10) == 10             # the tail is split over the workers
    assert _batch_size(None, 1000, 2, [2.0]) == 1
    assert _batch_size(7, 5, 2, [0.01]) == 5                       # fixed size, capped by what is left


def test_progress_bar_runs(tmp_path, capsys):
    res = sweep(ARM, grid={"Kd": (0.1, 0.5, 3)}, task_fn=stub_task, scheduler="serial", progress=True)
    assert len(res) == 3
    assert "3/3" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ maps
def test_maps_and_robustness_summary(tmp_path):
    grid_file = tmp_path / "grid.parquet"
    sweep(ARM, grid={"Kd": (0.1, 0.9, 5), "alpha": (1.0, 1.5, 3)}, task_fn=stub_task, scheduler="serial",
          output=grid_file, progress=False)
    for args, name in [(("Kd", "alpha", "amplitude"), "map2d.png"), (("Kd", None, "max_amplitude"), "map1d.png"),
                       (("Kd", "alpha", "verdict"), "verdict.png")]:
        png = plot_map(grid_file, *args, tmp_path / name)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 2000
    with pytest.raises(MapError) as info:
        plot_map(grid_file, "Kd", "alpha", "nonsense", tmp_path / "x.png")
    assert "\n" not in str(info.value) and "'nonsense'" in str(info.value)
    with pytest.raises(MapError, match="does not exist"):
        plot_map(tmp_path / "missing.parquet", "Kd", "alpha", "amplitude", tmp_path / "x.png")

    unc_file = tmp_path / "unc.parquet"
    res = sweep(ARM, samples=60, uncertain={"J": 0.2, "Fs": 0.1}, seed=5, task_fn=uncertain_task,
                scheduler="serial", output=unc_file, progress=False)
    s = robustness_summary(unc_file)
    J = res["J"]
    assert s["n_points"] == 60 and s["n_fail"] == int((J > 0.026).sum()) and s["n_error"] == 0
    assert s["fraction_limit_cycling"] == pytest.approx((J > 0.026).mean())
    assert s["drivers"][0]["param"] == "J" and s["drivers"][0]["auc"] == pytest.approx(1.0)
    assert s["drivers"][0]["direction"] == "high values fail" and s["drivers"][1]["strength"] < 0.5
    assert s["worst_steady_state_error"] == pytest.approx(0.01 + res["Fs"].max())
    assert s["worst"]["final_error"]["point"]["Fs"] == pytest.approx(res["Fs"].max())
    assert robustness_summary(res) == robustness_summary(res.table) == s
    png = plot_robustness(unc_file, tmp_path / "robust.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert plot_map(unc_file, "J", "Fs", "verdict", tmp_path / "scatter.png").exists()   # not a grid: scatter


# ------------------------------------------------------------------------------------------ real tasks
def test_real_tasks_serial():
    ver = sweep(ARM, grid={"Kd": (0.15, 0.6, 3)}, task="verify", quick=True, scheduler="serial", progress=False)
    v = ver.to_pylist()
    assert [r["verdict"] for r in v] == ["fail", "pass", "pass"]
    assert v[0]["n_cycles"] >= 1 and v[0]["max_amplitude"] == pytest.approx(0.102, rel=0.02)
    assert v[2]["n_cycles"] == 0 and v[2]["ss_error_bound"] == pytest.approx(0.1001, rel=1e-3)
    rob = sweep(SPR, samples=3, uncertain={"J": 0.2, "Fs_p": 0.2}, seed=1, task="verify", quick=True,
                scheduler="serial", progress=False)
    assert rob.info["n_errors"] == 0 and all(r["certified"] in (True, False) for r in rob.to_pylist())
    for r in rob.to_pylist():
        assert (r["verdict"] == "pass") <= bool(r["certified"])
        assert (r["margin"] is not None) or not r["certified"]
    syn = sweep(SPR, grid={"J": (0.02, 0.03, 2)}, task="synthesize", scheduler="serial", progress=False)
    assert [r["verdict"] for r in syn.to_pylist()] == ["pass", "pass"]
    assert all(r["certified"] and r["margin"] > 0 for r in syn.to_pylist())
    orb = sweep(ARM, grid={"Kd": (0.15, 0.6, 2)}, task="orbits", quick=True, scheduler="serial", progress=False)
    assert [r["verdict"] for r in orb.to_pylist()] == ["fail", "pass"]


def test_local_cluster_two_workers_matches_serial(tmp_path):
    grid = {"Kd": (0.1, 0.6, 6)}
    from workbench.models.scenario import load_scenario

    # a Scenario object (shipped to the workers pickled), the default LocalCluster with 2 workers
    dist = sweep(load_scenario(ARM), grid=grid, task="verify", quick=True, workers=2,
                 output=tmp_path / "d.parquet", progress=False)
    assert dist.info["workers"] == 2 and dist.info["scheduler"] == "LocalCluster(2 workers)"
    assert dist.info["n_tasks"] >= 2 and dist.info["n_errors"] == 0
    serial = sweep(ARM, grid=grid, task="verify", quick=True, scheduler="serial", progress=False)
    assert dist.rows() == serial.rows()
    assert {r["verdict"] for r in serial.to_pylist()} == {"pass", "fail"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """Terminate a process group we started; kill it if it does not exit within 10 s."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


def test_external_scheduler_and_workers_match_serial(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    procs: list[subprocess.Popen] = []
    logs = [open(tmp_path / "scheduler.log", "w"), open(tmp_path / "worker.log", "w")]
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard"], cwd=ROOT, env=env, stdout=logs[0], stderr=subprocess.STDOUT,
            start_new_session=True))
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "2", "--nthreads", "1",
             "--no-dashboard", "--host", "127.0.0.1"], cwd=ROOT, env=env, stdout=logs[1],
            stderr=subprocess.STDOUT, start_new_session=True))
        kwargs = dict(samples=24, uncertain={"J": 0.2, "Fs": 0.2, "Fc": 0.2}, seed=11, task="simulate",
                      progress=False)
        remote = sweep(ARM, scheduler=address, workers=2, output=tmp_path / "remote.parquet", **kwargs)
        assert remote.info["workers"] == 2 and remote.info["scheduler"] == address
        batched = sweep(ARM, scheduler=address, batch_size=5, **kwargs)
        assert batched.info["n_tasks"] == 5 and batched.info["batch_sizes"]["max"] == 5
        serial = sweep(ARM, scheduler="serial", **kwargs)
        assert remote.rows() == serial.rows() == batched.rows()
        assert read_results(tmp_path / "remote.parquet")[0].num_rows == 24
        verdicts = {r["verdict"] for r in serial.to_pylist()}
        assert "error" in verdicts and "fail" in verdicts     # Fs < Fc samples are recorded, not fatal
    finally:
        for p in reversed(procs):
            _stop(p)
        for f in logs:
            f.close()
    assert all(p.poll() is not None for p in procs)
