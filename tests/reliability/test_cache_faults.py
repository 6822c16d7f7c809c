"""Caches under faults: the content-keyed cache deletes only its own files and survives special
files (FIFOs, links to /dev/zero, oversized entries); a damaged or unusable numba cache costs a
recompilation, never the run.
"""
from __future__ import annotations

import os
import pathlib

import pytest

from .conftest import cli


# ------------------------------------------------------------------ the content-keyed cache
@pytest.fixture
def cache_folder(tmp_path, monkeypatch) -> pathlib.Path:
    from workbench import cache

    d = tmp_path / "cache"
    d.mkdir()
    monkeypatch.setenv(cache.ENV_DIR, str(d))
    monkeypatch.delenv(cache.ENV_SWITCH, raising=False)
    return d


def test_pruning_never_deletes_a_users_files(cache_folder, monkeypatch):
    """The folder holds the user's own ``*.pkl`` files (older than every entry) and a file that
    only looks like an entry in a subfolder; pruning removes entries, never those."""
    from workbench import cache

    mine = [cache_folder / "results.pkl", cache_folder / "model-v2.pkl",
            cache_folder / ("unit-" + "0" * 39 + ".pkl")]          # 39 hex digits: not an entry name
    sub = cache_folder / "keep"
    sub.mkdir()
    mine.append(sub / ("unit-" + "a" * 40 + ".pkl"))
    for i, p in enumerate(mine):
        p.write_bytes(b"user data %d" % i)
        os.utime(p, ns=(1, 1))                                     # the oldest files of the folder
    monkeypatch.setattr(cache, "MAX_ENTRIES", 6)
    for i in range(20):
        cache.cached("unit", [i], lambda: i)
    assert all(p.read_bytes().startswith(b"user data") for p in mine)
    entries = [p for p in cache_folder.iterdir() if cache.ENTRY_NAME.fullmatch(p.name)]
    assert 3 <= len(entries) <= 6                                  # the cache still prunes itself


def _fifo(path: pathlib.Path) -> None:
    os.mkfifo(path)


def _dev_zero(path: pathlib.Path) -> None:
    path.symlink_to("/dev/zero")


def _huge(path: pathlib.Path) -> None:
    from workbench import cache

    with open(path, "wb") as fh:                                   # sparse: no disk used
        fh.truncate(cache.MAX_ENTRY_BYTES + 1)


@pytest.mark.parametrize("make", [_fifo, _dev_zero, _huge], ids=["fifo", "symlink-dev-zero", "huge"])
def test_a_special_or_huge_entry_is_skipped_with_one_warning(cache_folder, make, capfd):
    """The entry's file is a FIFO (an open would block forever), a link to /dev/zero (a read
    would never end) or a sparse file above the size limit: the result is rebuilt at once,
    with one warning line naming the entry, and the entry is replaced by a real one."""
    from workbench import cache

    from .conftest import time_limit

    path = cache.entry_path("unit", ["special", make.__name__])
    make(path)
    with time_limit(20, "a cached() call on a special entry"):
        assert cache.cached("unit", ["special", make.__name__], lambda: 42) == 42
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("warning: ")]
    assert len(lines) == 1 and str(path) in lines[0], err
    assert path.is_file() and not path.is_symlink() and path.stat().st_size < 1000
    assert cache.cached("unit", ["special", make.__name__], lambda: -1) == 42   # now a real entry


def test_cli_runs_on_with_a_fifo_entry_in_the_cache(tmp_path):
    """``workbench scenarios`` with every entry it would read replaced by a FIFO: exit 0, output
    as without the cache."""
    env_dir = tmp_path / "c"
    base = cli("scenarios", "--json", env={"WORKBENCH_CACHE_DIR": str(env_dir)})
    assert base.returncode == 0, base.stderr
    for p in list(env_dir.iterdir()):
        p.unlink()
        os.mkfifo(p)
    proc = cli("scenarios", "--json", env={"WORKBENCH_CACHE_DIR": str(env_dir)}, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == base.stdout
    assert "not a regular file" in proc.stderr


# ----------------------------------------------------------------- numba's on-disk cache
_KERNEL = '''
from workbench.verify.simulation._kernels import njit

@njit(cache=True)
def twice(x):
    return 2.0 * x

print(twice(21.0))
'''


def _run_kernel(folder: pathlib.Path, env: dict[str, str], limit_kb: int | None = None):
    import subprocess
    import sys

    script = folder / "kern.py"
    if not script.exists():
        script.write_text(_KERNEL)
    cmd = [sys.executable, str(script)]
    if limit_kb is not None:
        cmd = ["bash", "-c", f"ulimit -f {limit_kb}; exec {sys.executable} {script}"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=folder,
                          env=os.environ | {"PYTHONPATH": str(pathlib.Path(__file__).resolve().parents[2])} | env)


def _warnings(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("warning: ")]


def _damage(kind: str, files: list[pathlib.Path]) -> None:
    for f in files:
        if kind.startswith("truncate"):
            f.write_bytes(f.read_bytes()[:10])
        elif kind.startswith("garbage"):
            f.write_bytes(os.urandom(300))
        else:
            f.write_bytes(b"")


@pytest.mark.parametrize("kind", ["truncate-nbi", "garbage-nbi", "empty-nbi", "truncate-nbc", "empty-nbc",
                                  "garbage-nbc"])
def test_a_damaged_numba_cache_is_compiled_again_with_one_warning(tmp_path, kind):
    """numba raises UnpicklingError/EOFError on a damaged index (.nbi) or data file (.nbc) of a
    ``cache=True`` kernel: the kernels of workbench (``_kernels.njit``) treat it as a miss —
    the run goes on (same result), one warning line, and the next run finds a sound entry."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    first = _run_kernel(tmp_path, env)
    assert first.returncode == 0 and first.stdout.strip() == "42.0", first.stderr
    files = sorted((tmp_path / "numba").rglob("*." + kind.split("-")[1]))
    assert files, "numba wrote no cache file"
    _damage(kind, files)
    second = _run_kernel(tmp_path, env)
    assert second.returncode == 0 and second.stdout.strip() == "42.0", second.stderr
    lines = _warnings(second.stderr)
    assert len(lines) == 1 and "damaged" in lines[0], second.stderr
    third = _run_kernel(tmp_path, env)
    assert third.returncode == 0 and not _warnings(third.stderr), third.stderr   # repaired


def test_no_usable_numba_cache_folder_compiles_in_memory(tmp_path):
    """No locator (numba finds no writable folder: ``RuntimeError: cannot cache function``) and a
    folder whose writes fail (``ulimit -f``: ``[Errno 27] File too large``): exit 0, the
    result, one warning line each."""
    nolocator = _run_kernel(tmp_path, {"NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator",
                                       "NUMBA_CACHE_DIR": "/dev/null/numba"})
    assert nolocator.returncode == 0 and nolocator.stdout.strip() == "42.0", nolocator.stderr
    assert len(_warnings(nolocator.stderr)) == 1, nolocator.stderr
    limited = _run_kernel(tmp_path, {"NUMBA_CACHE_DIR": str(tmp_path / "small")}, limit_kb=1)
    assert limited.returncode == 0 and limited.stdout.strip() == "42.0", limited.stderr
    lines = _warnings(limited.stderr)
    assert len(lines) == 1 and "cannot be written" in lines[0], limited.stderr
