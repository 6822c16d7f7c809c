"""Figures people look at: time responses and phase portraits of verified loops (house style).

The friction force along a trajectory is recovered from the stored vector field: with
ż = A z − b F + d s F̂ and v = c·z, ``F = (c·(A z + d s F̂) − c·ż)/(c·b)`` — this is exact in
every mode (slip, stick with the equivalent force, sliding), so the plot shows what the
simulator applied, not a re-evaluation of the law.
"""
from __future__ import annotations

import pathlib
from typing import Any, Sequence

import numpy as np

from workbench import style

__all__ = ["forces_along", "plot_time_response", "plot_phase_portrait", "unit_forces_along",
           "plot_contacts"]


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
                       bound: float | None = None, title: str = "", position_label: str = "position [rad]",
                       velocity_label: str = "velocity [rad/s]") -> pathlib.Path:
    """Position, true and estimated velocity, friction and compensation force against time."""
    if hasattr(loop, "frictions"):   # p contacts (workbench.verify.simulation.multi.MultiClosedLoop)
        return plot_contacts(loop, trajectories, path, bound=bound, title=title)
    fig, ax = style.new_figure(3, 1, sharex=True, height=7.0)
    ax = ax[:, 0]
    c = np.asarray(loop.c, float)
    g = np.asarray(loop.g, float) if loop.g is not None else np.zeros_like(c)
    has_est = not loop.merged and np.any(g)
    for i, tr in enumerate(trajectories):
        col = style.COLORS[i % len(style.COLORS)]
        t = np.asarray(tr.t)
        z = np.asarray(tr.z)
        ax[0].plot(t, z[:, loop.position_index], color=col, label=f"run {i + 1}", **style.STABLE)
        ax[1].plot(t, z @ c, color=col, label="contact velocity v" if i == 0 else None, **style.STABLE)
        if has_est:
            ax[1].plot(t, z @ g, color=col, alpha=0.6, label="estimate w (compensation input)" if i == 0 else None,
                       **style.UNSTABLE)
        F, comp = forces_along(loop, tr)
        ax[2].plot(t, F, color=col, label="friction F" if i == 0 else None, **style.STABLE)
        if np.any(comp):
            ax[2].plot(t, comp, color=col, alpha=0.6, label="compensation s·F̂" if i == 0 else None,
                       **style.UNSTABLE)
    if bound is not None and np.isfinite(bound) and bound > 0:
        style.shade_interval(ax[0], -bound, bound, label="steady-state error bound")
    return _finish(fig, ax, (position_label, velocity_label, "force [N·m]"), title, path, 8)


def _finish(fig: Any, ax: Any, ylabels: Sequence[str], title: str, path: str | pathlib.Path,
            fontsize: int) -> pathlib.Path:
    """Labels, legends and title of a stacked time-response figure; saves it."""
    for a, label in zip(ax, ylabels):
        a.set_ylabel(label)
        a.legend(loc="upper right", fontsize=fontsize)
    ax[-1].set_xlabel("time [s]")
    if title:
        ax[0].set_title(title)
    return style.save(fig, path)


def plot_phase_portrait(loop: Any, trajectories: Sequence[Any], path: str | pathlib.Path, *,
                        bound: float | None = None, cycles: Sequence[Any] = (), title: str = "",
                        position_label: str = "position [rad]",
                        velocity_label: str = "velocity [rad/s]") -> pathlib.Path:
    """Position against contact velocity, the equilibrium set on v = 0, found cycles dashed/solid."""
    fig, ax = style.new_figure(1, 1, height=4.5)
    ax = ax[0, 0]
    c = np.asarray(loop.C[0] if hasattr(loop, "frictions") else loop.c, float)   # p contacts: contact 1
    for i, tr in enumerate(trajectories):
        z = np.asarray(tr.z)
        ax.plot(z[:, loop.position_index], z @ c, color=style.COLORS[i % len(style.COLORS)],
                label=f"run {i + 1}", linewidth=1.0)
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
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title)
    return style.save(fig, path)


def unit_forces_along(loop: Any, traj: Any) -> np.ndarray:
    """(K, p + q): the contact forces Fᵢ and compensation terms s·F̂ⱼ a p-contact run applied
    (the simulator's unit values in the stored mode of every point)."""
    from workbench.verify.simulation.multi import unit_modes

    z = np.asarray(traj.z, dtype=float)
    return np.array([loop.forces(zk, unit_modes(int(m), loop)) for zk, m in zip(z, traj.modes)])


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
    return _finish(fig, ax, ("output", "contact velocity", "force"), title, path, 7)
