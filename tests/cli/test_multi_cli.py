"""The main job on a plant with two friction contacts from the CLI."""
from __future__ import annotations

import json
import pathlib

from tests.cli.test_cli import run


def test_two_contact_stage_main_job_passes_with_simulations_search_and_bound(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "out"
    proc = run("synthesize-and-verify", "two-contact-stage-scenario", "-o", str(out), "--json")
    assert proc.returncode == 0, proc.stderr + proc.stdout[-2000:]
    rep = json.loads(proc.stdout)
    assert rep["verdict"] == "pass" and rep["reasons"] == []
    assert rep["structure"] == "S5" and rep["checks"]["contacts"] == 2
    # the certificate of the synthesised (L, k), re-checked with the diagonal multiplier
    assert rep["certificate"]["passed"] is True and len(rep["synthesis"]["lambda"]) == 2
    # guide 1 is actuated, guide 2 is not: the outputs rest in the equilibrium box
    assert rep["checks"]["actuated_contacts"] == [True, False]
    bound = rep["steady_state_error_bound"]
    assert 0 < bound < 0.1 and rep["equilibrium_set"]["patterns_total"] == 9
    assert len(rep["trajectories"]) == 2
    for tr in rep["trajectories"]:
        assert tr["status"] == "completed" and tr["at_rest"] and tr["within_bound"]
        assert min(tr["events_per_contact"]) >= 1      # both contacts switch
    assert rep["search"]["n_initial"] >= 8 and rep["cycles"] == []
    assert "2 contacts" in rep["search"]["integration"]["method"]
    for name in ("gains.json", "report.json", "time_response.png", "phase_portrait.png"):
        assert (out / name).stat().st_size > 0
    # the stored gain set verifies with the same verdict
    proc = run("verify", "two-contact-stage-scenario", "--gains", str(out / "gains.json"), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["verdict"] == "pass"


def test_overcompensated_stage_fails_with_a_limit_cycle() -> None:
    # comp_scale = 1.3: the stick-slip cycle of tests/verify/simulation/test_multi.py; exit code 1
    proc = run("verify", "two-contact-stage-scenario", "--param", "comp_scale=1.3", "--json")
    assert proc.returncode == 1, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["verdict"] == "fail"
    assert any("oscillating" in r or "limit cycle" in r for r in rep["reasons"])


def test_describe_prints_every_contact_and_the_closed_loop() -> None:
    proc = run("describe", "two-contact-stage-scenario")
    assert proc.returncode == 0, proc.stderr
    assert "contact 1" in proc.stdout and "contact 2" in proc.stdout and "λ2 = -10.0000" in proc.stdout
    assert "closed loop (p = 2 contacts" in proc.stdout
    from workbench.cli import describe_data   # the same data as `describe --json`, in-process

    data = describe_data("two-contact-stage-scenario")
    assert data["closed_loop"]["p"] == 2 and len(data["plant"]["sector_bounds"]) == 2


def test_simulate_two_contact_stage_per_contact_fields_and_plot(tmp_path: pathlib.Path) -> None:
    # exact run: the JSON has per-contact lists where one contact has scalars, the same numbers
    # as the p-contact simulator called in-process; the time response is plotted per contact
    plot = tmp_path / "tr.png"
    proc = run("simulate", "two-contact-stage-scenario", "--t-end", "3", "--plot", str(plot), "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["contacts"] == 2 and data["method"] == "exact" and data["status"] == "completed"
    from workbench.models.scenario import get_scenario
    from workbench.report import SIM_ATOL, SIM_RTOL
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.assemble_multi import scenario_loop
    from workbench.verify.simulation.multi import simulate_multi

    r = get_scenario("two-contact-stage-scenario").resolve()
    loop = scenario_loop(r)
    ref = simulate_multi(loop, initial_state(r), 3.0, rtol=SIM_RTOL, atol=SIM_ATOL)
    assert data["final_state"] == [float(x) for x in ref.final_state]   # same run, same floats
    assert data["steady_state_error"] == data["final_outputs"] == [float(x) for x in loop.output_rows @ ref.final_state]
    assert data["events_per_contact"] == [sum(1 for e in ref.events if e.contact == j) for j in (0, 1)]
    assert min(data["events_per_contact"]) >= 1
    assert len(data["oscillating_per_contact"]) == 2 and data["oscillating"] is False
    assert plot.stat().st_size > 0


def test_simulate_two_contact_stage_sampled_arctan_and_lugre() -> None:
    proc = run("simulate", "two-contact-stage-scenario", "--method", "sampled", "--t-end", "0.5", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["method"] == "sampled" and data["regularisation"]["sample_rate_hz"] == 5000.0
    assert "2 contacts" in data["regularisation"]["friction"]
    assert len(data["steady_state_error"]) == 2
    # the arctan law per contact (a smooth ODE: no events)
    proc = run("simulate", "two-contact-stage-scenario", "--method", "arctan", "--t-end", "0.5", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["method"] == "arctan" and "per contact" in data["regularisation"]["name"]
    assert len(data["steady_state_error"]) == 2
    # the LuGre plant: one bristle state per contact
    proc = run("simulate", "two-contact-stage-scenario", "--method", "lugre", "--t-end", "0.2", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["method"] == "lugre" and len(data["regularisation"]["sigma0"]) == 2
    assert len(data["steady_state_error"]) == 2


def test_orbits_two_contact_stage_finds_the_overcompensated_cycle_with_trivial_multiplier() -> None:
    # comp_scale = 1.3: the stick-slip cycle of tests/verify/simulation/test_multi.py (test (e)); the CLI
    # search refines it by shooting with the saltation monodromy of both contacts: the trivial
    # Floquet multiplier is 1 (the flow direction) to the shooting tolerance 1e-8
    proc = run("orbits", "two-contact-stage-scenario", "--param", "comp_scale=1.3", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["contacts"] == 2 and data["n_cycles"] >= 1
    for c in data["cycles"]:
        assert c["period"] > 0 and c["stick_phases"] >= 2
        assert c["trivial_error"] < 1e-8
        assert min(abs(complex(*m) - 1.0) for m in c["floquet"]) < 1e-8
    # the certified design (comp_scale = 1): no cycle in this search, every start at rest
    proc = run("orbits", "two-contact-stage-scenario", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["n_cycles"] == 0 and data["outcomes"]["rest"] == data["searched"]["n_initial"] + data["searched"]["extra_initial"]


def test_chart_and_sweep_of_the_two_contact_stage(tmp_path) -> None:
    # chart: the p-contact scan (search-bisection), cut by a short budget: exit 4, the JSON
    # written and saying so; a bad --grid: one line, exit 2; sweep: rows for p contacts (exit 0)
    proc = run("chart", "two-contact-stage-scenario", "--params", "comp_scale,k", "--from", "0.9,150",
               "--to", "1.2,250", "--grid", "3,2", "--wall-time", "2", "-o", str(tmp_path / "c.json"), "--json")
    assert proc.returncode == 4, proc.stderr[-800:]
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["method"] == "search-bisection" and data["status"] == "incomplete" and data["wall_time"]["budget_s"] == 2.0
    proc = run("chart", "two-contact-stage-scenario", "--params", "comp_scale,k", "--from", "0.9,150",
               "--to", "1.2,250", "--grid", "3")
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0 and "--grid" in proc.stderr
    out = tmp_path / "stage.parquet"
    proc = run("sweep", "two-contact-stage-scenario", "--grid", "comp_scale=0.9:1.0:2", "--task", "simulate",
               "--scheduler", "serial", "-o", str(out), "-q")
    assert proc.returncode == 0, proc.stderr
    import pyarrow.parquet as pq

    rows = pq.read_table(out).to_pylist()
    assert [r["verdict"] for r in rows] == ["pass", "pass"] and not any(r["error"] for r in rows)
