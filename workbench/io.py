"""Atomic output files: an interrupted run leaves either the old file or the new one."""
from __future__ import annotations

import json
import os
import pathlib
import tempfile
from typing import Any

import numpy as np

__all__ = ["write_json", "write_text", "json_default", "file_mode"]


def json_default(obj: Any) -> Any:
    """JSON encoder for NumPy scalars/arrays and complex numbers ([re, im])."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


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
