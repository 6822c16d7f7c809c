"""A content-keyed disk cache of what a command would otherwise rebuild every call.

Hand-written on the standard library (``hashlib``, ``pickle``): no library keys a cache by the
source code that produced an entry, which is what lets this one invalidate itself.

What it holds: results that are pure functions of their inputs and of the code, and that cost
far more to rebuild than to read — the listings of the library plants and the built-in
scenarios (the Furuta pendulum is derived from its Lagrangian with sympy), the data of
``workbench describe`` (symbolic closed loop, numeric plant, sector bounds), the numeric set-ups
of ``workbench simulate`` (closed loop, initial state, horizon, labels) and ``workbench
synthesize`` (the plant as plain numbers: a warm call of either imports no sympy), the code lambdify
generates for the closed-loop matrices of a structure and plant (a warm process neither derives
the loop nor lambdifies it: ``verify.simulation.assemble``) and the seeded quasi-random unit
points of the limit-cycle search (no ``scipy.stats`` import: ``verify.orbits.search``). Never
the work a command is asked to do (simulations, searches, syntheses): those run every time.

Where
    ``$WORKBENCH_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/workbench``, else
    ``~/.cache/workbench``. Clearing it is deleting the folder; it is rebuilt on demand. It
    holds at most :data:`MAX_ENTRIES` entries (a write beyond removes the oldest half).
Off
    ``WORKBENCH_CACHE=0`` (or ``false``, ``no``, ``off``): every result is rebuilt and nothing is
    read or written.
Keys
    The SHA-256 of the entry's kind, its inputs (the caller's ``parts``: a scenario's name or the
    bytes of its file, the parameter overrides, ...), a digest of every source file of the
    ``workbench`` package (``*.py`` and the built-in ``*.toml``: any change of the code or of a
    built-in scenario misses every entry), the installed distributions (the names of the
    ``*.dist-info`` folders beside numpy: an upgrade of sympy, numpy or python-control misses
    every entry) and the Python version.
Entries
    One file per key, ``<kind>-<key>.pkl``: a header with the SHA-256 of the payload, then the
    pickle. Written to a temporary file in the same folder and renamed into place (atomic:
    concurrent processes never see half an entry). An entry that cannot be read, fails its
    checksum or does not unpickle is ignored, rebuilt and overwritten; one that is not a regular
    file (a FIFO, a device, a link to ``/dev/zero``) or is larger than :data:`MAX_ENTRY_BYTES` is
    never read: it is skipped with one warning line on stderr and rebuilt. A folder that cannot
    be written only costs the rebuild. Pruning removes only files of the entry name pattern
    (:data:`ENTRY_NAME`) in the cache folder: never another file that happens to be there. Only results are stored: a build that raises stores nothing,
    so errors are reported from the real code path every time.

Like numba's cache in ``__pycache__``, the entries are pickles: keep the folder writable by you
only (the default is inside your home directory).
"""
from __future__ import annotations

import hashlib
import json
import os
import pathlib
import pickle
import re
import stat
import sys
import tempfile
import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["ENV_DIR", "ENV_SWITCH", "MAX_ENTRIES", "MAX_ENTRY_BYTES", "ENTRY_NAME", "notice", "cache_dir", "enabled", "entry_key", "entry_path", "cached", "file_part"]

#: environment variable naming the cache folder
ENV_DIR = "WORKBENCH_CACHE_DIR"
#: environment variable switching the cache off (``0``, ``false``, ``no``, ``off``)
ENV_SWITCH = "WORKBENCH_CACHE"
#: the workbench package folder (its sources are part of every key)
_ROOT = pathlib.Path(__file__).resolve().parent
_MAGIC = b"workbench-cache/1 "
#: largest input file whose bytes go into a key (a scenario file is at most 1 MB)
_MAX_FILE = 1_000_000
#: most entries kept: beyond, a write removes the least recently written half (entries of old
#: code versions are never read again; each is a few kB)
MAX_ENTRIES = 2000
#: largest entry file that is read (an entry is a few kB to a few MB)
MAX_ENTRY_BYTES = 64 * 2**20
#: the name of every file the cache writes, ``<kind>-<40 hex digits>.pkl`` (pruning removes
#: only these)
ENTRY_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9-]*-[0-9a-f]{40}\.pkl")
_NOTICED: set[str] = set()


def notice(text: str, key: str | None = None) -> None:
    """Write ``warning: <text>`` as one line on stderr, once per process and ``key`` (default:
    the text): a cache that is skipped. Never stdout, so ``--json`` stays clean.

    Examples
    --------
    >>> notice("the cache folder /x cannot be written: running uncached")  # doctest: +SKIP
    """
    line = " ".join(str(text).split())
    if (key or line) in _NOTICED:
        return
    _NOTICED.add(key or line)
    try:
        sys.stderr.write(f"warning: {line}\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):   # closed or missing stderr
        pass


def enabled() -> bool:
    """False when ``WORKBENCH_CACHE`` switches the cache off."""
    return os.environ.get(ENV_SWITCH, "1").strip().lower() not in ("0", "false", "no", "off")


def cache_dir() -> pathlib.Path:
    """The cache folder: ``$WORKBENCH_CACHE_DIR``, ``$XDG_CACHE_HOME/workbench`` or
    ``~/.cache/workbench`` (not created here)."""
    env = os.environ.get(ENV_DIR)
    if env:
        return pathlib.Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = pathlib.Path(xdg).expanduser() if xdg else pathlib.Path.home() / ".cache"
    return base / "workbench"


def _source_digest() -> str:
    """SHA-256 over the relative path and bytes of every ``*.py`` and ``*.toml`` of the package."""
    h = hashlib.sha256()
    files = sorted(p for pattern in ("*.py", "*.toml") for p in _ROOT.rglob(pattern)
                   if "__pycache__" not in p.parts)
    for p in files:
        h.update(str(p.relative_to(_ROOT)).encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _dependency_stamp() -> list[str]:
    """Python version and the installed distributions (``*.dist-info`` names beside numpy)."""
    import numpy

    site = pathlib.Path(numpy.__file__).resolve().parent.parent
    try:
        dists = sorted(n for n in os.listdir(site) if n.endswith(".dist-info"))
    except OSError:
        dists = []
    return [sys.version, str(site), *dists]


def _canon(obj: Any) -> Any:
    """JSON fallback for the parts of a key: tuples and sets as lists, anything else by repr."""
    if isinstance(obj, (set, frozenset)):
        return sorted(obj, key=repr)
    if isinstance(obj, bytes):
        return hashlib.sha256(obj).hexdigest()
    return repr(obj)


def entry_key(kind: str, parts: Any) -> str:
    """The key of an entry: SHA-256 of ``kind``, ``parts`` (JSON, floats exact), the package
    sources and the installed distributions."""
    text = json.dumps([kind, parts, _source_digest(), _dependency_stamp()], sort_keys=True,
                      default=_canon, ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def entry_path(kind: str, parts: Any) -> pathlib.Path:
    """The file of the entry ``(kind, parts)`` (it may not exist)."""
    return cache_dir() / f"{kind}-{entry_key(kind, parts)[:40]}.pkl"


def file_part(path: str | os.PathLike[str]) -> list[str] | None:
    """``[path as given, SHA-256 of its bytes]`` for a key, or None when it is not a regular
    file of at most 1 MB that can be read (then the caller builds without the cache, and the
    real code path reports the problem)."""
    p = pathlib.Path(path)
    try:
        if not p.is_file() or p.stat().st_size > _MAX_FILE:
            return None
        data = p.read_bytes()
    except OSError:
        return None
    return [str(path), hashlib.sha256(data).hexdigest()]


def _read(path: pathlib.Path) -> tuple[bool, Any]:
    """(found, value) of an entry file; any problem reads as not found. Only a regular file of at
    most :data:`MAX_ENTRY_BYTES` is read (opened without blocking, so a FIFO cannot hang the
    command); anything else there is skipped with one warning line."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return False, None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_ENTRY_BYTES:
            what = "not a regular file" if not stat.S_ISREG(st.st_mode) else \
                f"larger than {MAX_ENTRY_BYTES // 2**20} MB"
            notice(f"cache entry {path} is {what}: skipped (the result is rebuilt)")
            return False, None
        chunks, size = [], 0
        while size <= MAX_ENTRY_BYTES:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        raw = b"".join(chunks)
    except OSError:
        return False, None
    finally:
        os.close(fd)
    if len(raw) > MAX_ENTRY_BYTES:
        return False, None
    head, sep, payload = raw.partition(b"\n")
    if not sep or not head.startswith(_MAGIC) or head[len(_MAGIC):].decode("ascii", "replace") \
            != hashlib.sha256(payload).hexdigest():
        return False, None
    try:
        return True, pickle.loads(payload)
    except Exception:  # noqa: BLE001 - an entry written by other code: rebuild it
        return False, None


def _write(path: pathlib.Path, value: Any) -> None:
    """Write an entry atomically (temp file + rename); a failure leaves no file behind."""
    try:
        payload = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - not picklable: simply not cached
        return
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            fh.write(_MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload)
        os.replace(tmp, path)
        tmp = None
        _prune(path)
    except OSError:
        pass
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def _prune(written: pathlib.Path) -> None:
    """Keep at most :data:`MAX_ENTRIES` entries: remove the least recently written half beyond
    (never the entry just ``written``). Only regular files named like an entry
    (:data:`ENTRY_NAME`) count and go: a user's own ``*.pkl`` in the folder is never touched."""
    entries = []
    for e in os.scandir(written.parent):
        try:
            if ENTRY_NAME.fullmatch(e.name) and e.name != written.name and e.is_file(follow_symlinks=False):
                entries.append((e.stat(follow_symlinks=False).st_mtime_ns, e.path))
        except OSError:
            continue
    if len(entries) < MAX_ENTRIES:
        return
    entries.sort()
    for _, name in entries[: len(entries) - MAX_ENTRIES // 2]:
        try:
            os.unlink(name)
        except OSError:
            pass


def cached(kind: str, parts: Any, build: Callable[[], Any]) -> Any:
    """The cached result of ``build()`` for ``(kind, parts)``, building and storing it on a miss.

    Parameters
    ----------
    kind
        Name of the kind of entry (a file-name prefix: letters, digits, ``-``).
    parts
        Everything the result depends on besides the code and the installed libraries, as
        JSON-ready data (strings, numbers, lists, dicts; floats enter exactly). Input files enter
        by :func:`file_part`.
    build
        Computes the result (a picklable value). When it raises, nothing is stored. The
        warnings it issues are stored with the result and issued again (same message, category
        and location) whenever the entry is used, so a hit behaves like a build.

    Returns
    -------
    object
        What ``build()`` returned, now or on an earlier call with the same key (unpickled from
        what was pickled then: the same value).
    """
    if not enabled():
        return build()
    try:
        path = entry_path(kind, parts)
    except (OSError, RuntimeError, KeyError):   # no home folder, unreadable sources: no cache
        return build()
    found, entry = _read(path)
    if not (found and isinstance(entry, tuple) and len(entry) == 2):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            value = build()
        notes = list(dict.fromkeys((str(w.message), w.category, w.filename, w.lineno) for w in caught))
        entry = (value, notes)
        _write(path, entry)
    value, notes = entry
    for message, category, filename, lineno in notes:   # as the build issued them (a hit is no different)
        warnings.warn_explicit(message, category, filename, lineno)
    return value
