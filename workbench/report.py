"""The verification report and the helpers it is built from (:mod:`workbench.pipeline` builds
it for every number of friction contacts).

One home for: the simulation tolerances of a verdict (``SIM_RTOL``, ``SIM_ATOL``), the verdict
values (:class:`Verdict`), the report type (``report.json``, docs/cli.md), the
certificate-as-reasons rule and the limit-cycle search box.
"""
from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["SIM_RTOL", "SIM_ATOL", "Verdict", "VerificationReport", "finite_or_none", "certificate_check",
           "check_dict", "certificate_dict", "linear_checks", "search_box"]

#: relative / absolute tolerances of the verdict's simulations (exact Filippov method)
SIM_RTOL, SIM_ATOL = 1e-10, 1e-12


class Verdict(enum.StrEnum):
    """The verdict of a verification: ``pass`` when no condition failed, else ``fail`` (a
    ``StrEnum``: it compares equal to, and is written to JSON as, its string)."""

    PASS = "pass"
    FAIL = "fail"

    @classmethod
    def of(cls, reasons: Any) -> "Verdict":
        """``PASS`` for no reasons, ``FAIL`` otherwise (the one verdict rule).

        Examples
        --------
        >>> Verdict.of([]), Verdict.of(["limit cycle found"])
        (<Verdict.PASS: 'pass'>, <Verdict.FAIL: 'fail'>)
        """
        return cls.FAIL if list(reasons) else cls.PASS


@dataclass(frozen=True)
class VerificationReport:
    """Everything a verdict rests on; ``to_dict()`` is ``report.json`` (docs/cli.md).

    The JSON fields are plain data; the objects they were computed from are kept beside them
    (not in the JSON): ``loop`` (the ``ClosedLoop`` simulated, of p ≥ 1 contacts), ``resolved`` (the resolved scenario), ``trajectory_verdicts``
    (one :class:`workbench.pipeline.TrajectoryVerdict` per initial condition), ``equilibria``
    (the equilibrium set or box, None when it could not be computed) and ``orbits`` (the
    :class:`~workbench.verify.orbits.shooting.PeriodicOrbit` of every cycle found); for the
    verdict at a sample rate (:func:`workbench.rate.verify_sampled`) ``runs`` (the sampled-data
    trajectories it judged) and ``compensator`` (the
    :class:`~workbench.verify.simulation.sampled.DiscreteCompensator` run); after a synthesis
    ``synthesised_gain_set`` (the :class:`~workbench.synthesis.gainset.GainSet`).
    """

    scenario: str
    structure: str
    params: Mapping[str, float]
    verdict: Verdict
    reasons: tuple[str, ...]
    gains: Mapping[str, Any]
    certificate: Mapping[str, Any] | None
    checks: Mapping[str, Any]
    cycles: tuple[Mapping[str, Any], ...]
    steady_state_error_bound: float | None
    equilibrium_set: Mapping[str, Any] | None
    trajectories: tuple[Mapping[str, Any], ...]
    search: Mapping[str, Any]
    timings: Mapping[str, float]
    synthesis: Mapping[str, Any] | None = None
    comparison: Mapping[str, Any] | None = None
    loop: Any = None
    resolved: Any = None
    trajectory_verdicts: tuple[Any, ...] = field(default=())
    equilibria: Any = None
    orbits: tuple[Any, ...] = field(default=())
    runs: tuple[Any, ...] = field(default=())
    compensator: Any = None
    synthesised_gain_set: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))

    @property
    def passed(self) -> bool:
        return self.verdict is Verdict.PASS

    @property
    def simulated(self) -> tuple[Any, ...]:
        """The simulated :class:`~workbench.verify.simulation.trajectory.Trajectory` objects, one
        per initial condition (the sampled-data runs of a verdict at a sample rate)."""
        return tuple(self.runs) or tuple(tv.trajectory for tv in self.trajectory_verdicts)

    @property
    def extras(self) -> dict[str, Any]:
        """The objects beside the JSON as one mapping (``trajectories``, ``loop``, ``resolved``,
        ``equilibrium_set``, ``cycle_objects``), for code written against that form."""
        return {"trajectories": list(self.simulated), "loop": self.loop, "resolved": self.resolved,
                "equilibrium_set": self.equilibria, "cycle_objects": tuple(self.orbits),
                "compensator": self.compensator, "gain_set": self.synthesised_gain_set}

    @property
    def gain_set(self) -> Any:
        """The :class:`workbench.synthesis.gainset.GainSet` of the design: the synthesised one
        after a synthesis, else the gains verified (:meth:`verified_gain_set`; ``None`` only
        for a report without its resolved scenario): ``report.gain_set.save("gains.json")``,
        ``report.gain_set.closed_loop_ss(plant)``."""
        gs = self.synthesised_gain_set
        if gs is None and self.synthesis and "format" in self.synthesis:
            from workbench.synthesis.gainset import GainSet

            gs = GainSet.from_dict(self.synthesis)
        return gs if gs is not None else self.verified_gain_set()

    def verified_gain_set(self) -> Any:
        """The gains this verdict was reached with as a
        :class:`~workbench.synthesis.gainset.GainSet` (``gains.json`` of ``workbench verify``
        and ``synthesize-and-verify``): the resolved scenario's N, L, k (synthesised or fixed)
        with the synthesis record's λ, decay rate, solver and the certificate; ``None`` when
        the report does not hold its resolved scenario.

        Examples
        --------
        >>> from workbench.pipeline import run_verification          # doctest: +SKIP
        >>> run_verification("thesis-6.5-rotating-arm").verified_gain_set().structure   # doctest: +SKIP
        'S5'
        """
        res = self.resolved
        if res is None:
            return None
        from workbench.synthesis.gainset import GainSet

        syn = self.synthesis or {}
        g = {k: np.atleast_2d(np.asarray(v, dtype=float)) for k, v in res.gains.items() if k in ("N", "L", "k")}
        return GainSet(structure=self.structure, n=res.plant.n, m=res.plant.C.shape[0], p=res.plant.contacts,
                       N=g.get("N"), L=g.get("L"), k=g.get("k"),
                       lam=tuple(np.ravel(syn.get("lambda", []))), decay_rate=syn.get("decay_rate"),
                       params={"design": dict(res.design), "gains": res.gains_dict(), "scenario": self.scenario,
                               "objective": syn.get("params", {}).get("objective")
                               if isinstance(syn.get("params"), dict) else None},
                       certificate=dict(self.certificate or {}), solver=str(syn.get("solver", "")),
                       solver_status=str(syn.get("solver_status", "")), plant=res.plant.name,
                       state_names=tuple(res.plant.state_names))

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": "workbench.report/1",
            "scenario": self.scenario, "structure": self.structure, "params": dict(self.params),
            "verdict": str(self.verdict), "reasons": list(self.reasons), "gains": dict(self.gains),
            "certificate": None if self.certificate is None else dict(self.certificate),
            "checks": dict(self.checks), "cycles": [dict(c) for c in self.cycles],
            "steady_state_error_bound": finite_or_none(self.steady_state_error_bound),
            "equilibrium_set": None if self.equilibrium_set is None else dict(self.equilibrium_set),
            "trajectories": [dict(t) for t in self.trajectories], "search": dict(self.search),
            "timings": dict(self.timings), "synthesis": None if self.synthesis is None else dict(self.synthesis),
            "without_compensation": None if self.comparison is None else dict(self.comparison),
        }


def finite_or_none(x: float | None) -> float | str | None:
    if x is None:
        return None
    if math.isinf(x):
        return "inf"
    if math.isnan(x):
        return None
    return float(x)


def linear_checks(loop_A: Any, res: Any) -> tuple[dict[str, Any], list[str]]:
    """The linear conditions of a verdict: the closed loop's linear part Hurwitz and, for the
    structures with a full-order observer, A + BN Hurwitz [Thm 6.4.2] (separation).

    ``loop_A`` is the closed loop's linear part; ``res`` the resolved scenario (``plant`` with
    NumPy ``A``, ``B``; ``gains["N"]``; ``structure``). Returns ``(checks, reasons)``; a failed
    condition is a reason.
    """
    from workbench.models.structures import get_structure

    reasons: list[str] = []
    eig = np.linalg.eigvals(np.asarray(loop_A, dtype=float))
    checks: dict[str, Any] = {"linear_part_max_real_eig": float(eig.real.max()),
                              "linear_part_hurwitz": bool(eig.real.max() < 0)}
    if not checks["linear_part_hurwitz"]:
        reasons.append(f"linear part of the closed loop is not Hurwitz (max Re λ = {eig.real.max():.4g})")
    if get_structure(res.structure).full_observer:
        plant, g = res.plant, res.gains
        ctrl = np.linalg.eigvals(plant.A + plant.B @ g["N"])
        checks["controller_max_real_eig"] = float(ctrl.real.max())
        if ctrl.real.max() >= 0:
            reasons.append(f"A + BN is not Hurwitz (max Re λ = {ctrl.real.max():.4g}) [Thm 6.4.2]")
    return checks, reasons


def certificate_check(certify: Any) -> tuple[dict[str, Any], list[str]]:
    """Run ``certify()`` (an S5 certificate of given gains) and return (certificate dict,
    reasons): a failed check or a law without a finite sector bound is a reason, not an error."""
    from workbench.synthesis.errors import SynthesisError

    try:
        return certificate_dict(certify()), []
    except SynthesisError as exc:
        return {"passed": False, "reason": str(exc)}, [f"SPR certificate fails: {exc}"]
    except ValueError as exc:  # no finite sector bound
        return {"passed": False, "reason": str(exc)}, [f"no certificate possible: {exc}"]


def check_dict(check: Any) -> dict[str, Any]:
    if hasattr(check, "to_dict"):
        return check.to_dict()
    return {"passed": bool(getattr(check, "passed", False)), "detail": str(check)}


def certificate_dict(cert: Any) -> dict[str, Any]:
    d = cert.summary() if hasattr(cert, "summary") else dict(cert)
    d.setdefault("passed", bool(getattr(cert, "passed", True)))
    return d


# ---------------------------------------------------------------------------------- search box
def search_box(trajectories: list[Any], bound: float | None, position_index: int = 0,
               nz: int | None = None) -> tuple[list[float], list[float]]:
    """Box for the limit-cycle search: 1.2 × the range each state reached in the simulations,
    at least 2 × the steady-state bound in the position and a floor of 1e−3 of the largest range."""
    zs = np.vstack([np.abs(tr.z).max(axis=0) for tr in trajectories])
    half = 1.2 * zs.max(axis=0)
    if bound is not None and math.isfinite(bound):
        half[position_index] = max(half[position_index], 2.0 * bound)
    half = np.maximum(half, 1e-3 * max(half.max(), 1e-12))
    return ([-float(h) for h in half], [float(h) for h in half])
