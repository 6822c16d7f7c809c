"""Measured records: loading a CSV or MATLAB file into a :class:`Record`, with checks.

A record is the time ``t`` [s], the measured position ``position`` [m or rad] and the recorded
input ``input`` (a voltage, a current, a force: the unit of the file), optionally the reference
position ``reference`` [m or rad]. The input gain (force or torque per unit of the recorded
input, e.g. N/V) turns the input into the force ``u = gain·input`` [N or N·m] used by the
identification.

Files:

* **CSV** with a header row naming the columns (comma-separated; ``#`` lines are comments);
* **MATLAB** ``.mat`` (v5, read by :func:`scipy.io.loadmat`): one variable per signal, vectors
  of equal length (N×1 or 1×N).

The columns are named by a mapping ``t=NAME,position=NAME,input=NAME[,reference=NAME]``
(default: the roles' own names). The gain may be a number or, for a ``.mat`` file, the name of a
scalar variable (the EMPS file holds ``gtau`` = 35.1507 N/V). Every problem is one line naming
the file, the column and the value (:class:`~workbench.errors.DataError`).

Examples
--------
>>> import numpy as np
>>> from workbench.identify.data import Record
>>> r = Record(t=np.arange(5) * 1e-3, position=np.zeros(5), force=np.ones(5))
>>> r.sample_rate, r.n
(1000.0, 5)
"""
from __future__ import annotations

import csv
import io
import math
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.errors import DataError

__all__ = ["Record", "ROLES", "parse_columns", "parse_pairs", "load_record", "check_record"]

#: column roles: required ones first
ROLES = ("t", "position", "input", "reference")
_REQUIRED = ("t", "position", "input")
#: smallest record worth identifying from (samples)
MIN_SAMPLES = 50
#: largest file read [bytes]
MAX_BYTES = 2_000_000_000


@dataclass(frozen=True)
class Record:
    """A uniformly sampled record of one axis.

    Attributes
    ----------
    t : (N,) ndarray
        Time [s], strictly increasing and uniformly spaced.
    position : (N,) ndarray
        Measured position [m or rad].
    force : (N,) ndarray
        Actuator force or torque u = gain·input [N or N·m].
    reference : (N,) ndarray or None
        Reference position [m or rad], when recorded.
    source : str
        Where the record came from (file and column names).
    input_gain : float
        The gain used for ``force`` (force per unit of the recorded input).
    columns : mapping
        Role → column or variable name read.
    """

    t: np.ndarray
    position: np.ndarray
    force: np.ndarray
    reference: np.ndarray | None = None
    source: str = "<memory>"
    input_gain: float = 1.0
    columns: Mapping[str, str] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def sample_rate(self) -> float:
        """f_s = 1/median(Δt) [Hz]."""
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def duration(self) -> float:
        """t[-1] − t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary (the ``data`` part of the identification JSON)."""
        return {"source": self.source, "columns": dict(self.columns), "samples": self.n,
                "sample_rate_hz": self.sample_rate, "duration_s": self.duration, "input_gain": self.input_gain,
                "reference": self.reference is not None,
                "position_range": [float(np.min(self.position)), float(np.max(self.position))],
                "force_range": [float(np.min(self.force)), float(np.max(self.force))]}


def parse_pairs(text: str, option: str, names: str) -> dict[str, str]:
    """``"A=x,B=y"`` → ``{"A": "x", "B": "y"}``; one-line :class:`DataError` naming ``option``
    for an item without ``=`` (``names`` lists what may be given)."""
    items: dict[str, str] = {}
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise DataError(f"{option}: expected NAME=VALUE, got {part!r} ({names})")
        key, _, value = part.partition("=")
        items[key.strip()] = value.strip()
    return items


def parse_columns(text: str | Mapping[str, str] | None) -> dict[str, str]:
    """The role → column mapping from ``"t=time,position=qm,input=vir[,reference=qg]"``.

    Roles not given keep their own name (``t``, ``position``, ``input``; ``reference`` only if
    named). One-line :class:`DataError` for an unknown role or a malformed item.

    Examples
    --------
    >>> parse_columns("t=t,position=qm,input=vir")
    {'t': 't', 'position': 'qm', 'input': 'vir'}
    """
    out = {r: r for r in _REQUIRED}
    if text is None:
        return out
    items = dict(text) if isinstance(text, Mapping) else parse_pairs(text, "--columns", f"roles: {', '.join(ROLES)}")
    for role, name in items.items():
        if role not in ROLES:
            raise DataError(f"--columns: unknown role {role!r} (roles: {', '.join(ROLES)})")
        if not name:
            raise DataError(f"--columns: empty column name for {role!r}")
        out[role] = name
    return out


def _read_csv(path: pathlib.Path) -> dict[str, np.ndarray]:
    text = path.read_text(encoding="utf-8", errors="strict")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{path}: no header row (a CSV needs a header naming the columns)")
    reader = csv.reader(io.StringIO("\n".join(lines)))
    header = [h.strip() for h in next(reader)]
    if len(set(header)) != len(header):
        raise DataError(f"{path}: duplicate column names in the header {header!r}")
    rows = list(reader)
    data = np.full((len(rows), len(header)), np.nan)
    for i, row in enumerate(rows):
        if len(row) != len(header):
            raise DataError(f"{path}: row {i + 2} has {len(row)} fields, the header has {len(header)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise DataError(f"{path}: column {header[j]!r}, row {i + 2}: {cell.strip()!r} is not a number") from None
    return {h: data[:, j] for j, h in enumerate(header)}


def _read_mat(path: pathlib.Path) -> dict[str, Any]:
    import scipy.io

    try:
        raw = scipy.io.loadmat(str(path))
    except (ValueError, TypeError, NotImplementedError, OSError) as exc:
        raise DataError(f"{path}: not a readable MATLAB v5 file ({str(exc).splitlines()[0] if str(exc) else exc})") from None
    return {k: v for k, v in raw.items() if not k.startswith("__")}


def _vector(table: Mapping[str, Any], name: str, role: str, path: Any) -> np.ndarray:
    if name not in table:
        avail = ", ".join(sorted(table)) or "none"
        raise DataError(f"{path}: column {name!r} for {role} not found (columns: {avail})")
    try:
        arr = np.asarray(table[name], dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{path}: column {name!r} ({role}) is not numeric") from None
    if arr.ndim > 2 or (arr.ndim == 2 and min(arr.shape) != 1):
        raise DataError(f"{path}: column {name!r} ({role}) has shape {arr.shape}, expected a vector")
    return arr.reshape(-1)


def _gain(gain: Any, table: Mapping[str, Any], path: Any) -> float:
    if isinstance(gain, str):
        try:
            value = float(gain)
        except ValueError:
            arr = _vector(table, gain, "--input-gain", path)
            if arr.size != 1:
                raise DataError(f"{path}: --input-gain variable {gain!r} has {arr.size} values, expected one") from None
            value = float(arr[0])
    else:
        value = float(gain)
    if not (math.isfinite(value) and value != 0.0):
        raise DataError(f"--input-gain: expected a finite non-zero number, got {gain!r}")
    return value


def check_record(t: np.ndarray, signals: Mapping[str, np.ndarray], source: str = "<memory>") -> None:
    """Raise :class:`DataError` unless the signals are finite vectors of the length of ``t`` and
    ``t`` is strictly increasing and uniformly sampled (spacing within 1 % of its median: the
    zero-phase filters assume a uniform grid)."""
    t = np.asarray(t, dtype=float)
    for role, x in {"t": t, **signals}.items():
        if x.size != t.size:
            raise DataError(f"{source}: {role} has {x.size} samples, t has {t.size}")
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise DataError(f"{source}: {role} has a non-finite value ({x[bad[0]]!r}) at sample {int(bad[0])}")
    if t.size < MIN_SAMPLES:
        raise DataError(f"{source}: {t.size} samples, at least {MIN_SAMPLES} are needed")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0])
        raise DataError(f"{source}: t is not strictly increasing at sample {i + 1} "
                        f"(t[{i}] = {t[i]!r}, t[{i + 1}] = {t[i + 1]!r})")
    med = float(np.median(dt))
    off = np.flatnonzero(np.abs(dt - med) > 0.01 * med)
    if off.size:
        i = int(off[0])
        raise DataError(f"{source}: t is not uniformly sampled (step {dt[i]!r} s at sample {i + 1}, "
                        f"median step {med!r} s); resample the record first")


def load_record(path: str | pathlib.Path, columns: str | Mapping[str, str] | None = None,
                input_gain: float | str = 1.0) -> Record:
    """Read a record from a CSV or ``.mat`` file (module docstring).

    Parameters
    ----------
    path
        The file; ``.mat`` is read as MATLAB, anything else as CSV with a header.
    columns
        Role → column mapping (:func:`parse_columns`).
    input_gain
        Force per unit of the recorded input [N/V, N·m/A, ...] (a number, or the name of a
        scalar variable of a ``.mat`` file).

    Returns
    -------
    Record

    Raises
    ------
    DataError
        Missing file or column, non-numeric or non-finite values, t not increasing or not
        uniform, too few samples.
    """
    p = pathlib.Path(path)
    if not p.is_file():
        raise DataError(f"data: {str(path)!r} is not a file")
    if p.stat().st_size > MAX_BYTES:
        raise DataError(f"data: {str(path)!r} is larger than {MAX_BYTES // 10**9} GB")
    cols = parse_columns(columns)
    try:
        table = _read_mat(p) if p.suffix.lower() == ".mat" else _read_csv(p)
    except UnicodeDecodeError:
        raise DataError(f"{p}: not UTF-8 text (a CSV with a header, or a .mat file)") from None
    src = str(p)
    sig = {role: _vector(table, name, role, src) for role, name in cols.items()}
    t = sig.pop("t")
    check_record(t, sig, src)
    gain = _gain(input_gain, table, src)
    return Record(t=t, position=sig["position"], force=gain * sig["input"], reference=sig.get("reference"),
                  source=src, input_gain=gain, columns=cols)
