"""Error type and check record shared by the synthesis modules.

Hand-written (no library code). A :class:`Check` is one named, scale-aware test of a
certificate or of a structural pre-condition, with the measured value, the threshold and
the signed margin; :class:`SynthesisError` carries the first failed check (if any) so that
the CLI can print a one-line reason and emit a JSON-ready dict.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from workbench.errors import STATUS_BY_KIND, SynthesisError, _json_float

__all__ = ["Check", "SynthesisError", "STATUS_BY_KIND"]


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "nan"
    return f"{x:.4g}"


@dataclass(frozen=True)
class Check:
    """One verification test.

    Parameters
    ----------
    name : str
        Short identifier, e.g. ``"spr_frequency"``.
    passed : bool
        Outcome.
    value : float
        Measured (usually dimensionless, normalised) quantity.
    threshold : float
        Value the quantity must exceed (``sense == ">"``) or stay below (``sense == "<"``).
    sense : str
        ``">"`` or ``"<"``.
    detail : str
        Human-readable description of what was measured (one line).
    """

    name: str
    passed: bool
    value: float
    threshold: float
    sense: str = ">"
    detail: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def margin(self) -> float:
        """Signed distance to the threshold (> 0 when passed)."""
        if self.sense == ">":
            return float(self.value - self.threshold)
        return float(self.threshold - self.value)

    def describe(self) -> str:
        """One-line description: ``name: detail = value (needs > threshold)``."""
        what = self.detail or self.name
        verdict = "ok" if self.passed else f"FAILED by {_fmt(abs(self.margin))}"
        return (f"{self.name}: {what} = {_fmt(self.value)} (needs {self.sense} "
                f"{_fmt(self.threshold)}; {verdict})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``passed, value, threshold, sense, margin, detail`` (+ extras)."""
        d: dict[str, Any] = {
            "passed": bool(self.passed),
            "value": _json_float(self.value),
            "threshold": _json_float(self.threshold),
            "sense": self.sense,
            "margin": _json_float(self.margin),
            "detail": self.detail,
        }
        for k, v in self.extra.items():
            d[k] = _json_float(v) if isinstance(v, float) else v
        return d
