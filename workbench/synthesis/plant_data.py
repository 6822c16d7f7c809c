"""The arrays of a numeric plant that every synthesis routine starts from (hand-written glue).

:func:`plant_arrays` reads ``A, B, C`` and the friction ports ``Bf, Ef`` with the sector slopes
λ [6.5] of each contact's law (refusing a law without a finite λ, SPEC §1) from a duck-typed
numeric plant (see :mod:`workbench.synthesis.design`). It lives apart from ``design`` so that
light consumers (:mod:`workbench.synthesis.lti`) need neither the LMI machinery nor the gain-set
module.

:class:`PlantData` is a numeric plant as plain values (no sympy object, picklable), fixed at
one set of parameter overrides: what the CLI keeps in its content-keyed cache so that a warm
``workbench synthesize`` needs no symbolic plant.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from .errors import SynthesisError

__all__ = ["PlantData", "plant_arrays"]


#: the attributes of a numeric plant that synthesis reads (:func:`plant_arrays`)
_NUMERIC = ("A", "B", "C", "E", "friction", "Bf", "Ef", "frictions")


@dataclass(frozen=True, eq=False)
class PlantData:
    """A numeric plant at fixed parameter values, as plain values (the duck-typed plant of
    :func:`workbench.synthesis.design.synthesize` outside robust mode).

    ``numeric(**overrides)`` gives the numbers (``A, B, C, E, friction, Bf, Ef, frictions,
    params``) for the ``overrides`` they were evaluated at and refuses others (the symbolic
    plant is not kept)."""

    name: str
    state_names: tuple[str, ...]
    overrides: dict[str, float]
    numbers: dict[str, Any]

    @classmethod
    def of(cls, plant: Any, overrides: Mapping[str, float] | None = None) -> "PlantData":
        """The numeric form of ``plant`` (e.g. a ``FrictionalPlant``) at ``overrides``."""
        over = dict(overrides or {})
        num = plant.numeric(**over)
        numbers = {k: getattr(num, k) for k in _NUMERIC} | {"params": dict(num.params)}
        return cls(str(plant.name), tuple(str(x) for x in (getattr(plant, "state_names", ()) or ())), over, numbers)

    @property
    def n(self) -> int:
        """Number of states."""
        return int(np.shape(self.numbers["A"])[0])

    def numeric(self, **overrides: float) -> SimpleNamespace:
        if dict(overrides) != self.overrides:
            raise SynthesisError(f"plant data of {self.name} fixed at {self.overrides}, asked for {overrides}",
                                 kind="input")
        return SimpleNamespace(name=self.name, **self.numbers)


def _sector(law: Any, label: str, contact: int | None = None) -> float:
    where = "" if contact is None else f" (contact {contact})"
    try:
        lam = float(law.sector_bound())
    except ValueError as exc:  # NoFiniteSectorBound is a ValueError subclass
        raise SynthesisError(f"refused{'' if label == 'nominal' else ' at ' + label}{where}: no finite sector "
                             f"bound λ [6.5]: {exc}", kind="structural",
                             details={"reason": str(exc)}) from None
    if not np.isfinite(lam):
        raise SynthesisError(f"refused{where}: no finite sector bound λ [6.5]", kind="structural")
    return lam


def plant_arrays(num: Any, label: str = "nominal") -> dict[str, Any]:
    """Extract ``A, B (input), C, Bf, Ef, lam (p,), p`` from a numeric plant."""
    A = np.asarray(num.A, float)
    B = np.asarray(num.B, float).reshape(A.shape[0], -1)
    C = np.atleast_2d(np.asarray(num.C, float))
    Bf = getattr(num, "Bf", None)
    if Bf is not None:
        Bf = np.asarray(Bf, float).reshape(A.shape[0], -1)
        Ef = np.atleast_2d(np.asarray(getattr(num, "Ef"), float))
        laws = tuple(getattr(num, "frictions"))
        if len(laws) != Bf.shape[1]:
            raise SynthesisError(f"plant: {Bf.shape[1]} friction columns but {len(laws)} friction laws",
                                 kind="input")
        lam = np.array([_sector(law, label, i + 1 if len(laws) > 1 else None) for i, law in enumerate(laws)])
    else:
        Bf = B
        Ef = np.atleast_2d(np.asarray(num.E, float))
        lam = np.array([_sector(num.friction, label)])
    return {"A": A, "B": B, "C": C, "Bf": Bf, "Ef": Ef, "lam": lam, "p": Bf.shape[1],
            "params": dict(getattr(num, "params", {}) or {})}
