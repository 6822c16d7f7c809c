"""The ``workbench identify`` and ``workbench experiment`` commands as library functions.

Each returns the text to print (JSON or a short summary) and an
:class:`~workbench.io.OutputSet` of the files to write (all or nothing; the CLI commits it and
prints). Schemas in ``docs/cli.md``.
"""
from __future__ import annotations

import json
import math
import pathlib
from typing import Any

from workbench.identify.core import covariance_lags_text
from workbench.errors import DataError
from workbench.io import OutputSet, json_default, write_json, write_text

__all__ = ["run_identify", "run_experiment", "parse_speeds", "parse_delta"]

METHODS = ("idim-ls", "output-error")


def parse_delta(text: str | None) -> float | None:
    """``--delta``: ``None``/``"free"`` → estimated; a number > 0 → fixed."""
    if text is None or str(text).strip().lower() == "free":
        return None
    try:
        d = float(text)
    except ValueError:
        raise DataError(f"--delta: expected a number or 'free', got {text!r}") from None
    if not (math.isfinite(d) and d > 0):
        raise DataError(f"--delta: expected a number > 0, got {text!r}")
    return d


def parse_speeds(text: str) -> list[float]:
    """``--speeds``: ``V1,V2,...`` or ``LO:HI:N`` (N log-spaced speeds)."""
    from workbench.identify.experiment import log_speeds

    t = str(text).strip()
    try:
        if ":" in t:
            lo, hi, n = t.split(":")
            return log_speeds(float(lo), float(hi), int(n))
        return [float(x) for x in t.split(",") if x.strip()]
    except ValueError:
        raise DataError(f"--speeds: expected V1,V2,... or LO:HI:N, got {text!r}") from None


def run_identify(data: str, *, out_dir: str | None = None, columns: str | None = None, input_gain: str = "1",
                 law: str = "auto", delta: str | None = None, cutoff: float | None = None, v_min: float | None = None,
                 loop: str | None = None, method: str = "idim-ls", rotary: bool = False,
                 scenario_out: str | None = None, json_out: bool = False,
                 instrument: str = "auto") -> tuple[str, OutputSet]:
    """Identify from the file ``data`` (see ``workbench identify --help``)."""
    import dataclasses

    from workbench.identify.core import identify
    from workbench.identify.data import load_record
    from workbench.identify.loop import parse_loop
    from workbench.identify import outputs as O

    if method not in METHODS:
        raise DataError(f"--method: {method!r} is not available (choose from {', '.join(METHODS)})")
    for path, ext in ((scenario_out, ".toml"),):
        if path is not None and not str(path).lower().endswith(ext):
            raise DataError(f"--scenario-out: expected a file name ending in {ext}, got {path!r}")
    from workbench.identify.fit import LAWS

    if law != "auto" and law not in LAWS:       # before reading the file
        raise DataError(f"--law: unknown law {law!r} (choose from auto, {', '.join(LAWS)})")
    d = parse_delta(delta)
    rec = load_record(data, columns, input_gain)
    lp = parse_loop(loop, rec.input_gain)
    if lp is not None and rec.reference is None:
        raise DataError("--loop: the replay needs the reference column (--columns ...,reference=NAME)")
    if method == "output-error" and lp is None:
        raise DataError("--method output-error: needs the recorded loop (--loop kp=...,kv=...) and a reference column")
    res = identify(rec, law=law, delta=d, cutoff_hz=cutoff, v_min=v_min, rotary=rotary, instrument=instrument)
    if method == "output-error":
        from workbench.identify.output_error import refine_output_error

        res = refine_output_error(res, lp)
    run = summary = None
    if lp is not None:
        summary, run = O.replay(res, lp)
        res = dataclasses.replace(res, replay=summary)
    doc = res.to_dict()
    outs = OutputSet()
    toml_text = None
    if scenario_out or out_dir:
        toml_text = O.scenario_toml(res, name=f"identified-{pathlib.Path(data).stem}", loop=lp)
    if out_dir:
        dd = pathlib.Path(out_dir)
        if dd.exists() and not dd.is_dir():
            raise DataError(f"-o: {out_dir!r} exists and is not a directory")
        files = {"identification": str(dd / "identification.json"), "scenario": str(dd / "scenario.toml"),
                 "plots": {"friction_map": str(dd / "friction_map.png"), "residuals": str(dd / "residuals.png")}}
        outs.add(dd / "friction_map.png", lambda tmp: O.plot_friction_map(res, tmp))
        outs.add(dd / "residuals.png", lambda tmp: O.plot_residuals(res, tmp))
        if run is not None:
            files["plots"]["replay"] = str(dd / "replay.png")
            outs.add(dd / "replay.png", lambda tmp: O.plot_replay(res, run, summary, tmp))
        outs.add(dd / "scenario.toml", lambda tmp: write_text(tmp, toml_text))
        doc["files"] = files
        outs.add(dd / "identification.json", lambda tmp: write_json(tmp, doc))
    if scenario_out:
        outs.add(scenario_out, lambda tmp: write_text(tmp, toml_text))
        doc.setdefault("files", {})["scenario_out"] = str(scenario_out)
    if json_out:
        return json.dumps(doc, indent=2, default=json_default), outs
    lines = [f"{rec.source}: {rec.n} samples at {rec.sample_rate:.6g} Hz; law {res.law} (requested {law})"]
    for p in res.parameters.values():
        if p.identifiable and p.value is not None:
            lines.append(f"  {p.name:7s} = {p.value:.6g} [{p.low:.6g}, {p.high:.6g}] {p.unit}")
        else:
            lines.append(f"  {p.name:7s}   {p.reason}")
    f = res.fit
    lines.append(f"  fit: rms residual {f['rms_residual']:.4g}, lag-1 autocorrelation "
                 f"{f['residual_lag1_autocorrelation']:.3f}, {covariance_lags_text(f)}, cutoff {f['cutoff_hz']:.4g} Hz")
    for fb in f["fallbacks"]:
        lines.append(f"  fell back from {fb['law']}: {fb['reason']}")
    sb = f.get("sector_bound") or {}
    if sb and not sb.get("finite"):
        lines.append(f"  no finite sector bound: {sb.get('reason')}; {sb.get('what_to_do', '')}")
    if summary is not None:
        lines.append(f"  replay: rms position error {summary['rms_position_error']:.4g}, velocity "
                     f"{summary['rms_velocity_error']:.4g}, force {summary['rms_force_error']:.4g}")
    for k in ("files",):
        if k in doc:
            lines.append(f"  wrote {', '.join(_flat(doc['files']))}")
    return "\n".join(lines), outs


def _flat(d: Any) -> list[str]:
    if isinstance(d, dict):
        return [x for v in d.values() for x in _flat(v)]
    return [str(d)]


def run_experiment(speeds: str, output: str, *, segment: float = 1.0, dwell: float = 0.5,
                   accel: float | None = None, rate: float = 1000.0, json_out: bool = False) -> tuple[str, OutputSet]:
    """The reference CSV of :func:`workbench.identify.experiment.experiment_reference`."""
    from workbench.identify.experiment import experiment_reference

    ref = experiment_reference(parse_speeds(speeds), segment_s=segment, dwell_s=dwell, accel=accel, sample_rate=rate)
    outs = OutputSet()
    text = ref.to_csv()
    outs.add(output, lambda tmp: write_text(tmp, text))
    info = {"schema": "workbench.experiment/1", "output": str(output), "speeds": list(ref.speeds),
            "samples": int(ref.t.size), "duration_s": float(ref.t[-1]), "sample_rate_hz": float(rate),
            "segment_s": segment, "dwell_s": dwell, "columns": ["t", "reference", "velocity", "acceleration"]}
    if json_out:
        return json.dumps(info, indent=2), outs
    return (f"wrote {output}: {info['samples']} samples, {info['duration_s']:.4g} s, speeds "
            f"{', '.join(f'{s:.3g}' for s in ref.speeds)} both directions"), outs
