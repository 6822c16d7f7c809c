"""Suite-wide set-up.

* The content-keyed cache of :mod:`workbench.cache` lives in a temporary folder of this run (set
  before any test or subprocess starts, removed at the end), so the suite never reads or writes
  the user's cache and never depends on what is in it.
* Two tiers, chosen only by the command line (never by the environment, so ``make test`` on a
  laptop runs exactly what CI runs):

  - the **quick tier** (default; ``make test``, ``.ci/run``): ``WORKBENCH_QUICK=1`` for this
    process and every subprocess (coarser searches, the same checks), and tests marked
    ``full`` are skipped;
  - the **full tier** (``pytest --all``; ``make test-all``): full-size searches
    (``WORKBENCH_QUICK=0``) and every test, the ``full`` ones included.
"""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import pytest

_CACHE = tempfile.mkdtemp(prefix="wb-test-cache-")
os.environ["WORKBENCH_CACHE_DIR"] = _CACHE
os.environ.pop("WORKBENCH_CACHE", None)
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--all", action="store_true", default=False,
                     help="the full tier: full-size searches and the tests marked 'full' "
                          "(make test-all); default: the quick tier CI runs (make test)")


def pytest_configure(config: pytest.Config) -> None:
    # before collection, so test modules and the conftests below see the tier's setting
    os.environ["WORKBENCH_QUICK"] = "0" if config.getoption("--all") else "1"


def pytest_report_header(config: pytest.Config) -> str:
    if config.getoption("--all"):
        return "workbench tier: full (--all; WORKBENCH_QUICK=0, 'full' tests included)"
    return "workbench tier: quick (WORKBENCH_QUICK=1, 'full' tests skipped; --all for everything)"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--all"):
        return
    skip = pytest.mark.skip(reason="full tier only: run with --all (make test-all)")
    for item in items:
        if "full" in item.keywords:
            item.add_marker(skip)
