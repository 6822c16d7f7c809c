"""Figures people look at: time responses and phase portraits of verified loops (house style).

The friction force along a trajectory is recovered from the stored vector field: with
ż = A z − b F + d s F̂ and v = c·z, ``F = (c·(A z + d s F̂) − c·ż)/(c·b)`` — this is exact in
every mode (slip, stick with the equivalent force, sliding), so the plot shows what the
simulator applied, not a re-evaluation of the law.
"""
from __future__ import annotations

import pathlib
import re
from typing import Any, Sequence

import numpy as np

from workbench import style

__all__ = ["forces_along", "plot_time_response", "plot_phase_portrait", "unit_forces_along",
           "plot_contacts", "axis_labels", "control_along", "plot_diagram"]

#: Force unit of a velocity unit (a linear axis in N, a joint in N·m).
_FORCE_UNITS = {"m/s": "N", "mm/s": "N", "µm/s": "N", "um/s": "N", "rad/s": "N·m", "deg/s": "N·m",
                "°/s": "N·m", "rev/s": "N·m", "rpm": "N·m"}


def _unit(name: str) -> str | None:
    """The unit in brackets at the end of a state name (``"velocity [m/s]"`` → ``"m/s"``)."""
    m = re.search(r"\[([^\[\]]+)\]\s*$", str(name))
    return m.group(1).strip() if m else None


def _strip_unit(name: str) -> str:
    return re.sub(r"\s*\[[^\[\]]+\]\s*$", "", str(name))


def _row_name(names: Sequence[str], row: Any) -> str | None:
    """The state name a row selects (one non-zero entry equal to 1), else None."""
    row = np.asarray(row, dtype=float).ravel()
    nz = np.flatnonzero(row)
    if len(nz) == 1 and row[nz[0]] == 1.0 and nz[0] < len(names):
        return str(names[nz[0]])
    return None


def axis_labels(loop: Any) -> dict[str, str]:
    """Axis labels with units from the loop's state names (the plant's ``states``).

    ``position``: the name of the measured position state; ``velocity``: the contact velocity v
    with the unit of the velocity state it reads; ``force`` and ``input``: in the force unit of
    that velocity (m/s → N, rad/s → N·m). A name without a ``[unit]`` gives the label
    "(units of the model)".

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> loop = SimpleNamespace(state_names=("position [m]", "velocity [m/s]"), position_index=0,
    ...                        c=[0.0, 1.0])
    >>> axis_labels(loop)["force"], axis_labels(loop)["velocity"]
    ('force [N]', 'contact velocity v [m/s]')
    """
    names = tuple(getattr(loop, "state_names", ()) or ())
    c = np.asarray(loop.c if hasattr(loop, "c") else loop.C[0], dtype=float)   # p contacts: contact 1
    pos = str(names[loop.position_index]) if loop.position_index < len(names) else "position"
    vel_name = _row_name(names, c)
    v_unit = _unit(vel_name) if vel_name else None
    if v_unit is None:                       # a velocity that mixes states: the position's unit per s
        p_unit = _unit(pos)
        v_unit = f"{p_unit}/s" if p_unit else None
    f_unit = _FORCE_UNITS.get(v_unit or "")
    units = lambda u: f" [{u}]" if u else " (units of the model)"
    return {"position": pos if _unit(pos) else pos + units(None),
            "velocity": "contact velocity v" + units(v_unit),
            "force": "force" + units(f_unit),
            "input": "control input u" + units(f_unit),
            "time": "time [s]"}


def control_along(loop: Any, traj: Any, plant: Any) -> np.ndarray | None:
    """The control input u(t) the loop applied [N or N·m], from the plant rows of the loop.

    With ẋ = A_p x + B(u − F) [6.9] and the loop's ż = A z − b F + d s F̂ (b = [B; 0]), the plant
    rows give B u = (A z)[:n] − A_p x + d[:n]·s F̂, exact in every mode (the friction F cancels).
    ``plant`` is the numeric plant (``A``, ``B``); None when it has several inputs or is missing.
    """
    if plant is None:
        return None
    Ap, B = np.asarray(plant.A, dtype=float), np.asarray(plant.B, dtype=float).reshape(len(plant.A), -1)
    n = Ap.shape[0]
    if B.shape[1] != 1 or not np.any(B):
        return None
    z = np.asarray(traj.z, dtype=float)
    _, comp = forces_along(loop, traj)
    d = np.asarray(loop.d, float) if getattr(loop, "d", None) is not None else np.zeros(z.shape[1])
    Bu = (z @ np.asarray(loop.A, float).T)[:, :n] - z[:, :n] @ Ap.T + np.outer(comp, d[:n])
    return Bu @ B[:, 0] / float(B[:, 0] @ B[:, 0])


def _legend(ax: Any, fontsize: int) -> None:
    """A legend outside the axes, on the right (never over the data); none without labels."""
    handles, labels = ax.get_legend_handles_labels()
    if labels:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=fontsize, borderaxespad=0.0)


def forces_along(loop: Any, traj: Any) -> tuple[np.ndarray, np.ndarray]:
    """(F, s·F̂) along a trajectory [N·m or N]: applied friction and compensation.

    For merged loops (S6) F is the net inexact-compensation force F − αF̂ [7.9] and the second
    array is zero.  An exact run gives the simulator's values in the stored mode of every point
    (:meth:`~workbench.verify.simulation.loop.ClosedLoop.forces_along`: the equivalent force in
    stick, a held compensation at clip(h·z)); a regularised run the values of its smooth field.
    """
    z = np.asarray(traj.z, dtype=float)
    if getattr(traj, "method", None) == "exact" and hasattr(loop, "forces_along"):
        return loop.forces_along(z, traj.modes)
    zdot = np.asarray(traj.zdot, dtype=float) if getattr(traj, "zdot", None) is not None else np.gradient(z, traj.t, axis=0)
    c, b = np.asarray(loop.c, float), np.asarray(loop.b, float)
    comp = np.zeros(len(z))
    if not loop.merged and loop.comp_scale != 0 and loop.g is not None and np.any(loop.g):
        w = z @ np.asarray(loop.g, float)
        from workbench.models.friction import kernel_force  # the law's NumPy reference (0 at w = 0)

        comp = loop.comp_scale * np.asarray(kernel_force(np.asarray(loop.compensation), w), dtype=float)
        at0 = w == 0
        if np.any(at0) and loop.h is not None and np.any(loop.h):
            lo, hi = loop.comp_rest_interval()
            comp[at0] = loop.comp_scale * np.clip(z[at0] @ np.asarray(loop.h, float), lo, hi)
    d = np.asarray(loop.d, float) if loop.d is not None else np.zeros_like(b)
    F = ((z @ np.asarray(loop.A, float).T) @ c + comp * float(c @ d) - zdot @ c) / float(c @ b)
    return F, comp


def plot_time_response(loop: Any, trajectories: Sequence[Any], path: str | pathlib.Path, *,
                       bound: float | None = None, title: str = "", position_label: str | None = None,
                       velocity_label: str | None = None, plant: Any = None) -> pathlib.Path:
    """Position, true and estimated velocity, friction and compensation force, and (given the
    ``plant``) the control input u against time, labelled in the units of the state names
    (:func:`axis_labels`; ``position_label`` / ``velocity_label`` override them)."""
    if getattr(loop, "p", 1) > 1:   # p contacts
        return plot_contacts(loop, trajectories, path, bound=bound, title=title)
    labels = axis_labels(loop)
    us = [control_along(loop, tr, plant) for tr in trajectories]
    rows = 4 if any(u is not None for u in us) else 3
    fig, ax = style.new_figure(rows, 1, sharex=True, height=2.2 * rows + 0.6)
    ax = ax[:, 0]
    c = np.asarray(loop.c, float)
    g = np.asarray(loop.g, float) if loop.g is not None else np.zeros_like(c)
    has_est = not loop.merged and np.any(g)
    several = len(trajectories) > 1
    for i, tr in enumerate(trajectories):
        col = style.COLORS[i % len(style.COLORS)]
        dark = "k" if not several else col
        t = np.asarray(tr.t)
        z = np.asarray(tr.z)
        ax[0].plot(t, z[:, loop.position_index], color=col, label=f"run {i + 1}" if several else None,
                   **style.STABLE)
        ax[1].plot(t, z @ c, color=col, label="contact velocity v" if i == 0 else None, **style.STABLE)
        if has_est:   # drawn on top, dashed and darker: visible where it follows v
            ax[1].plot(t, z @ g, color=dark, alpha=0.8, zorder=3,
                       label="estimate w (compensation input)" if i == 0 else None, **style.UNSTABLE)
        F, comp = forces_along(loop, tr)
        ax[2].plot(t, F, color=col, alpha=0.55, label="friction F" if i == 0 else None,
                   **(style.STABLE | {"linewidth": 2.6}))
        if np.any(comp):
            ax[2].plot(t, comp, color=dark, zorder=3, label="compensation s·F̂" if i == 0 else None,
                       **style.UNSTABLE)
        if rows == 4 and us[i] is not None:
            ax[3].plot(t, us[i], color=col, label=f"run {i + 1}" if several else None, **style.STABLE)
    if bound is not None and np.isfinite(bound) and bound > 0:
        style.shade_interval(ax[0], -bound, bound, label="steady-state error bound")
    ylabels = [position_label or labels["position"], velocity_label or labels["velocity"], labels["force"]]
    if rows == 4:
        ylabels.append(labels["input"])
    return _finish(fig, ax, ylabels, title, path, 8)


def _finish(fig: Any, ax: Any, ylabels: Sequence[str], title: str, path: str | pathlib.Path,
            fontsize: int) -> pathlib.Path:
    """Labels, legends (outside the axes) and title of a stacked time-response figure; saves it."""
    for a, label in zip(ax, ylabels):
        a.set_ylabel(label)
        _legend(a, fontsize)
    ax[-1].set_xlabel("time [s]")
    if title:
        ax[0].set_title(title)
    return style.save(fig, path)


def plot_phase_portrait(loop: Any, trajectories: Sequence[Any], path: str | pathlib.Path, *,
                        bound: float | None = None, cycles: Sequence[Any] = (), title: str = "",
                        position_label: str | None = None,
                        velocity_label: str | None = None) -> pathlib.Path:
    """Position against contact velocity, the equilibrium set on v = 0, found cycles dashed/solid;
    axes in the units of the state names (:func:`axis_labels`)."""
    labels = axis_labels(loop)
    position_label = position_label or labels["position"]
    velocity_label = velocity_label or labels["velocity"]
    several = len(trajectories) > 1
    fig, ax = style.new_figure(1, 1, height=4.5)
    ax = ax[0, 0]
    c = np.asarray(loop.c if hasattr(loop, "c") else loop.C[0], float)   # p contacts: contact 1
    for i, tr in enumerate(trajectories):
        z = np.asarray(tr.z)
        ax.plot(z[:, loop.position_index], z @ c, color=style.COLORS[i % len(style.COLORS)],
                label=f"run {i + 1}" if several else "trajectory", linewidth=1.0)
        ax.plot(z[0, loop.position_index], z[0] @ c, "o", color=style.COLORS[i % len(style.COLORS)], markersize=4)
    for j, orbit in enumerate(cycles):
        pts = getattr(orbit, "samples", None)
        if pts is None:
            continue
        pts = np.asarray(pts)
        ax.plot(pts[:, loop.position_index], pts @ c, color="k",
                **(style.STABLE if getattr(orbit, "stable", True) else style.UNSTABLE),
                label="limit cycle" if j == 0 else None)
    if bound is not None and np.isfinite(bound) and bound > 0:
        ax.plot([-bound, bound], [0, 0], color="tab:red", linewidth=4, alpha=0.6, label="equilibrium set")
    ax.set_xlabel(position_label)
    ax.set_ylabel(velocity_label)
    _legend(ax, 8)
    if title:
        ax.set_title(title)
    return style.save(fig, path)


def unit_forces_along(loop: Any, traj: Any) -> np.ndarray:
    """(K, p + q): the contact forces Fᵢ and compensation terms s·F̂ⱼ a p-contact run applied
    (the simulator's unit values in the stored mode of every point)."""
    from workbench.verify.simulation.multi import unit_modes

    z = np.asarray(traj.z, dtype=float)
    return np.array([loop.unit_forces(zk, unit_modes(int(m), loop)) for zk, m in zip(z, traj.modes)])


def plot_contacts(loop: Any, trajectories: Sequence[Any], path: str | pathlib.Path, *,
                  bound: float | None = None, title: str = "") -> pathlib.Path:
    """p-contact loops: the outputs (``loop.output_rows``), contact velocities and forces per
    contact against time."""
    p = loop.p
    fig, ax = style.new_figure(3, 1, sharex=True, height=7.5)
    ax = ax[:, 0]
    for i, tr in enumerate(trajectories):
        t = np.asarray(tr.t)
        z = np.asarray(tr.z)
        phi = unit_forces_along(loop, tr)
        for j in range(p):
            col = style.COLORS[(i * p + j) % len(style.COLORS)]
            lab = f"run {i + 1}, contact {j + 1}"
            if j < loop.output_rows.shape[0]:
                ax[0].plot(t, z @ loop.output_rows[j], color=col, label=lab, **style.STABLE)
            ax[1].plot(t, z @ loop.C[j], color=col, label=lab, **style.STABLE)
            ax[2].plot(t, phi[:, j], color=col, label=f"F{j + 1}, run {i + 1}", **style.STABLE)
            if loop.q and np.any(phi[:, p + j]):
                ax[2].plot(t, phi[:, p + j], color=col, alpha=0.6, label=f"s·F̂{j + 1}",
                           **style.UNSTABLE)
    if bound is not None and np.isfinite(bound) and bound > 0:
        style.shade_interval(ax[0], -bound, bound, label="steady-state error bound")
    names = tuple(getattr(loop, "state_names", ()) or ())
    out_name = _row_name(names, loop.output_rows[0]) if loop.output_rows.shape[0] else None
    vel_name = _row_name(names, loop.C[0])
    v_unit = _unit(vel_name) if vel_name else None
    f_unit = _FORCE_UNITS.get(v_unit or "")
    unit = lambda u: f" [{u}]" if u else " (units of the model)"
    ylabels = ("output" + unit(_unit(out_name) if out_name else None), "contact velocity" + unit(v_unit),
               "force" + unit(f_unit))
    return _finish(fig, ax, ylabels, title, path, 7)


def plot_diagram(diagram: Any, path: str | pathlib.Path | None = None, *, state_names: Sequence[str] = (),
                 y: str | int = "max_x1", **kw: Any) -> Any:
    """The bifurcation diagram's figure
    (:func:`workbench.verify.orbits.bifurcation.plot_diagram`: stable solid, unstable dashed,
    bifurcations marked by type, one colour per branch, the legend outside the axes), its
    ordinate named with the unit of the plotted state from ``state_names`` (the plant's
    ``states``, e.g. ``"position [m]"``); writes ``path`` when given and returns the Figure.

    Examples
    --------
    >>> from workbench.verify.orbits.bifurcation import BifurcationDiagram
    >>> fig = plot_diagram(BifurcationDiagram("Fc", (1.0, 2.0), [], []), state_names=("position [m]", "v"))
    >>> fig.axes[0].get_ylabel(), fig.axes[0].get_xlabel()
    ('max position [m]', 'Fc (units of the model)')
    """
    from workbench.verify.orbits.bifurcation import plot_diagram as plot

    index = 0 if y in ("max_x1", "amplitude", "period") else int(y)
    names = tuple(state_names or ())
    if "state_label" not in kw and index < len(names):
        name = str(names[index])
        kw["state_label"] = name if _unit(name) else f"{name} (units of the model)"
    return plot(diagram, path, y=y, **kw)
