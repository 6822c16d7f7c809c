"""numba's on-disk cache keys a kernel by its own file only (a hash of that file's source), so a
kernel that inlines rules from another file (``_event_loop.run_chunk`` calls ``_kernels``' and
``_units``' functions) would load stale machine code after that other file changed — silently
wrong results until the cache is cleared.  Every kernel's key also holds the digest of all the
kernel sources (the key of the compiled module, ``aot.source_digest``), so a change of any of
them recompiles every kernel.
"""
from __future__ import annotations

import pytest

from workbench.verify.simulation import _event_loop as L
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation import _sampled_kernel as SK
from workbench.verify.simulation import _units as KU
from workbench.verify.simulation.aot import source_digest


@pytest.mark.parametrize("kernel", [L.run_chunk, K.handle_event, K.hold_margins, KU.classify_p, KU.handle,
                                    SK.sampled_block],
                         ids=lambda d: f"{d.py_func.__module__.rsplit('.', 1)[-1]}.{d.py_func.__name__}")
def test_every_kernel_cache_key_holds_the_digest_of_all_kernel_sources(kernel):
    stamp = kernel._cache._cache_file._source_stamp
    assert isinstance(stamp, tuple) and stamp[-1] == source_digest()


def test_the_digest_covers_the_files_the_event_loop_inlines():
    from workbench.verify.simulation.aot import _sources

    names = {p.name for p in _sources()}
    assert {"_kernels.py", "_units.py", "_event_loop.py", "_sampled_kernel.py", "friction.py"} <= names
