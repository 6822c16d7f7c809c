"""Checks of the values a caller hands to the library, one line each at the entry points.

The Python API validates as the CLI does: the same limits (:data:`LIMITS`, the bounds the CLI
applies to its options), the same one-line messages naming the field and the value, and the
project's error classes (:mod:`workbench.errors`), so a call from a notebook with a count of 0,
a negative margin, an infinite tolerance or an object of the wrong type fails at once with an
:class:`~workbench.errors.InputError` instead of running, or of a bare ``AttributeError`` deep
inside.

Hand-written on the standard library: each check is a comparison and a message.

Examples
--------
>>> from workbench.models.validate import check_number, check_count
>>> check_number("rtol", 1e-9, lo=0.0, hi=1.0, open_lo=True)
1e-09
>>> check_count("n_search", 0, lo=1, hi=10000)
Traceback (most recent call last):
    ...
workbench.errors.InputError: n_search: expected an integer in [1, 10000], got 0
"""
from __future__ import annotations

import math
import numbers
import os
from typing import Any

from workbench.errors import InputError
from workbench.io import short_repr as _short

__all__ = ["LIMITS", "is_finite_number", "check_number", "check_count", "check_limits", "check_range",
           "check_type", "check_path", "check_resolved", "check_gains", "check_scenario_arg", "check_plant"]

#: name of a keyword of the library → (lowest, highest, integer): the limits the CLI applies to
#: the options of the same name (``workbench.cli``), in the library's own keyword names
LIMITS: dict[str, tuple[float, float, bool]] = {
    "seed": (0, 2**32 - 1, True),
    "n_seeds": (1, 1000, True),
    "n_search": (1, 10000, True),
    "n_initial": (1, 10000, True),
    "samples": (0, 100_000, True),
    "workers": (1, 64, True),
    "eta": (1e-12, 1.0, False),
    "decay": (1e-9, 1e6, False),
    "horizon": (1e-9, 1e5, False),
    "t_end": (1e-9, 1e5, False),
    "rtol": (1e-14, 0.1, False),
    "atol": (1e-300, 1.0, False),
}


def is_finite_number(x: Any) -> bool:
    """True for an ``int`` or ``float`` (not ``bool``) that is a finite double: a NaN, an
    infinity and an integer beyond 1.8e308 are not.

    Examples
    --------
    >>> is_finite_number(3), is_finite_number(10**400), is_finite_number(float("nan")), is_finite_number(True)
    (True, False, False, False)
    """
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        return False
    try:
        return math.isfinite(float(x))
    except (OverflowError, ValueError, TypeError):
        return False


def check_number(name: str, value: Any, *, lo: float = -math.inf, hi: float = math.inf,
                 open_lo: bool = False, open_hi: bool = False) -> float:
    """``value`` as a float when it is a finite real number in ``[lo, hi]`` (an open end with
    ``open_lo`` / ``open_hi``), else :class:`~workbench.errors.InputError` naming ``name`` and
    the value."""
    if is_finite_number(value):
        v = float(value)
        if (v > lo if open_lo else v >= lo) and (v < hi if open_hi else v <= hi):
            return v
    interval = f"{'(' if open_lo else '['}{lo:g}, {hi:g}{')' if open_hi else ']'}"
    raise InputError(f"{name}: expected a finite number in {interval}, got {_short(value)}")


def check_count(name: str, value: Any, *, lo: int = 0, hi: int = 10**9) -> int:
    """``value`` when it is an integer in ``[lo, hi]`` (a float like ``3.0`` is not), else
    :class:`~workbench.errors.InputError`."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) and lo <= value <= hi:
        return int(value)
    raise InputError(f"{name}: expected an integer in [{lo}, {hi}], got {_short(value)}")


def check_limits(**values: Any) -> None:
    """Apply :data:`LIMITS` to the keywords given (``None``: not given, skipped).

    Examples
    --------
    >>> check_limits(n_search=None, seed=0, rtol=1e-9)
    >>> check_limits(rtol=float("inf"))
    Traceback (most recent call last):
        ...
    workbench.errors.InputError: rtol: expected a finite number in [1e-14, 0.1], got inf
    """
    for name, value in values.items():
        if value is None:
            continue
        lo, hi, integer = LIMITS[name]
        if integer:
            check_count(name, value, lo=int(lo), hi=int(hi))
        else:
            check_number(name, value, lo=lo, hi=hi)


def check_range(name: str, lo: Any, hi: Any, *, bound: float = 1e12) -> tuple[float, float]:
    """A parameter range ``lo < hi`` of finite numbers within ``±bound`` (the CLI's ``--from``,
    ``--to``), else :class:`~workbench.errors.InputError` naming the parameter."""
    a = check_number(f"{name} range start", lo, lo=-bound, hi=bound)
    b = check_number(f"{name} range end", hi, lo=-bound, hi=bound)
    if not a < b:
        raise InputError(f"{name}: expected a range start < end, got [{a:g}, {b:g}]")
    return a, b


def check_type(name: str, value: Any, kinds: type | tuple[type, ...], what: str) -> Any:
    """``value`` when it is an instance of ``kinds``, else :class:`~workbench.errors.InputError`
    ``"<name>: expected <what>, got <type>"``."""
    if isinstance(value, kinds):
        return value
    raise InputError(f"{name}: expected {what}, got {type(value).__name__} {_short(value)}")


def check_path(name: str, value: Any) -> str:
    """A non-empty file path (``str`` or path-like), else :class:`~workbench.errors.InputError`."""
    if isinstance(value, (str, os.PathLike)) and str(os.fspath(value)).strip():
        return os.fspath(value)
    raise InputError(f"{name}: expected a file path, got {_short(value)}")


def check_resolved(value: Any, name: str = "resolved") -> Any:
    """``value`` when it is a :class:`~workbench.models.scenario.ResolvedScenario`, else an
    :class:`~workbench.errors.InputError` that says how to get one (a :class:`Scenario` is
    resolved by ``scenario.resolve(overrides)``)."""
    from workbench.models.scenario import ResolvedScenario, Scenario

    if isinstance(value, ResolvedScenario):
        return value
    hint = " (call scenario.resolve() first)" if isinstance(value, Scenario) else ""
    raise InputError(f"{name}: expected a resolved scenario{hint}, got {type(value).__name__}")


def check_scenario_arg(value: Any, name: str = "scenario") -> Any:
    """``value`` when it is a :class:`Scenario`, a built-in name or a TOML path, else
    :class:`~workbench.errors.InputError`."""
    from workbench.models.scenario import ResolvedScenario, Scenario

    if isinstance(value, (Scenario, str, os.PathLike)):
        return value
    hint = " (pass its .scenario)" if isinstance(value, ResolvedScenario) else ""
    raise InputError(f"{name}: expected a Scenario, a built-in scenario name or a TOML file{hint}, "
                     f"got {type(value).__name__}")


def check_gains(value: Any, name: str = "gains") -> Any:
    """``value`` when it is ``None``, a mapping of gains or a gain-set file path (``str`` or
    path-like; read by the caller), else :class:`~workbench.errors.InputError`."""
    from collections.abc import Mapping

    if value is None or isinstance(value, Mapping):
        return value
    if isinstance(value, (str, os.PathLike)):
        return check_path(name, value)
    raise InputError(f"{name}: expected a mapping of gains or a gain-set file path, got {type(value).__name__}")


def check_plant(value: Any, name: str = "plant") -> Any:
    """``value`` when it is a plant (it has ``numeric()``: a library plant, a scenario's
    ``.plant`` or plant data), else :class:`~workbench.errors.InputError`."""
    if callable(getattr(value, "numeric", None)) or hasattr(value, "A") and hasattr(value, "C"):
        return value
    raise InputError(f"{name}: expected a plant (workbench.get_plant(name) or a scenario's .plant), "
                     f"got {type(value).__name__}")
