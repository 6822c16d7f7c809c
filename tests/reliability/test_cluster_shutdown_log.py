"""A sweep that lost its Dask cluster prints one error line: asyncio's "Task exception was never
retrieved" for the client's gathers that ended with ``distributed.client.AllExit`` (logged when
the task is collected, possibly at interpreter exit) is not printed; any other never-retrieved
task exception still is.

The scenario of the real fault (a cluster killed mid-sweep) is in ``test_dask_faults.py``; it
shows this record only when the task is collected at a particular moment, so here the record is
produced directly, in a subprocess, by an asyncio task that raises and is never awaited.
"""
from __future__ import annotations

import subprocess
import sys

import pytest

SCRIPT = r"""
import asyncio, gc, sys
from distributed.client import AllExit
from workbench.sweep import _QuietLogs

_QuietLogs(True).restore()      # what a distributed sweep does; the filter outlives it

async def fails(exc):
    raise exc

async def main(exc):
    asyncio.ensure_future(fails(exc))
    await asyncio.sleep(0.01)

asyncio.run(main(AllExit() if sys.argv[1] == "allexit" else ValueError("other")))
gc.collect()
print("done", flush=True)
"""


@pytest.mark.parametrize("kind, printed", [("allexit", False), ("other", True)])
def test_only_the_clients_allexit_tasks_are_silenced(kind, printed):
    out = subprocess.run([sys.executable, "-c", SCRIPT, kind], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "done"
    assert ("Task exception was never retrieved" in out.stderr) is printed, out.stderr[-2000:]
