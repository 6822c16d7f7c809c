"""Figures speak the plant's units: labels from the state names (a linear axis in m, m/s and N;
a joint in rad, rad/s and N·m), a u(t) panel, legends outside the data, the dashed s·F̂ line on
top of F."""
from __future__ import annotations

import pathlib

import numpy as np
import pytest

from workbench import plots
from workbench.models.scenario import get_scenario, load_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.simulator import simulate

ROOT = pathlib.Path(__file__).resolve().parents[2]
#: hand-picked S5 gains for the axis (any Hurwitz design will do for the labels and u(t))
AXIS_GAINS = {"L": [[26.0], [452.0]], "k": [[22.5]]}


@pytest.fixture()
def figures(monkeypatch: pytest.MonkeyPatch) -> list:
    """The figures the plot functions save (kept open for inspection)."""
    kept = []

    def keep(fig, path):
        fig.canvas.draw()
        kept.append(fig)
        return pathlib.Path(path)

    monkeypatch.setattr(plots.style, "save", keep)
    return kept


def _run(res, t_end: float = 1.0):
    loop = closed_loop(res)
    return loop, simulate(loop, initial_state(res), t_end)


def _axis():
    res = load_scenario(ROOT / "examples" / "s5-linear-axis.toml").resolve(gains=AXIS_GAINS)
    return res, *_run(res)


def test_linear_axis_is_labelled_in_metres_and_newtons(figures, tmp_path) -> None:
    res, loop, tr = _axis()
    plots.plot_time_response(loop, [tr], tmp_path / "t.png", plant=res.plant, bound=0.001)
    plots.plot_phase_portrait(loop, [tr], tmp_path / "p.png")
    time_fig, phase_fig = figures
    labels = [a.get_ylabel() for a in time_fig.axes]
    assert labels == ["position [m]", "contact velocity v [m/s]", "force [N]", "control input u [N]"]
    assert time_fig.axes[-1].get_xlabel() == "time [s]"
    assert (phase_fig.axes[0].get_xlabel(), phase_fig.axes[0].get_ylabel()) == \
        ("position [m]", "contact velocity v [m/s]")
    assert not any("rad" in s for f in figures for a in f.axes for s in (a.get_xlabel(), a.get_ylabel()))


def test_rotary_joint_is_labelled_in_radians_and_newton_metres(figures, tmp_path) -> None:
    res = get_scenario("thesis-6.5-rotating-arm").resolve()
    loop, tr = _run(res)
    plots.plot_time_response(loop, [tr], tmp_path / "t.png", plant=res.plant)
    assert [a.get_ylabel() for a in figures[0].axes] == \
        ["angle [rad]", "contact velocity v [rad/s]", "force [N·m]", "control input u [N·m]"]


def test_legends_sit_outside_the_data_and_the_compensation_is_drawn_on_top(figures, tmp_path) -> None:
    res, loop, tr = _axis()
    plots.plot_time_response(loop, [tr, tr], tmp_path / "t.png", plant=res.plant)
    fig = figures[0]
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        assert leg.get_window_extent().x0 >= ax.get_window_extent().x1 - 1e-6, ax.get_ylabel()
    force_ax = fig.axes[2]
    z = {ln.get_label(): ln.get_zorder() for ln in force_ax.get_lines()}
    assert z["compensation s·F̂"] > z["friction F"]
    assert fig.axes[2].get_lines()[1].get_linestyle() == "--"
    # a single run needs no "run 1" legend
    figures.clear()
    plots.plot_time_response(loop, [tr], tmp_path / "t1.png", plant=res.plant)
    assert figures[0].axes[0].get_legend() is None


def test_control_input_is_the_s5_law(tmp_path) -> None:
    """u(t) recovered from the loop's plant rows equals u = N x̂ + s·F̂ [6.10], evaluated
    independently from the stored observer state and the plotted compensation."""
    res, loop, tr = _axis()
    u = plots.control_along(loop, tr, res.plant)
    z = np.asarray(tr.z)
    _, comp = plots.forces_along(loop, tr)
    N = np.asarray(res.gains["N"], dtype=float).ravel()
    u_ref = z[:, 2:] @ N + comp
    # both are sums of the same doubles in a different order: agreement to rounding of |u|
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-9 * max(1.0, float(np.max(np.abs(u_ref)))))
