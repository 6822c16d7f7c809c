"""Report of the hostile cases of the reliability suite: the classes tried and their counts.

``python -m tests.reliability.hostile_report`` collects ``tests/reliability`` (pytest
``--collect-only``, nothing runs) and counts the collected test cases per class of fault (a fuzz
test counts once, whatever its number of examples), from the test names (the table
:data:`CLASSES`); a case no class names is counted under its file.
"""
from __future__ import annotations

import collections
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: class of hostile input or fault → pattern of the test names that try it
CLASSES: dict[str, str] = {
    "results cut by the wall-time budget (incomplete, kept, start-up and synthesis counted)":
        r"budget|cut_by|incomplete|start_up|synthesis_that|stiff|horizon",
    "zero or unobservable output matrices": r"zero_output|unobservable",
    "damaged or unusable numba cache (.nbi/.nbc, no folder, ulimit -f)": r"numba",
    "damaged or special cache entries (FIFO, /dev/zero, huge, user files)": r"special_or_huge|fifo_entry|pruning|cache",
    "lost Dask workers and schedulers (retried, or a clear error)": r"lost_cluster|lost_worker",
    "sweep resume from partial or duplicated files": r"resume",
    "huge integers in gain sets and scenarios": r"digit|huge_integers",
    "terminal control sequences in user text": r"control_seq|markup",
    "API misuse (wrong types, out-of-range counts and tolerances)": r"api_misuse|get_plant|gain_set_path",
    "long horizons and memory (sampled point cap)": r"sampled",
    "gain-set fuzzing and malformed gain sets": r"gainset|gain_set",
    "scenario fuzzing and malformed scenarios": r"scenario|state_name|p_contact|prefixed",
    "expressions": r"expression",
    "signals, killed processes, atomic output sets, paths": r"atomic|interrupt|signal|sigkill|killed|path|output|stag",
    "numerical extremes and determinism": r"numeric|determin|zeno|limit|json_values|propert",
    "comparison without compensation": r"without_compensation",
    "unclear messages": r"unclear|quiet",
}


def counts(paths: list[str] | None = None) -> dict[str, int]:
    """Collected cases per class (``paths``: test files or folders, default tests/reliability)."""
    proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-o", "addopts=", *(paths or ["tests/reliability"])],
                          capture_output=True, text=True, cwd=ROOT)
    ids = [ln for ln in proc.stdout.splitlines() if "::" in ln]
    out: collections.Counter[str] = collections.Counter()
    for node in ids:
        name = node.split("::")[-1].lower()
        cls = next((c for c, pat in CLASSES.items() if re.search(pat, name)),
                   f"other ({pathlib.Path(node.split('::')[0]).stem})")
        out[cls] += 1
    return dict(out)


def main() -> int:
    table = counts(sys.argv[1:] or None)
    width = max(map(len, table), default=10)
    for cls, n in sorted(table.items(), key=lambda kv: -kv[1]):
        print(f"{cls:<{width}}  {n:>5}")
    print(f"{'total':<{width}}  {sum(table.values()):>5}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
