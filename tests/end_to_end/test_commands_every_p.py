"""The commands beyond simulate/orbits/verify on the two-contact stage (S5, p = 2): ``sweep``
rows, ``tune`` on a p-contact loop, the verdict's horizon extension of a still-converging
p-contact trajectory, the LuGre plant with one bristle state per contact, and ``chart``'s
p-contact boundary (search-bisection) against the simulated verdict. The API basics
(``closed_loop``, ``simulate``, ``find_cycles``, ``bifurcate``) are in test_api_every_p.py."""
from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.pipeline import analyse_loop, equilibria_of, find_cycles, trajectory_verdict
from workbench.sweep import sweep

STAGE = "two-contact-stage-scenario"


def test_sweep_rows_of_the_two_contact_stage():
    """comp_scale = 0.9 rests (pass), 1.3 is the stick-slip cycle of tests/verify/simulation/test_multi.py (e) (fail).
    The simulate task's amplitude is the one of the attracting cycle the trajectories reach, so
    it agrees with the shooting solution of ``find_cycles`` at 1.3 (both converged far below
    1e-4 relative: the simulation to rtol 1e-10 over 20 s ≫ the cycle's 2.5 s period, shooting
    to 1e-8); the ss_error_bound is the verdict's p-contact equilibrium box."""
    res = sweep(STAGE, grid={"comp_scale": (0.9, 1.3, 2)}, task="simulate", scheduler="serial",
                progress=False, quick=True)
    rows = res.table.to_pylist()
    assert [r["verdict"] for r in rows] == ["pass", "fail"] and not any(r["error"] for r in rows)
    loop = wb.closed_loop(wb.get_scenario(STAGE).resolve({"comp_scale": 0.9}))
    assert rows[0]["ss_error_bound"] == pytest.approx(equilibria_of(loop)[1], rel=1e-12)
    orbit = find_cycles(STAGE, {"comp_scale": 1.3}, quick=True)
    assert rows[1]["n_cycles"] >= 1 and orbit["n_cycles"] >= 1
    assert rows[1]["max_amplitude"] == pytest.approx(orbit["cycles"][0]["amplitude"], rel=1e-4)
    assert rows[1]["period"] == pytest.approx(orbit["cycles"][0]["period"], rel=1e-4)


def test_sweep_orbits_task_of_the_two_contact_stage():
    res = sweep(STAGE, grid={"comp_scale": (0.9, 1.3, 2)}, task="orbits", scheduler="serial",
                progress=False, quick=True)
    rows = res.table.to_pylist()
    assert [r["verdict"] for r in rows] == ["pass", "fail"]
    assert rows[0]["n_cycles"] == 0 and rows[1]["n_cycles"] >= 1


def test_horizon_extension_of_a_still_converging_two_contact_trajectory():
    """Over 0.5 s the stage (comp_scale 0.9) is still moving; the verdict re-simulates it over the
    horizon the loop's decay rate asks for (≤ the cap 8 × 0.5 s) and it rests there. The
    extended trajectory is the one a direct simulation over that horizon gives (same kernel,
    same arguments: bit-identical)."""
    short = analyse_loop(STAGE, {"comp_scale": 0.9}, horizon=0.5)
    z0 = wb.initial_state(short.resolved)
    first = wb.simulate(short.loop, z0, 0.5)
    at_half = trajectory_verdict(short.loop, first, short.bound, horizon=0.5)   # still moving at 0.5 s
    assert not at_half.passed and not at_half.entry["at_rest"]
    tv = short.trajectories[0]
    ext = tv.entry["horizon_extension"]
    assert tv.passed and ext["from_s"] == 0.5 and 0.5 < ext["to_s"] <= ext["cap_s"] == 4.0
    assert tv.entry["t_end"] == ext["to_s"] and tv.entry["at_rest"]
    direct = wb.simulate(short.loop, z0, ext["to_s"])
    assert np.array_equal(direct.final_state, tv.trajectory.final_state)
    assert len(tv.oscillations) == 2 and len(tv.final_outputs) == 2   # still the p-contact verdict
    # over the scenario's own horizon nothing is extended
    full = analyse_loop(STAGE, {"comp_scale": 0.9})
    assert all("horizon_extension" not in t.entry and t.passed for t in full.trajectories)


@pytest.mark.slow
def test_tune_proposes_a_cycle_free_value_on_the_two_contact_stage():
    """No cycle for comp_scale in [0.8, 1.0] (searches at 3 values, then the check at the
    proposal); the proposal minimises the p-contact equilibrium box's bound, which decreases
    with comp_scale here, so it is the upper end less the margin 0.05 × 0.2; its bound is the
    one the verdict computes there."""
    result, diagram, linear = wb.tune_parameter(STAGE, "comp_scale", 0.8, 1.0, quick=True)
    assert linear == [(0.8, 1.0)] and result.no_cycle_intervals == [(0.8, 1.0)]
    assert result.proposed == pytest.approx(0.99, abs=1e-9)
    loop = wb.closed_loop(wb.get_scenario(STAGE).resolve({"comp_scale": result.proposed}))
    assert result.bound_at_proposed == pytest.approx(equilibria_of(loop)[1], rel=1e-12)
    assert result.verified["n_cycles"] == 0 and result.verified["contacts"] == 2
    assert any("2 friction contacts" in n for n in diagram.notes)


def test_lugre_on_the_two_contact_stage_approaches_the_static_law_with_stiff_bristles():
    """One bristle state per contact, σ0 = 1e4 and 1e5 × Fs of contact 1 (the same σ0 for
    both contacts, σ1 critically damped per contact). Over the first second the two positions
    approach the exact static-law trajectory as the bristles stiffen (as for one contact in
    tests/verify/simulation/test_lugre.py, ∝ σ0^(−1/2)); measured max |Δx| = 3.8e-3 and
    9.3e-4 m, asserted: a drop by ≥ 2.5× per decade and ≤ 1.5e-3 m with the stiffer bristles (1.6× the measured value)."""
    from workbench.verify.simulation.lugre import simulate_lugre

    res = wb.get_scenario(STAGE).resolve({"comp_scale": 0.9})
    z0, loop = wb.initial_state(res), wb.closed_loop(res)
    tt = np.linspace(0.0, 1.0, 801)
    xs = wb.simulate(loop, z0, 1.0).at(tt)[:, :2]
    dev = []
    for s0 in (1e4 * 1.5, 1e5 * 1.5):
        tr = simulate_lugre(res, z0, 1.0, sigma0=s0)
        assert tr.completed and tr.stats["contacts"] == 2 and tr.regularisation["sigma0"] == [s0, s0]
        assert tr.stats["bristle"].shape == (len(tr.t), 2)
        assert all(getattr(e, "contact", None) in (0, 1) for e in tr.events) and tr.events
        dev.append(float(np.max(np.abs(tr.at(tt)[:, :2] - xs))))
    assert dev[1] < dev[0] / 2.5 and dev[1] <= 1.5e-3, dev
    with pytest.raises(ValueError, match="bristle0: expected one value or 2"):
        simulate_lugre(res, z0, 0.1, bristle0=[0.0, 0.0, 0.0])


def test_chart_of_the_two_contact_stage_agrees_with_the_simulated_verdict(tmp_path):
    """The p-contact chart (method search-bisection) in (comp_scale, k): at k = 150 and 250 N/m
    the search says none at comp_scale 0.9 and cycles at 1.2; two bisections leave the bracket
    [0.975, 1.05] (a quarter of the grid step 0.3). Independent check on either side, 0.03 outside
    the bracket: the verdict of the scenario's own two trajectories (exact p-contact simulation
    over 20 s, rest or not; no limit-cycle search) passes below and fails above, as the chart says."""
    import json

    from workbench.chart import design_chart, plot_chart

    chart = design_chart(STAGE, ("comp_scale", "k"), (0.9, 150.0), (1.2, 250.0), quick=True,
                         grid=(2, 2), bisections=2, n_search=4)
    assert chart.method == "search-bisection" and chart.status == "traced" and not chart.incomplete
    assert chart.units == ("comp_scale [1]", "k [N/m]")
    crossings = chart.scan.crossings
    assert [c[0] for c in crossings] == [150.0, 250.0] and all(c[3] == 1 for c in crossings)
    for y, a, b, _ in crossings:
        assert (a, b) == pytest.approx((0.975, 1.05), abs=1e-12)   # grid 0.9/1.2, midpoints 1.05, 0.975
        for x, cycles in ((a - 0.03, False), (b + 0.03, True)):
            an = analyse_loop(STAGE, {"comp_scale": x, "k": y})
            assert all(tv.passed for tv in an.trajectories) is (not cycles), (x, y)
            assert float(chart.side(x, y)) == (1.0 if cycles else -1.0)
    d = json.loads(json.dumps(chart.to_dict()))
    assert d["method"] == "search-bisection" and d["status"] == "traced" and d["search"]["contacts"] == 2
    assert len(d["boundary"]["crossings"]) == 2 and d["boundary"]["settings"]["grid"] == [2, 2]
    assert len(d["boundary"]["points"]) == 8 and d["axis_labels"] == ["comp_scale [1]", "k [N/m]"]
    # the overlay of a p-contact grid sweep (task simulate: the same trajectory verdict, no
    # search) at comp_scale 0.9, 1.05, 1.2: no cell on the wrong side of the boundary
    from workbench.chart import compare_with_sweep

    path = tmp_path / "stage.parquet"
    sweep(STAGE, grid={"comp_scale": (0.9, 1.2, 3), "k": (150.0, 250.0, 2)}, task="simulate",
          scheduler="serial", output=path, progress=False, quick=True)
    cmp = compare_with_sweep(chart, str(path))
    assert cmp["n_cells"] == 6 and cmp["n_differ"] == 0, cmp["differ"]
    assert cmp["cells"]["verdict"].count("fail") == 4
    png = tmp_path / "chart.png"
    plot_chart(chart, png)
    assert png.stat().st_size > 0


def test_chart_of_the_two_contact_stage_cut_by_the_budget_is_incomplete():
    """A budget far below one search's time: the chart is incomplete (the CLI's exit 4) and
    says what was left unsearched, instead of reporting 'no boundary'."""
    from workbench.chart import design_chart
    from workbench.verify.budget import wall_time_budget

    with wall_time_budget(0.5):
        chart = design_chart(STAGE, ("comp_scale", "k"), (0.9, 150.0), (1.2, 250.0), quick=True, grid=(3, 2))
    assert chart.incomplete and chart.status == "incomplete"
    assert chart.reason().startswith("chart incomplete: ") and "no boundary" not in chart.reason()
    assert any("comp_scale" in r for r in chart.incomplete_reasons)


def test_chart_options_of_the_p_contact_scan_are_checked():
    from workbench.chart import design_chart
    from workbench.errors import InputError

    with pytest.raises(InputError, match=r"--grid: expected two integers in \[2, 101\]"):
        design_chart(STAGE, ("comp_scale", "k"), (0.9, 150.0), (1.2, 250.0), quick=True, grid=(1, 2))
    with pytest.raises(InputError, match="options of the p-contact chart"):
        design_chart("thesis-6.5-rotating-arm", ("comp_scale", "n1"), (0.9, -9.0), (1.2, -7.0), grid=(3, 3))


def _regularised_lugre_reference(loop, z0, t_end, sigma0, sigma1, eps):
    """The same LuGre closed loop written out independently and integrated by scipy Radau with
    the compensation's sign regularised on |w| < eps (F̂ⱼ = s·ĝⱼ(|wⱼ|)·sign(wⱼ)·min(1, |wⱼ|/eps)):
    as eps → 0 it tends to the Filippov solution (crossings and the slide on w = 0 with the
    equivalent value), at first order in eps. Curves: the stage's exponential Stribeck laws
    (models/library two_contact_stage: Fc, Fs, vs, δ = 1, 1.5, 0.01, 2 and 0.5, 0.7, 0.02, 1)."""
    from scipy.integrate import solve_ivp

    curves = [(1.0, 1.5, 0.01, 2.0), (0.5, 0.7, 0.02, 1.0)]

    def g(i, v):
        Fc, Fs, vs, de = curves[i]
        return Fc + (Fs - Fc) * np.exp(-(abs(v) / vs) ** de)

    A, B, C, D, G, s, nz = loop.A, loop.B, loop.C, loop.D, loop.G, loop.comp_scale, loop.nz

    def f(t, Y):
        z, zeta = Y[:nz], Y[nz:]
        v = C @ z
        zd = np.array([v[i] - sigma0 * abs(v[i]) * zeta[i] / g(i, v[i]) for i in range(2)])
        w = G @ z
        u = np.array([s * g(j, w[j]) * np.sign(w[j]) * min(1.0, abs(w[j]) / eps) for j in range(2)])
        return np.r_[A @ z - B @ (sigma0 * zeta + sigma1 * zd) + D @ u, zd]

    sol = solve_ivp(f, (0.0, t_end), np.r_[z0, 0.0, 0.0], method="Radau", rtol=1e-9, atol=1e-12,
                    dense_output=True)
    assert sol.status == 0
    return sol.sol


@pytest.mark.parametrize("entry", [(7, 0, 0.5), (6, 1, 0.3)], ids=["row2-on-row1", "row1-on-row2"])
def test_lugre_with_coupled_compensation_rows_matches_an_independent_integration(entry):
    """The stage (comp_scale 0.9) with one compensation fed into the other contact's observer
    velocity too (D[7, 0] = 0.5: row 2's rate depends on row 1's estimate, G·D[1, 0] = 0.5; or
    D[6, 1] = 0.3: G·D[0, 1] = 0.3), σ0 = 1e3, σ1 = 50 for both contacts, 1.5 s: both rows cross
    and row 2 slides on w₂ = 0 (its equivalent value then includes the coupling). Against the
    regularised reference above, the first four states deviate ∝ eps: measured max 5.6e-6 and
    5.6e-7 (eps 1e-5, 1e-6) for the first case, 5.1e-6, 5.1e-7 for the second; asserted: a drop
    ≥ 5× per decade and ≤ 1.5e-6 at eps 1e-6 (≈ 2.7× measured). The coupling matters: the
    uncoupled loop's trajectory is farther than 20× that bound from the coupled one."""
    import dataclasses

    from workbench.verify.simulation.lugre import simulate_lugre

    res = wb.get_scenario(STAGE).resolve({"comp_scale": 0.9})
    loop0, z0 = wb.closed_loop(res), wb.initial_state(res)
    D = loop0.D.copy()
    D[entry[0], entry[1]] = entry[2]
    loop = dataclasses.replace(loop0, D=D)
    GD = loop.G @ loop.D
    assert GD[1 - entry[1], entry[1]] != 0.0          # coupled: G·D not diagonal
    t_end, s0, s1 = 1.5, 1e3, 50.0
    tr = simulate_lugre(loop, z0, t_end, sigma0=s0, sigma1=s1, rtol=1e-10, atol=1e-12)
    assert tr.completed
    kinds = [(e.kind.name, e.contact) for e in tr.events]
    assert ("COMP_SLIDE", 1) in kinds and ("COMP_CROSSING", 0) in kinds
    tt = np.linspace(0.0, t_end, 301)
    dev = [float(np.max(np.abs(_regularised_lugre_reference(loop, z0, t_end, s0, s1, eps)(tt)[:4].T
                                - tr.at(tt)[:, :4]))) for eps in (1e-5, 1e-6)]
    assert dev[1] < dev[0] / 5 and dev[1] <= 1.5e-6, dev
    plain = simulate_lugre(loop0, z0, t_end, sigma0=s0, sigma1=s1, rtol=1e-10, atol=1e-12)
    assert float(np.max(np.abs(plain.at(tt)[:, :4] - tr.at(tt)[:, :4]))) > 20 * 1.5e-6


@pytest.mark.parametrize("structure", ["S4", "S6"])
def test_one_dof_structures_on_the_two_contact_stage_are_refused_in_one_line(structure):
    """S6's merged loop (F̂ at the true velocity, [7.9]) and S4's reduced observer are 1-DOF
    structures: the stage (n = 4, p = 2) is refused when the scenario is read, one line naming the
    structure, before any command runs."""
    import tomllib

    from workbench.errors import ScenarioError
    from workbench.models.paths import builtin_scenario_paths
    from workbench.models.scenario import parse_scenario

    doc = tomllib.loads(builtin_scenario_paths()[STAGE].read_text())
    doc["structure"] = structure
    with pytest.raises(ScenarioError, match=rf"^structure: {structure} needs a 1-DOF plant") as exc:
        parse_scenario(doc)
    assert "\n" not in str(exc.value) and "two-contact-stage" in str(exc.value)
