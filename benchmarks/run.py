"""Benchmark harness: ``make bench`` runs every ``benchmarks/bench_*.py``.

Each module defines ``run() -> list[dict]``; every entry has ``name``, ``baseline``,
``time_s``, ``baseline_time_s``, ``ratio`` (baseline time / our time) and ``accuracy``
(how the two results compare), all measured in the same run. The table is printed and
written to ``benchmarks/results.json`` and, as the page a reader opens, ``benchmarks/RESULTS.md``
(with the machine it ran on: a time is only comparable with the baseline of the same run).
"""
from __future__ import annotations

import datetime
import importlib
import json
import os
import pathlib
import platform
import sys

REQUIRED = ("name", "baseline", "time_s", "baseline_time_s", "ratio", "accuracy")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    here = pathlib.Path(__file__).parent
    names = sorted(p.stem for p in here.glob("bench_*.py"))
    if argv:
        names = [n for n in names if any(a in n for a in argv)]
    entries: list[dict] = []
    for name in names:
        mod = importlib.import_module(f"benchmarks.{name}")
        for entry in mod.run():
            missing = [k for k in REQUIRED if k not in entry]
            if missing:
                raise SystemExit(f"benchmark {name}: entry lacks {missing}")
            entries.append(entry)
            print(f"{entry['name']:<48} {entry['time_s']:>10.4f} s  vs {entry['baseline']:<34}"
                  f" {entry['baseline_time_s']:>10.4f} s  ratio {entry['ratio']:>8.1f}x  | {entry['accuracy']}",
                  flush=True)
    out = here / "results.json"
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(entries, indent=2, default=float))
    tmp.replace(out)
    md = here / "RESULTS.md"
    tmp = md.with_suffix(".md.tmp")
    tmp.write_text(results_markdown(entries))
    tmp.replace(md)
    print(f"wrote {out} and {md}")
    return 0


def results_markdown(entries: list[dict]) -> str:
    """``benchmarks/RESULTS.md``: one row per entry, with when and where it was measured."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# Benchmark results",
        "",
        "Written by `make bench` (`benchmarks/run.py`); do not edit. Each time is compared with a",
        "baseline measured in the same run on the same machine; only the ratio carries over.",
        "",
        f"Measured {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on "
        f"{platform.machine()}, {os.cpu_count()} CPUs, load {load:.2f}, Python {platform.python_version()}.",
        "",
        "| benchmark | time [s] | baseline | baseline time [s] | ratio | accuracy |",
        "|---|---:|---|---:|---:|---|",
    ]
    for e in entries:
        cells = [str(e["name"]), f"{float(e['time_s']):.4g}", str(e["baseline"]),
                 f"{float(e['baseline_time_s']):.4g}", f"{float(e['ratio']):.3g}×", str(e["accuracy"])]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
