"""SPR/KYP observer synthesis for structure S5 as an LMI (SPEC §4, Thm 6.4.1, [6.18]).

What is hand-written and what is library code
---------------------------------------------
* The LMI (below), the structural pre-checks, the fixed-mode decay bound (:func:`decay_bound`),
  the objectives (regularised feasibility, max decay by bisection = generalised eigenvalue
  problem, min gain, min noise = an H2 LMI with the same P), the default bounds, the unit-free
  coordinate scaling (:class:`UnitScaling`), the robust vertex bookkeeping, the p-contact multiplier form, the
  polishing of P and the cache of compiled problems are ours.
* cvxpy (DPP ``Parameter``s) builds and canonicalises the conic problem once per structure
  ``(n, m, p, vertex pattern, options, solver)``; Clarabel (default) or SCS solves it. From
  ``REDUCED_P_MIN_N`` states on, the one-contact feasibility LMI (no gain bounds) is assembled
  as Clarabel's conic data by :class:`_DirectFeasibleLMI` instead (the same problem; cvxpy's
  canonicalisation would dominate a fresh design there), and Clarabel runs with
  ``LARGE_N_CLARABEL_OPTIONS``. Solves
  use ``warm_start=False`` so that a design does not depend on what the cached solver object
  saw before (results are reproducible regardless of the cache state).
* The solver's answer is never trusted: :func:`workbench.synthesis.certificate.verify_certificate`
  re-checks it with dense linear algebra and a frequency test (SPEC §4, last paragraph).

The LMI (ours, SPEC §4)
-----------------------
With ``H = E − kC``, ``M = A − LC − λBH``, ``Y = PL`` and ``PB = Hᵀ``:
``PM + MᵀP = PA + AᵀP − YC − CᵀYᵀ − 2λHᵀH``; for λ < 0 a Schur complement gives ::

    P ⪰ τI,   BᵀP = E − kC,
    [ PA + AᵀP − YC − CᵀYᵀ + 2εP    (E − kC)ᵀ   ]
    [ E − kC                         −1/(2|λ|)   ]  ⪯ 0,

so ``Q = −(PM + MᵀP) ⪰ 2εP`` (V = eᵀPe decays at rate 2ε, ‖e‖ at rate ε), then
``L = P⁻¹Y``. The problem is solved in unit-free coordinates (states, outputs, friction
force, contact velocity and time scaled by :class:`UnitScaling`, so that the same physical
plant written in other units gives the same LMI and the same physical gains) and P is finally polished so that BᵀP = H holds to
rounding (:func:`~workbench.synthesis.certificate.polish_P`). For λ ≥ 0 the
design uses λ_d = min(λ, 0) = 0, i.e. drops the (non-positive) −2λHᵀH term: a sufficient
condition, since the sector [λ, ∞) lies inside [0, ∞).

p contacts (beyond the thesis, SPEC §2): ``ẋ = Ax − B_f F(E_f x) + Bu``, ``H = E_f − KC``
(K is p×m), diagonal multiplier D ≻ 0 with ``B_fᵀP = DH``. Writing ``G = DK`` the equality
``B_fᵀP = DE_f − GC`` is linear and the Schur block becomes ``[X + 2εP, (DH)ᵀ; DH,
−diag(d_i/(2|λ_i|))] ⪯ 0``; D is normalised by ``Σd_i = p``. One contact is the special case
D = 1 (no normalisation needed, the equality fixes the scale).

Robust mode: the LMI is imposed at every vertex of a parameter box with common (P, Y, k).
A common P can satisfy ``B_vᵀP = H`` at all vertices only through a vertex-dependent
multiplier; when B_v = B·diag(s_v) (s_v > 0, e.g. an uncertain inertia) the multiplier
``D_v = D·diag(s_v)`` makes the single equality ``BᵀP = DH`` exact at every vertex and the
vertex block becomes ``−diag(d_i/(2 s_vi |λ_vi|))``. Vertices where B is not a positive
rescaling of the nominal B, or where C or E change, are refused with that reason.

Strictness and margins: P ⪰ τI with τ = 10·(solver tolerance)·‖E‖/‖B‖ (the natural scale of
P, since PB = Hᵀ), and a relative decay margin ε ≥ ε₀ = 10⁻³·ω_ref in ``feasible`` mode, where
``ω_ref = max(ρ(A), max_i |λ_i|·|E_i b_i|)`` [1/s] — keeping the solution off the
feasibility boundary (Q ⪰ 2ε₀P ≻ 0).

Documented default bounds for ``max-decay`` (the rate is unbounded without a gain bound,
SPEC §4): ``|k| ≤ DEFAULT_K_BOUND_FACTOR × k_min`` where k_min is the smallest ‖k‖ for which
the LMI is feasible at ε₀ (floored at 0.1·ω_ref·‖E‖/‖C‖); if some contact has C b_i ≠ 0 the
injection L also enters the high-frequency gain and a default sufficient bound
``‖L‖ ≤ DEFAULT_L_BOUND_FACTOR × ρ₀`` (ρ₀ = √(λmax(LᵀPL)/λmin(P)) of the ε₀ solution, the
smallest ρ of the sufficient condition P ⪰ qI, [P, Y; Yᵀ, ρ²qI] ⪰ 0 it meets) is added; a
cap ``ε ≤ DECAY_CAP_FACTOR·ω_ref`` is the last backstop. The design reports which bound
was active.
"""
from __future__ import annotations

import itertools
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from .certificate import balance_scaling as _balance
from .certificate import (DECAY_BACKOFF, TOLERANCES, Certificate, pbh_observability_margin,
                          polish_P, verify_certificate)
from .errors import Check, SynthesisError
from .time_limit import after_solve, check_time, solver_options
from .solver_failures import is_solver_panic, panics_as_solver_errors

__all__ = [
    "ObserverDesign",
    "synthesize_observer",
    "UnitScaling",
    "DecayBound",
    "decay_bound",
    "ParetoPoint",
    "decay_noise_front",
    "certify_observer",
    "structural_checks",
    "clear_cache",
    "cache_info",
    "OBJECTIVES",
    "DEFAULT_K_BOUND_FACTOR",
    "DEFAULT_L_BOUND_FACTOR",
    "DECAY_MARGIN_REL",
    "DECAY_CAP_FACTOR",
]

#: The objectives of :func:`synthesize_observer` (feasibility, largest decay rate, smallest gains,
#: smallest RMS (H2-type) bound from sampled measurement noise to the velocity-estimate error).
OBJECTIVES = ("feasible", "max-decay", "min-gain", "min-noise")

#: max-decay default: |k| ≤ DEFAULT_K_BOUND_FACTOR × (smallest feasible ‖k‖ at ε₀).
DEFAULT_K_BOUND_FACTOR = 2.0
#: max-decay default when some C b_i ≠ 0: ‖L‖ ≤ DEFAULT_L_BOUND_FACTOR × ρ₀.
DEFAULT_L_BOUND_FACTOR = 10.0
#: relative decay margin of the feasible mode: ε₀ = DECAY_MARGIN_REL · ω_ref.
DECAY_MARGIN_REL = 1e-3
#: decay cap of the max-decay bisection: ε ≤ DECAY_CAP_FACTOR · ω_ref.
DECAY_CAP_FACTOR = 1e3
#: max-decay first tries these fractions of the bisection's supremum (the first that certifies is
#: the lower end of a bisection on the certified side, see :func:`_certified_max_decay`).
MAX_DECAY_BACKOFFS = (0.99, 0.95, 0.8, 0.5, 0.25)
#: relative width at which the certified-side bisection of max-decay stops.
CERTIFIED_RTOL = 1.5e-2
#: relative stopping tolerance of the decay bisection and of the gain-bound bisection.
DECAY_RTOL = 2e-3
GAIN_RTOL = 1e-2
#: feasible fall-back: P_s ⪰ FEASIBLE_TAU_REL·(‖E_s‖/‖B_s‖)·I in scaled coordinates.
FEASIBLE_TAU_REL = 1e-3
#: solver accuracy used to set τ of P ⪰ τI.
SOLVER_TOL = {"CLARABEL": 1e-8, "SCS": 1e-4}
#: min-noise returns the interior-point design with J ≤ (1 + NOISE_RELAX) × the smallest bound.
NOISE_RELAX = 1e-2
#: min-noise default sample time h = NOISE_SAMPLE_REL / ω_ref (5 kHz-like for the Table 6.1 arm).
NOISE_SAMPLE_REL = 0.02
#: relative tolerance under which C·B, C·A·B are treated as structurally zero.
STRUCT_ZERO_RTOL = 1e-10
#: From this many states on, the LMI is first solved without its separate cone P_s ⪰ P_min (the
#: KYP LMI alone; Clarabel's KKT system then has about half the rows, and its dense PSD blocks
#: dominate the cost, which grows like n⁶) and with Clarabel's supernodal ``faer`` factorisation;
#: a solution whose P_s satisfies P_s ⪰ P_min (checked by its eigenvalues) solves the full problem
#: too — optimal when it is optimal for the relaxed one — otherwise the full problem is solved.
#: Below it the full formulation is solved directly (small problems are fast either way).
REDUCED_P_MIN_N = 16
#: Clarabel settings from REDUCED_P_MIN_N states on. cvxpy's DPP form stores every entry that a
#: parameter *could* make non-zero, so the conic matrix handed to Clarabel carries the plant's
#: structural zeros as explicit zeros (n = 40 chain: 66 500 stored entries, 4 022 non-zero);
#: ``input_sparse_dropzeros`` lets Clarabel drop them before its fill-reducing ordering, so the
#: KKT factorisation sees the true sparsity (the same problem, the same iterates up to rounding).
#: ``faer`` is Clarabel's supernodal LDLᵀ (one thread: the cores are shared). Chordal
#: decomposition stays off: with the zeros dropped Clarabel would otherwise split the LMI's PSD
#: cone along its structural zeros (e.g. the −1/(2|λ|) corner), a reformulation whose central
#: path ends at another interior point — the design would change with the data's storage.
#: From REDUCED_P_MIN_N states on, the relaxed feasibility LMI (one contact, no gain bounds) is
#: assembled as Clarabel's conic data directly (:class:`_DirectFeasibleLMI`, the same problem as
#: cvxpy's, whose canonicalisation then dominates a fresh design); False: through cvxpy.
DIRECT_FEASIBLE_LMI = True
LARGE_N_CLARABEL_OPTIONS: Mapping[str, Any] = {"direct_solve_method": "faer", "max_threads": 1,
                                               "input_sparse_dropzeros": True,
                                               "chordal_decomposition_enable": False}


# ---------------------------------------------------------------------------------------
# input handling
# ---------------------------------------------------------------------------------------
def _arr(x: Any, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SynthesisError(f"{name}: not a numeric array ({exc})", kind="input") from None
    if not np.all(np.isfinite(a)):
        raise SynthesisError(f"{name}: contains non-finite values", kind="input")
    return a


@dataclass(frozen=True)
class _Data:
    A: np.ndarray
    Bf: np.ndarray
    C: np.ndarray
    Ef: np.ndarray
    lam: np.ndarray
    lam_d: np.ndarray

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.C.shape[0]

    @property
    def p(self) -> int:
        return self.Bf.shape[1]


def _prepare(A: Any, B: Any, C: Any, E: Any, lam: Any) -> _Data:
    A = _arr(A, "A")
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise SynthesisError(f"A: expected a square (n, n) matrix, got shape {A.shape}", kind="input")
    n = A.shape[0]
    B = _arr(B, "B")
    if B.ndim == 1:
        B = B.reshape(n, 1) if B.size == n else B
    if B.ndim != 2 or B.shape[0] != n:
        raise SynthesisError(f"B: expected shape ({n}, p), got {B.shape}", kind="input")
    p = B.shape[1]
    E = _arr(E, "E")
    if E.ndim == 1 and E.size == n * p:
        E = E.reshape(p, n)
    if E.ndim != 2 or E.shape != (p, n):
        raise SynthesisError(f"E: expected shape ({p}, {n}), got {E.shape}", kind="input")
    C = _arr(C, "C")
    if C.ndim == 1 and C.size == n:
        C = C.reshape(1, n)
    if C.ndim != 2 or C.shape[1] != n or C.shape[0] == 0:
        raise SynthesisError(f"C: expected shape (m, {n}), got {C.shape}", kind="input")
    try:
        lamv = np.asarray(lam, dtype=float).ravel()
    except (TypeError, ValueError):
        raise SynthesisError("lambda: not numeric", kind="input") from None
    if lamv.size == 1 and p > 1:
        lamv = np.full(p, lamv[0])
    if lamv.size != p:
        raise SynthesisError(f"lambda: expected {p} sector slopes (one per contact), got {lamv.size}",
                             kind="input")
    if not np.all(np.isfinite(lamv)):
        raise SynthesisError("no finite sector bound λ: the incremental sector condition [6.5] "
                             "fails, the design theory does not apply (SPEC §1)", kind="structural")
    return _Data(A, B, C, E, lamv, np.minimum(lamv, 0.0))


@dataclass(frozen=True)
class _Vertex:
    A: np.ndarray
    Bf: np.ndarray
    s: np.ndarray        # B_v = B_nom · diag(s)
    lam_d: np.ndarray
    label: str


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.allclose(a, b, rtol=1e-12, atol=0)``, answered at once when the two are equal (the
    measurement and contact rows of a robust box's vertices mostly are)."""
    if a.shape == b.shape and bool((a == b).all()):
        return True
    return bool(np.allclose(a, b, rtol=1e-12, atol=0))


def _prepare_vertices(d: _Data, vertices: Sequence[Any] | None) -> list[_Vertex]:
    out: list[_Vertex] = [_Vertex(d.A, d.Bf, np.ones(d.p), d.lam_d, "nominal")]
    if not vertices:
        return out
    nb2 = np.sum(d.Bf ** 2, axis=0)
    for i, v in enumerate(vertices):
        check_time("preparing the robust box's vertices", i, len(vertices))
        if isinstance(v, Mapping):
            Av, Bv, lv = v["A"], v["B"], v["lam"]
            label = str(v.get("label", f"vertex {i}"))
            Cv, Ev = v.get("C"), v.get("E")
        else:
            Av, Bv, lv = v[0], v[1], v[2]
            label = f"vertex {i}"
            Cv = Ev = None
        dv = _prepare(Av, Bv, d.C if Cv is None else Cv, d.Ef if Ev is None else Ev, lv)
        if dv.A.shape != d.A.shape or dv.Bf.shape != d.Bf.shape:
            raise SynthesisError(f"robust mode: {label} has different dimensions", kind="input")
        if not (_close(dv.C, d.C) and _close(dv.Ef, d.Ef)):
            raise SynthesisError(f"robust mode: C or E changes at {label}; a common observer "
                                 "needs fixed measurement and contact-velocity rows", kind="input")
        s = np.sum(d.Bf * dv.Bf, axis=0) / nb2
        resid = np.linalg.norm(dv.Bf - d.Bf * s, axis=0)
        if np.any(s <= 0) or np.any(resid > 1e-9 * np.linalg.norm(dv.Bf, axis=0)):
            raise SynthesisError(
                f"robust mode: the friction input B at {label} is not a positive multiple of the "
                "nominal B, so no common P can satisfy BᵀP = H at every vertex", kind="input")
        out.append(_Vertex(dv.A, dv.Bf, s, dv.lam_d, label))
    # de-duplicate identical (A, s): keep the worst (most negative) slope per contact
    merged: dict[bytes, _Vertex] = {}
    for v in out:
        key = v.A.tobytes() + np.round(v.s, 14).tobytes()
        if key in merged:
            w = merged[key]
            merged[key] = _Vertex(w.A, w.Bf, w.s, np.minimum(w.lam_d, v.lam_d),
                                  w.label if v.lam_d.min() >= w.lam_d.min() else f"{w.label}+{v.label}")
        else:
            merged[key] = v
    return list(merged.values())


def _omega_ref(d: _Data) -> float:
    rA = float(np.max(np.abs(np.linalg.eigvals(d.A))))
    fr = float(np.max(np.abs(d.lam_d) * np.abs(np.einsum("ij,ji->i", d.Ef, d.Bf))))
    w = max(rA, fr)
    return w if w > 0 else 1.0


# ---------------------------------------------------------------------------------------
# structural pre-checks
# ---------------------------------------------------------------------------------------
def structural_checks(A: Any, B: Any, C: Any, E: Any, lam: Any) -> list[Check]:
    """Necessary conditions checked before any solver call (SPEC §2, §4).

    1. ``CA_observable``: (C, A) observable (PBH margin, scaled).
    2. ``Bf_rank``: the p friction columns are independent.
    3. per contact i with ``C bᵢ = 0`` (the measurement does not see the force at relative
       degree one): ``collocation_i`` — ``HB = Eᵢbᵢ − kCbᵢ = Eᵢbᵢ`` must be > 0 (T needs
       relative degree one with positive high-frequency gain, [6.18] gives BᵀPB = HB > 0).
    4. per contact i with ``C bᵢ = 0`` **and** ``C A bᵢ = 0``: ``relative_degree_i`` — the
       SPR limit ``lim ω² Re T(jω) = −HMB`` (M = A − LC − λBH) no longer depends on (k, L):
       ``−HMB = −EᵢAbᵢ + Σⱼ λⱼ (Eᵢbⱼ)(Eⱼbᵢ)`` (one contact: ``−EAB + λ(EB)²``) must be > 0,
       i.e. the damping seen at the contact must beat the friction's negative slope. This
       is the SPEC §4 two-mass drive with only the load position measured: there
       ``−EAB + λ(EB)² = (D_m + D_c + λ)/J_m² < 0`` and no gains exist.

    Returns the list of checks (the caller raises on the first failure).
    """
    d = _prepare(A, B, C, E, lam)
    Ad, Bf, Cd, Ef, lamd = d.A, d.Bf, d.C, d.Ef, d.lam_d
    checks: list[Check] = []
    om = pbh_observability_margin(Ad, Cd)
    ev = np.linalg.eigvals(Ad)
    worst = ""
    if om <= TOLERANCES["HM_observable"]:
        # identify the unobservable mode for the message
        sA = max(float(np.linalg.norm(Ad, 2)), 1e-300)
        sC = float(np.linalg.norm(Cd, 2)) or 1.0
        vals = [np.linalg.svd(np.vstack([Ad / sA - mu / sA * np.eye(d.n), Cd / sC]), compute_uv=False)[-1]
                for mu in ev]
        mu = ev[int(np.argmin(vals))]
        worst = f" (mode s = {mu.real:.4g}{mu.imag:+.4g}j is invisible in y)"
    checks.append(Check("CA_observable", om > TOLERANCES["HM_observable"], om,
                        TOLERANCES["HM_observable"], ">",
                        f"PBH margin of (C, A){worst}"))
    sv = np.linalg.svd(Bf, compute_uv=False)
    rk = float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0
    checks.append(Check("Bf_rank", rk > 1e-12, rk, 1e-12, ">", "σmin/σmax of the friction columns"))
    nC = float(np.linalg.norm(Cd, 2))
    nA = float(np.linalg.norm(Ad, 2))
    CB = Cd @ Bf
    CAB = Cd @ Ad @ Bf
    EB = Ef @ Bf
    for i in range(d.p):
        b = Bf[:, i]
        nb, ne = float(np.linalg.norm(b)), float(np.linalg.norm(Ef[i]))
        if np.linalg.norm(CB[:, i]) > STRUCT_ZERO_RTOL * nC * nb:
            continue
        hb = float(EB[i, i]) / (ne * nb)
        checks.append(Check(f"collocation_{i}", hb > 1e-12, hb, 1e-12, ">",
                            f"contact {i}: C·b = 0, so H·b = E·b (normalised) must be > 0"))
        if np.linalg.norm(CAB[:, i]) > STRUCT_ZERO_RTOL * nC * max(nA, 1e-300) * nb:
            continue
        # gain-free only if every coupling term Eᵢbⱼ·Eⱼbᵢ with λⱼ ≠ 0 has C bⱼ = 0 or Eⱼbᵢ = 0
        gain_free = all(
            lamd[j] == 0 or abs(EB[j, i]) == 0 or
            np.linalg.norm(CB[:, j]) <= STRUCT_ZERO_RTOL * nC * np.linalg.norm(Bf[:, j])
            for j in range(d.p))
        if not gain_free:
            continue
        hf = float(-Ef[i] @ Ad @ b + sum(lamd[j] * EB[i, j] * EB[j, i] for j in range(d.p)))
        scale = ne * nb * (nA + sum(abs(lamd[j]) * abs(EB[j, i]) for j in range(d.p))) or 1.0
        checks.append(Check(
            f"relative_degree_{i}", hf / scale > 1e-12, hf / scale, 1e-12, ">",
            f"contact {i}: C·B = 0 and C·A·B = 0 (relative degree ≥ 3 from friction to y), so "
            f"lim ω²·Re T(jω) = −E·A·B + λ(E·B)² = {hf:.4g} is fixed for every (k, L)",
            {"limit": hf}))
    return checks


@dataclass(frozen=True)
class DecayBound:
    """The observer decay no gains can exceed: the plant's fixed modes (SPEC §4; ours).

    A zero z of (A, B_f, [C; E_f]) — a direction x₀ with (zI − A)x₀ = B_f u₀, C x₀ = 0,
    E_f x₀ = 0 — stays a zero of T(s) = DH(sI − M)⁻¹B_f for every (L, k): H x₀ = 0 and
    (zI − M)x₀ = B_f u₀ (M = A − LC − B_fΛH is A changed by output injection through C and
    feedback of H through B_f). Then any KYP certificate with Q ⪰ 2εP and B_fᵀP = DH gives
    ``2 Re(z + ε)·x₀*Px₀ = x₀*(P(M + εI) + (M + εI)ᵀP)x₀ + 2 Re(x₀*PB_f u₀) ≤ 0`` (the last
    term is ``(DHx₀)*u₀ = 0``), so **ε ≤ −Re z**. E.g. the motor-encoder two-mass drive (friction on
    the motor): the load's antiresonance ``J_l s² + c_s s + k_s`` (motor held) is such a zero.

    Attributes
    ----------
    bound : float
        ``min(−Re z)`` over the fixed zeros [1/s]; ``inf`` when there are none.
    modes : tuple of complex
        The fixed zeros, slowest first.

    Examples
    --------
    >>> import numpy as np
    >>> Jm, Jl, ks, cs, Fv = 0.01, 0.03, 20.0, 0.05, 0.01     # library "two-mass-drive"
    >>> A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-ks / Jm, ks / Jm, -(cs + Fv) / Jm, cs / Jm],
    ...               [ks / Jl, -ks / Jl, cs / Jl, -cs / Jl]])
    >>> b = decay_bound(A, [[0], [0], [1 / Jm], [0]], [[1, 0, 0, 0]], [[0, 0, 1, 0]])
    >>> round(b.bound, 3), round(abs(b.modes[0].imag), 1)
    (0.833, 25.8)
    """

    bound: float
    modes: tuple[complex, ...]

    def describe(self) -> str:
        """``s = −0.833 ± 25.8j`` style list of the fixed modes."""
        seen, out = [], []
        for z in self.modes:
            if any(abs(z.conjugate() - w) <= 1e-9 * max(1.0, abs(w)) for w in seen):
                continue
            seen.append(z)
            out.append(f"s = {z.real:.4g} ± {abs(z.imag):.4g}j" if abs(z.imag) > 1e-12 * max(1.0, abs(z))
                       else f"s = {z.real:.4g}")
        return ", ".join(out)


def decay_bound(A: Any, B: Any, C: Any, E: Any) -> DecayBound:
    """The fixed modes of an S5 observer design and the decay bound they set (:class:`DecayBound`).

    Parameters
    ----------
    A : (n, n) array
        Plant matrix [1/s].
    B : (n, p) array
        Friction input columns.
    C : (m, n) array
        Measurement matrix.
    E : (p, n) array
        Contact-velocity rows.

    Returns
    -------
    DecayBound
        The finite zeros of the square system (A, B_f, E_f) (generalised eigenvalues of the
        Rosenbrock pencil) whose zero direction is invisible in y as well (‖C x₀‖ ≤ 1e-8
        ‖C‖‖x₀‖ in balanced coordinates), and ``bound = min(−Re z)``.
    """
    import scipy.linalg as sla
    d = _prepare(A, B, C, E, np.zeros(np.atleast_2d(np.asarray(B, float)).shape[1]
                                       if np.asarray(B).ndim > 1 else 1))
    u = UnitScaling.of(d.A, d.Bf, d.C, d.Ef, np.ones(d.p), omega=_omega_ref(d))
    As, Bs, Cs, Es, _ = u.scale(d.A, d.Bf, d.C, d.Ef, np.ones(d.p))
    n, p = d.n, d.p
    Mp = np.block([[As, Bs], [Es, np.zeros((p, p))]])
    Np = np.block([[np.eye(n), np.zeros((n, p))], [np.zeros((p, n + p))]])
    try:
        w, V = sla.eig(Mp, Np)
    except (np.linalg.LinAlgError, ValueError):
        return DecayBound(math.inf, ())
    nC = float(np.linalg.norm(Cs, 2)) or 1.0
    modes = []
    for z, v in zip(w, V.T):
        if not np.isfinite(z) or abs(z) > 1e8:
            continue
        x0 = v[:n]
        nx = float(np.linalg.norm(x0))
        if nx == 0.0 or float(np.linalg.norm(Cs @ x0)) > 1e-8 * nC * nx:
            continue
        modes.append(complex(z) * u.omega)
    modes.sort(key=lambda z: (z.real, -z.imag))
    modes = tuple(sorted(modes, key=lambda z: -z.real))
    bound = min((-z.real for z in modes), default=math.inf)
    return DecayBound(float(bound), modes)


def _precheck(d: _Data, label: str = "") -> list[Check]:
    checks = structural_checks(d.A, d.Bf, d.C, d.Ef, d.lam_d)
    for c in checks:
        if c.passed:
            continue
        where = f" at {label}" if label and label != "nominal" else ""
        if c.name == "CA_observable":
            msg = f"refused{where}: (C, A) is not observable — {c.describe()}; no observer gain can act on that mode"
        elif c.name.startswith("relative_degree"):
            msg = (f"refused{where}: structurally impossible (relative degree / non-collocation, SPEC §4): "
                   f"{c.detail} ≤ 0, so T(s) cannot be SPR for any gains — measure a signal "
                   f"collocated with the friction (e.g. the motor position)")
        elif c.name.startswith("collocation"):
            msg = (f"refused{where}: non-collocated contact: {c.describe()}; T(s) = H(sI−M)⁻¹B needs "
                   f"H·B > 0")
        else:
            msg = f"refused{where}: {c.describe()}"
        raise SynthesisError(msg, kind="structural", check=c)
    return checks


# ---------------------------------------------------------------------------------------
# the cached DPP problems
# ---------------------------------------------------------------------------------------
_CACHE: dict[tuple, Any] = {}


def clear_cache() -> None:
    """Forget all compiled problems."""
    _CACHE.clear()


def cache_info() -> dict[str, int]:
    return {"structures": len(_CACHE)}


def _cp():
    import cvxpy as cp  # imported lazily: keeps `import workbench.synthesis` cheap
    return cp


def _solver_const(solver: str):
    cp = _cp()
    s = solver.upper()
    if s == "CLARABEL":
        return cp.CLARABEL
    if s == "SCS":
        return cp.SCS
    raise SynthesisError(f"solver: unsupported {solver!r} (use CLARABEL or SCS)", kind="input")


@dataclass(frozen=True)
class UnitScaling:
    """Unit-free coordinates of an observer design problem (SPEC §4; ours, not in the thesis).

    ``x = T z`` (T = diag(t)), ``y = S y′`` (S = diag(so)), friction force ``F = σ F′`` and
    contact velocity ``v = ν v′`` per contact, time ``t = t′/ω``. The scaled data are ::

        A_s = T⁻¹AT/ω,  B_s = T⁻¹B_f diag(σ)/ω,  C_s = S⁻¹CT,  E_s = diag(ν)⁻¹E_fT,
        λ_s = λ ν/σ,   ε_s = ε/ω,

    and a scaled solution maps back as ``L = ω T L_s S⁻¹``, ``K = diag(ν) K_s S⁻¹``,
    ``P = c T⁻¹P_sT⁻¹`` (c fixes B_fᵀP = DH with Σ D = p), ``Y = PL``.

    ω is ``ω_ref = max(ρ(A), maxᵢ |λᵢ|·|Eᵢbᵢ|)`` (a rate, independent of every unit but the
    time unit, which it follows). t, so, σ, ν minimise Σ (log |entry|)² over the non-zero
    entries of A_s (off the diagonal), B_s, C_s, E_s and λ_s — a linear least-squares problem
    in the logarithms. A change of units (state, output, force, velocity, time) shifts the
    logarithms of the data by a vector in the range of that problem, so the optimal residual,
    i.e. the scaled data, is the same in every unit system (to rounding): the LMI solved, and
    hence the design, is unit-invariant, and the gains change only by their units.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [0.0, -3.04]]); B = np.array([[0.0], [38.5]])
    >>> C = np.array([[1.0, 0.0]]); E = np.array([[0.0, 1.0]])
    >>> u1 = UnitScaling.of(A, B, C, E, [-1.6])
    >>> u2 = UnitScaling.of(A * [[1, 1e3], [1, 1]], B, C * 1e3, E, [-1.6])  # state x1 in mm, y in µm
    >>> bool(np.allclose(u1.scale(A, B, C, E, [-1.6])[0], u2.scale(A * [[1, 1e3], [1, 1]], B, C * 1e3, E, [-1.6])[0]))
    True
    """

    t: np.ndarray
    so: np.ndarray
    sigma: np.ndarray
    nu: np.ndarray
    omega: float

    @staticmethod
    def of(A: np.ndarray, Bf: np.ndarray, C: np.ndarray, Ef: np.ndarray, lam: Any,
           omega: float | None = None) -> "UnitScaling":
        """The scaling of the problem (A, B_f, C, E_f, λ); ω defaults to ω_ref."""
        A, Bf, C, Ef = (np.atleast_2d(np.asarray(X, float)) for X in (A, Bf, C, Ef))
        n, p, m = A.shape[0], Bf.shape[1], C.shape[0]
        lam = np.broadcast_to(np.asarray(lam, float).ravel(), (p,))
        if omega is None:
            rA = float(np.max(np.abs(np.linalg.eigvals(A)))) if n else 0.0
            fr = float(np.max(np.abs(np.minimum(lam, 0.0)) * np.abs(np.einsum("ij,ji->i", Ef, Bf))))
            omega = max(rA, fr) or 1.0
        lw = math.log(omega)
        # unknowns: log t (n), log so (m), log σ (p), log ν (p)
        it, io, isg, inu = 0, n, n + m, n + m + p
        rows, rhs = [], []

        def add(val: float, plus: Sequence[int], minus: Sequence[int], const: float = 0.0) -> None:
            if val != 0.0 and math.isfinite(val):
                r = np.zeros(n + m + 2 * p)
                for j in plus:
                    r[j] += 1.0
                for j in minus:
                    r[j] -= 1.0
                rows.append(r)
                rhs.append(-(math.log(abs(val)) + const))

        for i in range(n):
            for j in range(n):
                if i != j:
                    add(A[i, j], [it + j], [it + i], -lw)
        for i in range(n):
            for c in range(p):
                add(Bf[i, c], [isg + c], [it + i], -lw)
        for r_ in range(m):
            for j in range(n):
                add(C[r_, j], [it + j], [io + r_])
        for c in range(p):
            for j in range(n):
                add(Ef[c, j], [it + j], [inu + c])
            add(float(lam[c]), [inu + c], [isg + c])
        if rows:
            x = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
        else:
            x = np.zeros(n + m + 2 * p)
        x = np.clip(x, -700.0, 700.0)
        ex = np.exp(x)
        return UnitScaling(ex[it:io], ex[io:isg], ex[isg:inu], ex[inu:], float(omega))

    def scale(self, A: np.ndarray, Bf: np.ndarray, C: np.ndarray, Ef: np.ndarray, lam: Any):
        """``(A_s, B_s, C_s, E_s, λ_s)``."""
        t, so, sg, nu, w = self.t, self.so, self.sigma, self.nu, self.omega
        lam = np.asarray(lam, float).ravel()
        return ((A * t[None, :]) / t[:, None] / w, Bf * sg[None, :] / t[:, None] / w,
                C * t[None, :] / so[:, None], Ef * t[None, :] / nu[:, None], lam * nu / sg)

    def gains(self, Ls: np.ndarray, Ks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scaled (L_s, K_s) → physical (L, K)."""
        return (self.omega * self.t[:, None] * Ls / self.so[None, :],
                self.nu[:, None] * Ks / self.so[None, :])

    def gains_scaled(self, L: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physical (L, K) → scaled (L_s, K_s)."""
        return (L * self.so[None, :] / self.t[:, None] / self.omega,
                K * self.so[None, :] / self.nu[:, None])

    def lyapunov(self, Ps: np.ndarray, Ys: np.ndarray, ds: np.ndarray):
        """Scaled (P_s, Y_s, d_s) → physical (P, Y, D) with B_fᵀP = diag(D)H and Σ D = p."""
        t, w = self.t, self.omega
        r = w * ds / (self.sigma * self.nu)
        c = ds.size / float(np.sum(r))
        P = c * Ps / t[:, None] / t[None, :]
        Y = c * w * Ys / t[:, None] / self.so[None, :]
        return 0.5 * (P + P.T), Y, c * r

    def lyapunov_scaled(self, P: np.ndarray, Y: np.ndarray, D: np.ndarray):
        """Physical (P, Y, D) → scaled (P_s, Y_s) (inverse of :meth:`lyapunov`, up to c)."""
        t, w = self.t, self.omega
        r = w * np.ones_like(D) / (self.sigma * self.nu)
        c = float(np.mean(D / r))
        Ps = P * t[:, None] * t[None, :] / c
        Ys = Y * t[:, None] * self.so[None, :] / (c * w)
        return 0.5 * (Ps + Ps.T), Ys


class _ObserverLMI:
    """The observer LMI for one structure, in the unit-free coordinates of
    :class:`UnitScaling`; all data are cvxpy Parameters (DPP), so a new plant of the same
    structure re-uses the compiled problem. The LMI keeps its form in those coordinates
    (A_s, B_s, C_s, E_s, λ_s, ε_s), and so do the gain bounds: ``‖Wk vec(K_s)‖ ≤ kmax`` (Wk
    = identity for a scaled bound, the unit weights for a bound in physical units) and the
    sufficient ‖L‖ bound ``P_s ⪰ q S2``, ``[P_s, Y_s; Y_sᵀ, q R] ⪰ 0``.
    """

    def __init__(self, n: int, m: int, p: int, masks: tuple[tuple[bool, ...], ...], objective: str,
                 k_bound: bool, L_bound: bool, p_cone: bool = True) -> None:
        cp = _cp()
        self.n, self.m, self.p = n, m, p
        self.P = cp.Variable((n, n), symmetric=True, name="P")
        self.Y = cp.Variable((n, m), name="Y")
        self.Bt = cp.Parameter((p, n), name="Bt")
        self.E = cp.Parameter((p, n), name="E")
        self.C = cp.Parameter((m, n), name="C")
        self.eps = cp.Parameter(nonneg=True, name="eps")
        self.Pmin = cp.Parameter((n, n), name="Pmin")       # P_s ⪰ Pmin
        self.S2 = cp.Parameter((n, n), name="Lbound_P") if L_bound else None
        self.R = cp.Parameter((m, m), name="R") if L_bound else None
        self.kmax = cp.Parameter(nonneg=True, name="kmax") if k_bound else None
        self.Wk = cp.Parameter((p * m, p * m), name="Wk") if k_bound else None
        self.p_cone = p_cone    # False: P_s ⪰ P_min is left out (checked on the solution, REDUCED_P_MIN_N)
        cons = [self.P >> self.Pmin] if p_cone else []
        if p == 1:
            self.K = cp.Variable((1, m), name="k")
            self.G = self.d = self.dmin = None
            DH = self.E - self.K @ self.C
        else:
            self.K = None
            self.G = cp.Variable((p, m), name="G")
            self.d = cp.Variable(p, name="d")
            self.dmin = cp.Parameter(nonneg=True, name="dmin")
            DH = cp.diag(self.d) @ self.E - self.G @ self.C
            cons += [cp.sum(self.d) == p, self.d >= self.dmin]
        cons.append(self.Bt @ self.P == DH)
        self.A: list[Any] = []
        self.W: list[Any] = []
        for mask in masks:
            Av = cp.Parameter((n, n), name=f"A{len(self.A)}")
            self.A.append(Av)
            X = self.P @ Av + Av.T @ self.P - self.Y @ self.C - self.C.T @ self.Y.T + 2 * self.eps * self.P
            idx = [i for i, a in enumerate(mask) if a]
            if idx:
                Wv = cp.Parameter(len(idx), nonneg=True, name=f"W{len(self.W)}")
                self.W.append(Wv)
                R = DH[idx, :] if p > 1 else DH
                if p == 1:
                    low = -cp.reshape(Wv, (1, 1), order="F")
                else:
                    low = -cp.diag(cp.multiply(Wv, self.d[idx]))
                Mx = cp.bmat([[X, R.T], [R, low]])
            else:
                self.W.append(None)
                Mx = X
            cons.append(0.5 * (Mx + Mx.T) << 0)
        self.qk = self.qL = None
        KG = cp.vec(self.K if p == 1 else self.G, order="F")
        if k_bound:
            if p == 1:
                cons.append(cp.norm(self.Wk @ KG, 2) <= self.kmax)
            else:
                self.qk = cp.Variable(nonneg=True, name="qk")
                cons += [self.d >= self.qk, cp.norm(self.Wk @ KG, 2) <= self.kmax * self.qk]
        if L_bound:
            # sufficient: P ⪰ qI and [P, Y; Yᵀ, ρ²qI] ⪰ 0 ⇒ q LᵀL ⪯ LᵀPL ⪯ ρ²q I ⇒ ‖L‖₂ ≤ ρ;
            # in scaled coordinates P_s ⪰ q S2 and [P_s, Y_s; Y_sᵀ, q R] ⪰ 0
            self.qL = cp.Variable(nonneg=True, name="qL")
            cons.append(self.P >> self.qL * self.S2)
            Z = cp.bmat([[self.P, self.Y], [self.Y.T, self.qL * self.R]])
            cons.append(0.5 * (Z + Z.T) >> 0)
        self.gamma = self.gmax = self.hs = None
        if objective in ("min-noise", "noise-cap"):
            # H2 bound of the noise channel e' = (A − LC)e − L n, ŵ − w = −He + k n sampled at h:
            # RMS²(ŵ − w)/σ² ≈ |k|² + h‖H(sI − A + LC)⁻¹L‖₂² ≤ γ, with the observability form
            # P(A − LC) + (A − LC)ᵀP + HᵀH ⪯ 0 (Schur in H), trace(LᵀPL) ≤ trace Z (Schur in Y),
            # the same P as the KYP LMI (scaled coordinates, h_s = ωh)
            self.gamma = cp.Variable(nonneg=True, name="gamma")
            self.hs = cp.Parameter(nonneg=True, name="h")
            Zm = cp.Variable((m, m), symmetric=True, name="Z")
            tk = cp.Variable(nonneg=True, name="tk")
            Xn = self.P @ self.A[0] + self.A[0].T @ self.P - self.Y @ self.C - self.C.T @ self.Y.T
            Ob = cp.bmat([[Xn, DH.T], [DH, -np.eye(1)]])
            Zb = cp.bmat([[Zm, self.Y.T], [self.Y, self.P]])
            cons += [0.5 * (Ob + Ob.T) << 0, 0.5 * (Zb + Zb.T) >> 0, cp.sum_squares(self.K) <= tk,
                     self.gamma >= tk + self.hs * cp.trace(Zm)]
            if objective == "noise-cap":
                self.gmax = cp.Parameter(nonneg=True, name="gmax")
                cons.append(self.gamma <= self.gmax)
        if objective == "min-noise":
            obj = cp.Minimize(self.gamma)
        elif objective == "min-k":
            obj = cp.Minimize(cp.norm(KG, 2))
        elif objective == "min-Y":
            obj = cp.Minimize(cp.norm(cp.vec(self.Y, order="F"), 2))
        else:
            obj = cp.Minimize(0)
        self.problem = cp.Problem(obj, cons)
        self.solves = 0


class _DirectFeasibleLMI:
    """The one-contact feasibility LMI of :class:`_ObserverLMI` without the cone P_s ⪰ P_min
    (``objective="feasible"``, no gain bounds), assembled as Clarabel's conic data directly —
    the problem cvxpy would hand over, without its canonicalisation (which dominates a fresh
    large problem) and without its explicit zeros.

    Variables ``x = (P_s upper triangle by columns, vec Y_s, K_s)``; with ``Aε = A_v,s + ε_s I``
    and ``G(x) = [P_s Aε − Y_s C_s, 0; −K_s C_s, 0]`` the LMI of vertex v reads
    ``−(G + Gᵀ) − [0, E_sᵀ; E_s, −W_v] ⪰ 0`` (the Schur row only when λ_v < 0), i.e. Clarabel's
    ``b − A x`` in its PSD triangle (upper triangle by columns, off-diagonals × √2), and the
    equality ``B_sᵀP_s + K_s C_s = E_s`` is its zero cone.
    """

    def __init__(self, As: Sequence[np.ndarray], Bs: np.ndarray, Cs: np.ndarray, Es: np.ndarray,
                 Ws: Sequence[np.ndarray | None], eps_s: float) -> None:
        import scipy.sparse as sps
        n, m = Cs.shape[1], Cs.shape[0]
        self.n, self.m = n, m
        nP = n * (n + 1) // 2
        iu, ju = np.triu_indices(n)
        order = np.lexsort((iu, ju))                     # upper triangle by columns
        iu, ju = iu[order], ju[order]
        pidx = np.empty((n, n), dtype=np.int64)
        pidx[iu, ju] = np.arange(nP)
        pidx[ju, iu] = np.arange(nP)
        self.iu, self.ju, self.nP = iu, ju, nP
        nx = nP + n * m + m
        # duplication: vec(P) (column-major) = Dn p
        Dn = sps.csr_matrix((np.ones(n * n), (np.arange(n * n), pidx.ravel(order="F"))), shape=(n * n, nP))
        In = sps.identity(n, format="csr")
        # zero cone: vec(B_sᵀ P_s) + C_sᵀ K_s = E_sᵀ   (n rows)
        A_eq = sps.hstack([sps.kron(In, sps.csr_matrix(Bs.T)) @ Dn, sps.csr_matrix((n, n * m)),
                           sps.csr_matrix(Cs.T)])
        blocks, rhs, cones = [A_eq], [Es.ravel()], []
        import clarabel
        cones.append(clarabel.ZeroConeT(n))
        for Av, Wv in zip(As, Ws):
            schur = Wv is not None
            N = n + 1 if schur else n
            # vec(G) over the N×N matrix, column-major: rows (i, j) → i + N j
            emb = (np.arange(n)[:, None] + N * np.arange(n)[None, :]).ravel(order="F")
            Ae = Av + eps_s * np.eye(n)
            GP = sps.kron(sps.csr_matrix(Ae.T), In) @ Dn                 # vec(P Aε)
            GY = -sps.kron(sps.csr_matrix(Cs.T), In)                      # vec(−Y C)
            rows = [sps.csr_matrix((np.ones(n * n), (emb, np.arange(n * n))), shape=(N * N, n * n))]
            G = sps.hstack([rows[0] @ GP, rows[0] @ GY, sps.csr_matrix((N * N, m))]).tocsr()
            if schur:
                # row n of G: −(K C)_j at (n, j) → index n + N j
                GK = sps.csr_matrix((-Cs.T.ravel(), (np.repeat(n + N * np.arange(n), m),
                                                    np.tile(nP + n * m + np.arange(m), n))), shape=(N * N, nx))
                G = G + GK
            # svec of G + Gᵀ: entry (i ≤ j) = w_ij (G_ij + G_ji), w = 1 on the diagonal, √2 off it
            ti, tj = np.triu_indices(N)
            o = np.lexsort((ti, tj))
            ti, tj = ti[o], tj[o]
            wgt = np.where(ti == tj, 1.0, math.sqrt(2.0))
            nt = ti.size
            Sel = sps.csr_matrix((np.concatenate([wgt, wgt]),
                                  (np.concatenate([np.arange(nt), np.arange(nt)]),
                                   np.concatenate([ti + N * tj, tj + N * ti]))), shape=(nt, N * N))
            blocks.append(Sel @ G)
            Cm = np.zeros((N, N))
            if schur:
                Cm[n, :n] = Es.ravel()
                Cm[:n, n] = Es.ravel()
                Cm[n, n] = -float(np.ravel(Wv)[0])
            rhs.append(-wgt * Cm[ti, tj])
            cones.append(clarabel.PSDTriangleConeT(N))
        A = sps.vstack(blocks).tocsc()
        A.eliminate_zeros()
        self.A, self.b, self.cones, self.nx = A, np.concatenate(rhs), cones, nx

    @staticmethod
    def applies(d: "_Data", kw: Mapping[str, Any]) -> bool:
        """Whether a :meth:`_Runner.solve` call is this problem (one contact, feasibility, no bounds)."""
        return (d.p == 1 and kw.get("objective", "feasible") == "feasible"
                and all(kw.get(k) is None for k in ("kmax", "rho", "rho_scaled", "kmax_scaled", "gamma_max")))

    def solve(self, options: Mapping[str, Any]) -> tuple[str, np.ndarray | None, float]:
        """``(status, x, solver time)``; status in cvxpy's words (``optimal``, ``infeasible``, …)."""
        import clarabel
        import scipy.sparse as sps
        try:
            st = clarabel.DefaultSettings()
            st.verbose = False
            for k, v in options.items():
                setattr(st, k, v)
            solver = clarabel.DefaultSolver(sps.csc_matrix((self.nx, self.nx)), np.zeros(self.nx), self.A,
                                            self.b, self.cones, st)
            res = solver.solve()
        except BaseException as exc:  # a Clarabel failure (a panic too) is a status, like cvxpy's
            if not (isinstance(exc, Exception) or is_solver_panic(exc)):
                raise
            return f"solver error: {exc}", None, 0.0
        status = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate", "PrimalInfeasible": "infeasible",
                  "AlmostPrimalInfeasible": "infeasible_inaccurate", "DualInfeasible": "unbounded",
                  "MaxTime": "user_limit"}.get(
            str(res.status), f"solver error: {res.status}")
        return status, np.asarray(res.x, float), float(res.solve_time)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(P_s, Y_s, K_s)`` of a solution vector."""
        n, m, nP = self.n, self.m, self.nP
        P = np.zeros((n, n))
        P[self.iu, self.ju] = x[:nP]
        P[self.ju, self.iu] = x[:nP]
        Y = x[nP:nP + n * m].reshape((n, m), order="F")
        K = x[nP + n * m:].reshape(1, m)
        return P, Y, K


@dataclass
class _Sol:
    eps: float
    P: np.ndarray
    Y: np.ndarray
    K: np.ndarray
    d: np.ndarray
    status: str
    kmax: float | None = None
    rho: float | None = None
    qk: float | None = None
    qL: float | None = None
    rho_scaled: float | None = None
    Ps: np.ndarray | None = None      # the solver's scaled P_s, Y_s
    Ys: np.ndarray | None = None
    k_norm_bounded: float | None = None  # the bounded norm ‖Wk vec(K_s)‖ (or of G_s) at the solution
    L_ratio: float | None = None         # λmax of the bounded quadratic form / (q R), ≤ 1
    gamma_scaled: float | None = None    # min-noise: the H2-type bound J_s in scaled units

    @property
    def L(self) -> np.ndarray:
        return np.linalg.solve(self.P, self.Y)


class _Runner:
    """Scales the data (:class:`UnitScaling`), sets the parameters, solves, maps the solution
    back, accounts compile/solver time."""

    def __init__(self, d: _Data, verts: list[_Vertex], solver: str) -> None:
        self.d, self.verts, self.solver = d, verts, solver.upper()
        self.solver_const = _solver_const(solver)
        self.compile_time = 0.0
        self.solver_time = 0.0
        self.n_solves = 0
        self.new_structures = 0
        self.last_status = ""
        self.masks = tuple(tuple(bool(x < 0) for x in v.lam_d) for v in verts)
        self.w = _omega_ref(d)
        self.u = u = UnitScaling.of(d.A, d.Bf, d.C, d.Ef, d.lam_d, omega=self.w)
        self.t = u.t
        self.As = [u.scale(v.A, d.Bf, d.C, d.Ef, v.lam_d)[0] for v in verts]
        _, self.Bs, self.Cs, self.Es, _ = u.scale(d.A, d.Bf, d.C, d.Ef, d.lam_d)
        # W = 1/(2 s |λ_s|); capping W (tiny |λ|) only adds conservatism: 1/W_cap ≥ 2|λ_s|
        wcap = 1e10 * float(np.linalg.norm(self.Es, 2) * np.linalg.norm(self.Bs, 2))
        self.Ws = []
        for v in verts:
            neg = v.lam_d < 0
            if not np.any(neg):
                self.Ws.append(None)
                continue
            lam_s = np.abs(v.lam_d[neg]) * u.nu[neg] / u.sigma[neg]
            with np.errstate(divide="ignore", over="ignore"):
                self.Ws.append(np.minimum(1.0 / (2.0 * v.s[neg] * lam_s), wcap))
        tol = SOLVER_TOL.get(self.solver, 1e-8)
        self.sP_s = float(np.linalg.norm(self.Es, 2) / np.linalg.norm(self.Bs, 2))
        self.tau_s = 10.0 * tol * self.sP_s
        m, p = d.m, d.p
        #: vec(K) = Wk_phys · vec(K_s) (column-major): K = diag(ν) K_s diag(1/so)
        self.Wk_phys = np.kron(np.diag(1.0 / u.so), np.diag(u.nu))
        self.Wk_scaled = np.eye(p * m)

    def solver_options(self) -> dict[str, Any]:
        """Clarabel settings of a solve (:data:`LARGE_N_CLARABEL_OPTIONS` from
        :data:`REDUCED_P_MIN_N` states on, Clarabel's defaults below)."""
        if self.solver != "CLARABEL" or self.d.n < REDUCED_P_MIN_N:
            return {}
        return dict(LARGE_N_CLARABEL_OPTIONS)

    def structure(self, objective: str, k_bound: bool, L_bound: bool, p_cone: bool = True) -> _ObserverLMI:
        key = ("obs", self.d.n, self.d.m, self.d.p, self.masks, objective, k_bound, L_bound, self.solver, p_cone)
        s = _CACHE.get(key)
        if s is None:
            s = _ObserverLMI(self.d.n, self.d.m, self.d.p, self.masks, objective, k_bound, L_bound, p_cone)
            _CACHE[key] = s
            self.new_structures += 1
        return s

    def k_bound_scaled_floor(self) -> float:
        """The natural scale of ‖K_s‖: 0.1·‖E_s‖/‖C_s‖ (floor of the default k bound)."""
        return 0.1 * float(np.linalg.norm(self.Es, 2)) / float(np.linalg.norm(self.Cs, 2))

    def k_scaled_to_phys(self, kmax_s: float) -> float | None:
        """A bound on ‖K_s‖ in physical units when that is one number (one contact, one output)."""
        if self.d.p == 1 and self.d.m == 1:
            return float(kmax_s * self.u.nu[0] / self.u.so[0])
        return None

    def p_min(self, tau: float | None = None, tau_scaled_rel: float | None = None) -> np.ndarray:
        """The margin P_min of P_s ⪰ P_min (see :meth:`_solve`)."""
        d, u = self.d, self.u
        if tau is not None:
            # P ⪰ τI ⇔ P_s ⪰ (τ/c) T², c = σν/ω (one contact) resp. the normalisation of D
            r = self.w / (u.sigma * u.nu)
            cc = d.p / float(np.sum(r))
            return float(tau) / cc * np.diag(self.t ** 2)
        if tau_scaled_rel is not None:
            return float(tau_scaled_rel) * self.sP_s * np.eye(d.n)
        return self.tau_s * np.eye(d.n)

    def solve(self, eps: float, **kw: Any) -> _Sol | None:
        """Solve at decay ε [1/s] (the keywords of :meth:`_solve`); ``None`` when infeasible.

        From :data:`REDUCED_P_MIN_N` states on (SCS: never), first without the cone
        P_s ⪰ P_min (the feasibility LMI of one contact without gain bounds assembled for
        Clarabel directly, :class:`_DirectFeasibleLMI`, when :data:`DIRECT_FEASIBLE_LMI`):
        reported infeasible there is infeasible for the full problem, a solution whose
        P_s − P_min is positive semidefinite (eigenvalues, to 1e-9 ‖P_s‖) is a solution of the full
        problem; otherwise (or a solver failure) the full problem is solved.
        """
        if self.d.n >= REDUCED_P_MIN_N and self.solver == "CLARABEL":
            if DIRECT_FEASIBLE_LMI and _DirectFeasibleLMI.applies(self.d, kw):
                sol, Pmin = self._solve_direct(eps, kw.get("tau"), kw.get("tau_scaled_rel"))
            else:
                sol, Pmin = self._solve(eps, p_cone=False, **{**kw, "strict": False})
            if sol is None and self.last_status == "infeasible":
                return None      # the relaxed problem is infeasible: so is the full one
            if sol is not None and sol.Ps is not None:
                gap = np.linalg.eigvalsh(0.5 * ((sol.Ps - Pmin) + (sol.Ps - Pmin).T))[0]
                if gap >= -1e-9 * float(np.linalg.norm(sol.Ps, 2)):
                    return sol
        return self._solve(eps, p_cone=True, **kw)[0]

    def _solve(self, eps: float, *, objective: str = "feasible", kmax: float | None = None,
               rho: float | None = None, strict: bool = False, tau: float | None = None,
               tau_scaled_rel: float | None = None, rho_scaled: float | None = None,
               kmax_scaled: float | None = None, gamma_max: float | None = None,
               sample_time: float | None = None, p_cone: bool = True) -> tuple[_Sol | None, np.ndarray]:
        """Solve at decay ε [1/s]: (solution or ``None`` when infeasible, the P_min used);
        ``strict`` re-raises solver crashes; ``p_cone=False`` leaves P_s ⪰ P_min out.

        P margin: default P_s ⪰ τ_s I (10 × solver tolerance × ‖E_s‖/‖B_s‖); ``tau`` imposes
        P ⪰ τI in original coordinates, ``tau_scaled_rel`` P_s ⪰ r·(‖E_s‖/‖B_s‖)·I.
        ``kmax`` bounds ‖K‖ in physical units, ``kmax_scaled`` ‖K_s‖ (unit-free).
        ``rho`` bounds ‖L‖₂ (physical units, sufficient condition); ``rho_scaled`` instead
        bounds the scaled gain ‖L_s‖₂ (same condition in scaled coordinates).
        """
        if rho is not None and rho_scaled is not None:
            raise SynthesisError("L_bound cannot be combined with the min-gain bound", kind="input")
        if kmax is not None and kmax_scaled is not None:
            raise SynthesisError("k_bound: give a physical or a scaled bound, not both", kind="input")
        cp = _cp()
        kb = kmax if kmax is not None else kmax_scaled
        s = self.structure(objective, kb is not None, rho is not None or rho_scaled is not None, p_cone)
        d, t, w, u = self.d, self.t, self.w, self.u
        s.Bt.value = self.Bs.T
        s.E.value = self.Es
        s.C.value = self.Cs
        s.eps.value = float(eps) / w
        s.Pmin.value = self.p_min(tau, tau_scaled_rel)
        if s.S2 is not None:
            if rho_scaled is not None:
                s.S2.value = np.eye(d.n)
                s.R.value = float(rho_scaled) ** 2 * np.eye(d.m)
            else:
                s.S2.value = np.diag(t ** 2)
                s.R.value = (float(rho) / w) ** 2 * np.diag(u.so ** 2)
        if s.dmin is not None:
            s.dmin.value = 1e-6
        if s.gmax is not None:
            s.gmax.value = float(gamma_max)
        if s.hs is not None:
            s.hs.value = float(sample_time) * w
        if s.kmax is not None:
            s.kmax.value = float(kb)
            s.Wk.value = self.Wk_phys if kmax is not None else self.Wk_scaled
        for Av, Wv, Ap, Wp in zip(self.As, self.Ws, s.A, s.W):
            Ap.value = Av
            if Wp is not None:
                Wp.value = Wv
        try:
            with warnings.catch_warnings():  # "inaccurate" statuses are handled below
                warnings.simplefilter("ignore", UserWarning)
                with panics_as_solver_errors():
                    s.problem.solve(solver=self.solver_const, warm_start=False, **self.solver_options(),
                                    **solver_options(self.solver))
        except cp.error.SolverError as exc:
            after_solve("solver_error")
            self.last_status = f"solver error: {exc}"
            if strict:
                raise SynthesisError(
                    f"solver {self.solver} failed to converge at decay ε = {eps:.4g} 1/s (numerical "
                    f"difficulty: the observer LMI is probably infeasible or badly scaled; try the SCS solver "
                    f"(solver='SCS', CLI --solver SCS) or a smaller decay (--decay))", kind="solver", details={"solver_message": str(exc)}) from None
            return None, np.asarray(s.Pmin.value, float)
        finally:
            self.n_solves += 1
            s.solves += 1
            try:
                self.compile_time += float(s.problem.compilation_time or 0.0)
                st = s.problem.solver_stats
                self.solver_time += float(st.solve_time or 0.0) if st is not None else 0.0
            except Exception:  # pragma: no cover - stats are best effort
                pass
        status = str(s.problem.status)
        after_solve(status)
        self.last_status = status
        if status != "optimal" or s.P.value is None:
            return None, np.asarray(s.Pmin.value, float)
        Ps = np.asarray(s.P.value, float)
        Ys = np.asarray(s.Y.value, float)
        if d.p == 1:
            KGs = np.asarray(s.K.value, float).reshape(1, d.m)
            ds = np.ones(1)
        else:
            ds = np.asarray(s.d.value, float).ravel()
            KGs = np.asarray(s.G.value, float)
        mapped = self._unscale(Ps, Ys, KGs, ds)
        if mapped is None:
            return None, np.asarray(s.Pmin.value, float)
        Ps, P, Y, K, dv = mapped
        knb = None
        if s.Wk is not None:
            knb = float(np.linalg.norm(s.Wk.value @ KGs.ravel(order="F")))
        lr = None
        if s.qL is not None:
            q = float(s.qL.value)
            try:
                Rm = s.R.value
                Lq = Ys.T @ np.linalg.solve(Ps, Ys)
                lr = float(np.max(np.linalg.eigvals(np.linalg.solve(Rm, Lq)).real)) / max(q, 1e-300)
            except np.linalg.LinAlgError:
                lr = None
        return _Sol(float(eps), P, Y, K, dv, status, kmax if kmax is not None else kmax_scaled, rho,
                    None if s.qk is None else float(s.qk.value),
                    None if s.qL is None else float(s.qL.value), rho_scaled, Ps, Ys, knb, lr,
                    None if s.gamma is None else float(s.gamma.value)), np.asarray(s.Pmin.value, float)

    def _unscale(self, Ps: np.ndarray, Ys: np.ndarray, KGs: np.ndarray, ds: np.ndarray):
        """Scaled solver output → ``(P_s, P, Y, K, D)`` in physical units (``None`` if not finite)."""
        d, u = self.d, self.u
        Ps = 0.5 * (Ps + Ps.T)
        Ks = KGs if d.p == 1 else KGs / ds[:, None]
        P, Y, dv = u.lyapunov(Ps, Ys, ds)
        K = u.gains(np.zeros((d.n, d.m)), Ks)[1]
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Y)) and np.all(np.isfinite(K))):
            return None
        return Ps, P, Y, K, dv

    def _solve_direct(self, eps: float, tau: float | None = None,
                      tau_scaled_rel: float | None = None) -> tuple[_Sol | None, np.ndarray]:
        """The feasibility LMI without the cone P_s ⪰ P_min, assembled for Clarabel directly
        (:class:`_DirectFeasibleLMI`); never raises on a solver failure (``None``, as the relaxed
        pass of :meth:`solve` expects)."""
        Pmin = self.p_min(tau, tau_scaled_rel)
        t0 = time.perf_counter()
        lmi = _DirectFeasibleLMI(self.As, self.Bs, self.Cs, self.Es, self.Ws, float(eps) / self.w)
        self.compile_time += time.perf_counter() - t0
        self.new_structures += 1      # assembled afresh for every solve (no cache)
        try:
            status, x, solve_time = lmi.solve({**self.solver_options(), **solver_options(self.solver)})
        finally:
            self.n_solves += 1
        self.solver_time += solve_time
        self.last_status = status
        after_solve(status)
        if status != "optimal":
            return None, Pmin
        mapped = self._unscale(*lmi.unpack(x), np.ones(1))
        if mapped is None:
            return None, Pmin
        Ps, P, Y, K, dv = mapped
        return _Sol(float(eps), P, Y, K, dv, status, Ps=Ps, Ys=lmi.unpack(x)[1]), Pmin

    def lyapunov_rate(self, sol: _Sol) -> float:
        """min over vertices of ½λmin(P⁻¹Q_v) (bisection bookkeeping), evaluated in the scaled
        coordinates (the rate is coordinate-free; the scaled P_s is the better conditioned)."""
        import scipy.linalg as sla
        if sol.Ps is None:
            return 0.0
        Ps = sol.Ps
        u, d = self.u, self.d
        try:
            Ls = np.linalg.solve(Ps, sol.Ys)
        except np.linalg.LinAlgError:
            return 0.0
        Ks = u.gains_scaled(np.zeros((d.n, d.m)), sol.K)[1]
        Hs = self.Es - Ks @ self.Cs
        rates = []
        for v, As in zip(self.verts, self.As):
            lam_s = v.lam_d * u.nu / u.sigma
            Ms = As - Ls @ self.Cs - self.Bs @ np.diag(v.s * lam_s) @ Hs
            Q = -(Ps @ Ms + Ms.T @ Ps)
            try:
                rates.append(0.5 * float(sla.eigh(0.5 * (Q + Q.T), Ps, eigvals_only=True)[0]))
            except (np.linalg.LinAlgError, ValueError):
                return 0.0
        return min(rates) * self.w


# ---------------------------------------------------------------------------------------
# the design object
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ObserverDesign:
    """A certified S5 observer design (Thm 6.4.1).

    Attributes
    ----------
    L : (n, m) ndarray
        Observer gain of x̂' = (A + BN)x̂ + L(y − Cx̂) [6.10].
    k : (p, m) ndarray
        Compensation gain: F̂ is evaluated at E x̂ + k(y − C x̂) [6.11].
    P, Y : ndarray
        KYP matrix (polished so that BᵀP = DH to rounding) and Y = P L (solver's).
    D : (p,) ndarray
        Diagonal multiplier (ones for one contact).
    lam, lam_design : (p,) ndarray
        Sector slopes of the law and the ones designed for (min(λ, 0)) [N·m·s/rad].
    decay_rate : float
        Certified decay rate of ‖e(t)‖ [1/s] (min over the robust vertices).
    certificate : Certificate
        Nominal certificate; ``vertex_certificates`` holds the other robust vertices.
    bounds : dict
        ``k_bound``, ``k_bound_source`` (``"user"`` or the documented default), ``L_bound``,
        ``L_bound_source``, ``decay_cap``, ``active`` (bounds active at the max-decay
        supremum, or at the returned solution otherwise: ``k_bound``, ``L_bound``,
        ``decay_cap``), ``decay_sup`` (max-decay), ``L_bound_scaled``, ``L_norm``, ``k_norm``
        (min-gain).
    timings : dict
        ``solve_time_s`` (wall, whole design incl. verification), ``compile_time_s`` (cvxpy),
        ``solver_time_s`` (solver), ``n_solves``, ``new_structures`` (0 = cache hit).
    """

    L: np.ndarray
    k: np.ndarray
    P: np.ndarray
    Y: np.ndarray
    D: np.ndarray
    lam: np.ndarray
    lam_design: np.ndarray
    decay_rate: float
    objective: str
    decay_requested: float | None
    certificate: Certificate
    vertex_certificates: tuple[Certificate, ...] = ()
    bounds: dict[str, Any] = field(default_factory=dict)
    solver: str = "CLARABEL"
    solver_status: str = "optimal"
    timings: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def certificates(self) -> tuple[Certificate, ...]:
        return (self.certificate,) + tuple(self.vertex_certificates)

    def certificate_summary(self) -> dict[str, Any]:
        """JSON-ready: nominal summary + ``vertices`` (robust) + overall ``passed``."""
        d = self.certificate.summary()
        d["P"] = self.P.tolist()
        d["Q"] = self.certificate.Q.tolist()
        if self.vertex_certificates:
            d["vertices"] = [c.summary() for c in self.vertex_certificates]
        d["passed"] = all(c.passed for c in self.certificates)
        return d

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with ``status, L, k, lambda, lambda_design, decay_rate, objective,
        bounds, certificate, solver, solver_status, solve_time_s, compile_time_s,
        solver_time_s, n_solves, notes``."""
        lam = [float(x) for x in self.lam]
        lamd = [float(x) for x in self.lam_design]
        return {
            "status": "certified",
            "L": self.L.tolist(),
            "k": self.k.tolist(),
            "D": self.D.tolist(),
            "lambda": lam[0] if len(lam) == 1 else lam,
            "lambda_design": lamd[0] if len(lamd) == 1 else lamd,
            "decay_rate": float(self.decay_rate),
            "decay_requested": self.decay_requested,
            "objective": self.objective,
            "bounds": dict(self.bounds),
            "certificate": self.certificate_summary(),
            "solver": self.solver,
            "solver_status": self.solver_status,
            **{k: float(v) if isinstance(v, float) else v for k, v in self.timings.items()},
            "notes": list(self.notes),
        }


# ---------------------------------------------------------------------------------------
# synthesis
# ---------------------------------------------------------------------------------------
def synthesize_observer(A: Any, B: Any, C: Any, E: Any, lam: Any, *, objective: str = "feasible",
                        decay: float | None = None, k_bound: float | None = None,
                        L_bound: float | None = None, vertices: Sequence[Any] | None = None,
                        solver: str = "CLARABEL", precheck: bool = True,
                        n_freq: int = 1500, sample_time: float | None = None) -> ObserverDesign:
    """Synthesise (L, k) of structure S5 with a verified SPR/KYP certificate [6.18].

    Parameters
    ----------
    A : (n, n) array
        Plant matrix of [6.9] (viscous friction kept here) [1/s].
    B : (n, 1) or (n, p) array
        Friction (= input, one contact) columns ``B`` / ``B_f``.
    C : (m, n) array
        Measurement matrix.
    E : (1, n) or (p, n) array
        Contact-velocity row(s) ``E`` / ``E_f``.
    lam : float or (p,) array
        Sector slope(s) λ of [6.5] (for asymmetric laws min(λ⁺, λ⁻)) [force·s/length].
    objective : {"feasible", "max-decay", "min-gain", "min-noise"}
        ``feasible``: a solution with decay ≥ ``decay`` (default the relative margin
        ε₀ = 10⁻³ ω_ref, retried once at ε₀/1000): the interior-point solution of the
        feasibility problem in the unit-free coordinates of :class:`UnitScaling` (gains not
        shaped; the same physical gains in every unit system).
        ``max-decay``: the largest decay by bisection (generalised eigenvalue problem) under
        ``k_bound``/``L_bound`` or the documented defaults; the design returned is the
        largest decay whose independent certificate passes, found by bisection on the certified
        side below the supremum (``bounds["decay_sup"]``); ``bounds["decay_backoff"]`` =
        1 − decay/sup says how far it backed off (:func:`_certified_max_decay`). ``min-gain``: the smallest
        certified bound ρ_s ≥ ‖L_s‖₂, L_s = T⁻¹LS/ω, on the observer gain in those coordinates
        (‖L‖ in physical units is not unit-invariant — it adds rad and mm — so the objective is
        stated in the dimensionless coordinates, where it is), by
        bisection on the sufficient condition P_s ⪰ qI, [P_s, Y_s; Y_sᵀ, ρ_s²qI] ⪰ 0 (‖L‖ is
        not convex in (P, Y), SPEC §4); ‖L‖ and ‖k‖ are reported in ``bounds``.
        ``min-noise`` (one contact): the smallest bound J on the mean square of the error of
        the velocity the compensation is evaluated at, ŵ − w = −(E − kC)e + k n, per unit
        variance of a sampled white measurement noise n (y = Cx + n, sample time
        ``sample_time``, e.g. quantisation q with variance q²/12):
        ``J ≥ |k|² + h‖G_sp‖₂²``, ``G_sp(s) = (E − kC)(sI − A + LC)⁻¹L`` (the friction difference
        ΔF left out; the cross term h·k·G_sp(∞)·… of the band-limited integral is neglected,
        valid when the observer bandwidth is well below the Nyquist frequency π/h), as an H2 LMI in
        (P, Y, k, Z, J) with the same P as the KYP LMI and decay ≥ ``decay`` (Clarabel); the
        design returned is the interior-point solution of J ≤ (1 + NOISE_RELAX)·J_min.
        **H2, not H∞**: the noise enters ŵ directly through k, so the continuous-time H∞ norm
        is |k| (at ω → ∞) for every L and does not see the broadband noise an over-fast
        observer passes through L; the RMS that decides a design on the rig is an H2 quantity.
        J is stated in the unit-free coordinates (``bounds["noise_J_scaled"]``; physical
        ``noise_J`` and ``noise_rms_gain`` = √J for one output) and re-checked by the Lyapunov
        equation and a frequency sweep of G_sp (:func:`~workbench.synthesis.certificate.noise_rms`).
    decay : float, optional
        Required decay rate ε of ‖e(t)‖ [1/s].
    k_bound : float, optional
        Bound on ‖k‖₂ (p contacts: sufficient bound on ‖K‖_F) [1/s for position outputs].
    L_bound : float, optional
        Bound on ‖L‖₂ via the sufficient (conservative) condition P ⪰ qI,
        [P, Y; Yᵀ, ρ²qI] ⪰ 0 — it may be infeasible although some L with ‖L‖ ≤ ρ exists.
    vertices : sequence, optional
        Robust mode: extra plant instances ``(A_v, B_v, λ_v)`` or dicts with keys ``A, B,
        lam, label`` (C, E common); the LMI is imposed at all of them with common (P, Y, k).
    solver : {"CLARABEL", "SCS"}
    precheck : bool
        Run :func:`structural_checks` first (refuse with the structural reason).
    n_freq : int
        Frequency grid size of the verification.
    sample_time : float, optional
        min-noise: the measurement's sample time h [s] (default NOISE_SAMPLE_REL/ω_ref).

    Returns
    -------
    ObserverDesign
        Only returned when every certificate check passes at every vertex.

    Raises
    ------
    SynthesisError
        ``structural`` (pre-check), ``infeasible``, ``certificate`` (independent check
        failed, message names the check and the margin), ``input`` or ``solver``.
    """
    t0 = time.perf_counter()
    if objective not in OBJECTIVES:
        raise SynthesisError(f"objective: unknown {objective!r} (use one of {', '.join(OBJECTIVES)})",
                             kind="input")
    for name, val in (("decay", decay), ("k_bound", k_bound), ("L_bound", L_bound)):
        if val is not None and not (math.isfinite(float(val)) and float(val) > 0):
            raise SynthesisError(f"{name}: must be a positive finite number, got {val!r}", kind="input")
    d = _prepare(A, B, C, E, lam)
    verts = _prepare_vertices(d, vertices)
    if precheck:
        for i, v in enumerate(verts):
            check_time("checking the robust box's vertices", i, len(verts))
            _precheck(_Data(v.A, v.Bf, d.C, d.Ef, v.lam_d, v.lam_d), v.label)
    wref = _omega_ref(d)
    eps0 = DECAY_MARGIN_REL * wref
    eps_req = None if decay is None else float(decay)
    eps_lmi = eps0 if eps_req is None else eps_req * (1.0 + 2.0 * DECAY_BACKOFF)
    notes: list[str] = []
    reach = min((decay_bound(v.A, v.Bf, d.C, d.Ef) for v in verts), key=lambda b: b.bound)
    if precheck and reach.bound <= 0.0:
        raise SynthesisError(
            f"refused: structurally impossible: the plant's fixed mode(s) {reach.describe()} (zeros of "
            f"(A, B, [C; E]) that no observer gain moves) are not in the open left half-plane, so T(s) "
            f"cannot be SPR for any gains [SPEC §4]", kind="structural")
    if eps_req is not None and eps_lmi >= reach.bound:
        raise SynthesisError(
            f"decay: the requested {eps_req:.4g} 1/s is out of reach: every observer keeps the plant's fixed "
            f"mode(s) {reach.describe()} (zeros of (A, B, [C; E]): invisible in y and in the contact velocity), "
            f"so no certified decay reaches {reach.bound:.4g} 1/s [SPEC §4]; ask for less than "
            f"{reach.bound / (1.0 + 2.0 * DECAY_BACKOFF):.4g} 1/s",
            kind="input", details={"decay_bound": reach.bound, "fixed_modes": reach.describe()})
    if eps_req is None and eps0 >= 0.5 * reach.bound:
        eps0 = 0.5 * reach.bound
        eps_lmi = eps0
        notes.append(f"decay margin ε₀ lowered to half the fixed-mode bound {reach.bound:.4g} 1/s "
                     f"({reach.describe()})")
    run = _Runner(d, verts, solver)
    if np.any(d.lam > 0):
        notes.append("λ > 0 for some contact: the −2λHᵀH term is dropped (designed for λ = 0, sufficient)")
    bounds: dict[str, Any] = {"k_bound": None if k_bound is None else float(k_bound),
                              "k_bound_source": None if k_bound is None else "user",
                              "L_bound": None if L_bound is None else float(L_bound),
                              "L_bound_source": None if L_bound is None else "user",
                              "decay_cap": None, "active": []}
    if math.isfinite(reach.bound):
        bounds.update(decay_bound=reach.bound, fixed_modes=reach.describe())

    def infeasible(msg: str) -> SynthesisError:
        b = [f"{k}={v:.4g}" for k, v in (("|k|≤", bounds["k_bound"]), ("‖L‖≤", bounds["L_bound"]))
             if v is not None]
        extra = f" with {', '.join(b)}" if b else ""
        return SynthesisError(
            f"observer LMI infeasible ({msg}{extra}; solver status '{run.last_status}'): no (P, L, k) "
            f"makes T(s) = H(sI−M)⁻¹B strictly positive real for λ = "
            f"{', '.join(f'{x:.4g}' for x in d.lam_d)} [SPEC §4]",
            kind="infeasible", details={"solver_status": run.last_status, "bounds": bounds})

    kmax = None if k_bound is None else float(k_bound)
    rho = None if L_bound is None else float(L_bound)
    cands: Iterable[_Sol] = []

    if objective == "feasible":
        gen = _feasible(run, eps_lmi, kmax, rho)
        first = next(gen, None)
        if first is None and eps_req is None:
            gen = _feasible(run, eps0 * 1e-3, kmax, rho)
            first = next(gen, None)
            if first is not None:
                notes.append(f"decay margin ε₀ = {eps0:.3g} 1/s infeasible; used ε₀/1000")
        if first is None:
            raise infeasible(f"decay ε ≥ {eps_lmi:.4g} 1/s")
        cands = itertools.chain([first], gen)
    elif objective == "max-decay":
        search = _max_decay(run, d, eps0, wref, kmax, rho, bounds, infeasible, eps_req)
        return _certified_max_decay(search, lambda sol: _verify(d, verts, sol, run, objective, eps_req,
                                                                bounds, notes, n_freq, t0), bounds)
    elif objective == "min-noise":
        if d.p != 1:
            raise SynthesisError(f"objective: min-noise designs one friction contact, this plant has {d.p}",
                                 kind="input")
        h = NOISE_SAMPLE_REL / wref if sample_time is None else float(sample_time)
        kw = dict(kmax=kmax, rho=rho, sample_time=h)
        sol = run.solve(eps_lmi, objective="min-noise", strict=True, **kw)
        if sol is None and eps_req is None:
            eps_lmi = eps0 * 1e-3
            sol = run.solve(eps_lmi, objective="min-noise", strict=True, **kw)
        if sol is None:
            raise infeasible(f"decay ε ≥ {eps_lmi:.4g} 1/s")
        # the interior-point solution of J ≤ (1 + NOISE_RELAX)·J_min: a well-centred point that
        # depends only on the unit-free problem (the minimiser may sit on a flat face)
        gmin = float(sol.gamma_scaled)
        sol2 = run.solve(eps_lmi, objective="noise-cap", gamma_max=(1.0 + NOISE_RELAX) * gmin, **kw)
        if sol2 is not None:
            sol = sol2
        gs = (1.0 + NOISE_RELAX) * gmin if sol2 is not None else gmin
        u = run.u
        phys = gs * (u.nu[0] / u.so[0]) ** 2 if d.m == 1 else None
        bounds.update(noise_J_scaled=gs, noise_J_min_scaled=gmin, noise_J=phys,
                      noise_rms_gain=None if phys is None else math.sqrt(phys), noise_sample_time=h,
                      noise_source="min-noise: minimised bound J ≥ |k|² + h‖(E − kC)(sI − A + LC)⁻¹L‖₂² "
                                   "(RMS² of ŵ − w per unit noise variance, sampled white noise; H2 LMI with the "
                                   "KYP matrix P), unit-free coordinates")
        cands = [sol]
    else:  # min-gain
        if rho is not None:
            raise SynthesisError("L_bound: not used with objective min-gain (it minimises its own gain bound)",
                                 kind="input")
        cands = _min_gain(run, eps_lmi, kmax, bounds, infeasible, eps_req is None, eps0)

    # ---- independent verification of the best candidate(s) -----------------------------
    first_err: SynthesisError | None = None
    for sol in itertools.islice(cands, 3):
        try:
            design = _verify(d, verts, sol, run, objective, eps_req, bounds, notes, n_freq, t0)
            if objective == "min-noise":
                _check_noise_bound(d, run, design)
            return design
        except SynthesisError as exc:
            if first_err is None:
                first_err = exc
    assert first_err is not None
    raise first_err


def _verify(d: _Data, verts: list[_Vertex], sol: _Sol, run: _Runner, objective: str,
            eps_req: float | None, bounds: dict[str, Any], notes: list[str], n_freq: int,
            t0: float) -> ObserverDesign:
    P = 0.5 * (sol.P + sol.P.T)
    H = d.Ef - sol.K @ d.C
    DH = sol.d[:, None] * H
    raw_res = float(np.linalg.norm(d.Bf.T @ P - DH, 2) /
                    (np.linalg.norm(d.Bf, 2) * np.linalg.norm(P, 2)))
    Pp = polish_P(P, d.Bf, DH)
    try:
        L = np.linalg.solve(Pp, sol.Y)
    except np.linalg.LinAlgError:
        raise SynthesisError("certificate: P returned by the solver is singular", kind="certificate") from None
    certs: list[Certificate] = []
    for i, v in enumerate(verts):
        check_time("checking the certificate at the robust box's vertices", i, len(verts))
        c = verify_certificate(v.A, v.Bf, d.C, d.Ef, v.lam_d, L, sol.K, Pp, sol.d * v.s,
                               requested_decay=eps_req, n_freq=n_freq, label=v.label,
                               raw_residual=raw_res)
        c.raise_if_failed("certificate check failed")
        certs.append(c)
    decay_rate = min(c.decay_rate for c in certs)
    if objective == "max-decay":
        if not bounds.get("active"):
            notes.append("no gain bound active at the supremum: the decay is limited by the plant "
                         "(e.g. the zeros of T)")
    else:
        bounds["active"] = _active(d, sol, bounds)
    bounds.pop("decay_cap_hit", None)
    timings = {"solve_time_s": time.perf_counter() - t0, "compile_time_s": run.compile_time,
               "solver_time_s": run.solver_time, "n_solves": run.n_solves,
               "new_structures": run.new_structures}
    return ObserverDesign(L=L, k=sol.K.copy(), P=Pp, Y=sol.Y.copy(), D=sol.d.copy(), lam=d.lam.copy(),
                          lam_design=d.lam_d.copy(), decay_rate=float(decay_rate), objective=objective,
                          decay_requested=eps_req, certificate=certs[0],
                          vertex_certificates=tuple(certs[1:]), bounds=dict(bounds),
                          solver=run.solver, solver_status=sol.status, timings=timings,
                          notes=tuple(notes))


def _check_noise_bound(d: _Data, run: _Runner, design: ObserverDesign) -> None:
    """The min-noise bound J re-checked independently (:func:`~workbench.synthesis.certificate.noise_rms`:
    Lyapunov equation and a frequency sweep of the noise channel), in the unit-free output
    weights; records ``noise_J_check`` (physical, one output), ``noise_J_check_scaled``,
    ``noise_J_sweep_scaled`` and the peak gain ``noise_hinf``."""
    from .certificate import noise_rms
    u = run.u
    b = design.bounds
    g = noise_rms(d.A, d.C, d.Ef, design.L, design.k, float(b["noise_sample_time"]),
                  out_weight=u.so / u.nu[0])
    J = float(b["noise_J_scaled"])
    b.update(noise_J_check_scaled=g["J"], noise_J_sweep_scaled=g["J_sweep"])
    if d.m == 1:
        f = (u.nu[0] / u.so[0]) ** 2
        b.update(noise_J_check=g["J"] * f, noise_hinf=g["hinf"] * math.sqrt(f))
    ok = g["hurwitz"] and g["J"] <= J * (1.0 + 1e-6) and g["J_sweep"] <= J * (1.0 + 1e-3)
    if not ok:
        c = Check("noise_bound", False, float(g["J"]) / J if J > 0 else float("inf"), 1.0, "<",
                  "|k|² + h‖G_sp‖₂² (Lyapunov; frequency sweep within 1e-3) / J of the noise channel n → ŵ − w")
        raise SynthesisError(f"certificate check failed: check {c.describe()}", kind="certificate", check=c)


def _active(d: _Data, sol: _Sol, bounds: dict[str, Any]) -> list[str]:
    """Which gain bounds are (within 0.1 %) active at a solution."""
    act = []
    if sol.kmax is not None and sol.k_norm_bounded is not None:
        lim = sol.kmax * (sol.qk if (d.p > 1 and sol.qk is not None) else 1.0)
        if sol.k_norm_bounded >= (1 - 1e-3) * lim:
            act.append("k_bound")
    L_set = sol.rho is not None or (sol.rho_scaled is not None and
                                    str(bounds.get("L_bound_source") or "").startswith("default"))
    if L_set and sol.L_ratio is not None:
        if sol.L_ratio >= 1 - 1e-3:
            act.append("L_bound")
    if bounds.get("decay_cap_hit"):
        act.append("decay_cap")
    return act


def _max_decay(run: _Runner, d: _Data, eps0: float, wref: float, kmax: float | None,
               rho: float | None, bounds: dict[str, Any], infeasible, eps_req: float | None) -> "_DecaySearch":
    """Bisection on the decay under the user's bounds (physical units) or the documented
    defaults, which are set in the unit-free coordinates of :class:`UnitScaling` (so that the
    default design does not depend on the units): ``‖K_s‖ ≤ 2 × min feasible ‖K_s‖`` and, when
    some C b_i ≠ 0, ``‖L_s‖ ≤ 10 ρ_s0`` (sufficient condition)."""
    cap = DECAY_CAP_FACTOR * wref
    if bounds.get("decay_bound") is not None:
        cap = min(cap, float(bounds["decay_bound"]))
    bounds["decay_cap"] = cap
    eps_base = eps0 if eps_req is None else eps_req * (1.0 + 2.0 * DECAY_BACKOFF)
    kw: dict[str, Any] = {}
    if kmax is not None:
        kw["kmax"] = kmax
    if rho is not None:
        kw["rho"] = rho
    if kmax is None:
        s = run.solve(eps_base, objective="min-k", strict=True, **kw)
        if s is None:
            raise infeasible(f"decay ε ≥ {eps_base:.4g} 1/s")
        kref = float(np.linalg.norm(run.u.gains_scaled(np.zeros((d.n, d.m)), s.K)[1]))
        kw["kmax_scaled"] = kmax_s = DEFAULT_K_BOUND_FACTOR * max(kref, run.k_bound_scaled_floor())
        phys = run.k_scaled_to_phys(kmax_s)
        bounds.update(k_bound=phys if phys is not None else kmax_s, k_bound_scaled=kmax_s,
                      k_bound_source=f"default: {DEFAULT_K_BOUND_FACTOR:g} × min feasible ‖k‖ in unit-free "
                                     f"coordinates ({kref:.4g})" + ("" if phys is not None else " (scaled units)"))
    lo = run.solve(eps_base, strict=True, **kw)
    if lo is None:
        raise infeasible(f"decay ε ≥ {eps_base:.4g} 1/s")
    nC = float(np.linalg.norm(d.C, 2))
    CBnz = np.linalg.norm(d.C @ d.Bf, axis=0) > STRUCT_ZERO_RTOL * nC * np.linalg.norm(d.Bf, axis=0)
    if rho is None and np.any(CBnz):
        rho0 = _scaled_rho(run, lo)
        kw["rho_scaled"] = rho_s = DEFAULT_L_BOUND_FACTOR * rho0
        bounds.update(L_bound=None, L_bound_scaled=rho_s,
                      L_bound_source=f"default: {DEFAULT_L_BOUND_FACTOR:g} × ρ_s0 = √(λmax(L_sᵀP_sL_s)/λmin(P_s)) "
                                     f"of the ε₀ design in unit-free coordinates (C·B ≠ 0: L enters the decay bound)")
        lo2 = run.solve(eps_base, **kw)
        if lo2 is not None:
            lo = lo2
    feas: list[_Sol] = [lo]
    e_lo = max(eps_base, min(run.lyapunov_rate(lo) * (1 - 1e-6), cap))
    e_hi = None
    e = e_lo
    while e < cap:
        e = min(4.0 * e, cap)
        s = run.solve(e, **kw)
        if s is None:
            e_hi = e
            break
        feas.append(s)
        e_lo = max(e, min(run.lyapunov_rate(s) * (1 - 1e-6), cap))
    if e_hi is None:
        bounds["decay_cap_hit"] = True
        e_hi = e_lo
    while e_hi / e_lo > 1.0 + DECAY_RTOL:
        mid = math.sqrt(e_lo * e_hi)
        s = run.solve(mid, **kw)
        if s is None:
            e_hi = mid
        else:
            feas.append(s)
            e_lo = max(mid, min(run.lyapunov_rate(s) * (1 - 1e-6), e_hi))
    feas.sort(key=lambda s: -s.eps)
    best = feas[0]
    bounds["decay_sup"] = float(e_lo)
    bounds["active"] = _active(d, best, bounds)  # the bounds that limit the supremum

    return _DecaySearch(best=best, solve_at=lambda eps: run.solve(eps, **kw), floor=feas[-1])


@dataclass(frozen=True)
class _DecaySearch:
    """Outcome of the max-decay bisection: the solution nearest the supremum, a solver at a
    given decay (same bounds) and the feasible solution of smallest decay."""

    best: _Sol
    solve_at: Any
    floor: _Sol


def _certified_max_decay(search: _DecaySearch, verify, bounds: dict[str, Any]) -> ObserverDesign:
    """The largest decay whose certificate passes, by bisection on the certified side.

    At ε → sup (``bounds["decay_sup"]``) the LMI solution approaches the boundary of the
    feasible set (P or Q nearly singular) and the independent check may fail there by rounding.
    The fractions ``MAX_DECAY_BACKOFFS`` of the supremum are tried in turn (then the bisection's
    solutions nearest the supremum and of smallest decay); the first that certifies is the lower end ``f_ok`` of a
    bisection in the fraction f ∈ [f_ok, f_fail] that keeps only certified designs and stops at
    relative width ``CERTIFIED_RTOL``. The design at the largest certified fraction is returned;
    ``bounds["decay_backoff"]`` = 1 − ε/sup says how far it backed off (about 1 % when the
    first fraction certifies). Raises the first certificate error only when nothing down to the
    smallest feasible decay certifies (no certifiable design was found).
    """
    solve_at, sol_floor, best = search.solve_at, search.floor, search.best
    eps_floor = float(sol_floor.eps)
    sup = float(bounds["decay_sup"])
    first_err: SynthesisError | None = None
    tries = 0

    def attempt(sol: _Sol | None) -> ObserverDesign | None:
        nonlocal first_err, tries
        if sol is None:
            return None
        tries += 1
        try:
            return verify(sol)
        except SynthesisError as exc:
            first_err = first_err or exc
            return None

    def done(design: ObserverDesign, f: float) -> ObserverDesign:
        backoff = max(0.0, 1.0 - float(design.decay_rate) / sup) if sup > 0 else 0.0
        design.bounds.update(decay_backoff=backoff, decay_certified_fraction=float(f),
                             decay_certificate_attempts=tries)
        return design

    f_fail = 1.0
    f_ok, design = None, None
    fracs = [f for f in MAX_DECAY_BACKOFFS] + ([eps_floor / sup] if sup > 0 else [])
    for f in fracs:
        design = attempt(solve_at(f * sup))
        if design is not None:
            f_ok = f
            break
        f_fail = f
    if design is None:
        design = attempt(best) or attempt(sol_floor)
        if design is None:
            assert first_err is not None
            raise first_err
        return done(design, float(design.decay_rate) / sup if sup > 0 else 1.0)
    while f_fail / f_ok > 1.0 + CERTIFIED_RTOL:
        mid = math.sqrt(f_ok * f_fail)
        trial = attempt(solve_at(mid * sup))
        if trial is None:
            f_fail = mid
        else:
            f_ok, design = mid, trial
    return done(design, f_ok)


def _feasible(run: _Runner, eps: float, kmax: float | None, rho: float | None) -> Iterator[_Sol]:
    """Feasibility candidates, lazily (later attempts run only if an earlier candidate is
    rejected by the verification): (1) the plain feasibility problem in balanced,
    time-normalised coordinates — the interior-point solution, off the boundary of every
    constraint; (2) min ‖Y_s‖_F with P_s ⪰ FEASIBLE_TAU_REL·(‖E_s‖/‖B_s‖)·I; (3) min ‖Y_s‖_F with
    the solver-tolerance margin. An infeasible (1) ends the search (2, 3 only add
    constraints); a solver crash in every attempt raises a ``solver`` SynthesisError."""
    found = 0
    crashed = None
    for kw in ({"objective": "feasible"},
               {"objective": "min-Y", "tau_scaled_rel": FEASIBLE_TAU_REL},
               {"objective": "min-Y"}):
        try:
            sol = run.solve(eps, kmax=kmax, rho=rho, strict=True, **kw)
        except SynthesisError as exc:
            crashed = crashed or exc
            continue
        if sol is None:
            if kw["objective"] == "feasible" and run.last_status.startswith("infeasible"):
                return
            continue
        found += 1
        yield sol
        if found == 2:
            return
    if found == 0 and crashed is not None:
        raise crashed


def _scaled_rho(run: _Runner, sol: _Sol) -> float:
    """Smallest ρ_s of the scaled sufficient bound met by a solution: √(λmax(L_sᵀP_sL_s)/λmin(P_s))."""
    Ps, Ys = sol.Ps, sol.Ys
    pmin = float(np.linalg.eigvalsh(Ps)[0])
    if pmin <= 0:
        return float("inf")
    return math.sqrt(max(float(np.linalg.eigvalsh(Ys.T @ np.linalg.solve(Ps, Ys))[-1]), 0.0) / pmin)


def _min_gain(run: _Runner, eps: float, kmax: float | None, bounds: dict[str, Any],
              infeasible, allow_fallback: bool, eps0: float) -> Iterator[_Sol]:
    """min-gain: minimise a certified bound ρ_s ≥ ‖L_s‖₂ on the observer gain in the
    unit-free coordinates of :class:`UnitScaling` (L_s = T⁻¹LS/ω, so the bound weighs every state in
    its natural scale), by bisection on ρ_s of the sufficient condition
    ``P_s ⪰ qI, [P_s, Y_s; Y_sᵀ, ρ_s²qI] ⪰ 0`` (quasi-convex; ‖L‖ itself is not convex in
    (P, Y), SPEC §4). The bracket starts from the ρ_s met by the plain feasible solution.
    """
    base = run.solve(eps, kmax=kmax, strict=True)
    if base is None and allow_fallback:
        eps = eps0 * 1e-3
        base = run.solve(eps, kmax=kmax, strict=True)
    if base is None:
        raise infeasible(f"decay ε ≥ {eps:.4g} 1/s")
    hi = _scaled_rho(run, base) * (1.0 + 1e-6)
    hi_sol = None
    if math.isfinite(hi):
        for _ in range(3):
            hi_sol = run.solve(eps, kmax=kmax, rho_scaled=hi)
            if hi_sol is not None:
                break
            hi *= 2.0
    if hi_sol is not None:
        lo = hi * 1e-4
        lo_sol = run.solve(eps, kmax=kmax, rho_scaled=lo)
        if lo_sol is not None:
            hi, hi_sol, lo = lo, lo_sol, 0.0
        while lo > 0 and hi / lo > 1.0 + GAIN_RTOL:
            mid = math.sqrt(lo * hi)
            sol = run.solve(eps, kmax=kmax, rho_scaled=mid)
            if sol is None:
                lo = mid
            else:
                hi, hi_sol = mid, sol
        bounds.update(L_bound_scaled=hi, L_bound_source="min-gain: minimised certified bound ρ_s ≥ ‖T⁻¹LS‖₂/ω "
                                                        "(unit-free coordinates)")
    else:
        bounds["note"] = "min-gain bound bisection failed numerically; plain feasible design returned"

    def gen() -> Iterator[_Sol]:
        for sol in ([hi_sol] if hi_sol is not None else []) + [base]:
            bounds["L_norm"] = float(np.linalg.norm(sol.L, 2))
            bounds["k_norm"] = float(np.linalg.norm(sol.K))
            yield sol
    return gen()


# ---------------------------------------------------------------------------------------
# certification of given gains (e.g. the thesis's nominal design)
# ---------------------------------------------------------------------------------------
class _KypLMI:
    """P-only KYP LMI for fixed gains: P ⪰ τI, B_fᵀP = DH, PM + MᵀP + 2εP ⪯ 0."""

    def __init__(self, n: int, p: int) -> None:
        cp = _cp()
        self.P = cp.Variable((n, n), symmetric=True)
        self.M = cp.Parameter((n, n))
        self.Bt = cp.Parameter((p, n))
        self.H = cp.Parameter((p, n))
        self.eps = cp.Parameter(nonneg=True)
        self.tau = cp.Parameter(nonneg=True)
        cons = [self.P >> self.tau * np.eye(n)]
        if p == 1:
            self.d = None
            cons.append(self.Bt @ self.P == self.H)
        else:
            self.d = cp.Variable(p)
            cons += [self.Bt @ self.P == cp.diag(self.d) @ self.H, cp.sum(self.d) == p, self.d >= 1e-6]
        X = self.P @ self.M + self.M.T @ self.P + 2 * self.eps * self.P
        cons.append(0.5 * (X + X.T) << 0)
        self.problem = cp.Problem(cp.Minimize(0), cons)


def certify_observer(A: Any, B: Any, C: Any, E: Any, lam: Any, L: Any, k: Any, *,
                     decay: float | None = None, solver: str = "CLARABEL",
                     n_freq: int = 1500) -> Certificate:
    """Certify given gains (L, k) (Thm 6.4.1): P-free checks first, then a KYP matrix P.

    Parameters
    ----------
    A, B, C, E, lam
        As in :func:`synthesize_observer` (no robust vertices).
    L : (n, m) array
        Observer gain, e.g. ``[[100], [80]]`` for the thesis's nominal design.
    k : (p, m) array or float
        Compensation gain, e.g. 98.
    decay : float, optional
        Decay the gains are claimed to achieve [1/s].

    Returns
    -------
    Certificate
        With P from the P-only KYP LMI at 90 % of the largest decay found by bisection
        (balanced, time-normalised coordinates), verified independently.

    Raises
    ------
    SynthesisError
        ``certificate`` naming the first failed check (for k = 120, l1 = 100, l2 = 80 on the
        Table 6.1 arm: ``spr_frequency`` at ω = 0, Re T(0) < 0, the SPEC §4 erratum).
    """
    cp = _cp()
    d = _prepare(A, B, C, E, lam)
    Lm = _arr(L, "L").reshape(d.n, d.m) if _arr(L, "L").size == d.n * d.m else None
    Km = _arr(k, "k")
    if Lm is None:
        raise SynthesisError(f"L: expected {d.n * d.m} entries for shape ({d.n}, {d.m})", kind="input")
    if Km.size != d.p * d.m:
        raise SynthesisError(f"k: expected {d.p * d.m} entries for shape ({d.p}, {d.m})", kind="input")
    Km = Km.reshape(d.p, d.m)
    pre = verify_certificate(d.A, d.Bf, d.C, d.Ef, d.lam_d, Lm, Km, None, n_freq=n_freq)
    if d.p == 1:
        # P-free checks first; for p contacts they need the diagonal multiplier D, which only the
        # KYP LMI below finds (its result is re-checked with D by verify_certificate at the end)
        pre.raise_if_failed("certificate check failed")
    M, H = pre.M, pre.H
    key = ("kyp", d.n, d.p, solver.upper())
    s = _CACHE.get(key)
    if s is None:
        s = _CACHE[key] = _KypLMI(d.n, d.p)
    # balanced, time-normalised coordinates (as in synthesis): M_s = T⁻¹MT/ω, B_s = T⁻¹B, H_s = HT
    w = max(float(np.max(np.abs(np.linalg.eigvals(M)))), 1e-300)
    t = _balance(M / w)
    Ms, Bs, Hs = (M * t[None, :]) / t[:, None] / w, d.Bf / t[:, None], H * t[None, :]
    s.M.value, s.Bt.value, s.H.value = Ms, Bs.T, Hs
    s.tau.value = 10.0 * SOLVER_TOL.get(solver.upper(), 1e-8) * float(
        np.linalg.norm(Hs, 2) / np.linalg.norm(Bs, 2))
    const = _solver_const(solver)

    def feasible(eps: float):
        s.eps.value = eps / w
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                with panics_as_solver_errors():
                    s.problem.solve(solver=const, warm_start=False, **solver_options(solver))
        except cp.error.SolverError:
            after_solve("solver_error")
            return None
        after_solve(s.problem.status)
        if s.problem.status != "optimal" or s.P.value is None:
            return None
        dv = np.ones(1) if s.d is None else np.asarray(s.d.value, float).ravel()
        return np.asarray(s.P.value, float) / t[:, None] / t[None, :], dv

    abscissa = -float(np.max(np.linalg.eigvals(M).real))
    lo, hi = 0.0, abscissa
    best = feasible(max(1e-9 * abscissa, 0.0))
    if best is None:
        raise SynthesisError("certificate: the frequency test passed but no KYP matrix P was found "
                             "(numerically borderline SPR)", kind="certificate")
    lo = 1e-9 * abscissa
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        r = feasible(mid)
        if r is None:
            hi = mid
        else:
            lo, best = mid, r
        if hi - lo < 1e-3 * hi:
            break
    inner = feasible(0.9 * lo)  # off the boundary: a better conditioned P
    P, dv = inner if inner is not None else best
    DH = dv[:, None] * H
    Pp = polish_P(P, d.Bf, DH)
    cert = verify_certificate(d.A, d.Bf, d.C, d.Ef, d.lam_d, Lm, Km, Pp, dv, requested_decay=decay,
                              n_freq=n_freq)
    cert.raise_if_failed("certificate check failed")
    return cert


# ---------------------------------------------------------------------------------------
# the decay–noise trade-off
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParetoPoint:
    """One certified min-noise design of :func:`decay_noise_front`.

    Attributes
    ----------
    decay_requested, decay_rate : float
        The decay asked for and the certified one [1/s].
    noise_J : float or None
        The certified bound J on the mean square of ŵ − w per unit noise variance (one output;
        ``None`` otherwise — then ``noise_J_scaled`` is the unit-free value).
    noise_J_scaled : float
    L, k : ndarray
    sample_time : float or None
        The noise's sample time h the bound is for [s].
    noise_J_check : float or None
        J of the returned gains re-computed independently (Lyapunov equation of the noise
        channel, :func:`~workbench.synthesis.certificate.noise_rms`; one output).
    """

    decay_requested: float
    decay_rate: float
    noise_J: float | None
    noise_J_scaled: float
    L: np.ndarray
    k: np.ndarray
    sample_time: float | None = None
    noise_J_check: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"decay_requested": self.decay_requested, "decay_rate": self.decay_rate,
                "noise_J": self.noise_J, "noise_rms_gain": None if self.noise_J is None else math.sqrt(self.noise_J),
                "noise_J_check": self.noise_J_check, "noise_J_scaled": self.noise_J_scaled,
                "sample_time": self.sample_time, "L": self.L.tolist(), "k": self.k.tolist()}


def decay_noise_front(A: Any, B: Any, C: Any, E: Any, lam: Any, decays: Sequence[float], *,
                      sample_time: float | None = None, n_freq: int = 800,
                      solver: str = "CLARABEL") -> tuple[list[ParetoPoint], list[dict[str, Any]]]:
    """The decay–noise trade-off: a certified ``min-noise`` design at every requested decay.

    Parameters
    ----------
    A, B, C, E, lam
        As in :func:`synthesize_observer` (one contact).
    decays : sequence of float
        Requested decay rates [1/s].
    sample_time : float, optional
        As in :func:`synthesize_observer`.

    Returns
    -------
    (points, refused)
        The certified points (each an independently verified design, J re-checked), and for
        each decay without a design ``{"decay": ε, "kind": ..., "reason": ...}`` (e.g. beyond
        the fixed-mode bound of :func:`decay_bound`).

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[0.0, 1.0], [0.0, -3.04]]); B = np.array([[0.0], [38.46]])
    >>> pts, bad = decay_noise_front(A, B, [[1.0, 0.0]], [[0.0, 1.0]], -1.3, [2.0, 20.0])
    >>> [bool(p.noise_J < q.noise_J) for p, q in zip(pts, pts[1:])], bad
    ([True], [])
    """
    points: list[ParetoPoint] = []
    refused: list[dict[str, Any]] = []
    for eps in decays:
        try:
            dsg = synthesize_observer(A, B, C, E, lam, objective="min-noise", decay=float(eps),
                                      sample_time=sample_time, n_freq=n_freq, solver=solver)
        except SynthesisError as exc:
            refused.append({"decay": float(eps), "kind": exc.kind, "reason": str(exc)})
            continue
        b = dsg.bounds
        points.append(ParetoPoint(float(eps), float(dsg.decay_rate), b.get("noise_J"), float(b["noise_J_scaled"]),
                                  dsg.L, dsg.k, float(b["noise_sample_time"]), b.get("noise_J_check")))
    return points, refused
