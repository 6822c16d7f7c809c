"""Linear systems of a design as python-control objects (SPEC §3, §4).

Hand-written glue only: the matrices are assembled here from the plant and the gains, and
everything else (frequency responses, Bode and Nyquist plots, poles, interconnections) is
python-control's. Three systems:

:func:`spr_transfer`
    ``T(s) = H (sI − M)⁻¹ B_f`` with ``H = E_f − k C`` and ``M = A − L C − B_f Λ H``
    (Thm 6.4.1, [6.18]; ``Λ = diag(λ)`` of the sector slopes the certificate used) — the
    transfer function whose strict positive realness the certificate checks.
:func:`observer_ss`
    The observer [6.10] as it runs in the loop, ``x̂' = (A + BN − LC) x̂ + L y`` (the
    compensation cancels in the observer of S3 and S5), from the measured output ``y`` to the
    estimate ``x̂``, the linear control ``N x̂`` and, where the structure has compensation, the
    argument ``v̂ = E x̂ + k (y − C x̂)`` of F̂ [6.11] (``k = 0`` for S3).
:func:`closed_loop_ss`
    The linear part of the closed loop in ``(x, x̂)`` with the nonlinearity cut out: input
    ``w = F̂ − F`` (compensation minus friction; ``−F`` for S2) at the force port, outputs
    ``y``, the contact velocity ``v = E x`` and ``v̂``. Its poles are those of ``A + BN`` and
    ``A − LC`` (separation, Thm 6.4.2).

A *plant* is duck-typed as in :mod:`workbench.synthesis.design`: a :class:`FrictionalPlant`
(``numeric(**params)``), a numeric plant with ``A, B, C, E`` (and optionally ``Bf, Ef,
frictions``), or an object with such a ``plant`` attribute (a scenario or resolved scenario).
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from workbench.models.structures import STRUCTURES, get_structure

from .errors import SynthesisError
from .plant_data import plant_arrays

__all__ = ["spr_transfer", "observer_ss", "closed_loop_ss"]

#: structures with an n-dimensional observer x̂' = (A + BN − LC) x̂ + L y (S2 stores K in L)
_OBSERVER_STRUCTURES = tuple(s.id for s in STRUCTURES.values() if s.full_observer)
#: structures whose gain set holds the SPR pair (L, k) of Thm 6.4.1
_SPR_STRUCTURES = tuple(s.id for s in STRUCTURES.values() if s.designable)


def _plant(plant: Any, params: Mapping[str, float] | None) -> Any:
    """The numeric plant (without importing the LMI machinery of ``design``)."""
    if not hasattr(plant, "numeric") and not hasattr(plant, "A") and hasattr(plant, "plant"):
        plant = plant.plant  # Scenario / ResolvedScenario
    if hasattr(plant, "numeric"):
        try:
            return plant.numeric(**dict(params or {}))
        except (TypeError, KeyError, ValueError) as exc:
            raise SynthesisError(f"plant.numeric failed: {exc}", kind="input") from None
    if params:
        raise SynthesisError("params: needs a plant with a numeric(**overrides) method", kind="input")
    if not all(hasattr(plant, key) for key in "ABCE"):
        raise SynthesisError(f"plant: expected a plant with A, B, C, E, got {type(plant).__name__}", kind="input")
    return plant


def _arrays(gains: GainSet, plant: Any, params: Mapping[str, float] | None, what: str,
            structures: tuple[str, ...]) -> dict[str, np.ndarray]:
    # duck-typed (a GainSet): importing gainset here would close an import cycle, since
    # GainSet's python-control methods call this module
    if not all(hasattr(gains, a) for a in ("structure", "N", "L", "k", "lam_design")):
        raise SynthesisError(f"{what}: expected a GainSet, got {type(gains).__name__}", kind="input")
    if gains.structure not in structures:
        raise SynthesisError(f"{what}: structure {gains.structure} has no full-order observer of this kind "
                             f"(supported: {', '.join(structures)})", kind="input")
    num = _plant(plant, params)
    A = np.asarray(num.A, float)
    n = A.shape[0]
    B = np.asarray(num.B, float).reshape(n, -1)
    C = np.atleast_2d(np.asarray(num.C, float))
    Bf = np.asarray(getattr(num, "Bf", B), float).reshape(n, -1)
    Ef = np.atleast_2d(np.asarray(getattr(num, "Ef", num.E), float))
    gains.ensure_compatible(n=n, m=C.shape[0], p=Bf.shape[1])
    if gains.L is None or gains.N is None:
        raise SynthesisError(f"{what}: the gain set has no {'L' if gains.L is None else 'N'}", kind="input")
    k = np.zeros((Bf.shape[1], C.shape[0])) if gains.k is None else np.asarray(gains.k, float)
    return {"A": A, "B": B, "C": C, "Bf": Bf, "Ef": Ef, "N": np.asarray(gains.N, float),
            "L": np.asarray(gains.L, float), "k": k, "num": num}


def _names(num: Any, attr: str, count: int, prefix: str) -> list[str]:
    names = [str(x).replace(".", "_") for x in (getattr(num, attr, ()) or ())]
    return names if len(names) == count and len(set(names)) == count else [f"{prefix}{i + 1}" for i in range(count)]


def _form(sys: Any, form: str) -> Any:
    import control

    if form == "ss":
        return sys
    if form == "tf":
        return control.ss2tf(sys)
    raise SynthesisError(f"form: expected 'ss' or 'tf', got {form!r}", kind="input")


def spr_transfer(gains: GainSet, plant: Any, *, params: Mapping[str, float] | None = None,
                 lam: Any = None, form: str = "ss") -> Any:
    """``T(s) = H (sI − M)⁻¹ B_f`` of Thm 6.4.1 [6.18] for an S5 gain set.

    Parameters
    ----------
    gains : GainSet
        Structure S5 (``N``, ``L``, ``k``).
    plant
        The plant the gains are for (see the module docstring).
    params : mapping, optional
        Plant parameter overrides (``plant.numeric(**params)``).
    lam : float or (p,) array, optional
        Sector slopes λᵢ [6.5]. Default: the gain set's ``lam_design`` (the slopes its
        certificate used), else ``min(λ, 0)`` of the plant's friction law(s).
    form : {"ss", "tf"}
        Return a ``control.StateSpace`` (input ``w``, output ``v_err``) or a
        ``control.TransferFunction``.

    Returns
    -------
    control.StateSpace or control.TransferFunction
        ``A = M``, ``B = B_f``, ``C = H``, ``D = 0`` (p×p for p contacts; for p > 1 the
        certificate tests ``diag(D)·T`` with its multiplier D).

    Examples
    --------
    >>> import control
    >>> from workbench.models.library import get_plant
    >>> from workbench.synthesis import synthesize
    >>> plant = get_plant("rotating-arm-6.1")
    >>> T = synthesize(plant).spr_transfer(plant)
    >>> bool(min(control.frequency_response(T, [0.1, 10.0, 1e3]).complex.real) > 0)
    True
    """
    d = _arrays(gains, plant, params, "spr_transfer", _SPR_STRUCTURES)
    p = d["Bf"].shape[1]
    if lam is None:
        lam = gains.lam_design if gains.lam_design else None
    if lam is None:
        lam = np.minimum(plant_arrays(d["num"])["lam"], 0.0)
    lamv = np.broadcast_to(np.asarray(lam, float).ravel(), (p,))
    if not np.all(np.isfinite(lamv)):
        raise SynthesisError(f"lam: expected finite sector slopes, got {lamv.tolist()}", kind="input")
    H = d["Ef"] - d["k"] @ d["C"]
    M = d["A"] - d["L"] @ d["C"] - d["Bf"] @ np.diag(lamv) @ H
    import control

    sys = control.ss(M, d["Bf"], H, np.zeros((p, p)), inputs=["w"] if p == 1 else [f"w{i + 1}" for i in range(p)],
                     outputs=["v_err"] if p == 1 else [f"v_err{i + 1}" for i in range(p)], name="T")
    return _form(sys, form)


def observer_ss(gains: GainSet, plant: Any, *, params: Mapping[str, float] | None = None) -> Any:
    """The observer [6.10] with its controller, from ``y`` to ``x̂``, ``N x̂`` and ``v̂``.

    ``x̂' = (A + BN − LC) x̂ + L y``; outputs the estimate ``x̂`` (named after the plant's
    states with a ``hat `` prefix), ``u_lin = N x̂`` and, for S3/S5, ``v_hat = E_f x̂ + k (y − C x̂)``
    (the velocity at which F̂ is evaluated [6.11]; ``k = 0`` for S3).

    Parameters
    ----------
    gains : GainSet
        Structure S2, S3 or S5 (S2 stores its observer gain K as ``L``).
    plant, params
        As in :func:`spr_transfer`.

    Returns
    -------
    control.StateSpace
        n states, m inputs (the measured outputs), n + 1 (+ p) outputs.
    """
    d = _arrays(gains, plant, params, "observer_ss", _OBSERVER_STRUCTURES)
    A, B, C, N, L, k, Ef = d["A"], d["B"], d["C"], d["N"], d["L"], d["k"], d["Ef"]
    n, m = A.shape[0], C.shape[0]
    states = [f"hat {s}" for s in _names(d["num"], "state_names", n, "x")]
    Cs, Ds, outs = [np.eye(n), N], [np.zeros((n, m)), np.zeros((N.shape[0], m))], states + (
        ["u_lin"] if N.shape[0] == 1 else [f"u_lin{i + 1}" for i in range(N.shape[0])])
    if get_structure(gains.structure).compensated:  # F̂ at w = Ef x̂ + k(y − C x̂)
        p = Ef.shape[0]
        Cs.append(Ef - k @ C)
        Ds.append(k)
        outs += ["v_hat"] if p == 1 else [f"v_hat{i + 1}" for i in range(p)]
    import control

    return control.ss(A + B @ N - L @ C, L, np.vstack(Cs), np.vstack(Ds), states=states,
                      inputs=_names(d["num"], "output_names", m, "y"), outputs=outs, name="observer")


def closed_loop_ss(gains: GainSet, plant: Any, *, params: Mapping[str, float] | None = None) -> Any:
    """The linear part of the closed loop [6.13] in ``(x, x̂)``, friction cut out.

    ``ẋ = A x + B N x̂ + B w``, ``x̂' = L C x + (A + BN − LC) x̂`` with ``w = F̂ − F`` at the
    force port (``−F`` for S2); outputs ``y = C x``, the contact velocity ``v = E x`` and, for
    S3/S5, the velocity at which F̂ is evaluated, ``v_hat = E x̂`` (S3) or
    ``E x̂ + k (C x − C x̂)`` (S5). The friction loop closes ``w = F̂(v̂) − F(v)``. The matrices
    are the structure's closed loop (:meth:`workbench.models.structures.Structure.numeric_loop`,
    the linear part of the loop the verification simulates: its ``A``, ``B``, the rows ``C`` and
    ``G``).

    Parameters
    ----------
    gains : GainSet
        Structure S2, S3 or S5; one frictional contact (as the closed-loop structures, SPEC §3).
    plant, params
        As in :func:`spr_transfer`.

    Returns
    -------
    control.StateSpace
        2n states (plant, then observer), one input ``w``, m + 1 (+ 1) outputs. Its poles are
        the eigenvalues of ``A + BN`` and ``A − LC`` (Thm 6.4.2).
    """
    d = _arrays(gains, plant, params, "closed_loop_ss", _OBSERVER_STRUCTURES)
    A, B, C, N, L, k, Ef, Bf = d["A"], d["B"], d["C"], d["N"], d["L"], d["k"], d["Ef"], d["Bf"]
    n, m = A.shape[0], C.shape[0]
    if Bf.shape[1] != 1 or not np.allclose(Bf, B):
        raise SynthesisError("closed_loop_ss: needs one frictional contact acting at the input port (B_f = B)",
                             kind="input")
    if N.shape[0] != 1:
        raise SynthesisError(f"closed_loop_ss: N has {N.shape[0]} rows, the plant has one input", kind="input")
    st = get_structure(gains.structure)
    # the structure's own closed loop (the one the verification simulates), friction cut out
    loop = st.numeric_loop(A, B, C, Bf, Ef, {"N": N, st.observer_gain: L, "k": k})
    rows = [np.hstack([C, np.zeros((m, n))]), loop.C]
    outs = _names(d["num"], "output_names", m, "y") + ["v"]
    if loop.G is not None:  # F̂ at w = G z: Ef x̂ (S3) or Ef x̂ + k(y − C x̂) (S5)
        rows.append(loop.G)
        outs.append("v_hat")
    states = _names(d["num"], "state_names", n, "x")
    import control

    return control.ss(loop.A, loop.B, np.vstack(rows), np.zeros((len(outs), 1)), inputs=["w"], outputs=outs,
                      states=states + [f"hat {s}" for s in states], name="closed_loop")
