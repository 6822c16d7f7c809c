"""The decay–noise trade-off of a scenario's S5 observer: certified ``min-noise`` designs over the decay.

Pipeline level (uses :mod:`workbench.synthesis` and the scenario models; ``workbench chart --pareto``
is a thin wrapper around :func:`decay_noise_chart`). Each point of the front is the design of
:func:`workbench.synthesis.kyp.decay_noise_front` at one required decay ε: the smallest certified
bound J on the mean square of the error of the compensation's velocity argument, ŵ − w, per unit
variance of a white measurement noise sampled at h (J ≥ |k|² + h‖(E − kC)(sI − A + LC)⁻¹L‖₂²,
SPEC §4, §6), with the KYP/SPR certificate of Theorem 6.4.1 re-checked independently and J
re-computed from the Lyapunov equation of the noise channel. A faster observer (larger ε) needs a
larger k (SPEC §4: ε < k − (|λ| − F_v)/J on the arm), so √J grows with ε: the front says what a
decay costs in encoder noise at the compensation.
"""
from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from workbench.errors import InputError
from workbench.models.validate import check_count, check_number

__all__ = ["DecayNoiseFront", "decay_noise_chart", "plot_decay_noise", "write_front", "parse_decays", "sampled_noise_rms",
           "PARETO_SCHEMA", "MAX_POINTS"]

PARETO_SCHEMA = "workbench.pareto/1"
#: Most decays one front takes (each is one LMI solve and certificate check, ~0.3 s on the arm).
MAX_POINTS = 50
#: Default grid: ``DEFAULT_POINTS`` decays, geometric from the main job's default decay / 10 to
#: 10× it (capped below the plant's fixed-mode bound).
DEFAULT_POINTS = 7


@dataclass(frozen=True)
class DecayNoiseFront:
    """The decay–noise front of one scenario (see the module docstring).

    Attributes
    ----------
    scenario, plant : str
    sample_time : float
        The noise's sample time h [s] the bounds are for.
    decays : tuple of float
        The requested decays [1/s]; ``decay_source`` says where they came from.
    points : tuple of :class:`~workbench.synthesis.kyp.ParetoPoint`
        The certified designs, in the order of ``decays``.
    refused : tuple of dict
        ``{"decay", "kind", "reason"}`` for each decay without a certified design.
    reference : dict or None
        The ``min-gain`` design at the main job's default decay with its J at the same h
        (``decay``, ``decay_rate``, ``noise_J``, ``noise_rms_gain``, ``L``, ``k``), or why it failed.
    decay_bound : float
        The decay no observer of this plant exceeds [1/s] (``inf`` without fixed modes).
    fixed_modes : str
    units : dict
        ``decay`` and ``noise_rms_gain`` (√J: RMS(ŵ − w) / RMS(n), contact-velocity unit per
        output unit; ``"1"`` unit-free when the plant has several outputs).
    wall_time_s : float
    """

    scenario: str
    plant: str
    sample_time: float
    decays: tuple[float, ...]
    decay_source: str
    points: tuple[Any, ...]
    refused: tuple[dict[str, Any], ...]
    reference: dict[str, Any] | None
    decay_bound: float
    fixed_modes: str
    units: dict[str, str] = field(default_factory=dict)
    wall_time_s: float = 0.0

    @property
    def status(self) -> str:
        """``"traced"`` (at least one certified point) or ``"no_point"``."""
        return "traced" if self.points else "no_point"

    def reason(self) -> str:
        """One line: why there is no point (empty otherwise)."""
        if self.points:
            return ""
        first = self.refused[0]["reason"] if self.refused else "no decay given"
        return f"no certified min-noise design at any of the {len(self.decays)} decay(s): {first}"

    def gains(self) -> np.ndarray:
        """√J of each point's gains, re-computed by the Lyapunov equation of the noise channel
        (``noise_J_check``; the unit-free certified bound when the plant has several outputs)."""
        return np.array([math.sqrt(p.noise_J_check if p.noise_J_check is not None else p.noise_J_scaled)
                         for p in self.points])

    def bounds(self) -> np.ndarray:
        """The certified bounds √J of the points (within ``NOISE_RELAX`` of the minimum: the
        design is the well-centred point of J ≤ (1 + NOISE_RELAX)·J_min)."""
        return np.array([math.sqrt(p.noise_J if p.noise_J is not None else p.noise_J_scaled) for p in self.points])

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``workbench chart --pareto`` (``docs/cli.md``)."""
        return {"schema": PARETO_SCHEMA, "scenario": self.scenario, "plant": self.plant, "status": self.status,
                "reason": self.reason(), "objective": "min-noise",
                "noise_model": "J >= |k|^2 + h*||(E - kC)(sI - A + LC)^-1 L||_2^2: mean square of the compensation's "
                               "velocity argument error w_hat - w per unit variance of a white measurement noise "
                               "sampled at h (H2 bound, certified; noise_J_check re-computed by the Lyapunov equation)",
                "sample_time": self.sample_time, "decays": list(self.decays), "decay_source": self.decay_source,
                "decay_bound": "inf" if math.isinf(self.decay_bound) else self.decay_bound,
                "fixed_modes": self.fixed_modes, "units": dict(self.units),
                "points": [p.to_dict() for p in self.points], "refused": [dict(r) for r in self.refused],
                "reference": None if self.reference is None else dict(self.reference),
                "wall_time_s": self.wall_time_s}

    def summary(self) -> str:
        """A few lines: one per decay, and the reference design."""
        u = self.units.get("noise_rms_gain", "")
        lines = [f"{self.scenario}: decay-noise front, {len(self.points)} certified min-noise design(s) "
                 f"(noise sampled at h = {self.sample_time:.4g} s; √J = RMS(ŵ − w)/RMS(noise) [{u}])"]
        for p, g, b in zip(self.points, self.gains(), self.bounds()):
            lines.append(f"  decay ≥ {p.decay_requested:<9.4g} certified {p.decay_rate:<9.4g} 1/s   √J = {g:<9.5g} "
                         f"(bound {b:.5g})   k = {np.ravel(p.k)[0]:.5g}")
        for r in self.refused:
            lines.append(f"  decay ≥ {r['decay']:<10.4g} refused ({r['kind']}): {r['reason']}")
        ref = self.reference
        if ref is not None:
            if ref.get("noise_rms_gain") is not None:
                lines.append(f"  reference: min-gain at decay {ref['decay']:.4g} 1/s: √J = {ref['noise_rms_gain']:.5g}")
            elif ref.get("reason"):
                lines.append(f"  reference: min-gain at decay {ref['decay']:.4g} 1/s refused: {ref['reason']}")
        return "\n".join(lines)


def _unit(name: str) -> str | None:
    m = re.search(r"\[([^\]]*)\]\s*$", str(name))
    return m.group(1).strip() if m else None


def _gain_unit(state_names: Sequence[str], output_names: Sequence[str], E: np.ndarray, m: int) -> str:
    """Unit of √J: the contact velocity's unit per the output's unit (``1/s`` when the velocity is
    the output's unit per second); ``"1"`` for several outputs (unit-free J)."""
    if m != 1:
        return "1"
    nz = np.flatnonzero(np.abs(np.ravel(E)) > 0)
    vel = _unit(state_names[nz[0]]) if len(nz) == 1 and nz[0] < len(state_names) else None
    out = _unit(output_names[0]) if output_names else None
    if vel is None or out is None:
        return "(contact-velocity unit)/(output unit)"
    if vel == f"{out}/s":
        return "1/s"
    return f"({vel})/({out})"


def parse_decays(text: str | None) -> tuple[float, ...] | None:
    """The decays of ``--decays E1,E2,...`` [1/s] (None: the default grid).

    Examples
    --------
    >>> parse_decays("1, 2.5,10")
    (1.0, 2.5, 10.0)
    """
    if text is None:
        return None
    parts = [t.strip() for t in str(text).split(",")]
    try:
        vals = [float(t) for t in parts]
    except ValueError:
        raise InputError(f"--decays: expected comma-separated positive numbers [1/s], got {text!r}") from None
    return _check_decays(vals, "--decays")


def _check_decays(decays: Sequence[float], field: str = "decays") -> tuple[float, ...]:
    try:
        vals = tuple(decays)
    except TypeError:
        raise InputError(f"{field}: expected a sequence of positive numbers [1/s], got {decays!r}") from None
    check_count(f"{field} (number of decays)", len(vals), lo=1, hi=MAX_POINTS)
    return tuple(check_number(field, v, lo=0.0, open_lo=True) for v in vals)


def decay_noise_chart(scenario: Any, overrides: Mapping[str, float] | None = None, *,
                      decays: Sequence[float] | None = None, sample_rate: float | None = None,
                      n_points: int = DEFAULT_POINTS, reference: bool = True, n_freq: int = 800,
                      solver: str = "CLARABEL") -> DecayNoiseFront:
    """The decay–noise front of an S5 scenario: certified ``min-noise`` designs over the decay.

    Parameters
    ----------
    scenario : str or Scenario
        A designable (S5) scenario with one friction contact.
    overrides : mapping, optional
        Plant-parameter overrides (``--param``).
    decays : sequence of float, optional
        Required decays ε [1/s]. Default: ``n_points`` decays geometric from the main job's
        default decay (:func:`workbench.pipeline.default_decay`) / 10 to 10× it, capped at 90 %
        of the largest decay the plant's fixed modes let a request reach.
    sample_rate : float, optional
        The measurement's sample rate 1/h [Hz] (e.g. 5000 for the rig's 5 kHz). Default the
        synthesis default h = 0.02/ω_ref.
    reference : bool
        Also design the ``min-gain`` observer at the default decay and compute its J at the same
        h (the point the main job would use, for comparison).

    Returns
    -------
    DecayNoiseFront

    Raises
    ------
    InputError
        A non-S5 or multi-contact scenario, a bad decay or sample rate (one line naming it).

    Examples
    --------
    >>> f = decay_noise_chart("thesis-6.5-rotating-arm", decays=[2.0, 20.0], sample_rate=5000.0,
    ...                       reference=False)
    >>> f.status, bool(f.gains()[0] < f.gains()[1]), f.units["noise_rms_gain"]
    ('traced', True, '1/s')
    """
    from workbench.models.scenario import as_scenario
    from workbench.models.structures import get_structure
    from workbench.pipeline import default_decay, synthesis_inputs
    from workbench.synthesis.certificate import DECAY_BACKOFF, noise_rms
    from workbench.synthesis.errors import SynthesisError
    from workbench.synthesis.kyp import decay_bound, decay_noise_front, synthesize_observer
    from workbench.synthesis.plant_data import plant_arrays

    t0 = time.perf_counter()
    sc = as_scenario(scenario)
    if not get_structure(sc.structure).designable:
        raise InputError(f"scenario: the decay-noise front designs S5 observers; {sc.name} is {sc.structure}")
    h = None if sample_rate is None else 1.0 / check_number("sample_rate (--rate) [Hz]", sample_rate, lo=0.0,
                                                             open_lo=True)
    check_count("n_points", n_points, lo=1, hi=MAX_POINTS)
    inp = synthesis_inputs(sc, overrides, frozen=True)
    arr = plant_arrays(inp.plant.numeric())
    A, C, Bf, Ef, lam = arr["A"], arr["C"], arr["Bf"], arr["Ef"], arr["lam"]
    if arr["p"] != 1:
        raise InputError(f"scenario: the decay-noise front (min-noise) designs one friction contact; "
                         f"{sc.name} has {arr['p']}")
    reach = decay_bound(A, Bf, C, Ef)
    d0 = default_decay(sc, overrides)
    if decays is None:
        hi = min(10.0 * d0, 0.9 * reach.bound / (1.0 + 2.0 * DECAY_BACKOFF))
        lo = min(d0 / 10.0, hi / 10.0)
        grid = tuple(float(x) for x in np.geomspace(lo, hi, n_points)) if n_points > 1 else (float(d0),)
        source = (f"default: {n_points} decays geometric from {lo:.4g} to {hi:.4g} 1/s (the main job's decay "
                  f"{d0:.4g} 1/s / 10 to 10x, capped below the fixed-mode bound)")
    else:
        grid, source = _check_decays(decays), "given"
    points, refused = decay_noise_front(A, Bf, C, Ef, lam, grid, sample_time=h, n_freq=n_freq, solver=solver)
    h_used = points[0].sample_time if points else h
    ref = None
    if reference:
        ref = {"objective": "min-gain", "decay": float(d0)}
        try:
            g = synthesize_observer(A, Bf, C, Ef, lam, objective="min-gain", decay=float(d0), n_freq=n_freq,
                                    solver=solver)
            if h_used is not None and C.shape[0] == 1:
                J = noise_rms(A, C, Ef, g.L, g.k, float(h_used))["J"]
                ref.update(noise_J=J, noise_rms_gain=math.sqrt(J))
            ref.update(decay_rate=float(g.decay_rate), L=g.L.tolist(), k=g.k.tolist())
        except SynthesisError as exc:
            ref.update(kind=exc.kind, reason=str(exc))
    names = getattr(sc.plant, "state_names", ()) or ()
    outs = getattr(sc.plant, "output_names", ()) or ()
    units = {"decay": "1/s", "noise_rms_gain": _gain_unit(names, outs, Ef, C.shape[0]), "sample_time": "s"}
    return DecayNoiseFront(sc.name, str(inp.plant_name), float(h_used) if h_used is not None else float("nan"),
                           grid, source, tuple(points), tuple(refused), ref, float(reach.bound),
                           reach.describe(), units, time.perf_counter() - t0)


def plot_decay_noise(front: DecayNoiseFront, path: Any, *, title: str | None = None,
                     overlays: Sequence[tuple[str, Any, Any]] = ()) -> Any:
    """The front in the house style: √J of each design and its certified bound against the
    certified decay (log decay axis, units on both axes), the refused decays marked on the axis, the ``min-gain`` reference point, and optional
    extra curves (``overlays``: (label, x, y), e.g. a closed-form floor).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = decay_noise_chart("thesis-6.5-rotating-arm", decays=[2.0, 20.0], reference=False)
    >>> plot_decay_noise(f, pathlib.Path(tempfile.mkdtemp()) / "front.png").exists()
    True
    """
    from workbench import style

    fig, axes = style.new_figure(width=6.4, height=4.2)
    ax = axes[0, 0]
    u = front.units.get("noise_rms_gain", "")
    if front.points:
        eps = [p.decay_rate for p in front.points]
        ax.plot(eps, front.gains(), "o-", color=style.COLORS[0], label="min-noise design (its √J)")
        ax.plot(eps, front.bounds(), "--", color=style.COLORS[0], lw=0.8, alpha=0.7, label="certified bound on √J")
    for label, x, y in overlays:
        ax.plot(x, y, color="k", lw=1.0, ls=":", label=label)
    ref = front.reference
    if ref is not None and ref.get("noise_rms_gain") is not None:
        ax.plot([ref["decay_rate"]], [ref["noise_rms_gain"]], "s", color=style.COLORS[1],
                label=f"min-gain at the main job's decay {ref['decay']:.3g} 1/s")
    if front.refused:
        ax.plot([r["decay"] for r in front.refused], [0.0] * len(front.refused), "x", color="tab:red",
                transform=ax.get_xaxis_transform(), clip_on=False, ms=8, label="refused decay (no design)")
    if not math.isinf(front.decay_bound):
        ax.axvline(front.decay_bound, color="tab:red", lw=0.8, ls="--", label="fixed-mode decay bound")
    if front.reason():
        import textwrap

        ax.text(0.5, 0.5, textwrap.fill(front.reason(), 60), transform=ax.transAxes, ha="center", va="center",
                fontsize=8, color="tab:red", bbox={"facecolor": "white", "edgecolor": "tab:red", "alpha": 0.9})
    from matplotlib import ticker

    ax.set_xscale("log")   # ticks at 1, 2, 5 per decade, plain numbers (a front spans one to three decades)
    ax.xaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())
    ax.set_xlabel("certified observer decay ε [1/s]")
    ax.set_ylabel(f"√J = RMS(ŵ − w) / RMS(noise) [{u}]")
    ax.set_title(title or f"{front.scenario}: decay-noise trade-off (noise sampled at h = {front.sample_time:.3g} s)",
                 fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    return style.save(fig, path)


def write_front(front: DecayNoiseFront, json_path: Any = None, png_path: Any = None) -> None:
    """Write the front's JSON and/or PNG atomically: both or neither (:class:`workbench.io.OutputSet`)."""
    from workbench.io import OutputSet, write_json

    outputs = OutputSet()
    outputs.add(json_path, lambda tmp: write_json(tmp, front.to_dict()))
    outputs.add(png_path, lambda tmp: plot_decay_noise(front, tmp))
    outputs.commit()


def sampled_noise_rms(scenario: Any, gains: Mapping[str, Any], *, sample_rate: float = 5000.0,
                      quantisation: float = 3.835e-5, t_end: float = 10.0, t_skip: float = 0.5,
                      moving: float = 1e-2) -> dict[str, Any]:
    """What the encoder noise does to an S5 design on the rig: RMS errors of a sampled run.

    The loop runs as the laboratory runs it (:func:`workbench.verify.simulation.sampled.simulate_sampled`:
    ZOH at ``sample_rate``, encoder step ``quantisation``, exact Filippov plant; deterministic, no
    random input) from the scenario's first initial condition for ``t_end`` seconds. From the
    states at the sample instants after ``t_skip`` (the start-up transient left out), split into
    moving (|w| > ``moving``) and at rest: the RMS of the velocity-estimate error E(x̂ − x), of the
    compensation's velocity argument error ŵ − w (ŵ = E x̂ + k(y_q − C x̂), y_q the quantised
    output), of the friction mismatch F̂ − F (F̂ = the compensation law at ŵ, held over the sample;
    F the plant's friction at w, or while stuck the equivalent force that holds it,
    (E A x + E B u)/(E B) with the held input u) and of the quantisation error y_q − y, and the
    simulated noise gain RMS(ŵ − w)/RMS(y_q − y) while moving (the quantity √J bounds for a white
    noise). One contact, one output.

    Returns
    -------
    dict
        ``vel_moving``, ``vel_rest`` [velocity unit], ``arg_moving``, ``arg_rest``, ``force_moving``,
        ``force_rest`` [force unit], ``noise_moving`` [output unit], ``gain_moving`` (simulated
        RMS ratio), ``n_moving``, ``n_rest`` (samples), ``status``, ``setup`` (what was run).

    Examples
    --------
    >>> r = sampled_noise_rms("thesis-6.5-rotating-arm", {}, t_end=1.0)   # the scenario's own gains
    >>> r["status"], r["n_moving"] + r["n_rest"]     # the samples at 0.5, 0.5002, ..., 1.0 s
    ('completed', 2501)
    """
    from workbench.models.friction import kernel_force
    from workbench.models.scenario import as_scenario
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.sampled import simulate_sampled

    sc = as_scenario(scenario)
    res = sc.resolve({}, gains=dict(gains) or None)
    plant = res.plant
    A, B, C, E = (np.atleast_2d(np.asarray(M, float)) for M in (plant.A, plant.B, plant.C, plant.E))
    n = A.shape[0]
    if C.shape[0] != 1 or B.shape[1] != 1:
        raise InputError(f"scenario: sampled_noise_rms measures one output and one contact; {sc.name} has "
                         f"{C.shape[0]} outputs")
    loop = closed_loop(res)
    k = float(np.ravel(res.gains["k"])[0])
    tr = simulate_sampled(res, initial_state(res, 0), float(t_end), sample_rate=float(sample_rate),
                          quantisation=float(quantisation))
    ts_all = np.asarray(tr.stats["sample_times"], float)
    u_all = np.asarray(tr.stats["u"], float).reshape(len(ts_all), -1)
    sel = (ts_all >= t_skip) & (ts_all <= float(tr.t[-1]))
    ts, u = ts_all[sel], u_all[sel, 0]
    z = tr.at(ts)
    x, xh = z[:, :n], z[:, n:2 * n]
    y = x @ C[0]
    yq = quantisation * np.floor(y / quantisation + 0.5) if quantisation > 0 else y
    w = x @ E[0]
    w_hat = xh @ E[0] + k * (yq - xh @ C[0])
    Fh = loop.comp_scale * np.asarray(kernel_force(np.asarray(loop.compensation), w_hat), float)
    eb = float(E[0] @ B[:, 0])
    F_eq = ((x @ A.T) @ E[0] + eb * u) / eb
    F = np.where(w != 0.0, np.asarray(kernel_force(np.asarray(loop.friction), w), float), F_eq)
    mov = np.abs(w) > moving

    def rms(v: np.ndarray, m: np.ndarray) -> float | None:
        return float(np.sqrt(np.mean(v[m] ** 2))) if np.any(m) else None

    ev, ew, ef, nq = xh @ E[0] - w, w_hat - w, Fh - F, yq - y
    arg_m, noise_m = rms(ew, mov), rms(nq, mov)
    return {"vel_moving": rms(ev, mov), "vel_rest": rms(ev, ~mov), "arg_moving": arg_m, "arg_rest": rms(ew, ~mov),
            "force_moving": rms(ef, mov), "force_rest": rms(ef, ~mov), "noise_moving": noise_m,
            "gain_moving": None if not arg_m or not noise_m else arg_m / noise_m,
            "n_moving": int(np.sum(mov)), "n_rest": int(np.sum(~mov)), "status": str(tr.status),
            "setup": {"sample_rate_hz": float(sample_rate), "quantisation": float(quantisation), "t_end_s": float(t_end),
                      "t_skip_s": float(t_skip), "moving_threshold": float(moving), "x0_index": 0,
                      "random_seed": None}}
