"""Suite-wide set-up: the content-keyed cache of :mod:`workbench.cache` lives in a temporary
folder of this run (set before any test or subprocess starts, removed at the end), so the suite
never reads or writes the user's cache and never depends on what is in it."""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile

_CACHE = tempfile.mkdtemp(prefix="wb-test-cache-")
os.environ["WORKBENCH_CACHE_DIR"] = _CACHE
os.environ.pop("WORKBENCH_CACHE", None)
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
