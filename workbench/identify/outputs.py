"""What an identification writes: the scenario TOML, the replay and the plots.

* :func:`scenario_toml` — a scenario (structure S5, the design structure [6.10]–[6.13]) whose
  custom plant is the identified axis, x = [position, velocity], A = [[0, 1], [0, −Fv/J]],
  B = [0, 1/J]ᵀ, C = [1, 0], E = [0, 1] [6.9], with the identified law (the offset folded into an
  asymmetric law, :meth:`IdentificationResult.friction_law`). Every identified value is a named
  plant parameter, so ``--param`` and ``--robust`` act on it; the scenario format has no
  per-parameter box, so the 95 % intervals are written into ``notes`` together with the
  ``--robust PCT`` that covers them all (the largest relative half-width). The controller gain
  N places the poles at −wc(1 ± 0.5j) (``wc`` a design parameter: the recorded loop's natural
  frequency when a loop is given, else 2π times the motion bandwidth); L and k are placeholders
  that ``synthesize-and-verify`` replaces by the KYP design.
* :func:`replay` — the identified model simulated in the recorded loop
  (:func:`workbench.identify.loop.run_loop`) against the data: RMS position, velocity and force
  errors.
* :func:`plot_friction_map`, :func:`plot_residuals`, :func:`plot_replay` — figures in the house
  style.
"""
from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from workbench.identify.core import IdentificationResult, covariance_lags_text
from workbench.identify.loop import CascadeLoop, run_loop
from workbench.identify.signals import quantisation_step

__all__ = ["scenario_toml", "replay", "robust_pct", "plot_friction_map", "plot_residuals", "plot_replay",
           "loop_frequency"]


def _num(x: float) -> str:
    return repr(float(x))


def robust_pct(result: IdentificationResult) -> float:
    """The smallest ±PCT box around the estimates that contains every identified parameter's
    95 % interval (J, Fv and the friction levels) [%]."""
    pct = 0.0
    for p in result.parameters.values():
        if p.identifiable and p.value and p.name not in ("offset",) and p.low is not None:
            pct = max(pct, 100.0 * max(p.high - p.value, p.value - p.low) / abs(p.value))
    return pct


def loop_frequency(result: IdentificationResult, loop: CascadeLoop | None) -> float:
    """wc [rad/s]: √(gain·kv·kp/J) of the recorded loop, else 2π·(motion bandwidth)."""
    if loop is not None:
        k = loop.gain * loop.kv * loop.kp / result.value("J")
        if k > 0:
            return math.sqrt(k)
    return 2.0 * math.pi * float(result.fit["motion_bandwidth_hz"])


def scenario_toml(result: IdentificationResult, *, name: str = "identified", loop: CascadeLoop | None = None) -> str:
    """The scenario TOML of the identified axis (module docstring); ``synthesize-and-verify`` accepts it as it is."""
    spec = result.friction_spec()
    J, Fv = result.value("J"), result.value("Fv")
    unit_x, unit_v = ("rad", "rad/s") if result.rotary else ("m", "m/s")
    params: dict[str, float] = {"J": J, "Fv": Fv}

    def table(prefix: str, branch: dict[str, Any], tag: str) -> list[str]:
        lines = [f"[{prefix}]", f'law = "{branch["law"]}"']
        for k, v in branch.items():
            if k == "law":
                continue
            if k == "delta":
                lines.append(f"delta = {_num(v)}")
                continue
            pname = f"{k}{tag}"
            params[pname] = float(v)
            lines.append(f'{k} = "{pname}"')
        return lines

    if spec["law"] == "asymmetric":
        fric = ["[plant.friction]", 'law = "asymmetric"']
        fric += table("plant.friction.positive", spec["positive"], "_pos")
        fric += table("plant.friction.negative", spec["negative"], "_neg")
    else:
        fric = table("plant.friction", spec, "")
    wc = loop_frequency(result, loop)
    pct = robust_pct(result)
    span = float(np.ptp(result.record.position))
    x0 = 0.05 * span if span > 0 else 1e-3
    t_end = max(1.0, 60.0 / wc)
    how = "IDIM-IV, reference-instrumented" if result.fit.get("instrument") == "reference" else "IDIM-LS"
    notes = [f"Identified by `workbench identify` ({how}, 95 % autocorrelation-consistent intervals):"]
    for p in result.parameters.values():
        if p.identifiable and p.low is not None and p.low != p.high:
            notes.append(f"  {p.name} = {p.value:.6g} [{p.low:.6g}, {p.high:.6g}] {p.unit}")
        elif not p.identifiable:
            notes.append(f"  {p.name}: {p.reason}")
    notes.append(f"The box of all intervals is about +-{pct:.3g} %: run synthesize-and-verify --robust {max(pct, 0.1):.3g}")
    if result.parameters.get("offset") and result.parameters["offset"].value:
        notes.append(f"The offset {result.parameters['offset'].value:.6g} is folded into the asymmetric law "
                     "(levels +- offset).")
    esc = "\n".join(notes).replace("\\", "\\\\").replace('"""', '\\"\\"\\"')
    lines = [
        f"# Scenario written by `workbench identify` from {pathlib.Path(str(result.record.source)).name}.",
        f'name = "{name}"',
        f'description = "Rigid axis identified from {pathlib.Path(str(result.record.source)).name}: law {result.law}"',
        'reference = "workbench identify (IDIM-LS)"',
        'structure = "S5"',
        f"t_end = {_num(t_end)}",
        f'notes = """\n{esc}\n"""',
        "",
        "[plant]",
        'name = "identified-axis"',
        f'states = ["position [{unit_x}]", "velocity [{unit_v}]"]',
        f'outputs = ["position [{unit_x}]"]',
        'A = [["0", "1"], ["0", "-Fv/J"]]',
        'B = ["0", "1/J"]',
        "C = [[1, 0]]",
        "E = [[0, 1]]",
        'positive = ["J"]',
        "",
    ]
    body = fric
    plines = ["[plant.params]"] + [f"{k} = {_num(v)}" for k, v in params.items()]
    lines += plines + [""] + body + [
        "",
        "[design]",
        f"wc = {_num(wc)}",
        "comp_scale = 1.0",
        "",
        "[gains]",
        'N = { method = "place", poles = [["-wc", "0.5*wc"]] }',
        'L = { method = "place", poles = [["-2*wc", "wc"]] }',
        "k = [0.0]",
        'scale = "comp_scale"',
        "",
        "[[initial]]",
        f"x0 = [{_num(x0)}, 0.0]",
        "xhat0 = [0.0, 0.0]",
        "",
    ]
    return "\n".join(lines)


def replay(result: IdentificationResult, loop: CascadeLoop, *, quantisation: float | None = None) -> tuple[dict[str, Any], Any]:
    """Simulate the identified model in ``loop`` driven by the record's reference; RMS errors.

    Returns ``(summary, run)``: RMS position error [m], velocity error against the filtered
    velocity [m/s], force error against the recorded force [N] (over the samples off the filter
    borders), the settings, and the :class:`~workbench.verify.simulation.driven.DrivenRun`.
    """
    from workbench.errors import DataError

    rec = result.record
    if rec.reference is None:
        raise DataError("--loop: the replay needs the reference column (--columns ...,reference=NAME)")
    q = quantisation_step(rec.position) if quantisation is None else float(quantisation)
    law = result.friction_law()
    J, Fv = result.value("J"), result.value("Fv")
    sig = result.signals
    run = run_loop(J, Fv, law, 0.0, loop, rec.reference, rec.sample_rate, quantisation=q,
                   x0=[float(rec.position[0]), float(sig.velocity[0])])
    n = min(run.t.size, rec.n)
    b = int(result.fit["border_samples"])
    sl = slice(b, n - b)
    ep = run.x[:n, 0] - rec.position[:n]
    ev = run.x[:n, 1] - sig.velocity[:n]
    ef = run.u[:n] - rec.force[:n]
    rms = lambda x: float(np.sqrt(np.mean(x[sl] ** 2)))  # noqa: E731
    summary = {"loop": loop.describe(), "quantisation": q, "status": run.status, "events": run.events,
               "rms_position_error": rms(ep), "rms_velocity_error": rms(ev), "rms_force_error": rms(ef),
               "rms_position": rms(rec.position[:n] - np.mean(rec.position[:n])),
               "rms_force": rms(rec.force[:n]), "simulator": run.setup}
    return summary, run


def _law_force(result: IdentificationResult, v: np.ndarray) -> np.ndarray:
    """F(v) + Fv·v + offset: the folded law carries the offset (levels ± offset)."""
    return np.asarray(result.friction_law().force(v), dtype=float) + result.value("Fv") * v


def plot_friction_map(result: IdentificationResult, path: str | pathlib.Path) -> None:
    """Friction map: u − J·a per sample (grey), its means in velocity bins (points), the fitted
    F(v) + Fv·v + offset and its 95 % band (from the parameter covariance, delta method)."""
    from workbench import style

    style.apply()
    s = result.signals
    J = result.value("J")
    fr = s.force - J * s.acceleration
    v = s.velocity
    used = s.used
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(v[used], fr[used], ",", color="0.7", label="u - J a (samples)")
    vmax = float(np.percentile(np.abs(v[used]), 99.5))
    edges = np.r_[-np.geomspace(vmax, max(result.fit["v_min"], vmax * 1e-3), 25), np.geomspace(max(result.fit["v_min"], vmax * 1e-3), vmax, 25)]
    edges = np.unique(edges)
    idx = np.digitize(v[used], edges)
    cx, cy = [], []
    for i in np.unique(idx):
        m = idx == i
        if np.count_nonzero(m) >= 5:
            cx.append(float(np.mean(v[used][m])))
            cy.append(float(np.mean(fr[used][m])))
    ax.plot(cx, cy, "o", ms=4, color="tab:blue", label="bin means")
    grid = np.r_[np.linspace(-vmax, -1e-9 * vmax, 300), np.linspace(1e-9 * vmax, vmax, 300)]
    curve = _law_force(result, grid)
    band = _band(result, grid)
    ax.plot(grid, curve, color="tab:red", label=f"fitted {result.law}")
    if band is not None:
        ax.fill_between(grid, curve - band, curve + band, color="tab:red", alpha=0.2, label="95 % band")
    ax.set_xlabel("velocity [rad/s]" if result.rotary else "velocity [m/s]")
    ax.set_ylabel("force u - J a [N m]" if result.rotary else "force u - J a [N]")
    ax.set_title("friction map")
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _band(result: IdentificationResult, grid: np.ndarray) -> np.ndarray | None:
    f = result.law_fit
    if f is None:
        return None
    names = list(f.names)
    eps = 1e-6
    base = dict(f.theta)

    def model(th: dict[str, float]) -> np.ndarray:
        sg, s = np.sign(grid), np.abs(grid)
        if f.law in ("stribeck-exp", "stribeck-rational"):
            from workbench.identify.fit import shape

            d = th.get("delta", f.delta_fixed)
            g = th["Fc"] + (th["Fs"] - th["Fc"]) * shape(f.law, s, th["vs"], d)
        else:
            g = th["Fc"] + 0 * s
        return th["Fv"] * grid + sg * g + th["offset"]

    m0 = model(base)
    G = np.empty((grid.size, len(names)))
    for i, k in enumerate(names):
        th = dict(base)
        h = eps * max(abs(th[k]), 1e-9)
        th[k] += h
        G[:, i] = (model(th) - m0) / h
    var = np.einsum("ij,jk,ik->i", G, f.cov, G)
    return float(f.hac["critical_value"]) * np.sqrt(np.maximum(var, 0.0))


def plot_residuals(result: IdentificationResult, path: str | pathlib.Path) -> None:
    """Residual u − û against time, and its autocorrelation (the reason for HAC intervals)."""
    from workbench import style
    import matplotlib.pyplot as plt

    from workbench.identify.hac import autocorrelation

    style.apply()
    s = result.signals
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 5.0))
    e = np.where(s.used, s.residual, np.nan)
    a1.plot(s.t, e, lw=0.6)
    a1.set_xlabel("time [s]")
    a1.set_ylabel("residual [N m]" if result.rotary else "residual [N]")
    a1.set_title(f"residuals (rms {result.fit['rms_residual']:.3g}, lag-1 autocorrelation "
                 f"{result.fit['residual_lag1_autocorrelation']:.2f})")
    r = s.residual[s.used]
    lags = np.unique(np.geomspace(1, max(2, min(r.size // 4, 2000)), 40).astype(int))
    a2.semilogx(lags, [autocorrelation(r, int(k)) for k in lags], "o-", ms=3)
    a2.axvline(result.fit["hac_lags"], color="tab:red", ls="--", label=covariance_lags_text(result.fit))
    a2.set_xlabel("lag [samples]")
    a2.set_ylabel("autocorrelation")
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_replay(result: IdentificationResult, run: Any, summary: dict[str, Any], path: str | pathlib.Path) -> None:
    """Recorded and replayed position and force against time."""
    from workbench import style
    import matplotlib.pyplot as plt

    style.apply()
    rec = result.record
    n = min(run.t.size, rec.n)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True)
    a1.plot(rec.t[:n], rec.position[:n], label="recorded")
    a1.plot(rec.t[:n], run.x[:n, 0], "--", label="replay (identified model)")
    a1.set_ylabel("position [rad]" if result.rotary else "position [m]")
    a1.set_title(f"replay: rms position error {summary['rms_position_error']:.3g}, "
                 f"force error {summary['rms_force_error']:.3g}")
    a1.legend(fontsize=8)
    a2.plot(rec.t[:n], rec.force[:n], lw=0.6, label="recorded")
    a2.plot(rec.t[:n], run.u[:n], lw=0.6, label="replay")
    a2.set_xlabel("time [s]")
    a2.set_ylabel("force [N m]" if result.rotary else "force [N]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
