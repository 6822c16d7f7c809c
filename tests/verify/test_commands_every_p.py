"""The commands beyond simulate/orbits/verify on the two-contact stage (S5, p = 2): ``sweep``
rows, ``tune`` on a p-contact loop, the verdict's horizon extension of a still-converging
p-contact trajectory, and the LuGre plant with one bristle state per contact. The API basics
(``closed_loop``, ``simulate``, ``find_cycles``, ``bifurcate``) are in test_api_every_p.py."""
from __future__ import annotations

import numpy as np
import pytest

import workbench as wb
from workbench.pipeline import analyse_loop, equilibria_of, find_cycles, trajectory_verdict
from workbench.sweep import sweep

STAGE = "two-contact-stage-scenario"


def test_sweep_rows_of_the_two_contact_stage():
    """comp_scale = 0.9 rests (pass), 1.3 is the stick-slip cycle of test_multi.py (e) (fail).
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
    test_lugre.py, ∝ σ0^(−1/2)); measured max |Δx| = 3.8e-3 and 9.3e-4 m, asserted: a drop by
    ≥ 2.5× per decade and ≤ 1.5e-3 m with the stiffer bristles (1.6× the measured value)."""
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


def test_chart_refuses_the_two_contact_stage_naming_why():
    """The fold curve is the hybrid BVP of one contact's modes: a p-contact scenario is refused
    up front with one line naming its p and the route that covers it (sweep + map)."""
    from workbench.chart import design_chart
    from workbench.errors import InputError

    with pytest.raises(InputError, match=r"has 2 friction contacts; the chart's fold curve .* sweep --grid") as exc:
        design_chart(STAGE, ("comp_scale", "m1"), (0.5, 0.5), (1.5, 1.5), quick=True)
    assert "\n" not in str(exc.value)
