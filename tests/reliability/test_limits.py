"""Stated limits: one wall-time budget for a whole run, limits on grids, stored points and
output sizes, sweep resume by design point, extreme gain sets that never crash.

The CLI cases run the installed entry point in subprocesses two at a time; the gain set with
L = k = 1e8 is the one of the issue (``verify`` on it ran past 120 s, ``simulate`` 22 s).
"""
from __future__ import annotations

import json
import pathlib
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pyarrow.parquet as pq
import pytest

from .conftest import cli

ARM = "thesis-6.5-rotating-arm"
INEXACT = "thesis-7.5-inexact"
#: budget of the CLI runs [s]: above the cold load of the compiled simulator on a busy machine
#: (a first simulation in a process cannot be interrupted while numba loads it)
BUDGET = 8.0
#: the issue's promise: every run ends within its budget + 10 %
SLACK = 1.10


def _big_gains(gainset_file: pathlib.Path, d: pathlib.Path) -> pathlib.Path:
    g = json.loads(gainset_file.read_text())
    g["L"], g["k"] = [[1e8], [1e8]], [[1e8]]
    path = d / "G8.json"
    path.write_text(json.dumps(g))
    return path


#: the extreme-gain part of the CLI fuzz corpus: (L, k) of the 6.5 arm's S5 gain set
EXTREME_GAINS = {
    "1e300": ([[1e300], [1e300]], [[1e300]]),
    "1e-300": ([[1e-300], [1e-300]], [[1e-300]]),
    "negative": ([[-1e8], [-1e8]], [[-1e8]]),
    "mixed": ([[1e300], [-1e-300]], [[0.0]]),
}


#: the budget-cut part of the fuzz corpus: each budgeted command with --wall-time 0.1
BUDGET_CUT = {
    "synthesize-and-verify": ["synthesize-and-verify", ARM],
    "verify": ["verify", ARM],
    "simulate": ["simulate", ARM],
    "orbits": ["orbits", ARM],
    "bifurcate": ["bifurcate", INEXACT, "--param-name", "Kd", "--from", "0.1", "--to", "0.4"],
    "tune": ["tune", INEXACT, "--param-name", "Kd", "--from", "0.1", "--to", "0.4"],
    "chart": ["chart", "thesis-4.5-rotating-arm", "--params", "r,alpha", "--from", "12,1.17", "--to", "19,1.23"],
}


@pytest.fixture(scope="module")
def runs(gainset_file, tmp_path_factory):
    root = tmp_path_factory.mktemp("limits")
    _big_gains(gainset_file, root)
    jobs = {
        "verify": ["verify", ARM, "--gains", "G8.json", "--json", "--wall-time", f"{BUDGET:g}"],
        "simulate": ["simulate", ARM, "--gains", "G8.json", "--json", "--wall-time", f"{BUDGET:g}"],
        "huge-grid": ["sweep", INEXACT, "--grid", "Kd=0.1:0.4:1000000000", "--scheduler", "serial", "-o", "h.parquet"],
    }

    def run(args):
        t0 = time.perf_counter()
        proc = cli(*args, cwd=root, timeout=240)
        return proc, time.perf_counter() - t0

    g = json.loads(gainset_file.read_text())
    for gid, (L, k) in EXTREME_GAINS.items():
        (root / f"{gid}.json").write_text(json.dumps(g | {"L": L, "k": k}))
        for cmd in ("simulate", "verify"):
            jobs[f"corpus-{gid}-{cmd}"] = [cmd, ARM, "--gains", f"{gid}.json", "--json", "--wall-time", "3"]
    jobs["corpus-1e300-orbits"] = ["orbits", ARM, "--gains", "1e300.json", "--n-initial", "2", "--wall-time", "3"]
    for name, args in BUDGET_CUT.items():      # the smallest budget: every one of them is cut
        jobs[f"budget-{name}"] = [*args, "--wall-time", "0.1", "--json"]
    with ThreadPoolExecutor(max_workers=2) as pool:
        futs = {k: pool.submit(run, a) for k, a in jobs.items()}
        return {k: f.result() for k, f in futs.items()} | {"root": root}


@pytest.mark.parametrize("cmd", ["verify", "simulate"])
def test_one_wall_time_budget_for_the_whole_run(runs, cmd):
    """Item 2: the run stops within its budget + 10 % and says ``wall_time`` (verify ran past
    120 s: the loop without compensation had no budget and each simulation had its own)."""
    proc, elapsed = runs[cmd]
    assert proc.returncode in ((0, 1) if cmd == "verify" else (4,)), proc.stderr[-1500:]   # 4: incomplete
    if cmd == "verify":
        # its cost is estimated before integrating: refused at once, naming the stiff mode
        # (tests/reliability/test_budgets.py)
        assert "stiff loop" in proc.stderr and "fastest mode" in proc.stderr, proc.stderr[-1500:]
        assert elapsed < 60, elapsed
        return
    data = json.loads(proc.stdout)
    info = data["wall_time"]
    assert info["budget_s"] == BUDGET
    # the budget counts from the process's start; the uninterruptible start-up (imports, loading
    # the simulator: seconds on a loaded machine) is reported as start_up_s, and the work after it
    # keeps the budget (tests/reliability/test_budgets.py checks elapsed_s against the clock)
    assert info["elapsed_s"] - info["start_up_s"] <= SLACK * BUDGET, info
    assert info["status"] == "wall_time", info
    if cmd == "simulate":
        assert data["status"] == "incomplete" and data["trajectory_status"] == "wall_time"
    else:
        assert data["verdict"] != "pass"
        assert any("wall_time" in r for r in data["reasons"]), data["reasons"]
    # the process as a whole: the budget plus start-up and the report, far from a hang
    assert elapsed < BUDGET * SLACK + 60, elapsed


def test_budget_is_checked_between_short_chunks(gainset_file, tmp_path):
    """Item 2, in process: a 1 s budget on the 1e8 gain loop (≈ 25 million steps to its Zeno
    point) ends after ≈ 1 s with status wall_time; a nested budget cannot extend it."""
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import gains_from_gainset
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.budget import remaining, wall_time_budget
    from workbench.verify.simulation.simulator import simulate

    sc = load_scenario(ARM)
    res = sc.resolve({}, gains=gains_from_gainset(_big_gains(gainset_file, tmp_path), sc))
    loop = closed_loop(res)
    z0 = initial_state(res, 0)
    simulate(loop, z0, 1e-6)   # load the compiled kernels outside the budget
    with wall_time_budget(1.0):
        with wall_time_budget(100.0):
            assert remaining() <= 1.0
        t0 = time.perf_counter()
        tr = simulate(loop, z0, 10.0)
        wall = time.perf_counter() - t0
    assert tr.status == "wall_time"
    assert wall <= 1.0 * SLACK + 0.2, wall   # + scheduling noise of a shared machine
    assert remaining() == float("inf")


def test_trajectory_memory_is_bounded(monkeypatch, gainset_file, tmp_path):
    """Item 3: a trajectory keeps at most MAX_POINTS points (every other point dropped and the
    storage interval doubled beyond), whatever the number of steps."""
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import gains_from_gainset
    from workbench.verify.simulation import simulator as S
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.budget import wall_time_budget

    monkeypatch.setattr(S, "MAX_POINTS", 30_000)
    sc = load_scenario(ARM)
    res = sc.resolve({}, gains=gains_from_gainset(_big_gains(gainset_file, tmp_path), sc))
    loop = closed_loop(res)
    with wall_time_budget(1.0):
        tr = S.simulate(loop, initial_state(res, 0), 10.0)
    assert tr.stats["steps"] > 100_000
    assert len(tr.t) <= 30_000 + S._CHUNK_STEPS + 4 * S._CHUNK_EVENTS + 16
    assert tr.stats["store_every"] >= 2
    assert np.all(np.diff(tr.t) >= 0) and tr.t[-1] == tr.stats["t_reached"]


def test_huge_grid_is_refused_with_the_limit(runs):
    """Item 3: a 10⁹-point grid is refused at once, naming the limit (it was killed by the
    out-of-memory killer at 24 GB)."""
    proc, elapsed = runs["huge-grid"]
    lines = _not_compile_notice(proc.stderr)
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr[-1500:]
    assert "1,000,000" in lines[0] and "1000000000" in lines[0]
    assert not (runs["root"] / "h.parquet").exists()


def test_output_size_limit_is_named(tmp_path):
    """Item 3: an output above the size limit is refused before it is written (CSV estimate),
    or removed when the written file is too big, and the limit is named."""
    from types import SimpleNamespace

    from workbench.cli import _check_trajectory_size
    from workbench.errors import InputError, OutputError
    from workbench.io import MAX_OUTPUT_BYTES, OutputSet

    n = MAX_OUTPUT_BYTES // (6 * 20) + 1000
    fake = SimpleNamespace(t=np.zeros(n), z=np.zeros((1, 4)))
    fake.z = np.broadcast_to(np.zeros(4), (n, 4))
    with pytest.raises(InputError, match=f"limit of {MAX_OUTPUT_BYTES // 2**20} MB"):
        _check_trajectory_size("t.csv", fake)
    out = OutputSet()

    def big(p):
        with open(p, "wb") as fh:
            fh.truncate(MAX_OUTPUT_BYTES + 1)   # sparse: no disk used

    out.add(tmp_path / "big.bin", big)
    with pytest.raises(OutputError, match="output-size limit"):
        out.commit()
    assert list(tmp_path.iterdir()) == []


def test_sweep_points_are_lazy():
    """Item 3: the points of a grid are generated lazily (a 10⁶-point grid costs no memory
    before it is consumed) and counted without being generated."""
    from workbench.sweep import MAX_POINTS, SweepError, count_points, iter_points

    it = iter_points(INEXACT, grid={"Kd": (0.1, 0.4, 1000), "Kp": (0.5, 2.0, 1000)})
    first = next(it)
    assert first == {"Kd": 0.1, "Kp": 0.5}
    assert count_points({"Kd": (0.1, 0.4, 1000), "Kp": (0.5, 2.0, 1000)}, 0) == MAX_POINTS
    with pytest.raises(SweepError, match="limit"):
        count_points({"Kd": (0.1, 0.4, 1001), "Kp": (0.5, 2.0, 1000)}, 0)


def _sweep(d: pathlib.Path, count: int, *extra: str):
    return cli("sweep", INEXACT, "--grid", f"Kd=0.1:0.4:{count}", "--task", "simulate", "--scheduler", "serial",
               "-o", "r.parquet", "--json", *extra, cwd=d)


def test_resume_with_a_changed_grid(tmp_path):
    """Item 5: resuming a 3-point file with a 5-point grid is refused, naming the change; with
    --extend it ends with the 5 points of the new grid (the 3 kept, 2 computed), no duplicate
    (it silently merged into 7 rows, and the summary counted 7 points); a grid that drops file
    points is refused even with --extend."""
    assert _sweep(tmp_path, 3).returncode == 0
    refused = _sweep(tmp_path, 5, "--resume")
    assert refused.returncode == 2 and "grid" in refused.stderr and "--extend" in refused.stderr, refused.stderr
    ext = _sweep(tmp_path, 5, "--resume", "--extend")
    assert ext.returncode == 0, ext.stderr[-1500:]
    data = json.loads(ext.stdout)
    assert data["rows"] == 5 and data["summary"]["n_points"] == 5
    assert data["info"]["n_skipped"] == 3 and data["info"]["n_computed"] == 2
    table = pq.read_table(tmp_path / "r.parquet")
    kd = table.column("Kd").to_pylist()
    assert sorted(kd) == pytest.approx(list(np.linspace(0.1, 0.4, 5)), rel=1e-12)
    assert table.column("index").to_pylist() == [0, 1, 2, 3, 4]
    dropped = _sweep(tmp_path, 4, "--resume", "--extend")
    assert dropped.returncode == 2 and "not points of this sweep" in dropped.stderr, dropped.stderr


@pytest.mark.parametrize("case", sorted(f"corpus-{g}-{c}" for g in EXTREME_GAINS for c in ("simulate", "verify"))
                         + ["corpus-1e300-orbits"])
def test_extreme_gain_sets_never_crash(runs, case):
    """The fuzz corpus's extreme gain sets (1e300, 1e-300, negative, mixed): a verdict or a
    one-line refusal, never exit 3 (1e300 ended with ``internal error: OverflowError`` in the
    certificate), and under --json nothing on stderr (RuntimeWarnings go into the JSON)."""
    proc, elapsed = runs[case]
    assert proc.returncode in (0, 1, 2, 4), proc.stderr[-1500:]    # 4: cut short by the budget
    assert "internal error" not in proc.stderr and "Traceback" not in proc.stderr
    if proc.returncode == 4:
        assert proc.stderr.strip().splitlines()[-1].startswith("incomplete: "), proc.stderr[-1500:]
        return
    if proc.returncode == 2 or (proc.returncode == 1 and "stiff loop" in proc.stderr):
        lines = _not_compile_notice(proc.stderr)     # a one-line refusal (bad input, or a stiff loop)
        assert len(lines) == 1 and lines[0].startswith("error: ")
    elif "--json" in case or not case.endswith("orbits"):
        assert _not_compile_notice(proc.stderr) == [], proc.stderr[-1500:]
        json.loads(proc.stdout)


def _not_compile_notice(stderr: str) -> list[str]:
    """stderr lines other than the one-off "compiling the simulator" notice of a cold cache."""
    return [ln for ln in stderr.splitlines() if not ln.startswith("compiling the simulator")]


@pytest.mark.parametrize("name", sorted(BUDGET_CUT))
def test_budget_cut_runs_never_crash_nor_read_as_clean(runs, name):
    """The budget-cut corpus: a command whose 0.1 s budget is used up before its work never exits 3
    and never gives a clean answer: exit 4 ``incomplete`` or a ``fail`` verdict naming the cut
    (``simulate`` too: exit 4, status ``incomplete``, the trajectory's own status ``wall_time``)."""
    proc, elapsed = runs[f"budget-{name}"]
    assert "internal error" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-1500:]
    data = json.loads(proc.stdout)
    assert data["wall_time"]["status"] == "wall_time", data.get("wall_time")
    if name == "simulate":
        assert proc.returncode == 4 and data["status"] == "incomplete", (proc.returncode, data.get("status"))
        assert data["trajectory_status"] == "wall_time" and "wall_time" in data["incomplete_reason"]
    elif proc.returncode == 1:
        assert name in ("verify", "synthesize-and-verify") and data["verdict"] == "fail", proc.stderr[-800:]
        assert any("wall_time" in r or "incomplete" in r for r in data["reasons"]), data["reasons"]
    else:
        assert proc.returncode == 4 and data["status"] == "incomplete", (proc.returncode, proc.stderr[-800:])
        assert proc.stderr.strip().splitlines()[-1].startswith("incomplete: ")
