"""Benchmark harness: ``make bench`` runs every ``benchmarks/bench_*.py``.

Each module defines ``run() -> list[dict]``; every entry has ``name``, ``baseline``,
``time_s``, ``baseline_time_s``, ``ratio`` (baseline time / our time) and ``accuracy``
(how the two results compare), all measured in the same run. The table is printed and
written to ``benchmarks/results.json``.
"""
from __future__ import annotations

import importlib
import json
import pathlib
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
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
