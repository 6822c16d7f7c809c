"""Check the lock files and the environment CI is about to test.

Three lock files, one set of versions: ``requirements.lock`` (the runtime, installed by
``make demo``), ``requirements-dev.lock`` (runtime + test tools, ``make test``) and
``requirements-docs.lock`` (runtime + test + site tools, ``make docs``; the set CI tests).

Checks, in order:

1. consistency: a package pinned in two lock files has the same version in both; the runtime
   lock holds every ``[project]`` dependency and the dev/docs locks every dependency of their
   extras (so ``make demo`` really installs what the workbench imports);
2. unless ``--consistency-only``: every distribution pinned in the given lock files (default: all
   three) is installed at exactly the pinned version.

Usage: ``python .ci/check_lock.py [--consistency-only] [LOCK ...]``; exit status 1 on any
difference, each one listed.
"""
from __future__ import annotations

import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: lock file -> the pyproject dependency groups it must hold ("" = [project] dependencies)
LOCKS = {
    "requirements.lock": ("",),
    "requirements-dev.lock": ("", "dev"),
    "requirements-docs.lock": ("", "dev", "docs"),
}


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(lock: Path) -> dict[str, str]:
    """The ``name==version`` lines of a lock file, by canonical name."""
    out = {}
    for line in lock.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+)==([^\s;#]+)", line)
        if m:
            out[canonical(m.group(1))] = m.group(2)
    return out


def requirement_names(group: str) -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = project["dependencies"] if group == "" else project["optional-dependencies"][group]
    return [canonical(re.match(r"[A-Za-z0-9_.\-]+", r).group(0)) for r in reqs]


def consistency_problems(root: Path = ROOT) -> list[str]:
    """Differences between the three lock files and between each lock and pyproject.toml."""
    bad = []
    by_lock = {name: pins(root / name) for name in LOCKS}
    seen: dict[str, tuple[str, str]] = {}
    for lock, pinned in by_lock.items():
        for pkg, version in pinned.items():
            if pkg in seen and seen[pkg][1] != version:
                bad.append(f"{pkg}: {seen[pkg][0]} pins {seen[pkg][1]}, {lock} pins {version}")
            seen.setdefault(pkg, (lock, version))
        for group in LOCKS[lock]:
            for req in requirement_names(group):
                if req not in pinned:
                    where = "[project] dependencies" if group == "" else f"[{group}] extra"
                    bad.append(f"{lock} lacks {req} (of the {where} in pyproject.toml)")
    return bad


def main(argv: list[str]) -> int:
    consistency_only = "--consistency-only" in argv
    locks = [a for a in argv if not a.startswith("--")] or list(LOCKS)
    bad = consistency_problems()
    if bad:
        print("the lock files disagree:\n  " + "\n  ".join(bad))
        return 1
    print(f"lock files consistent ({', '.join(LOCKS)})")
    if consistency_only:
        return 0
    installed = {canonical(d.metadata["Name"]): d.version for d in metadata.distributions()}
    wanted: dict[str, str] = {}
    for lock in locks:
        wanted |= pins(ROOT / lock)
    bad = [f"{n}: lock {v}, installed {installed.get(n, 'missing')}"
           for n, v in sorted(wanted.items()) if installed.get(n) != v]
    if bad:
        print(f"environment differs from {', '.join(locks)}:\n  " + "\n  ".join(bad))
        return 1
    print(f"environment matches {', '.join(locks)} ({len(wanted)} pinned distributions)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
