"""The bifurcation figure: axes with units (from the plant's state names), one colour per
branch named in the legend, the legend outside the axes (it never covers data)."""
from __future__ import annotations

import matplotlib
import numpy as np

matplotlib.use("Agg")

from workbench.plots import plot_diagram                     # noqa: E402
from workbench.verify.orbits.bifurcation import (BifurcationDiagram, BifurcationPoint, Branch,  # noqa: E402
                                                 BranchPoint)


def _point(p: float, amp: float, stable: bool) -> BranchPoint:
    z = np.array([amp, 0.0])
    return BranchPoint(param=p, period=2.0 + p, point=z, multipliers=np.array([0.5, 0.0]), stable=stable,
                       max_abs=np.abs(z), min_state=-z, max_state=z, stick_phases=2, symmetric=True)


def _diagram() -> BifurcationDiagram:
    # two branches meeting in a fold: the stable one (large cycles) and the unstable one
    ps = np.linspace(1.0, 2.0, 6)
    stable = Branch(0, "symmetric", [_point(p, 0.02 + 0.01 * p, True) for p in ps])
    unstable = Branch(1, "asymmetric", [_point(p, 0.02 - 0.005 * p, False) for p in ps])
    fold = BifurcationPoint("fold", 1.0, 0, period=3.0, amplitude=0.03)
    return BifurcationDiagram("Fc", (1.0, 2.0), [stable, unstable], [fold])


def test_axes_have_units_and_branches_distinct_colours_outside_legend(tmp_path) -> None:
    fig = plot_diagram(_diagram(), tmp_path / "b.png", state_names=("position [m]", "velocity [m/s]"))
    ax = fig.axes[0]
    assert ax.get_ylabel() == "max position [m]"
    assert ax.get_xlabel() == "Fc (units of the model)"     # a design parameter has no declared unit
    assert (tmp_path / "b.png").stat().st_size > 0
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
    colours = {matplotlib.colors.to_hex(ln.get_color()) for ln in lines}
    assert len(colours) == 2                                 # one per branch, distinct
    fold_colour = matplotlib.colors.to_hex("tab:red")
    assert fold_colour not in colours                        # not the fold marker's colour
    leg = ax.get_legend()
    texts = [t.get_text() for t in leg.get_texts()]
    assert "branch 0 (symmetric)" in texts and "branch 1 (asymmetric)" in texts and "fold" in texts
    legend_colours = {matplotlib.colors.to_hex(h.get_color()) for h in leg.legend_handles[:2]}
    assert legend_colours == colours
    fig.canvas.draw()
    assert leg.get_window_extent().x0 >= ax.get_window_extent().x1 - 1e-6   # beside the axes


def test_period_and_unitless_state_labels(tmp_path) -> None:
    ax = plot_diagram(_diagram(), y="period").axes[0]
    assert ax.get_ylabel() == "period T [s]"
    ax = plot_diagram(_diagram(), state_names=("x", "v")).axes[0]
    assert ax.get_ylabel() == "max x (units of the model)"
    ax = plot_diagram(_diagram(), y="amplitude", state_names=("angle [rad]",)).axes[0]
    assert ax.get_ylabel() == "max |angle| [rad]"
