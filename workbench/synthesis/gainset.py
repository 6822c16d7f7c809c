"""Immutable, versioned gain sets with JSON I/O (hand-written; stdlib ``json`` only, no pickle).

File format (``format = "workbench.gainset"``, ``format_version = 1``)::

    {
      "format": "workbench.gainset", "format_version": 1,
      "structure": "S5", "plant": "arm-table-6.1", "n": 2, "m": 1, "p": 1,
      "state_names": ["q", "qdot"],
      "N": [[-8.0, -0.9]],            # (q, n), u = N x̂, A + BN Hurwitz (SPEC §3 convention)
      "L": [[100.0], [80.0]],         # (n, m); S4: (1, 1) holds the scalar observer gain
      "k": [[98.0]],                  # (p, m) or null (S4)
      "lambda": [-2.568], "lambda_design": [-2.568],
      "decay_rate": 1.99,             # 1/s, certified (null if none)
      "params": {...},                # design parameters (objective, decay, robust_pct, overrides, ...)
      "certificate": {...},           # certificate summary (checks with margins)
      "solver": "CLARABEL", "solver_status": "optimal", "solve_time_s": 0.004,
      "package_version": "0.1.0", "created": "2025-01-01T00:00:00+00:00"
    }

Saving is atomic (temporary file in the same directory, then ``os.replace``). Loading
validates every field and raises :class:`GainSetError` (a ``ValueError``) with a one-line
message naming the field; :meth:`GainSet.ensure_compatible` refuses a gain set made for
another structure or plant dimension.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from workbench.errors import GainSetError
from workbench.io import short_repr as _short, to_jsonable
from workbench.models.structures import STRUCTURES as _REGISTRY

__all__ = ["GainSet", "GainSetError", "FORMAT", "FORMAT_VERSION", "STRUCTURES"]

FORMAT = "workbench.gainset"
FORMAT_VERSION = 1
STRUCTURES = tuple(_REGISTRY)  # the structure ids (workbench.models.structures)


def _reduced_order(structure: Any) -> bool:
    """True for a known structure with the one-state reduced-order observer (L is 1 × 1)."""
    st = _REGISTRY.get(structure) if isinstance(structure, str) else None
    return st is not None and st.reduced_order
#: largest gain-set file read (a gain set is a few kB)
_MAX_BYTES = 10_000_000
#: largest plant size n, m, p a gain set may declare
_MAX_DIM = 10_000


def _is_number(x: Any) -> bool:
    """A JSON number that is a finite double (bools, strings and ints beyond 1e308 are not)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _version() -> str:
    try:
        from workbench import __version__
        return str(__version__)
    except Exception:  # pragma: no cover
        return "unknown"


def _ro(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _matrix(name: str, value: Any, shape: tuple[int, int] | None) -> np.ndarray:
    if not isinstance(value, np.ndarray) and not (
            isinstance(value, list) and all(_is_number(x) or (isinstance(x, list) and all(_is_number(y) for y in x))
                                            for x in value)):
        # JSON data: lists of finite numbers only (np.asarray would also take "1", true, 1e400)
        raise GainSetError(f"gain set field '{name}': not a numeric matrix (finite numbers in rows)")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise GainSetError(f"gain set field '{name}': not a numeric matrix") from None
    if a.ndim == 1 and shape is not None and a.size == shape[0] * shape[1] and 1 in shape:
        a = a.reshape(shape)
    if a.ndim != 2:
        raise GainSetError(f"gain set field '{name}': expected a 2-D matrix, got {a.ndim}-D")
    if shape is not None and a.shape != shape:
        raise GainSetError(f"gain set field '{name}': expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise GainSetError(f"gain set field '{name}': contains non-finite values")
    return a


def _strict_json(x: Mapping[str, Any], name: str) -> dict[str, Any]:
    """Strict-JSON copy of a metadata field (NumPy → lists/floats, non-finite → None)."""
    try:
        return to_jsonable(dict(x), nonfinite="null", strict=True, name=name)
    except TypeError as exc:
        field_name, _, reason = str(exc).partition(": ")
        raise GainSetError(f"gain set field '{field_name}': {reason}") from None


#: Fields a verification report adds to the gain set it embeds as ``synthesis`` (report.json,
#: docs/cli.md); :meth:`GainSet.from_dict` accepts and ignores them.
REPORT_FIELDS = frozenset({"controller", "scenario", "wall_time_s", "source", "synthesised", "replaced"})


@dataclass(frozen=True)
class GainSet:
    """Gains of one closed-loop structure with their design record.

    Attributes
    ----------
    structure : str
        ``S1`` … ``S6`` (SPEC §3).
    n, m, p : int
        Plant states, measured outputs, frictional contacts.
    N : (q, n) ndarray or None
        Controller, u = N x̂ with A + BN Hurwitz.
    L : ndarray or None
        Observer gain (n, m); for S4 a (1, 1) array with the scalar gain [1/s].
    k : (p, m) ndarray or None
        Compensation gain of S5 [6.11].
    lam, lam_design : tuple of float
        Sector slopes of the law(s) and those designed for (one per contact).
    decay_rate : float or None
        Certified decay rate of the observer error [1/s].
    params : dict
        Design parameters (JSON values).
    certificate : dict
        Certificate summary (JSON values), ``{}`` if none.
    solver, solver_status : str
    solve_time_s : float
    plant : str or None
        Plant / scenario identifier.
    state_names : tuple of str
    package_version, created : str
    """

    structure: str
    n: int
    m: int
    p: int
    N: np.ndarray | None = None
    L: np.ndarray | None = None
    k: np.ndarray | None = None
    lam: tuple[float, ...] = ()
    lam_design: tuple[float, ...] = ()
    decay_rate: float | None = None
    params: dict[str, Any] = field(default_factory=dict)
    certificate: dict[str, Any] = field(default_factory=dict)
    solver: str = ""
    solver_status: str = ""
    solve_time_s: float = 0.0
    plant: str | None = None
    state_names: tuple[str, ...] = ()
    package_version: str = field(default_factory=_version)
    created: str = field(default_factory=lambda: _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))

    def __post_init__(self) -> None:
        object.__setattr__(self, "N", _ro(self.N))
        object.__setattr__(self, "L", _ro(self.L))
        object.__setattr__(self, "k", _ro(self.k))
        object.__setattr__(self, "lam", tuple(float(x) for x in np.ravel(self.lam)))
        object.__setattr__(self, "lam_design", tuple(float(x) for x in np.ravel(self.lam_design)))
        object.__setattr__(self, "state_names", tuple(str(x) for x in self.state_names))
        object.__setattr__(self, "params", _strict_json(self.params, "params"))
        object.__setattr__(self, "certificate", _strict_json(self.certificate, "certificate"))
        self._validate()

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        if self.structure not in STRUCTURES:
            raise GainSetError(f"gain set field 'structure': unknown {_short(self.structure)} "
                               f"(expected one of {', '.join(STRUCTURES)})")
        for name in ("n", "m", "p"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise GainSetError(f"gain set field '{name}': expected a positive integer, got {v!r}")
        n, m, p = self.n, self.m, self.p
        if self.N is not None:
            if self.N.ndim != 2 or self.N.shape[1] != n:
                raise GainSetError(f"gain set field 'N': expected shape (q, {n}), got {self.N.shape}")
            if not np.all(np.isfinite(self.N)):
                raise GainSetError("gain set field 'N': contains non-finite values")
        if self.L is not None:
            shape = (1, 1) if _reduced_order(self.structure) else (n, m)
            _matrix("L", self.L, shape)
        if self.k is not None:
            _matrix("k", self.k, (p, m))
        if _REGISTRY[self.structure].designable and (self.L is None or self.k is None or self.N is None):
            raise GainSetError(f"gain set field 'L'/'k'/'N': structure {self.structure} needs N, L and k")
        for name in ("lam", "lam_design"):
            v = getattr(self, name)
            if v and len(v) != p:
                raise GainSetError(f"gain set field '{'lambda' if name == 'lam' else 'lambda_design'}': "
                                   f"expected {p} values (one per contact), got {len(v)}")
            if any(not math.isfinite(x) for x in v):
                raise GainSetError(f"gain set field '{'lambda' if name == 'lam' else 'lambda_design'}': "
                                   "contains non-finite values")
        if self.decay_rate is not None and not (isinstance(self.decay_rate, (int, float)) and
                                                math.isfinite(self.decay_rate) and self.decay_rate >= 0):
            raise GainSetError(f"gain set field 'decay_rate': expected a finite number ≥ 0, got {self.decay_rate!r}")
        if not (isinstance(self.solve_time_s, (int, float)) and math.isfinite(self.solve_time_s)
                and self.solve_time_s >= 0):
            raise GainSetError(f"gain set field 'solve_time_s': expected a finite number ≥ 0, got {self.solve_time_s!r}")
        if self.state_names and len(self.state_names) != n:
            raise GainSetError(f"gain set field 'state_names': expected {n} names, got {len(self.state_names)}")
        try:
            _dt.datetime.fromisoformat(self.created)
        except (TypeError, ValueError):
            raise GainSetError(f"gain set field 'created': not an ISO 8601 time stamp: {_short(self.created)}") from None

    def ensure_compatible(self, *, structure: str | None = None, n: int | None = None, m: int | None = None,
                          p: int | None = None, plant: str | None = None) -> None:
        """Raise :class:`GainSetError` if this gain set is for another structure or plant size."""
        if structure is not None and structure != self.structure:
            raise GainSetError(f"gain set field 'structure': gains are for {self.structure}, expected {structure}")
        for name, want in (("n", n), ("m", m), ("p", p)):
            have = getattr(self, name)
            if want is not None and want != have:
                raise GainSetError(f"gain set field '{name}': gains are for {name} = {have}, the plant has {want}")
        if plant is not None and self.plant is not None and plant != self.plant:
            raise GainSetError(f"gain set field 'plant': gains are for {self.plant!r}, expected {plant!r}")

    def with_updates(self, **changes: Any) -> "GainSet":
        """A validated copy with some fields replaced."""
        return replace(self, **changes)

    # ------------------------------------------------------------------ python-control
    def spr_transfer(self, plant: Any, **options: Any) -> Any:
        """``T(s) = H (sI − M)⁻¹ B`` of Thm 6.4.1 as python-control system (S5).

        See :func:`workbench.synthesis.lti.spr_transfer` (``params``, ``lam``, ``form``).
        """
        from .lti import spr_transfer

        return spr_transfer(self, plant, **options)

    def observer_ss(self, plant: Any, **options: Any) -> Any:
        """The observer [6.10] as a ``control.StateSpace`` from y to x̂, N x̂ and v̂ (S2, S3, S5).

        See :func:`workbench.synthesis.lti.observer_ss`.
        """
        from .lti import observer_ss

        return observer_ss(self, plant, **options)

    def closed_loop_ss(self, plant: Any, **options: Any) -> Any:
        """The linear part of the closed loop [6.13] as a ``control.StateSpace`` (S2, S3, S5).

        See :func:`workbench.synthesis.lti.closed_loop_ss`.
        """
        from .lti import closed_loop_ss

        return closed_loop_ss(self, plant, **options)

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The file contents (strict JSON values)."""
        lam = list(self.lam)
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "structure": self.structure,
            "plant": self.plant,
            "n": int(self.n), "m": int(self.m), "p": int(self.p),
            "state_names": list(self.state_names),
            "N": None if self.N is None else self.N.tolist(),
            "L": None if self.L is None else self.L.tolist(),
            "k": None if self.k is None else self.k.tolist(),
            "lambda": lam,
            "lambda_design": list(self.lam_design),
            "decay_rate": self.decay_rate,
            "params": self.params,
            "certificate": self.certificate,
            "solver": self.solver,
            "solver_status": self.solver_status,
            "solve_time_s": float(self.solve_time_s),
            "package_version": self.package_version,
            "created": self.created,
        }

    def to_json_dict(self) -> dict[str, Any]:
        """CLI output: :meth:`to_dict` plus ``status`` ("certified" when the certificate passed)."""
        d = self.to_dict()
        passed = bool(self.certificate.get("passed", False)) if self.certificate else False
        d = {"status": "certified" if passed else "uncertified", **d}
        return d

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "GainSet":
        """Validate and build from a parsed JSON object: a gain set file, or the ``synthesis``
        object of a verification report (whose ``REPORT_FIELDS`` are ignored)."""
        if not isinstance(d, Mapping):
            raise GainSetError("gain set: top level must be a JSON object")
        if d.get("format") != FORMAT:
            raise GainSetError(f"gain set field 'format': expected {FORMAT!r}, got {_short(d.get('format'))}")
        ver = d.get("format_version")
        if ver != FORMAT_VERSION:
            raise GainSetError(f"gain set field 'format_version': unsupported {_short(ver)} (this build reads {FORMAT_VERSION})")
        for req in ("structure", "n", "m", "p"):
            if req not in d:
                raise GainSetError(f"gain set field '{req}': missing")
        known = {"format", "format_version", "structure", "plant", "n", "m", "p", "state_names", "N", "L", "k",
                 "lambda", "lambda_design", "decay_rate", "params", "certificate", "solver", "solver_status",
                 "solve_time_s", "package_version", "created", "status"}
        extra = sorted(set(d) - known - REPORT_FIELDS)
        if extra:
            raise GainSetError(f"gain set field '{extra[0]}': unknown field")
        n, m, p = d["n"], d["m"], d["p"]
        for name, v in (("n", n), ("m", m), ("p", p)):
            if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= _MAX_DIM:
                raise GainSetError(f"gain set field '{name}': expected an integer in [1, {_MAX_DIM}], got {_short(v)}")
        structure = d["structure"]
        N = None if d.get("N") is None else _matrix("N", d["N"], None)
        L = None if d.get("L") is None else _matrix("L", d["L"], (1, 1) if _reduced_order(structure) else (n, m))
        k = None if d.get("k") is None else _matrix("k", d["k"], (p, m))
        lam = d.get("lambda", [])
        lamd = d.get("lambda_design", [])
        for name, v in (("lambda", lam), ("lambda_design", lamd)):
            if not isinstance(v, list) or not all(_is_number(x) for x in v):
                raise GainSetError(f"gain set field '{name}': expected a list of finite numbers")
        for name, typ in (("params", dict), ("certificate", dict)):
            if not isinstance(d.get(name, {}), typ):
                raise GainSetError(f"gain set field '{name}': expected an object")
        for name in ("solver", "solver_status", "package_version", "created"):
            if name in d and not isinstance(d[name], str):
                raise GainSetError(f"gain set field '{name}': expected a string")
        if d.get("plant") is not None and not isinstance(d["plant"], str):
            raise GainSetError("gain set field 'plant': expected a string or null")
        sn = d.get("state_names", [])
        if not isinstance(sn, list) or not all(isinstance(x, str) for x in sn):
            raise GainSetError("gain set field 'state_names': expected a list of strings")
        dr = d.get("decay_rate")
        if dr is not None and not _is_number(dr):
            raise GainSetError(f"gain set field 'decay_rate': expected a finite number or null, got {_short(dr)}")
        st = d.get("solve_time_s", 0.0)
        if not _is_number(st):
            raise GainSetError(f"gain set field 'solve_time_s': expected a finite number, got {_short(st)}")
        kwargs: dict[str, Any] = dict(
            structure=structure, n=n, m=m, p=p, N=N, L=L, k=k, lam=tuple(lam), lam_design=tuple(lamd),
            decay_rate=None if dr is None else float(dr), params=d.get("params", {}),
            certificate=d.get("certificate", {}), solver=d.get("solver", ""),
            solver_status=d.get("solver_status", ""), solve_time_s=float(st), plant=d.get("plant"),
            state_names=tuple(sn))
        if "package_version" in d:
            kwargs["package_version"] = d["package_version"]
        if "created" in d:
            kwargs["created"] = d["created"]
        return cls(**kwargs)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write JSON atomically (temporary file in the same directory + ``os.replace``)."""
        path = Path(path)
        text = self.to_json()
        directory = path.parent if str(path.parent) else Path(".")
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
        try:
            from workbench.io import file_mode

            os.chmod(tmp, file_mode())  # not mkstemp's 0o600
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.write("\n")
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, structure: str | None = None, n: int | None = None,
             m: int | None = None, p: int | None = None, plant: str | None = None) -> "GainSet":
        """Read and validate; optionally :meth:`ensure_compatible` with a structure/plant size
        (and the plant name, when both the file and the caller name one)."""
        path = Path(path)
        try:
            if path.exists() and not path.is_dir() and not path.is_file():
                # a FIFO would block, /dev/zero would never end
                raise GainSetError(f"gain set file {str(path)!r}: not a regular file")
            with path.open("rb") as fh:
                raw = fh.read(_MAX_BYTES + 1)
            if len(raw) > _MAX_BYTES:
                raise GainSetError(f"gain set file {str(path)!r}: larger than {_MAX_BYTES // 1_000_000} MB")
            text = raw.decode("utf-8")
        except OSError as exc:
            raise GainSetError(f"gain set file {str(path)!r}: cannot read ({exc.strerror})") from None
        except UnicodeDecodeError:
            raise GainSetError(f"gain set file {str(path)!r}: not UTF-8 text") from None
        try:
            data = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(
                GainSetError(f"gain set file {str(path)!r}: non-standard JSON constant {c}")))
        except json.JSONDecodeError as exc:
            raise GainSetError(f"gain set file {str(path)!r}: invalid JSON at line {exc.lineno} ({exc.msg})") from None
        except RecursionError:
            raise GainSetError(f"gain set file {str(path)!r}: nested too deeply to be a gain set") from None
        except GainSetError:
            raise
        except ValueError as exc:  # e.g. an integer with more digits than Python converts
            reason = "an integer with thousands of digits" if "integer string conversion" in str(exc) else exc
            raise GainSetError(f"gain set file {str(path)!r}: invalid JSON ({reason})") from None
        try:
            gs = cls.from_dict(data)
        except RecursionError:
            raise GainSetError(f"gain set file {str(path)!r}: nested too deeply to be a gain set") from None
        gs.ensure_compatible(structure=structure, n=n, m=m, p=p, plant=plant)
        return gs
