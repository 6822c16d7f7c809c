"""House plot style, used by the CLI, the verification plots and the notebooks.

Conventions (thesis style): stable branches solid, unstable dashed; bifurcation points marked
by type; axis labels carry units; equilibrium sets shaded. Uses the non-interactive Agg backend
unless a backend was already chosen (notebooks keep theirs).
"""
from __future__ import annotations

import os
import pathlib
from typing import Any

import matplotlib

if "MPLBACKEND" not in os.environ and matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
    try:
        matplotlib.use("Agg")
    except Exception:  # pragma: no cover - backend already fixed by the host
        pass

import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["STABLE", "UNSTABLE", "BIFURCATION_MARKERS", "COLORS", "apply", "new_figure", "save", "shade_interval"]

STABLE: dict[str, Any] = {"linestyle": "-", "linewidth": 1.6}
UNSTABLE: dict[str, Any] = {"linestyle": "--", "linewidth": 1.2}
#: Marker per bifurcation type (SPEC §5).
BIFURCATION_MARKERS: dict[str, dict[str, Any]] = {
    "fold": {"marker": "o", "color": "tab:red"},
    "period_doubling": {"marker": "s", "color": "tab:purple"},
    "neimark_sacker": {"marker": "D", "color": "tab:green"},
    "symmetry_breaking": {"marker": "^", "color": "tab:orange"},
    "discontinuous": {"marker": "*", "color": "tab:brown"},
}
COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray"]


def apply() -> None:
    """Set the house rcParams (idempotent)."""
    plt.rcParams.update({
        "figure.dpi": 110, "savefig.dpi": 130, "axes.grid": True, "grid.alpha": 0.3,
        "axes.spines.top": False, "axes.spines.right": False, "font.size": 10,
        "legend.frameon": False, "axes.prop_cycle": matplotlib.cycler(color=COLORS),
    })


def new_figure(rows: int = 1, cols: int = 1, *, width: float = 7.0, height: float | None = None,
               sharex: bool = False) -> tuple[Any, Any]:
    """A figure with the house style; returns ``(fig, axes)``."""
    apply()
    height = height if height is not None else 2.4 * rows + 0.6
    return plt.subplots(rows, cols, figsize=(width, height), sharex=sharex, squeeze=False)


def shade_interval(ax: Any, lo: float, hi: float, *, axis: str = "y", label: str | None = "equilibrium set") -> None:
    """Shade an interval (e.g. the equilibrium set / steady-state error bound)."""
    if axis == "y":
        ax.axhspan(lo, hi, color="tab:gray", alpha=0.2, label=label)
    else:
        ax.axvspan(lo, hi, color="tab:gray", alpha=0.2, label=label)


def save(fig: Any, path: str | os.PathLike[str]) -> pathlib.Path:
    """Save atomically (temp file + rename) and close the figure."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    try:
        fig.savefig(tmp, bbox_inches="tight")
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    finally:
        plt.close(fig)
    return path
