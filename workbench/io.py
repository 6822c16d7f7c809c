"""Atomic output files: an interrupted run leaves either the old file or the new one."""
from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import pathlib
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any, Literal

import numpy as np

from workbench.errors import OutputError

__all__ = ["write_json", "write_text", "json_default", "to_jsonable", "complex_pairs",
           "from_complex_pairs", "file_mode", "OutputSet", "OutputError", "signals_held",
           "MAX_OUTPUT_BYTES", "process_gone", "remove_stale_stages"]

#: Largest file a command writes (bytes); a bigger output is refused before anything is written
#: (README "Reliability").
MAX_OUTPUT_BYTES = 200 * 2**20


def complex_pairs(values: Any) -> list[list[float]]:
    """Complex numbers as JSON: ``[[re, im], ...]`` (e.g. Floquet multipliers), flattened."""
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(values).ravel()]


def from_complex_pairs(pairs: Any) -> np.ndarray:
    """Inverse of :func:`complex_pairs`: a complex array (empty for an empty or missing list)."""
    return np.array([complex(a, b) for a, b in pairs], dtype=complex) if pairs else np.zeros(0, complex)


def json_default(obj: Any) -> Any:
    """JSON encoder hook (``json.dumps(default=...)``) for NumPy scalars/arrays and complex numbers
    (``[re, im]``); complex arrays become lists of pairs."""
    if isinstance(obj, np.ndarray):
        return complex_pairs(obj) if np.iscomplexobj(obj) else obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, (complex, np.complexfloating)):
        return [float(obj.real), float(obj.imag)]
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_jsonable(x: Any, *, nonfinite: Literal["keep", "null", "text"] = "keep",
                strict: bool = False, name: str = "value") -> Any:
    """Plain-Python copy of ``x`` that :func:`json.dumps` writes, recursively.

    Mappings become dicts with ``str`` keys, tuples/lists/arrays become lists, NumPy scalars become
    ``bool``/``int``/``float``, complex numbers ``[re, im]`` (a 1-D complex array becomes what
    :func:`complex_pairs` gives).

    Parameters
    ----------
    nonfinite
        What a non-finite float becomes: ``"keep"`` (``nan``/``inf``, Python's JSON extension),
        ``"null"`` (``None``, strict JSON) or ``"text"`` (``None`` for NaN, ``"inf"``/``"-inf"``).
    strict
        Raise :class:`TypeError` naming the field path (``name.key``) for a value of any other type;
        otherwise such values are returned unchanged.
    name
        Field path used in that message.
    """
    if isinstance(x, Mapping):
        return {str(k): to_jsonable(v, nonfinite=nonfinite, strict=strict, name=f"{name}.{k}")
                for k, v in x.items()}
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v, nonfinite=nonfinite, strict=strict, name=name) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isfinite(x) or nonfinite == "keep":
            return x
        if nonfinite == "null" or math.isnan(x):
            return None
        return "inf" if x > 0 else "-inf"
    if isinstance(x, (complex, np.complexfloating)):
        return [float(x.real), float(x.imag)]
    if strict and not (x is None or isinstance(x, str)):
        raise TypeError(f"{name}: value of type {type(x).__name__} is not JSON-serialisable")
    return x


_UMASK: int | None = None


def file_mode() -> int:
    """Mode of a newly created file (0o666 minus the umask): mkstemp's temp files are 0o600, which
    os.replace would otherwise carry over to the output."""
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    return 0o666 & ~_UMASK


def write_text(path: str | os.PathLike[str], text: str) -> pathlib.Path:
    """Write ``text`` to ``path`` atomically (temp file in the same folder, then rename)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, file_mode())
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())  # the data is on disk before the rename makes it visible
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json(path: str | os.PathLike[str], data: Any) -> pathlib.Path:
    """Write ``data`` as indented JSON atomically."""
    return write_text(path, json.dumps(data, indent=2, default=json_default) + "\n")


def short_repr(value: Any) -> str:
    """repr of a user value for a message, cut to 80 characters."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # an int with too many digits, or absurd nesting
        return f"<{type(value).__name__} too large to print>"
    return text if len(text) <= 80 else text[:60] + f"... ({len(text)} characters)"


class OutputSet:
    """The output files of one command, written all-or-nothing.

    :meth:`add` registers a target path and a function that writes the content to a given path;
    :meth:`commit` checks every target, has each writer write a temp file and only when all of
    them succeeded moves them into place. On any failure the temp files and the folders it
    created are removed and :class:`OutputError` names the user's path.

    How the set is moved into place (see :meth:`commit`):

    * **into a new folder** (every target below one folder that does not exist yet, such as
      ``-o results/run1`` on its first run): the files are written into a hidden staging folder
      next to it (``.run1.XXXX.tmp``), which one ``rename`` makes the folder. The set appears
      complete or not at all, whatever ends the process (also ``SIGKILL`` or a power cut, which
      leave at most the hidden staging folder).
    * **over an existing folder** (every target directly in one folder that exists, such as a
      second ``-o results/run1``), on Linux: the new set is written into a hidden staging folder
      next to it, the folder's other files (the user's, or the old set's that the new one does not
      replace) are hard-linked into the staging folder, and one ``renameat2(RENAME_EXCHANGE)``
      swaps the two folders atomically; the old one (now the staging folder) is then removed.
      The folder holds the old set or the new one, never a mix, whatever ends the process (a
      ``SIGKILL`` or a power cut after the swap leaves the old set in the hidden staging folder,
      which the next commit next to the folder removes: see below).
      Not for the working directory (or a folder above it), a symbolic link, a folder holding
      sub-folders or special files, or where the kernel, the C library or the file system does
      not offer the exchange or hard links: there, as on other systems, the next way is taken.
    * **into existing folders** otherwise (``-o .``, targets in several folders): one temp file
      next to each target, then one ``rename`` per file with SIGINT, SIGTERM and SIGHUP held
      (:func:`signals_held`): an interrupted command leaves the old set or the new one, never a
      mix, and no temp file; a ``SIGKILL`` or a power cut between two renames (microseconds) can
      leave some files new and some old — each file is still whole.

    A file created in the folder by another process while the set is written there (between
    the hard links and the swap) goes with the old folder.

    A staging folder's name carries the process id of the command writing it
    (``.NAME.PID.XXXX.tmp``), so is a temp file of the per-file way (``.FILE.PID.XXXX.tmp.EXT``):
    what a ``SIGKILL`` or a power cut left behind (no handler ran) is removed by the next commit
    of a set into (or next to) the same folder once that process is gone
    (:func:`remove_stale_stages`); a live process's staging is never touched.
    """

    def __init__(self) -> None:
        self._items: list[tuple[pathlib.Path, Callable[[pathlib.Path], Any]]] = []

    def add(self, path: str | os.PathLike[str] | None, write: Callable[[pathlib.Path], Any]) -> None:
        if path is not None:
            self._items.append((pathlib.Path(path), write))

    def __bool__(self) -> bool:
        return bool(self._items)

    def _new_top(self) -> pathlib.Path | None:
        """The one missing folder every target lies below (the topmost missing ancestor of each),
        or ``None`` (some target's folder exists, or they start different new folders)."""
        tops = set()
        for path, _ in self._items:
            missing = [d for d in path.parents if not d.exists()]
            if not missing:
                return None
            tops.add(missing[-1])
        return tops.pop() if len(tops) == 1 else None

    def commit(self) -> list[pathlib.Path]:
        """Write every file, then move them all into place (see the class docstring).

        The renames and the clean-up run with SIGINT and SIGTERM blocked (:func:`signals_held`):
        a signal there is delivered when the set is in place. Tests pause a commit with the
        environment variable ``WORKBENCH_TEST_COMMIT_PAUSE=PHASE:MARKER`` (PHASE ``written``: all
        temp files written, before the renames; ``renaming``: after the first rename of files into
        existing folders; ``exit``: the CLI's shutdown after the command): the commit creates the
        file MARKER and sleeps there (up to 60 s at ``written``, 2 s otherwise).
        """
        for path, _ in self._items:
            _check_target(path)
        top = self._new_top()
        if top is not None:
            return self._commit_new_folder(top)
        top = self._swappable_top()
        if top is not None and self._commit_swap(top):
            return [p for p, _ in self._items]
        created: list[pathlib.Path] = []
        temps: list[tuple[pathlib.Path, pathlib.Path]] = []
        for path, _ in self._items:
            remove_stale_stages(path)
        try:
            for path, _ in self._items:
                created += _make_parents(path)
            for path, write in self._items:
                tmp = _temp_next_to(path)
                temps.append((tmp, path))
                _write_checked(write, tmp, path)
            _test_pause("written")
            with signals_held():
                for k, (tmp, path) in enumerate(temps):
                    os.replace(tmp, path)
                    if k == 0:
                        _test_pause("renaming")
                temps.clear()
        except BaseException:
            with signals_held():
                for tmp, _ in temps:
                    try:
                        tmp.unlink()
                    except OSError:
                        pass
                for d in reversed(created):
                    try:
                        d.rmdir()
                    except OSError:
                        pass
            raise
        return [p for p, _ in self._items]

    def _swappable_top(self) -> pathlib.Path | None:
        """The existing folder directly holding every target when the set may replace it by an
        exchange (see the class docstring), else ``None``."""
        if _renameat2() is None:
            return None
        parents = {p.parent for p, _ in self._items}
        if len(parents) != 1:
            return None
        top = parents.pop()
        try:
            real, cwd = top.resolve(), pathlib.Path.cwd().resolve()
            if top.is_symlink() or not top.is_dir() or real == real.parent or real == cwd or real in cwd.parents:
                return None
            names = {p.name for p, _ in self._items}
            with os.scandir(top) as it:
                for e in it:
                    if e.is_dir(follow_symlinks=False) or (e.name not in names and not e.is_file(follow_symlinks=False)):
                        return None
        except OSError:
            return None
        return top

    def _commit_swap(self, top: pathlib.Path) -> bool:
        """Write the set into a staging folder next to the existing folder ``top``, hard-link
        ``top``'s other files into it, and exchange the two folders (then remove the old one).
        False (nothing written, nothing left) when the staging folder or a hard link is refused:
        the caller then takes the per-file way. Where the exchange itself is refused, the staged
        files are moved into ``top`` one by one (the per-file way, from the staging folder)."""
        import errno
        import shutil
        import stat

        remove_stale_stages(top)
        try:   # e.g. a folder that may be written in a parent that may not: the per-file way
            stage: pathlib.Path | None = _new_stage(top, lambda: stat.S_IMODE(top.stat().st_mode), "cannot write")
        except OutputError:
            return False
        try:
            names = {p.name for p, _ in self._items}
            try:
                with os.scandir(top) as it:
                    for e in it:
                        if e.name not in names:
                            os.link(e.path, stage / e.name, follow_symlinks=False)
            except OSError:        # no hard links here (or the folder changed): the per-file way
                shutil.rmtree(stage, ignore_errors=True)
                stage = None
                return False
            for path, write in self._items:
                _write_checked(write, stage / path.name, path)
            _test_pause("written")
            with signals_held():
                try:
                    _exchange(stage, top)
                except OSError as exc:
                    if exc.errno not in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EPERM):
                        raise OutputError(f"{top}: cannot write ({exc.strerror or exc})") from None
                    for k, (path, _) in enumerate(self._items):     # no exchange on this file system
                        os.replace(stage / path.name, path)
                        if k == 0:
                            _test_pause("renaming")
                else:
                    _test_pause("renaming")      # swapped: the staging folder holds the old set
                shutil.rmtree(stage, ignore_errors=True)
                stage = None
        except BaseException:
            _discard(stage)
            raise
        return True

    def _commit_new_folder(self, top: pathlib.Path) -> list[pathlib.Path]:
        """Write the set into a staging folder next to the new folder ``top``, then rename it."""
        stage: pathlib.Path | None = None
        remove_stale_stages(top)
        try:
            stage = _new_stage(top, _dir_mode, "cannot create the folder")
            for path, write in self._items:
                staged = stage / path.relative_to(top)
                staged.parent.mkdir(parents=True, exist_ok=True)
                _write_checked(write, staged, path)
            _test_pause("written")
            with signals_held():
                try:
                    os.rename(stage, top)
                except OSError as exc:
                    raise OutputError(f"{top}: cannot create the folder ({exc.strerror or exc})") from None
                stage = None
        except BaseException:
            _discard(stage)
            raise
        return [p for p, _ in self._items]


def process_gone(pid: int) -> bool:
    """Whether no process ``pid`` exists (it was killed, or ended, without cleaning up after
    itself): True only when the system says so. This process, a live process, one of another
    user, or a number that is no process id: False (not ours to judge).

    Examples
    --------
    >>> process_gone(os.getpid())
    False
    """
    if pid == os.getpid() or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError, OSError):
        return False
    return False


def remove_stale_stages(path: str | os.PathLike[str]) -> list[pathlib.Path]:
    """Remove what commits of ``path`` (a folder or a file) by processes that are gone left next
    to it: hidden staging folders ``.NAME.PID.XXXX.tmp`` and the per-file way's temp files
    ``.NAME.PID.XXXX.tmp.EXT`` (see :class:`OutputSet`). Only names of these patterns whose PID
    is no running process (:func:`process_gone`) are touched; a symbolic link is never
    followed. Returns what was removed (nothing where the folder cannot be read).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     mine = pathlib.Path(d, f".out.{os.getpid()}.abc123.tmp")
    ...     mine.mkdir()
    ...     remove_stale_stages(pathlib.Path(d, "out")), mine.exists()
    ([], True)
    """
    import re
    import shutil
    import stat

    path = pathlib.Path(path)
    ext = f"(?:{re.escape(path.suffix)})?" if path.suffix else ""
    pattern = re.compile(re.escape(f".{path.name}.") + r"([0-9]{1,10})\.[A-Za-z0-9_]{1,32}\.tmp" + ext)
    folder = path.parent if str(path.parent) else pathlib.Path(".")
    removed: list[pathlib.Path] = []
    try:
        with os.scandir(folder) as it:
            entries = [e for e in it if pattern.fullmatch(e.name)]
    except OSError:
        return removed
    for e in entries:
        m = pattern.fullmatch(e.name)
        if m is None or not process_gone(int(m.group(1))):
            continue
        try:
            mode = os.lstat(e.path).st_mode
            with signals_held():
                if stat.S_ISDIR(mode):
                    shutil.rmtree(e.path)
                elif stat.S_ISREG(mode):
                    os.unlink(e.path)
                else:
                    continue
            removed.append(pathlib.Path(e.path))
        except OSError:
            pass
    return removed


def _new_stage(top: pathlib.Path, mode: Callable[[], int], failure: str) -> pathlib.Path:
    """A hidden staging folder next to ``top`` (``.NAME.PID.XXXX.tmp``) with the folder mode
    ``mode()`` (mkdtemp's 0o700 would become the folder's); OutputError ``TOP: FAILURE (why)``."""
    try:
        stage = pathlib.Path(tempfile.mkdtemp(dir=top.parent, prefix=f".{top.name}.{os.getpid()}.", suffix=".tmp"))
        os.chmod(stage, mode())
    except OSError as exc:
        raise OutputError(f"{top}: {failure} ({exc.strerror or exc})") from None
    return stage


def _discard(stage: pathlib.Path | None) -> None:
    """Remove a staging folder (and what it holds) with the signals held; None: nothing."""
    import shutil

    with signals_held():
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)


#: ``renameat2``'s flag that swaps two paths atomically (linux/fs.h)
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


@functools.lru_cache(maxsize=1)
def _renameat2() -> Any:
    """The C library's ``renameat2`` (Linux, glibc ≥ 2.28) through ctypes, or ``None``."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    import ctypes

    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


def _exchange(a: pathlib.Path, b: pathlib.Path) -> None:
    """Swap the paths ``a`` and ``b`` atomically (``renameat2(..., RENAME_EXCHANGE)``); OSError
    with the C library's errno when refused."""
    import ctypes

    fn = _renameat2()
    if fn is None:
        import errno

        raise OSError(errno.ENOSYS, "renameat2 is not available")
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err))


def _dir_mode() -> int:
    """Mode of a newly created folder (0o777 minus the umask)."""
    file_mode()   # reads the umask once
    return 0o777 & ~int(_UMASK or 0)


def _write_checked(write: Callable[[pathlib.Path], Any], tmp: pathlib.Path, path: pathlib.Path) -> None:
    """Have ``write`` write ``tmp`` (for the target ``path``), with the mode of a new file, and
    refuse an output above :data:`MAX_OUTPUT_BYTES`."""
    try:
        write(tmp)
        os.chmod(tmp, file_mode())
        size = tmp.stat().st_size
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({_reason(exc, tmp, path)})") from None
    if size > MAX_OUTPUT_BYTES:
        raise OutputError(f"{path}: {size / 2**20:.0f} MB is above the output-size limit of "
                          f"{MAX_OUTPUT_BYTES // 2**20} MB (README \"Reliability\")")


#: the signals held back while an output set is moved into place or cleaned up
_HELD_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold back SIGINT, SIGTERM and SIGHUP in the block (main thread; elsewhere a no-op): a signal
    that arrives is recorded and handed to the previous handler when the block ends, so the block
    is never cut half-way. (A deferring Python handler rather than a signal mask: Python runs
    handlers in the main thread whichever thread the kernel delivered the signal to.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    old = {}
    for sig in _HELD_SIGNALS:
        try:
            old[sig] = signal.signal(sig, lambda signum, frame: pending.append(signum))
        except (ValueError, OSError):
            pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        if pending:
            handler = old.get(pending[0])
            if callable(handler):
                handler(pending[0], None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(pending[0])


def _test_pause(phase: str) -> None:
    """The test hook of :meth:`OutputSet.commit` (``WORKBENCH_TEST_COMMIT_PAUSE=PHASE:MARKER``;
    also PHASE ``sweep-flush``: a sweep's results file written to its temp file, before the
    rename)."""
    spec = os.environ.get("WORKBENCH_TEST_COMMIT_PAUSE", "")
    want, _, marker = spec.partition(":")
    if want != phase or not marker:
        return
    pathlib.Path(marker).write_text(phase)
    t_end = time.monotonic() + (60.0 if phase == "written" else 2.0)   # signals are held while renaming
    while time.monotonic() < t_end:
        time.sleep(0.05)


def _reason(exc: OSError, tmp: pathlib.Path, path: pathlib.Path) -> str:
    text = exc.strerror or str(exc)
    return text.replace(str(tmp), str(path))


def _check_target(path: pathlib.Path) -> None:
    if path.is_dir():
        raise OutputError(f"{path}: cannot write (Is a directory)")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{path}: cannot write ({parent}: Not a directory)")
            break


def _make_parents(path: pathlib.Path) -> list[pathlib.Path]:
    missing = [p for p in path.parents if not p.exists()]
    made = []
    for d in reversed(missing):
        try:
            d.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(f"{path}: cannot create the folder {d} ({exc.strerror or exc})") from None
        made.append(d)
    return made


def _temp_next_to(path: pathlib.Path) -> pathlib.Path:
    """An empty temp file in the target's folder with the target's suffix (writers such as
    matplotlib pick the format from it)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".",
                                   prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp" + path.suffix)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    return pathlib.Path(tmp)
