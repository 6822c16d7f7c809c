"""Wall-time budgets: a result cut short by its wall-time budget is ``incomplete`` (its own status,
exit 4, never the words of a clean result), budgets that are kept, a stiff loop refused at once.

The CLI cases run the installed entry point in subprocesses (``WORKBENCH_QUICK=1``); the library
cases call the pipeline under :func:`workbench.verify.budget.wall_time_budget`.
"""
from __future__ import annotations

import json
import math
import time

import pytest

from .conftest import cli

ARM = "thesis-6.5-rotating-arm"
INEXACT = "thesis-7.5-inexact"
#: the exit status of a result cut short (docs/cli.md)
EXIT_INCOMPLETE = 4
#: the words of a clean "nothing found" answer, which a cut result must never print
CLEAN_WORDS = ("no limit cycle found", "0 limit cycle(s) found in this search", "none found")


# ------------------------------------------------------------------ library: results carry it
def test_search_cut_by_the_budget_is_incomplete():
    """A search whose starts were skipped or stopped by the budget says so (status, reason)."""
    from workbench.pipeline import find_cycles
    from workbench.verify.budget import wall_time_budget

    with wall_time_budget(0.05):
        out = find_cycles(ARM, quick=True)
    assert out["status"] == "incomplete", out["outcomes"]
    assert out["outcomes"]["skipped_wall_time"] + out["outcomes"]["cut_wall_time"] > 0
    assert "wall_time" in out["incomplete_reason"]
    full = find_cycles(INEXACT, {"Kd": 0.2}, quick=True)      # no budget: complete
    assert full["status"] == "complete" and full["incomplete_reason"] is None


def test_diagram_and_tuning_cut_by_the_budget_propose_nothing():
    """A cut bifurcation diagram is incomplete and the tuning read from it proposes no value
    (cycles of the 7.5 loop exist up to Kd ≈ 0.2444, issue report; a cut run proposed 0.1555)."""
    from workbench.pipeline import bifurcate, tune_parameter
    from workbench.verify.budget import wall_time_budget

    with wall_time_budget(0.2):
        diagram = bifurcate(INEXACT, "Kd", 0.1, 0.4, quick=True)
    assert diagram.incomplete and diagram.status == "incomplete"
    d = diagram.to_dict()
    assert d["status"] == "incomplete" and d["incomplete_reasons"]
    assert "INCOMPLETE" in diagram.summary().splitlines()[0]
    with wall_time_budget(0.2):
        result, _diagram, _linear = tune_parameter(INEXACT, "Kd", 0.1, 0.4, quick=True)
    assert result.incomplete and result.proposed is None
    d = result.to_dict()
    assert d["status"] == "incomplete" and d["no_cycle_intervals"] == []
    assert "no limit cycle found" not in d["reason"]


def test_chart_cut_by_the_budget_is_incomplete():
    from workbench.chart import design_chart
    from workbench.verify.budget import wall_time_budget

    with wall_time_budget(0.2):
        chart = design_chart("thesis-4.5-rotating-arm", ("r", "alpha"), (12.0, 1.17), (19.0, 1.23), quick=True)
    assert chart.incomplete and chart.status == "incomplete"
    d = chart.to_dict()
    assert d["status"] == "incomplete" and "incomplete" in d["reason"]
    assert "no limit cycle found by the searches" not in d["search"]["notes"]


# ------------------------------------------------------------------ CLI: status, exit 4, words
def _assert_incomplete(proc, data=None):
    assert proc.returncode == EXIT_INCOMPLETE, (proc.returncode, proc.stderr[-800:])
    lines = proc.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("incomplete: "), proc.stderr
    if data is not None:
        assert data["status"] == "incomplete", {k: data.get(k) for k in ("status", "wall_time")}
        assert data["wall_time"]["status"] == "wall_time"


def test_orbits_cut_by_the_budget(tmp_path):
    """``orbits --wall-time 0.3`` printed "0 limit cycles found", exit 0, all 83 starts skipped."""
    proc = cli("orbits", ARM, "--wall-time", "0.3", "--json", cwd=tmp_path)
    _assert_incomplete(proc, json.loads(proc.stdout))
    proc = cli("orbits", ARM, "--wall-time", "0.3", cwd=tmp_path)
    _assert_incomplete(proc)
    assert "INCOMPLETE" in proc.stdout
    assert not any(w in proc.stdout for w in CLEAN_WORDS), proc.stdout


def test_bifurcate_cut_by_the_budget(tmp_path):
    """``bifurcate --wall-time 1`` printed an empty diagram with exit 0."""
    proc = cli("bifurcate", INEXACT, "--param-name", "Kd", "--from", "0.1", "--to", "0.4",
               "--wall-time", "1", "--json", "-o", "d.json", cwd=tmp_path)
    data = json.loads(proc.stdout)
    _assert_incomplete(proc, data)
    assert json.loads((tmp_path / "d.json").read_text())["status"] == "incomplete"


def test_tune_cut_by_the_budget_proposes_nothing(tmp_path):
    """``tune … --wall-time 1`` proposed Kd = 0.1555 while cycles exist up to Kd ≈ 0.2444."""
    args = ("tune", INEXACT, "--param-name", "Kd", "--from", "0.1", "--to", "0.4", "--wall-time", "1")
    proc = cli(*args, "--json", cwd=tmp_path)
    data = json.loads(proc.stdout)
    _assert_incomplete(proc, data)
    assert data["proposed"] is None and data["no_cycle_intervals"] == []
    proc = cli(*args, cwd=tmp_path)
    _assert_incomplete(proc)
    assert "proposed Kd =" not in proc.stdout and "no limit cycle found" not in proc.stdout, proc.stdout


def test_chart_cut_by_the_budget(tmp_path):
    """``chart … --wall-time 2 --json`` gave exit 0, ``curves: []`` and "no limit cycle found by
    the searches"; now status incomplete, the JSON has ``wall_time``, exit 4."""
    proc = cli("chart", "thesis-4.5-rotating-arm", "--params", "r,alpha", "--from", "12,1.17",
               "--to", "19,1.23", "--wall-time", "2", "--json", "--plot", "c.png", cwd=tmp_path)
    data = json.loads(proc.stdout)
    _assert_incomplete(proc, data)
    assert data["wall_time"]["budget_s"] == 2.0
    assert "no limit cycle found by the searches" not in data["search"]["notes"]
    assert (tmp_path / "c.png").stat().st_size > 0


# ------------------------------------------------------------------ API: non-finite horizons
@pytest.mark.parametrize("t_end", [math.inf, -math.inf, math.nan])
def test_non_finite_horizons_are_refused_in_the_api(t_end):
    """``run_verification(t_end=inf)`` ran past 300 s and ``simulate(t_end=inf)`` ended zeno at
    t = 98: refused at once with the field named, as the CLI does."""
    from workbench.errors import InputError
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import run_verification
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.simulator import simulate

    res = load_scenario(ARM).resolve({})
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="t_end"):
        simulate(closed_loop(res), initial_state(res, 0), t_end)
    with pytest.raises(InputError, match="t_end"):
        run_verification(ARM, t_end=t_end, quick=True)
    assert time.perf_counter() - t0 < 30.0      # refused before any work (set-up only)


def test_non_finite_horizon_of_a_p_contact_simulation_is_refused():
    from workbench.errors import InputError
    from workbench.pipeline import run_verification
    from workbench.verify.simulation.assemble import closed_loop
    from workbench.verify.simulation.loop import ClosedLoop
    from workbench.verify.simulation.multi import simulate_multi

    res = __import__("workbench.models.scenario", fromlist=["x"]).load_scenario(ARM).resolve({})
    loop = ClosedLoop.from_closed_loop(closed_loop(res))
    with pytest.raises(InputError, match="t_end"):
        simulate_multi(loop, [0.0] * loop.nz, math.inf)
    with pytest.raises(InputError, match="t_end"):
        run_verification("two-contact-stage-scenario", t_end=math.inf, quick=True)


# ------------------------------------------------------------------ a stiff loop, refused at once
def test_stiff_gain_set_is_refused_at_once(gainset_file, tmp_path):
    """``verify --gains G.json`` with L = k = 1e8 spent the whole 600 s default budget; its cost is
    now estimated before integrating (fastest mode |λ| ≈ 1e8 1/s against the explicit step limit
    h|λ| ≤ 3.3: ≈ 3e8 steps per 10 s run) and it fails at once naming the mode, within 60 s."""
    g = json.loads(gainset_file.read_text())
    g["L"], g["k"] = [[1e8], [1e8]], [[1e8]]
    (tmp_path / "G.json").write_text(json.dumps(g))
    t0 = time.perf_counter()
    proc = cli("verify", ARM, "--gains", "G.json", cwd=tmp_path, timeout=120)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 1, proc.stderr[-800:]
    (line,) = [ln for ln in proc.stderr.splitlines() if not ln.startswith("compiling the simulator")]
    assert line.startswith("error: stiff loop: fastest mode λ = -1e+08"), line
    assert "est. rate" in line and "steps" in line
    assert elapsed < 60, elapsed


def test_cost_estimate_of_a_normal_loop_is_free():
    """The nominal design's fastest mode (|λ| ≈ 99 1/s) needs ≈ 300 steps over 10 s: no
    calibration run, no refusal."""
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import refuse_stiff
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.simulator import DP45_STABILITY, estimate_cost

    res = load_scenario(ARM).resolve({})
    est = estimate_cost(closed_loop(res), 10.0, initial_state(res, 0))
    assert est.seconds_per_step == 0.0 and est.seconds == 0.0
    assert est.steps == math.ceil(10.0 * est.rate / DP45_STABILITY) and 50 < est.rate < 200
    refuse_stiff(res, 10.0, 100)        # does not raise


# ------------------------------------------------------------------ chart without a curve
def _empty_chart():
    from workbench.chart import DesignChart

    long_note = "cycle at r = 12 (period 3.1): " + "a long diagnostic of the BVP seeding " * 12
    return DesignChart("thesis-4.5-rotating-arm", ("r", "alpha"), (12.0, 1.17), (19.0, 1.23),
                       search={"seeds": [{"r": 12.0, "alpha": 1.2, "cycles": 1}], "notes": [long_note]})


def test_chart_without_a_curve_exits_1_with_one_line(monkeypatch, capsys, tmp_path):
    """A chart that traces no curve exited 0 with an empty plot and the notes as paragraphs: now
    exit 1, one line on stderr, the notes only with --verbose, a note in the figure."""
    import typer

    import workbench.chart
    from workbench import cli

    monkeypatch.setattr(workbench.chart, "design_chart", lambda *a, **k: _empty_chart())
    kw = dict(scenario="thesis-4.5-rotating-arm", params="r,alpha", p_from="12,1.17", p_to="19,1.23",
              param=None, sweep=None, gains=None, grid=None, pareto=False, decays=None, rate=None, output=None,
              plot=str(tmp_path / "c.png"), seed=0, wall_time=600.0,
              json_out=False, quiet=False)
    for verbose in (False, True):
        with pytest.raises(typer.Exit) as exc:
            cli.chart(**kw, verbose=verbose)
        assert exc.value.exit_code == 1
        out, err = capsys.readouterr()
        (line,) = err.strip().splitlines()
        assert line.startswith("error: no fold curve traced: 1 cycle(s) found but none continued to a fold")
        assert ("a long diagnostic" in out) == verbose, out
    assert (tmp_path / "c.png").stat().st_size > 0


def test_chart_figure_says_why_it_is_empty(monkeypatch, tmp_path):
    from workbench import style
    from workbench.chart import plot_chart

    figs = []
    save = style.save
    monkeypatch.setattr(style, "save", lambda fig, path: (figs.append(fig), save(fig, path))[1])
    plot_chart(_empty_chart(), tmp_path / "c.png")
    texts = " ".join(t.get_text() for ax in figs[0].axes for t in ax.texts)
    assert "no fold curve traced" in texts.replace("\n", " ")


# ------------------------------------------------------------------ budgets kept
#: the README's promise is budget + 10 %; the extra seconds absorb a shared, busy machine (the
#: report's elapsed time is wall time) while staying far below what the runs took before: chart
#: --wall-time 10 took 74 s (its continuation ignored the budget), bifurcate --wall-time 5 took
#: 9.1 s, and synthesize-and-verify spent seconds after its deadline on imports (SciPy's stats for
#: the search points, ~4 s on a busy machine) for starts it then skipped
SLACK, EXTRA_S = 1.10, 1.5


@pytest.mark.parametrize("case,budget", [
    (("chart", "thesis-4.5-rotating-arm", "--params", "r,alpha", "--from", "12,1.17", "--to", "19,1.23"), 10.0),
    (("bifurcate", INEXACT, "--param-name", "Kd", "--from", "0.1", "--to", "0.4"), 5.0),
    (("synthesize-and-verify", ARM), 3.0),
], ids=["chart", "bifurcate", "synthesize-and-verify"])
def test_budget_is_kept(tmp_path, case, budget):
    """The budget counts from the process's start (``start_up_s`` of it before the work began);
    when the uninterruptible start-up alone uses it up (a busy machine: seconds of imports),
    synthesize-and-verify stops right there, exit 4, naming the phase (the time it reports is
    checked against the clock by the next test)."""
    proc = cli(*case, "--wall-time", f"{budget:g}", "--json", cwd=tmp_path, timeout=400)
    assert proc.returncode in (0, 1, 4), proc.stderr[-1500:]
    data = json.loads(proc.stdout)
    info = data["wall_time"]
    assert info["budget_s"] == budget
    if data.get("phase") is not None:        # used up by an uninterruptible phase: nothing verified
        assert case[0] == "synthesize-and-verify" and data["phase"] in ("start-up", "synthesis"), data
        assert proc.returncode == EXIT_INCOMPLETE and data["status"] == "incomplete"
    else:
        # the work after the start-up keeps the budget; the start-up itself (imports, the
        # simulator's load) is counted in elapsed_s and reported as start_up_s
        assert 0.0 < info["start_up_s"] <= info["elapsed_s"], info
        assert info["elapsed_s"] - info["start_up_s"] <= SLACK * budget + EXTRA_S, info


def _run_until_json(args, cwd, timeout=400.0):
    """Run the CLI; return (exit status, the JSON, seconds from the launch until the JSON was
    complete on stdout: the command's wall time without the interpreter's shutdown)."""
    import subprocess

    from .conftest import BIN, CLI_ENV

    t0 = time.perf_counter()
    proc = subprocess.Popen([str(BIN), *args], cwd=cwd, env=CLI_ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    lines = []
    for line in proc.stdout:                 # the JSON ends with a line "}" (indent 2)
        lines.append(line)
        if line.rstrip("\n") == "}":
            break
    t_json = time.perf_counter() - t0
    _out, err = proc.communicate(timeout=timeout)
    assert lines, err[-1500:]
    return proc.returncode, json.loads("".join(lines)), t_json, err


def test_budget_counts_the_start_up_and_names_the_phase(tmp_path):
    """``synthesize-and-verify --wall-time 1`` took 2-7 s while reporting ``elapsed_s`` 0.95: the
    imports and the simulator's load (or cold compile) ran before the budget started. Now the
    budget counts from the process's start: with the smallest budget (0.1 s, below any start-up:
    importing cvxpy alone takes longer) the command stops after the start-up, exit 4, status
    ``incomplete``, the phase named, and the elapsed time it reports is the time the JSON took
    to arrive (1 s for the process launch and a loaded machine's scheduling)."""
    rc, data, t_json, err = _run_until_json(["synthesize-and-verify", ARM, "--wall-time", "0.1", "--json"],
                                            tmp_path)
    assert rc == EXIT_INCOMPLETE, err[-1500:]
    assert data["status"] == "incomplete" and data["phase"] == "start-up", data
    assert "start-up" in data["reason"] and "nothing was done" in data["reason"]
    assert data["wall_time"]["status"] == "wall_time" and data["wall_time"]["budget_s"] == 0.1
    assert abs(t_json - data["wall_time"]["elapsed_s"]) <= 1.0, (t_json, data["wall_time"])
    last = err.strip().splitlines()[-1]
    assert last.startswith("incomplete: ") and "start-up" in last, err[-800:]
    assert "Traceback" not in err


def test_synthesis_that_uses_the_budget_up_verifies_nothing(monkeypatch):
    """The deadline is checked when the synthesis ends, and a synthesis that used the budget up
    stops the main job with the phase named (it went on to a verification whose every start was
    skipped). The synthesis is made slow by a wrapper sleeping past the budget after it."""
    import workbench.pipeline as pipeline
    from workbench.errors import BudgetExhausted
    from workbench.verify.budget import wall_time_budget

    real = pipeline.synthesize_gains

    def slow(*args, **kwargs):
        out = real(*args, **kwargs)
        time.sleep(0.6)          # past the 0.5 s budget whatever the solve took
        return out

    monkeypatch.setattr(pipeline, "synthesize_gains", slow)
    called = []
    with wall_time_budget(0.5), pytest.raises(BudgetExhausted) as info:
        pipeline.synthesize_and_verify(ARM, quick=True, verify=lambda *a, **k: called.append(1))
    assert info.value.phase == "synthesis" and info.value.exit_code == EXIT_INCOMPLETE
    assert "by the synthesis" in str(info.value) and "before the verification" in str(info.value)
    assert info.value.wall_time["status"] == "wall_time" and info.value.wall_time["elapsed_s"] >= 0.5
    assert called == []                       # nothing verified


@pytest.mark.parametrize("ext", [".csv", ".npz"])
def test_simulate_cut_by_the_budget_is_incomplete(tmp_path, ext):
    """``simulate --wall-time`` whose budget ends before the horizon (1e4 s of the arm's loop, a
    0.1 s budget) was exit 0 with status ``wall_time``, as if the trajectory were a result: now
    status ``incomplete`` with the reason (where it stopped), exit 4, one ``incomplete:`` line on
    stderr, and the trajectory file written says it is incomplete."""
    import numpy as np

    out = tmp_path / f"t{ext}"
    proc = cli("simulate", ARM, "--t-end", "1e4", "--wall-time", "0.1", "--json", "-o", str(out), cwd=tmp_path)
    assert proc.returncode == EXIT_INCOMPLETE, proc.stderr[-1500:]
    data = json.loads(proc.stdout)
    assert data["status"] == "incomplete" and data["trajectory_status"] == "wall_time", data["status"]
    assert data["incomplete_reason"].startswith("wall_time: the run's budget (0.1 s) used up at t = ")
    assert "of the 10000 s horizon" in data["incomplete_reason"]
    assert proc.stderr.strip().splitlines()[-1].startswith("incomplete: wall_time"), proc.stderr[-800:]
    if ext == ".csv":
        first = out.read_text().splitlines()[0]
        assert first.startswith("# incomplete: wall_time: the run's budget"), first
        assert np.loadtxt(out, delimiter=",", skiprows=2).ndim >= 1      # still readable data
    else:
        with np.load(out) as z:
            assert str(z["note"]).startswith("incomplete: wall_time") and z["t"][-1] < 1e4


def test_simulate_within_its_budget_is_unchanged(tmp_path):
    """A run that is not cut: exit 0, its trajectory's status, no reason, the file as before."""
    out = tmp_path / "t.csv"
    proc = cli("simulate", ARM, "--wall-time", "120", "--json", "-o", str(out), cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-1500:]
    data = json.loads(proc.stdout)
    assert data["status"] == data["trajectory_status"] == "completed" and data["incomplete_reason"] is None
    assert out.read_text().splitlines()[0].startswith("t,")


def _gains_of(report):
    import numpy as np

    g = report.synthesised_gain_set
    return [np.asarray(getattr(g, k, None) if not isinstance(g, dict) else g[k], float) for k in ("L", "k")]


def test_lmi_solves_stop_at_the_budget_and_are_unchanged_without_it():
    """The synthesis's LMI solves get the time left as Clarabel's ``time_limit``: a budget shorter
    than the synthesis ends it as incomplete (phase ``synthesis``) within budget + 10 % (it ran to
    its end before: 0.45 s here, over a 0.15 s budget), and a budget that is not hit changes
    nothing (the same gains, bit for bit: a time limit that does not trigger leaves Clarabel's
    iterations as they are)."""
    import dataclasses

    import numpy as np

    import workbench.pipeline as pipeline
    from workbench.errors import BudgetExhausted
    from workbench.verify.budget import wall_time_budget

    @dataclasses.dataclass(frozen=True)
    class Done:
        synthesised_gain_set: object = None

    from workbench.models.scenario import get_scenario

    # the slowest built-in synthesis (~20 solves), given as a Scenario: the start-up before the
    # synthesis (loading a scenario by name) then takes microseconds, so a budget of a quarter
    # of the run is spent in the synthesis, not in a start-up slowed by the machine's scheduling
    sc = get_scenario("two-contact-stage-scenario")

    def run():
        return pipeline.synthesize_and_verify(sc, quick=True, verify=lambda *a, **k: Done())

    free = run()                                   # warm: imports and cvxpy's compiled programs
    t0 = time.perf_counter()
    free = run()
    t_free = time.perf_counter() - t0
    with wall_time_budget(100.0):
        kept = run()
    for a, b in zip(_gains_of(free), _gains_of(kept)):
        assert np.array_equal(a, b)
    # a quarter of the uncut run's own time, measured just now: the cut below is the time limit's,
    # not luck (the synthesis's speed depends on the machine and the plant's solve path)
    budget = t_free / 4
    assert budget > 0.005, t_free                 # long enough that the limit, not the clock's grain, decides
    t0 = time.perf_counter()
    with wall_time_budget(budget), pytest.raises(BudgetExhausted) as info:
        run()
    took = time.perf_counter() - t0
    assert info.value.phase == "synthesis" and "by the synthesis" in str(info.value), str(info.value)
    # budget + 10 %, plus 50 ms for the loaded 2-core CI machine's scheduling of the one solve that
    # ends at the limit (its unpacking by cvxpy after Clarabel stops)
    assert took <= 1.10 * budget + 0.05, took


def test_p_contact_verification_cut_by_the_budget_does_not_pass():
    """The p-contact verification had no reason for skipped starts: a search cut by the budget
    could end in ``pass``."""
    from workbench.pipeline import run_verification
    from workbench.verify.budget import wall_time_budget

    with wall_time_budget(0.05):
        report = run_verification("two-contact-stage-scenario", quick=True)
    assert report.verdict == "fail"
    assert any(r.startswith("search incomplete: ") for r in report.reasons), report.reasons
