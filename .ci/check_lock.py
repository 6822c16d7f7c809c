"""Fail if the environment CI is about to test differs from requirements.lock.

`make test` installs from the lock; this check makes sure that what ran is what users get
(issue 11): every pinned distribution is installed at exactly the pinned version.
"""
from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def main() -> int:
    lock = Path(__file__).resolve().parent.parent / "requirements.lock"
    pins = {}
    for line in lock.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+)==([^\s;]+)", line)
        if m:
            pins[canonical(m.group(1))] = m.group(2)
    installed = {canonical(d.metadata["Name"]): d.version for d in metadata.distributions()}
    bad = [f"{n}: lock {v}, installed {installed.get(n, 'missing')}"
           for n, v in sorted(pins.items()) if installed.get(n) != v]
    if bad:
        print("environment differs from requirements.lock:\n  " + "\n  ".join(bad))
        return 1
    print(f"environment matches requirements.lock ({len(pins)} pinned distributions)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
